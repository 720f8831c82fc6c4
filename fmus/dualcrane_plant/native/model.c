/*
 * model.c -- FMI binding of the native payload plant (DualCranePlant): the C twin of the
 * Python adapter fmus/dualcrane_plant/dualcrane_plant.py on the core plant_core.c.
 *
 * Same variables and value references (generated model_vars.h), start values (applied by
 * the glue from the XML), parameter checks and messages as the Python adapter:
 *   exitInitializationMode: parameter checks (fmi2Error "parameter 'x' = v is invalid: ..."),
 *     non-finite inputs, the initial state (static equilibrium by Newton from the guess
 *     payload_x0/z0/theta0, or the given pose within 1e-6 m of the cables) projected onto
 *     the constraints, slack cable in the initial state;
 *   doStep(t, h): the plant step from the inputs as set before the call (pc_step_cables:
 *     n_substeps RK4 steps + projection; cable_model = unilateral: slack cables, snaps and the
 *     events inside the substeps, the cable state in the instance), fmi2Error for non-finite
 *     inputs and a slack cable (cable_model = error), fmi2Discard when the state becomes
 *     non-finite or the cables chatter;
 *   outputs: the state (no feedthrough) and plant.outputs of the state and the inputs at the
 *     current communication point: an input set since the last doStep as set, the others
 *     extrapolated to t + h by the core's extrapolation; computed lazily when read, cached
 *     on (inputs, state, parameters); a failure gives NaN and one warning per new key.
 *   Before exitInitializationMode the outputs are those of the initial state for the
 *   current parameters and inputs (NaN if there is none).
 *
 * Integrator: the Python flavour's rtol/atol (DOP853) are checked as there but not used:
 * this core integrates with n_substeps classical RK4 steps (see plant_core.h).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_api.h"
#include "model_vars.h"
#include "crane_geometry.h" /* (listed here too: native_build.py picks shared sources from the .c includes) */
#include "plant_core.h"

#define NIN 21
#define NGEOM 9
#define NPLANT 5
#define NOUT 12 /* feedthrough outputs (the first 12 of pc_outputs_t) */
#define NKEYX 2 /* cable_model, cable_restitution in the cache keys */
#define MSG 2048

typedef struct {
    /* parameters */
    cg_geometry geom;
    double c_x, c_z, c_theta, Ib1, Ib2;
    double payload_x0, payload_z0, payload_theta0;
    int start_in_equilibrium;
    char *ship_translation_frame; /* glue-managed: "inertial" | "ship" */
    char *extrapolation;          /* glue-managed */
    char *cable_model;            /* glue-managed: "error" | "unilateral" */
    double cable_restitution;
    double rtol, atol;
    int n_substeps; /* RK4 substeps per communication step */
    /* inputs, INPUTS order of the adapter: ship (x_s .. theta_s_ddot), crane (beta1 .. Lh2_ddot) */
    double u[NIN];
    unsigned long fresh; /* bit i: input i set since the last doStep */
    /* simulator (PlantSimulator) */
    int initialized;
    pc_params params;
    double y[6];
    pc_cables cables; /* PlantSimulator.engaged, peak_snap_impulse, peak_snap_tension */
    int have_u0;
    double u0[NIN], h;
    /* outputs cache: key (u effective, y, parameters, cable_model, e, engaged) */
    int out_valid, out_failed;
    double out_key[NIN + 6 + NGEOM + NPLANT + 1 + NKEYX + 2];
    double out_val[NOUT];
    int reported_valid;
    double reported_key[NIN + 6 + NGEOM + NPLANT + 1 + NKEYX + 2];
    /* initialization-mode initial state cache: key (parameters, pose0, start_in_equilibrium, inputs) */
    int init_valid, init_ok;
    double init_key[NGEOM + NPLANT + 5 + NIN + NKEYX];
    pc_params init_params;
    double init_y[6];
    pc_cables init_cables;
} Plant;

#define MODEL_STRUCT Plant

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
    BIND_REAL(c_x, c_x),
    BIND_REAL(c_z, c_z),
    BIND_REAL(c_theta, c_theta),
    BIND_REAL(Ib1, Ib1),
    BIND_REAL(Ib2, Ib2),
    BIND_REAL(payload_x0, payload_x0),
    BIND_REAL(payload_z0, payload_z0),
    BIND_REAL(payload_theta0, payload_theta0),
    BIND_BOOLEAN(start_in_equilibrium, start_in_equilibrium),
    BIND_STRING(ship_translation_frame, ship_translation_frame),
    BIND_STRING(extrapolation, extrapolation),
    BIND_REAL(rtol, rtol),
    BIND_REAL(atol, atol),
    BIND_CUSTOM(x_s, MODEL_REAL),
    BIND_CUSTOM(x_s_dot, MODEL_REAL),
    BIND_CUSTOM(x_s_ddot, MODEL_REAL),
    BIND_CUSTOM(z_s, MODEL_REAL),
    BIND_CUSTOM(z_s_dot, MODEL_REAL),
    BIND_CUSTOM(z_s_ddot, MODEL_REAL),
    BIND_CUSTOM(theta_s, MODEL_REAL),
    BIND_CUSTOM(theta_s_dot, MODEL_REAL),
    BIND_CUSTOM(theta_s_ddot, MODEL_REAL),
    BIND_CUSTOM(beta1, MODEL_REAL),
    BIND_CUSTOM(beta1_dot, MODEL_REAL),
    BIND_CUSTOM(beta1_ddot, MODEL_REAL),
    BIND_CUSTOM(beta2, MODEL_REAL),
    BIND_CUSTOM(beta2_dot, MODEL_REAL),
    BIND_CUSTOM(beta2_ddot, MODEL_REAL),
    BIND_CUSTOM(Lh1, MODEL_REAL),
    BIND_CUSTOM(Lh1_dot, MODEL_REAL),
    BIND_CUSTOM(Lh1_ddot, MODEL_REAL),
    BIND_CUSTOM(Lh2, MODEL_REAL),
    BIND_CUSTOM(Lh2_dot, MODEL_REAL),
    BIND_CUSTOM(Lh2_ddot, MODEL_REAL),
    BIND_CUSTOM(payload_x, MODEL_REAL),
    BIND_CUSTOM(payload_z, MODEL_REAL),
    BIND_CUSTOM(payload_theta, MODEL_REAL),
    BIND_CUSTOM(payload_x_dot, MODEL_REAL),
    BIND_CUSTOM(payload_z_dot, MODEL_REAL),
    BIND_CUSTOM(payload_theta_dot, MODEL_REAL),
    BIND_CUSTOM(payload_x_ddot, MODEL_REAL),
    BIND_CUSTOM(payload_z_ddot, MODEL_REAL),
    BIND_CUSTOM(payload_theta_ddot, MODEL_REAL),
    BIND_CUSTOM(F1, MODEL_REAL),
    BIND_CUSTOM(F2, MODEL_REAL),
    BIND_CUSTOM(rho_I1, MODEL_REAL),
    BIND_CUSTOM(rho_I2, MODEL_REAL),
    BIND_CUSTOM(tau1, MODEL_REAL),
    BIND_CUSTOM(tau2, MODEL_REAL),
    BIND_CUSTOM(power, MODEL_REAL),
    BIND_CUSTOM(residual1, MODEL_REAL),
    BIND_CUSTOM(residual2, MODEL_REAL),
    BIND_CUSTOM(constraint_residual, MODEL_REAL),
    BIND_CUSTOM(cable1_slack, MODEL_REAL),
    BIND_CUSTOM(cable2_slack, MODEL_REAL),
    BIND_CUSTOM(peak_snap_impulse, MODEL_REAL),
    BIND_CUSTOM(peak_snap_tension, MODEL_REAL),
    BIND_STRING(cable_model, cable_model),
    BIND_REAL(cable_restitution, cable_restitution),
    BIND_INTEGER(n_substeps, n_substeps),
};

static const fmi2ValueReference INPUT_VRS[NIN] = {
    VR_x_s, VR_x_s_dot, VR_x_s_ddot, VR_z_s, VR_z_s_dot, VR_z_s_ddot, VR_theta_s, VR_theta_s_dot, VR_theta_s_ddot,
    VR_beta1, VR_beta1_dot, VR_beta1_ddot, VR_beta2, VR_beta2_dot, VR_beta2_ddot,
    VR_Lh1, VR_Lh1_dot, VR_Lh1_ddot, VR_Lh2, VR_Lh2_dot, VR_Lh2_ddot};
static const char *const INPUT_NAMES[NIN] = {
    "x_s", "x_s_dot", "x_s_ddot", "z_s", "z_s_dot", "z_s_ddot", "theta_s", "theta_s_dot", "theta_s_ddot",
    "beta1", "beta1_dot", "beta1_ddot", "beta2", "beta2_dot", "beta2_ddot",
    "Lh1", "Lh1_dot", "Lh1_ddot", "Lh2", "Lh2_dot", "Lh2_ddot"};
static const fmi2ValueReference STATE_VRS[6] = {VR_payload_x, VR_payload_z, VR_payload_theta,
                                               VR_payload_x_dot, VR_payload_z_dot, VR_payload_theta_dot};
/* in pc_outputs_t order */
static const fmi2ValueReference OUT_VRS[NOUT] = {VR_payload_x_ddot, VR_payload_z_ddot, VR_payload_theta_ddot,
                                                VR_F1, VR_F2, VR_rho_I1, VR_rho_I2, VR_tau1, VR_tau2,
                                                VR_power, VR_residual1, VR_residual2};
/* the plant-state outputs of pc_cables (no feedthrough) */
static const fmi2ValueReference CABLE_VRS[5] = {VR_cable1_slack, VR_cable2_slack, VR_peak_snap_impulse,
                                               VR_peak_snap_tension, VR_constraint_residual};
static const fmi2ValueReference GEOM_VRS[NGEOM] = {VR_ds1, VR_ds2, VR_Lb1, VR_Lb2, VR_dp1,
                                                   VR_dp2, VR_mp, VR_Jp, VR_g};
static const fmi2ValueReference PLANT_VRS[NPLANT] = {VR_c_x, VR_c_z, VR_c_theta, VR_Ib1, VR_Ib2};

static int index_of(const fmi2ValueReference *vrs, int n, fmi2ValueReference vr) {
    int i;
    for (i = 0; i < n; ++i)
        if (vrs[i] == vr) return i;
    return -1;
}

static void unpack(const double *u, pc_ship *ship, double crane[PC_NCRANE]) {
    ship->x = u[0];
    ship->x_dot = u[1];
    ship->x_ddot = u[2];
    ship->z = u[3];
    ship->z_dot = u[4];
    ship->z_ddot = u[5];
    ship->theta = u[6];
    ship->theta_dot = u[7];
    ship->theta_ddot = u[8];
    memcpy(crane, u + 9, PC_NCRANE * sizeof(double));
}

static void pack(const pc_ship *ship, const double crane[PC_NCRANE], double *u) {
    u[0] = ship->x;
    u[1] = ship->x_dot;
    u[2] = ship->x_ddot;
    u[3] = ship->z;
    u[4] = ship->z_dot;
    u[5] = ship->z_ddot;
    u[6] = ship->theta;
    u[7] = ship->theta_dot;
    u[8] = ship->theta_ddot;
    memcpy(u + 9, crane, PC_NCRANE * sizeof(double));
}

static void param_values(const Plant *m, double *v) {
    int i;
    for (i = 0; i < NGEOM; ++i) v[i] = *cg_geometry_field((cg_geometry *)&m->geom, i);
    v[9] = m->c_x;
    v[10] = m->c_z;
    v[11] = m->c_theta;
    v[12] = m->Ib1;
    v[13] = m->Ib2;
}

static int is_positive_finite(double v) { return isfinite(v) && v > 0.0; }
static int is_nonnegative_finite(double v) { return isfinite(v) && v >= 0.0; }

/* _params(): PlantParams for the current parameters; 0 if CraneGeometry/PlantParams would raise */
static int make_params(const Plant *m, pc_params *p) {
    int i;
    memset(p, 0, sizeof *p);
    pc_params_default(p);
    p->geom = m->geom;
    for (i = 0; i < NGEOM; ++i)
        if (!is_positive_finite(*cg_geometry_field(&p->geom, i))) return 0;
    p->c_x = m->c_x;
    p->c_z = m->c_z;
    p->c_theta = m->c_theta;
    p->Ib1 = m->Ib1;
    p->Ib2 = m->Ib2;
    if (!(is_nonnegative_finite(p->c_x) && is_nonnegative_finite(p->c_z) && is_nonnegative_finite(p->c_theta)
          && is_nonnegative_finite(p->Ib1) && is_nonnegative_finite(p->Ib2)))
        return 0;
    p->extrapolation = (m->extrapolation && strcmp(m->extrapolation, "hold") == 0) ? PC_EXTRAP_HOLD : PC_EXTRAP_TAYLOR;
    p->n_substeps = m->n_substeps > 0 ? m->n_substeps : 1;
    /* PlantParams.__post_init__ raises ParameterError for an unknown ship_translation_frame */
    p->ship_frame = pc_ship_frame_from_name(m->ship_translation_frame);
    if (p->ship_frame < 0) return 0;
    /* ... and for an unknown cable_model or a cable_restitution outside [0, 1] */
    p->cable_model = pc_cable_model_from_name(m->cable_model);
    if (p->cable_model < 0) return 0;
    if (!(is_nonnegative_finite(m->cable_restitution) && m->cable_restitution <= 1.0)) return 0;
    p->cable_restitution = m->cable_restitution;
    return 1;
}

/* inputs at the current communication point (_effective_inputs) */
static void effective_inputs(const Plant *m, double *u) {
    pc_ship ship0, ship;
    double crane0[PC_NCRANE], crane[PC_NCRANE], ext[NIN];
    int i;
    memcpy(u, m->u, sizeof m->u);
    if (!m->have_u0 || m->fresh == (1ul << NIN) - 1ul) return;
    unpack(m->u0, &ship0, crane0);
    pc_inputs_at(&m->params, &ship0, crane0, m->h, &ship, crane);
    pack(&ship, crane, ext);
    for (i = 0; i < NIN; ++i)
        if (!(m->fresh & (1ul << i))) u[i] = ext[i];
}

/* _lazy_initial_state: 1 and (params, y) of the initial state, or 0 */
static int lazy_initial_state(Plant *m, pc_params **pp, double **y) {
    double key[NGEOM + NPLANT + 5 + NIN + NKEYX];
    param_values(m, key);
    key[14] = m->payload_x0;
    key[15] = m->payload_z0;
    key[16] = m->payload_theta0;
    key[17] = m->start_in_equilibrium ? 1.0 : 0.0;
    key[18] = (double)pc_ship_frame_from_name(m->ship_translation_frame); /* -1: invalid (one key for all) */
    memcpy(key + 19, m->u, sizeof m->u);
    key[19 + NIN] = (double)pc_cable_model_from_name(m->cable_model);
    key[20 + NIN] = m->cable_restitution;
    if (!m->init_valid || memcmp(key, m->init_key, sizeof key) != 0) {
        char msg[MSG];
        pc_ship ship;
        double crane[PC_NCRANE], pose0[3];
        memcpy(m->init_key, key, sizeof key);
        m->init_valid = 1;
        m->init_ok = 0;
        if (make_params(m, &m->init_params)) {
            unpack(m->u, &ship, crane);
            pose0[0] = m->payload_x0;
            pose0[1] = m->payload_z0;
            pose0[2] = m->payload_theta0;
            m->init_ok = pc_initial_state(&m->init_params, pose0, m->start_in_equilibrium, &ship, crane, m->init_y,
                                          msg, sizeof msg) == PC_OK;
            if (m->init_ok) { /* the adapter's _initial_engagement */
                int err = PC_OK;
                pc_cables_init(&m->init_cables);
                pc_initial_engagement(&m->init_params, m->init_y, &ship, crane, &m->init_cables, &err);
                if (err) m->init_ok = 0;
            }
        }
    }
    *pp = &m->init_params;
    *y = m->init_y;
    return m->init_ok;
}

static const char *pyerr_name(int rc) {
    return rc == PC_ZERODIV ? "ZeroDivisionError" : "ValueError";
}

/* _outputs(): the 12 feedthrough outputs (NaN on failure) */
static const double *feedthrough(ModelInstance *inst, Plant *m) {
    double key[NIN + 6 + NGEOM + NPLANT + 1 + NKEYX + 2];
    const pc_params *p;
    const double *y;
    const int *engaged;
    int i;
    if (m->initialized) {
        p = &m->params;
        y = m->y;
        engaged = m->cables.engaged;
        effective_inputs(m, key);
    } else {
        pc_params *ip;
        double *iy;
        if (!lazy_initial_state(m, &ip, &iy)) {
            for (i = 0; i < NOUT; ++i) m->out_val[i] = NAN;
            m->out_valid = 0;
            return m->out_val;
        }
        p = ip;
        y = iy;
        engaged = m->init_cables.engaged;
        memcpy(key, m->u, sizeof m->u);
    }
    memcpy(key + NIN, y, 6 * sizeof(double));
    param_values(m, key + NIN + 6);
    key[NIN + 6 + NGEOM + NPLANT] = (double)p->ship_frame;
    key[NIN + 6 + NGEOM + NPLANT + 1] = (double)p->cable_model;
    key[NIN + 6 + NGEOM + NPLANT + 2] = p->cable_restitution;
    key[NIN + 6 + NGEOM + NPLANT + 3] = (double)engaged[0];
    key[NIN + 6 + NGEOM + NPLANT + 4] = (double)engaged[1];
    if (!m->out_valid || memcmp(key, m->out_key, sizeof key) != 0) {
        pc_ship ship;
        double crane[PC_NCRANE];
        pc_outputs_t o;
        int err = PC_OK;
        unpack(key, &ship, crane);
        pc_outputs_active(p, y, &ship, crane, engaged, &o, &err);
        memcpy(m->out_key, key, sizeof key);
        m->out_valid = 1;
        m->out_failed = err != PC_OK;
        if (err) {
            for (i = 0; i < NOUT; ++i) m->out_val[i] = NAN;
            if (!m->reported_valid || memcmp(key, m->reported_key, sizeof key) != 0) {
                memcpy(m->reported_key, key, sizeof key);
                m->reported_valid = 1;
                model_log(inst, fmi2Warning, "outputs not computable (%s: %s); they are NaN", pyerr_name(err),
                          err == PC_ZERODIV ? "float division by zero" : "math domain error");
            }
        } else {
            memcpy(m->out_val, &o, sizeof m->out_val);
        }
    }
    return m->out_val;
}

/* --- hooks --------------------------------------------------------------------------- */

static fmi2Status init(ModelInstance *inst, void *p) {
    Plant *m = (Plant *)p;
    (void)inst;
    m->n_substeps = 1;
    return fmi2OK;
}

static fmi2Status get_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real *value) {
    Plant *m = (Plant *)p;
    int i;
    if ((i = index_of(INPUT_VRS, NIN, vr)) >= 0) {
        *value = m->u[i];
        return fmi2OK;
    }
    if ((i = index_of(STATE_VRS, 6, vr)) >= 0) {
        if (m->initialized) {
            *value = m->y[i];
        } else {
            pc_params *ip;
            double *iy;
            *value = lazy_initial_state(m, &ip, &iy) ? iy[i] : NAN;
        }
        return fmi2OK;
    }
    if ((i = index_of(OUT_VRS, NOUT, vr)) >= 0) {
        *value = feedthrough(inst, m)[i];
        return fmi2OK;
    }
    if ((i = index_of(CABLE_VRS, 5, vr)) >= 0) { /* the adapter's _cable_output */
        const pc_cables *c = &m->cables;
        if (!m->initialized) {
            pc_params *ip;
            double *iy;
            if (!lazy_initial_state(m, &ip, &iy)) {
                *value = NAN;
                return fmi2OK;
            }
            c = &m->init_cables;
        }
        *value = i == 0 ? (c->engaged[0] ? 0.0 : 1.0) : i == 1 ? (c->engaged[1] ? 0.0 : 1.0)
               : i == 2 ? c->peak_impulse : i == 3 ? c->peak_tension : c->residual;
        return fmi2OK;
    }
    return model_error(inst, "no Real variable with value reference %u", vr);
}

static fmi2Status set_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real value) {
    Plant *m = (Plant *)p;
    int i = index_of(INPUT_VRS, NIN, vr);
    if (i < 0) return model_error(inst, "variable with value reference %u cannot be set", vr);
    m->u[i] = value;
    m->fresh |= 1ul << i;
    return fmi2OK;
}

/* Python's guarded(): an unexpected exception in exit_initialization_mode (time None) */
static fmi2Status init_raised(ModelInstance *inst, int rc) {
#ifdef MODEL_HAS_ERROR_AT
    return model_error_at(inst, NAN, "exit_initialization_mode raised %s: %s", pyerr_name(rc),
                          rc == PC_ZERODIV ? "float division by zero" : "math domain error");
#else
    return model_error(inst, "exit_initialization_mode raised %s: %s", pyerr_name(rc),
                       rc == PC_ZERODIV ? "float division by zero" : "math domain error");
#endif
}

static fmi2Status exit_init(ModelInstance *inst, void *p) {
    Plant *m = (Plant *)p;
    char msg[MSG], bad[MSG];
    pc_params params;
    pc_ship ship;
    double crane[PC_NCRANE], pose0[3], y0[6];
    pc_outputs_t o;
    size_t len = 0;
    int i, rc, err = PC_OK;
    for (i = 0; i < NGEOM; ++i)
        if (model_check_parameter(inst, GEOM_VRS[i], is_positive_finite(*cg_geometry_field(&m->geom, i)),
                                  "finite and > 0") != fmi2OK)
            return fmi2Error;
    {
        const double pv[NPLANT] = {m->c_x, m->c_z, m->c_theta, m->Ib1, m->Ib2};
        for (i = 0; i < NPLANT; ++i)
            if (model_check_parameter(inst, PLANT_VRS[i], is_nonnegative_finite(pv[i]), "finite and >= 0") != fmi2OK)
                return fmi2Error;
    }
    if (model_check_parameter(inst, VR_payload_x0, isfinite(m->payload_x0), "finite") != fmi2OK) return fmi2Error;
    if (model_check_parameter(inst, VR_payload_z0, isfinite(m->payload_z0), "finite") != fmi2OK) return fmi2Error;
    if (model_check_parameter(inst, VR_payload_theta0, isfinite(m->payload_theta0), "finite") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_rtol, is_positive_finite(m->rtol), "finite and > 0") != fmi2OK) return fmi2Error;
    if (model_check_parameter(inst, VR_atol, is_positive_finite(m->atol), "finite and > 0") != fmi2OK) return fmi2Error;
    if (model_check_parameter(inst, VR_extrapolation,
                              m->extrapolation && (strcmp(m->extrapolation, "taylor") == 0
                                                   || strcmp(m->extrapolation, "hold") == 0),
                              "'taylor' or 'hold'") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_ship_translation_frame, pc_ship_frame_from_name(m->ship_translation_frame) >= 0,
                              "'inertial' or 'ship'") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_cable_model, pc_cable_model_from_name(m->cable_model) >= 0,
                              "'error' or 'unilateral'") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_cable_restitution,
                              isfinite(m->cable_restitution) && 0.0 <= m->cable_restitution
                                  && m->cable_restitution <= 1.0,
                              "finite and in [0, 1]") != fmi2OK)
        return fmi2Error;
    if (model_check_parameter(inst, VR_n_substeps, m->n_substeps >= 1, "an integer >= 1") != fmi2OK) return fmi2Error;
    bad[0] = 0;
    for (i = 0; i < NIN; ++i)
        if (!isfinite(m->u[i])) {
            int w = snprintf(bad + len, sizeof bad - len, "%s%s=%s", len ? ", " : "", INPUT_NAMES[i],
                             model_repr(inst, m->u[i]));
            if (w > 0 && (size_t)w < sizeof bad - len) len += (size_t)w;
        }
    if (len) return model_error(inst, "input(s) not finite at initialization: %s", bad);
    make_params(m, &params); /* valid: checked above */
    unpack(m->u, &ship, crane);
    pose0[0] = m->payload_x0;
    pose0[1] = m->payload_z0;
    pose0[2] = m->payload_theta0;
    rc = pc_initial_state(&params, pose0, m->start_in_equilibrium, &ship, crane, y0, msg, sizeof msg);
    if (rc == PC_CONFIGURATION) {
        char r[10][40];
        return model_error(inst, "no initial payload state from the %s for the geometry ds1=%s, ds2=%s, Lb1=%s, "
                           "Lb2=%s, dp1=%s, dp2=%s and the crane inputs beta1=%s, beta2=%s, Lh1=%s, Lh2=%s: %s",
                           m->start_in_equilibrium
                               ? "static equilibrium (start_in_equilibrium = true, guess payload_x0/z0/theta0)"
                               : "given pose (start_in_equilibrium = false)",
                           cg_repr(m->geom.ds1, r[0]), cg_repr(m->geom.ds2, r[1]), cg_repr(m->geom.Lb1, r[2]),
                           cg_repr(m->geom.Lb2, r[3]), cg_repr(m->geom.dp1, r[4]), cg_repr(m->geom.dp2, r[5]),
                           cg_repr(m->u[9], r[6]), cg_repr(m->u[12], r[7]), cg_repr(m->u[15], r[8]),
                           cg_repr(m->u[18], r[9]), msg);
    }
    if (rc != PC_OK) return init_raised(inst, rc);
    pc_outputs(&params, y0, &ship, crane, &o, &err);
    if (err) return init_raised(inst, err);
    for (i = 1; i <= 2; ++i) {
        double F = i == 1 ? o.F1 : o.F2;
        if (params.cable_model == PC_CABLE_ERROR && !(F > 0.0)) { /* 'unilateral' starts it slack */
            char r[8][40];
            return model_error(inst, "cable %d is slack in the initial state (F%d = %s N <= 0) for the geometry "
                               "ds1=%s, ds2=%s, Lb1=%s, Lb2=%s, dp1=%s, dp2=%s", i, i, cg_repr(F, r[0]),
                               cg_repr(m->geom.ds1, r[1]), cg_repr(m->geom.ds2, r[2]), cg_repr(m->geom.Lb1, r[3]),
                               cg_repr(m->geom.Lb2, r[4]), cg_repr(m->geom.dp1, r[5]), cg_repr(m->geom.dp2, r[6]));
        }
    }
    pc_cables_init(&m->cables);
    pc_initial_engagement(&params, y0, &ship, crane, &m->cables, &err);
    if (err) return init_raised(inst, err);
    m->params = params;
    memcpy(m->y, y0, sizeof y0);
    m->initialized = 1;
    m->have_u0 = 0;
    m->fresh = 0;
    m->out_valid = 0;
    return fmi2OK;
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    Plant *m = (Plant *)p;
    char msg[MSG];
    pc_ship ship;
    double crane[PC_NCRANE], u[NIN];
    int rc, cable = 0;
    if (model_check_finite_inputs(inst, INPUT_VRS, NIN, "step not taken") != fmi2OK) return fmi2Error;
    memcpy(u, m->u, sizeof u); /* the values set before doStep(t, h) = the inputs at t */
    unpack(u, &ship, crane);
    rc = pc_step_cables(&m->params, m->y, &m->cables, t, h, &ship, crane, &cable, msg, sizeof msg);
    switch (rc) {
    case PC_OK: break;
    case PC_SLACK:
        return model_error(inst, "step to t=%s rejected, cable %d slack: %s", model_repr(inst, t + h), cable, msg);
    case PC_NONFINITE_INPUT: return model_error(inst, "%s; step not taken", msg);
    case PC_SIMULATION: return model_discard(inst, "step rejected: %s", msg);
    default: return model_error(inst, "do_step raised %s: %s", pyerr_name(rc), msg);
    }
    memcpy(m->u0, u, sizeof u);
    m->have_u0 = 1;
    m->h = h;
    m->fresh = 0;
    return fmi2OK;
}

const ModelHooks MODEL_HOOKS = {
    .size = sizeof(Plant),
    .init = init,
    .exit_init = exit_init,
    .do_step = do_step,
    .get_real = get_real,
    .set_real = set_real,
};
