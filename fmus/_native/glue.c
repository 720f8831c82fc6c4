/*
 * glue.c -- the FMI 2.0 co-simulation interface of dualcrane's native FMUs.
 *
 * Implements all 34 functions of fmi2_functions.h on top of one model that
 * implements the hooks of model_api.h.  See README.md in this folder.
 *
 * No mutable static data: everything lives in the instance (ModelInstance) or in FMU
 * state objects, so instances may be used from several threads at once (one thread
 * per instance at a time, as FMI 2.0 requires).
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_functions.h"
#include "model_api.h"

#define INSTANCE_MAGIC 0x44434e49u /* "DCNI" */
#define STATE_MAGIC 0x44434e53u    /* "DCNS" */
#define STATE_HEADER "dualcrane-native-state 1\n"
#define N_REPR 8

typedef enum {
    MODE_INSTANTIATED = 1,
    MODE_INIT = 2,
    MODE_STEP = 4,
    MODE_TERMINATED = 8,
    MODE_ERROR = 16
} Mode;

/* log categories (the modelDescription's LogCategories) */
enum { CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_ALL, N_CAT };
static const char *const CATEGORY_NAMES[N_CAT] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                                   "logStatusFatal", "logAll"};

struct ModelInstance {
    unsigned int magic;
    char *instance_name;
    char *resource_location;
    char *resource_dir; /* NULL if not a file: URI */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    signed char category_on[N_CAT]; /* -1 unset, 0 off, 1 on */
    int mode;
    double time, start_time, stop_time, tolerance;
    int stop_time_defined, tolerance_defined;
    double last_successful_time;
    int dirty;          /* a set/step/state change since the last update hook */
    const char *fn;     /* FMI function in progress (for messages) */
    void *model;        /* MODEL_HOOKS.size bytes */
    char *repr[N_REPR]; /* rotating buffers of model_repr / model_repr_string */
    int repr_next;
};

/* the object behind an fmi2FMUstate */
typedef struct {
    unsigned int magic;
    int mode;
    double time, last_successful_time;
    void *model;
} GlueState;

struct ModelWriter {
    char *data; /* NULL: only count */
    size_t size, pos;
};

struct ModelReader {
    const char *data;
    size_t size, pos;
};

/* ------------------------------------------------------------------------------- */
/* small helpers                                                                    */
/* ------------------------------------------------------------------------------- */

static char *dup_string(const char *s) {
    size_t n;
    char *d;
    if (!s) s = "";
    n = strlen(s) + 1;
    d = (char *)malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static int is_instance(const ModelInstance *inst) { return inst != NULL && inst->magic == INSTANCE_MAGIC; }

static const char *mode_name(int mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "the instantiated state";
    case MODE_INIT: return "initialization mode";
    case MODE_STEP: return "step mode";
    case MODE_TERMINATED: return "the terminated state";
    case MODE_ERROR: return "the error state";
    default: return "unknown";
    }
}

static const char *type_name(ModelType t) {
    switch (t) {
    case MODEL_REAL: return "a Real";
    case MODEL_INTEGER: return "an Integer";
    case MODEL_BOOLEAN: return "a Boolean";
    default: return "a String";
    }
}

static int category_of(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return CAT_WARNING;
    case fmi2Discard: return CAT_DISCARD;
    case fmi2Error: return CAT_ERROR;
    case fmi2Fatal: return CAT_FATAL;
    default: return CAT_ALL;
    }
}

static int category_enabled(const ModelInstance *inst, int cat, fmi2Status status) {
    int on;
    if (status >= fmi2Error) return 1; /* errors always reach the importer */
    on = inst->logging_on;
    if (inst->category_on[cat] >= 0) on = inst->category_on[cat];
    if (inst->category_on[CAT_ALL] == 1) on = 1;
    return on;
}

/* vsnprintf into a heap buffer */
static char *vformat(const char *fmt, va_list ap) {
    va_list aq;
    int n;
    char *buf;
    va_copy(aq, ap);
    n = vsnprintf(NULL, 0, fmt, aq);
    va_end(aq);
    if (n < 0) return dup_string(fmt);
    buf = (char *)malloc((size_t)n + 1);
    if (!buf) return NULL;
    vsnprintf(buf, (size_t)n + 1, fmt, ap);
    return buf;
}

static char *format(const char *fmt, ...) {
    va_list ap;
    char *s;
    va_start(ap, fmt);
    s = vformat(fmt, ap);
    va_end(ap);
    return s;
}

/* the logger's message is a printf format: double every '%' */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name, fmi2Status status,
                 const char *text) {
    size_t n = 0, i, j;
    char *esc;
    if (!logger) return;
    if (!text) text = "(out of memory while formatting a message)";
    for (i = 0; text[i]; ++i) n += text[i] == '%' ? 2 : 1;
    esc = (char *)malloc(n + 1);
    if (!esc) {
        logger(env, name ? name : "", status, CATEGORY_NAMES[category_of(status)], "%s", text);
        return;
    }
    for (i = 0, j = 0; text[i]; ++i) {
        esc[j++] = text[i];
        if (text[i] == '%') esc[j++] = '%';
    }
    esc[j] = '\0';
    logger(env, name ? name : "", status, CATEGORY_NAMES[category_of(status)], esc);
    free(esc);
}

static void log_text(ModelInstance *inst, fmi2Status status, const char *text) {
    if (!category_enabled(inst, category_of(status), status)) return;
    emit(inst->logger, inst->env, inst->instance_name, status, text);
}

/* a message of the glue itself: "<fmi2Function>: <text>" */
static fmi2Status glue_message(ModelInstance *inst, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    char *body, *text;
    if (!category_enabled(inst, category_of(status), status)) return status;
    va_start(ap, fmt);
    body = vformat(fmt, ap);
    va_end(ap);
    text = format("%s: %s", inst->fn ? inst->fn : "fmi2", body ? body : "?");
    log_text(inst, status, text);
    free(text);
    free(body);
    return status;
}

#define glue_error(inst, ...) glue_message((inst), fmi2Error, __VA_ARGS__)

/* the instance is in one of the modes of mask, else fmi2Error (mode unchanged) */
static int allowed(ModelInstance *inst, const char *fn, int mask) {
    inst->fn = fn;
    if (inst->mode & mask) return 1;
    if (inst->mode == MODE_ERROR)
        glue_error(inst, "not allowed in the error state (after an fmi2Error at t=%s); "
                         "call fmi2Reset, fmi2SetFMUstate or fmi2FreeInstance",
                   model_repr(inst, inst->time));
    else
        glue_error(inst, "not allowed in %s", mode_name(inst->mode));
    return 0;
}

/* a model hook's status: fmi2Error (or worse) -> error state */
static fmi2Status model_status(ModelInstance *inst, fmi2Status st) {
    if (st >= fmi2Error) {
        inst->mode = MODE_ERROR;
        return fmi2Error;
    }
    return st;
}

/* ------------------------------------------------------------------------------- */
/* services for the model (model_api.h)                                             */
/* ------------------------------------------------------------------------------- */

static char *repr_slot(ModelInstance *inst, size_t need) {
    int k = inst->repr_next;
    char *p;
    inst->repr_next = (k + 1) % N_REPR;
    p = (char *)realloc(inst->repr[k], need);
    if (!p) return NULL;
    inst->repr[k] = p;
    return p;
}

/* Python's repr(float): the shortest digit string that reads back as x (David Gay's
 * "shortest" mode; the correctly rounded %.*e of the smallest precision that round
 * trips is that string), fixed notation for 1e-4 <= |x| < 1e16, else d.ddde+XX */
static void repr_double(double x, char *out, size_t cap) {
    char e_buf[40], digits[24];
    int p, nd = 0, exp10, i;
    char *mant, *ep;
    size_t k = 0;
    if (isnan(x)) {
        snprintf(out, cap, "nan");
        return;
    }
    if (isinf(x)) {
        snprintf(out, cap, x < 0 ? "-inf" : "inf");
        return;
    }
    if (x == 0.0) {
        snprintf(out, cap, signbit(x) ? "-0.0" : "0.0");
        return;
    }
    for (p = 1; p <= 17; ++p) {
        snprintf(e_buf, sizeof e_buf, "%.*e", p - 1, x);
        if (strtod(e_buf, NULL) == x) break;
    }
    /* e_buf: [-]d[.ddd]e[+-]XX */
    mant = e_buf;
    if (*mant == '-') {
        out[k++] = '-';
        ++mant;
    }
    ep = strchr(mant, 'e');
    if (!ep) ep = strchr(mant, 'E');
    exp10 = ep ? atoi(ep + 1) : 0;
    for (i = 0; mant + i < (ep ? ep : mant + strlen(mant)); ++i)
        if (mant[i] >= '0' && mant[i] <= '9' && nd < 20) digits[nd++] = mant[i];
    while (nd > 1 && digits[nd - 1] == '0') --nd; /* (never needed for the shortest form) */
    digits[nd] = '\0';
    if (exp10 >= -4 && exp10 < 16) {
        if (exp10 >= 0) {
            for (i = 0; i <= exp10; ++i) out[k++] = i < nd ? digits[i] : '0';
            out[k++] = '.';
            if (nd > exp10 + 1)
                for (i = exp10 + 1; i < nd; ++i) out[k++] = digits[i];
            else
                out[k++] = '0';
        } else {
            out[k++] = '0';
            out[k++] = '.';
            for (i = 0; i < -exp10 - 1; ++i) out[k++] = '0';
            for (i = 0; i < nd; ++i) out[k++] = digits[i];
        }
        out[k] = '\0';
    } else {
        out[k++] = digits[0];
        if (nd > 1) {
            out[k++] = '.';
            for (i = 1; i < nd; ++i) out[k++] = digits[i];
        }
        out[k] = '\0';
        snprintf(out + k, cap - k, "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    }
}

void model_repr_buf(double x, char *buf, size_t cap) {
    char tmp[48];
    if (!buf || cap == 0) return;
    repr_double(x, tmp, sizeof tmp);
    snprintf(buf, cap, "%s", tmp);
}

const char *model_repr(ModelInstance *inst, double x) {
    char *p = repr_slot(inst, 48);
    if (!p) return "?";
    repr_double(x, p, 48);
    return p;
}

const char *model_repr_string(ModelInstance *inst, const char *s) {
    size_t n, i, k = 0;
    char q = '\'', *p;
    if (!s) return "None";
    n = strlen(s);
    if (strchr(s, '\'') && !strchr(s, '"')) q = '"';
    p = repr_slot(inst, 4 * n + 3);
    if (!p) return "?";
    p[k++] = q;
    for (i = 0; i < n; ++i) {
        unsigned char c = (unsigned char)s[i];
        if (c == '\\' || c == (unsigned char)q) {
            p[k++] = '\\';
            p[k++] = (char)c;
        } else if (c == '\n') {
            p[k++] = '\\';
            p[k++] = 'n';
        } else if (c == '\r') {
            p[k++] = '\\';
            p[k++] = 'r';
        } else if (c == '\t') {
            p[k++] = '\\';
            p[k++] = 't';
        } else if (c < 0x20 || c == 0x7f) {
            snprintf(p + k, 5, "\\x%02x", c);
            k += 4;
        } else {
            p[k++] = (char)c;
        }
    }
    p[k++] = q;
    p[k] = '\0';
    return p;
}

/* "<instance> (<modelIdentifier>) at t=<repr(time)>: <message>" (fmuvars._format);
 * time NaN: "... at initialization: ..." (fmuvars' time=None) */
static void model_vlog_at(ModelInstance *inst, fmi2Status status, double time, const char *fmt, va_list ap) {
    char *body, *text, where[64];
    if (!category_enabled(inst, category_of(status), status)) return;
    body = vformat(fmt, ap);
    if (isnan(time))
        snprintf(where, sizeof where, "initialization");
    else
        snprintf(where, sizeof where, "t=%s", model_repr(inst, time));
    text = format("%s (%s) at %s: %s", inst->instance_name, MODEL_IDENTIFIER_STRING, where, body ? body : "?");
    log_text(inst, status, text);
    free(text);
    free(body);
}

static void model_vlog(ModelInstance *inst, fmi2Status status, const char *fmt, va_list ap) {
    model_vlog_at(inst, status, inst->time, fmt, ap);
}

fmi2Status model_error_at(ModelInstance *inst, double time, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog_at(inst, fmi2Error, time, fmt, ap);
    va_end(ap);
    return fmi2Error;
}

fmi2Status model_discard_at(ModelInstance *inst, double time, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog_at(inst, fmi2Discard, time, fmt, ap);
    va_end(ap);
    return fmi2Discard;
}

fmi2Status model_warning_at(ModelInstance *inst, double time, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog_at(inst, fmi2Warning, time, fmt, ap);
    va_end(ap);
    return fmi2Warning;
}

void model_log_at(ModelInstance *inst, fmi2Status status, double time, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog_at(inst, status, time, fmt, ap);
    va_end(ap);
}

fmi2Status model_error(ModelInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog(inst, fmi2Error, fmt, ap);
    va_end(ap);
    return fmi2Error;
}

fmi2Status model_discard(ModelInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog(inst, fmi2Discard, fmt, ap);
    va_end(ap);
    return fmi2Discard;
}

fmi2Status model_warning(ModelInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog(inst, fmi2Warning, fmt, ap);
    va_end(ap);
    return fmi2Warning;
}

void model_log(ModelInstance *inst, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    model_vlog(inst, status, fmt, ap);
    va_end(ap);
}

double model_time(const ModelInstance *inst) { return inst->time; }
double model_start_time(const ModelInstance *inst) { return inst->start_time; }
int model_stop_time_defined(const ModelInstance *inst) { return inst->stop_time_defined; }
double model_stop_time(const ModelInstance *inst) { return inst->stop_time; }
int model_tolerance_defined(const ModelInstance *inst) { return inst->tolerance_defined; }
double model_tolerance(const ModelInstance *inst) { return inst->tolerance; }
const char *model_instance_name(const ModelInstance *inst) { return inst->instance_name; }
const char *model_resource_location(const ModelInstance *inst) { return inst->resource_location; }
const char *model_resource_dir(const ModelInstance *inst) { return inst->resource_dir; }

int model_write(ModelWriter *out, const void *data, size_t n) {
    if (out->data) {
        if (out->pos + n > out->size) return -1;
        if (n) memcpy(out->data + out->pos, data, n);
    }
    out->pos += n;
    return 0;
}

int model_read(ModelReader *in, void *data, size_t n) {
    if (n > in->size - in->pos) return -1;
    if (n) memcpy(data, in->data + in->pos, n);
    in->pos += n;
    return 0;
}

/* ------------------------------------------------------------------------------- */
/* variables                                                                        */
/* ------------------------------------------------------------------------------- */

static void *field(void *m, const ModelBinding *b) { return (char *)m + b->offset; }

static const ModelVariable *variable(fmi2ValueReference vr) {
    if (vr >= MODEL_VARIABLE_COUNT || !MODEL_VARIABLES[vr].name) return NULL;
    return &MODEL_VARIABLES[vr];
}

/* the binding table agrees with the generated variable table */
static int check_bindings(char *msg, size_t cap) {
    unsigned int vr;
    if (MODEL_HOOKS.size == 0 || !MODEL_HOOKS.exit_init || !MODEL_HOOKS.do_step)
        return snprintf(msg, cap, "MODEL_HOOKS needs size, exit_init and do_step"), 1;
    {
        int n = (MODEL_HOOKS.copy != NULL) + (MODEL_HOOKS.release != NULL) + (MODEL_HOOKS.serialize != NULL) +
                (MODEL_HOOKS.deserialize != NULL);
        if (n != 0 && n != 4)
            return snprintf(msg, cap, "MODEL_HOOKS: copy, release, serialize, deserialize must be all set or all NULL"), 1;
    }
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelVariable *v = &MODEL_VARIABLES[vr];
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (!v->name) continue;
        if (!b->name || strcmp(b->name, v->name) != 0 || b->type != v->type) goto bad;
        if (b->offset == MODEL_CUSTOM) continue;
        if (b->offset < 0 || (size_t)b->offset + b->size > MODEL_HOOKS.size) goto bad;
        switch (b->type) {
        case MODEL_REAL:
            if (b->size != sizeof(double)) goto bad;
            break;
        case MODEL_INTEGER:
        case MODEL_BOOLEAN:
            if (b->size != sizeof(int)) goto bad;
            break;
        case MODEL_STRING:
            if (b->size != sizeof(char *)) goto bad;
            break;
        }
    }
    return 0;
bad:
    snprintf(msg, cap, "the binding of variable '%s' (value reference %u) does not match the modelDescription "
             "(missing, other name or type, or field size)", MODEL_VARIABLES[vr].name, vr);
    return 1;
}

/* store a value without mode checks (start values, fmi2Set*) */
static fmi2Status store(ModelInstance *inst, fmi2ValueReference vr, const void *value) {
    const ModelBinding *b = &MODEL_BINDINGS[vr];
    void *m = inst->model;
    if (b->offset == MODEL_CUSTOM) {
        switch (b->type) {
        case MODEL_REAL:
            if (!MODEL_HOOKS.set_real) break;
            return MODEL_HOOKS.set_real(inst, m, vr, *(const fmi2Real *)value);
        case MODEL_INTEGER:
            if (!MODEL_HOOKS.set_integer) break;
            return MODEL_HOOKS.set_integer(inst, m, vr, *(const fmi2Integer *)value);
        case MODEL_BOOLEAN:
            if (!MODEL_HOOKS.set_boolean) break;
            return MODEL_HOOKS.set_boolean(inst, m, vr, *(const fmi2Boolean *)value ? fmi2True : fmi2False);
        case MODEL_STRING:
            if (!MODEL_HOOKS.set_string) break;
            return MODEL_HOOKS.set_string(inst, m, vr, *(const fmi2String *)value);
        }
        return glue_error(inst, "variable '%s' cannot be set (no set hook)", b->name);
    }
    switch (b->type) {
    case MODEL_REAL: memcpy(field(m, b), value, sizeof(double)); break;
    case MODEL_INTEGER: memcpy(field(m, b), value, sizeof(int)); break;
    case MODEL_BOOLEAN: {
        int v = *(const fmi2Boolean *)value ? 1 : 0;
        memcpy(field(m, b), &v, sizeof(int));
        break;
    }
    case MODEL_STRING: {
        char **slot = (char **)field(m, b);
        char *s = dup_string(*(const fmi2String *)value);
        if (!s) return glue_error(inst, "out of memory setting '%s'", b->name);
        free(*slot);
        *slot = s;
        break;
    }
    }
    return fmi2OK;
}

static fmi2Status fetch(ModelInstance *inst, fmi2ValueReference vr, void *value) {
    const ModelBinding *b = &MODEL_BINDINGS[vr];
    void *m = inst->model;
    if (b->offset == MODEL_CUSTOM) {
        switch (b->type) {
        case MODEL_REAL:
            if (!MODEL_HOOKS.get_real) break;
            return MODEL_HOOKS.get_real(inst, m, vr, (fmi2Real *)value);
        case MODEL_INTEGER:
            if (!MODEL_HOOKS.get_integer) break;
            return MODEL_HOOKS.get_integer(inst, m, vr, (fmi2Integer *)value);
        case MODEL_BOOLEAN:
            if (!MODEL_HOOKS.get_boolean) break;
            return MODEL_HOOKS.get_boolean(inst, m, vr, (fmi2Boolean *)value);
        case MODEL_STRING:
            if (!MODEL_HOOKS.get_string) break;
            return MODEL_HOOKS.get_string(inst, m, vr, (fmi2String *)value);
        }
        return glue_error(inst, "variable '%s' cannot be read (no get hook)", b->name);
    }
    switch (b->type) {
    case MODEL_REAL: memcpy(value, field(m, b), sizeof(double)); break;
    case MODEL_INTEGER: memcpy(value, field(m, b), sizeof(int)); break;
    case MODEL_BOOLEAN: {
        int v;
        memcpy(&v, field(m, b), sizeof(int));
        *(fmi2Boolean *)value = v ? fmi2True : fmi2False;
        break;
    }
    case MODEL_STRING: {
        char *s;
        memcpy(&s, field(m, b), sizeof(char *));
        *(fmi2String *)value = s ? s : "";
        break;
    }
    }
    return fmi2OK;
}

fmi2Status model_check_parameter(ModelInstance *inst, fmi2ValueReference vr, int ok, const char *requirement) {
    const ModelVariable *v = variable(vr);
    const char *text = "?";
    union {
        fmi2Real r;
        fmi2Integer i;
        fmi2Boolean b;
        fmi2String s;
    } value;
    char ibuf[32];
    if (ok) return fmi2OK;
    if (!v) return model_error(inst, "parameter with value reference %u is invalid: must be %s", vr, requirement);
    if (fetch(inst, vr, &value) <= fmi2Warning) {
        switch (v->type) {
        case MODEL_REAL: text = model_repr(inst, value.r); break;
        case MODEL_INTEGER:
            snprintf(ibuf, sizeof ibuf, "%d", value.i);
            text = ibuf;
            break;
        case MODEL_BOOLEAN: text = value.b ? "True" : "False"; break;
        case MODEL_STRING: text = model_repr_string(inst, value.s); break;
        }
    }
    return model_error(inst, "parameter '%s' = %s is invalid: must be %s", v->name, text, requirement);
}

fmi2Status model_check_finite_inputs(ModelInstance *inst, const fmi2ValueReference vrs[], size_t n,
                                     const char *what) {
    size_t i, len = 0;
    char *list = NULL;
    fmi2Status st;
    for (i = 0; i < n; ++i) {
        const ModelVariable *v = variable(vrs[i]);
        fmi2Real x = 0.0;
        if (!v || v->type != MODEL_REAL) continue;
        if (fetch(inst, vrs[i], &x) > fmi2Warning) continue;
        if (!isfinite(x)) {
            const char *r = model_repr(inst, x);
            size_t add = strlen(v->name) + strlen(r) + 3;
            char *p = (char *)realloc(list, len + add + 1);
            if (!p) break;
            list = p;
            len += (size_t)sprintf(list + len, "%s%s=%s", len ? ", " : "", v->name, r);
        }
    }
    if (!list) return fmi2OK;
    st = model_error(inst, "input(s) not finite: %s; %s", list, what ? what : "step not taken");
    free(list);
    return st;
}

/* ------------------------------------------------------------------------------- */
/* the model struct: init, copy, release                                            */
/* ------------------------------------------------------------------------------- */

static void release_model(ModelInstance *inst, void *m) {
    unsigned int vr;
    if (!m) return;
    if (MODEL_HOOKS.release) MODEL_HOOKS.release(inst, m);
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM) {
            char **slot = (char **)field(m, b);
            free(*slot);
            *slot = NULL;
        }
    }
}

/* dst (uninitialized memory of MODEL_HOOKS.size bytes) := deep copy of src */
static fmi2Status copy_model(ModelInstance *inst, void *dst, const void *src) {
    unsigned int vr, k;
    memcpy(dst, src, MODEL_HOOKS.size);
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM) {
            char **slot = (char **)field(dst, b);
            char *s = dup_string(*slot);
            if (!s) {
                for (k = 0; k < vr; ++k) { /* undo the copies made so far */
                    const ModelBinding *c = &MODEL_BINDINGS[k];
                    if (MODEL_VARIABLES[k].name && c->type == MODEL_STRING && c->offset != MODEL_CUSTOM)
                        free(*(char **)field(dst, c));
                }
                return glue_error(inst, "out of memory copying the model state");
            }
            *slot = s;
        }
    }
    if (MODEL_HOOKS.copy) {
        fmi2Status st = MODEL_HOOKS.copy(inst, dst, src);
        if (st > fmi2Warning) {
            for (k = 0; k < MODEL_VARIABLE_COUNT; ++k) {
                const ModelBinding *c = &MODEL_BINDINGS[k];
                if (MODEL_VARIABLES[k].name && c->type == MODEL_STRING && c->offset != MODEL_CUSTOM)
                    free(*(char **)field(dst, c));
            }
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* zero the struct, the init hook, the start values */
static fmi2Status init_model(ModelInstance *inst) {
    unsigned int vr;
    fmi2Status st = fmi2OK, s;
    memset(inst->model, 0, MODEL_HOOKS.size);
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) { /* strings: never NULL */
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM) {
            char *e = dup_string("");
            if (!e) return glue_error(inst, "out of memory");
            *(char **)field(inst->model, b) = e;
        }
    }
    if (MODEL_HOOKS.init) {
        s = MODEL_HOOKS.init(inst, inst->model);
        if (s > st) st = s;
        if (st >= fmi2Error) return fmi2Error;
    }
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelVariable *v = &MODEL_VARIABLES[vr];
        if (!v->name || !v->has_start) continue;
        switch (v->type) {
        case MODEL_REAL: s = store(inst, vr, &v->start_real); break;
        case MODEL_INTEGER:
        case MODEL_BOOLEAN: s = store(inst, vr, &v->start_int); break;
        default: {
            fmi2String str = v->start_string ? v->start_string : "";
            s = store(inst, vr, &str);
            break;
        }
        }
        if (s > st) st = s;
        if (st >= fmi2Error) return fmi2Error;
    }
    inst->dirty = 1;
    return st;
}

/* ------------------------------------------------------------------------------- */
/* resource location                                                                */
/* ------------------------------------------------------------------------------- */

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* file:///path, file:/path, file://localhost/path (%XX decoded); NULL otherwise */
static char *uri_to_dir(const char *uri) {
    const char *p;
    char *out, *q;
    size_t n;
    if (!uri || strncmp(uri, "file:", 5) != 0) return NULL;
    p = uri + 5;
    if (strncmp(p, "///", 3) == 0)
        p += 2;
    else if (strncmp(p, "//localhost/", 12) == 0)
        p += 11;
    else if (strncmp(p, "//", 2) == 0)
        return NULL; /* a remote host */
#if defined(_WIN32)
    /* file:///C:/dir -> C:/dir */
    if (p[0] == '/' && p[1] && p[2] == ':') ++p;
#endif
    n = strlen(p);
    out = (char *)malloc(n + 1);
    if (!out) return NULL;
    for (q = out; *p; ++p) {
        if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            *q++ = (char)(hexval(p[1]) * 16 + hexval(p[2]));
            p += 2;
        } else {
            *q++ = *p;
        }
    }
    *q = '\0';
    n = strlen(out);
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\')) out[--n] = '\0';
    return out;
}

/* ------------------------------------------------------------------------------- */
/* inquire, logging                                                                 */
/* ------------------------------------------------------------------------------- */

FMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]) {
    ModelInstance *inst = (ModelInstance *)c;
    size_t i;
    int k;
    fmi2Status st = fmi2OK;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2SetDebugLogging";
    if (nCategories == 0) {
        inst->logging_on = loggingOn != fmi2False;
        for (k = 0; k < N_CAT; ++k) inst->category_on[k] = -1;
        return fmi2OK;
    }
    if (!categories) return glue_error(inst, "categories is NULL");
    for (i = 0; i < nCategories; ++i) {
        for (k = 0; k < N_CAT; ++k)
            if (categories[i] && strcmp(categories[i], CATEGORY_NAMES[k]) == 0) break;
        if (k == N_CAT) {
            st = glue_error(inst, "unknown log category '%s'", categories[i] ? categories[i] : "(null)");
            continue;
        }
        inst->category_on[k] = loggingOn != fmi2False ? 1 : 0;
    }
    return st;
}

/* ------------------------------------------------------------------------------- */
/* creation and destruction                                                         */
/* ------------------------------------------------------------------------------- */

static void free_instance(ModelInstance *inst) {
    int k;
    if (inst->model) {
        release_model(inst, inst->model);
        free(inst->model);
    }
    for (k = 0; k < N_REPR; ++k) free(inst->repr[k]);
    free(inst->instance_name);
    free(inst->resource_location);
    free(inst->resource_dir);
    inst->magic = 0;
    free(inst);
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    char badmsg[512];
    ModelInstance *inst;
    char *msg;
    int k;
    (void)visible;
    if (fmuType != fmi2CoSimulation) {
        msg = format("fmi2Instantiate: %s is a co-simulation FMU (fmuType must be fmi2CoSimulation)",
                     MODEL_IDENTIFIER_STRING);
        emit(logger, env, name, fmi2Error, msg);
        free(msg);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID_STRING) != 0) {
        msg = format("fmi2Instantiate: GUID '%s' does not match %s's '%s'", fmuGUID ? fmuGUID : "(null)",
                     MODEL_IDENTIFIER_STRING, MODEL_GUID_STRING);
        emit(logger, env, name, fmi2Error, msg);
        free(msg);
        return NULL;
    }
    if (check_bindings(badmsg, sizeof badmsg)) {
        msg = format("fmi2Instantiate: %s: %s", MODEL_IDENTIFIER_STRING, badmsg);
        emit(logger, env, name, fmi2Fatal, msg);
        free(msg);
        return NULL;
    }
    inst = (ModelInstance *)calloc(1, sizeof *inst);
    if (!inst) {
        emit(logger, env, name, fmi2Fatal, "fmi2Instantiate: out of memory");
        return NULL;
    }
    inst->magic = INSTANCE_MAGIC;
    inst->logger = logger;
    inst->env = env;
    inst->logging_on = loggingOn != fmi2False;
    for (k = 0; k < N_CAT; ++k) inst->category_on[k] = -1;
    inst->instance_name = dup_string(name);
    inst->resource_location = dup_string(fmuResourceLocation ? fmuResourceLocation : "");
    inst->resource_dir = uri_to_dir(fmuResourceLocation);
    inst->model = calloc(1, MODEL_HOOKS.size);
    inst->mode = MODE_INSTANTIATED;
    inst->fn = "fmi2Instantiate";
    if (!inst->instance_name || !inst->resource_location || !inst->model) {
        emit(logger, env, name, fmi2Fatal, "fmi2Instantiate: out of memory");
        free_instance(inst);
        return NULL;
    }
    if (init_model(inst) >= fmi2Error) {
        emit(logger, env, name, fmi2Fatal, "fmi2Instantiate: the model could not be initialized");
        free_instance(inst);
        return NULL;
    }
    return inst;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return;
    free_instance(inst);
}

/* ------------------------------------------------------------------------------- */
/* initialization, termination, reset                                               */
/* ------------------------------------------------------------------------------- */

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) return glue_error(inst, "startTime = %s is not finite", model_repr(inst, startTime));
    inst->tolerance_defined = toleranceDefined != fmi2False;
    inst->tolerance = tolerance;
    inst->start_time = startTime;
    inst->stop_time_defined = stopTimeDefined != fmi2False;
    inst->stop_time = stopTime;
    inst->time = startTime;
    inst->last_successful_time = startTime;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st = fmi2OK;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    if (MODEL_HOOKS.enter_init) st = model_status(inst, MODEL_HOOKS.enter_init(inst, inst->model));
    if (st <= fmi2Warning) inst->mode = MODE_INIT;
    inst->dirty = 1;
    return st;
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2ExitInitializationMode", MODE_INIT)) return fmi2Error;
    inst->time = inst->start_time;
    st = model_status(inst, MODEL_HOOKS.exit_init(inst, inst->model));
    if (st == fmi2Discard) st = model_status(inst, fmi2Error); /* no retry: a parameter problem */
    if (st <= fmi2Warning) {
        inst->mode = MODE_STEP;
        inst->last_successful_time = inst->time;
    }
    inst->dirty = 1;
    return st;
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st = fmi2OK;
    if (!is_instance(inst)) return fmi2Error;
    /* also accepted in the error state: hosts call it on their way out */
    if (!allowed(inst, "fmi2Terminate", MODE_INIT | MODE_STEP | MODE_ERROR)) return fmi2Error;
    if (MODEL_HOOKS.terminate && inst->mode != MODE_ERROR) {
        st = MODEL_HOOKS.terminate(inst, inst->model);
        if (st >= fmi2Error) {
            inst->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    inst->mode = MODE_TERMINATED;
    return st;
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2Reset";
    release_model(inst, inst->model);
    inst->mode = MODE_INSTANTIATED;
    inst->time = inst->start_time = inst->last_successful_time = 0.0;
    inst->stop_time = inst->tolerance = 0.0;
    inst->stop_time_defined = inst->tolerance_defined = 0;
    if (init_model(inst) >= fmi2Error) {
        inst->mode = MODE_ERROR;
        return glue_error(inst, "the model could not be initialized");
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------------------- */
/* variable access                                                                  */
/* ------------------------------------------------------------------------------- */

#define ANY_MODE (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

static fmi2Status get_values(fmi2Component c, const char *fn, ModelType type, const fmi2ValueReference vr[],
                             size_t nvr, void *values, size_t elem) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st = fmi2OK, s;
    size_t i;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, fn, ANY_MODE)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) return glue_error(inst, "vr or value is NULL");
    for (i = 0; i < nvr; ++i) {
        const ModelVariable *v = variable(vr[i]);
        if (!v || v->type != type) return glue_error(inst, "value reference %u is not %s variable", vr[i], type_name(type));
    }
    if (inst->dirty && MODEL_HOOKS.update && inst->mode != MODE_ERROR) {
        s = MODEL_HOOKS.update(inst, inst->model);
        if (s >= fmi2Error) return model_status(inst, s);
        if (s > st) st = s;
        inst->dirty = 0;
    }
    for (i = 0; i < nvr; ++i) {
        s = fetch(inst, vr[i], (char *)values + i * elem);
        if (s >= fmi2Error) return fmi2Error;
        if (s > st) st = s;
    }
    return st;
}

static fmi2Status set_values(fmi2Component c, const char *fn, ModelType type, const fmi2ValueReference vr[],
                             size_t nvr, const void *values, size_t elem) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st = fmi2OK, s;
    size_t i;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, fn, MODE_INSTANTIATED | MODE_INIT | MODE_STEP)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) return glue_error(inst, "vr or value is NULL");
    for (i = 0; i < nvr; ++i) {
        const ModelVariable *v = variable(vr[i]);
        int ok_modes = 0;
        if (!v || v->type != type)
            return glue_error(inst, "value reference %u is not %s variable", vr[i], type_name(type));
        if (v->causality == MODEL_PARAMETER && v->variability == MODEL_FIXED)
            ok_modes = MODE_INSTANTIATED | MODE_INIT;
        else if (v->causality == MODEL_PARAMETER && v->variability == MODEL_TUNABLE)
            ok_modes = MODE_INSTANTIATED | MODE_INIT | MODE_STEP;
        else if (v->causality == MODEL_INPUT)
            ok_modes = MODE_INSTANTIATED | MODE_INIT | MODE_STEP;
        if (!(inst->mode & ok_modes)) {
            if (ok_modes)
                return glue_error(inst, "variable '%s' (fixed parameter) cannot be set in %s", v->name,
                                  mode_name(inst->mode));
            return glue_error(inst, "variable '%s' cannot be set (it is not a parameter or input)", v->name);
        }
    }
    inst->dirty = 1;
    for (i = 0; i < nvr; ++i) {
        s = store(inst, vr[i], (const char *)values + i * elem);
        if (s >= fmi2Error) return model_status(inst, s);
        if (s > st) st = s;
    }
    return st;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", MODEL_REAL, vr, nvr, value, sizeof(fmi2Real));
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", MODEL_INTEGER, vr, nvr, value, sizeof(fmi2Integer));
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", MODEL_BOOLEAN, vr, nvr, value, sizeof(fmi2Boolean));
}

FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]) {
    return get_values(c, "fmi2GetString", MODEL_STRING, vr, nvr, value, sizeof(fmi2String));
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", MODEL_REAL, vr, nvr, value, sizeof(fmi2Real));
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", MODEL_INTEGER, vr, nvr, value, sizeof(fmi2Integer));
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", MODEL_BOOLEAN, vr, nvr, value, sizeof(fmi2Boolean));
}

FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {
    ModelInstance *inst = (ModelInstance *)c;
    size_t i;
    if (is_instance(inst) && value)
        for (i = 0; i < nvr; ++i)
            if (!value[i]) {
                inst->fn = "fmi2SetString";
                return glue_error(inst, "value[%u] is NULL", (unsigned)i);
            }
    return set_values(c, "fmi2SetString", MODEL_STRING, vr, nvr, value, sizeof(fmi2String));
}

/* ------------------------------------------------------------------------------- */
/* FMU state                                                                        */
/* ------------------------------------------------------------------------------- */

static GlueState *as_state(const ModelInstance *inst, fmi2FMUstate s) {
    GlueState *gs = (GlueState *)s;
    (void)inst;
    return (gs && gs->magic == STATE_MAGIC) ? gs : NULL;
}

static void free_state(ModelInstance *inst, GlueState *gs) {
    if (!gs) return;
    if (gs->model) {
        release_model(inst, gs->model);
        free(gs->model);
    }
    gs->magic = 0;
    free(gs);
}

static GlueState *new_state(ModelInstance *inst) {
    GlueState *gs = (GlueState *)calloc(1, sizeof *gs);
    if (!gs) return NULL;
    gs->model = malloc(MODEL_HOOKS.size);
    if (!gs->model) {
        free(gs);
        return NULL;
    }
    (void)inst;
    gs->magic = STATE_MAGIC;
    return gs;
}

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *inst = (ModelInstance *)c;
    GlueState *gs;
    void *copy;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2GetFMUstate", ANY_MODE)) return fmi2Error;
    if (!FMUstate) return glue_error(inst, "FMUstate is NULL");
    copy = malloc(MODEL_HOOKS.size);
    if (!copy) return glue_error(inst, "out of memory");
    if (copy_model(inst, copy, inst->model) > fmi2Warning) {
        free(copy);
        return fmi2Error;
    }
    gs = *FMUstate ? as_state(inst, *FMUstate) : NULL;
    if (*FMUstate && !gs) {
        release_model(inst, copy);
        free(copy);
        return glue_error(inst, "*FMUstate is not an FMU state of this FMU");
    }
    if (gs) { /* update in place */
        release_model(inst, gs->model);
        free(gs->model);
    } else {
        gs = (GlueState *)calloc(1, sizeof *gs);
        if (!gs) {
            release_model(inst, copy);
            free(copy);
            return glue_error(inst, "out of memory");
        }
        gs->magic = STATE_MAGIC;
    }
    gs->model = copy;
    gs->mode = inst->mode;
    gs->time = inst->time;
    gs->last_successful_time = inst->last_successful_time;
    *FMUstate = gs;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ModelInstance *inst = (ModelInstance *)c;
    GlueState *gs;
    void *copy;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2SetFMUstate", ANY_MODE)) return fmi2Error;
    gs = as_state(inst, FMUstate);
    if (!gs) return glue_error(inst, "FMUstate is not an FMU state of this FMU");
    copy = malloc(MODEL_HOOKS.size);
    if (!copy) return glue_error(inst, "out of memory");
    if (copy_model(inst, copy, gs->model) > fmi2Warning) {
        free(copy);
        return fmi2Error;
    }
    release_model(inst, inst->model);
    free(inst->model);
    inst->model = copy;
    inst->mode = gs->mode;
    inst->time = gs->time;
    inst->last_successful_time = gs->last_successful_time;
    inst->dirty = 1;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *inst = (ModelInstance *)c;
    GlueState *gs;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2FreeFMUstate";
    if (!FMUstate || !*FMUstate) return fmi2OK;
    gs = as_state(inst, *FMUstate);
    if (!gs) return glue_error(inst, "FMUstate is not an FMU state of this FMU");
    free_state(inst, gs);
    *FMUstate = NULL;
    return fmi2OK;
}

/* layout: STATE_HEADER, u32 len + modelIdentifier, u32 len + GUID, u64 struct size,
 * i32 mode, f64 time, f64 last successful time, the struct bytes, per glue-managed
 * string (in value-reference order) u64 len + bytes, then the model's own data */
static fmi2Status write_state(ModelInstance *inst, const GlueState *gs, ModelWriter *w) {
    uint32_t n32;
    uint64_t n64;
    int32_t mode = gs->mode;
    unsigned int vr;
    model_write(w, STATE_HEADER, strlen(STATE_HEADER));
    n32 = (uint32_t)strlen(MODEL_IDENTIFIER_STRING);
    model_write(w, &n32, sizeof n32);
    model_write(w, MODEL_IDENTIFIER_STRING, n32);
    n32 = (uint32_t)strlen(MODEL_GUID_STRING);
    model_write(w, &n32, sizeof n32);
    model_write(w, MODEL_GUID_STRING, n32);
    n64 = (uint64_t)MODEL_HOOKS.size;
    model_write(w, &n64, sizeof n64);
    model_write(w, &mode, sizeof mode);
    model_write(w, &gs->time, sizeof gs->time);
    model_write(w, &gs->last_successful_time, sizeof gs->last_successful_time);
    model_write(w, gs->model, MODEL_HOOKS.size);
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM) {
            const char *s = *(char *const *)field(gs->model, b);
            if (!s) s = "";
            n64 = (uint64_t)strlen(s);
            model_write(w, &n64, sizeof n64);
            model_write(w, s, (size_t)n64);
        }
    }
    if (MODEL_HOOKS.serialize) {
        fmi2Status st = MODEL_HOOKS.serialize(inst, gs->model, w);
        if (st > fmi2Warning) return fmi2Error;
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ModelInstance *inst = (ModelInstance *)c;
    GlueState *gs;
    ModelWriter w = {NULL, 0, 0};
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2SerializedFMUstateSize";
    gs = as_state(inst, FMUstate);
    if (!gs) return glue_error(inst, "FMUstate is not an FMU state of this FMU");
    if (!size) return glue_error(inst, "size is NULL");
    if (write_state(inst, gs, &w) > fmi2Warning) return fmi2Error;
    *size = w.pos;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size) {
    ModelInstance *inst = (ModelInstance *)c;
    GlueState *gs;
    ModelWriter count = {NULL, 0, 0}, w;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2SerializeFMUstate";
    gs = as_state(inst, FMUstate);
    if (!gs) return glue_error(inst, "FMUstate is not an FMU state of this FMU");
    if (!serializedState) return glue_error(inst, "serializedState is NULL");
    if (write_state(inst, gs, &count) > fmi2Warning) return fmi2Error;
    if (size < count.pos)
        return glue_error(inst, "size %lu is too small (fmi2SerializedFMUstateSize: %lu)", (unsigned long)size,
                          (unsigned long)count.pos);
    w.data = serializedState;
    w.size = size;
    w.pos = 0;
    if (write_state(inst, gs, &w) > fmi2Warning) return fmi2Error;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    ModelInstance *inst = (ModelInstance *)c;
    ModelReader r;
    GlueState *gs, *old;
    char head[sizeof STATE_HEADER];
    char id[256], guid[256];
    uint32_t n32;
    uint64_t n64;
    int32_t mode;
    unsigned int vr, k;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2DeSerializeFMUstate";
    if (!serializedState || !FMUstate) return glue_error(inst, "serializedState or FMUstate is NULL");
    old = *FMUstate ? as_state(inst, *FMUstate) : NULL;
    if (*FMUstate && !old) return glue_error(inst, "*FMUstate is not an FMU state of this FMU");
    r.data = serializedState;
    r.size = size;
    r.pos = 0;
    if (model_read(&r, head, strlen(STATE_HEADER)) || memcmp(head, STATE_HEADER, strlen(STATE_HEADER)) != 0)
        return glue_error(inst, "not a serialized state of a dualcrane native FMU");
    if (model_read(&r, &n32, sizeof n32) || n32 >= sizeof id || model_read(&r, id, n32))
        return glue_error(inst, "malformed serialized state");
    id[n32] = '\0';
    if (strcmp(id, MODEL_IDENTIFIER_STRING) != 0)
        return glue_error(inst, "the serialized state is one of %s, not of %s", id, MODEL_IDENTIFIER_STRING);
    if (model_read(&r, &n32, sizeof n32) || n32 >= sizeof guid || model_read(&r, guid, n32))
        return glue_error(inst, "malformed serialized state");
    guid[n32] = '\0';
    if (strcmp(guid, MODEL_GUID_STRING) != 0)
        return glue_error(inst, "the serialized state is one of another build of %s (GUID %s, not %s)", id, guid,
                          MODEL_GUID_STRING);
    if (model_read(&r, &n64, sizeof n64) || n64 != (uint64_t)MODEL_HOOKS.size)
        return glue_error(inst, "the serialized state has another model layout (struct size)");
    gs = new_state(inst);
    if (!gs) return glue_error(inst, "out of memory");
    if (model_read(&r, &mode, sizeof mode) || model_read(&r, &gs->time, sizeof gs->time) ||
        model_read(&r, &gs->last_successful_time, sizeof gs->last_successful_time) ||
        model_read(&r, gs->model, MODEL_HOOKS.size)) {
        free(gs->model);
        free(gs);
        return glue_error(inst, "truncated serialized state");
    }
    gs->mode = mode;
    if (!(mode == MODE_INSTANTIATED || mode == MODE_INIT || mode == MODE_STEP || mode == MODE_TERMINATED ||
          mode == MODE_ERROR)) {
        free(gs->model);
        free(gs);
        return glue_error(inst, "malformed serialized state (mode)");
    }
    /* the string pointers in the struct bytes are stale: NULL them, then read */
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM)
            *(char **)field(gs->model, b) = NULL;
    }
    for (vr = 0; vr < MODEL_VARIABLE_COUNT; ++vr) {
        const ModelBinding *b = &MODEL_BINDINGS[vr];
        if (MODEL_VARIABLES[vr].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM) {
            char *s;
            if (model_read(&r, &n64, sizeof n64) || n64 > (uint64_t)(r.size - r.pos)) goto malformed;
            s = (char *)malloc((size_t)n64 + 1);
            if (!s) goto malformed;
            model_read(&r, s, (size_t)n64);
            s[n64] = '\0';
            *(char **)field(gs->model, b) = s;
        }
    }
    if (MODEL_HOOKS.deserialize) {
        if (MODEL_HOOKS.deserialize(inst, gs->model, &r) > fmi2Warning) goto malformed_model;
    }
    if (r.pos != r.size) {
        if (MODEL_HOOKS.release) MODEL_HOOKS.release(inst, gs->model);
        goto malformed;
    }
    if (old) free_state(inst, old);
    *FMUstate = gs;
    return fmi2OK;
malformed_model:
    for (k = 0; k < MODEL_VARIABLE_COUNT; ++k) {
        const ModelBinding *b = &MODEL_BINDINGS[k];
        if (MODEL_VARIABLES[k].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM)
            free(*(char **)field(gs->model, b));
    }
    free(gs->model);
    free(gs);
    return glue_error(inst, "malformed serialized state (model data)");
malformed:
    for (k = 0; k < MODEL_VARIABLE_COUNT; ++k) {
        const ModelBinding *b = &MODEL_BINDINGS[k];
        if (MODEL_VARIABLES[k].name && b->type == MODEL_STRING && b->offset != MODEL_CUSTOM)
            free(*(char **)field(gs->model, b));
    }
    free(gs->model);
    free(gs);
    return glue_error(inst, "malformed serialized state");
}

/* ------------------------------------------------------------------------------- */
/* not supported                                                                    */
/* ------------------------------------------------------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *fn) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = fn;
    return glue_error(inst, "not supported by %s", MODEL_IDENTIFIER_STRING);
}

FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep");
}

/* ------------------------------------------------------------------------------- */
/* co-simulation                                                                    */
/* ------------------------------------------------------------------------------- */

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    ModelInstance *inst = (ModelInstance *)c;
    fmi2Status st;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (!is_instance(inst)) return fmi2Error;
    if (!allowed(inst, "fmi2DoStep", MODE_STEP)) return fmi2Error;
    inst->time = currentCommunicationPoint;
    inst->dirty = 1;
    st = model_status(inst, MODEL_HOOKS.do_step(inst, inst->model, currentCommunicationPoint, communicationStepSize));
    if (st <= fmi2Warning) {
        inst->time = currentCommunicationPoint + communicationStepSize;
        inst->last_successful_time = inst->time;
    } else if (st == fmi2Discard) {
        inst->last_successful_time = currentCommunicationPoint;
    }
    return st;
}

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ModelInstance *inst = (ModelInstance *)c;
    (void)s, (void)value;
    if (!is_instance(inst)) return fmi2Error;
    return fmi2Discard; /* fmi2DoStep is synchronous: no pending status */
}

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2GetRealStatus";
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    if (!value) return glue_error(inst, "value is NULL");
    *value = inst->last_successful_time;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ModelInstance *inst = (ModelInstance *)c;
    (void)s, (void)value;
    if (!is_instance(inst)) return fmi2Error;
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ModelInstance *inst = (ModelInstance *)c;
    if (!is_instance(inst)) return fmi2Error;
    inst->fn = "fmi2GetBooleanStatus";
    if (s != fmi2Terminated) return fmi2Discard;
    if (!value) return glue_error(inst, "value is NULL");
    *value = fmi2False; /* the models never ask to end the simulation */
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ModelInstance *inst = (ModelInstance *)c;
    (void)s, (void)value;
    if (!is_instance(inst)) return fmi2Error;
    return fmi2Discard;
}
