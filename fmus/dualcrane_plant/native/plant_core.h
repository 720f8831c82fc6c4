/* plant_core.h -- the payload plant of dualcrane/plant.py in C99 (no FMI here).
 *
 * A rigid payload (3 DOF, inertial pose q = (x8, z8, theta_p), z down) on two inextensible
 * hoist cables from two luffing jibs on a moving ship.  Every function is the twin of the
 * Python function of the same name in dualcrane/plant.py, expression for expression:
 *   pc_tip_kinematics   plant.tip_kinematics
 *   pc_solve            plant.solve            (the 5x5 system of Eq. II.25, Schur form)
 *   pc_derivatives      plant.derivatives
 *   pc_constraint_residuals plant.constraint_residuals
 *   pc_project          plant.project          (mass-weighted constraint projection)
 *   pc_outputs          plant.outputs
 *   pc_inputs_at        PlantSimulator.inputs_at (taylor / hold)
 *   pc_rk4_step         PlantSimulator.rk4_integrate, then project (fixed classical RK4)
 *   pc_step             PlantSimulator.step with the RK4 integrator (checks, slack cable)
 *   pc_step_cables      the same with the unilateral cable state (cable_model = unilateral):
 *                       pc_solve_active, pc_tension_lcp, pc_gaps, pc_snap_impulse,
 *                       pc_project_active, pc_outputs_active and PlantSimulator's
 *                       rk4_substep / _event / _apply_events / _integrate_unilateral
 *   pc_initial_state    the FMU adapter's _initial_state (equilibrium or given pose)
 *
 * Integrator: n_substeps (default 1) classical RK4 steps on derivatives() with the input
 * extrapolation, then project(), in PlantSimulator.rk4_integrate's operation order.
 *
 * ship_translation_frame (pc_params.ship_frame): 0 = "inertial" (default); 1 = "ship" (the
 * dissertation's convention, docs/errata.md#e24; dualcrane.core.plant.ship_frame_acceleration): the
 * payload responds to R(theta_s) a1 instead of a1 = (x_s'', z_s''), the jib tips to a1.
 * Everything about it is in ONE function, pc_ship_frame() in plant_core.c.
 *
 * Error model: functions return PC_OK or an error code; where Python raises an exception
 * that is not a dualcrane error (ZeroDivisionError, ValueError from math.cos(inf)) the
 * code says which, so the FMU binding can produce the same message.
 */
#ifndef PLANT_CORE_H
#define PLANT_CORE_H

#include <stddef.h>

#include "crane_geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
    PC_OK = 0,
    PC_ZERODIV = 1,       /* Python: ZeroDivisionError: float division by zero */
    PC_DOMAIN = 2,        /* Python: ValueError: math domain error (cos/sin of inf) */
    PC_NONFINITE_INPUT = 3, /* NonFiniteInputError (fmi2Error) */
    PC_SLACK = 4,         /* SlackCableError (fmi2Error) */
    PC_SIMULATION = 5,    /* SimulationError: state became non-finite (fmi2Discard) */
    PC_CONFIGURATION = 6  /* ConfigurationError (initial state) */
};

enum { PC_EXTRAP_TAYLOR = 0, PC_EXTRAP_HOLD = 1 };
enum { PC_FRAME_INERTIAL = 0, PC_FRAME_SHIP = 1 };
/* plant.CABLE_MODELS: "error" (default) | "unilateral" */
enum { PC_CABLE_ERROR = 0, PC_CABLE_UNILATERAL = 1 };

/* The unilateral mode's constants, plant.EVENT_TIME_TOL, GAP_TOL, SIMULTANEOUS_GAP,
 * REST_VELOCITY, MAX_EVENTS. */
#define PC_EVENT_TIME_TOL 1e-10
#define PC_GAP_TOL 1e-12
#define PC_SIMULTANEOUS_GAP 1e-9
#define PC_REST_VELOCITY 1e-4
#define PC_MAX_EVENTS 64

/* plant.PlantParams + the PlantSimulator options. */
typedef struct {
    cg_geometry geom;
    double c_x, c_z, c_theta, Ib1, Ib2;
    int extrapolation; /* PC_EXTRAP_TAYLOR (default) or PC_EXTRAP_HOLD */
    int n_substeps;    /* RK4 substeps per macro step, >= 1 (default 1) */
    int ship_frame;    /* PC_FRAME_INERTIAL (default) or PC_FRAME_SHIP */
    int cable_model;   /* PC_CABLE_ERROR (default) or PC_CABLE_UNILATERAL */
    double cable_restitution; /* e in [0, 1] (default 0) */
} pc_params;

/* The unilateral-cable state of PlantSimulator: engaged, peak_snap_impulse, peak_snap_tension. */
typedef struct {
    int engaged[2];      /* 1 = taut */
    double peak_impulse; /* N s */
    double peak_tension; /* N: impulse / substep */
    double residual;     /* m: PlantSimulator.constraint_residual (both cable models) */
} pc_cables;

/* ship.ShipState */
typedef struct {
    double x, x_dot, x_ddot, z, z_dot, z_ddot, theta, theta_dot, theta_ddot;
} pc_ship;

/* The crane tuple: (b1, b1', b1'', b2, b2', b2'', L1, L1', L1'', L2, L2', L2''). */
#define PC_NCRANE 12

/* plant.outputs, in the order of the FMU's feedthrough outputs. */
typedef struct {
    double payload_x_ddot, payload_z_ddot, payload_theta_ddot;
    double F1, F2, rho_I1, rho_I2, tau1, tau2, power, residual1, residual2;
    double constraint_residual;
} pc_outputs_t;

/* PlantParams() defaults (CraneGeometry(), no damping, Ib = 5e6, taylor, 1 substep, inertial). */
void pc_params_default(pc_params *p);

/* Name of ship_translation_frame values: "inertial", "ship"; returns -1 for an unknown name. */
int pc_ship_frame_from_name(const char *name);
/* Name of cable_model values: "error", "unilateral"; returns -1 for an unknown name. */
int pc_cable_model_from_name(const char *name);
/* Both cables taut, no snap yet. */
void pc_cables_init(pc_cables *c);

void pc_tip_kinematics(const pc_params *p, const pc_ship *ship, const double crane[PC_NCRANE],
                       double tips[2][6], int *err);
void pc_solve(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
              double out[5], int *err);
void pc_derivatives(const pc_params *p, const double y[6], const pc_ship *ship,
                    const double crane[PC_NCRANE], double dy[6], int *err);
void pc_constraint_residuals(const pc_params *p, const double y[6], const pc_ship *ship,
                             const double crane[PC_NCRANE], double res[2], int *err);
/* plant.project(geom, y, ship, crane, tol=1e-13, max_iter=6) */
void pc_project(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                double tol, int max_iter, double yout[6], int *err);
void pc_outputs(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                pc_outputs_t *o, int *err);
/* plant.outputs(..., engaged) */
void pc_outputs_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                       const int engaged[2], pc_outputs_t *o, int *err);
/* The unilateral mode, twins of plant.solve_active, tension_lcp, gaps (g, w, G[3], c per cable),
 * snap_impulse, project_active. */
void pc_solve_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                     const int engaged[2], double out[5], int *err);
void pc_tension_lcp(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                    const int cand[2], int engaged[2], int *err);
void pc_gaps(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
             double gp[2][6], int *err);
void pc_snap_impulse(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                     const int members[2], const double target[2], double ynew[6], double P[2], double w0[2],
                     double w1[2], int *err);
void pc_project_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                       const int engaged[2], double tol, int max_iter, double yout[6], int *err);
/* PlantSimulator.initial_engagement: sets c->engaged (both for cable_model = error) and c->residual. */
void pc_initial_engagement(const pc_params *p, const double y[6], const pc_ship *ship,
                           const double crane[PC_NCRANE], pc_cables *c, int *err);
/* plant.taylor */
void pc_taylor(double x0, double x0_dot, double x0_ddot, double tau, double out[3]);
void pc_inputs_at(const pc_params *p, const pc_ship *ship0, const double crane0[PC_NCRANE], double tau,
                  pc_ship *ship, double crane[PC_NCRANE]);

/* n_substeps classical RK4 steps over [t, t + h] and the projection onto the constraints
 * at t + h; yout is the projected state.  *err: PC_OK / PC_ZERODIV / PC_DOMAIN. */
void pc_rk4_step(const pc_params *p, const double y[6], double t, double h, const pc_ship *ship0,
                 const double crane0[PC_NCRANE], double yout[6], int *err);

/* PlantSimulator.step: checks the inputs, integrates (pc_rk4_step), checks the state and the
 * tensions.  On PC_OK y is replaced by the new state; otherwise y is unchanged and msg holds
 * the text of the Python exception (SlackCableError: *slack_cable = 1 or 2). */
int pc_step(const pc_params *p, double y[6], double t, double h, const pc_ship *ship0,
            const double crane0[PC_NCRANE], int *slack_cable, char *msg, size_t msg_len);
/* The same with the cable state (needed for cable_model = unilateral: PlantSimulator.step with
 * its engaged set and peaks; on an error y and *cables are unchanged).  pc_step is this with both
 * cables taut, for the error mode. */
int pc_step_cables(const pc_params *p, double y[6], pc_cables *cables, double t, double h, const pc_ship *ship0,
                   const double crane0[PC_NCRANE], int *slack_cable, char *msg, size_t msg_len);

/* The FMU adapter's _initial_state: start_in_equilibrium ? equilibrium_pose(guess = pose0)
 * : pose0 (must fit the cables within 1e-6 m); then project(pose, zero velocity).
 * Returns PC_OK, PC_CONFIGURATION (ConfigurationError text in msg), PC_ZERODIV, PC_DOMAIN. */
int pc_initial_state(const pc_params *p, const double pose0[3], int start_in_equilibrium,
                     const pc_ship *ship, const double crane[PC_NCRANE], double y0[6],
                     char *msg, size_t msg_len);

/* The ship-frame convention in one place: the ship as the tip kinematics see it (eff; = in for
 * both conventions) and the extra acceleration fict (inertial components) on the payload. */
void pc_ship_frame(const pc_params *p, const pc_ship *in, pc_ship *eff, double fict[2]);

#ifdef __cplusplus
}
#endif
#endif
