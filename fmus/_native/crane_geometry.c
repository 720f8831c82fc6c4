/* crane_geometry.c -- see crane_geometry.h.  Twin of dualcrane/geometry.py (and the force
 * balance of dualcrane/ik.py), expression for expression. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twin needs Python's rounding */
#endif

#include "crane_geometry.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CG_PI 3.141592653589793

const char *const CG_GEOMETRY_NAMES[9] = {"ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g"};

void cg_geometry_default(cg_geometry *g)
{
    g->ds1 = 36.0;
    g->ds2 = 36.0;
    g->Lb1 = 24.0 * sqrt(2.0);
    g->Lb2 = g->Lb1;
    g->dp1 = 12.0;
    g->dp2 = 12.0;
    g->mp = 2000.0;
    /* mp / 12.0 * (3.0 + (dp1 + dp2) ** 2) */
    g->Jp = cg_uniform_bar_Jp(g->mp, g->dp1, g->dp2);
    g->g = 9.81;
}

double cg_uniform_bar_Jp(double mp, double dp1, double dp2)
{
    return mp / 12.0 * (3.0 + (dp1 + dp2) * (dp1 + dp2));
}

int cg_geometry_check(const cg_geometry *g, char *err, size_t cap)
{
    int i;
    char r[40];
    for (i = 0; i < 9; i++) {
        double v = *cg_geometry_field((cg_geometry *)g, i);
        if (!isfinite(v)) {
            if (err && cap) snprintf(err, cap, "parameter %s=%s is not finite", CG_GEOMETRY_NAMES[i], cg_repr(v, r));
            return -1;
        }
        if (v <= 0.0) {
            if (err && cap) snprintf(err, cap, "parameter %s=%s must be > 0", CG_GEOMETRY_NAMES[i], cg_repr(v, r));
            return -1;
        }
    }
    return 0;
}

void cg_static_tensions(const cg_geometry *g, double theta_p, double rho_I1, double rho_I2, double *F1, double *F2)
{
    double D = (g->dp2 * cos(rho_I1) * cos(theta_p - rho_I2) + g->dp1 * cos(rho_I2) * cos(theta_p + rho_I1));
    double mg = g->mp * g->g;
    *F1 = mg * g->dp2 * cos(theta_p - rho_I2) / D;
    *F2 = mg * g->dp1 * cos(theta_p + rho_I1) / D;
}

double *cg_geometry_field(cg_geometry *g, int i)
{
    switch (i) {
    case 0: return &g->ds1;
    case 1: return &g->ds2;
    case 2: return &g->Lb1;
    case 3: return &g->Lb2;
    case 4: return &g->dp1;
    case 5: return &g->dp2;
    case 6: return &g->mp;
    case 7: return &g->Jp;
    case 8: return &g->g;
    default: return NULL;
    }
}

/* --- CPython's math.hypot ---------------------------------------------------------------------
 * CPython (3.10+) does not call libm hypot(): math.hypot is vector_norm() of Modules/mathmodule.c
 * (scaled squares as exact double-length products, compensated sum, one differential
 * correction).  glibc's hypot differs from it in the last bit for ~0.6 % of arguments, so the
 * twin needs this.  The exact product uses Dekker's split (no fma(): mingw's is unreliable);
 * tested bit-identical to CPython 3.11's math.hypot on 1e6 random pairs incl. subnormals. */
typedef struct {
    double hi, lo;
} cg_dl;

static cg_dl cg_dl_fast_sum(double a, double b)
{
    cg_dl r;
    r.hi = a + b;
    r.lo = (a - r.hi) + b;
    return r;
}

static cg_dl cg_dl_split(double x)
{
    cg_dl r;
    double t = x * 134217729.0; /* Veltkamp constant 2^27 + 1 */
    r.hi = t - (t - x);
    r.lo = x - r.hi;
    return r;
}

static cg_dl cg_dl_mul(double x, double y)
{
    cg_dl a = cg_dl_split(x), b = cg_dl_split(y), r;
    double p = a.hi * b.hi;
    double q = a.hi * b.lo + a.lo * b.hi;
    r.hi = p + q;
    r.lo = p - r.hi + q + a.lo * b.lo;
    return r;
}

static double cg_vector_norm2(double v0, double v1, double max)
{
    double x, h, scale, csum = 1.0, frac1 = 0.0, frac2 = 0.0, vec[2];
    cg_dl pr, sm;
    int max_e, i;
    if (max == 0.0) return max;
    frexp(max, &max_e);
    if (max_e < -1023) /* subnormals: lift to normals (ldexp(1, -max_e) would overflow) */
        return DBL_MIN * cg_vector_norm2(v0 / DBL_MIN, v1 / DBL_MIN, max / DBL_MIN);
    scale = ldexp(1.0, -max_e);
    vec[0] = v0;
    vec[1] = v1;
    for (i = 0; i < 2; i++) {
        x = vec[i] * scale;
        pr = cg_dl_mul(x, x);
        sm = cg_dl_fast_sum(csum, pr.hi);
        csum = sm.hi;
        frac1 += pr.lo;
        frac2 += sm.lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2));
    pr = cg_dl_mul(-h, h);
    sm = cg_dl_fast_sum(csum, pr.hi);
    csum = sm.hi;
    frac1 += pr.lo;
    frac2 += sm.lo;
    x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}

double cg_hypot(double x, double y)
{
    double ax = fabs(x), ay = fabs(y), max = 0.0;
    if (ax > max) max = ax;
    if (ay > max) max = ay;
    if (isinf(max)) return max;
    if (isnan(ax) || isnan(ay)) return NAN;
    return cg_vector_norm2(ax, ay, max);
}

void cg_rotate(double theta, double x, double z, double *ox, double *oz)
{
    double c = cos(theta), s = sin(theta);
    *ox = x * c + z * s;
    *oz = -x * s + z * c;
}

void cg_jib_tips_ship(const cg_geometry *g, double beta1, double beta2, double out[4])
{
    out[0] = g->ds1 - g->Lb1 * cos(beta1);
    out[1] = -g->Lb1 * sin(beta1);
    out[2] = -g->ds2 + g->Lb2 * cos(beta2);
    out[3] = -g->Lb2 * sin(beta2);
}

void cg_jib_tips_inertial(const cg_geometry *g, double xs, double zs, double theta_s,
                          double beta1, double beta2, double out[4])
{
    double t[4], r1x, r1z, r2x, r2z;
    cg_jib_tips_ship(g, beta1, beta2, t);
    cg_rotate(theta_s, t[0], t[1], &r1x, &r1z);
    cg_rotate(theta_s, t[2], t[3], &r2x, &r2z);
    out[0] = xs + r1x;
    out[1] = zs + r1z;
    out[2] = xs + r2x;
    out[3] = zs + r2z;
}

void cg_payload_ends(const cg_geometry *g, double x8, double z8, double theta_p, double out[4])
{
    double c = cos(theta_p), s = sin(theta_p);
    out[0] = x8 + g->dp1 * c;
    out[1] = z8 - g->dp1 * s;
    out[2] = x8 - g->dp2 * c;
    out[3] = z8 + g->dp2 * s;
}

int cg_hoist_fall_angles(const cg_geometry *g, double xs, double zs, double theta_s,
                         double beta1, double beta2, double x8, double z8, double theta_p,
                         double out[4])
{
    double tip[4], e[4];
    double r1x, r1z, r2x, r2z;
    if (isinf(theta_s) || isinf(beta1) || isinf(beta2) || isinf(theta_p)) { /* math.cos(inf): ValueError */
        out[0] = out[1] = out[2] = out[3] = NAN;
        return -1;
    }
    cg_jib_tips_inertial(g, xs, zs, theta_s, beta1, beta2, tip);
    cg_payload_ends(g, x8, z8, theta_p, e);
    r1x = tip[0] - e[0];
    r1z = tip[1] - e[1];
    r2x = tip[2] - e[2];
    r2z = tip[3] - e[3];
    out[0] = atan2(r1x, -r1z);
    out[1] = atan2(-r2x, -r2z);
    out[2] = cg_hypot(r1x, r1z);
    out[3] = cg_hypot(r2x, r2z);
    return 0;
}

static double cg_div(double a, double b, int *zerodiv)
{
    if (b == 0.0) {
        if (zerodiv) *zerodiv = 1;
        return NAN;
    }
    return a / b;
}

double cg_force_balance(const cg_geometry *g, double theta_p, double rho1, double rho2, int *zerodiv)
{
    double mg = g->mp * g->g;
    double N = g->dp2 * cos(theta_p - rho2) * sin(rho1) - g->dp1 * cos(theta_p + rho1) * sin(rho2);
    double D = g->dp2 * cos(rho1) * cos(theta_p - rho2) + g->dp1 * cos(rho2) * cos(theta_p + rho1);
    return cg_div(mg * N, D, zerodiv);
}

void cg_force_balance_jacobian(const cg_geometry *g, double theta_p, double rho1, double rho2,
                               double J[3], int *zerodiv)
{
    double d1 = g->dp1, d2 = g->dp2;
    double mg = g->mp * g->g;
    double c1 = cos(rho1), s1 = sin(rho1), c2 = cos(rho2), s2 = sin(rho2);
    double cp1 = cos(theta_p + rho1), sp1 = sin(theta_p + rho1);
    double cm2 = cos(theta_p - rho2), sm2 = sin(theta_p - rho2);
    double N = d2 * cm2 * s1 - d1 * cp1 * s2;
    double D = d2 * c1 * cm2 + d1 * c2 * cp1;
    double dN[3], dD[3];
    int j;
    dN[0] = d2 * cm2 * c1 + d1 * sp1 * s2;
    dN[1] = d2 * sm2 * s1 - d1 * cp1 * c2;
    dN[2] = -d2 * sm2 * s1 + d1 * sp1 * s2;
    dD[0] = -d2 * s1 * cm2 - d1 * c2 * sp1;
    dD[1] = d2 * c1 * sm2 - d1 * s2 * cp1;
    dD[2] = -d2 * c1 * sm2 - d1 * c2 * sp1;
    for (j = 0; j < 3; j++)
        J[j] = cg_div(mg * (dN[j] * D - N * dD[j]), D * D, zerodiv);
}

void cg_listing_J55_J56(const cg_geometry *g, double theta_p, double rI1, double rI2,
                        double *J55, double *J56, int *zerodiv)
{
    double dp1 = g->dp1, dp2 = g->dp2, mg = g->mp * g->g, tp = theta_p;
    double t1 = mg * dp1;
    double t3 = sin(tp + rI1), t4 = cos(tp + rI1);
    double t6 = cos(rI2), t8 = cos(rI1);
    double t11 = cos(tp + rI2);
    double t13 = dp1 * t4 * t6 + dp2 * t8 * t11;
    double t14 = cg_div(1.0, t13, zerodiv), t21 = cg_div(1.0, t13 * t13, zerodiv);
    double t16 = sin(rI1), t35 = sin(rI2);
    double t27 = -dp1 * t3 * t6 - dp2 * t16 * t11;
    double t5, t9, t20, t22, t15, t31;
    *J55 = -t1 * t3 * t14 * t16 - t1 * t4 * t21 * t16 * t27 + t1 * t4 * t14 * t8 + t21 * dp2 * mg * t11 * t35 * t27;
    t5 = dp1 * t4;
    t9 = dp2 * t8;
    t20 = sin(tp + rI2);
    t22 = -t5 * t35 - t9 * t20;
    t15 = t21;
    t31 = cg_div(dp2, t13, zerodiv);
    *J56 = (-mg * dp1 * t4 * t15 * t16 * t22 + t15 * dp2 * mg * t11 * t35 * t22
            + t31 * mg * t20 * t35 - t31 * mg * t11 * t6);
}

double cg_equilibrium_rho_I2(const cg_geometry *g, double theta_p, double rho_I1)
{
    return atan2(g->dp2 * cos(theta_p) * sin(rho_I1),
                 g->dp1 * cos(theta_p + rho_I1) - g->dp2 * sin(theta_p) * sin(rho_I1));
}

/* --- configure ------------------------------------------------------------------------- */

static int cg_check_finite(const char *name, double v, char *msg, size_t n)
{
    char r[32];
    if (isfinite(v)) return 0;
    snprintf(msg, n, "parameter %s=%s is not finite", name, cg_repr(v, r));
    return 1;
}

static int cg_solve_crane(const char *name, double Lb, double a, double b, double rho,
                          double *beta, double *Lh, char *msg, size_t n)
{
    double p = b * cos(rho) - a * sin(rho);
    double q = a * a + b * b - Lb * Lb;
    double disc = p * p - q;
    if (disc < 0.0) {
        snprintf(msg, n, "%s: no real hoist length reaches the payload (discriminant %.6g m^2 < 0); "
                 "the jib (Lb=%.6g m) is too short for this payload height and hoist-fall angle",
                 name, disc, Lb);
        return 1;
    }
    *Lh = -p + sqrt(disc);
    if (*Lh <= 0.0) {
        snprintf(msg, n, "%s: hoist length Lh=%.6g m <= 0 for this request", name, *Lh);
        return 1;
    }
    *beta = atan2(b + *Lh * cos(rho), a - *Lh * sin(rho));
    if (!(0.0 < *beta && *beta < CG_PI)) {
        snprintf(msg, n, "%s: luff angle beta=%.6g deg puts the jib below the deck", name,
                 *beta * (180.0 / CG_PI));
        return 1;
    }
    return 0;
}

int cg_configure(const cg_geometry *g, double height, double theta_p, double rho_I1,
                 const double *rho_I2p, double x8, cg_configuration *out, char *msg, size_t n)
{
    double rho_I2, z8, a1, b1, a2, b2, beta1, Lh1, beta2, Lh2;
    if (cg_check_finite("height", height, msg, n) || cg_check_finite("theta_p", theta_p, msg, n)
        || cg_check_finite("rho_I1", rho_I1, msg, n) || cg_check_finite("x8", x8, msg, n))
        return 1;
    rho_I2 = rho_I2p ? *rho_I2p : cg_equilibrium_rho_I2(g, theta_p, rho_I1);
    if (cg_check_finite("rho_I2", rho_I2, msg, n)) return 1;
    if (fabs(rho_I1) >= 0.5 * CG_PI) {
        snprintf(msg, n, "rho_I1=%.6g deg: a hoist fall must hang below its jib tip", rho_I1 * (180.0 / CG_PI));
        return 1;
    }
    if (fabs(rho_I2) >= 0.5 * CG_PI) {
        snprintf(msg, n, "rho_I2=%.6g deg: a hoist fall must hang below its jib tip", rho_I2 * (180.0 / CG_PI));
        return 1;
    }
    z8 = -height;
    a1 = g->ds1 - x8 - g->dp1 * cos(theta_p);
    b1 = height + g->dp1 * sin(theta_p);
    if (cg_solve_crane("crane 1", g->Lb1, a1, b1, rho_I1, &beta1, &Lh1, msg, n)) return 1;
    a2 = g->ds2 + x8 - g->dp2 * cos(theta_p);
    b2 = height - g->dp2 * sin(theta_p);
    if (cg_solve_crane("crane 2", g->Lb2, a2, b2, rho_I2, &beta2, &Lh2, msg, n)) return 1;
    out->beta1 = beta1;
    out->beta2 = beta2;
    out->Lh1 = Lh1;
    out->Lh2 = Lh2;
    out->x8 = x8;
    out->z8 = z8;
    out->theta_p = theta_p;
    out->rho_I1 = rho_I1;
    out->rho_I2 = rho_I2;
    return 0;
}

/* --- equilibrium_pose -------------------------------------------------------------------- */

typedef struct {
    const cg_geometry *g;
    double xs, zs, ts, b1, b2, L1, L2;
} cg_eq_problem;

static void cg_eq_residual(const cg_eq_problem *p, const double q[3], double r[3], int *zerodiv)
{
    double h[4];
    cg_hoist_fall_angles(p->g, p->xs, p->zs, p->ts, p->b1, p->b2, q[0], q[1], q[2], h);
    r[0] = h[2] - p->L1;
    r[1] = h[3] - p->L2;
    r[2] = cg_div(cg_force_balance(p->g, q[2], h[0], h[1], zerodiv), p->g->mp * p->g->g, zerodiv);
}

/* Solve J x = b (3x3) exactly as numpy.linalg.solve does it on the reference machine
 * (OpenBLAS dgesv: left-looking getf2 -- per column: apply the earlier row swaps, U part by
 * dot products, the rest minus a dot product, first largest |pivot|, multipliers times the
 * reciprocal pivot -- then laswp and the two triangular solves; dot products and updates
 * with fused multiply-add).  The operation order was found and verified by helper "glue"
 * (bit-identical to numpy 2.4 / scipy-openblas 0.3.31, Haswell/SkylakeX kernels, on 3000
 * random systems); other BLAS builds may round differently, so the portable reference is the
 * pure-Python twin dualcrane.core.linalg.solve3 (same operations, exact fma).
 * Returns 1 on an exactly zero pivot (numpy: LinAlgError "Singular matrix"). */
static int cg_solve3(double J[3][3], double b[3], double x[3])
{
    int piv[3], i, j, k;
    for (j = 0; j < 3; ++j) {
        for (i = 0; i < j; ++i)
            if (piv[i] != i) {
                double t = J[i][j];
                J[i][j] = J[piv[i]][j];
                J[piv[i]][j] = t;
            }
        for (i = 1; i < j; ++i) {
            double d = 0.0;
            for (k = 0; k < i; ++k) d = fma(J[i][k], J[k][j], d);
            J[i][j] -= d;
        }
        for (i = j; i < 3; ++i) {
            double d = 0.0;
            for (k = 0; k < j; ++k) d = fma(J[i][k], J[k][j], d);
            J[i][j] -= d;
        }
        {
            int p = j;
            double big = fabs(J[j][j]), r;
            for (i = j + 1; i < 3; ++i)
                if (fabs(J[i][j]) > big) {
                    big = fabs(J[i][j]);
                    p = i;
                }
            piv[j] = p;
            if (J[p][j] == 0.0) return 1;
            r = 1.0 / J[p][j];
            if (p != j)
                for (k = 0; k <= j; ++k) {
                    double t = J[j][k];
                    J[j][k] = J[p][k];
                    J[p][k] = t;
                }
            for (i = j + 1; i < 3; ++i) J[i][j] *= r;
        }
    }
    for (k = 0; k < 3; ++k)
        if (piv[k] != k) {
            double t = b[k];
            b[k] = b[piv[k]];
            b[piv[k]] = t;
        }
    for (j = 0; j < 3; ++j) /* L y = b (unit lower) */
        for (i = j + 1; i < 3; ++i) b[i] = fma(-b[j], J[i][j], b[i]);
    for (j = 2; j >= 0; --j) { /* U x = y */
        b[j] /= J[j][j];
        for (i = 0; i < j; ++i) b[i] = fma(-b[j], J[i][j], b[i]);
    }
    for (i = 0; i < 3; ++i) x[i] = b[i];
    return 0;
}

int cg_equilibrium_pose(const cg_geometry *g, double xs, double zs, double theta_s,
                        double beta1, double beta2, double Lh1, double Lh2,
                        const double *guess, double tol, int max_iter, double q[3],
                        char *msg, size_t n)
{
    cg_eq_problem p;
    double tip[4], r[3], rp[3], qp[3], J[3][3], mb[3], step[3], m;
    int it, i, j, zerodiv = 0;
    char sb1[32], sb2[32], sl1[32], sl2[32], sres[128];
    p.g = g;
    p.xs = xs;
    p.zs = zs;
    p.ts = theta_s;
    p.b1 = beta1;
    p.b2 = beta2;
    p.L1 = Lh1;
    p.L2 = Lh2;
    if (guess) {
        q[0] = guess[0];
        q[1] = guess[1];
        q[2] = guess[2];
    } else {
        cg_jib_tips_inertial(g, xs, zs, theta_s, beta1, beta2, tip);
        q[0] = 0.5 * (tip[0] + tip[2]);
        q[1] = 0.5 * (tip[1] + tip[3]) + 0.5 * (Lh1 + Lh2);
        q[2] = 0.0;
    }
    for (it = 0; it < max_iter; it++) {
        cg_eq_residual(&p, q, r, &zerodiv);
        if (zerodiv) goto zero;
        /* max(abs(v) for v in r) < tol, with Python's max (first item kept unless a later one is >) */
        m = fabs(r[0]);
        for (i = 1; i < 3; i++)
            if (fabs(r[i]) > m) m = fabs(r[i]);
        if (m < tol) return 0;
        for (j = 0; j < 3; j++) {
            double dq = 1e-7 * (fabs(q[j]) > 1.0 ? fabs(q[j]) : 1.0);
            /* Python max(1.0, abs(q)): returns 1.0 unless abs(q) > 1.0 (also for NaN: 1.0) */
            qp[0] = q[0];
            qp[1] = q[1];
            qp[2] = q[2];
            qp[j] += dq;
            cg_eq_residual(&p, qp, rp, &zerodiv);
            if (zerodiv) goto zero;
            for (i = 0; i < 3; i++) J[i][j] = (rp[i] - r[i]) / dq;
        }
        for (i = 0; i < 3; i++) mb[i] = -r[i];
        if (cg_solve3(J, mb, step)) break; /* np.linalg.LinAlgError -> break */
        for (j = 0; j < 3; j++) q[j] = q[j] + step[j];
    }
    cg_eq_residual(&p, q, r, &zerodiv);
    if (zerodiv) goto zero;
    snprintf(msg, n, "no static equilibrium of the payload found for beta1=%s, beta2=%s, Lh1=%s, Lh2=%s "
             "(residual %s)", cg_repr(beta1, sb1), cg_repr(beta2, sb2), cg_repr(Lh1, sl1), cg_repr(Lh2, sl2),
             cg_repr_tuple(r, 3, sres, sizeof sres));
    return 1;
zero:
    snprintf(msg, n, "float division by zero");
    return 2;
}

/* --- Python-style number formatting ------------------------------------------------------- */

char *cg_repr(double v, char *buf)
{
    char tmp[40], digits[24];
    int p, nd = 0, exp10, decpt, i, pos = 0;
    const char *s;
    if (isnan(v)) {
        strcpy(buf, "nan");
        return buf;
    }
    if (isinf(v)) {
        strcpy(buf, v > 0 ? "inf" : "-inf");
        return buf;
    }
    for (p = 1; p <= 17; p++) {
        snprintf(tmp, sizeof tmp, "%.*e", p - 1, v);
        if (strtod(tmp, NULL) == v) break;
    }
    /* tmp = [-]d[.ddd]e(+|-)xx */
    s = tmp;
    if (*s == '-') {
        buf[pos++] = '-';
        s++;
    }
    for (; *s && *s != 'e'; s++)
        if (*s != '.') digits[nd++] = *s;
    digits[nd] = 0;
    exp10 = atoi(s + 1);
    while (nd > 1 && digits[nd - 1] == '0') digits[--nd] = 0;
    if (v == 0.0) exp10 = 0;
    decpt = exp10 + 1;
    if (decpt > -4 && decpt <= 16) {
        if (decpt <= 0) {
            buf[pos++] = '0';
            buf[pos++] = '.';
            for (i = 0; i < -decpt; i++) buf[pos++] = '0';
            for (i = 0; i < nd; i++) buf[pos++] = digits[i];
        } else if (decpt >= nd) {
            for (i = 0; i < nd; i++) buf[pos++] = digits[i];
            for (i = nd; i < decpt; i++) buf[pos++] = '0';
            buf[pos++] = '.';
            buf[pos++] = '0';
        } else {
            for (i = 0; i < decpt; i++) buf[pos++] = digits[i];
            buf[pos++] = '.';
            for (i = decpt; i < nd; i++) buf[pos++] = digits[i];
        }
        buf[pos] = 0;
    } else {
        buf[pos++] = digits[0];
        if (nd > 1) {
            buf[pos++] = '.';
            for (i = 1; i < nd; i++) buf[pos++] = digits[i];
        }
        snprintf(buf + pos, 16, "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    }
    return buf;
}

char *cg_repr_np(double v, char *buf)
{
    char r[32];
    snprintf(buf, 48, "np.float64(%s)", cg_repr(v, r));
    return buf;
}

char *cg_repr_tuple(const double *v, int n, char *buf, size_t len)
{
    char r[32];
    size_t pos = 0;
    int i;
    if (len == 0) return buf;
    buf[0] = 0;
#define CG_APPEND(str)                                                         \
    do {                                                                       \
        int w_ = snprintf(buf + pos, len - pos, "%s", (str));                  \
        if (w_ < 0 || (size_t)w_ >= len - pos) return buf;                     \
        pos += (size_t)w_;                                                     \
    } while (0)
    CG_APPEND("(");
    for (i = 0; i < n; i++) {
        if (i) CG_APPEND(", ");
        CG_APPEND(cg_repr(v[i], r));
    }
    if (n == 1) CG_APPEND(",");
    CG_APPEND(")");
#undef CG_APPEND
    return buf;
}
