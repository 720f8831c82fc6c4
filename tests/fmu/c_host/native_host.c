/*
 * native_host.c -- a plain C FMI 2.0 co-simulation importer for the native FMUs
 * (tests/fmu/test_native.py).  It extends host.c (the Python flavour's host): typed
 * parameters, per-step inputs and step sizes from a file, several instances of one FMU
 * stepped one after the other, interleaved step by step, or each in its own thread.
 *
 * Each instance k runs exactly what tests/fmu/native_helpers.drive does through fmpy:
 *   fmi2Instantiate("chost<k>"), fmi2SetupExperiment(T0), fmi2EnterInitializationMode,
 *   set the -p/-i/-b/-s parameters, set the inputs of step 0, read the -o outputs ("init"),
 *   fmi2ExitInitializationMode, read ("exit"), then per step j: set the inputs of step j,
 *   read ("pre"), fmi2DoStep(t_j, h_j), read ("post"); fmi2Terminate, fmi2FreeInstance.
 * A call returning more than fmi2Warning ends that instance's run ("status" line).
 *
 * The results are buffered per instance and printed at the end, instance by instance:
 *   init <k> <v1> <v2> ...          exit <k> ...
 *   pre <k> <j> <v1> ...            post <k> <j> <v1> ...        (%.17g: exact round trip)
 *   status <k> <function> <code>    log <k> <status> <category> <message>
 * and, on request, "env <number of environment variables>" (-E) and one
 * "map <path>" line per shared object mapped into the process (-M, Linux /proc/self/maps).
 *
 * usage: native_host BINARY RESOURCE_URI GUID T0 -U FILE [-U FILE ...] [-n N]
 *                    [-m serial|interleaved|threads] [-l] [-E] [-M]
 *                    [-p VR=REAL] [-i VR=INT] [-b VR=0|1] [-s VR=TEXT] [-o VR] ...
 *   -U  inputs file: line 1 the input value references separated by blanks ("-": none),
 *       then one line per step: the step size and the input values (strtod).  Instance k
 *       reads file k modulo the number of files.
 *   -n  number of instances (default 1)       -l  loggingOn = fmi2True
 * Exit code 0 after complete runs (also when a call failed: see the status lines).
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*InstantiateF)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                      fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstanceF)(fmi2Component);
typedef fmi2Status (*SetupF)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*ModeF)(fmi2Component);
typedef fmi2Status (*GetRealF)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetRealF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*SetIntF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*SetStringF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *);
typedef fmi2Status (*DoStepF)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

typedef struct {
    InstantiateF instantiate;
    FreeInstanceF freeInstance;
    SetupF setup;
    ModeF enter, exitInit, terminate;
    GetRealF getReal;
    SetRealF setReal;
    SetIntF setInteger, setBoolean;
    SetStringF setString;
    DoStepF doStep;
} Api;

typedef struct {
    char kind;
    fmi2ValueReference vr;
    const char *text;
} Arg;

typedef struct {
    size_t nin, nsteps;
    fmi2ValueReference *vr;
    double *h;      /* [nsteps] */
    double *values; /* [nsteps][nin] */
} Inputs;

typedef struct {
    char *buf;
    size_t len, cap;
} Text;

typedef struct {
    int k;
    const Api *api;
    const char *uri, *guid;
    double t0;
    int logging;
    const Arg *args;
    int nargs;
    const fmi2ValueReference *outs;
    size_t nout;
    const Inputs *in;
    /* run state */
    fmi2Component c;
    fmi2CallbackFunctions cb;
    double t;
    size_t step; /* next step */
    int done;
    Text out;
    pthread_barrier_t *barrier;
} Instance;

static void text_add(Text *t, const char *fmt, ...) {
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(t->buf ? t->buf + t->len : NULL, t->buf ? t->cap - t->len : 0, fmt, ap);
        va_end(ap);
        if (n < 0) return;
        if (t->buf && t->len + (size_t)n < t->cap) {
            t->len += (size_t)n;
            return;
        }
        size_t cap = (t->cap ? t->cap : 4096);
        while (cap < t->len + (size_t)n + 1) cap *= 2;
        char *b = realloc(t->buf, cap);
        if (!b) {
            fprintf(stderr, "out of memory\n");
            exit(3);
        }
        t->buf = b;
        t->cap = cap;
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    Instance *inst = env;
    char buf[4096];
    va_list ap;
    (void)name;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap); /* the message is a printf format (FMI 2.0) */
    va_end(ap);
    for (char *p = buf; *p; ++p)
        if (*p == '\n') *p = ' ';
    text_add(&inst->out, "log %d %d %s %s\n", inst->k, (int)status, category ? category : "", buf);
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("error dlsym %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static int check(Instance *inst, const char *fn, fmi2Status s) {
    if (s != fmi2OK) text_add(&inst->out, "status %d %s %d\n", inst->k, fn, (int)s);
    return s > fmi2Warning;
}

static int read_outputs(Instance *inst, const char *label, long j) {
    double vals[512];
    if (inst->nout && check(inst, "fmi2GetReal", inst->api->getReal(inst->c, inst->outs, inst->nout, vals))) return 1;
    if (j < 0)
        text_add(&inst->out, "%s %d", label, inst->k);
    else
        text_add(&inst->out, "%s %d %ld", label, inst->k, j);
    for (size_t i = 0; i < inst->nout; ++i) text_add(&inst->out, " %.17g", vals[i]);
    text_add(&inst->out, "\n");
    return 0;
}

static int set_inputs(Instance *inst, size_t j) {
    if (!inst->in->nin) return 0;
    return check(inst, "fmi2SetReal",
                 inst->api->setReal(inst->c, inst->in->vr, inst->in->nin, inst->in->values + j * inst->in->nin));
}

static void finish(Instance *inst) {
    if (inst->c) {
        if (!inst->done) check(inst, "fmi2Terminate", inst->api->terminate(inst->c));
        inst->api->freeInstance(inst->c);
        inst->c = NULL;
    }
    inst->done = 1;
}

/* instantiate .. exit initialization; 0 on success */
static int start(Instance *inst) {
    const Api *api = inst->api;
    char name[64];
    snprintf(name, sizeof name, "chost%d", inst->k);
    inst->cb.logger = logger;
    inst->cb.allocateMemory = calloc;
    inst->cb.freeMemory = free;
    inst->cb.stepFinished = NULL;
    inst->cb.componentEnvironment = inst;
    inst->c = api->instantiate(name, fmi2CoSimulation, inst->guid, inst->uri, &inst->cb, 0, inst->logging);
    if (!inst->c) {
        text_add(&inst->out, "status %d fmi2Instantiate NULL\n", inst->k);
        inst->done = 1;
        return 1;
    }
    if (check(inst, "fmi2SetupExperiment", api->setup(inst->c, 0, 0.0, inst->t0, 0, 0.0))) return 1;
    if (check(inst, "fmi2EnterInitializationMode", api->enter(inst->c))) return 1;
    for (int i = 0; i < inst->nargs; ++i) {
        const Arg *a = &inst->args[i];
        fmi2ValueReference vr = a->vr;
        if (a->kind == 'p') {
            fmi2Real v = strtod(a->text, NULL);
            if (check(inst, "fmi2SetReal", api->setReal(inst->c, &vr, 1, &v))) return 1;
        } else if (a->kind == 'i') {
            fmi2Integer v = atoi(a->text);
            if (check(inst, "fmi2SetInteger", api->setInteger(inst->c, &vr, 1, &v))) return 1;
        } else if (a->kind == 'b') {
            fmi2Boolean v = atoi(a->text) != 0;
            if (check(inst, "fmi2SetBoolean", api->setBoolean(inst->c, &vr, 1, &v))) return 1;
        } else if (a->kind == 's') {
            fmi2String v = a->text;
            if (check(inst, "fmi2SetString", api->setString(inst->c, &vr, 1, &v))) return 1;
        }
    }
    if (inst->in->nsteps && set_inputs(inst, 0)) return 1;
    if (read_outputs(inst, "init", -1)) return 1;
    if (check(inst, "fmi2ExitInitializationMode", api->exitInit(inst->c))) return 1;
    if (read_outputs(inst, "exit", -1)) return 1;
    inst->t = inst->t0;
    inst->step = 0;
    return 0;
}

/* one step; 1 when the run is over (complete or failed) */
static int step(Instance *inst) {
    size_t j = inst->step;
    if (j >= inst->in->nsteps) return 1;
    double h = inst->in->h[j];
    if (set_inputs(inst, j)) return 1;
    if (read_outputs(inst, "pre", (long)j)) return 1;
    if (check(inst, "fmi2DoStep", inst->api->doStep(inst->c, inst->t, h, 1))) return 1;
    inst->t += h;
    if (read_outputs(inst, "post", (long)j)) return 1;
    inst->step = j + 1;
    return inst->step >= inst->in->nsteps;
}

/* the whole run of one instance; its time is t0 + h_0 + ... + h_{j-1}, summed left to right
   like numpy.cumsum in native_helpers.make_case */
static void run_alone(Instance *inst) {
    if (start(inst) == 0)
        while (!step(inst)) {
        }
    finish(inst);
}

static void *thread_main(void *p) {
    Instance *inst = p;
    pthread_barrier_wait(inst->barrier); /* all threads start together */
    run_alone(inst);
    return NULL;
}

static int read_inputs(const char *path, Inputs *in) {
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        return 1;
    }
    size_t cap = 1 << 16, len = 0;
    char *text = malloc(cap);
    size_t n;
    while ((n = fread(text + len, 1, cap - len - 1, f)) > 0) {
        len += n;
        if (len + 1 >= cap) text = realloc(text, cap *= 2);
    }
    fclose(f);
    text[len] = 0;
    char *save = NULL, *line = strtok_r(text, "\n", &save);
    if (!line) return 1;
    in->vr = malloc(512 * sizeof *in->vr);
    in->nin = 0;
    if (strcmp(line, "-") != 0) {
        char *s2 = NULL;
        for (char *tok = strtok_r(line, " ", &s2); tok; tok = strtok_r(NULL, " ", &s2))
            in->vr[in->nin++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    }
    size_t rows = 0, rcap = 1024;
    in->h = malloc(rcap * sizeof(double));
    in->values = malloc(rcap * (in->nin ? in->nin : 1) * sizeof(double));
    while ((line = strtok_r(NULL, "\n", &save))) {
        if (rows == rcap) {
            rcap *= 2;
            in->h = realloc(in->h, rcap * sizeof(double));
            in->values = realloc(in->values, rcap * (in->nin ? in->nin : 1) * sizeof(double));
        }
        char *p = line, *end;
        in->h[rows] = strtod(p, &end);
        p = end;
        for (size_t i = 0; i < in->nin; ++i) {
            in->values[rows * in->nin + i] = strtod(p, &end);
            if (end == p) {
                fprintf(stderr, "%s: line %zu: %zu values expected\n", path, rows + 2, in->nin + 1);
                return 1;
            }
            p = end;
        }
        rows++;
    }
    in->nsteps = rows;
    free(text);
    return 0;
}

static void print_maps(void) {
    FILE *f = fopen("/proc/self/maps", "r");
    char line[4096], last[4096] = "";
    if (!f) {
        printf("map (no /proc/self/maps)\n");
        return;
    }
    while (fgets(line, sizeof line, f)) {
        char *path = strchr(line, '/');
        if (!path || !strstr(path, ".so")) continue;
        path[strcspn(path, "\n")] = 0;
        if (strcmp(path, last) != 0) printf("map %s\n", path);
        snprintf(last, sizeof last, "%s", path);
    }
    fclose(f);
}

extern char **environ;

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID T0 -U FILE [options]\n", argv[0]);
        return 1;
    }
    static Arg args[2048];
    static fmi2ValueReference outs[512];
    const char *files[64];
    int nargs = 0, nfiles = 0, logging = 0, ninst = 1, want_env = 0, want_maps = 0;
    size_t nout = 0;
    const char *mode = "serial";
    for (int i = 5; i < argc; ++i) {
        const char *a = argv[i];
        if (strcmp(a, "-l") == 0) {
            logging = 1;
        } else if (strcmp(a, "-E") == 0) {
            want_env = 1;
        } else if (strcmp(a, "-M") == 0) {
            want_maps = 1;
        } else if (strcmp(a, "-n") == 0 && i + 1 < argc) {
            ninst = atoi(argv[++i]);
        } else if (strcmp(a, "-m") == 0 && i + 1 < argc) {
            mode = argv[++i];
        } else if (strcmp(a, "-U") == 0 && i + 1 < argc && nfiles < 64) {
            files[nfiles++] = argv[++i];
        } else if (strcmp(a, "-o") == 0 && i + 1 < argc && nout < 512) {
            outs[nout++] = (fmi2ValueReference)strtoul(argv[++i], NULL, 10);
        } else if (a[0] == '-' && a[1] && strchr("pibs", a[1]) && !a[2] && i + 1 < argc && nargs < 2048) {
            char *spec = argv[++i];
            char *eq = strchr(spec, '=');
            args[nargs].kind = a[1];
            args[nargs].vr = (fmi2ValueReference)strtoul(spec, NULL, 10);
            args[nargs].text = eq ? eq + 1 : "";
            nargs++;
        } else {
            fprintf(stderr, "bad argument %s\n", a);
            return 1;
        }
    }
    if (!nfiles || ninst < 1 || ninst > 256) {
        fprintf(stderr, "need -U FILE and 1 <= -n <= 256\n");
        return 1;
    }
    if (want_env) {
        int n = 0;
        for (char **e = environ; e && *e; ++e) n++;
        printf("env %d\n", n);
    }
    Inputs inputs[64];
    for (int f = 0; f < nfiles; ++f)
        if (read_inputs(files[f], &inputs[f])) return 1;

    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("error dlopen: %s\n", dlerror());
        return 2;
    }
    Api api;
    api.instantiate = (InstantiateF)sym(lib, "fmi2Instantiate");
    api.freeInstance = (FreeInstanceF)sym(lib, "fmi2FreeInstance");
    api.setup = (SetupF)sym(lib, "fmi2SetupExperiment");
    api.enter = (ModeF)sym(lib, "fmi2EnterInitializationMode");
    api.exitInit = (ModeF)sym(lib, "fmi2ExitInitializationMode");
    api.terminate = (ModeF)sym(lib, "fmi2Terminate");
    api.getReal = (GetRealF)sym(lib, "fmi2GetReal");
    api.setReal = (SetRealF)sym(lib, "fmi2SetReal");
    api.setInteger = (SetIntF)sym(lib, "fmi2SetInteger");
    api.setBoolean = (SetIntF)sym(lib, "fmi2SetBoolean");
    api.setString = (SetStringF)sym(lib, "fmi2SetString");
    api.doStep = (DoStepF)sym(lib, "fmi2DoStep");
    if (want_maps) print_maps();

    Instance *inst = calloc((size_t)ninst, sizeof *inst);
    pthread_barrier_t barrier;
    for (int k = 0; k < ninst; ++k) {
        inst[k].k = k;
        inst[k].api = &api;
        inst[k].uri = argv[2];
        inst[k].guid = argv[3];
        inst[k].t0 = strtod(argv[4], NULL);
        inst[k].logging = logging;
        inst[k].args = args;
        inst[k].nargs = nargs;
        inst[k].outs = outs;
        inst[k].nout = nout;
        inst[k].in = &inputs[k % nfiles];
        inst[k].barrier = &barrier;
    }
    if (strcmp(mode, "serial") == 0) {
        for (int k = 0; k < ninst; ++k) run_alone(&inst[k]);
    } else if (strcmp(mode, "interleaved") == 0) {
        for (int k = 0; k < ninst; ++k)
            if (start(&inst[k])) finish(&inst[k]);
        for (int active = 1; active;) {
            active = 0;
            for (int k = 0; k < ninst; ++k) {
                if (inst[k].done) continue;
                if (step(&inst[k]))
                    finish(&inst[k]);
                else
                    active = 1;
            }
        }
    } else if (strcmp(mode, "threads") == 0) {
        pthread_t *th = calloc((size_t)ninst, sizeof *th);
        pthread_barrier_init(&barrier, NULL, (unsigned)ninst);
        for (int k = 0; k < ninst; ++k)
            if (pthread_create(&th[k], NULL, thread_main, &inst[k]) != 0) {
                fprintf(stderr, "pthread_create failed\n");
                return 3;
            }
        for (int k = 0; k < ninst; ++k) pthread_join(th[k], NULL);
        pthread_barrier_destroy(&barrier);
        free(th);
    } else {
        fprintf(stderr, "unknown mode %s\n", mode);
        return 1;
    }
    for (int k = 0; k < ninst; ++k) {
        if (inst[k].out.len) fwrite(inst[k].out.buf, 1, inst[k].out.len, stdout);
        free(inst[k].out.buf);
    }
    free(inst);
    dlclose(lib);
    printf("done\n");
    fflush(stdout);
    return 0;
}
