/*
 * host.c -- a minimal FMI 2.0 co-simulation importer in plain C (tests/fmu/test_wrapper.py).
 *
 * It dlopen()s an FMU's binary with RTLD_NOW | RTLD_LOCAL (no LD_PRELOAD, no PYTHONPATH
 * needed), runs
 *   fmi2Instantiate, fmi2SetupExperiment(t0), fmi2EnterInitializationMode, set -p/-b/-s
 *   values, fmi2ExitInitializationMode, N x (set -u values, fmi2DoStep(t, h)),
 *   fmi2Terminate, fmi2FreeInstance
 * and prints the -o outputs after initialization and after every step:
 *   init <v1> <v2> ...
 *   step <k> <t+h> <v1> <v2> ...
 * (%.17g: round trip), every non-OK status as "status <function> <code>", and every log
 * message as "log <status> <category> <message formatted with vsnprintf>".
 *
 * usage: host BINARY RESOURCE_URI GUID T0 H NSTEPS [-l] [-c CYCLES] [-p VR=REAL] [-b VR=0|1]
 *             [-s VR=TEXT] [-u VR=REAL] [-o VR] ...
 *   -l  loggingOn = fmi2True      -c  repeat dlopen..dlclose CYCLES times (default 1)
 * Exit code 0 after a complete run (also when a call failed: see the status lines).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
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
typedef fmi2Status (*RealF)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetRealF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*SetBoolF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
typedef fmi2Status (*SetStringF)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *);
typedef fmi2Status (*DoStepF)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    (void)env, (void)name;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap); /* the message is a printf format (FMI 2.0) */
    va_end(ap);
    for (char *p = buf; *p; ++p)
        if (*p == '\n') *p = ' ';
    printf("log %d %s %s\n", (int)status, category ? category : "", buf);
}

typedef struct {
    char kind;
    fmi2ValueReference vr;
    const char *text;
} Arg;

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("error dlsym %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

#define CHECK(fn, call)                                                                                              \
    do {                                                                                                             \
        fmi2Status s_ = (call);                                                                                      \
        if (s_ != fmi2OK) {                                                                                          \
            printf("status %s %d\n", fn, (int)s_);                                                                   \
            if (s_ > fmi2Warning) goto done;                                                                         \
        }                                                                                                            \
    } while (0)

static int run(const char *binary, const char *uri, const char *guid, double t0, double h, int nsteps, int logging,
               Arg *args, int nargs) {
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("error dlopen: %s\n", dlerror());
        return 2;
    }
    InstantiateF instantiate = (InstantiateF)sym(lib, "fmi2Instantiate");
    FreeInstanceF freeInstance = (FreeInstanceF)sym(lib, "fmi2FreeInstance");
    SetupF setup = (SetupF)sym(lib, "fmi2SetupExperiment");
    ModeF enter = (ModeF)sym(lib, "fmi2EnterInitializationMode");
    ModeF exitInit = (ModeF)sym(lib, "fmi2ExitInitializationMode");
    ModeF terminate = (ModeF)sym(lib, "fmi2Terminate");
    RealF getReal = (RealF)sym(lib, "fmi2GetReal");
    SetRealF setReal = (SetRealF)sym(lib, "fmi2SetReal");
    SetBoolF setBoolean = (SetBoolF)sym(lib, "fmi2SetBoolean");
    SetStringF setString = (SetStringF)sym(lib, "fmi2SetString");
    DoStepF doStep = (DoStepF)sym(lib, "fmi2DoStep");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("chost", fmi2CoSimulation, guid, uri, &cb, 0, logging);
    if (!c) {
        printf("status fmi2Instantiate NULL\n");
        dlclose(lib);
        return 0;
    }
    fmi2ValueReference outs[256];
    fmi2Real vals[256];
    size_t nout = 0;
    for (int i = 0; i < nargs; ++i)
        if (args[i].kind == 'o') outs[nout++] = args[i].vr;

    CHECK("fmi2SetupExperiment", setup(c, 0, 0.0, t0, 0, 0.0));
    CHECK("fmi2EnterInitializationMode", enter(c));
    for (int i = 0; i < nargs; ++i) {
        fmi2ValueReference vr = args[i].vr;
        if (args[i].kind == 'p') {
            fmi2Real v = strtod(args[i].text, NULL);
            CHECK("fmi2SetReal", setReal(c, &vr, 1, &v));
        } else if (args[i].kind == 'b') {
            fmi2Boolean b = atoi(args[i].text) != 0;
            CHECK("fmi2SetBoolean", setBoolean(c, &vr, 1, &b));
        } else if (args[i].kind == 's') {
            fmi2String s = args[i].text;
            CHECK("fmi2SetString", setString(c, &vr, 1, &s));
        }
    }
    CHECK("fmi2ExitInitializationMode", exitInit(c));
    if (nout) CHECK("fmi2GetReal", getReal(c, outs, nout, vals));
    printf("init");
    for (size_t j = 0; j < nout; ++j) printf(" %.17g", vals[j]);
    printf("\n");
    for (int k = 0; k < nsteps; ++k) {
        double t = t0 + k * h;
        for (int i = 0; i < nargs; ++i)
            if (args[i].kind == 'u') {
                fmi2ValueReference vr = args[i].vr;
                fmi2Real v = strtod(args[i].text, NULL);
                CHECK("fmi2SetReal", setReal(c, &vr, 1, &v));
            }
        CHECK("fmi2DoStep", doStep(c, t, h, 1));
        if (nout) CHECK("fmi2GetReal", getReal(c, outs, nout, vals));
        printf("step %d %.17g", k, t + h);
        for (size_t j = 0; j < nout; ++j) printf(" %.17g", vals[j]);
        printf("\n");
    }
    CHECK("fmi2Terminate", terminate(c));
done:
    freeInstance(c);
    dlclose(lib);
    fflush(stdout);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID T0 H NSTEPS [options]\n", argv[0]);
        return 1;
    }
    Arg args[512];
    int nargs = 0, logging = 0, cycles = 1;
    for (int i = 7; i < argc; ++i) {
        if (strcmp(argv[i], "-l") == 0) {
            logging = 1;
        } else if (strcmp(argv[i], "-c") == 0 && i + 1 < argc) {
            cycles = atoi(argv[++i]);
        } else if (argv[i][0] == '-' && strchr("pbsuo", argv[i][1]) && argv[i][1] && i + 1 < argc && nargs < 512) {
            char kind = argv[i][1];
            char *spec = argv[++i];
            char *eq = strchr(spec, '=');
            args[nargs].kind = kind;
            args[nargs].vr = (fmi2ValueReference)strtoul(spec, NULL, 10);
            args[nargs].text = eq ? eq + 1 : "";
            nargs++;
        } else {
            fprintf(stderr, "bad argument %s\n", argv[i]);
            return 1;
        }
    }
    for (int k = 0; k < cycles; ++k) {
        printf("cycle %d\n", k);
        int rc = run(argv[1], argv[2], argv[3], atof(argv[4]), atof(argv[5]), atoi(argv[6]), logging, args, nargs);
        if (rc) return rc;
    }
    printf("done\n");
    return 0;
}
