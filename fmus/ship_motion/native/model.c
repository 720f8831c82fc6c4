/*
 * model.c -- the native ShipMotion FMU: fmus/ship_motion/ship_motion.py (the Python
 * adapter) on the C core ship_core.h, bound to the FMI glue (fmus/_native/model_api.h).
 *
 * Same variables (the generated model_vars.h), the same timing (outputs at t = startTime
 * after initialization, at t + h after doStep(t, h); in initialization mode the values
 * for the parameters set so far, NaN if they do not describe a motion), the same checks
 * and messages:
 *   fmi2ExitInitializationMode: "invalid ship motion parameters: <core error>",
 *     "invalid motion-base parameters: <core error>", a record that does not cover the
 *     start time, a motion-base limit at the start (hexapod_limits = 'error');
 *   fmi2DoStep: past the end of a recorded motion (names the file, the time and the
 *     record's end), a motion-base limit (error mode), both at t + h; flag mode: one
 *     fmi2Warning per channel, hexapod_limit_exceeded = 1 while exceeded.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model_api.h"
#include "model_vars.h"
#include "ship_core.h"

typedef struct {
    /* parameters */
    double amp[3][SHIP_N_SLOTS], period[3][SHIP_N_SLOTS], phase[3][SHIP_N_SLOTS];
    double ramp_time, froude_scale, hs, tp, gamma;
    char *motion_source, *spectrum, *rao_file, *record_file, *record_interpolation, *hexapod_limits, *ramp_shape;
    int seed, n_components, hexapod;
    double hex_base_radius, hex_platform_radius, hex_neutral_height, hex_reference_offset;
    double hex_base_angle[6], hex_platform_angle[6], hex_limit[9];
    /* internal state (ShipMotion adapter: _state, _motion, _base, _legs, _flag, _warned, _mode) */
    int have_state;
    double state[9];
    ShipMotion *motion; /* heap: built at exitInitializationMode */
    int have_base, mode;
    MotionBase base;
    int have_legs;
    HexLegs legs;
    double flag;
    unsigned long warned; /* bit hex_violation_key(v): warned once */
    /* initialization-mode preview of the outputs (recomputed after any change) */
    int preview_valid, preview_ok;
    double preview[9];
} Ship;
#define MODEL_STRUCT Ship

const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {
    BIND_REAL(surge_amplitude_1, amp[0][0]), BIND_REAL(surge_period_1, period[0][0]), BIND_REAL(surge_phase_1, phase[0][0]),
    BIND_REAL(surge_amplitude_2, amp[0][1]), BIND_REAL(surge_period_2, period[0][1]), BIND_REAL(surge_phase_2, phase[0][1]),
    BIND_REAL(surge_amplitude_3, amp[0][2]), BIND_REAL(surge_period_3, period[0][2]), BIND_REAL(surge_phase_3, phase[0][2]),
    BIND_REAL(heave_amplitude_1, amp[1][0]), BIND_REAL(heave_period_1, period[1][0]), BIND_REAL(heave_phase_1, phase[1][0]),
    BIND_REAL(heave_amplitude_2, amp[1][1]), BIND_REAL(heave_period_2, period[1][1]), BIND_REAL(heave_phase_2, phase[1][1]),
    BIND_REAL(heave_amplitude_3, amp[1][2]), BIND_REAL(heave_period_3, period[1][2]), BIND_REAL(heave_phase_3, phase[1][2]),
    BIND_REAL(pitch_amplitude_1, amp[2][0]), BIND_REAL(pitch_period_1, period[2][0]), BIND_REAL(pitch_phase_1, phase[2][0]),
    BIND_REAL(pitch_amplitude_2, amp[2][1]), BIND_REAL(pitch_period_2, period[2][1]), BIND_REAL(pitch_phase_2, phase[2][1]),
    BIND_REAL(pitch_amplitude_3, amp[2][2]), BIND_REAL(pitch_period_3, period[2][2]), BIND_REAL(pitch_phase_3, phase[2][2]),
    BIND_REAL(ramp_time, ramp_time),
    BIND_CUSTOM(x, MODEL_REAL), BIND_CUSTOM(x_dot, MODEL_REAL), BIND_CUSTOM(x_ddot, MODEL_REAL),
    BIND_CUSTOM(z, MODEL_REAL), BIND_CUSTOM(z_dot, MODEL_REAL), BIND_CUSTOM(z_ddot, MODEL_REAL),
    BIND_CUSTOM(theta, MODEL_REAL), BIND_CUSTOM(theta_dot, MODEL_REAL), BIND_CUSTOM(theta_ddot, MODEL_REAL),
    BIND_STRING(motion_source, motion_source),
    BIND_REAL(froude_scale, froude_scale),
    BIND_STRING(spectrum, spectrum),
    BIND_REAL(Hs, hs),
    BIND_REAL(Tp, tp),
    BIND_REAL(gamma, gamma),
    BIND_INTEGER(seed, seed),
    BIND_INTEGER(n_components, n_components),
    BIND_STRING(rao_file, rao_file),
    BIND_STRING(record_file, record_file),
    BIND_STRING(record_interpolation, record_interpolation),
    BIND_BOOLEAN(hexapod, hexapod),
    BIND_STRING(hexapod_limits, hexapod_limits),
    BIND_REAL(hexapod_base_radius, hex_base_radius),
    BIND_REAL(hexapod_platform_radius, hex_platform_radius),
    BIND_REAL(hexapod_neutral_height, hex_neutral_height),
    BIND_REAL(hexapod_reference_offset, hex_reference_offset),
    BIND_REAL(hexapod_base_angle_1, hex_base_angle[0]), BIND_REAL(hexapod_base_angle_2, hex_base_angle[1]),
    BIND_REAL(hexapod_base_angle_3, hex_base_angle[2]), BIND_REAL(hexapod_base_angle_4, hex_base_angle[3]),
    BIND_REAL(hexapod_base_angle_5, hex_base_angle[4]), BIND_REAL(hexapod_base_angle_6, hex_base_angle[5]),
    BIND_REAL(hexapod_platform_angle_1, hex_platform_angle[0]),
    BIND_REAL(hexapod_platform_angle_2, hex_platform_angle[1]),
    BIND_REAL(hexapod_platform_angle_3, hex_platform_angle[2]),
    BIND_REAL(hexapod_platform_angle_4, hex_platform_angle[3]),
    BIND_REAL(hexapod_platform_angle_5, hex_platform_angle[4]),
    BIND_REAL(hexapod_platform_angle_6, hex_platform_angle[5]),
    BIND_REAL(hexapod_limit_surge, hex_limit[0]),
    BIND_REAL(hexapod_limit_sway, hex_limit[1]),
    BIND_REAL(hexapod_limit_heave, hex_limit[2]),
    BIND_REAL(hexapod_limit_roll, hex_limit[3]),
    BIND_REAL(hexapod_limit_pitch, hex_limit[4]),
    BIND_REAL(hexapod_limit_yaw, hex_limit[5]),
    BIND_REAL(hexapod_limit_stroke, hex_limit[6]),
    BIND_REAL(hexapod_limit_speed, hex_limit[7]),
    BIND_REAL(hexapod_limit_acceleration, hex_limit[8]),
    BIND_CUSTOM(elevation, MODEL_REAL),
    BIND_CUSTOM(leg_stroke_1, MODEL_REAL), BIND_CUSTOM(leg_stroke_2, MODEL_REAL),
    BIND_CUSTOM(leg_stroke_3, MODEL_REAL), BIND_CUSTOM(leg_stroke_4, MODEL_REAL),
    BIND_CUSTOM(leg_stroke_5, MODEL_REAL), BIND_CUSTOM(leg_stroke_6, MODEL_REAL),
    BIND_CUSTOM(leg_rate_1, MODEL_REAL), BIND_CUSTOM(leg_rate_2, MODEL_REAL),
    BIND_CUSTOM(leg_rate_3, MODEL_REAL), BIND_CUSTOM(leg_rate_4, MODEL_REAL),
    BIND_CUSTOM(leg_rate_5, MODEL_REAL), BIND_CUSTOM(leg_rate_6, MODEL_REAL),
    BIND_CUSTOM(leg_acceleration_1, MODEL_REAL), BIND_CUSTOM(leg_acceleration_2, MODEL_REAL),
    BIND_CUSTOM(leg_acceleration_3, MODEL_REAL), BIND_CUSTOM(leg_acceleration_4, MODEL_REAL),
    BIND_CUSTOM(leg_acceleration_5, MODEL_REAL), BIND_CUSTOM(leg_acceleration_6, MODEL_REAL),
    BIND_CUSTOM(hexapod_limit_exceeded, MODEL_REAL),
    BIND_STRING(ramp_shape, ramp_shape),
};

/* ---- logging at an explicit time (t + h in doStep; NAN = "at initialization") -------- */

#ifdef MODEL_API_HAS_AT
#define ERROR_AT(inst, time, text) model_error_at((inst), (time), "%s", (text))
#define WARN_AT(inst, time, text) model_log_at((inst), fmi2Warning, (time), "%s", (text))
#else /* older glue: the message carries model_time() instead */
#define ERROR_AT(inst, time, text) model_error((inst), "%s", (text))
#define WARN_AT(inst, time, text) model_log((inst), fmi2Warning, "%s", (text))
#endif

/* ---- parameters -> core ------------------------------------------------------------- */

static void motion_params(const Ship *m, ShipParams *p) {
    int d, k;
    ship_default_params(p);
    for (d = 0; d < 3; d++)
        for (k = 0; k < SHIP_N_SLOTS; k++) {
            p->amplitude[d][k] = m->amp[d][k];
            p->period[d][k] = m->period[d][k];
            p->phase[d][k] = m->phase[d][k];
        }
    p->ramp_time = m->ramp_time;
    p->ramp_shape = m->ramp_shape ? m->ramp_shape : "";
    p->froude_scale = m->froude_scale;
    p->motion_source = m->motion_source ? m->motion_source : "";
    p->spectrum = m->spectrum ? m->spectrum : "";
    p->hs = m->hs;
    p->tp = m->tp;
    p->gamma = m->gamma;
    p->seed = m->seed;
    p->n_components = m->n_components;
    p->rao_file = m->rao_file ? m->rao_file : "";
    p->record_file = m->record_file ? m->record_file : "";
    p->record_interpolation = m->record_interpolation ? m->record_interpolation : "";
}

static void hex_params(const Ship *m, HexParams *p) {
    int i;
    p->limits_mode = m->hexapod_limits ? m->hexapod_limits : "";
    p->base_radius = m->hex_base_radius;
    p->platform_radius = m->hex_platform_radius;
    p->neutral_height = m->hex_neutral_height;
    p->reference_offset = m->hex_reference_offset;
    for (i = 0; i < 6; i++) {
        p->base_angle[i] = m->hex_base_angle[i];
        p->platform_angle[i] = m->hex_platform_angle[i];
    }
    for (i = 0; i < 9; i++) p->limit[i] = m->hex_limit[i];
}

static void free_motion(Ship *m) {
    if (m->motion) {
        ship_motion_free(m->motion);
        free(m->motion);
        m->motion = NULL;
    }
}

/* ---- hooks ------------------------------------------------------------------------------ */

static fmi2Status update(ModelInstance *inst, void *p) {
    Ship *m = (Ship *)p;
    (void)inst;
    m->preview_valid = 0;
    return fmi2OK;
}

/* the values at the current time for the parameters set so far (ShipMotion._output in
 * initialization mode); NaN if they describe no motion */
static void compute_preview(ModelInstance *inst, Ship *m) {
    ShipParams p;
    ShipMotion mo;
    ShipError err;
    motion_params(m, &p);
    m->preview_ok = 0;
    if (ship_motion_build(&p, NULL, &mo, &err) == 0) {
        if (ship_motion_evaluate(&mo, model_time(inst), m->preview, &err) == 0) m->preview_ok = 1;
        ship_motion_free(&mo);
    }
    m->preview_valid = 1;
}

static fmi2Status get_real(ModelInstance *inst, void *p, fmi2ValueReference vr, fmi2Real *value) {
    Ship *m = (Ship *)p;
    if (vr >= VR_x && vr <= VR_theta_ddot) {
        int i = (int)(vr - VR_x);
        if (m->have_state) {
            *value = m->state[i];
        } else {
            if (!m->preview_valid) compute_preview(inst, m);
            *value = m->preview_ok ? m->preview[i] : NAN;
        }
        return fmi2OK;
    }
    if (vr == VR_elevation) {
        *value = m->motion ? ship_motion_elevation(m->motion, model_time(inst)) : 0.0;
        return fmi2OK;
    }
    if (vr == VR_hexapod_limit_exceeded) {
        *value = m->flag;
        return fmi2OK;
    }
    if (vr >= VR_leg_stroke_1 && vr <= VR_leg_acceleration_6) {
        int i = (int)(vr - VR_leg_stroke_1), q = i / 6, leg = i % 6;
        if (!m->have_legs) *value = 0.0;
        else *value = q == 0 ? m->legs.stroke[leg] : (q == 1 ? m->legs.rate[leg] : m->legs.acceleration[leg]);
        return fmi2OK;
    }
    return model_error(inst, "no readable variable with value reference %u", (unsigned)vr);
}

/* ShipMotion._follow(t): motion and legs at t; a limit violation fails (error mode,
 * after the state is updated, as in Python) or flags and warns once per channel */
static fmi2Status follow(ModelInstance *inst, Ship *m, double t) {
    ShipError err;
    double st[9];
    HexViolation v[24];
    int nv, i;
    if (ship_motion_evaluate(m->motion, t, st, &err)) return ERROR_AT(inst, t, err.msg);
    memcpy(m->state, st, sizeof st);
    m->have_state = 1;
    if (!m->have_base) return fmi2OK;
    nv = hex_at(&m->base, m->state, t, m->mode != HEX_MODE_OFF, &m->legs, v);
    m->have_legs = 1;
    m->flag = nv ? 1.0 : 0.0;
    if (nv && m->mode == HEX_MODE_ERROR) {
        StrBuf b;
        fmi2Status s;
        sb_init(&b);
        hex_violation_text(&v[0], &b);
        sb_puts(&b, " (set hexapod_limits = 'flag' to continue with a flag)");
        s = ERROR_AT(inst, t, b.s ? b.s : "");
        sb_free(&b);
        return s;
    }
    for (i = 0; i < nv; i++) {
        unsigned long bit = 1UL << hex_violation_key(&v[i]);
        if (!(m->warned & bit)) {
            StrBuf b;
            m->warned |= bit;
            sb_init(&b);
            hex_violation_text(&v[i], &b);
            WARN_AT(inst, t, b.s ? b.s : "");
            sb_free(&b);
        }
    }
    return fmi2OK;
}

static fmi2Status exit_init(ModelInstance *inst, void *p) {
    Ship *m = (Ship *)p;
    double t = model_time(inst);
    ShipParams sp;
    ShipError err;
    ShipMotion *mo;
    free_motion(m);
    m->have_state = m->have_base = m->have_legs = 0;
    motion_params(m, &sp);
    mo = (ShipMotion *)calloc(1, sizeof *mo);
    if (!mo) return model_error(inst, "out of memory");
    if (ship_motion_build(&sp, NULL, mo, &err)) {
        free(mo);
        if (ship_error_is_dualcrane(&err)) return model_error(inst, "invalid ship motion parameters: %s", err.msg);
        {
            /* fmuvars.guarded: any other exception, logged "at initialization" */
            StrBuf b;
            fmi2Status s;
            sb_init(&b);
            sb_printf(&b, "exit_initialization_mode raised %s: %s", err.type, err.msg);
            s = ERROR_AT(inst, NAN, b.s ? b.s : "");
            sb_free(&b);
            return s;
        }
    }
    m->motion = mo;
    if (m->hexapod) {
        HexParams hp;
        hex_params(m, &hp);
        if (hex_from_parameters(&hp, &m->base, &m->mode, &err))
            return model_error(inst, "invalid motion-base parameters: %s", err.msg);
        m->have_base = 1;
    }
    return follow(inst, m, t);
}

static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {
    Ship *m = (Ship *)p;
    if (!m->motion) return model_error(inst, "doStep before a successful fmi2ExitInitializationMode");
    return follow(inst, m, t + h);
}

/* ---- heap memory: FMU state copy / free / serialization --------------------------------- */

static fmi2Status copy_state(ModelInstance *inst, void *dst, const void *src) {
    Ship *d = (Ship *)dst;
    const Ship *s = (const Ship *)src;
    d->motion = NULL;
    if (s->motion) {
        d->motion = (ShipMotion *)calloc(1, sizeof(ShipMotion));
        if (!d->motion || ship_motion_copy(d->motion, s->motion)) {
            free(d->motion);
            d->motion = NULL;
            return model_error(inst, "out of memory copying the FMU state");
        }
    }
    return fmi2OK;
}

static void release(ModelInstance *inst, void *p) {
    (void)inst;
    free_motion((Ship *)p);
}

static int write_cb(void *ctx, const void *data, size_t n) { return model_write((ModelWriter *)ctx, data, n); }
static int read_cb(void *ctx, void *data, size_t n) { return model_read((ModelReader *)ctx, data, n); }

static fmi2Status serialize(ModelInstance *inst, const void *p, ModelWriter *out) {
    const Ship *m = (const Ship *)p;
    int has = m->motion != NULL;
    if (model_write(out, &has, sizeof has)) return model_error(inst, "cannot serialize the FMU state");
    if (has && ship_motion_serialize(m->motion, write_cb, out))
        return model_error(inst, "cannot serialize the FMU state");
    return fmi2OK;
}

static fmi2Status deserialize(ModelInstance *inst, void *p, ModelReader *in) {
    Ship *m = (Ship *)p;
    int has = 0;
    m->motion = NULL;
    m->preview_valid = 0;
    if (model_read(in, &has, sizeof has)) return model_error(inst, "malformed serialized FMU state");
    if (has) {
        ShipMotion *mo = (ShipMotion *)calloc(1, sizeof *mo);
        if (!mo) return model_error(inst, "out of memory");
        if (ship_motion_deserialize(mo, read_cb, in)) {
            free(mo);
            return model_error(inst, "malformed serialized FMU state (ship motion)");
        }
        m->motion = mo;
    }
    return fmi2OK;
}

const ModelHooks MODEL_HOOKS = {
    .size = sizeof(Ship),
    .exit_init = exit_init,
    .do_step = do_step,
    .update = update,
    .get_real = get_real,
    .copy = copy_state,
    .release = release,
    .serialize = serialize,
    .deserialize = deserialize,
};
