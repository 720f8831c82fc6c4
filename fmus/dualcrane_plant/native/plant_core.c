/* plant_core.c -- see plant_core.h.  Twin of dualcrane/plant.py, expression for expression
 * (compile with -ffp-contract=off). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twin needs Python's rounding */
#endif

#include "crane_geometry.h" /* (listed here too: native_build.py picks shared sources from the .c includes) */
#include "plant_core.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* Python's math.cos/math.sin raise ValueError for an infinite argument (NaN passes). */
static double pcos(double x, int *err)
{
    if (isinf(x) && *err == PC_OK) *err = PC_DOMAIN;
    return cos(x);
}

static double psin(double x, int *err)
{
    if (isinf(x) && *err == PC_OK) *err = PC_DOMAIN;
    return sin(x);
}

/* Python's float division raises ZeroDivisionError for a zero divisor. */
static double pdiv(double a, double b, int *err)
{
    if (b == 0.0) {
        if (*err == PC_OK) *err = PC_ZERODIV;
        return NAN;
    }
    return a / b;
}

/* Python's max(a, b): a unless b > a. */
static double pmax(double a, double b)
{
    return b > a ? b : a;
}

void pc_params_default(pc_params *p)
{
    cg_geometry_default(&p->geom);
    p->c_x = 0.0;
    p->c_z = 0.0;
    p->c_theta = 0.0;
    p->Ib1 = 5.0e6;
    p->Ib2 = 5.0e6;
    p->extrapolation = PC_EXTRAP_TAYLOR;
    p->n_substeps = 1;
    p->ship_frame = PC_FRAME_INERTIAL;
    p->cable_model = PC_CABLE_ERROR;
    p->cable_restitution = 0.0;
}

int pc_cable_model_from_name(const char *name)
{
    if (!name) return -1;
    if (strcmp(name, "error") == 0) return PC_CABLE_ERROR;
    if (strcmp(name, "unilateral") == 0) return PC_CABLE_UNILATERAL;
    return -1;
}

void pc_cables_init(pc_cables *c)
{
    c->engaged[0] = 1;
    c->engaged[1] = 1;
    c->peak_impulse = 0.0;
    c->peak_tension = 0.0;
    c->residual = 0.0;
}

/* PlantSimulator._residual */
static double pc_residual(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                          const int engaged[2], int *err)
{
    double r[2];
    pc_constraint_residuals(p, y, ship, crane, r, err);
    return pmax(engaged[0] ? fabs(r[0]) : 0.0, engaged[1] ? fabs(r[1]) : 0.0);
}

int pc_ship_frame_from_name(const char *name)
{
    if (!name) return -1;
    if (strcmp(name, "inertial") == 0) return PC_FRAME_INERTIAL;
    if (strcmp(name, "ship") == 0) return PC_FRAME_SHIP;
    return -1;
}

/* --- the ship-frame convention ------------------------------------------------------------
 *
 * Aligned with dualcrane.core.plant (PlantParams.ship_translation_frame,
 * ship_frame_acceleration) of this repository:
 *
 * inertial (0): (x_s, z_s) is the inertial position of the ship-frame origin; eff = in,
 *   fict = 0 -- dualcrane/plant.py as it was.
 * ship (1), the dissertation's convention (docs/errata.md#e24): the dissertation writes Newton's law in
 *   the ship frame with a1 = (x_s'', z_s'') unrotated, i.e. it takes the surge/heave states as
 *   components along the pitching ship's axes.  The jib tips still move with the inertial
 *   (x_s, z_s) (eff = in), but the payload responds to R(theta_s) a1 instead of a1: an extra
 *   acceleration fict = (I - R(theta_s)) a1 of the payload's centre of mass, added in pc_solve
 *   (fx += mp fict_x, fz += mp fict_z after the damping terms, skipped when both are exactly 0).
 *   The payload state stays P1 + R(theta_s) P8/1 (what the IK measures); the dissertation's
 *   reported position R(theta_s)(P1 + P8/1) is formed by the metric
 *   (dualcrane.core.metrics.dissertation_position), not here.
 *   (Equivalent to writing the state as R(theta_s)(P1 + P8/1) with the ship origin at R s and
 *   an extra R c_s -- the same P8/1(t); this core used that form before the Python side existed.)
 */
void pc_ship_frame(const pc_params *p, const pc_ship *in, pc_ship *eff, double fict[2])
{
    *eff = *in;
    fict[0] = 0.0;
    fict[1] = 0.0;
    if (p->ship_frame == PC_FRAME_SHIP) {
        /* plant.ship_frame_acceleration(ship) */
        double c = cos(in->theta), s = sin(in->theta);
        double ax = in->x_ddot, az = in->z_ddot;
        fict[0] = ax - (c * ax + s * az);
        fict[1] = az - (-s * ax + c * az);
    }
}

/* --- plant.py functions ---------------------------------------------------------------- */

void pc_tip_kinematics(const pc_params *p, const pc_ship *ship_in, const double crane[PC_NCRANE],
                       double tips[2][6], int *err)
{
    const cg_geometry *geom = &p->geom;
    pc_ship sh;
    double fict[2];
    double th, thd, thdd, c, s;
    int i;
    pc_ship_frame(p, ship_in, &sh, fict);
    th = sh.theta;
    thd = sh.theta_dot;
    thdd = sh.theta_ddot;
    c = pcos(th, err);
    s = psin(th, err);
    for (i = 0; i < 2; i++) {
        double hx = i == 0 ? geom->ds1 : -geom->ds2;
        double Lb = i == 0 ? geom->Lb1 : geom->Lb2;
        double b = crane[3 * i], bd = crane[3 * i + 1], bdd = crane[3 * i + 2];
        double sign = i == 0 ? -1.0 : 1.0;
        double cb = pcos(b, err), sb = psin(b, err);
        double px = hx + sign * Lb * cb, pz = -Lb * sb;
        double vx = -sign * Lb * sb * bd, vz = -Lb * cb * bd;
        double ax = -sign * Lb * (sb * bdd + cb * bd * bd);
        double az = -Lb * (cb * bdd - sb * bd * bd);
        double wx = thd * pz + vx, wz = -thd * px + vz;
        double qx = thdd * pz - thd * thd * px + 2.0 * thd * vz + ax;
        double qz = -thdd * px - thd * thd * pz - 2.0 * thd * vx + az;
        tips[i][0] = sh.x + px * c + pz * s;
        tips[i][1] = sh.z - px * s + pz * c;
        tips[i][2] = sh.x_dot + wx * c + wz * s;
        tips[i][3] = sh.z_dot - wx * s + wz * c;
        tips[i][4] = sh.x_ddot + qx * c + qz * s;
        tips[i][5] = sh.z_ddot - qx * s + qz * c;
    }
}

/* plant._ends: ((ex, ez, gx, gz) of end 6, of end 7). */
static void pc_ends(const cg_geometry *geom, double theta_p, double e[2][4], int *err)
{
    double c = pcos(theta_p, err), s = psin(theta_p, err);
    e[0][0] = geom->dp1 * c;
    e[0][1] = -geom->dp1 * s;
    e[0][2] = -geom->dp1 * s;
    e[0][3] = -geom->dp1 * c;
    e[1][0] = -geom->dp2 * c;
    e[1][1] = geom->dp2 * s;
    e[1][2] = geom->dp2 * s;
    e[1][3] = geom->dp2 * c;
}

/* plant._solve_terms: the constraint rows k_i, rhs_i, |r_i|, the applied forces and M^-1, in
 * the Python core's operation order; pc_solve (both cables taut) and pc_solve_active share it. */
static void pc_solve_terms(const pc_params *p, const double y[6], const pc_ship *ship,
                           const double crane[PC_NCRANE], double k[2][3], double rhs[2], double rn[2],
                           double f[3], double minv[3], int *err)
{
    const cg_geometry *geom = &p->geom;
    double x8 = y[0], z8 = y[1], th = y[2], xd = y[3], zd = y[4], thd = y[5];
    double tips[2][6], ends[2][4];
    double mp = geom->mp, Jp = geom->Jp;
    int i;
    pc_tip_kinematics(p, ship, crane, tips, err);
    pc_ends(geom, th, ends, err);
    for (i = 0; i < 2; i++) {
        double px = tips[i][0], pz = tips[i][1], vx = tips[i][2], vz = tips[i][3];
        double ax = tips[i][4], az = tips[i][5];
        double ex = ends[i][0], ez = ends[i][1], gx = ends[i][2], gz = ends[i][3];
        double L = crane[6 + 3 * i], Ld = crane[7 + 3 * i], Ldd = crane[8 + 3 * i];
        double rx = px - x8 - ex, rz = pz - z8 - ez;
        double rdx = vx - xd - gx * thd, rdz = vz - zd - gz * thd;
        double cx = -thd * thd * ex, cz = -thd * thd * ez;
        k[i][0] = rx;
        k[i][1] = rz;
        k[i][2] = rx * gx + rz * gz;
        rhs[i] = rx * (ax - cx) + rz * (az - cz) + rdx * rdx + rdz * rdz - Ld * Ld - L * Ldd;
        rn[i] = cg_hypot(rx, rz);
    }
    f[0] = -p->c_x * xd;
    f[1] = mp * geom->g - p->c_z * zd;
    f[2] = -p->c_theta * thd;
    if (p->ship_frame == PC_FRAME_SHIP) {
        pc_ship sh;
        double fict[2];
        pc_ship_frame(p, ship, &sh, fict);
        if (fict[0] != 0.0 || fict[1] != 0.0) { /* an exact zero is skipped: no signed-zero differences */
            f[0] = f[0] + mp * fict[0];
            f[1] = f[1] + mp * fict[1];
        }
    }
    minv[0] = 1.0 / mp;
    minv[1] = 1.0 / mp;
    minv[2] = 1.0 / Jp;
}

void pc_solve(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
              double out[5], int *err)
{
    double k[2][3], rhs[2], rn[2], f[3], minv[3];
    double fx, fz, ft, a11, a12, a22, b1, b2, det, lam1, lam2;
    pc_solve_terms(p, y, ship, crane, k, rhs, rn, f, minv, err);
    fx = f[0];
    fz = f[1];
    ft = f[2];
    a11 = k[0][0] * k[0][0] * minv[0] + k[0][1] * k[0][1] * minv[1] + k[0][2] * k[0][2] * minv[2];
    a12 = k[0][0] * k[1][0] * minv[0] + k[0][1] * k[1][1] * minv[1] + k[0][2] * k[1][2] * minv[2];
    a22 = k[1][0] * k[1][0] * minv[0] + k[1][1] * k[1][1] * minv[1] + k[1][2] * k[1][2] * minv[2];
    b1 = rhs[0] - (k[0][0] * fx * minv[0] + k[0][1] * fz * minv[1] + k[0][2] * ft * minv[2]);
    b2 = rhs[1] - (k[1][0] * fx * minv[0] + k[1][1] * fz * minv[1] + k[1][2] * ft * minv[2]);
    det = a11 * a22 - a12 * a12;
    lam1 = pdiv(a22 * b1 - a12 * b2, det, err);
    lam2 = pdiv(a11 * b2 - a12 * b1, det, err);
    out[0] = (fx + lam1 * k[0][0] + lam2 * k[1][0]) * minv[0];
    out[1] = (fz + lam1 * k[0][1] + lam2 * k[1][1]) * minv[1];
    out[2] = (ft + lam1 * k[0][2] + lam2 * k[1][2]) * minv[2];
    out[3] = lam1 * rn[0];
    out[4] = lam2 * rn[1];
}

void pc_derivatives(const pc_params *p, const double y[6], const pc_ship *ship,
                    const double crane[PC_NCRANE], double dy[6], int *err)
{
    double o[5];
    pc_solve(p, y, ship, crane, o, err);
    dy[0] = y[3];
    dy[1] = y[4];
    dy[2] = y[5];
    dy[3] = o[0];
    dy[4] = o[1];
    dy[5] = o[2];
}

void pc_constraint_residuals(const pc_params *p, const double y[6], const pc_ship *ship,
                             const double crane[PC_NCRANE], double res[2], int *err)
{
    double tips[2][6], ends[2][4];
    int i;
    pc_tip_kinematics(p, ship, crane, tips, err);
    pc_ends(&p->geom, y[2], ends, err);
    for (i = 0; i < 2; i++)
        res[i] = cg_hypot(tips[i][0] - y[0] - ends[i][0], tips[i][1] - y[1] - ends[i][1]) - crane[6 + 3 * i];
}

/* project.rows */
static void pc_rows(const cg_geometry *geom, double tips[2][6], const double L[2], double x8, double z8,
                    double th, double g[2][3], double phi[2], double rvec[2][2], int *err)
{
    double ends[2][4];
    int i;
    pc_ends(geom, th, ends, err);
    for (i = 0; i < 2; i++) {
        double ex = ends[i][0], ez = ends[i][1], gx = ends[i][2], gz = ends[i][3];
        double rx = tips[i][0] - x8 - ex, rz = tips[i][1] - z8 - ez;
        double n = cg_hypot(rx, rz);
        g[i][0] = pdiv(-rx, n, err);
        g[i][1] = pdiv(-rz, n, err);
        g[i][2] = pdiv(-(rx * gx + rz * gz), n, err);
        phi[i] = n - L[i];
        rvec[i][0] = pdiv(rx, n, err);
        rvec[i][1] = pdiv(rz, n, err);
    }
}

/* project.correction (Python sum() starts from int 0: 0 + t0 == t0 for the values here). */
static void pc_correction(double g[2][3], const double minv[3], const double res[2], double dq[3], int *err)
{
    double a11 = 0.0, a12 = 0.0, a22 = 0.0, det, m1, m2;
    int j;
    a11 = g[0][0] * g[0][0] * minv[0];
    a11 = a11 + g[0][1] * g[0][1] * minv[1];
    a11 = a11 + g[0][2] * g[0][2] * minv[2];
    a12 = g[0][0] * g[1][0] * minv[0];
    a12 = a12 + g[0][1] * g[1][1] * minv[1];
    a12 = a12 + g[0][2] * g[1][2] * minv[2];
    a22 = g[1][0] * g[1][0] * minv[0];
    a22 = a22 + g[1][1] * g[1][1] * minv[1];
    a22 = a22 + g[1][2] * g[1][2] * minv[2];
    det = a11 * a22 - a12 * a12;
    m1 = pdiv(a22 * res[0] - a12 * res[1], det, err);
    m2 = pdiv(a11 * res[1] - a12 * res[0], det, err);
    for (j = 0; j < 3; j++) dq[j] = -(g[0][j] * m1 + g[1][j] * m2) * minv[j];
}

void pc_project(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                double tol, int max_iter, double yout[6], int *err)
{
    const cg_geometry *geom = &p->geom;
    double x8 = y[0], z8 = y[1], th = y[2], xd = y[3], zd = y[4], thd = y[5];
    double tips[2][6], minv[3], L[2], Ld[2], g[2][3], phi[2], u[2][2], dq[3], vres[2], dv[3];
    int it, i;
    pc_tip_kinematics(p, ship, crane, tips, err);
    minv[0] = 1.0 / geom->mp;
    minv[1] = 1.0 / geom->mp;
    minv[2] = 1.0 / geom->Jp;
    L[0] = crane[6];
    L[1] = crane[9];
    Ld[0] = crane[7];
    Ld[1] = crane[10];
    for (it = 0; it < max_iter; it++) {
        pc_rows(geom, tips, L, x8, z8, th, g, phi, u, err);
        if (*err) break; /* Python raised: nothing after this point is used */
        if (pmax(fabs(phi[0]), fabs(phi[1])) <= tol) break;
        pc_correction(g, minv, phi, dq, err);
        x8 = x8 + dq[0];
        z8 = z8 + dq[1];
        th = th + dq[2];
    }
    pc_rows(geom, tips, L, x8, z8, th, g, phi, u, err);
    for (i = 0; i < 2; i++)
        vres[i] = g[i][0] * xd + g[i][1] * zd + g[i][2] * thd + u[i][0] * tips[i][2] + u[i][1] * tips[i][3] - Ld[i];
    pc_correction(g, minv, vres, dv, err);
    yout[0] = x8;
    yout[1] = z8;
    yout[2] = th;
    yout[3] = xd + dv[0];
    yout[4] = zd + dv[1];
    yout[5] = thd + dv[2];
}

void pc_outputs(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                pc_outputs_t *o, int *err)
{
    static const int both[2] = {1, 1};
    pc_outputs_active(p, y, ship, crane, both, o, err);
}

void pc_outputs_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                       const int engaged[2], pc_outputs_t *o, int *err)
{
    const cg_geometry *geom = &p->geom;
    double sv[5], tips[2][6], ends[2][4], r[2][2], n[2];
    double b1 = crane[0], b1d = crane[1], b1dd = crane[2], b2 = crane[3], b2d = crane[4], b2dd = crane[5];
    double L1 = crane[6], L1d = crane[7], L2 = crane[9], L2d = crane[10];
    double th_s, j1[2], j2[2], c1[2], c2[2], cross1, cross2, F1, F2, tau1, tau2;
    int i;
    if (p->cable_model == PC_CABLE_UNILATERAL && (engaged[0] || engaged[1])) {
        int taut[2]; /* plant.outputs: the contact problem among the engaged cables at these inputs */
        pc_tension_lcp(p, y, ship, crane, engaged, taut, err);
        pc_solve_active(p, y, ship, crane, taut, sv, err);
    } else {
        pc_solve_active(p, y, ship, crane, engaged, sv, err);
    }
    F1 = sv[3];
    F2 = sv[4];
    pc_tip_kinematics(p, ship, crane, tips, err);
    pc_ends(geom, y[2], ends, err);
    for (i = 0; i < 2; i++) {
        r[i][0] = tips[i][0] - y[0] - ends[i][0];
        r[i][1] = tips[i][1] - y[1] - ends[i][1];
        n[i] = cg_hypot(r[i][0], r[i][1]);
    }
    o->rho_I1 = atan2(r[0][0], -r[0][1]);
    o->rho_I2 = atan2(-r[1][0], -r[1][1]);
    th_s = ship->theta;
    j1[0] = -pcos(b1 - th_s, err);
    j1[1] = -psin(b1 - th_s, err);
    j2[0] = pcos(b2 + th_s, err);
    j2[1] = -psin(b2 + th_s, err);
    c1[0] = pdiv(-r[0][0], n[0], err);
    c1[1] = pdiv(-r[0][1], n[0], err);
    c2[0] = pdiv(-r[1][0], n[1], err);
    c2[1] = pdiv(-r[1][1], n[1], err);
    cross1 = j1[1] * c1[0] - j1[0] * c1[1];
    cross2 = j2[1] * c2[0] - j2[0] * c2[1];
    tau1 = 0.5 * geom->Lb1 * F1 * cross1 + p->Ib1 * (b1dd - ship->theta_ddot);
    tau2 = -0.5 * geom->Lb2 * F2 * cross2 + p->Ib2 * (b2dd + ship->theta_ddot);
    o->payload_x_ddot = sv[0];
    o->payload_z_ddot = sv[1];
    o->payload_theta_ddot = sv[2];
    o->F1 = F1;
    o->F2 = F2;
    o->tau1 = tau1;
    o->tau2 = tau2;
    o->power = tau1 * b1d + F1 * L1d + tau2 * b2d + F2 * L2d;
    o->residual1 = n[0] - L1;
    o->residual2 = n[1] - L2;
    o->constraint_residual = pmax(engaged[0] ? fabs(n[0] - L1) : 0.0, engaged[1] ? fabs(n[1] - L2) : 0.0);
}

void pc_taylor(double x0, double x0_dot, double x0_ddot, double tau, double out[3])
{
    out[0] = x0 + tau * (x0_dot + 0.5 * tau * x0_ddot);
    out[1] = x0_dot + tau * x0_ddot;
    out[2] = x0_ddot;
}

void pc_inputs_at(const pc_params *p, const pc_ship *ship0, const double crane0[PC_NCRANE], double tau,
                  pc_ship *ship, double crane[PC_NCRANE])
{
    double v[3];
    int j;
    if (p->extrapolation == PC_EXTRAP_HOLD) {
        *ship = *ship0;
        memcpy(crane, crane0, PC_NCRANE * sizeof(double));
        return;
    }
    pc_taylor(ship0->x, ship0->x_dot, ship0->x_ddot, tau, v);
    ship->x = v[0];
    ship->x_dot = v[1];
    ship->x_ddot = v[2];
    pc_taylor(ship0->z, ship0->z_dot, ship0->z_ddot, tau, v);
    ship->z = v[0];
    ship->z_dot = v[1];
    ship->z_ddot = v[2];
    pc_taylor(ship0->theta, ship0->theta_dot, ship0->theta_ddot, tau, v);
    ship->theta = v[0];
    ship->theta_dot = v[1];
    ship->theta_ddot = v[2];
    for (j = 0; j < 4; j++) pc_taylor(crane0[3 * j], crane0[3 * j + 1], crane0[3 * j + 2], tau, crane + 3 * j);
}

/* f(tau, y) of the RK4 twin: derivatives at tau seconds into the step. */
static void pc_rhs(const pc_params *p, const pc_ship *ship0, const double crane0[PC_NCRANE], double tau,
                   const double y[6], double dy[6], int *err)
{
    pc_ship sh;
    double cr[PC_NCRANE];
    pc_inputs_at(p, ship0, crane0, tau, &sh, cr);
    pc_derivatives(p, y, &sh, cr, dy, err);
}

/* Exactly dualcrane.core.plant PlantSimulator.rk4_integrate followed by project (as in
 * PlantSimulator.step):
 *   hs = h / n; for j in range(n): tau = j * hs;
 *   k1 = f(tau, y); k2 = f(tau + 0.5*hs, y + (0.5*hs) k1); k3 = f(tau + 0.5*hs, y + (0.5*hs) k2);
 *   k4 = f(tau + hs, y + hs k3); y = y + (hs/6) (((k1 + 2 k2) + 2 k3) + k4)
 * then project at tau = h (inputs_at(h)). */
void pc_rk4_step(const pc_params *p, const double y0[6], double t, double h, const pc_ship *ship0,
                 const double crane0[PC_NCRANE], double yout[6], int *err)
{
    int n = p->n_substeps > 0 ? p->n_substeps : 1;
    double hs = h / (double)n, half = 0.5 * hs, sixth = hs / 6.0;
    double y[6], yt[6], k1[6], k2[6], k3[6], k4[6];
    pc_ship sh;
    double cr[PC_NCRANE];
    int j, i;
    (void)t;
    memcpy(y, y0, sizeof y);
    for (j = 0; j < n; j++) {
        double tau = (double)j * hs;
        pc_rhs(p, ship0, crane0, tau, y, k1, err);
        for (i = 0; i < 6; i++) yt[i] = y[i] + half * k1[i];
        pc_rhs(p, ship0, crane0, tau + half, yt, k2, err);
        for (i = 0; i < 6; i++) yt[i] = y[i] + half * k2[i];
        pc_rhs(p, ship0, crane0, tau + half, yt, k3, err);
        for (i = 0; i < 6; i++) yt[i] = y[i] + hs * k3[i];
        pc_rhs(p, ship0, crane0, tau + hs, yt, k4, err);
        for (i = 0; i < 6; i++) y[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (*err) return;
    }
    pc_inputs_at(p, ship0, crane0, h, &sh, cr);
    pc_project(p, y, &sh, cr, 1e-13, 6, yout, err);
}

/* ======================================================================================
 * Unilateral cables (cable_model = unilateral): twins of plant.solve_active, tension_lcp, gaps,
 * snap_impulse, project_active and PlantSimulator.rk4_substep / _event / _apply_events /
 * _integrate_unilateral, expression for expression.
 * ====================================================================================== */

void pc_solve_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                     const int engaged[2], double out[5], int *err)
{
    double k[2][3], rhs[2], rn[2], f[3], minv[3];
    double fx, fz, ft, F1 = 0.0, F2 = 0.0;
    if (engaged[0] && engaged[1]) {
        pc_solve(p, y, ship, crane, out, err);
        return;
    }
    pc_solve_terms(p, y, ship, crane, k, rhs, rn, f, minv, err);
    fx = f[0];
    fz = f[1];
    ft = f[2];
    if (engaged[0] || engaged[1]) {
        int i = engaged[0] ? 0 : 1;
        const double *ki = k[i];
        double a = ki[0] * ki[0] * minv[0] + ki[1] * ki[1] * minv[1] + ki[2] * ki[2] * minv[2];
        double b = rhs[i] - (ki[0] * fx * minv[0] + ki[1] * fz * minv[1] + ki[2] * ft * minv[2]);
        double lam = pdiv(b, a, err);
        fx = fx + lam * ki[0];
        fz = fz + lam * ki[1];
        ft = ft + lam * ki[2];
        if (i == 0)
            F1 = lam * rn[0];
        else
            F2 = lam * rn[1];
    }
    out[0] = fx * minv[0];
    out[1] = fz * minv[1];
    out[2] = ft * minv[2];
    out[3] = F1;
    out[4] = F2;
}

static void pc_derivatives_active(const pc_params *p, const double y[6], const pc_ship *ship,
                                  const double crane[PC_NCRANE], const int engaged[2], double dy[6], int *err)
{
    double o[5];
    pc_solve_active(p, y, ship, crane, engaged, o, err);
    dy[0] = y[3];
    dy[1] = y[4];
    dy[2] = y[5];
    dy[3] = o[0];
    dy[4] = o[1];
    dy[5] = o[2];
}

void pc_tension_lcp(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                    const int cand_in[2], int engaged[2], int *err)
{
    static const int SUBSETS[4][2] = {{1, 1}, {1, 0}, {0, 1}, {0, 0}};
    double k[2][3], rhs[2], rn[2], f[3], minv[3];
    int cand[2], s, i;
    cand[0] = cand_in[0] != 0;
    cand[1] = cand_in[1] != 0;
    engaged[0] = engaged[1] = 0;
    if (!(cand[0] || cand[1])) return;
    pc_solve_terms(p, y, ship, crane, k, rhs, rn, f, minv, err);
    if (*err) return;
    for (s = 0; s < 4; s++) {
        const int *sub = SUBSETS[s];
        double acc[5];
        int bad = 0;
        if (!((cand[0] || !sub[0]) && (cand[1] || !sub[1]))) continue;
        pc_solve_active(p, y, ship, crane, sub, acc, err);
        if (*err) return;
        for (i = 0; i < 2; i++)
            if (sub[i] && acc[3 + i] < 0.0) bad = 1;
        if (bad) continue;
        for (i = 0; i < 2; i++)
            if (cand[i] && !sub[i] && rhs[i] - (k[i][0] * acc[0] + k[i][1] * acc[1] + k[i][2] * acc[2]) > 0.0)
                bad = 1;
        if (bad) continue;
        engaged[0] = sub[0];
        engaged[1] = sub[1];
        return;
    }
}

/* gp[i] = (g, w, G0, G1, G2, c) */
void pc_gaps(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
             double gp[2][6], int *err)
{
    double tips[2][6], ends[2][4];
    int i;
    pc_tip_kinematics(p, ship, crane, tips, err);
    pc_ends(&p->geom, y[2], ends, err);
    for (i = 0; i < 2; i++) {
        double ex = ends[i][0], ez = ends[i][1], gx = ends[i][2], gz = ends[i][3];
        double rx = tips[i][0] - y[0] - ex, rz = tips[i][1] - y[1] - ez;
        double n = cg_hypot(rx, rz);
        double G0 = pdiv(-rx, n, err), G1 = pdiv(-rz, n, err), G2 = pdiv(-(rx * gx + rz * gz), n, err);
        double c = pdiv(rx, n, err) * tips[i][2] + pdiv(rz, n, err) * tips[i][3] - crane[7 + 3 * i];
        double w = G0 * y[3] + G1 * y[4] + G2 * y[5] + c;
        gp[i][0] = n - crane[6 + 3 * i];
        gp[i][1] = w;
        gp[i][2] = G0;
        gp[i][3] = G1;
        gp[i][4] = G2;
        gp[i][5] = c;
    }
}

void pc_snap_impulse(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                     const int members[2], const double target[2], double ynew[6], double P[2], double w0[2],
                     double w1[2], int *err)
{
    const cg_geometry *geom = &p->geom;
    double gp[2][6], minv[3], A[2][2], d[2], dv[3];
    const double *G[2];
    int i, j;
    pc_gaps(p, y, ship, crane, gp, err);
    minv[0] = 1.0 / geom->mp;
    minv[1] = 1.0 / geom->mp;
    minv[2] = 1.0 / geom->Jp;
    G[0] = gp[0] + 2;
    G[1] = gp[1] + 2;
    w0[0] = gp[0][1];
    w0[1] = gp[1][1];
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++)
            A[i][j] = G[i][0] * G[j][0] * minv[0] + G[i][1] * G[j][1] * minv[1] + G[i][2] * G[j][2] * minv[2];
    d[0] = w0[0] - target[0];
    d[1] = w0[1] - target[1];
    P[0] = 0.0;
    P[1] = 0.0;
    if (members[0] && members[1]) {
        double det = A[0][0] * A[1][1] - A[0][1] * A[0][1];
        double p1 = pdiv(A[1][1] * d[0] - A[0][1] * d[1], det, err);
        double p2 = pdiv(A[0][0] * d[1] - A[0][1] * d[0], det, err);
        if (p1 >= 0.0 && p2 >= 0.0) {
            P[0] = p1;
            P[1] = p2;
        } else {
            p1 = pdiv(d[0], A[0][0], err);
            p2 = pdiv(d[1], A[1][1], err);
            if (p1 > 0.0 && A[1][0] * p1 - d[1] >= 0.0)
                P[0] = p1;
            else if (p2 > 0.0 && A[0][1] * p2 - d[0] >= 0.0)
                P[1] = p2;
        }
    } else {
        int m = members[0] ? 0 : 1;
        double pm = pdiv(d[m], A[m][m], err);
        if (pm > 0.0) P[m] = pm;
    }
    for (j = 0; j < 3; j++) dv[j] = -(G[0][j] * P[0] + G[1][j] * P[1]) * minv[j];
    ynew[0] = y[0];
    ynew[1] = y[1];
    ynew[2] = y[2];
    ynew[3] = y[3] + dv[0];
    ynew[4] = y[4] + dv[1];
    ynew[5] = y[5] + dv[2];
    w1[0] = w0[0] - (A[0][0] * P[0] + A[0][1] * P[1]);
    w1[1] = w0[1] - (A[1][0] * P[0] + A[1][1] * P[1]);
}

/* project_active.row for cable i */
static void pc_row1(const cg_geometry *geom, const double tip[6], int i, double L, double x8, double z8, double th,
                    double g[3], double *phi, double u[2], int *err)
{
    double ends[2][4], rx, rz, n;
    pc_ends(geom, th, ends, err);
    rx = tip[0] - x8 - ends[i][0];
    rz = tip[1] - z8 - ends[i][1];
    n = cg_hypot(rx, rz);
    g[0] = pdiv(-rx, n, err);
    g[1] = pdiv(-rz, n, err);
    g[2] = pdiv(-(rx * ends[i][2] + rz * ends[i][3]), n, err);
    *phi = n - L;
    u[0] = pdiv(rx, n, err);
    u[1] = pdiv(rz, n, err);
}

/* project_active.correction */
static void pc_correction1(const double g[3], const double minv[3], double res, double dq[3], int *err)
{
    double a = g[0] * g[0] * minv[0] + g[1] * g[1] * minv[1] + g[2] * g[2] * minv[2];
    double m = pdiv(res, a, err);
    int j;
    for (j = 0; j < 3; j++) dq[j] = -(g[j] * m) * minv[j];
}

void pc_project_active(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
                       const int engaged[2], double tol, int max_iter, double yout[6], int *err)
{
    const cg_geometry *geom = &p->geom;
    double tips[2][6], minv[3], L, Ld, x8 = y[0], z8 = y[1], th = y[2], xd = y[3], zd = y[4], thd = y[5];
    double g[3], phi, u[2], dq[3], vres, dv[3];
    int i, it;
    if (engaged[0] && engaged[1]) {
        pc_project(p, y, ship, crane, tol, max_iter, yout, err);
        return;
    }
    if (!(engaged[0] || engaged[1])) {
        memcpy(yout, y, 6 * sizeof(double));
        return;
    }
    i = engaged[0] ? 0 : 1;
    pc_tip_kinematics(p, ship, crane, tips, err);
    minv[0] = 1.0 / geom->mp;
    minv[1] = 1.0 / geom->mp;
    minv[2] = 1.0 / geom->Jp;
    L = crane[6 + 3 * i];
    Ld = crane[7 + 3 * i];
    for (it = 0; it < max_iter; it++) {
        pc_row1(geom, tips[i], i, L, x8, z8, th, g, &phi, u, err);
        if (*err) break;
        if (fabs(phi) <= tol) break;
        pc_correction1(g, minv, phi, dq, err);
        x8 = x8 + dq[0];
        z8 = z8 + dq[1];
        th = th + dq[2];
    }
    pc_row1(geom, tips[i], i, L, x8, z8, th, g, &phi, u, err);
    vres = g[0] * xd + g[1] * zd + g[2] * thd + u[0] * tips[i][2] + u[1] * tips[i][3] - Ld;
    pc_correction1(g, minv, vres, dv, err);
    yout[0] = x8;
    yout[1] = z8;
    yout[2] = th;
    yout[3] = xd + dv[0];
    yout[4] = zd + dv[1];
    yout[5] = thd + dv[2];
}

/* plant._project_sets: positions of the cables pos on their lengths, velocities of vel (a subset) */
static void pc_sel_rows(const cg_geometry *geom, double tips[2][6], const double crane[PC_NCRANE], const int *sel,
                        int ns, double x8, double z8, double th, double g[2][3], double phi[2], double u[2][2],
                        int *err)
{
    double ends[2][4];
    int k;
    pc_ends(geom, th, ends, err);
    for (k = 0; k < ns; k++) {
        int i = sel[k];
        double ex = ends[i][0], ez = ends[i][1], gx = ends[i][2], gz = ends[i][3];
        double rx = tips[i][0] - x8 - ex, rz = tips[i][1] - z8 - ez;
        double n = cg_hypot(rx, rz);
        g[k][0] = pdiv(-rx, n, err);
        g[k][1] = pdiv(-rz, n, err);
        g[k][2] = pdiv(-(rx * gx + rz * gz), n, err);
        phi[k] = n - crane[6 + 3 * i];
        u[k][0] = pdiv(rx, n, err);
        u[k][1] = pdiv(rz, n, err);
    }
}

static void pc_sel_correction(double g[2][3], int ns, const double minv[3], const double res[2], double dq[3],
                              int *err)
{
    int j;
    if (ns == 1) {
        pc_correction1(g[0], minv, res[0], dq, err);
        return;
    }
    {
        double a11 = g[0][0] * g[0][0] * minv[0] + g[0][1] * g[0][1] * minv[1] + g[0][2] * g[0][2] * minv[2];
        double a12 = g[0][0] * g[1][0] * minv[0] + g[0][1] * g[1][1] * minv[1] + g[0][2] * g[1][2] * minv[2];
        double a22 = g[1][0] * g[1][0] * minv[0] + g[1][1] * g[1][1] * minv[1] + g[1][2] * g[1][2] * minv[2];
        double det = a11 * a22 - a12 * a12;
        double m1 = pdiv(a22 * res[0] - a12 * res[1], det, err);
        double m2 = pdiv(a11 * res[1] - a12 * res[0], det, err);
        for (j = 0; j < 3; j++) dq[j] = -(g[0][j] * m1 + g[1][j] * m2) * minv[j];
    }
}

static void pc_project_sets(const pc_params *p, const double y[6], const pc_ship *ship,
                            const double crane[PC_NCRANE], const int pos[2], const int vel[2], double tol,
                            int max_iter, double yout[6], int *err)
{
    const cg_geometry *geom = &p->geom;
    double tips[2][6], minv[3], g[2][3], phi[2], u[2][2], dq[3];
    double x8 = y[0], z8 = y[1], th = y[2], xd = y[3], zd = y[4], thd = y[5];
    int sp[2], sv[2], np_ = 0, nv = 0, i, it;
    pc_tip_kinematics(p, ship, crane, tips, err);
    minv[0] = 1.0 / geom->mp;
    minv[1] = 1.0 / geom->mp;
    minv[2] = 1.0 / geom->Jp;
    for (i = 0; i < 2; i++) {
        if (pos[i]) sp[np_++] = i;
        if (vel[i]) sv[nv++] = i;
    }
    if (np_) {
        for (it = 0; it < max_iter; it++) {
            double mx;
            pc_sel_rows(geom, tips, crane, sp, np_, x8, z8, th, g, phi, u, err);
            if (*err) break;
            mx = fabs(phi[0]);
            if (np_ == 2) mx = pmax(mx, fabs(phi[1]));
            if (mx <= tol) break;
            pc_sel_correction(g, np_, minv, phi, dq, err);
            x8 = x8 + dq[0];
            z8 = z8 + dq[1];
            th = th + dq[2];
        }
    }
    if (nv) {
        double vres[2];
        pc_sel_rows(geom, tips, crane, sv, nv, x8, z8, th, g, phi, u, err);
        for (i = 0; i < nv; i++)
            vres[i] = g[i][0] * xd + g[i][1] * zd + g[i][2] * thd + u[i][0] * tips[sv[i]][2]
                      + u[i][1] * tips[sv[i]][3] - crane[7 + 3 * sv[i]];
        pc_sel_correction(g, nv, minv, vres, dq, err);
        xd = xd + dq[0];
        zd = zd + dq[1];
        thd = thd + dq[2];
    }
    yout[0] = x8;
    yout[1] = z8;
    yout[2] = th;
    yout[3] = xd;
    yout[4] = zd;
    yout[5] = thd;
}

void pc_initial_engagement(const pc_params *p, const double y[6], const pc_ship *ship,
                           const double crane[PC_NCRANE], pc_cables *c, int *err)
{
    double gp[2][6];
    int cand[2], i;
    if (p->cable_model == PC_CABLE_UNILATERAL) {
        pc_gaps(p, y, ship, crane, gp, err);
        if (*err) return;
        for (i = 0; i < 2; i++) cand[i] = gp[i][0] > -PC_SIMULTANEOUS_GAP && gp[i][1] > -PC_REST_VELOCITY;
        pc_tension_lcp(p, y, ship, crane, cand, c->engaged, err);
        if (*err) return;
    }
    c->residual = pc_residual(p, y, ship, crane, c->engaged, err);
}

/* PlantSimulator.rk4_substep */
static void pc_rk4_substep(const pc_params *p, const double y[6], double tau, double hs, const pc_ship *ship0,
                           const double crane0[PC_NCRANE], const int engaged[2], double yout[6], int *err)
{
    double half = 0.5 * hs, sixth = hs / 6.0;
    double yt[6], k1[6], k2[6], k3[6], k4[6], cr[PC_NCRANE];
    pc_ship sh;
    int i;
    pc_inputs_at(p, ship0, crane0, tau, &sh, cr);
    pc_derivatives_active(p, y, &sh, cr, engaged, k1, err);
    for (i = 0; i < 6; i++) yt[i] = y[i] + half * k1[i];
    pc_inputs_at(p, ship0, crane0, tau + half, &sh, cr);
    pc_derivatives_active(p, yt, &sh, cr, engaged, k2, err);
    for (i = 0; i < 6; i++) yt[i] = y[i] + half * k2[i];
    pc_derivatives_active(p, yt, &sh, cr, engaged, k3, err);
    for (i = 0; i < 6; i++) yt[i] = y[i] + hs * k3[i];
    pc_inputs_at(p, ship0, crane0, tau + hs, &sh, cr);
    pc_derivatives_active(p, yt, &sh, cr, engaged, k4, err);
    for (i = 0; i < 6; i++) yout[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* PlantSimulator._event */
static int pc_event(const pc_params *p, const double y[6], double tau, const pc_ship *ship0,
                    const double crane0[PC_NCRANE], const int engaged[2], int *err)
{
    pc_ship sh;
    double cr[PC_NCRANE];
    pc_inputs_at(p, ship0, crane0, tau, &sh, cr);
    if (engaged[0] || engaged[1]) {
        double o[5];
        pc_solve_active(p, y, &sh, cr, engaged, o, err);
        if (*err) return 0;
        if ((engaged[0] && o[3] < 0.0) || (engaged[1] && o[4] < 0.0)) return 1;
    }
    if (!(engaged[0] && engaged[1])) {
        double gp[2][6];
        pc_gaps(p, y, &sh, cr, gp, err);
        if (*err) return 0;
        if ((!engaged[0] && gp[0][0] > PC_GAP_TOL) || (!engaged[1] && gp[1][0] > PC_GAP_TOL)) return 1;
    }
    return 0;
}

/* PlantSimulator._apply_events: y in/out, engaged in/out, returns the largest impulse */
static double pc_apply_events(const pc_params *p, double y[6], double tau, const pc_ship *ship0,
                              const double crane0[PC_NCRANE], int engaged[2], int fix_positions, int *err)
{
    double e = p->cable_restitution, gp[2][6], P[2] = {0.0, 0.0}, target[2] = {0.0, 0.0}, w0[2], w1[2];
    double ya[6], cr[PC_NCRANE];
    pc_ship sh;
    int snap[2], cand[2], nw[2], i;
    pc_inputs_at(p, ship0, crane0, tau, &sh, cr);
    pc_gaps(p, y, &sh, cr, gp, err);
    if (*err) return 0.0;
    for (i = 0; i < 2; i++)
        snap[i] = !engaged[i] && (gp[i][0] > PC_GAP_TOL || (gp[i][0] > -PC_SIMULTANEOUS_GAP && gp[i][1] > 0.0));
    memcpy(ya, y, sizeof ya);
    if (snap[0] || snap[1]) {
        int members[2];
        for (i = 0; i < 2; i++) {
            members[i] = snap[i] || engaged[i];
            w0[i] = gp[i][1];
            target[i] = snap[i] && e * w0[i] >= PC_REST_VELOCITY ? -e * w0[i] : 0.0;
        }
        pc_snap_impulse(p, y, &sh, cr, members, target, ya, P, w0, w1, err);
        if (*err) return 0.0;
        for (i = 0; i < 2; i++) cand[i] = members[i] && target[i] == 0.0 && w1[i] > -PC_REST_VELOCITY;
    } else {
        cand[0] = engaged[0];
        cand[1] = engaged[1];
    }
    pc_tension_lcp(p, ya, &sh, cr, cand, nw, err);
    if (*err) return 0.0;
    { /* project_active(..., cand, positions=(g1 > lim, g2 > lim)), see plant.py */
        double gp1[2][6], lim = fix_positions ? 0.0 : PC_SIMULTANEOUS_GAP;
        int pos[2];
        pc_gaps(p, ya, &sh, cr, gp1, err);
        if (*err) return 0.0;
        pos[0] = gp1[0][0] > lim;
        pos[1] = gp1[1][0] > lim;
        if ((pos[0] && !cand[0]) || (pos[1] && !cand[1])) {
            pos[0] = pos[0] || cand[0];
            pos[1] = pos[1] || cand[1];
            pc_project_sets(p, ya, &sh, cr, pos, cand, 1e-13, 6, y, err);
        } else {
            pc_project_active(p, ya, &sh, cr, cand, 1e-13, 6, y, err);
        }
    }
    engaged[0] = nw[0];
    engaged[1] = nw[1];
    return pmax(P[0], P[1]);
}

/* PlantSimulator.step for cable_model = unilateral (after the input check) */
static int pc_step_unilateral(const pc_params *p, double y_io[6], pc_cables *cables, double t, double h,
                              const pc_ship *ship0, const double crane0[PC_NCRANE], char *msg, size_t msg_len)
{
    int n = p->n_substeps > 0 ? p->n_substeps : 1;
    double hs = h / (double)n, y[6], y1[6], ynew[6], peak_P = cables->peak_impulse, peak_F = cables->peak_tension;
    double cr[PC_NCRANE];
    pc_ship sh;
    int engaged[2], j, i, err = PC_OK;
    memcpy(y, y_io, sizeof y);
    engaged[0] = cables->engaged[0];
    engaged[1] = cables->engaged[1];
    if (!(engaged[0] && engaged[1])) { /* a slack cable beyond its length with the new inputs: the event now */
        double gp[2][6];
        pc_inputs_at(p, ship0, crane0, 0.0, &sh, cr);
        pc_gaps(p, y, &sh, cr, gp, &err);
        if (err) goto pyerr;
        if ((!engaged[0] && gp[0][0] > PC_GAP_TOL) || (!engaged[1] && gp[1][0] > PC_GAP_TOL)) {
            double P = pc_apply_events(p, y, 0.0, ship0, crane0, engaged, 1, &err);
            if (err) goto pyerr;
            if (P > peak_P) peak_P = P;
            if (P / hs > peak_F) peak_F = P / hs;
        }
    }
    for (j = 0; j < n; j++) {
        double tau = (double)j * hs, rem = hs, end = (double)(j + 1) * hs;
        int count = 0;
        for (;;) {
            double lo, hi, P;
            pc_rk4_substep(p, y, tau, rem, ship0, crane0, engaged, y1, &err);
            if (err) goto pyerr;
            if (!pc_event(p, y1, tau + rem, ship0, crane0, engaged, &err)) {
                if (err) goto pyerr;
                memcpy(y, y1, sizeof y);
                break;
            }
            count++;
            if (count > PC_MAX_EVENTS) {
                snprintf(msg, msg_len, "plant: more than %d cable events in one substep at t=%.6f s (cables "
                         "chattering); a smaller step may do", PC_MAX_EVENTS, t + tau);
                return PC_SIMULATION;
            }
            lo = 0.0;
            hi = rem;
            while (hi - lo > PC_EVENT_TIME_TOL) {
                double mid = lo + 0.5 * (hi - lo);
                int ev;
                pc_rk4_substep(p, y, tau, mid, ship0, crane0, engaged, y1, &err);
                if (err) goto pyerr;
                ev = pc_event(p, y1, tau + mid, ship0, crane0, engaged, &err);
                if (err) goto pyerr;
                if (ev)
                    hi = mid;
                else
                    lo = mid;
            }
            pc_rk4_substep(p, y, tau, hi, ship0, crane0, engaged, y1, &err);
            if (err) goto pyerr;
            memcpy(y, y1, sizeof y);
            tau = tau + hi;
            P = pc_apply_events(p, y, tau, ship0, crane0, engaged, 0, &err);
            if (err) goto pyerr;
            if (P > peak_P) peak_P = P;
            if (P / hs > peak_F) peak_F = P / hs;
            rem = end - tau;
            if (!(rem > 0.0)) break;
        }
    }
    pc_inputs_at(p, ship0, crane0, h, &sh, cr);
    pc_project_active(p, y, &sh, cr, engaged, 1e-13, 6, ynew, &err);
    if (err) goto pyerr;
    for (i = 0; i < 6; i++)
        if (!isfinite(ynew[i])) {
            snprintf(msg, msg_len, "plant state became non-finite at t=%.6f s", t + h);
            return PC_SIMULATION;
        }
    {
        double res = pc_residual(p, ynew, &sh, cr, engaged, &err);
        if (err) goto pyerr;
        cables->residual = res;
    }
    memcpy(y_io, ynew, sizeof ynew);
    cables->engaged[0] = engaged[0];
    cables->engaged[1] = engaged[1];
    cables->peak_impulse = peak_P;
    cables->peak_tension = peak_F;
    return PC_OK;
pyerr:
    snprintf(msg, msg_len, "%s", err == PC_ZERODIV ? "float division by zero" : "math domain error");
    return err;
}

int pc_step(const pc_params *p, double y[6], double t, double h, const pc_ship *ship0,
            const double crane0[PC_NCRANE], int *slack_cable, char *msg, size_t msg_len)
{
    pc_cables cs;
    pc_cables_init(&cs);
    return pc_step_cables(p, y, &cs, t, h, ship0, crane0, slack_cable, msg, msg_len);
}

int pc_step_cables(const pc_params *p, double y[6], pc_cables *cables, double t, double h, const pc_ship *ship0,
                   const double crane0[PC_NCRANE], int *slack_cable, char *msg, size_t msg_len)
{
    double vals[21], ynew[6];
    pc_ship sh;
    double cr[PC_NCRANE];
    pc_outputs_t o;
    int i, err = PC_OK;
    vals[0] = ship0->x;
    vals[1] = ship0->x_dot;
    vals[2] = ship0->x_ddot;
    vals[3] = ship0->z;
    vals[4] = ship0->z_dot;
    vals[5] = ship0->z_ddot;
    vals[6] = ship0->theta;
    vals[7] = ship0->theta_dot;
    vals[8] = ship0->theta_ddot;
    memcpy(vals + 9, crane0, PC_NCRANE * sizeof(double));
    if (slack_cable) *slack_cable = 0;
    for (i = 0; i < 21; i++)
        if (!isfinite(vals[i])) {
            snprintf(msg, msg_len, "plant: non-finite input at t=%.6f s", t);
            return PC_NONFINITE_INPUT;
        }
    if (p->cable_model == PC_CABLE_UNILATERAL) return pc_step_unilateral(p, y, cables, t, h, ship0, crane0, msg, msg_len);
    pc_rk4_step(p, y, t, h, ship0, crane0, ynew, &err);
    if (err) goto pyerr;
    for (i = 0; i < 6; i++)
        if (!isfinite(ynew[i])) {
            snprintf(msg, msg_len, "plant state became non-finite at t=%.6f s", t + h);
            return PC_SIMULATION;
        }
    pc_inputs_at(p, ship0, crane0, h, &sh, cr);
    pc_outputs(p, ynew, &sh, cr, &o, &err);
    if (err) goto pyerr;
    if (o.F1 <= 0.0 || o.F2 <= 0.0) {
        int cable = o.F1 <= 0.0 ? 1 : 2;
        double F = cable == 1 ? o.F1 : o.F2;
        if (slack_cable) *slack_cable = cable;
        snprintf(msg, msg_len, "cable %d went slack at t=%.6f s (tension %.6g N <= 0); "
                 "the two-cable model is invalid from here on", cable, t + h, F);
        return PC_SLACK;
    }
    memcpy(y, ynew, sizeof ynew);
    cables->residual = o.constraint_residual;
    return PC_OK;
pyerr:
    snprintf(msg, msg_len, "%s", err == PC_ZERODIV ? "float division by zero" : "math domain error");
    return err;
}

int pc_initial_state(const pc_params *p, const double pose0[3], int start_in_equilibrium,
                     const pc_ship *ship, const double crane[PC_NCRANE], double y0[6],
                     char *msg, size_t msg_len)
{
    double pose[3], y[6], r[2];
    int i, err = PC_OK;
    char tup[128];
    if (start_in_equilibrium) {
        /* equilibrium_pose(geom, ship.pose, ...): the rig as the plant sees it (ship frame convention) */
        pc_ship eff;
        double fict[2];
        int rc;
        pc_ship_frame(p, ship, &eff, fict);
        rc = cg_equilibrium_pose(&p->geom, eff.x, eff.z, eff.theta, crane[0], crane[3], crane[6], crane[9],
                                 pose0, 1e-12, 50, pose, msg, msg_len);
        if (rc == 1) return PC_CONFIGURATION;
        if (rc == 2) return PC_ZERODIV;
    } else {
        pose[0] = pose0[0];
        pose[1] = pose0[1];
        pose[2] = pose0[2];
        y[0] = pose[0];
        y[1] = pose[1];
        y[2] = pose[2];
        y[3] = y[4] = y[5] = 0.0;
        pc_constraint_residuals(p, y, ship, crane, r, &err);
        if (err) goto pyerr;
        if (!(pmax(fabs(r[0]), fabs(r[1])) <= 1e-6)) {
            snprintf(msg, msg_len, "the pose payload_x0, payload_z0, payload_theta0 = %s does not hang from the "
                     "cables: |P4/6| - Lh1 = %.6g m, |P5/7| - Lh2 = %.6g m (allowed 1e-06 m)",
                     cg_repr_tuple(pose0, 3, tup, sizeof tup), r[0], r[1]);
            return PC_CONFIGURATION;
        }
    }
    y[0] = pose[0];
    y[1] = pose[1];
    y[2] = pose[2];
    y[3] = y[4] = y[5] = 0.0;
    pc_project(p, y, ship, crane, 1e-13, 6, y0, &err);
    if (err) goto pyerr;
    for (i = 0; i < 6; i++)
        if (!isfinite(y0[i])) {
            char big[256];
            snprintf(msg, msg_len, "initial payload state is not finite: %s", cg_repr_tuple(y0, 6, big, sizeof big));
            return PC_CONFIGURATION;
        }
    return PC_OK;
pyerr:
    snprintf(msg, msg_len, "%s", err == PC_ZERODIV ? "float division by zero" : "math domain error");
    return err;
}
