/*
 * c_floor.c -- the speed floor of dualcrane's closed loop: the ik_compensation system
 * (ship motion, IK compensator, four actuators, payload plant) as ONE C program that calls
 * the native FMUs' C cores directly, with no FMI, no master and no recording.
 *
 *   c_floor PARAMS [--repeat N]
 *
 * PARAMS is a text file of "component.variable value" lines (benchmarks/c_floor/c_floor.py
 * writes it from a parameter set, e.g. systems/ik_compensation/parameters/Run37/<comp>.ssv,
 * and the set's dualcrane.scenario annotation: experiment.start_time/stop_time/step).  A
 * variable not in the file has the start value of the FMU's modelDescription (the
 * defaults below); a name the program does not know, or a value of a feature it does not
 * model (another motion source, the hexapod, reference sensing, ...), is refused.
 *
 * What it computes is what our master's default ("ordered") algorithm computes on the
 * native FMUs, operation for operation, so the two agree to round-off:
 *   t_k = t0 + k h (k counted in integers, as the master does);
 *   at t_k: the IK map of the states at t_k (ship, actuator positions and rates, payload
 *     pose and velocity) -> the four rate commands and their time derivatives
 *     (ik_rates_and_derivatives, eps = 1e-4 s: what the IKController FMU outputs);
 *   then every component steps from t_k to t_k + h on its inputs at t_k:
 *     ship motion: evaluated at t_k + h (ship_motion_evaluate; the ShipMotion FMU's doStep);
 *     actuators: exact discretization of Eq. IV.12 over h for the command held over the
 *       step as u(t_k) + u'(t_k) tau (the ssd connects rate_command AND rate_command_dot,
 *       so the held signal is the IK's first-order prediction -- a zero-order hold,
 *       u' = 0, is another system: J_L+theta 0.100 m instead of 0.044 m on Run37;
 *       expm_small, cached for h, as fmus/actuators/native/actuator.c does -- that file
 *       is the FMU model, so its 20-line update is repeated here);
 *     plant: pc_step (one RK4 step on the Taylor extrapolation of the inputs at t_k, the
 *       constraint projection, the slack-cable check).
 *   J_L+theta (dualcrane.core.metrics.displacement_metrics): the left-point Euler mean of
 *   sqrt(x~^2 + z~^2 + (L_p theta~)^2), L_p = dp1 + dp2, displacements relative to t0.
 *
 * Output: "key=value" lines: cpu_s (process CPU time of one run: set-up, initial state and
 * every step; the median of --repeat runs), cpu_runs, wall_s, steps, J_l_theta (%.17g),
 * and the final payload state.  Exit status 1 on a physics error (message on stderr), 2 on
 * bad input.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif
#define _POSIX_C_SOURCE 199309L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "crane_geometry.h"
#include "expm.h"
#include "ik_core.h"
#include "plant_core.h"
#include "ship_core.h"

/* ---- parameters ------------------------------------------------------------------------ */

#define NACT 4
static const char *const ACT_NAMES[NACT] = {"luff1", "luff2", "hoist1", "hoist2"};
static const char *const DOF_NAMES[3] = {"surge", "heave", "pitch"};

typedef struct {
    double start_time, stop_time, step;
    /* ship (ShipMotion) */
    double amp[3][SHIP_N_SLOTS], period[3][SHIP_N_SLOTS], phase[3][SHIP_N_SLOTS], ramp_time, froude_scale;
    char motion_source[32];
    int hexapod;
    /* plant (DualCranePlant) */
    cg_geometry pgeom;
    double c_x, c_z, c_theta, Ib1, Ib2, payload_x0, payload_z0, payload_theta0;
    int start_in_equilibrium;
    char ship_translation_frame[32], extrapolation[32];
    double rtol, atol; /* checked by the FMU, unused by the RK4 core */
    /* ik (IKController) */
    cg_geometry igeom;
    double W[16];
    char W_scheme[64], payload_sensing[32], row3[32];
    int predict_outputs;
    /* actuators (LuffActuator x 2, HoistActuator x 2) */
    double position0[NACT], bandwidth[NACT], damping[NACT];
} Params;

/* the start values of the FMUs' modelDescriptions */
static void default_params(Params *p) {
    int d, k, i;
    memset(p, 0, sizeof *p);
    p->start_time = 0.0;
    p->stop_time = 100.0;
    p->step = 0.01;
    for (d = 0; d < 3; d++)
        for (k = 0; k < SHIP_N_SLOTS; k++) {
            p->amp[d][k] = 0.0;
            p->period[d][k] = 10.0;
            p->phase[d][k] = 0.0;
        }
    p->ramp_time = 5.0;
    p->froude_scale = 1.0;
    strcpy(p->motion_source, "sinusoids");
    p->hexapod = 0;
    cg_geometry_default(&p->pgeom);
    p->pgeom.Lb1 = p->pgeom.Lb2 = 33.941125496954285;
    p->c_x = p->c_z = p->c_theta = 0.0;
    p->Ib1 = p->Ib2 = 5.0e6;
    p->payload_x0 = 0.0;
    p->payload_z0 = -5.0;
    p->payload_theta0 = 0.0;
    p->start_in_equilibrium = 1;
    strcpy(p->ship_translation_frame, "inertial");
    strcpy(p->extrapolation, "taylor");
    p->rtol = p->atol = 1e-10;
    p->igeom = p->pgeom;
    for (i = 0; i < 16; i++) p->W[i] = (i % 5 == 0) ? 1.0 : 0.0;
    strcpy(p->W_scheme, "custom");
    strcpy(p->payload_sensing, "measured");
    strcpy(p->row3, "derived");
    p->predict_outputs = 0;
    for (i = 0; i < NACT; i++) {
        p->position0[i] = 0.0;
        p->bandwidth[i] = 500.0;
        p->damping[i] = 1.0;
    }
}

static int parse_bool(const char *v, int *out) {
    if (!strcmp(v, "true") || !strcmp(v, "1")) *out = 1;
    else if (!strcmp(v, "false") || !strcmp(v, "0")) *out = 0;
    else return -1;
    return 0;
}

static int parse_real(const char *v, double *out) {
    char *end;
    *out = strtod(v, &end);
    return (end == v || *end) ? -1 : 0;
}

static int copy_str(const char *v, char *dst, size_t cap) {
    if (strlen(v) >= cap) return -1;
    strcpy(dst, v);
    return 0;
}

/* a geometry parameter of CraneGeometry (ds1 ... g) */
static double *geometry_field(cg_geometry *g, const char *name) {
    int i;
    for (i = 0; i < 9; i++)
        if (!strcmp(name, CG_GEOMETRY_NAMES[i])) return cg_geometry_field(g, i);
    return NULL;
}

/* one "component.variable value" line; 0, or -1 for an unknown name or a bad value */
static int set_param(Params *p, const char *comp, const char *var, const char *val) {
    double *f;
    int d, k, i;
    char name[64];
    if (!strcmp(comp, "experiment")) {
        if (!strcmp(var, "start_time")) return parse_real(val, &p->start_time);
        if (!strcmp(var, "stop_time")) return parse_real(val, &p->stop_time);
        if (!strcmp(var, "step")) return parse_real(val, &p->step);
        return -1;
    }
    if (!strcmp(comp, "ship")) {
        for (d = 0; d < 3; d++)
            for (k = 0; k < SHIP_N_SLOTS; k++) {
                snprintf(name, sizeof name, "%s_amplitude_%d", DOF_NAMES[d], k + 1);
                if (!strcmp(var, name)) return parse_real(val, &p->amp[d][k]);
                snprintf(name, sizeof name, "%s_period_%d", DOF_NAMES[d], k + 1);
                if (!strcmp(var, name)) return parse_real(val, &p->period[d][k]);
                snprintf(name, sizeof name, "%s_phase_%d", DOF_NAMES[d], k + 1);
                if (!strcmp(var, name)) return parse_real(val, &p->phase[d][k]);
            }
        if (!strcmp(var, "ramp_time")) return parse_real(val, &p->ramp_time);
        if (!strcmp(var, "froude_scale")) return parse_real(val, &p->froude_scale);
        if (!strcmp(var, "motion_source")) return copy_str(val, p->motion_source, sizeof p->motion_source);
        if (!strcmp(var, "hexapod")) return parse_bool(val, &p->hexapod);
        return -1;
    }
    if (!strcmp(comp, "plant")) {
        if ((f = geometry_field(&p->pgeom, var))) return parse_real(val, f);
        if (!strcmp(var, "c_x")) return parse_real(val, &p->c_x);
        if (!strcmp(var, "c_z")) return parse_real(val, &p->c_z);
        if (!strcmp(var, "c_theta")) return parse_real(val, &p->c_theta);
        if (!strcmp(var, "Ib1")) return parse_real(val, &p->Ib1);
        if (!strcmp(var, "Ib2")) return parse_real(val, &p->Ib2);
        if (!strcmp(var, "payload_x0")) return parse_real(val, &p->payload_x0);
        if (!strcmp(var, "payload_z0")) return parse_real(val, &p->payload_z0);
        if (!strcmp(var, "payload_theta0")) return parse_real(val, &p->payload_theta0);
        if (!strcmp(var, "start_in_equilibrium")) return parse_bool(val, &p->start_in_equilibrium);
        if (!strcmp(var, "ship_translation_frame"))
            return copy_str(val, p->ship_translation_frame, sizeof p->ship_translation_frame);
        if (!strcmp(var, "extrapolation")) return copy_str(val, p->extrapolation, sizeof p->extrapolation);
        if (!strcmp(var, "rtol")) return parse_real(val, &p->rtol);
        if (!strcmp(var, "atol")) return parse_real(val, &p->atol);
        return -1;
    }
    if (!strcmp(comp, "ik")) {
        if ((f = geometry_field(&p->igeom, var))) return parse_real(val, f);
        for (i = 0; i < 16; i++) {
            snprintf(name, sizeof name, "W_%d%d", i / 4 + 1, i % 4 + 1);
            if (!strcmp(var, name)) return parse_real(val, &p->W[i]);
        }
        if (!strcmp(var, "W_scheme")) return copy_str(val, p->W_scheme, sizeof p->W_scheme);
        if (!strcmp(var, "payload_sensing")) return copy_str(val, p->payload_sensing, sizeof p->payload_sensing);
        if (!strcmp(var, "row3")) return copy_str(val, p->row3, sizeof p->row3);
        if (!strcmp(var, "predict_outputs")) return parse_bool(val, &p->predict_outputs);
        return -1;
    }
    for (i = 0; i < NACT; i++)
        if (!strcmp(comp, ACT_NAMES[i])) {
            if (!strcmp(var, "position0")) return parse_real(val, &p->position0[i]);
            if (!strcmp(var, "bandwidth")) return parse_real(val, &p->bandwidth[i]);
            if (!strcmp(var, "damping")) return parse_real(val, &p->damping[i]);
            return -1;
        }
    return -1;
}

static int read_params(const char *path, Params *p) {
    FILE *f = fopen(path, "r");
    char line[1024];
    int lineno = 0;
    if (!f) {
        fprintf(stderr, "c_floor: cannot open %s\n", path);
        return -1;
    }
    while (fgets(line, sizeof line, f)) {
        char key[256], val[512], *dot;
        size_t n;
        lineno++;
        n = strlen(line);
        while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = 0;
        if (!n || line[0] == '#') continue;
        val[0] = 0;
        if (sscanf(line, "%255s %511[^\n]", key, val) < 1 || !(dot = strchr(key, '.'))) {
            fprintf(stderr, "c_floor: %s:%d: expected 'component.variable value'\n", path, lineno);
            fclose(f);
            return -1;
        }
        *dot = 0;
        if (set_param(p, key, dot + 1, val)) {
            fprintf(stderr, "c_floor: %s:%d: %s.%s = '%s': unknown to this program or not a valid value\n", path,
                    lineno, key, dot + 1, val);
            fclose(f);
            return -1;
        }
    }
    fclose(f);
    return 0;
}

/* what the floor models: the rest is refused rather than silently ignored */
static int check_supported(const Params *p) {
    const char *why = NULL;
    if (strcmp(p->motion_source, "sinusoids")) why = "ship.motion_source other than 'sinusoids'";
    else if (p->hexapod) why = "ship.hexapod = true";
    else if (strcmp(p->payload_sensing, "measured")) why = "ik.payload_sensing other than 'measured'";
    else if (pc_ship_frame_from_name(p->ship_translation_frame) < 0) why = "plant.ship_translation_frame";
    else if (strcmp(p->extrapolation, "taylor") && strcmp(p->extrapolation, "hold")) why = "plant.extrapolation";
    else if (strcmp(p->row3, "derived") && strcmp(p->row3, "listing")) why = "ik.row3";
    else if (!(p->step > 0.0) || !(p->stop_time > p->start_time)) why = "the time grid";
    if (why) {
        fprintf(stderr, "c_floor: not modelled here: %s\n", why);
        return -1;
    }
    return 0;
}

/* ---- actuators: fmus/actuators/native/actuator.c's discretization and update ---------- */

typedef struct {
    double wn, zeta, x[3];
    double Ad[3][3], Bd[3], Bd1[3];
} Actuator;

static int act_discretize(Actuator *a, double h) {
    double wn = a->wn, zeta = a->zeta;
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
    if (expm_small(M, 5, E) != 0) return -1;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) a->Ad[i][j] = E[i * 5 + j];
        a->Bd[i] = E[i * 5 + 3];
        a->Bd1[i] = E[i * 5 + 4];
    }
    return 0;
}

static void act_step(Actuator *a, double u, double ud) {
    double y[3];
    int i;
    for (i = 0; i < 3; ++i) {
        double acc = fma(a->Ad[i][2], a->x[2], fma(a->Ad[i][0], a->x[0], a->Ad[i][1] * a->x[1]));
        y[i] = acc + a->Bd[i] * u + a->Bd1[i] * ud;
    }
    for (i = 0; i < 3; ++i) a->x[i] = y[i];
}

/* ---- one run ----------------------------------------------------------------------------- */

/* the ship state (x, x', x'', z, z', z'', theta, theta', theta'') as the plant and the IK take it */
static void ship_structs(const double s[9], pc_ship *ps, ik_ship *is) {
    ps->x = is->x = s[SHIP_X];
    ps->x_dot = is->x_dot = s[SHIP_X_DOT];
    ps->x_ddot = is->x_ddot = s[SHIP_X_DDOT];
    ps->z = is->z = s[SHIP_Z];
    ps->z_dot = is->z_dot = s[SHIP_Z_DOT];
    ps->z_ddot = is->z_ddot = s[SHIP_Z_DDOT];
    ps->theta = is->theta = s[SHIP_TH];
    ps->theta_dot = is->theta_dot = s[SHIP_TH_DOT];
    ps->theta_ddot = is->theta_ddot = s[SHIP_TH_DDOT];
}

typedef struct {
    double J_l_theta, y[6];
    long steps;
} Result;

static int run(const Params *P, Result *res) {
    ShipParams sp;
    ShipMotion mo;
    ShipError serr;
    pc_ship pship;
    ik_ship iship;
    pc_params pp;
    ik_controller ctrl;
    Actuator act[NACT];
    double s[9], y[6], crane[PC_NCRANE], W[16], pose0[3], x0, z0, th0, Lp, acc = 0.0, t0 = P->start_time;
    double h = P->step;
    char msg[4096];
    long k, n;
    int d, i, rc, cable;

    /* the master's time grid (check_time_grid, end = "floor"): t_k = t0 + k h, n full steps */
    {
        double x = (P->stop_time - t0) / h;
        n = (long)nearbyint(x);
        if (fabs(x - (double)n) > 1e-6) n = (long)floor(x);
    }

    /* ship motion (the ShipMotion FMU's exit_init) */
    ship_default_params(&sp);
    for (d = 0; d < 3; d++)
        for (i = 0; i < SHIP_N_SLOTS; i++) {
            sp.amplitude[d][i] = P->amp[d][i];
            sp.period[d][i] = P->period[d][i];
            sp.phase[d][i] = P->phase[d][i];
        }
    sp.ramp_time = P->ramp_time;
    sp.froude_scale = P->froude_scale;
    sp.motion_source = P->motion_source;
    if (ship_motion_build(&sp, NULL, &mo, &serr) || ship_motion_evaluate(&mo, t0, s, &serr)) {
        fprintf(stderr, "c_floor: ship motion: %s: %s\n", serr.type, serr.msg);
        return 2;
    }

    /* actuators at rest at position0 */
    for (i = 0; i < NACT; i++) {
        act[i].wn = P->bandwidth[i];
        act[i].zeta = P->damping[i];
        act[i].x[0] = P->position0[i];
        act[i].x[1] = act[i].x[2] = 0.0;
        if (act_discretize(&act[i], h)) {
            fprintf(stderr, "c_floor: %s: no discretization for h = %g\n", ACT_NAMES[i], h);
            return 2;
        }
    }

    /* plant: parameters and the initial state (the DualCranePlant FMU's exit_init) */
    memset(&pp, 0, sizeof pp);
    pc_params_default(&pp);
    pp.geom = P->pgeom;
    pp.c_x = P->c_x;
    pp.c_z = P->c_z;
    pp.c_theta = P->c_theta;
    pp.Ib1 = P->Ib1;
    pp.Ib2 = P->Ib2;
    pp.extrapolation = strcmp(P->extrapolation, "hold") ? PC_EXTRAP_TAYLOR : PC_EXTRAP_HOLD;
    pp.n_substeps = 1;
    pp.ship_frame = pc_ship_frame_from_name(P->ship_translation_frame);
    for (i = 0; i < NACT; i++) {
        crane[3 * i] = act[i].x[0];
        crane[3 * i + 1] = act[i].x[1];
        crane[3 * i + 2] = act[i].x[2];
    }
    pose0[0] = P->payload_x0;
    pose0[1] = P->payload_z0;
    pose0[2] = P->payload_theta0;
    ship_structs(s, &pship, &iship);
    rc = pc_initial_state(&pp, pose0, P->start_in_equilibrium, &pship, crane, y, msg, sizeof msg);
    if (rc != PC_OK) {
        fprintf(stderr, "c_floor: plant initial state: %s\n", msg);
        return 1;
    }

    /* IK controller (the IKController FMU's exit_init) */
    memcpy(W, P->W, sizeof W);
    if (strcmp(P->W_scheme, "custom") && ik_weighting_matrix(P->W_scheme, &P->igeom, W)) {
        fprintf(stderr, "c_floor: ik.W_scheme '%s' unknown\n", P->W_scheme);
        return 2;
    }
    memset(&ctrl, 0, sizeof ctrl);
    ctrl.geom = P->igeom;
    ctrl.payload_sensing = IK_SENSING_MEASURED;
    ctrl.row3 = strcmp(P->row3, "listing") ? IK_ROW3_DERIVED : IK_ROW3_LISTING;
    if (ik_set_weighting(&ctrl, W, msg, sizeof msg) != IK_OK) {
        fprintf(stderr, "c_floor: ik: %s\n", msg);
        return 2;
    }

    x0 = y[0];
    z0 = y[1];
    th0 = y[2];
    Lp = P->pgeom.dp1 + P->pgeom.dp2;
    for (k = 0; k < n; k++) {
        double t = t0 + (double)k * h, dt = (t0 + (double)(k + 1) * h) - t;
        double cp[4], cr[4], u[4], ud[4], rho1, rho2, cnd;
        /* J_L+theta: the sample at t_k, left-point rule */
        {
            double xt = y[0] - x0, zt = y[1] - z0, tht = Lp * (y[2] - th0);
            acc += sqrt(xt * xt + zt * zt + tht * tht) * dt;
        }
        /* IK at t_k: rate commands and their derivatives */
        for (i = 0; i < NACT; i++) {
            cp[i] = act[i].x[0];
            cr[i] = act[i].x[1];
        }
        rc = ik_rates_and_derivatives(&ctrl, t, &iship, cp, cr, y, y + 3, 0.0, 0.0, 1e-4, u, ud, &rho1,
                                      &rho2, &cnd, msg, sizeof msg);
        if (rc != IK_OK) {
            fprintf(stderr, "c_floor: IK at t=%.17g: %s\n", t, msg);
            return 1;
        }
        /* the plant's inputs at t_k (before the actuators move) */
        for (i = 0; i < NACT; i++) {
            crane[3 * i] = act[i].x[0];
            crane[3 * i + 1] = act[i].x[1];
            crane[3 * i + 2] = act[i].x[2];
        }
        /* every component from t_k to t_k + h on its inputs at t_k */
        for (i = 0; i < NACT; i++) act_step(&act[i], u[i], ud[i]);
        rc = pc_step(&pp, y, t, h, &pship, crane, &cable, msg, sizeof msg);
        if (rc != PC_OK) {
            fprintf(stderr, "c_floor: plant step at t=%.17g: %s\n", t, msg);
            return 1;
        }
        if (ship_motion_evaluate(&mo, t + h, s, &serr)) {
            fprintf(stderr, "c_floor: ship motion at t=%.17g: %s\n", t + h, serr.msg);
            return 1;
        }
        ship_structs(s, &pship, &iship);
    }
    ship_motion_free(&mo);
    res->J_l_theta = acc / ((t0 + (double)n * h) - t0);
    memcpy(res->y, y, sizeof y);
    res->steps = n;
    return 0;
}

/* ---- main -------------------------------------------------------------------------------- */

static double seconds(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    Params P;
    Result r;
    int repeat = 1, i, rc = 0;
    double *cpu, *wall;
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        fprintf(stderr, "usage: c_floor PARAMS [--repeat N]\n");
        return 2;
    }
    for (i = 2; i < argc; i++) {
        if (!strcmp(argv[i], "--repeat") && i + 1 < argc) repeat = atoi(argv[++i]);
        else {
            fprintf(stderr, "c_floor: unknown argument %s\n", argv[i]);
            return 2;
        }
    }
    if (repeat < 1) repeat = 1;
    default_params(&P);
    if (read_params(argv[1], &P) || check_supported(&P)) return 2;
    cpu = calloc((size_t)repeat, sizeof *cpu);
    wall = calloc((size_t)repeat, sizeof *wall);
    if (!cpu || !wall) return 2;
    for (i = 0; i < repeat; i++) {
        double c0 = seconds(CLOCK_PROCESS_CPUTIME_ID), w0 = seconds(CLOCK_MONOTONIC);
        rc = run(&P, &r);
        cpu[i] = seconds(CLOCK_PROCESS_CPUTIME_ID) - c0;
        wall[i] = seconds(CLOCK_MONOTONIC) - w0;
        if (rc) return rc;
    }
    printf("steps=%ld\n", r.steps);
    printf("cpu_runs=");
    for (i = 0; i < repeat; i++) printf("%s%.6f", i ? "," : "", cpu[i]);
    printf("\n");
    qsort(cpu, (size_t)repeat, sizeof *cpu, cmp_double);
    qsort(wall, (size_t)repeat, sizeof *wall, cmp_double);
    printf("cpu_s=%.6f\n", repeat % 2 ? cpu[repeat / 2] : 0.5 * (cpu[repeat / 2 - 1] + cpu[repeat / 2]));
    printf("wall_s=%.6f\n", repeat % 2 ? wall[repeat / 2] : 0.5 * (wall[repeat / 2 - 1] + wall[repeat / 2]));
    printf("J_l_theta=%.17g\n", r.J_l_theta);
    printf("payload_final=%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", r.y[0], r.y[1], r.y[2], r.y[3], r.y[4], r.y[5]);
    free(cpu);
    free(wall);
    return 0;
}
