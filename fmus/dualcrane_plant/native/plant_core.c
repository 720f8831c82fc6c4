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
 * ship_frame_acceleration) of /work/main:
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

void pc_solve(const pc_params *p, const double y[6], const pc_ship *ship, const double crane[PC_NCRANE],
              double out[5], int *err)
{
    const cg_geometry *geom = &p->geom;
    double x8 = y[0], z8 = y[1], th = y[2], xd = y[3], zd = y[4], thd = y[5];
    double tips[2][6], ends[2][4], k[2][3], rhs[2], rn[2], minv[3];
    double mp = geom->mp, Jp = geom->Jp;
    double fx, fz, ft, a11, a12, a22, b1, b2, det, lam1, lam2;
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
    fx = -p->c_x * xd;
    fz = mp * geom->g - p->c_z * zd;
    ft = -p->c_theta * thd;
    if (p->ship_frame == PC_FRAME_SHIP) {
        pc_ship sh;
        double fict[2];
        pc_ship_frame(p, ship, &sh, fict);
        if (fict[0] != 0.0 || fict[1] != 0.0) { /* an exact zero is skipped: no signed-zero differences */
            fx = fx + mp * fict[0];
            fz = fz + mp * fict[1];
        }
    }
    minv[0] = 1.0 / mp;
    minv[1] = 1.0 / mp;
    minv[2] = 1.0 / Jp;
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
    const cg_geometry *geom = &p->geom;
    double sv[5], tips[2][6], ends[2][4], r[2][2], n[2];
    double b1 = crane[0], b1d = crane[1], b1dd = crane[2], b2 = crane[3], b2d = crane[4], b2dd = crane[5];
    double L1 = crane[6], L1d = crane[7], L2 = crane[9], L2d = crane[10];
    double th_s, j1[2], j2[2], c1[2], c2[2], cross1, cross2, F1, F2, tau1, tau2;
    int i;
    pc_solve(p, y, ship, crane, sv, err);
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

/* Exactly python_twins/plant_rk4.py rk4_step:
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

int pc_step(const pc_params *p, double y[6], double t, double h, const pc_ship *ship0,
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
