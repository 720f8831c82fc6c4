/*
 * model_api.h -- the model hook API of dualcrane's native (C99) FMUs.
 *
 * One native FMU = glue.c (this folder: all 34 FMI 2.0 co-simulation functions, the
 * instance, callbacks, logging, mode/state machine, error state, FMU state copy and
 * serialization) + one model (fmus/<name>/native/ *.c) that implements the hooks
 * declared here + two files GENERATED at build time from the Python flavour's
 * modelDescription.xml (model_vars.h / model_vars.c: value references, types,
 * causality, variability, start values), so that the native FMU has exactly the same
 * variables.  See README.md next to this file for a complete example.
 *
 * What a model provides (in its own .c file):
 *
 *   #include "model_api.h"
 *   #include "model_vars.h"            generated: VR_<name>, MODEL_N_VR, ...
 *
 *   typedef struct { double bandwidth, rate_command, x[3]; char *mode; ... } Model;
 *   #define MODEL_STRUCT Model          (before the BIND_* macros)
 *
 *   const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {     one entry per variable
 *       BIND_REAL(bandwidth, bandwidth),                    FMI variable, struct field
 *       BIND_REAL(position, x[0]),
 *       BIND_STRING(mode, mode),                           field is char *, glue-managed
 *       BIND_CUSTOM(acceleration, MODEL_REAL),             value through get_/set_ hooks
 *   };
 *   const ModelHooks MODEL_HOOKS = { .size = sizeof(Model), .exit_init = my_exit_init,
 *                                    .do_step = my_do_step, ... };
 *
 * Rules
 *   - The model state is ONE struct, allocated (zeroed) by the glue per instance.  No
 *     mutable static/global data anywhere (instances may run in parallel threads).
 *   - If the struct holds nothing but plain values (and glue-managed strings), the
 *     glue copies it with memcpy for fmi2Get/SetFMUstate and writes its bytes for
 *     serialization.  A model that owns heap memory (tables) sets the hooks copy,
 *     release, serialize and deserialize.
 *   - Start values: after `init` the glue applies every start value of the
 *     modelDescription through the bindings (so defaults are exactly the XML's).
 *   - Every value reference of the modelDescription must be bound exactly once.  The
 *     build fails otherwise (the generator scans the model sources for BIND_* and
 *     compares with the XML), and fmi2Instantiate re-checks the table (NULL + fatal
 *     message if a slot is empty or has the wrong name/type).
 *   - Setting a variable is checked by the glue against causality/variability (FMI
 *     2.0): fixed parameters only before fmi2ExitInitializationMode, tunable
 *     parameters and inputs until fmi2Terminate, never outputs/calculated parameters.
 *   - A hook that returns fmi2Error (use model_error: it logs and returns fmi2Error)
 *     makes the FMI call return fmi2Error and puts the instance into the error state
 *     (only get*, fmi2GetStatus*, fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate,
 *     fmi2Terminate, fmi2Reset, fmi2FreeInstance remain allowed).  fmi2Discard (model_discard) leaves
 *     the instance usable: the importer may retry with a smaller step.
 *
 * This header is stable: additions only (announced to the model authors); no changes.
 */
#ifndef DUALCRANE_MODEL_API_H
#define DUALCRANE_MODEL_API_H

#include <stddef.h>

#include "fmi2_types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* the instance: owned by glue.c, opaque to models (use the accessors below) */
typedef struct ModelInstance ModelInstance;

typedef enum { MODEL_REAL, MODEL_INTEGER, MODEL_BOOLEAN, MODEL_STRING } ModelType;
typedef enum {
    MODEL_PARAMETER,
    MODEL_CALCULATED_PARAMETER,
    MODEL_INPUT,
    MODEL_OUTPUT,
    MODEL_LOCAL,
    MODEL_INDEPENDENT
} ModelCausality;
typedef enum { MODEL_CONSTANT, MODEL_FIXED, MODEL_TUNABLE, MODEL_DISCRETE, MODEL_CONTINUOUS } ModelVariability;

/* one variable of the modelDescription: the generated table MODEL_VARIABLES[MODEL_N_VR]
 * (model_vars.c), indexed by value reference */
typedef struct {
    const char *name;          /* NULL: no variable has this value reference */
    ModelType type;
    ModelCausality causality;
    ModelVariability variability;
    int has_start;
    double start_real;         /* Real start */
    int start_int;             /* Integer / Boolean start */
    const char *start_string;  /* String start */
} ModelVariable;

/* one binding of the model: MODEL_BINDINGS[MODEL_N_VR], indexed by value reference */
typedef struct {
    const char *name;  /* the FMI variable name (checked against the XML) */
    ModelType type;
    long offset;       /* byte offset of the field in MODEL_STRUCT, or MODEL_CUSTOM */
    size_t size;       /* sizeof the field (checked against the type) */
} ModelBinding;

#define MODEL_CUSTOM (-1L)

#define MODEL_FIELD_SIZE_(field) sizeof(((MODEL_STRUCT *)0)->field)
/* field: double */
#define BIND_REAL(var, field) \
    [VR_##var] = {#var, MODEL_REAL, (long)offsetof(MODEL_STRUCT, field), MODEL_FIELD_SIZE_(field)}
/* field: int (fmi2Integer) */
#define BIND_INTEGER(var, field) \
    [VR_##var] = {#var, MODEL_INTEGER, (long)offsetof(MODEL_STRUCT, field), MODEL_FIELD_SIZE_(field)}
/* field: int (fmi2Boolean, 0 or 1; the glue stores any nonzero value as 1) */
#define BIND_BOOLEAN(var, field) \
    [VR_##var] = {#var, MODEL_BOOLEAN, (long)offsetof(MODEL_STRUCT, field), MODEL_FIELD_SIZE_(field)}
/* field: char * owned by the glue: always a valid NUL-terminated heap string after
 * instantiation (start value or ""), replaced by fmi2SetString, freed, copied into FMU
 * states and serialized by the glue.  The model reads it, never frees or assigns it. */
#define BIND_STRING(var, field) \
    [VR_##var] = {#var, MODEL_STRING, (long)offsetof(MODEL_STRUCT, field), MODEL_FIELD_SIZE_(field)}
/* value through the model's get_<type>/set_<type> hooks (type: MODEL_REAL, ...) */
#define BIND_CUSTOM(var, type) [VR_##var] = {#var, type, MODEL_CUSTOM, 0}

/* writer/reader of the serialized model part (serialize/deserialize hooks) */
typedef struct ModelWriter ModelWriter;
typedef struct ModelReader ModelReader;

/* The hooks.  m is the model struct of this instance.  A hook returns fmi2OK,
 * fmi2Warning, fmi2Discard (do_step only) or fmi2Error (via model_error). */
typedef struct {
    size_t size; /* sizeof(MODEL_STRUCT); required */

    /* optional: after the struct is zeroed (fmi2Instantiate, fmi2Reset), before the
     * glue applies the start values */
    fmi2Status (*init)(ModelInstance *inst, void *m);
    /* optional: fmi2EnterInitializationMode */
    fmi2Status (*enter_init)(ModelInstance *inst, void *m);
    /* required: fmi2ExitInitializationMode -- parameter checks (model_check_parameter),
     * derived data, the state at the start time (model_time(inst)) */
    fmi2Status (*exit_init)(ModelInstance *inst, void *m);
    /* required: fmi2DoStep from t over h (model_time(inst) == t).  The glue advances
     * its time to t + h after fmi2OK/fmi2Warning. */
    fmi2Status (*do_step)(ModelInstance *inst, void *m, double t, double h);
    /* optional: fmi2Terminate */
    fmi2Status (*terminate)(ModelInstance *inst, void *m);
    /* optional: called before any fmi2Get* when something may have changed since the
     * last call (a set, exit_init, do_step, FMU state restore, reset): compute outputs
     * that depend on inputs/parameters (e.g. in initialization mode) */
    fmi2Status (*update)(ModelInstance *inst, void *m);

    /* optional: values of BIND_CUSTOM variables */
    fmi2Status (*get_real)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Real *value);
    fmi2Status (*set_real)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Real value);
    fmi2Status (*get_integer)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Integer *value);
    fmi2Status (*set_integer)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Integer value);
    fmi2Status (*get_boolean)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Boolean *value);
    fmi2Status (*set_boolean)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2Boolean value);
    /* *value must stay valid until the next call into the instance */
    fmi2Status (*get_string)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2String *value);
    fmi2Status (*set_string)(ModelInstance *inst, void *m, fmi2ValueReference vr, fmi2String value);

    /* optional, only for models that own heap memory (all four, or none):
     * copy: dst already holds a byte copy of src (glue-managed strings deep-copied);
     *       replace dst's model-owned pointers by deep copies (free nothing).
     * release: free the model-owned heap memory of m (not m itself, not the strings).
     * serialize: append the model-owned heap data of m with model_write (the struct
     *       bytes and the strings are written by the glue).
     * deserialize: m holds the struct bytes of the serialized state (its model-owned
     *       pointers are stale: overwrite them, free nothing); read back what serialize
     *       wrote with model_read.  Return fmi2Error (model_error) on malformed data. */
    fmi2Status (*copy)(ModelInstance *inst, void *dst, const void *src);
    void (*release)(ModelInstance *inst, void *m);
    fmi2Status (*serialize)(ModelInstance *inst, const void *m, ModelWriter *out);
    fmi2Status (*deserialize)(ModelInstance *inst, void *m, ModelReader *in);
} ModelHooks;

/* ---- what the model defines ---------------------------------------------------- */
extern const ModelHooks MODEL_HOOKS;
extern const ModelBinding MODEL_BINDINGS[]; /* [MODEL_N_VR] */

/* ---- what the generated model_vars.c defines ----------------------------------- */
extern const ModelVariable MODEL_VARIABLES[]; /* [MODEL_N_VR] */
extern const unsigned int MODEL_VARIABLE_COUNT; /* == MODEL_N_VR */
extern const char MODEL_IDENTIFIER_STRING[];    /* modelIdentifier */
extern const char MODEL_GUID_STRING[];          /* guid of the modelDescription */

/* ---- services of the glue for the model ----------------------------------------- */

/* Log "<instance> (<modelIdentifier>) at t=<time>: <message>" (printf-style fmt) with
 * status fmi2Error (category logStatusError; always reaches the logger) and return
 * fmi2Error: `return model_error(inst, "parameter 'x' ...");`.  <time> is
 * model_time(inst) formatted like Python's repr (the Python flavour's text). */
fmi2Status model_error(ModelInstance *inst, const char *fmt, ...);
/* the same with fmi2Discard (category logStatusDiscard; only logged when logging is on) */
fmi2Status model_discard(ModelInstance *inst, const char *fmt, ...);
/* the same with fmi2Warning (category logStatusWarning) */
fmi2Status model_warning(ModelInstance *inst, const char *fmt, ...);
/* log only (any status; formatted like model_error); the call's status is unchanged */
void model_log(ModelInstance *inst, fmi2Status status, const char *fmt, ...);

/* The same with an explicit time instead of model_time(inst) (e.g. a do_step failure the
 * Python flavour reports at t + h); time = NAN writes "at initialization" (fmuvars'
 * time=None).  Present when MODEL_API_HAS_AT (== MODEL_HAS_ERROR_AT) is defined. */
#define MODEL_API_HAS_AT 1
#define MODEL_HAS_ERROR_AT 1
fmi2Status model_error_at(ModelInstance *inst, double time, const char *fmt, ...);
fmi2Status model_discard_at(ModelInstance *inst, double time, const char *fmt, ...);
fmi2Status model_warning_at(ModelInstance *inst, double time, const char *fmt, ...);
void model_log_at(ModelInstance *inst, fmi2Status status, double time, const char *fmt, ...);

/* Python repr of a float ("0.0", "1e-05", "nan", "inf", "-0.5", shortest round trip)
 * and of a string ('abc').  The text lives in one of 8 rotating buffers of the
 * instance: valid until 8 more repr calls on the same instance. */
const char *model_repr(ModelInstance *inst, double x);
const char *model_repr_string(ModelInstance *inst, const char *s);
/* the same float repr into a caller's buffer (cap >= 32 is always enough); needs no
 * instance (e.g. for shared helpers like geometry.c that format their own messages) */
void model_repr_buf(double x, char *buf, size_t cap);

/* If !ok: model_error "parameter '<name>' = <repr value> is invalid: must be
 * <requirement>" (value and name from the binding of vr) and return fmi2Error;
 * else fmi2OK.  Example:
 *   if (model_check_parameter(inst, VR_bandwidth, isfinite(m->wn) && m->wn > 0,
 *                             "finite and > 0") != fmi2OK) return fmi2Error; */
fmi2Status model_check_parameter(ModelInstance *inst, fmi2ValueReference vr, int ok, const char *requirement);
/* model_error "input(s) not finite: u=nan, v=inf; <what>" naming every Real of vrs whose
 * value is not finite (what: e.g. "step not taken"); fmi2OK if all are finite */
fmi2Status model_check_finite_inputs(ModelInstance *inst, const fmi2ValueReference vrs[], size_t n,
                                     const char *what);

/* the current time: start time until the first step, then the communication point of
 * the step in progress / the end of the last successful step */
double model_time(const ModelInstance *inst);
double model_start_time(const ModelInstance *inst);
int model_stop_time_defined(const ModelInstance *inst);
double model_stop_time(const ModelInstance *inst);
int model_tolerance_defined(const ModelInstance *inst);
double model_tolerance(const ModelInstance *inst);
const char *model_instance_name(const ModelInstance *inst);
/* fmuResourceLocation as given to fmi2Instantiate ("" if NULL), and the local
 * directory it names (file: URI decoded, no trailing slash; NULL if not a file URI) */
const char *model_resource_location(const ModelInstance *inst);
const char *model_resource_dir(const ModelInstance *inst);

/* serialization of model-owned heap data: model_write appends n bytes (returns 0);
 * model_read takes the next n bytes (returns 0, or -1 if fewer are left) */
int model_write(ModelWriter *out, const void *data, size_t n);
int model_read(ModelReader *in, void *data, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* DUALCRANE_MODEL_API_H */
