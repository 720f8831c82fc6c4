/* ik_core.c -- see ik_core.h.  Twin of dualcrane/ik.py, expression for expression. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twin needs Python's rounding */
#endif

#include "crane_geometry.h" /* (listed here too: native_build.py picks shared sources from the .c includes) */
#include "ik_core.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static double icos(double x, int *err)
{
    if (isinf(x) && *err == IK_OK) *err = IK_DOMAIN;
    return cos(x);
}

static double isin(double x, int *err)
{
    if (isinf(x) && *err == IK_OK) *err = IK_DOMAIN;
    return sin(x);
}

static double idiv(double a, double b, int *err)
{
    if (b == 0.0) {
        if (*err == IK_OK) *err = IK_ZERODIV;
        return NAN;
    }
    return a / b;
}

/* --- weighting schemes ------------------------------------------------------------------- */

const char *const IK_SCHEME_NAMES[IK_NSCHEMES] = {
    "identity", "luff1_off", "luff2_slow", "hoist2_off", "coordinate_balance", "franklin_powell",
    "constant_power", "constant_power_symmetric", "dynamic_power"};

int ik_scheme_index(const char *name)
{
    int i;
    if (!name) return -1;
    for (i = 0; i < IK_NSCHEMES; i++)
        if (strcmp(name, IK_SCHEME_NAMES[i]) == 0) return i;
    return -1;
}

int ik_weighting_matrix(const char *scheme, const cg_geometry *geom, double W[16])
{
    double d[4];
    int k = ik_scheme_index(scheme), i;
    /* (2.8056e5) ** 2 etc.: CPython float ** 2 is libm pow(x, 2.0), correctly rounded = x * x */
    const double p1 = 2.8056e5 * 2.8056e5, p2 = 2.2112e5 * 2.2112e5;
    const double p3 = 9.8112e3 * 9.8112e3, p4 = 9.8113e3 * 9.8113e3;
    switch (k) {
    case 0: d[0] = 1.0; d[1] = 1.0; d[2] = 1.0; d[3] = 1.0; break;
    case 1: d[0] = 1e6; d[1] = 1.0; d[2] = 1.0; d[3] = 1.0; break;
    case 2: d[0] = 1.0; d[1] = 1e3; d[2] = 1.0; d[3] = 1.0; break;
    case 3: d[0] = 1.0; d[1] = 1.0; d[2] = 1.0; d[3] = 1e6; break;
    case 4: d[0] = geom->Lb1; d[1] = geom->Lb2; d[2] = 1.0; d[3] = 1.0; break;
    case 5: /* franklin_powell_peaks = (7.0, 9.0, 4.0, 5.0) */
        d[0] = geom->Lb1 / (7.0 * 7.0);
        d[1] = geom->Lb2 / (9.0 * 9.0);
        d[2] = 1.0 / (4.0 * 4.0);
        d[3] = 1.0 / (5.0 * 5.0);
        break;
    case 6: d[0] = p1; d[1] = p2; d[2] = p3; d[3] = p4; break;
    case 7: d[0] = p1; d[1] = p1; d[2] = p3; d[3] = p3; break;
    default: return -1;
    }
    for (i = 0; i < 16; i++) W[i] = 0.0;
    for (i = 0; i < 4; i++) W[5 * i] = d[i];
    return 0;
}

/* --- symmetric eigenvalues / SVD (LAPACK replacements) ----------------------------------- */

double ik_min_eigenvalue4(const double W[16])
{
    double a[4][4], mn;
    int i, j, p, q, sweep;
    for (i = 0; i < 4; i++)
        for (j = 0; j <= i; j++) a[i][j] = a[j][i] = W[4 * i + j];
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0.0;
        for (p = 0; p < 4; p++)
            for (q = p + 1; q < 4; q++) off += a[p][q] * a[p][q];
        if (off == 0.0) break;
        for (p = 0; p < 4; p++)
            for (q = p + 1; q < 4; q++) {
                double theta, t, c, s;
                int k;
                if (a[p][q] == 0.0) continue;
                theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (k = 0; k < 4; k++) {
                    double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (k = 0; k < 4; k++) {
                    double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
    }
    mn = a[0][0];
    for (i = 1; i < 4; i++)
        if (a[i][i] < mn) mn = a[i][i];
    return mn;
}

double ik_cond2(const double m[3][3])
{
    /* one-sided Jacobi (Hestenes) on the columns of m; singular values = column norms */
    double a[3][3], s[3], smax, smin;
    int i, j, p, q, sweep, rotated;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) a[i][j] = m[i][j];
    for (sweep = 0; sweep < 60; sweep++) {
        rotated = 0;
        for (p = 0; p < 3; p++)
            for (q = p + 1; q < 3; q++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, c, sn;
                for (i = 0; i < 3; i++) {
                    alpha += a[i][p] * a[i][p];
                    beta += a[i][q] * a[i][q];
                    gamma += a[i][p] * a[i][q];
                }
                if (gamma == 0.0 || fabs(gamma) <= 1e-16 * sqrt(alpha) * sqrt(beta)) continue;
                rotated = 1;
                zeta = (beta - alpha) / (2.0 * gamma);
                t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                c = 1.0 / sqrt(1.0 + t * t);
                sn = c * t;
                for (i = 0; i < 3; i++) {
                    double ap = a[i][p], aq = a[i][q];
                    a[i][p] = c * ap - sn * aq;
                    a[i][q] = sn * ap + c * aq;
                }
            }
        if (!rotated) break;
    }
    for (j = 0; j < 3; j++) s[j] = sqrt(a[0][j] * a[0][j] + a[1][j] * a[1][j] + a[2][j] * a[2][j]);
    smax = s[0];
    smin = s[0];
    for (j = 1; j < 3; j++) {
        if (s[j] > smax) smax = s[j];
        if (s[j] < smin) smin = s[j];
    }
    return smax / smin;
}

/* --- check_weighting ------------------------------------------------------------------------ */

int ik_check_weighting(const double W[16], double Winv[16], char *msg, size_t n)
{
    double L[4][4], Li[4][4];
    int i, j, k, bi = 0, bj = 0;
    double best = -1.0;
    int sym = 1;
    for (i = 0; i < 16; i++)
        if (!isfinite(W[i])) {
            snprintf(msg, n, "W has a non-finite entry");
            return IK_WEIGHTING;
        }
    /* np.allclose(W, W.T, rtol=1e-12, atol=1e-300): |a - b| <= atol + rtol |b|, b = W.T */
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++) {
            double a = W[4 * i + j], b = W[4 * j + i];
            if (!(fabs(a - b) <= 1e-300 + 1e-12 * fabs(b))) sym = 0;
        }
    if (!sym) {
        char r1[48], r2[48];
        for (i = 0; i < 4; i++)
            for (j = 0; j < 4; j++) {
                double d = fabs(W[4 * i + j] - W[4 * j + i]);
                if (d > best) {
                    best = d;
                    bi = i;
                    bj = j;
                }
            }
        snprintf(msg, n, "W is not symmetric: W[%d,%d]=%s but W[%d,%d]=%s", bi, bj,
                 cg_repr_np(W[4 * bi + bj], r1), bj, bi, cg_repr_np(W[4 * bj + bi], r2));
        return IK_WEIGHTING;
    }
    /* Cholesky of the lower triangle (LAPACK dpotrf 'L' on numpy's Fortran copy) */
    for (j = 0; j < 4; j++) {
        double s = W[4 * j + j];
        for (k = 0; k < j; k++) s -= L[j][k] * L[j][k];
        if (!(s > 0.0)) {
            snprintf(msg, n, "W is not positive definite (smallest eigenvalue %.6g)", ik_min_eigenvalue4(W));
            return IK_WEIGHTING;
        }
        L[j][j] = sqrt(s);
        for (i = j + 1; i < 4; i++) {
            double t = W[4 * i + j];
            for (k = 0; k < j; k++) t -= L[i][k] * L[j][k];
            L[i][j] = t * (1.0 / L[j][j]); /* OpenBLAS potf2 scales by the reciprocal */
        }
        for (i = 0; i < j; i++) L[i][j] = 0.0;
    }
    /* L^-1 (lower) by forward substitution, column by column */
    for (j = 0; j < 4; j++) {
        for (i = 0; i < j; i++) Li[i][j] = 0.0;
        Li[j][j] = 1.0 / L[j][j];
        for (i = j + 1; i < 4; i++) {
            double t = 0.0;
            for (k = j; k < i; k++) t += L[i][k] * Li[k][j];
            Li[i][j] = -t / L[i][i];
        }
    }
    /* W^-1 = L^-T L^-1: (i, j) = sum_k Li[k][i] Li[k][j], k from max(i, j) */
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++) {
            int k0 = i > j ? i : j;
            double t = Li[k0][i] * Li[k0][j];
            for (k = k0 + 1; k < 4; k++) t += Li[k][i] * Li[k][j];
            Winv[4 * i + j] = t;
        }
    return IK_OK;
}

int ik_set_weighting(ik_controller *c, const double W[16], char *msg, size_t n)
{
    double Winv[16];
    int rc = ik_check_weighting(W, Winv, msg, n);
    if (rc) return rc;
    memcpy(c->Winv, Winv, sizeof Winv);
    memcpy(c->W, W, sizeof c->W);
    return IK_OK;
}

/* --- A and y -------------------------------------------------------------------------------- */

void ik_jacobian_rows(const cg_geometry *g, double ts, double xsd, double zsd, double tsd, double b1,
                      double b2, double L1, double L2, double r1, double r2, double tp, double x8d,
                      double z8d, double tpd, int row3, double A[3][4], double y[3], int *err)
{
    double Lb1 = g->Lb1, Lb2 = g->Lb2, ds1 = g->ds1, ds2 = g->ds2, dp1 = g->dp1, dp2 = g->dp2;
    double c1 = icos(r1, err), sn1 = isin(r1, err), c2 = icos(r2, err), sn2 = isin(r2, err);
    double cb1 = icos(-ts - r1 + b1, err);
    double cb2 = icos(ts - r2 + b2, err);
    double J[3], J1, J2, Jt, sbt1, sbt2, sts, f1, f2, g1, g2;
    int zd = 0;
    A[0][0] = idiv(-Lb1 * cb1, c1, err);
    A[0][1] = 0.0;
    A[0][2] = idiv(1.0, c1, err);
    A[0][3] = 0.0;
    A[1][0] = 0.0;
    A[1][1] = idiv(-Lb2 * cb2, c2, err);
    A[1][2] = 0.0;
    A[1][3] = idiv(1.0, c2, err);
    y[0] = idiv(-zsd * c1 + ds1 * tsd * icos(r1 + ts, err) - Lb1 * tsd * cb1 + sn1 * xsd
                - sn1 * x8d + z8d * c1 - dp1 * tpd * icos(tp + r1, err), c1, err);
    y[1] = idiv(-zsd * c2 - ds2 * tsd * icos(r2 - ts, err) + Lb2 * tsd * cb2 - sn2 * xsd
                + dp2 * tpd * icos(-tp + r2, err) + sn2 * x8d + z8d * c2, c2, err);
    if (row3 == IK_ROW3_LISTING) {
        cg_listing_J55_J56(g, tp, r1, r2, &J1, &J2, &zd);
        Jt = 0.0;
    } else if (row3 != IK_ROW3_DERIVED) { /* ParameterError(f"row3={row3!r} is not 'derived' or 'listing'") */
        if (*err == IK_OK) *err = IK_ROW3;
        return;
    } else {
        cg_force_balance_jacobian(g, tp, r1, r2, J, &zd);
        J1 = J[0];
        J2 = J[1];
        Jt = J[2];
    }
    if (zd && *err == IK_OK) *err = IK_ZERODIV;
    sbt1 = isin(b1 - ts, err);
    sbt2 = isin(b2 + ts, err);
    sts = isin(ts, err);
    f1 = xsd - ds1 * sts * tsd - Lb1 * sbt1 * tsd + dp1 * isin(tp, err) * tpd - x8d;
    f2 = -xsd - ds2 * sts * tsd + Lb2 * sbt2 * tsd + dp2 * isin(tp, err) * tpd + x8d;
    g1 = idiv(J1, L1 * c1, err);
    g2 = idiv(J2, L2 * c2, err);
    A[2][0] = g1 * Lb1 * sbt1;
    A[2][1] = g2 * Lb2 * sbt2;
    A[2][2] = -g1 * sn1;
    A[2][3] = -g2 * sn2;
    y[2] = -(g1 * f1 + g2 * f2 + Jt * tpd);
}

/* --- minimum norm solution -------------------------------------------------------------------- */

static int ik_check_cond(double cond, int has_t, double t, char *msg, size_t n)
{
    char at[64] = "";
    if (isfinite(cond) && !(cond > IK_COND_LIMIT)) return IK_OK;
    if (has_t) snprintf(at, sizeof at, " at t=%.6f s", t);
    snprintf(msg, n, "A W^-1 A^T is numerically singular%s: condition number %.3g > 1e+12 (the cranes "
             "cannot compensate in this configuration)", at, cond);
    return IK_WEIGHTING;
}

int ik_min_norm_rows(double A[3][4], const double y[3], const double Wi[16], int has_t, double t,
                     int exact_cond, double x[4], double *cond, char *msg, size_t n)
{
    const double *a0 = A[0], *a1 = A[1], *a2 = A[2];
    double B[4][3], m[3][3];
    double m00, m01, m02, m10, m11, m12, m20, m21, m22, c00, c01, c02, det, r;
    double i00, i01, i02, i10, i11, i12, i20, i21, i22, fro, cnd, l0, l1, l2;
    int k, i, j, rc;
    for (k = 0; k < 4; k++) {
        const double *w = Wi + 4 * k;
        B[k][0] = w[0] * a0[0] + w[1] * a0[1] + w[2] * a0[2] + w[3] * a0[3];
        B[k][1] = w[0] * a1[0] + w[1] * a1[1] + w[2] * a1[2] + w[3] * a1[3];
        B[k][2] = w[0] * a2[0] + w[1] * a2[1] + w[2] * a2[2] + w[3] * a2[3];
    }
    for (i = 0; i < 3; i++) {
        const double *a = A[i];
        for (j = 0; j < 3; j++) m[i][j] = a[0] * B[0][j] + a[1] * B[1][j] + a[2] * B[2][j] + a[3] * B[3][j];
    }
    m00 = m[0][0]; m01 = m[0][1]; m02 = m[0][2];
    m10 = m[1][0]; m11 = m[1][1]; m12 = m[1][2];
    m20 = m[2][0]; m21 = m[2][1]; m22 = m[2][2];
    c00 = m11 * m22 - m12 * m21;
    c01 = m12 * m20 - m10 * m22;
    c02 = m10 * m21 - m11 * m20;
    det = m00 * c00 + m01 * c01 + m02 * c02;
    if (det == 0.0 || !isfinite(det)) return ik_check_cond(INFINITY, has_t, t, msg, n);
    r = 1.0 / det;
    i00 = c00 * r; i01 = (m02 * m21 - m01 * m22) * r; i02 = (m01 * m12 - m02 * m11) * r;
    i10 = c01 * r; i11 = (m00 * m22 - m02 * m20) * r; i12 = (m02 * m10 - m00 * m12) * r;
    i20 = c02 * r; i21 = (m01 * m20 - m00 * m21) * r; i22 = (m00 * m11 - m01 * m10) * r;
    fro = sqrt((m00 * m00 + m01 * m01 + m02 * m02 + m10 * m10 + m11 * m11 + m12 * m12
                + m20 * m20 + m21 * m21 + m22 * m22)
               * (i00 * i00 + i01 * i01 + i02 * i02 + i10 * i10 + i11 * i11 + i12 * i12
                  + i20 * i20 + i21 * i21 + i22 * i22));
    cnd = fro;
    if (exact_cond || fro > IK_COND_LIMIT) {
        cnd = ik_cond2((const double(*)[3])m);
        rc = ik_check_cond(cnd, has_t, t, msg, n);
        if (rc) return rc;
    }
    l0 = i00 * y[0] + i01 * y[1] + i02 * y[2];
    l1 = i10 * y[0] + i11 * y[1] + i12 * y[2];
    l2 = i20 * y[0] + i21 * y[1] + i22 * y[2];
    for (k = 0; k < 4; k++) x[k] = B[k][0] * l0 + B[k][1] * l1 + B[k][2] * l2;
    *cond = cnd;
    return IK_OK;
}

/* --- rates ------------------------------------------------------------------------------------ */

static int ik_pyerr(int err, char *msg, size_t n)
{
    snprintf(msg, n, "%s", err == IK_ZERODIV ? "float division by zero"
                           : err == IK_ROW3 ? "row3 is not 'derived' or 'listing'" : "math domain error");
    return err;
}

int ik_rates(const ik_controller *c, double t, const ik_ship *ship, const double crane_pos[4],
             const double pose[3], double x8_dot, double z8_dot, int exact_cond, double x[4], double *rho1,
             double *rho2, double *cond, char *msg, size_t n)
{
    double vals[13], sum = 0.0, h[4], A[3][4], y[3];
    int i, err = IK_OK, rc;
    vals[0] = ship->theta;
    vals[1] = ship->x_dot;
    vals[2] = ship->z_dot;
    vals[3] = ship->theta_dot;
    for (i = 0; i < 4; i++) vals[4 + i] = crane_pos[i];
    for (i = 0; i < 3; i++) vals[8 + i] = pose[i];
    vals[11] = x8_dot;
    vals[12] = z8_dot;
    for (i = 0; i < 13; i++) sum = sum + vals[i];
    if (!isfinite(sum)) {
        char tup[640];
        snprintf(msg, n, "IK controller: non-finite input at t=%.6f s: %s", t,
                 cg_repr_tuple(vals, 13, tup, sizeof tup));
        return IK_NONFINITE;
    }
    /* hoist_fall_angles: cos/sin of theta_s, beta, theta_p (finite here unless x_s/z_s...) */
    if (isinf(ship->theta) || isinf(crane_pos[0]) || isinf(crane_pos[1]) || isinf(pose[2]))
        return ik_pyerr(IK_DOMAIN, msg, n);
    cg_hoist_fall_angles(&c->geom, ship->x, ship->z, ship->theta, crane_pos[0], crane_pos[1], pose[0], pose[1],
                         pose[2], h);
    ik_jacobian_rows(&c->geom, ship->theta, ship->x_dot, ship->z_dot, ship->theta_dot, crane_pos[0], crane_pos[1],
                     crane_pos[2], crane_pos[3], h[0], h[1], pose[2], x8_dot, z8_dot, 0.0, c->row3, A, y, &err);
    if (err) return ik_pyerr(err, msg, n);
    rc = ik_min_norm_rows(A, y, c->Winv, 1, t, exact_cond, x, cond, msg, n);
    if (rc) return rc;
    *rho1 = h[0];
    *rho2 = h[1];
    return IK_OK;
}

double ik_scale_to_rate_limits(double x[4], const double limits[4])
{
    double k = 1.0;
    int i;
    for (i = 0; i < 4; i++)
        if (limits[i] > 0.0 && fabs(x[i]) > limits[i]) {
            double q = limits[i] / fabs(x[i]);
            if (q < k) k = q;
        }
    for (i = 0; i < 4; i++) x[i] = x[i] * k;
    return k;
}

int ik_rates_and_derivatives(const ik_controller *c, double t, const ik_ship *ship, const double crane_pos[4],
                             const double crane_rates[4], const double pose[3], const double pose_vel[3],
                             double x8_dot, double z8_dot, double eps, double x[4], double xdot[4],
                             double *rho1, double *rho2, double *cond, char *msg, size_t n)
{
    return ik_rates_and_derivatives_limited(c, t, ship, crane_pos, crane_rates, pose, pose_vel, x8_dot, z8_dot, eps,
                                            NULL, x, xdot, NULL, rho1, rho2, cond, msg, n);
}

int ik_rates_and_derivatives_limited(const ik_controller *c, double t, const ik_ship *ship,
                                     const double crane_pos[4], const double crane_rates[4], const double pose[3],
                                     const double pose_vel[3], double x8_dot, double z8_dot, double eps,
                                     const double limits[4], double x[4], double xdot[4], double *k,
                                     double *rho1, double *rho2, double *cond, char *msg, size_t n)
{
    double xp[4], xm[4], r1, r2, cd;
    int rc, s, i;
    rc = ik_rates(c, t, ship, crane_pos, pose, x8_dot, z8_dot, 1, x, rho1, rho2, cond, msg, n);
    if (rc) return rc;
    if (limits) {
        double kc = ik_scale_to_rate_limits(x, limits);
        if (k) *k = kc;
    } else if (k) {
        *k = 1.0;
    }
    for (s = 0; s < 2; s++) {
        double tau = s == 0 ? eps : -eps;
        ik_ship sh;
        double cp[4], pp[3];
        sh.x = ship->x + tau * (ship->x_dot + 0.5 * tau * ship->x_ddot);
        sh.x_dot = ship->x_dot + tau * ship->x_ddot;
        sh.x_ddot = ship->x_ddot;
        sh.z = ship->z + tau * (ship->z_dot + 0.5 * tau * ship->z_ddot);
        sh.z_dot = ship->z_dot + tau * ship->z_ddot;
        sh.z_ddot = ship->z_ddot;
        sh.theta = ship->theta + tau * (ship->theta_dot + 0.5 * tau * ship->theta_ddot);
        sh.theta_dot = ship->theta_dot + tau * ship->theta_ddot;
        sh.theta_ddot = ship->theta_ddot;
        for (i = 0; i < 4; i++) cp[i] = crane_pos[i] + tau * crane_rates[i];
        if (c->payload_sensing == IK_SENSING_MEASURED) {
            for (i = 0; i < 3; i++) pp[i] = pose[i] + tau * pose_vel[i];
        } else {
            pp[0] = pose[0] + tau * x8_dot;
            pp[1] = pose[1] + tau * z8_dot;
            pp[2] = pose[2];
        }
        rc = ik_rates(c, t + tau, &sh, cp, pp, x8_dot, z8_dot, 0, s == 0 ? xp : xm, &r1, &r2, &cd, msg, n);
        if (rc) return rc;
        if (limits) ik_scale_to_rate_limits(s == 0 ? xp : xm, limits); /* each probe by its own factor */
    }
    for (i = 0; i < 4; i++) xdot[i] = (xp[i] - xm[i]) / (2.0 * eps);
    return IK_OK;
}
