/*
 * model.c -- FMI binding of the native inverse-kinematic controller (IKController): the C
 * twin of the Python adapter fmus/ik_controller/ik_controller.py (on dualcrane.fmu.controller's
 * ControllerBase) on the core ik_core.c.
 *
 * A static map (direct feedthrough): the outputs are IKController.rates of the inputs at
 * the current communication point (exact cond), the derivative outputs *_ddot_cmd its
 * rates_and_derivatives (central difference, eps = 1e-4 s: the base's probes, operation for
 * operation); both computed lazily when read and cached on the base's key: all 25 inputs,
 * W, reference pose, initialized?, geometry, W_scheme, payload_sensing, row3 (every input
 * and parameter); a failure gives NaN outputs and one warning per key.
 * W_11..W_44 are tunable: a changed W is re-checked (SPD) when next used.
 * rate_limit_beta1..Lh2 (tunable, 0 = none; the base's RATE_LIMITS, issue 15): the commands
 * are scaled by one factor k = compensation_factor so that none exceeds its limit
 * (ik_scale_to_rate_limits), the derivative probes each by its own factor.
 * exitInitializationMode: parameter checks, W_scheme pre-fills W_11..W_44, the controller,
 * for payload_sensing = 'reference' the equilibrium pose, and the map at the initial inputs.
 * doStep(t, h): fmi2Error for non-finite inputs, fmi2Discard if the map is undefined at t;
 * moves the reference pose by the commanded rates; with predict_outputs every input not set
 * again reads as its extrapolation to t + h (PREDICTION of the adapter).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_api.h"
#include "model_vars.h"
#include "crane_geometry.h" /* (listed here too: native_build.py picks shared sources from the .c includes) */
#include "ik_core.h"

#define NNAMES 15
#define NALL 25
#define NGEOM 9
#define MSG 4096
#define DERIVATIVE_EPS 1e-4

/* cache key: inputs, W, ref (+ flag), initialized flag, geometry, the three strings' codes,
 * the rate limits */
#define KEYLEN (NALL + 16 + 4 + 1 + NGEOM + 3 + 4)
#define NOUT 11 /* the 4 commands, rho_I1, rho_I2, cond, payload_*_ctrl, compensation_factor */

typedef struct {
    int valid;
    double key[KEYLEN];
    int failed;
    double val[NOUT];
    char err[MSG];
} Cache;

typedef struct {
    /* parameters */
    cg_geometry geom;
    double W[16];
    char *W_scheme, *payload_sensing, *row3; /* glue-managed */
    int predict_outputs;
    double rate_limit[4]; /* rate_limit_beta1, _beta2, _Lh1, _Lh2 (0 = none) */
    /* inputs: ALL_INPUTS order (NAMES, then RATE_NAMES) */
    double u[NALL];
    unsigned long fresh;
    /* the adapter's state */
    int have_ctrl;
    ik_controller ctrl;
    int have_ref;
    double ref[3];
    int have_u_step;
    double u_step[NALL], h;
    /* caches and "reported" keys (warnings once per key) */
    Cache out, dout;
    int reported_valid, dreported_valid;
    double reported[KEYLEN], dreported[KEYLEN];
} IK;

#define MODEL_STRUCT IK

const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {
    BIND_REAL(ds1, geom.ds1),
    BIND_REAL(ds2, geom.ds2),
    BIND_REAL(Lb1, geom.Lb1),
    BIND_REAL(Lb2, geom.Lb2),
    BIND_REAL(dp1, geom.dp1),
    BIND_REAL(dp2, geom.dp2),
    BIND_REAL(mp, geom.mp),
    BIND_REAL(Jp, geom.Jp),
    BIND_REAL(g, geom.g),
    BIND_REAL(W_11, W[0]),
    BIND_REAL(W_12, W[1]),
    BIND_REAL(W_13, W[2]),
    BIND_REAL(W_14, W[3]),
    BIND_REAL(W_21, W[4]),
    BIND_REAL(W_22, W[5]),
    BIND_REAL(W_23, W[6]),
    BIND_REAL(W_24, W[7]),
    BIND_REAL(W_31, W[8]),
    BIND_REAL(W_32, W[9]),
    BIND_REAL(W_33, W[10]),
    BIND_REAL(W_34, W[11]),
    BIND_REAL(W_41, W[12]),
    BIND_REAL(W_42, W[13]),
    BIND_REAL(W_43, W[14]),
    BIND_REAL(W_44, W[15]),
    BIND_STRING(W_scheme, W_scheme),
    BIND_STRING(payload_sensing, payload_sensing),
    BIND_STRING(row3, row3),
    BIND_CUSTOM(x_s, MODEL_REAL),
    BIND_CUSTOM(z_s, MODEL_REAL),
    BIND_CUSTOM(theta_s, MODEL_REAL),
    BIND_CUSTOM(x_s_dot, MODEL_REAL),
    BIND_CUSTOM(z_s_dot, MODEL_REAL),
    BIND_CUSTOM(theta_s_dot, MODEL_REAL),
    BIND_CUSTOM(beta1, MODEL_REAL),
    BIND_CUSTOM(beta2, MODEL_REAL),
    BIND_CUSTOM(Lh1, MODEL_REAL),
    BIND_CUSTOM(Lh2, MODEL_REAL),
    BIND_CUSTOM(payload_x, MODEL_REAL),
    BIND_CUSTOM(payload_z, MODEL_REAL),
    BIND_CUSTOM(payload_theta, MODEL_REAL),
    BIND_CUSTOM(x8_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(z8_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta1_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta2_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh1_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh2_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(rho_I1, MODEL_REAL),
    BIND_CUSTOM(rho_I2, MODEL_REAL),
    BIND_CUSTOM(cond, MODEL_REAL),
    BIND_CUSTOM(payload_x_ctrl, MODEL_REAL),
    BIND_CUSTOM(payload_z_ctrl, MODEL_REAL),
    BIND_CUSTOM(payload_theta_ctrl, MODEL_REAL),
    BIND_CUSTOM(x_s_ddot, MODEL_REAL),
    BIND_CUSTOM(z_s_ddot, MODEL_REAL),
    BIND_CUSTOM(theta_s_ddot, MODEL_REAL),
    BIND_CUSTOM(beta1_dot, MODEL_REAL),
    BIND_CUSTOM(beta2_dot, MODEL_REAL),
    BIND_CUSTOM(Lh1_dot, MODEL_REAL),
    BIND_CUSTOM(Lh2_dot, MODEL_REAL),
    BIND_CUSTOM(payload_x_dot, MODEL_REAL),
    BIND_CUSTOM(payload_z_dot, MODEL_REAL),
    BIND_CUSTOM(payload_theta_dot, MODEL_REAL),
    BIND_CUSTOM(beta1_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta2_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh1_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh2_ddot_cmd, MODEL_REAL),
    BIND_BOOLEAN(predict_outputs, predict_outputs),
    BIND_REAL(rate_limit_beta1, rate_limit[0]),
    BIND_REAL(rate_limit_beta2, rate_limit[1]),
    BIND_REAL(rate_limit_Lh1, rate_limit[2]),
    BIND_REAL(rate_limit_Lh2, rate_limit[3]),
    BIND_CUSTOM(compensation_factor, MODEL_REAL),
};

enum { X_S, Z_S, THETA_S, X_S_DOT, Z_S_DOT, THETA_S_DOT, BETA1, BETA2, LH1, LH2, PX, PZ, PTH, X8CMD, Z8CMD,
       X_S_DDOT, Z_S_DDOT, THETA_S_DDOT, BETA1_DOT, BETA2_DOT, LH1_DOT, LH2_DOT, PX_DOT, PZ_DOT, PTH_DOT };

static const fmi2ValueReference INPUT_VRS[NALL] = {
    VR_x_s, VR_z_s, VR_theta_s, VR_x_s_dot, VR_z_s_dot, VR_theta_s_dot, VR_beta1, VR_beta2, VR_Lh1, VR_Lh2,
    VR_payload_x, VR_payload_z, VR_payload_theta, VR_x8_dot_cmd, VR_z8_dot_cmd,
    VR_x_s_ddot, VR_z_s_ddot, VR_theta_s_ddot, VR_beta1_dot, VR_beta2_dot, VR_Lh1_dot, VR_Lh2_dot,
    VR_payload_x_dot, VR_payload_z_dot, VR_payload_theta_dot};
static const char *const INPUT_NAMES[NALL] = {
    "x_s", "z_s", "theta_s", "x_s_dot", "z_s_dot", "theta_s_dot", "beta1", "beta2", "Lh1", "Lh2",
    "payload_x", "payload_z", "payload_theta", "x8_dot_cmd", "z8_dot_cmd",
    "x_s_ddot", "z_s_ddot", "theta_s_ddot", "beta1_dot", "beta2_dot", "Lh1_dot", "Lh2_dot",
    "payload_x_dot", "payload_z_dot", "payload_theta_dot"};
static const fmi2ValueReference OUT_VRS[NOUT] = {VR_beta1_dot_cmd, VR_beta2_dot_cmd, VR_Lh1_dot_cmd,
                                                VR_Lh2_dot_cmd, VR_rho_I1, VR_rho_I2, VR_cond, VR_payload_x_ctrl,
                                                VR_payload_z_ctrl, VR_payload_theta_ctrl, VR_compensation_factor};
static const fmi2ValueReference DOUT_VRS[4] = {VR_beta1_ddot_cmd, VR_beta2_ddot_cmd, VR_Lh1_ddot_cmd,
                                              VR_Lh2_ddot_cmd};
static const fmi2ValueReference GEOM_VRS[NGEOM] = {VR_ds1, VR_ds2, VR_Lb1, VR_Lb2, VR_dp1,
                                                   VR_dp2, VR_mp, VR_Jp, VR_g};
static const fmi2ValueReference LIMIT_VRS[4] = {VR_rate_limit_beta1, VR_rate_limit_beta2, VR_rate_limit_Lh1,
                                               VR_rate_limit_Lh2};
static const char *const LIMIT_NAMES[4] = {"rate_limit_beta1", "rate_limit_beta2", "rate_limit_Lh1",
                                           "rate_limit_Lh2"};
static const fmi2ValueReference W_VRS[16] = {VR_W_11, VR_W_12, VR_W_13, VR_W_14, VR_W_21, VR_W_22, VR_W_23, VR_W_24,
                                            VR_W_31, VR_W_32, VR_W_33, VR_W_34, VR_W_41, VR_W_42, VR_W_43, VR_W_44};

/* PREDICTION: input -> (source, coefficient of h), (source, coefficient of h^2); -1 = none */
static const int PRED_SRC[NALL][2] = {
    {X_S_DOT, X_S_DDOT}, {Z_S_DOT, Z_S_DDOT}, {THETA_S_DOT, THETA_S_DDOT},
    {X_S_DDOT, -1}, {Z_S_DDOT, -1}, {THETA_S_DDOT, -1},
    {BETA1_DOT, -1}, {BETA2_DOT, -1}, {LH1_DOT, -1}, {LH2_DOT, -1},
    {PX_DOT, -1}, {PZ_DOT, -1}, {PTH_DOT, -1},
    {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1}, {-1, -1},
    {-1, -1}, {-1, -1}, {-1, -1}};
static const double PRED_COEF[2] = {1.0, 0.5};

/* the FMU's SCHEMES (ik.SCHEMES without dynamic_power) */
#define FMU_SCHEMES_TEXT                                                                                    \
    "identity, luff1_off, luff2_slow, hoist2_off, coordinate_balance, franklin_powell, constant_power, " \
    "constant_power_symmetric"
/* ik.SCHEMES */
#define CORE_SCHEMES_TEXT FMU_SCHEMES_TEXT ", dynamic_power"

static int index_of(const fmi2ValueReference *vrs, int n, fmi2ValueReference vr) {
    int i;
    for (i = 0; i < n; ++i)
        if (vrs[i] == vr) return i;
    return -1;
}

static int str_is(const char *s, const char *t) { return s && strcmp(s, t) == 0; }

static int sensing_code(const char *s) {
    return str_is(s, "measured") ? IK_SENSING_MEASURED : str_is(s, "reference") ? IK_SENSING_REFERENCE : -1;
}

static int row3_code(const char *s) {
    return str_is(s, "derived") ? IK_ROW3_DERIVED : str_is(s, "listing") ? IK_ROW3_LISTING : IK_ROW3_INVALID;
}

/* W_scheme: -2 custom, 0..8 ik.SCHEMES index, -1 unknown */
static int scheme_code(const char *s) {
    if (str_is(s, "custom")) return -2;
    return ik_scheme_index(s);
}

/* _effective(): all inputs at the current communication point */
static void effective(const IK *m, double *u) {
    int i, k;
    memcpy(u, m->u, sizeof m->u);
    if (!m->have_u_step || m->fresh == (1ul << NALL) - 1ul) return;
    for (i = 0; i < NALL; ++i) {
        double v;
        if (m->fresh & (1ul << i)) continue;
        v = m->u_step[i];
        for (k = 0; k < 2; ++k) {
            int src = PRED_SRC[i][k];
            if (src < 0) break;
            v += PRED_COEF[k] * pow(m->h, (double)(k + 1)) * m->u_step[src];
        }
        u[i] = v;
    }
}

/* a string as a key entry: 64-bit FNV-1a, bits stored in a double (compared with memcmp) */
static double str_hash(const char *s) {
    unsigned long long h = 1469598103934665603ull;
    double d;
    if (!s) s = "";
    for (; *s; ++s) h = (h ^ (unsigned char)*s) * 1099511628211ull;
    memcpy(&d, &h, sizeof d);
    return d;
}

/* _key(u[:n]) */
static void make_key(const IK *m, const double *u, int n, double *key) {
    int i;
    memset(key, 0, KEYLEN * sizeof(double));
    memcpy(key, u, (size_t)n * sizeof(double));
    memcpy(key + NALL, m->W, sizeof m->W);
    key[NALL + 16] = m->have_ref ? 1.0 : 0.0;
    if (m->have_ref) memcpy(key + NALL + 17, m->ref, sizeof m->ref);
    key[NALL + 20] = m->have_ctrl ? 0.0 : 1.0;
    for (i = 0; i < NGEOM; ++i) key[NALL + 21 + i] = *cg_geometry_field((cg_geometry *)&m->geom, i);
    key[NALL + 30] = str_hash(m->W_scheme);
    key[NALL + 31] = str_hash(m->payload_sensing);
    key[NALL + 32] = str_hash(m->row3);
    memcpy(key + NALL + 33, m->rate_limit, sizeof m->rate_limit);
}

static int key_equal(const double *a, const double *b) { return memcmp(a, b, KEYLEN * sizeof(double)) == 0; }

static const char *w_text(const char *exc, char *buf, size_t n) {
    snprintf(buf, n, "parameters W_11..W_44 do not form a symmetric positive definite matrix: %s "
             "(W[i,j] here counts from 0: W[0,1] is W_12)", exc);
    return buf;
}

/* CraneGeometry(...) checks: check_positive per field, in order */
static int geometry_error(ModelInstance *inst, const cg_geometry *g, char *err, size_t n) {
    int i;
    char r[40];
    (void)inst;
    for (i = 0; i < NGEOM; ++i) {
        double v = *cg_geometry_field((cg_geometry *)g, i);
        if (!isfinite(v)) {
            snprintf(err, n, "ParameterError: parameter %s=%s is not finite", CG_GEOMETRY_NAMES[i], cg_repr(v, r));
            return 1;
        }
        if (v <= 0.0) {
            snprintf(err, n, "ParameterError: parameter %s=%s must be > 0", CG_GEOMETRY_NAMES[i], cg_repr(v, r));
            return 1;
        }
    }
    return 0;
}

static const char *exc_name(int rc) {
    switch (rc) {
    case IK_ZERODIV: return "ZeroDivisionError";
    case IK_DOMAIN: return "ValueError";
    case IK_NONFINITE: return "NonFiniteInputError";
    case IK_WEIGHTING: return "WeightingError";
    case IK_CONFIGURATION: return "ConfigurationError";
    default: return "ParameterError";
    }
}

/* _controller(): the controller and reference pose for the current parameters (before
 * exitInitializationMode built from scratch as _pre_initialization does).  0, or 1 with the
 * exception text "<Type>: <message>" in err. */
static int controller(ModelInstance *inst, IK *m, ik_controller *c, int *have_ref, double ref[3], char *err,
                      size_t n) {
    char msg[MSG], wt[MSG];
    if (m->have_ctrl) {
        int i, same = 1;
        for (i = 0; i < 16; ++i)
            if (!(m->W[i] == m->ctrl.W[i])) same = 0; /* np.array_equal: NaN never equal */
        if (!same && ik_set_weighting(&m->ctrl, m->W, msg, sizeof msg) != IK_OK) {
            snprintf(err, n, "WeightingError: %s", w_text(msg, wt, sizeof wt));
            return 1;
        }
        *c = m->ctrl;
        *have_ref = m->have_ref;
        memcpy(ref, m->ref, 3 * sizeof(double));
        return 0;
    }
    {
        double W[16];
        int sc = scheme_code(m->W_scheme), rc;
        char r[600];
        if (geometry_error(inst, &m->geom, err, n)) return 1;
        if (sc == -2) {
            memcpy(W, m->W, sizeof W);
        } else if (sc == 8) {
            snprintf(err, n, "ParameterError: scheme 'dynamic_power' needs the current torques and tensions");
            return 1;
        } else if (sc < 0) {
            snprintf(err, n, "ParameterError: unknown weighting scheme %s; known: %s",
                     model_repr_string(inst, m->W_scheme), CORE_SCHEMES_TEXT);
            return 1;
        } else {
            ik_weighting_matrix(m->W_scheme, &m->geom, W);
        }
        if (sensing_code(m->payload_sensing) < 0) {
            snprintf(err, n, "ParameterError: payload_sensing=%s is not 'measured' or 'reference'",
                     model_repr_string(inst, m->payload_sensing));
            return 1;
        }
        memset(c, 0, sizeof *c);
        c->geom = m->geom;
        c->payload_sensing = sensing_code(m->payload_sensing);
        c->row3 = row3_code(m->row3);
        if (ik_set_weighting(c, W, msg, sizeof msg) != IK_OK) {
            snprintf(err, n, "WeightingError: %s", msg);
            return 1;
        }
        *have_ref = 0;
        if (c->payload_sensing == IK_SENSING_REFERENCE) {
            rc = cg_equilibrium_pose(&m->geom, m->u[X_S], m->u[Z_S], m->u[THETA_S], m->u[BETA1], m->u[BETA2],
                                     m->u[LH1], m->u[LH2], NULL, 1e-12, 50, ref, msg, sizeof msg);
            if (rc == 1) {
                snprintf(err, n, "ConfigurationError: %s", msg);
                return 1;
            }
            if (rc == 2) {
                snprintf(err, n, "ZeroDivisionError: float division by zero");
                return 1;
            }
            *have_ref = 1;
        }
        (void)r;
        return 0;
    }
}

static void ship_of(const double *u, ik_ship *s) {
    s->x = u[X_S];
    s->x_dot = u[X_S_DOT];
    s->x_ddot = u[X_S_DDOT];
    s->z = u[Z_S];
    s->z_dot = u[Z_S_DOT];
    s->z_ddot = u[Z_S_DDOT];
    s->theta = u[THETA_S];
    s->theta_dot = u[THETA_S_DOT];
    s->theta_ddot = u[THETA_S_DDOT];
}

/* the core's error code -> "<Type>: <message>" (row3 named like ik._jacobian_rows) */
static void core_error(ModelInstance *inst, IK *m, int rc, const char *msg, char *err, size_t n) {
    if (rc == IK_ROW3)
        snprintf(err, n, "ParameterError: row3=%s is not 'derived' or 'listing'", model_repr_string(inst, m->row3));
    else
        snprintf(err, n, "%s: %s", exc_name(rc), msg);
}

/* _compute(u) (derivatives = 0) or _compute_derivatives(u) (derivatives = 1) */
static int compute(ModelInstance *inst, IK *m, const double *u, int derivatives, double *val, char *err, size_t n) {
    ik_controller c;
    int have_ref, rc;
    double ref[3], pose[3], x[4], xd[4], rho1, rho2, cnd, crane[4], crates[4], pvel[3];
    char msg[MSG];
    ik_ship ship;
    if (controller(inst, m, &c, &have_ref, ref, err, n)) return 1;
    if (c.payload_sensing == IK_SENSING_REFERENCE) {
        memcpy(pose, ref, sizeof pose);
    } else {
        pose[0] = u[PX];
        pose[1] = u[PZ];
        pose[2] = u[PTH];
    }
    ship_of(u, &ship);
    crane[0] = u[BETA1];
    crane[1] = u[BETA2];
    crane[2] = u[LH1];
    crane[3] = u[LH2];
    if (!derivatives) {
        rc = ik_rates(&c, model_time(inst), &ship, crane, pose, u[X8CMD], u[Z8CMD], 1, x, &rho1, &rho2, &cnd, msg,
                      sizeof msg);
        if (rc) {
            core_error(inst, m, rc, msg, err, n);
            return 1;
        }
        val[10] = ik_scale_to_rate_limits(x, m->rate_limit); /* ControllerBase._commands */
        memcpy(val, x, sizeof x);
        val[4] = rho1;
        val[5] = rho2;
        val[6] = cnd;
        memcpy(val + 7, pose, sizeof pose);
        return 0;
    }
    crates[0] = u[BETA1_DOT];
    crates[1] = u[BETA2_DOT];
    crates[2] = u[LH1_DOT];
    crates[3] = u[LH2_DOT];
    pvel[0] = u[PX_DOT];
    pvel[1] = u[PZ_DOT];
    pvel[2] = u[PTH_DOT];
    rc = ik_rates_and_derivatives_limited(&c, model_time(inst), &ship, crane, crates, pose, pvel, u[X8CMD],
                                          u[Z8CMD], DERIVATIVE_EPS, m->rate_limit, x, xd, NULL, &rho1, &rho2, &cnd,
                                          msg, sizeof msg);
    if (rc) {
        core_error(inst, m, rc, msg, err, n);
        return 1;
    }
    memcpy(val, xd, sizeof xd);
    return 0;
}

/* _evaluate(u) / _evaluate_derivatives(): the cached map; returns the cache entry */
static const Cache *evaluate(ModelInstance *inst, IK *m, const double *u_in, int derivatives) {
    double u[NALL], key[KEYLEN];
    Cache *cache = derivatives ? &m->dout : &m->out;
    int *rvalid = derivatives ? &m->dreported_valid : &m->reported_valid;
    double *rkey = derivatives ? m->dreported : m->reported;
    int i, nout = derivatives ? 4 : NOUT;
    if (u_in)
        memcpy(u, u_in, sizeof u);
    else
        effective(m, u);
    make_key(m, u, NALL, key); /* every input, like the Python base (ControllerBase._key) */
    if (!cache->valid || !key_equal(key, cache->key)) {
        memcpy(cache->key, key, sizeof key);
        cache->valid = 1;
        cache->err[0] = 0;
        cache->failed = compute(inst, m, u, derivatives, cache->val, cache->err, sizeof cache->err);
        if (cache->failed) {
            for (i = 0; i < nout; ++i) cache->val[i] = NAN;
            if (!*rvalid || !key_equal(key, rkey)) {
                memcpy(rkey, key, sizeof key);
                *rvalid = 1;
                model_log(inst, fmi2Warning, "%s not computable, they are NaN: %s",
                          derivatives ? "derivative outputs" : "outputs", cache->err);
            }
        }
    }
    return cache;
}

/* --- hooks ------------------------------------------------------------------------------ */

static fmi2Status get_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real *value) {
    IK *m = (IK *)p;
    int i;
    if ((i = index_of(INPUT_VRS, NALL, vr)) >= 0) {
        *value = m->u[i];
        return fmi2OK;
    }
    if ((i = index_of(OUT_VRS, NOUT, vr)) >= 0) {
        *value = evaluate(inst, m, NULL, 0)->val[i];
        return fmi2OK;
    }
    if ((i = index_of(DOUT_VRS, 4, vr)) >= 0) {
        *value = evaluate(inst, m, NULL, 1)->val[i];
        return fmi2OK;
    }
    return model_error(inst, "no Real variable with value reference %u", vr);
}

static fmi2Status set_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real value) {
    IK *m = (IK *)p;
    int i = index_of(INPUT_VRS, NALL, vr);
    if (i < 0) return model_error(inst, "variable with value reference %u cannot be set", vr);
    m->u[i] = value;
    m->fresh |= 1ul << i;
    return fmi2OK;
}

static fmi2Status exit_init(ModelInstance *inst, void *p) {
    IK *m = (IK *)p;
    char msg[MSG], wt[MSG], bad[MSG];
    size_t len = 0;
    int i, sc, rc;
    const Cache *c;
    for (i = 0; i < NGEOM; ++i) {
        double v = *cg_geometry_field(&m->geom, i);
        if (model_check_parameter(inst, GEOM_VRS[i], isfinite(v) && v > 0.0, "finite and > 0") != fmi2OK)
            return fmi2Error;
    }
    for (i = 0; i < 16; ++i)
        if (model_check_parameter(inst, W_VRS[i], isfinite(m->W[i]), "finite") != fmi2OK) return fmi2Error;
    sc = scheme_code(m->W_scheme);
    if (model_check_parameter(inst, VR_W_scheme, sc == -2 || (sc >= 0 && sc < 8),
                              "'custom' or one of " FMU_SCHEMES_TEXT " ('dynamic_power' needs torques and tensions "
                              "the FMU does not have, and is unstable: Figure 90)") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_payload_sensing, sensing_code(m->payload_sensing) >= 0,
                              "'measured' or 'reference'") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_row3, row3_code(m->row3) >= 0, "'derived' or 'listing'") != fmi2OK)
        return fmi2Error;
    for (i = 0; i < 4; ++i)
        if (model_check_parameter(inst, LIMIT_VRS[i], isfinite(m->rate_limit[i]) && m->rate_limit[i] >= 0.0,
                                  "finite and >= 0") != fmi2OK)
            return fmi2Error;
    bad[0] = 0;
    for (i = 0; i < NALL; ++i)
        if (!isfinite(m->u[i])) {
            int w = snprintf(bad + len, sizeof bad - len, "%s%s=%s", len ? ", " : "", INPUT_NAMES[i],
                             model_repr(inst, m->u[i]));
            if (w > 0 && (size_t)w < sizeof bad - len) len += (size_t)w;
        }
    if (len) return model_error(inst, "input(s) not finite at initialization: %s", bad);
    if (sc >= 0) ik_weighting_matrix(m->W_scheme, &m->geom, m->W); /* the scheme pre-fills W_11..W_44 */
    memset(&m->ctrl, 0, sizeof m->ctrl);
    m->ctrl.geom = m->geom;
    m->ctrl.payload_sensing = sensing_code(m->payload_sensing);
    m->ctrl.row3 = row3_code(m->row3);
    if (ik_set_weighting(&m->ctrl, m->W, msg, sizeof msg) != IK_OK)
        return model_error(inst, "%s", w_text(msg, wt, sizeof wt));
    m->have_ref = 0;
    if (m->ctrl.payload_sensing == IK_SENSING_REFERENCE) {
        rc = cg_equilibrium_pose(&m->geom, m->u[X_S], m->u[Z_S], m->u[THETA_S], m->u[BETA1], m->u[BETA2], m->u[LH1],
                                 m->u[LH2], NULL, 1e-12, 50, m->ref, msg, sizeof msg);
        if (rc == 1) {
            char r[6][40];
            return model_error(inst, "payload_sensing = 'reference': no static equilibrium of the payload for the "
                               "geometry ds1=%s, ds2=%s, Lb1=%s, Lb2=%s, dp1=%s, dp2=%s and the initial crane "
                               "inputs: %s", cg_repr(m->geom.ds1, r[0]), cg_repr(m->geom.ds2, r[1]),
                               cg_repr(m->geom.Lb1, r[2]), cg_repr(m->geom.Lb2, r[3]), cg_repr(m->geom.dp1, r[4]),
                               cg_repr(m->geom.dp2, r[5]), msg);
        }
        if (rc == 2) {
#ifdef MODEL_HAS_ERROR_AT
            return model_error_at(inst, NAN, "exit_initialization_mode raised ZeroDivisionError: float division by zero");
#else
            return model_error(inst, "exit_initialization_mode raised ZeroDivisionError: float division by zero");
#endif
        }
        m->have_ref = 1;
    }
    m->have_ctrl = 1;
    m->out.valid = m->dout.valid = 0;
    m->fresh = 0;
    m->have_u_step = 0;
    c = evaluate(inst, m, NULL, 0);
    if (c->failed) {
        m->have_ctrl = 0;
        m->have_ref = 0;
        return model_error(inst, "controller not defined for the initial inputs: %s", c->err);
    }
    return fmi2OK;
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    IK *m = (IK *)p;
    double u[NALL];
    const Cache *c;
    int i;
    memcpy(u, m->u, sizeof u); /* the values set before doStep(t, h) = the inputs at t */
    if (model_check_finite_inputs(inst, INPUT_VRS, NALL, "step not taken") != fmi2OK) return fmi2Error;
    for (i = 0; i < 4; ++i) /* tunable: a bad value set between steps is fmi2Discard, as the base's */
        if (!(isfinite(m->rate_limit[i]) && m->rate_limit[i] >= 0.0))
            return model_discard(inst, "tunable parameter '%s' = %s is invalid: must be finite and >= 0; step not "
                                 "taken", LIMIT_NAMES[i], model_repr(inst, m->rate_limit[i]));
    c = evaluate(inst, m, u, 0);
    if (c->failed) return model_discard(inst, "%s; step not taken", c->err);
    if (m->have_ref) {
        m->ref[0] += m->u[X8CMD] * h;
        m->ref[1] += m->u[Z8CMD] * h;
    }
    if (m->predict_outputs) {
        memcpy(m->u_step, u, sizeof u);
        m->have_u_step = 1;
        m->h = h;
        m->fresh = 0;
    }
    (void)t;
    return fmi2OK;
}

const ModelHooks MODEL_HOOKS = {
    .size = sizeof(IK),
    .exit_init = exit_init,
    .do_step = do_step,
    .get_real = get_real,
    .set_real = set_real,
};
