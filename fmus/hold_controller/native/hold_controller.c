/*
 * hold_controller.c -- native model of HoldController.fmu, the C twin of
 * fmus/hold_controller/hold_controller.py: the IKController interface with zero rate
 * commands and zero command derivatives (the cranes hold still).  The inputs and IK
 * parameters are accepted and ignored; the diagnostic outputs are the measured payload
 * pose (payload_*_ctrl), the inertial hoist-fall angles of that pose (rho_I1/2, from
 * geometry.hoist_fall_angles = crane_geometry.c's cg_hoist_fall_angles, with the
 * geometry parameters; NaN when the geometry is
 * invalid or a cos/sin argument is infinite, like the Python getter) and cond = 1.
 * No parameter checks, no input checks (as the Python flavour): every step succeeds.
 */
#include <math.h>

#include "crane_geometry.h"
#include "model_api.h"
#include "model_vars.h"

typedef struct {
    cg_geometry geom; /* ds1 ds2 Lb1 Lb2 dp1 dp2 mp Jp g */
    double W[4][4];
    char *W_scheme, *payload_sensing, *row3;
    int predict_outputs;
    double rate_limit[4]; /* accepted and ignored: zero commands need no scaling */
    /* inputs */
    double x_s, z_s, theta_s, x_s_dot, z_s_dot, theta_s_dot;
    double beta1, beta2, Lh1, Lh2, payload_x, payload_z, payload_theta, x8_dot_cmd, z8_dot_cmd;
    double x_s_ddot, z_s_ddot, theta_s_ddot, beta1_dot, beta2_dot, Lh1_dot, Lh2_dot;
    double payload_x_dot, payload_z_dot, payload_theta_dot;
    /* outputs */
    double zero; /* every rate command and command derivative */
    double rho_I1, rho_I2, cond, payload_x_ctrl, payload_z_ctrl, payload_theta_ctrl;
} Hold;

#define MODEL_STRUCT Hold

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
    BIND_REAL(W_11, W[0][0]),
    BIND_REAL(W_12, W[0][1]),
    BIND_REAL(W_13, W[0][2]),
    BIND_REAL(W_14, W[0][3]),
    BIND_REAL(W_21, W[1][0]),
    BIND_REAL(W_22, W[1][1]),
    BIND_REAL(W_23, W[1][2]),
    BIND_REAL(W_24, W[1][3]),
    BIND_REAL(W_31, W[2][0]),
    BIND_REAL(W_32, W[2][1]),
    BIND_REAL(W_33, W[2][2]),
    BIND_REAL(W_34, W[2][3]),
    BIND_REAL(W_41, W[3][0]),
    BIND_REAL(W_42, W[3][1]),
    BIND_REAL(W_43, W[3][2]),
    BIND_REAL(W_44, W[3][3]),
    BIND_STRING(W_scheme, W_scheme),
    BIND_STRING(payload_sensing, payload_sensing),
    BIND_STRING(row3, row3),
    BIND_BOOLEAN(predict_outputs, predict_outputs),
    BIND_REAL(x_s, x_s),
    BIND_REAL(z_s, z_s),
    BIND_REAL(theta_s, theta_s),
    BIND_REAL(x_s_dot, x_s_dot),
    BIND_REAL(z_s_dot, z_s_dot),
    BIND_REAL(theta_s_dot, theta_s_dot),
    BIND_REAL(beta1, beta1),
    BIND_REAL(beta2, beta2),
    BIND_REAL(Lh1, Lh1),
    BIND_REAL(Lh2, Lh2),
    BIND_REAL(payload_x, payload_x),
    BIND_REAL(payload_z, payload_z),
    BIND_REAL(payload_theta, payload_theta),
    BIND_REAL(x8_dot_cmd, x8_dot_cmd),
    BIND_REAL(z8_dot_cmd, z8_dot_cmd),
    BIND_REAL(x_s_ddot, x_s_ddot),
    BIND_REAL(z_s_ddot, z_s_ddot),
    BIND_REAL(theta_s_ddot, theta_s_ddot),
    BIND_REAL(beta1_dot, beta1_dot),
    BIND_REAL(beta2_dot, beta2_dot),
    BIND_REAL(Lh1_dot, Lh1_dot),
    BIND_REAL(Lh2_dot, Lh2_dot),
    BIND_REAL(payload_x_dot, payload_x_dot),
    BIND_REAL(payload_z_dot, payload_z_dot),
    BIND_REAL(payload_theta_dot, payload_theta_dot),
    BIND_CUSTOM(beta1_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta2_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh1_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh2_dot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta1_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(beta2_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh1_ddot_cmd, MODEL_REAL),
    BIND_CUSTOM(Lh2_ddot_cmd, MODEL_REAL),
    BIND_REAL(rho_I1, rho_I1),
    BIND_REAL(rho_I2, rho_I2),
    BIND_REAL(cond, cond),
    BIND_REAL(payload_x_ctrl, payload_x_ctrl),
    BIND_REAL(payload_z_ctrl, payload_z_ctrl),
    BIND_REAL(payload_theta_ctrl, payload_theta_ctrl),
    BIND_REAL(rate_limit_beta1, rate_limit[0]),
    BIND_REAL(rate_limit_beta2, rate_limit[1]),
    BIND_REAL(rate_limit_Lh1, rate_limit[2]),
    BIND_REAL(rate_limit_Lh2, rate_limit[3]),
    BIND_CUSTOM(compensation_factor, MODEL_REAL),
};

/* the constant outputs (read-only: BIND_CUSTOM without a setter): 0 for the commands and
 * their derivatives, 1 for compensation_factor (nothing is scaled) */
static fmi2Status get_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real *value) {
    (void)inst, (void)p;
    *value = vr == VR_compensation_factor ? 1.0 : 0.0;
    return fmi2OK;
}

/* HoldController._diagnostics(), evaluated whenever an input or parameter changed */
static fmi2Status update(ModelInstance *inst, void *p) {
    Hold *m = (Hold *)p;
    double out[4];
    (void)inst;
    m->rho_I1 = m->rho_I2 = NAN;
    if (cg_geometry_check(&m->geom, NULL, 0) == 0 &&
        cg_hoist_fall_angles(&m->geom, m->x_s, m->z_s, m->theta_s, m->beta1, m->beta2, m->payload_x, m->payload_z,
                             m->payload_theta, out) == 0) {
        m->rho_I1 = out[0];
        m->rho_I2 = out[1];
    }
    m->cond = 1.0;
    m->payload_x_ctrl = m->payload_x;
    m->payload_z_ctrl = m->payload_z;
    m->payload_theta_ctrl = m->payload_theta;
    return fmi2OK;
}

static fmi2Status exit_init(ModelInstance *inst, void *p) {
    (void)inst, (void)p;
    return fmi2OK; /* the Python flavour checks nothing */
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    (void)inst, (void)p, (void)t, (void)h;
    return fmi2OK;
}

const ModelHooks MODEL_HOOKS = {
    .size = sizeof(Hold),
    .exit_init = exit_init,
    .do_step = do_step,
    .update = update,
    .get_real = get_real,
};
