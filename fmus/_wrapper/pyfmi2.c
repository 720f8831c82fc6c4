/*
 * pyfmi2.c -- dualcrane's FMI 2.0 co-simulation wrapper for Python slaves.
 *
 * One shared library per FMU (binaries/linux64/<modelIdentifier>.so; the same binary
 * for every FMU: the Python module comes from resources/slavemodule.txt).  It exports
 * the complete FMI 2.0 co-simulation API and forwards it to an instance of the
 * adapter's pythonfmu ``Fmi2Slave`` subclass (setup_experiment,
 * enter/exit_initialization_mode, do_step, terminate, get_/set_real|integer|boolean|
 * string, _get_fmu_state, _set_fmu_state, _fmu_state_to_bytes/_from_bytes, log_queue).
 * The Python half (import, class lookup, log draining, exception text) lives in
 * pyfmi2_support.py, compiled into this binary as the string PYFMI2_SUPPORT_SOURCE
 * (generated header pyfmi2_support.h).
 *
 * Status mapping: a Python exception -> fmi2Error (fmi2Instantiate: NULL) with a log
 * message naming the exception; do_step returning a false value -> fmi2Discard.  The
 * instance stays valid after an error (fmi2FreeInstance, fmi2Reset, fmi2SetFMUstate).
 *
 * Python: in a Python host (fmpy) the host's interpreter is used and every call takes
 * the GIL (PyGILState_Ensure/Release).  In a C host (Python not initialized) the first
 * fmi2Instantiate promotes libpython to RTLD_GLOBAL (so that numpy's extension modules
 * resolve the Python C API), initializes Python with PYTHONHOME = the installation the
 * loaded libpython belongs to, marks sys._pyfmi2_embedded (the support code then adds
 * the site-packages recorded in resources/python_env.txt) and releases the GIL.  The
 * interpreter is never finalized (unloading Python with numpy loaded is not safe).
 *
 * Log messages are collected while the GIL is held and passed to the importer's logger
 * after it is released.  Messages with status >= fmi2Error are always passed on; the
 * others only when logging is on for their category (fmi2Instantiate's loggingOn,
 * fmi2SetDebugLogging).  The message is the printf format argument (a '%' is '%%').
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "pyfmi2.h"
#include "pyfmi2_support.h" /* generated: PYFMI2_SUPPORT_NAME, PYFMI2_SUPPORT_SOURCE, PYFMI2_WRAPPER_ID */

#if PY_VERSION_HEX >= 0x030D0000
#define PYFMI2_FINALIZING() Py_IsFinalizing()
#else
#define PYFMI2_FINALIZING() _Py_IsFinalizing()
#endif

#define INSTANCE_MAGIC 0x70794649u /* "pyFI" */
#define STATE_MAGIC 0x70795354u    /* "pyST" */

typedef struct {
    fmi2Status status;
    char *category;
    char *message;
} LogEntry;

typedef struct {
    char *name;
    int on;
} CategorySetting;

typedef struct {
    unsigned magic;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    CategorySetting *categories;
    size_t ncategories;
    PyObject *slave;   /* the Fmi2Slave instance */
    PyObject *cls;     /* its class (for fmi2Reset) */
    PyObject *kwargs;  /* constructor keyword arguments (for fmi2Reset) */
    PyObject *strings; /* bytes objects behind the last fmi2GetString result */
    fmi2Real last_successful_time;
    fmi2Boolean terminated;
    LogEntry *logs;
    size_t nlogs, caplogs;
} Instance;

typedef struct {
    unsigned magic;
    PyObject *state; /* what _get_fmu_state returned */
    PyObject *bytes; /* serialized form, computed on demand */
} State;

/* ------------------------------------------------------------------------------------
 * process-wide state (one copy per loaded binary)
 * ------------------------------------------------------------------------------------ */
static pthread_mutex_t g_init_lock = PTHREAD_MUTEX_INITIALIZER;
static void *g_libpython = NULL;   /* dlopen handle keeping libpython global and loaded */
static PyObject *g_support = NULL; /* the support module (strong reference, never released) */
static char g_init_warning[1024];  /* reported with the first instance's logs */

/* ------------------------------------------------------------------------------------
 * small helpers
 * ------------------------------------------------------------------------------------ */
static char *dup_str(const char *s) {
    size_t n = strlen(s ? s : "");
    char *d = (char *)malloc(n + 1);
    if (d) memcpy(d, s ? s : "", n + 1);
    return d;
}

/* a copy of text with every '%' doubled (text becomes a printf-safe format) */
static char *printf_escape(const char *text) {
    size_t n = 0, k = 0;
    for (const char *p = text; *p; ++p) n += (*p == '%') ? 2 : 1;
    char *d = (char *)malloc(n + 1);
    if (!d) return NULL;
    for (const char *p = text; *p; ++p) {
        d[k++] = *p;
        if (*p == '%') d[k++] = '%';
    }
    d[k] = '\0';
    return d;
}

static int is_instance(const Instance *inst) { return inst != NULL && inst->magic == INSTANCE_MAGIC; }

static int is_state(const State *st) { return st != NULL && st->magic == STATE_MAGIC; }

static void push_log_owned(Instance *inst, fmi2Status status, const char *category, char *message) {
    if (!message) return;
    if (inst->nlogs == inst->caplogs) {
        size_t cap = inst->caplogs ? 2 * inst->caplogs : 8;
        LogEntry *logs = (LogEntry *)realloc(inst->logs, cap * sizeof(LogEntry));
        if (!logs) {
            free(message);
            return;
        }
        inst->logs = logs;
        inst->caplogs = cap;
    }
    inst->logs[inst->nlogs].status = status;
    inst->logs[inst->nlogs].category = dup_str(category);
    inst->logs[inst->nlogs].message = message;
    inst->nlogs++;
}

/* queue a message written by the wrapper itself (plain text, escaped here) */
static void add_log(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    push_log_owned(inst, status, category, printf_escape(buf));
}

static const char *status_category(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int category_enabled(const Instance *inst, fmi2Status status, const char *category) {
    if (status >= fmi2Error) return 1; /* errors always reach the importer */
    int on = inst->logging_on;
    for (size_t i = 0; i < inst->ncategories; ++i) {
        const CategorySetting *c = &inst->categories[i];
        if (category && strcmp(c->name, category) == 0) on = c->on;
    }
    for (size_t i = 0; i < inst->ncategories; ++i)
        if (strcmp(inst->categories[i].name, "logAll") == 0 && inst->categories[i].on) on = 1;
    return on;
}

/* pass the queued messages to the importer's logger (without the GIL) and clear them */
static void emit_logs(Instance *inst) {
    for (size_t i = 0; i < inst->nlogs; ++i) {
        LogEntry *e = &inst->logs[i];
        if (inst->logger && category_enabled(inst, e->status, e->category))
            inst->logger(inst->env, inst->name, e->status, e->category, e->message);
        free(e->category);
        free(e->message);
    }
    inst->nlogs = 0;
}

/* a log message before an instance exists */
static void log_direct(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name,
                       fmi2Status status, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    if (!logger) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    char *msg = printf_escape(buf);
    if (msg) {
        logger(env, name ? name : "", status, status_category(status), msg);
        free(msg);
    }
}

static int file_exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0;
}

/* ------------------------------------------------------------------------------------
 * Python initialization (C hosts) and the support module
 * ------------------------------------------------------------------------------------ */

/* Initialize Python if the host has not; returns 0 and fills err on failure. */
static int ensure_python(char *err, size_t nerr) {
    int ok = 1;
    pthread_mutex_lock(&g_init_lock);
    if (!Py_IsInitialized()) {
        Dl_info info;
        char home[PATH_MAX] = "";
        memset(&info, 0, sizeof info);
        if (dladdr((void *)&Py_IsInitialized, &info) && info.dli_fname && info.dli_fname[0]) {
            /* libpython is loaded (it is NEEDED by this binary), but in the host's local scope
               when the host used RTLD_LOCAL: promote it so that extension modules (numpy)
               find the Python C API, and pin it so that it is never unloaded. */
            g_libpython = dlopen(info.dli_fname, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
            if (!g_libpython) g_libpython = dlopen(info.dli_fname, RTLD_NOW | RTLD_GLOBAL);
            /* PYTHONHOME: <prefix> of <prefix>/lib/libpythonX.Y.so if it holds the stdlib */
            char lib[PATH_MAX];
            snprintf(lib, sizeof lib, "%s", info.dli_fname);
            char *slash = strrchr(lib, '/');
            if (slash) {
                *slash = '\0';
                slash = strrchr(lib, '/');
                if (slash) {
                    *slash = '\0';
                    char landmark[PATH_MAX + 64];
                    snprintf(landmark, sizeof landmark, "%s/lib/python%d.%d/os.py", lib, PY_MAJOR_VERSION,
                             PY_MINOR_VERSION);
                    if (lib[0] && file_exists(landmark)) snprintf(home, sizeof home, "%s", lib);
                }
            }
        }
        if (!g_libpython)
            snprintf(g_init_warning, sizeof g_init_warning,
                     "could not make libpython global (%s): C extension modules such as numpy may fail to "
                     "import; preload libpython (LD_PRELOAD) if they do",
                     dlerror());

        PyConfig config;
        PyStatus status;
        PyConfig_InitPythonConfig(&config);
        config.install_signal_handlers = 0; /* the host owns the signals */
        status = PyStatus_Ok();
        if (home[0] && !(getenv("PYTHONHOME") && getenv("PYTHONHOME")[0]))
            status = PyConfig_SetBytesString(&config, &config.home, home);
        if (!PyStatus_Exception(status)) status = Py_InitializeFromConfig(&config);
        PyConfig_Clear(&config);
        if (PyStatus_Exception(status)) {
            snprintf(err, nerr, "could not initialize Python %d.%d (home %s): %s%s%s", PY_MAJOR_VERSION,
                     PY_MINOR_VERSION, home[0] ? home : "<default>", status.func ? status.func : "",
                     status.func ? ": " : "", status.err_msg ? status.err_msg : "unknown error");
            ok = 0;
        } else {
            PySys_SetObject("_pyfmi2_embedded", Py_True);
            PyEval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
        }
    } else if (PYFMI2_FINALIZING()) {
        snprintf(err, nerr, "the Python interpreter is shutting down");
        ok = 0;
    }
    pthread_mutex_unlock(&g_init_lock);
    if (ok) {
        /* the running interpreter must be the one this binary was compiled for */
        const char *v = Py_GetVersion();
        char want[16];
        snprintf(want, sizeof want, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
        if (strncmp(v, want, strlen(want)) != 0) {
            snprintf(err, nerr, "this FMU's wrapper is built for Python %d.%d, but the process runs Python %.20s",
                     PY_MAJOR_VERSION, PY_MINOR_VERSION, v);
            ok = 0;
        }
    }
    return ok;
}

/* the support module (GIL held); NULL with a Python exception set on failure */
static PyObject *support(void) {
    if (g_support) return g_support;
    PyObject *modules = PyImport_GetModuleDict(); /* borrowed */
    PyObject *m = PyDict_GetItemString(modules, PYFMI2_SUPPORT_NAME); /* borrowed */
    if (m) {
        Py_INCREF(m);
        g_support = m;
        return m;
    }
    m = PyModule_New(PYFMI2_SUPPORT_NAME);
    if (!m) return NULL;
    PyObject *dict = PyModule_GetDict(m); /* borrowed */
    if (PyDict_SetItemString(dict, "__builtins__", PyEval_GetBuiltins()) < 0) goto fail;
    PyObject *code = Py_CompileString(PYFMI2_SUPPORT_SOURCE, "pyfmi2_support.py", Py_file_input);
    if (!code) goto fail;
    PyObject *r = PyEval_EvalCode(code, dict, dict);
    Py_DECREF(code);
    if (!r) goto fail;
    Py_DECREF(r);
    if (PyDict_SetItemString(modules, PYFMI2_SUPPORT_NAME, m) < 0) goto fail;
    g_support = m;
    return m;
fail:
    Py_DECREF(m);
    return NULL;
}

/* ------------------------------------------------------------------------------------
 * one FMI call: take the GIL, ..., collect the logs, release the GIL, emit the logs
 * ------------------------------------------------------------------------------------ */
typedef struct {
    Instance *inst;
    const char *function;
    PyGILState_STATE gil;
} Call;

/* take the GIL for a call on inst; returns 0 (and logs) if that is impossible */
static int begin(Call *call, Instance *inst, const char *function) {
    call->inst = inst;
    call->function = function;
    if (!is_instance(inst)) return 0;
    if (!Py_IsInitialized() || PYFMI2_FINALIZING()) {
        add_log(inst, fmi2Error, "logStatusError", "%s: the Python interpreter is not available (shutting down)",
                function);
        emit_logs(inst);
        return 0;
    }
    call->gil = PyGILState_Ensure();
    return 1;
}

/* Collect the slave's log messages and a pending Python exception (status exc_status)
   into inst->logs. GIL held. Returns 1 if an exception was pending. */
static int collect(Instance *inst, PyObject *slave, const char *function, fmi2Status exc_status) {
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    int failed = PyErr_Occurred() != NULL;
    if (failed) {
        PyErr_Fetch(&type, &value, &tb);
        PyErr_NormalizeException(&type, &value, &tb);
        if (value && tb) PyException_SetTraceback(value, tb);
    }
    PyObject *sup = support();
    PyObject *msgs = sup ? PyObject_CallMethod(sup, "finish", "OsOi", slave ? slave : Py_None, function,
                                               value ? value : Py_None, (int)exc_status)
                         : NULL;
    PyObject *seq = msgs ? PySequence_Fast(msgs, "finish() must return a list") : NULL;
    if (seq) {
        Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
        for (Py_ssize_t i = 0; i < n; ++i) {
            PyObject *item = PySequence_Fast_GET_ITEM(seq, i); /* borrowed */
            int status = 0;
            const char *category = NULL, *message = NULL;
            if (PyArg_ParseTuple(item, "iss", &status, &category, &message)) {
                if (status < fmi2OK || status > fmi2Fatal) status = fmi2Warning;
                push_log_owned(inst, (fmi2Status)status, category, dup_str(message));
            } else {
                PyErr_Clear();
            }
        }
    } else {
        /* the support code itself failed: say at least what the exception was */
        PyErr_Clear();
        PyObject *text = value ? PyObject_Str(value) : NULL;
        const char *s = text ? PyUnicode_AsUTF8(text) : NULL;
        if (!s) PyErr_Clear();
        if (failed)
            add_log(inst, exc_status, status_category(exc_status), "%s: %s: %s", function,
                    type ? ((PyTypeObject *)type)->tp_name : "exception", s ? s : "(no text)");
        else
            add_log(inst, fmi2Warning, "logStatusWarning", "%s: could not read the log queue", function);
        Py_XDECREF(text);
    }
    Py_XDECREF(seq);
    Py_XDECREF(msgs);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    return failed;
}

/* end a call: collect logs (and the exception -> fmi2Error), release the GIL, emit */
static fmi2Status end(Call *call, fmi2Status status) {
    Instance *inst = call->inst;
    if (collect(inst, inst->slave, call->function, fmi2Error) && status < fmi2Error) status = fmi2Error;
    PyGILState_Release(call->gil);
    emit_logs(inst);
    return status;
}

/* for argument errors detected before Python is involved */
static fmi2Status fail_early(Instance *inst, const char *function, const char *what) {
    if (!is_instance(inst)) return fmi2Error;
    add_log(inst, fmi2Error, "logStatusError", "%s: %s", function, what);
    emit_logs(inst);
    return fmi2Error;
}

static fmi2Status not_supported(fmi2Component c, const char *function, const char *why) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    add_log(inst, fmi2Error, "logStatusError", "%s is not supported by this FMU (%s)", function, why);
    emit_logs(inst);
    return fmi2Error;
}

/* call slave.<method>(*args) and return its result (new reference) or NULL */
static PyObject *call_method(Instance *inst, const char *method, PyObject *args) {
    if (!args) return NULL;
    PyObject *f = PyObject_GetAttrString(inst->slave, method);
    PyObject *r = f ? PyObject_Call(f, args, NULL) : NULL;
    Py_XDECREF(f);
    Py_DECREF(args);
    return r;
}

static fmi2Status simple_call(fmi2Component c, const char *function, const char *method, PyObject *(*make_args)(void *),
                              void *data) {
    Call call;
    if (!begin(&call, (Instance *)c, function)) return fmi2Error;
    PyObject *r = call_method(call.inst, method, make_args ? make_args(data) : PyTuple_New(0));
    Py_XDECREF(r);
    return end(&call, fmi2OK);
}

/* ------------------------------------------------------------------------------------
 * common functions
 * ------------------------------------------------------------------------------------ */
PYFMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }

PYFMI2_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

PYFMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                             const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (nCategories == 0) {
        inst->logging_on = loggingOn != fmi2False;
        for (size_t i = 0; i < inst->ncategories; ++i) free(inst->categories[i].name);
        free(inst->categories);
        inst->categories = NULL;
        inst->ncategories = 0;
        return fmi2OK;
    }
    if (!categories) return fail_early(inst, "fmi2SetDebugLogging", "categories is NULL");
    Call call;
    if (!begin(&call, inst, "fmi2SetDebugLogging")) return fmi2Error;
    fmi2Status status = fmi2OK;
    PyObject *sup = support();
    for (size_t k = 0; sup && k < nCategories; ++k) {
        const char *name = categories[k];
        int known = 0;
        if (name) {
            PyObject *r = PyObject_CallMethod(sup, "known_category", "Os", inst->slave, name);
            known = r ? PyObject_IsTrue(r) : -1;
            Py_XDECREF(r);
            if (known < 0) break;
        }
        if (known != 1) {
            add_log(inst, fmi2Error, "logStatusError", "fmi2SetDebugLogging: unknown log category '%s'",
                    name ? name : "(null)");
            status = fmi2Error;
            continue;
        }
        size_t i = 0;
        while (i < inst->ncategories && strcmp(inst->categories[i].name, name) != 0) ++i;
        if (i == inst->ncategories) {
            CategorySetting *cs =
                (CategorySetting *)realloc(inst->categories, (inst->ncategories + 1) * sizeof(CategorySetting));
            if (!cs) break;
            inst->categories = cs;
            cs[i].name = dup_str(name);
            inst->ncategories++;
        }
        inst->categories[i].on = loggingOn != fmi2False;
    }
    return end(&call, status);
}

static void free_instance_memory(Instance *inst) {
    for (size_t i = 0; i < inst->ncategories; ++i) free(inst->categories[i].name);
    free(inst->categories);
    for (size_t i = 0; i < inst->nlogs; ++i) {
        free(inst->logs[i].category);
        free(inst->logs[i].message);
    }
    free(inst->logs);
    free(inst->name);
    inst->magic = 0;
    free(inst);
}

PYFMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                            fmi2String fmuResourceLocation,
                                            const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                            fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    char err[1024] = "";

    if (fmuType != fmi2CoSimulation) {
        log_direct(logger, env, name, fmi2Error, "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuResourceLocation || !fmuResourceLocation[0]) {
        log_direct(logger, env, name, fmi2Error, "fmi2Instantiate: fmuResourceLocation is missing");
        return NULL;
    }
    if (!ensure_python(err, sizeof err)) {
        log_direct(logger, env, name, fmi2Fatal, "fmi2Instantiate: %s", err);
        return NULL;
    }

    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->magic = INSTANCE_MAGIC;
    inst->name = dup_str(name);
    inst->logger = logger;
    inst->env = env;
    inst->logging_on = loggingOn != fmi2False;
    if (g_init_warning[0]) {
        add_log(inst, fmi2Warning, "logStatusWarning", "%s", g_init_warning);
        g_init_warning[0] = '\0';
    }

    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *sup = support();
    PyObject *r = sup ? PyObject_CallMethod(sup, "instantiate", "sssi", name, fmuResourceLocation,
                                            fmuGUID ? fmuGUID : "", (int)(visible != fmi2False))
                      : NULL;
    PyObject *slave = NULL, *cls = NULL, *kwargs = NULL, *warnings = NULL;
    if (r && PyArg_ParseTuple(r, "OOOO", &slave, &cls, &kwargs, &warnings)) {
        Py_INCREF(slave);
        Py_INCREF(cls);
        Py_INCREF(kwargs);
        inst->slave = slave;
        inst->cls = cls;
        inst->kwargs = kwargs;
        if (PyList_Check(warnings))
            for (Py_ssize_t i = 0; i < PyList_GET_SIZE(warnings); ++i) {
                const char *w = PyUnicode_AsUTF8(PyList_GET_ITEM(warnings, i));
                if (w)
                    add_log(inst, fmi2Warning, "logStatusWarning", "fmi2Instantiate: %s", w);
                else
                    PyErr_Clear();
            }
    }
    Py_XDECREF(r);
    int failed = collect(inst, inst->slave, "fmi2Instantiate", fmi2Fatal);
    if (failed || !inst->slave) {
        Py_CLEAR(inst->slave);
        Py_CLEAR(inst->cls);
        Py_CLEAR(inst->kwargs);
    }
    PyGILState_Release(gil);
    emit_logs(inst);
    if (failed || !inst->slave) {
        free_instance_memory(inst);
        return NULL;
    }
    return inst;
}

PYFMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return;
    if (Py_IsInitialized() && !PYFMI2_FINALIZING()) {
        PyGILState_STATE gil = PyGILState_Ensure();
        collect(inst, inst->slave, "fmi2FreeInstance", fmi2Error); /* messages still queued */
        Py_CLEAR(inst->slave);
        Py_CLEAR(inst->cls);
        Py_CLEAR(inst->kwargs);
        Py_CLEAR(inst->strings);
        PyGILState_Release(gil);
        emit_logs(inst);
    } /* else: Python is gone or going; the objects are leaked */
    free_instance_memory(inst);
}

typedef struct {
    fmi2Boolean tolerance_defined, stop_defined;
    fmi2Real tolerance, start, stop;
} SetupArgs;

static PyObject *setup_args(void *data) {
    SetupArgs *a = (SetupArgs *)data;
    PyObject *stop = a->stop_defined ? PyFloat_FromDouble(a->stop) : (Py_INCREF(Py_None), Py_None);
    PyObject *tol = a->tolerance_defined ? PyFloat_FromDouble(a->tolerance) : (Py_INCREF(Py_None), Py_None);
    PyObject *t = (stop && tol) ? Py_BuildValue("(dOO)", a->start, stop, tol) : NULL;
    Py_XDECREF(stop);
    Py_XDECREF(tol);
    return t;
}

PYFMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                             fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    SetupArgs a = {toleranceDefined, stopTimeDefined, tolerance, startTime, stopTime};
    fmi2Status s = simple_call(c, "fmi2SetupExperiment", "setup_experiment", setup_args, &a);
    if (is_instance((Instance *)c)) {
        ((Instance *)c)->last_successful_time = startTime;
        ((Instance *)c)->terminated = fmi2False;
    }
    return s;
}

PYFMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return simple_call(c, "fmi2EnterInitializationMode", "enter_initialization_mode", NULL, NULL);
}

PYFMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return simple_call(c, "fmi2ExitInitializationMode", "exit_initialization_mode", NULL, NULL);
}

PYFMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    return simple_call(c, "fmi2Terminate", "terminate", NULL, NULL);
}

PYFMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Call call;
    if (!begin(&call, (Instance *)c, "fmi2Reset")) return fmi2Error;
    Instance *inst = call.inst;
    collect(inst, inst->slave, "fmi2Reset", fmi2Error); /* the old slave's last messages */
    PyObject *noargs = PyTuple_New(0);
    PyObject *fresh = noargs ? PyObject_Call(inst->cls, noargs, inst->kwargs) : NULL;
    Py_XDECREF(noargs);
    if (fresh) {
        Py_SETREF(inst->slave, fresh);
        Py_CLEAR(inst->strings);
        inst->last_successful_time = 0.0;
        inst->terminated = fmi2False;
    }
    return end(&call, fmi2OK);
}

/* ------------------------------------------------------------------------------------
 * get / set
 * ------------------------------------------------------------------------------------ */
enum Kind { REAL, INTEGER, BOOLEAN, STRING };
static const char *const GETTERS[] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *const SETTERS[] = {"set_real", "set_integer", "set_boolean", "set_string"};

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr) {
    PyObject *l = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; l && i < nvr; ++i) {
        PyObject *v = PyLong_FromUnsignedLong(vr[i]);
        if (!v) {
            Py_CLEAR(l);
            break;
        }
        PyList_SET_ITEM(l, (Py_ssize_t)i, v);
    }
    return l;
}

static fmi2Status get_values(fmi2Component c, const char *function, enum Kind kind, const fmi2ValueReference vr[],
                             size_t nvr, void *out) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !out) return fail_early(inst, function, "vr or value is NULL");
    Call call;
    if (!begin(&call, inst, function)) return fmi2Error;
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *res = vrs ? call_method(inst, GETTERS[kind], PyTuple_Pack(1, vrs)) : NULL;
    Py_XDECREF(vrs);
    PyObject *seq = res ? PySequence_Fast(res, "the getter did not return a sequence") : NULL;
    PyObject *strings = NULL;
    if (seq && (size_t)PySequence_Fast_GET_SIZE(seq) != nvr)
        PyErr_Format(PyExc_ValueError, "%s returned %zd values for %zu value references", GETTERS[kind],
                     PySequence_Fast_GET_SIZE(seq), nvr);
    else if (seq) {
        if (kind == STRING) strings = PyList_New((Py_ssize_t)nvr);
        for (size_t i = 0; i < nvr && !PyErr_Occurred(); ++i) {
            PyObject *item = PySequence_Fast_GET_ITEM(seq, (Py_ssize_t)i); /* borrowed */
            switch (kind) {
            case REAL: {
                double d = PyFloat_AsDouble(item);
                if (!(d == -1.0 && PyErr_Occurred())) ((fmi2Real *)out)[i] = d;
                break;
            }
            case INTEGER: {
                long v = PyLong_AsLong(item);
                if (v == -1 && PyErr_Occurred()) break;
                if (v < INT_MIN || v > INT_MAX) {
                    PyErr_Format(PyExc_OverflowError, "value %ld of value reference %u does not fit fmi2Integer",
                                 v, vr[i]);
                    break;
                }
                ((fmi2Integer *)out)[i] = (fmi2Integer)v;
                break;
            }
            case BOOLEAN: {
                int b = PyObject_IsTrue(item);
                if (b >= 0) ((fmi2Boolean *)out)[i] = b ? fmi2True : fmi2False;
                break;
            }
            case STRING: {
                if (!strings) break;
                PyObject *s = PyUnicode_Check(item) ? (Py_INCREF(item), item) : PyObject_Str(item);
                PyObject *b = s ? PyUnicode_AsUTF8String(s) : NULL;
                Py_XDECREF(s);
                if (!b) break;
                ((fmi2String *)out)[i] = PyBytes_AS_STRING(b);
                PyList_SET_ITEM(strings, (Py_ssize_t)i, b);
                break;
            }
            }
        }
    }
    if (kind == STRING && strings && !PyErr_Occurred())
        Py_XSETREF(inst->strings, strings); /* keeps the returned char* valid until the next call */
    else
        Py_XDECREF(strings);
    Py_XDECREF(seq);
    Py_XDECREF(res);
    return end(&call, fmi2OK);
}

static fmi2Status set_values(fmi2Component c, const char *function, enum Kind kind, const fmi2ValueReference vr[],
                             size_t nvr, const void *in) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !in) return fail_early(inst, function, "vr or value is NULL");
    Call call;
    if (!begin(&call, inst, function)) return fmi2Error;
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *vals = vrs ? PyList_New((Py_ssize_t)nvr) : NULL;
    for (size_t i = 0; vals && i < nvr; ++i) {
        PyObject *v = NULL;
        switch (kind) {
        case REAL: v = PyFloat_FromDouble(((const fmi2Real *)in)[i]); break;
        case INTEGER: v = PyLong_FromLong(((const fmi2Integer *)in)[i]); break;
        case BOOLEAN: v = PyBool_FromLong(((const fmi2Boolean *)in)[i] != fmi2False); break;
        case STRING: {
            const char *s = ((const fmi2String *)in)[i];
            if (s)
                v = PyUnicode_DecodeUTF8(s, (Py_ssize_t)strlen(s), "strict");
            else
                PyErr_Format(PyExc_ValueError, "string value for value reference %u is NULL", vr[i]);
            break;
        }
        }
        if (!v) {
            Py_CLEAR(vals);
            break;
        }
        PyList_SET_ITEM(vals, (Py_ssize_t)i, v);
    }
    PyObject *res = vals ? call_method(inst, SETTERS[kind], PyTuple_Pack(2, vrs, vals)) : NULL;
    Py_XDECREF(res);
    Py_XDECREF(vals);
    Py_XDECREF(vrs);
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", REAL, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", INTEGER, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", BOOLEAN, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       fmi2String value[]) {
    return get_values(c, "fmi2GetString", STRING, vr, nvr, (void *)value);
}

PYFMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", REAL, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", INTEGER, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", BOOLEAN, vr, nvr, value);
}

PYFMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2String value[]) {
    return set_values(c, "fmi2SetString", STRING, vr, nvr, value);
}

/* ------------------------------------------------------------------------------------
 * FMU state
 * ------------------------------------------------------------------------------------ */

/* store obj (a new reference, stolen) in *FMUstate: in place if it holds a state, else new */
static int put_state(fmi2FMUstate *FMUstate, PyObject *obj) {
    State *st = (State *)*FMUstate;
    if (is_state(st)) {
        Py_SETREF(st->state, obj);
        Py_CLEAR(st->bytes);
        return 1;
    }
    st = (State *)calloc(1, sizeof(State));
    if (!st) {
        Py_DECREF(obj);
        PyErr_NoMemory();
        return 0;
    }
    st->magic = STATE_MAGIC;
    st->state = obj;
    *FMUstate = st;
    return 1;
}

PYFMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (!FMUstate) return fail_early(inst, "fmi2GetFMUstate", "FMUstate is NULL");
    Call call;
    if (!begin(&call, inst, "fmi2GetFMUstate")) return fmi2Error;
    PyObject *obj = call_method(inst, "_get_fmu_state", PyTuple_New(0));
    if (obj) put_state(FMUstate, obj);
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    State *st = (State *)FMUstate;
    if (!is_state(st)) return fail_early(inst, "fmi2SetFMUstate", "not an FMU state of this FMU");
    Call call;
    if (!begin(&call, inst, "fmi2SetFMUstate")) return fmi2Error;
    PyObject *r = call_method(inst, "_set_fmu_state", PyTuple_Pack(1, st->state));
    Py_XDECREF(r);
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    State *st = (State *)*FMUstate;
    if (!is_state(st)) return fail_early(inst, "fmi2FreeFMUstate", "not an FMU state of this FMU");
    if (Py_IsInitialized() && !PYFMI2_FINALIZING()) {
        PyGILState_STATE gil = PyGILState_Ensure();
        Py_CLEAR(st->state);
        Py_CLEAR(st->bytes);
        PyGILState_Release(gil);
    }
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return fmi2OK;
}

/* st->bytes = serialized state (GIL held); 0 with an exception on failure */
static int serialized(Instance *inst, State *st) {
    if (st->bytes) return 1;
    PyObject *sup = support();
    st->bytes = sup ? PyObject_CallMethod(sup, "serialize", "OO", inst->slave, st->state) : NULL;
    if (st->bytes && !PyBytes_Check(st->bytes)) {
        Py_CLEAR(st->bytes);
        PyErr_SetString(PyExc_TypeError, "serialize() did not return bytes");
    }
    return st->bytes != NULL;
}

PYFMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    State *st = (State *)FMUstate;
    if (!is_state(st) || !size) return fail_early(inst, "fmi2SerializedFMUstateSize", "invalid FMU state or size");
    Call call;
    if (!begin(&call, inst, "fmi2SerializedFMUstateSize")) return fmi2Error;
    if (serialized(inst, st)) *size = (size_t)PyBytes_GET_SIZE(st->bytes);
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                               size_t size) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    State *st = (State *)FMUstate;
    if (!is_state(st) || !serializedState)
        return fail_early(inst, "fmi2SerializeFMUstate", "invalid FMU state or buffer");
    Call call;
    if (!begin(&call, inst, "fmi2SerializeFMUstate")) return fmi2Error;
    if (serialized(inst, st)) {
        size_t n = (size_t)PyBytes_GET_SIZE(st->bytes);
        if (size < n)
            PyErr_Format(PyExc_ValueError, "buffer of %zu bytes is too small for the serialized state (%zu bytes)",
                         size, n);
        else
            memcpy(serializedState, PyBytes_AS_STRING(st->bytes), n);
    }
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                                 fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (!FMUstate || (!serializedState && size))
        return fail_early(inst, "fmi2DeSerializeFMUstate", "FMUstate or buffer is NULL");
    Call call;
    if (!begin(&call, inst, "fmi2DeSerializeFMUstate")) return fmi2Error;
    PyObject *sup = support();
    PyObject *obj = sup ? PyObject_CallMethod(sup, "deserialize", "Oy#", inst->slave,
                                              serializedState ? serializedState : "", (Py_ssize_t)size)
                        : NULL;
    if (obj) put_state(FMUstate, obj);
    return end(&call, fmi2OK);
}

PYFMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                      size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                      size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return not_supported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ------------------------------------------------------------------------------------
 * co-simulation
 * ------------------------------------------------------------------------------------ */
PYFMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                     const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_supported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

PYFMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                      const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_supported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

PYFMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                    fmi2Real communicationStepSize,
                                    fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    Call call;
    if (!begin(&call, (Instance *)c, "fmi2DoStep")) return fmi2Error;
    Instance *inst = call.inst;
    fmi2Status status = fmi2OK;
    PyObject *r = call_method(inst, "do_step", Py_BuildValue("(dd)", currentCommunicationPoint, communicationStepSize));
    if (r) {
        int ok = PyObject_IsTrue(r);
        Py_DECREF(r);
        if (ok == 0) status = fmi2Discard;
    }
    status = end(&call, status);
    inst->last_successful_time =
        status == fmi2OK ? currentCommunicationPoint + communicationStepSize : currentCommunicationPoint;
    return status;
}

PYFMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    return not_supported(c, "fmi2CancelStep", "fmi2DoStep is synchronous: there is no pending step");
}

static fmi2Status status_unavailable(fmi2Component c, const char *function, fmi2StatusKind s) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    add_log(inst, fmi2Discard, "logStatusDiscard", "%s: status kind %d is not provided by this FMU", function, (int)s);
    emit_logs(inst);
    return fmi2Discard; /* FMI 2.0: a status the slave cannot provide -> fmi2Discard */
}

PYFMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    return status_unavailable(c, "fmi2GetStatus", s);
}

PYFMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->last_successful_time;
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetRealStatus", s);
}

PYFMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return status_unavailable(c, "fmi2GetIntegerStatus", s);
}

PYFMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (s == fmi2Terminated && value) {
        *value = inst->terminated;
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetBooleanStatus", s);
}

PYFMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return status_unavailable(c, "fmi2GetStringStatus", s);
}
