/*
 * actuator.c -- native model of the two actuator FMUs (LuffActuator, HoistActuator):
 * one drive channel of Eq. IV.12, the C twin of dualcrane.actuators.Actuator and
 * fmus/actuators/actuator_channel.py.  Both FMUs have the same variables (names, value
 * references); only units and descriptions differ, so one model serves both.
 *
 * State x = [position, rate, acceleration], input u = rate command (u_dot its rate):
 *     x1' = x2,  x2' = x3,  x3' = -wn^2 x2 - 2 zeta wn x3 + wn^2 u
 * Exact discretization over a step h for u(tau) = u + u_dot tau (first-order hold;
 * u_dot = 0: zero-order hold): exp of the augmented 5x5 matrix
 *     M = [[A h, B h, 0], [0, 0, h], [0, 0, 0]],  E = expm(M),
 *     Ad = E[:3,:3], Bd = E[:3,3], Bd1 = E[:3,4],  x <- Ad x + Bd u + Bd1 u_dot
 * computed exactly as scipy.linalg.expm does (expm.c: bit-identical with scipy 1.17.1 /
 * its OpenBLAS on 588 test matrices), cached for the last h (the Python flavour caches
 * per h; the values are the same).
 */
#include <math.h>
#include <string.h>

#include "expm.h"
#include "model_api.h"
#include "model_vars.h"

typedef struct {
    /* parameters */
    double position0, bandwidth, damping;
    /* inputs */
    double rate_command, rate_command_dot;
    /* state = outputs */
    double x[3];
    int initialized; /* exit_init done: x is the actuator state (else: at rest at position0) */
    /* discretization cache */
    int have_cache;
    double cache_h, Ad[3][3], Bd[3], Bd1[3];
} Actuator;

#define MODEL_STRUCT Actuator

const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {
    BIND_REAL(position0, position0),
    BIND_REAL(bandwidth, bandwidth),
    BIND_REAL(damping, damping),
    BIND_REAL(rate_command, rate_command),
    BIND_REAL(rate_command_dot, rate_command_dot),
    BIND_REAL(position, x[0]),
    BIND_REAL(rate, x[1]),
    BIND_REAL(acceleration, x[2]),
};

/* dualcrane.actuators.discretize(bandwidth, damping, h) */
static void discretize(Actuator *a, double h) {
    double wn = a->bandwidth, zeta = a->damping;
    double A[3][3] = {{0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, -wn * wn, -2.0 * zeta * wn}};
    double B[3] = {0.0, 0.0, wn * wn};
    double M[25], E[25];
    int i, j;
    memset(M, 0, sizeof M);
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) M[i * 5 + j] = A[i][j] * h;
        M[i * 5 + 3] = B[i] * h;
    }
    M[3 * 5 + 4] = h;
    if (expm_small(M, 5, E) != 0)
        for (i = 0; i < 25; ++i) E[i] = NAN; /* e.g. an overflowing h: the state becomes NaN -> discard */
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) a->Ad[i][j] = E[i * 5 + j];
        a->Bd[i] = E[i * 5 + 3];
        a->Bd1[i] = E[i * 5 + 4];
    }
    a->cache_h = h;
    a->have_cache = 1;
}

/* outputs in initialization mode: at rest at position0 */
static fmi2Status update(ModelInstance *inst, void *p) {
    Actuator *a = (Actuator *)p;
    (void)inst;
    if (!a->initialized) {
        a->x[0] = a->position0;
        a->x[1] = 0.0;
        a->x[2] = 0.0;
    }
    return fmi2OK;
}

static fmi2Status exit_init(ModelInstance *inst, void *p) {
    Actuator *a = (Actuator *)p;
    if (model_check_parameter(inst, VR_position0, isfinite(a->position0), "finite") != fmi2OK) return fmi2Error;
    if (model_check_parameter(inst, VR_bandwidth, isfinite(a->bandwidth) && a->bandwidth > 0, "finite and > 0") !=
        fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_damping, isfinite(a->damping) && a->damping > 0, "finite and > 0") != fmi2OK)
        return fmi2Error;
    a->x[0] = a->position0;
    a->x[1] = 0.0;
    a->x[2] = 0.0;
    a->have_cache = 0;
    a->initialized = 1;
    return fmi2OK;
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    static const fmi2ValueReference inputs[] = {VR_rate_command, VR_rate_command_dot};
    Actuator *a = (Actuator *)p;
    double u, ud, y[3];
    int i;
    (void)t;
    if (model_check_finite_inputs(inst, inputs, 2, "step not taken") != fmi2OK) return fmi2Error;
    /* dualcrane.errors.check_positive("step", h), raised inside do_step */
    if (!isfinite(h))
        return model_error(inst, "do_step raised ParameterError: parameter step=%s is not finite", model_repr(inst, h));
    if (h <= 0.0)
        return model_error(inst, "do_step raised ParameterError: parameter step=%s must be > 0", model_repr(inst, h));
    if (!a->have_cache || a->cache_h != h) discretize(a, h);
    u = a->rate_command;
    ud = a->rate_command_dot;
    /* Ad @ x + Bd * u + Bd1 * u_dot: numpy's Ad @ x is OpenBLAS dgemv, whose 3-term dot
     * product here is fma(a2, x2, fma(a0, x0, a1 x1)) (bit-identical on 1500 random
     * cases); the two vector terms are separate numpy operations (no fusion) */
    for (i = 0; i < 3; ++i) {
        double acc = fma(a->Ad[i][2], a->x[2], fma(a->Ad[i][0], a->x[0], a->Ad[i][1] * a->x[1]));
        y[i] = acc + a->Bd[i] * u + a->Bd1[i] * ud;
    }
    for (i = 0; i < 3; ++i) a->x[i] = y[i];
    if (!(isfinite(a->x[0]) && isfinite(a->x[1]) && isfinite(a->x[2])))
        return model_discard(inst, "actuator state became non-finite");
    return fmi2OK;
}

const ModelHooks MODEL_HOOKS = {
    .size = sizeof(Actuator),
    .exit_init = exit_init,
    .do_step = do_step,
    .update = update,
};
