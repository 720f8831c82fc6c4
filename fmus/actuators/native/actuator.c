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
 * its OpenBLAS on 588 test matrices), cached for the last (h, wn) (the Python flavour
 * caches per (h, wn); the values are the same).
 *
 * Drive limits and faults (dualcrane.core.actuators.Drive and Actuator._govern, same
 * operations in the same order; off by default, and then the step above is all): a fault
 * from fault_time (stuck / slow / bandwidth), the rate limit and the position limits as
 * bands on the command, the acceleration limit as a ramp limiter of slope A whose ramp is
 * the step's first-order hold.  Python's min(max(w, lo), hi) is written out with its
 * tie rule (the first argument wins), so signed zeros come out the same.
 */
#include <math.h>
#include <string.h>

#include "expm.h"
#include "model_api.h"
#include "model_vars.h"

typedef struct {
    /* parameters */
    double position0, bandwidth, damping;
    double rate_limit, acceleration_limit, position_min, position_max, position_limit_time, fault_time, fault_factor;
    int position_limits;
    char *fault_mode;
    /* inputs */
    double rate_command, rate_command_dot;
    /* state = outputs */
    double x[3];
    int initialized; /* exit_init done: x is the actuator state (else: at rest at position0) */
    /* limits and faults (Actuator.drive is not None: governed; fault: FAULT_*) */
    int governed, fault;
    double v; /* the ramp limiter's command (acceleration limit) */
    double limit_active, time_in_limits, fault_active;
    /* discretization cache */
    int have_cache;
    double cache_h, cache_wn, Ad[3][3], Bd[3], Bd1[3];
} Actuator;

/* dualcrane.core.actuators.FAULT_MODES, FAULT_TIME_TOL */
enum { FAULT_NONE, FAULT_STUCK, FAULT_SLOW, FAULT_BANDWIDTH };
static const char *const FAULT_MODES[4] = {"none", "stuck", "slow", "bandwidth"};
#define FAULT_TIME_TOL 1e-9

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
    BIND_REAL(rate_limit, rate_limit),
    BIND_REAL(acceleration_limit, acceleration_limit),
    BIND_BOOLEAN(position_limits, position_limits),
    BIND_REAL(position_min, position_min),
    BIND_REAL(position_max, position_max),
    BIND_REAL(position_limit_time, position_limit_time),
    BIND_STRING(fault_mode, fault_mode),
    BIND_REAL(fault_time, fault_time),
    BIND_REAL(fault_factor, fault_factor),
    BIND_REAL(limit_active, limit_active),
    BIND_REAL(time_in_limits, time_in_limits),
    BIND_REAL(fault_active, fault_active),
};

/* dualcrane.actuators.discretize(wn, damping, h) */
static void discretize(Actuator *a, double h, double wn) {
    double zeta = a->damping;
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
    a->cache_wn = wn;
    a->have_cache = 1;
}

/* Python's min(max(w, lo), hi) */
static double clip(double w, double lo, double hi) {
    double m = lo > w ? lo : w;
    return hi < m ? hi : m;
}

/* str(v).strip(" \t\n\r\x0b\x0c").lower() against FAULT_MODES: the index, or -1 */
static int fault_mode_index(const char *v) {
    const char *b = v ? v : "", *e;
    char low[16];
    size_t n, i;
    int k;
    while (*b && strchr(" \t\n\r\v\f", *b)) ++b;
    e = b + strlen(b);
    while (e > b && strchr(" \t\n\r\v\f", e[-1])) --e;
    n = (size_t)(e - b);
    if (n >= sizeof low) return -1;
    for (i = 0; i < n; ++i) low[i] = (char)((b[i] >= 'A' && b[i] <= 'Z') ? b[i] - 'A' + 'a' : b[i]);
    low[n] = '\0';
    for (k = 0; k < 4; ++k)
        if (strcmp(low, FAULT_MODES[k]) == 0) return k;
    return -1;
}

/* Drive.__post_init__ and Drive.check_position, in their order and words */
static fmi2Status check_drive(ModelInstance *inst, Actuator *a) {
#define CHECK(vr, ok, req) \
    if (model_check_parameter(inst, vr, ok, req) != fmi2OK) return fmi2Error
    CHECK(VR_bandwidth, isfinite(a->bandwidth) && a->bandwidth > 0, "finite and > 0");
    CHECK(VR_damping, isfinite(a->damping) && a->damping > 0, "finite and > 0");
    CHECK(VR_rate_limit, isfinite(a->rate_limit) && a->rate_limit >= 0, "finite and >= 0 (0 = no limit)");
    CHECK(VR_acceleration_limit, isfinite(a->acceleration_limit) && a->acceleration_limit >= 0,
          "finite and >= 0 (0 = no limit)");
    CHECK(VR_position_min, isfinite(a->position_min), "finite");
    CHECK(VR_position_max, isfinite(a->position_max) && (a->position_max > a->position_min || !a->position_limits),
          "finite and > position_min");
    CHECK(VR_position_limit_time, isfinite(a->position_limit_time) && a->position_limit_time > 0, "finite and > 0");
    CHECK(VR_fault_time, isfinite(a->fault_time), "finite");
    CHECK(VR_fault_factor, isfinite(a->fault_factor) && a->fault_factor > 0, "finite and > 0");
#undef CHECK
    a->fault = fault_mode_index(a->fault_mode);
    if (a->fault < 0)
        return model_error(inst, "parameter 'fault_mode' = %s is invalid: must be one of none, stuck, slow, bandwidth",
                           model_repr_string(inst, a->fault_mode ? a->fault_mode : ""));
    a->governed = a->rate_limit > 0.0 || a->acceleration_limit > 0.0 || a->position_limits || a->fault != FAULT_NONE;
    if (a->governed && a->position_limits && !(a->position_min <= a->position0 && a->position0 <= a->position_max))
        return model_error(inst,
                           "parameter 'position0' = %s is invalid: must be within [position_min, position_max] = "
                           "[%s, %s] (position_limits is on)",
                           model_repr(inst, a->position0), model_repr(inst, a->position_min),
                           model_repr(inst, a->position_max));
    return fmi2OK;
}

/* Actuator._govern: the command (*u, *ud) and wn of a step of h from t; returns 1 if the
 * drive is stuck (the state is then held, no step) */
static int govern(Actuator *a, double t, double h, double *u, double *ud, double *wn) {
    int fault = (a->fault != FAULT_NONE && t >= a->fault_time - FAULT_TIME_TOL) ? a->fault : FAULT_NONE;
    double gain = 1.0, tau, s = 0.0, rlo = 0.0, rhi = 0.0, plo = 0.0, phi = 0.0, ug, uu, udd;
    int active, has_rate = a->rate_limit > 0.0, has_pos = a->position_limits;
    if (fault != FAULT_NONE) a->fault_active = 1.0;
    if (fault == FAULT_STUCK) {
        a->x[1] = 0.0;
        a->x[2] = 0.0;
        a->v = 0.0;
        a->limit_active = 0.0;
        return 1;
    }
    *wn = fault == FAULT_BANDWIDTH ? a->bandwidth * a->fault_factor : a->bandwidth;
    if (fault == FAULT_SLOW) gain = a->fault_factor;
    uu = *u * gain;
    udd = *ud * gain;
    tau = a->position_limit_time >= h ? a->position_limit_time : h; /* max(position_limit_time, h) */
    if (has_rate) {
        rlo = -a->rate_limit;
        rhi = a->rate_limit;
    }
    if (has_pos) {
        s = a->x[0] + 2.0 * a->damping * a->x[1] / *wn + a->x[2] / (*wn * *wn);
        plo = (a->position_min - s) / tau;
        phi = (a->position_max - s) / tau;
        if (a->acceleration_limit > 0.0) { /* slow enough to brake at A before the limit */
            double dlo = s - a->position_min, dhi = a->position_max - s, blo, bhi;
            blo = -sqrt(2.0 * a->acceleration_limit * (0.0 > dlo ? 0.0 : dlo)); /* max(d, 0.0): d first */
            bhi = sqrt(2.0 * a->acceleration_limit * (0.0 > dhi ? 0.0 : dhi));
            plo = blo > plo ? blo : plo; /* max(lo, b) */
            phi = bhi < phi ? bhi : phi; /* min(hi, b) */
        }
    }
#define CLIP(w) (has_pos ? clip(has_rate ? clip((w), rlo, rhi) : (w), plo, phi) : (has_rate ? clip((w), rlo, rhi) : (w)))
    if (a->acceleration_limit > 0.0) {
        double want = uu + udd * h, target = CLIP(want), lim = a->acceleration_limit * h, dv, start, end;
        dv = clip(target - a->v, -lim, lim);
        start = a->v;
        end = a->v + dv;
        active = target != want || dv != target - a->v;
        if (has_pos) end = clip(end, plo, phi); /* the end stop wins over the acceleration limit */
        a->v = end;
        ug = start;
        udd = (end - start) / h;
    } else {
        ug = CLIP(uu);
        active = ug != uu;
        if (active) udd = 0.0;
        else if (udd != 0.0) {
            double end = uu + udd * h;
            if (CLIP(end) != end) {
                udd = 0.0;
                active = 1;
            }
        }
    }
#undef CLIP
    a->limit_active = active ? 1.0 : 0.0;
    if (active) a->time_in_limits = a->time_in_limits + h;
    *u = ug;
    *ud = udd;
    return 0;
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
    if (check_drive(inst, a) != fmi2OK) return fmi2Error;
    a->x[0] = a->position0;
    a->x[1] = 0.0;
    a->x[2] = 0.0;
    a->v = 0.0;
    a->limit_active = 0.0;
    a->time_in_limits = 0.0;
    a->fault_active = 0.0;
    a->have_cache = 0;
    a->initialized = 1;
    return fmi2OK;
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    static const fmi2ValueReference inputs[] = {VR_rate_command, VR_rate_command_dot};
    Actuator *a = (Actuator *)p;
    double u, ud, y[3], wn;
    int i;
    if (model_check_finite_inputs(inst, inputs, 2, "step not taken") != fmi2OK) return fmi2Error;
    /* dualcrane.errors.check_positive("step", h), raised inside do_step */
    if (!isfinite(h))
        return model_error(inst, "do_step raised ParameterError: parameter step=%s is not finite", model_repr(inst, h));
    if (h <= 0.0)
        return model_error(inst, "do_step raised ParameterError: parameter step=%s must be > 0", model_repr(inst, h));
    u = a->rate_command;
    ud = a->rate_command_dot;
    wn = a->bandwidth;
    if (a->governed && govern(a, t, h, &u, &ud, &wn)) return fmi2OK; /* stuck: position held */
    if (!a->have_cache || a->cache_h != h || a->cache_wn != wn) discretize(a, h, wn);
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
