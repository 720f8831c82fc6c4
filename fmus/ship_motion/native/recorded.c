/* recorded.c -- see recorded.h (port of dualcrane.recorded) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "recorded.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csvtable.h"
#include "ship_core.h"

static const double PI = 3.141592653589793;

/* ==== the cubic spline: scipy.interpolate.CubicSpline (not-a-knot), operation for operation ==== */

/* LAPACK dgtsv for one right-hand side: dl (n-1), d (n), du (n-1) overwritten; b -> x.
 * Gaussian elimination with partial pivoting (row interchange when |d_i| < |dl_i|). */
static int gtsv(int n, double *dl, double *d, double *du, double *b) {
    int i;
    double fact, temp;
    double *du2 = dl; /* after an interchange dl holds the second superdiagonal */
    for (i = 0; i < n - 2; i++) {
        if (fabs(d[i]) >= fabs(dl[i])) {
            if (d[i] == 0.0) return i + 1;
            fact = dl[i] / d[i];
            d[i + 1] = d[i + 1] - fact * du[i];
            b[i + 1] = b[i + 1] - fact * b[i];
            dl[i] = 0.0;
        } else {
            fact = d[i] / dl[i];
            d[i] = dl[i];
            temp = d[i + 1];
            d[i + 1] = du[i] - fact * temp;
            dl[i] = du[i + 1];
            du[i + 1] = -fact * dl[i];
            du[i] = temp;
            temp = b[i];
            b[i] = b[i + 1];
            b[i + 1] = temp - fact * b[i + 1];
        }
    }
    if (n > 1) {
        i = n - 2;
        if (fabs(d[i]) >= fabs(dl[i])) {
            if (d[i] == 0.0) return i + 1;
            fact = dl[i] / d[i];
            d[i + 1] = d[i + 1] - fact * du[i];
            b[i + 1] = b[i + 1] - fact * b[i];
        } else {
            fact = d[i] / dl[i];
            d[i] = dl[i];
            temp = d[i + 1];
            d[i + 1] = du[i] - fact * temp;
            du[i] = temp;
            temp = b[i];
            b[i] = b[i + 1];
            b[i + 1] = temp - fact * b[i + 1];
        }
    }
    if (d[n - 1] == 0.0) return n;
    b[n - 1] = b[n - 1] / d[n - 1];
    if (n > 1) b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) / d[n - 2];
    for (i = n - 3; i >= 0; i--) b[i] = (b[i] - du[i] * b[i + 1] - du2[i] * b[i + 2]) / d[i];
    return 0;
}

/* CubicSpline(x, y) for one column y (stride ys), n >= 4: c (4 x (n-1) x 3, column dof) */
static int cubic_column(const double *x, const double *y, int ys, int n, double *c, int dof) {
    int i, m = n - 1, rc;
    double *dx = (double *)malloc((size_t)m * sizeof(double));
    double *slope = (double *)malloc((size_t)m * sizeof(double));
    double *dl = (double *)malloc((size_t)n * sizeof(double));
    double *dd = (double *)malloc((size_t)n * sizeof(double));
    double *du = (double *)malloc((size_t)n * sizeof(double));
    double *b = (double *)malloc((size_t)n * sizeof(double));
    if (!dx || !slope || !dl || !dd || !du || !b) {
        rc = -1;
        goto out;
    }
    for (i = 0; i < m; i++) dx[i] = x[i + 1] - x[i];
    for (i = 0; i < m; i++) slope[i] = (y[(i + 1) * ys] - y[i * ys]) / dx[i];
    /* banded A: A[1, 1:-1] = 2 (dx[:-1] + dx[1:]), A[0, 2:] = dx[:-1], A[2, :-2] = dx[1:] */
    for (i = 1; i < n - 1; i++) dd[i] = 2 * (dx[i - 1] + dx[i]);
    for (i = 1; i < n - 1; i++) du[i] = dx[i - 1];     /* du[j] = A[0, j + 1] */
    for (i = 0; i < n - 2; i++) dl[i] = dx[i + 1];     /* dl[j] = A[2, j] */
    for (i = 1; i < n - 1; i++) b[i] = 3 * (dx[i] * slope[i - 1] + dx[i - 1] * slope[i]);
    {
        double d0 = x[2] - x[0], d1 = x[n - 1] - x[n - 3];
        dd[0] = dx[1];
        du[0] = x[2] - x[0];
        b[0] = ((dx[0] + 2 * d0) * dx[1] * slope[0] + (dx[0] * dx[0]) * slope[1]) / d0;
        dd[n - 1] = dx[m - 2];
        dl[n - 2] = x[n - 1] - x[n - 3];
        b[n - 1] = ((dx[m - 1] * dx[m - 1]) * slope[m - 2] + (2 * d1 + dx[m - 1]) * dx[m - 2] * slope[m - 1]) / d1;
    }
    rc = gtsv(n, dl, dd, du, b) ? -1 : 0;
    if (rc) goto out;
    /* CubicHermiteSpline(x, y, s) */
    for (i = 0; i < m; i++) {
        double t = (b[i] + b[i + 1] - 2 * slope[i]) / dx[i];
        c[((size_t)0 * m + i) * 3 + dof] = t / dx[i];
        c[((size_t)1 * m + i) * 3 + dof] = (slope[i] - b[i]) / dx[i] - t;
        c[((size_t)2 * m + i) * 3 + dof] = b[i];
        c[((size_t)3 * m + i) * 3 + dof] = y[i * ys];
    }
out:
    free(dx);
    free(slope);
    free(dl);
    free(dd);
    free(du);
    free(b);
    return rc;
}

/* ==== the quintic spline: algorithm RECORDED_QUINTIC =======================================
 *
 * The not-a-knot quintic interpolant of make_interp_spline(s, y, k=5), computed as
 * follows (dualcrane.core.motion.splines.quintic_pieces does exactly the same operations):
 *
 *  1. knots T (n + 6): s_0 six times, s_3 .. s_{n-4}, s_{n-1} six times.
 *  2. sample i lies in the knot span l(i) = 5 for i <= 2, i + 3 for 3 <= i <= n-4,
 *     n - 1 for i >= n - 3 (T_l <= s_i < T_{l+1}; the last sample in the last span);
 *     row i of the collocation matrix holds B_{l-5..l}(s_i), computed by de Boor's
 *     BSPLVB recurrence (bsplvb below), in columns l-5 .. l.
 *  3. the n x n system is solved by Gaussian elimination WITHOUT pivoting (the matrix is
 *     totally positive: de Boor, SPLINT), in band form: for pivot p = 0..n-1, for rows
 *     i = p+1 .. min(p+5, n-1) with A[i][p] != 0: f = A[i][p] / A[p][p]; A[i][c] -= f A[p][c]
 *     for c = p+1 .. min(p+5, n-1); rhs[i] -= f rhs[p]; then back substitution
 *     x_i = (rhs_i - sum_{c=i+1}^{min(i+5,n-1)} A[i][c] x_c) / A[i][i], the sum
 *     subtracted term by term in increasing c.
 *  4. power-basis pieces [T_l, T_{l+1}], l = 5 .. n-1 (breaks s_0, s_3, .., s_{n-4}, s_{n-1}):
 *     with a_q = x_{l-5+q} (q = 0..5), for m = 0..5: (m >= 1) a_q = ((a_q - a_{q-1}) * (6 - m))
 *     / (T_{l-5+q+6-m} - T_{l-5+q}) for q = 5 down to m; then
 *     D_m = sum_{r=0}^{5-m} a_{m+r} B_r, B = bsplvb(T, l, T_l, 5 - m), summed in increasing r;
 *     the coefficient of dx^m is D_m / m! (m! = 1, 1, 2, 6, 24, 120).
 */

#define QK 5

/* B_{l-deg..l}(x) of degree deg on knots T, x in [T_l, T_{l+1}] (de Boor's BSPLVB) */
static void bsplvb(const double *T, int l, double x, int deg, double *b) {
    double dl[QK], dr[QK];
    int j, r;
    b[0] = 1.0;
    for (j = 0; j < deg; j++) {
        double saved = 0.0;
        dr[j] = T[l + 1 + j] - x;
        dl[j] = x - T[l - j];
        for (r = 0; r <= j; r++) {
            double term = b[r] / (dr[r] + dl[j - r]);
            b[r] = saved + dr[r] * term;
            saved = dl[j - r] * term;
        }
        b[j + 1] = saved;
    }
}

static int quintic(const double *s, const double *Y, int n, double *c) {
    const int W = 2 * QK + 1; /* band width, columns i-5 .. i+5 */
    const double fact[QK + 1] = {1.0, 1.0, 2.0, 6.0, 24.0, 120.0};
    int nint = n - QK, i, p, l, d;
    double *T = (double *)malloc((size_t)(n + QK + 1) * sizeof(double));
    double *A = (double *)calloc((size_t)n * W, sizeof(double));
    double *x = (double *)malloc((size_t)n * 3 * sizeof(double));
    if (!T || !A || !x) {
        free(T);
        free(A);
        free(x);
        return -1;
    }
    for (i = 0; i <= QK; i++) {
        T[i] = s[0];
        T[n + i] = s[n - 1];
    }
    for (i = 3; i <= n - 4; i++) T[i + 3] = s[i];
    /* collocation rows */
    for (i = 0; i < n; i++) {
        double b[QK + 1];
        int q;
        l = i <= 2 ? QK : (i >= n - 3 ? n - 1 : i + 3);
        bsplvb(T, l, s[i], QK, b);
        for (q = 0; q <= QK; q++) A[(size_t)i * W + (l - QK + q) - i + QK] = b[q];
        for (d = 0; d < 3; d++) x[i * 3 + d] = Y[i * 3 + d];
    }
#define BAND(r, col) A[(size_t)(r) * W + (col) - (r) + QK]
    /* elimination without pivoting */
    for (p = 0; p < n; p++) {
        int last = p + QK < n - 1 ? p + QK : n - 1, cc;
        double piv = BAND(p, p);
        for (i = p + 1; i <= last; i++) {
            double f;
            if (BAND(i, p) == 0.0) continue;
            f = BAND(i, p) / piv;
            for (cc = p + 1; cc <= last; cc++) BAND(i, cc) = BAND(i, cc) - f * BAND(p, cc);
            for (d = 0; d < 3; d++) x[i * 3 + d] = x[i * 3 + d] - f * x[p * 3 + d];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        int last = i + QK < n - 1 ? i + QK : n - 1, cc;
        for (d = 0; d < 3; d++) {
            double v = x[i * 3 + d];
            for (cc = i + 1; cc <= last; cc++) v = v - BAND(i, cc) * x[cc * 3 + d];
            x[i * 3 + d] = v / BAND(i, i);
        }
    }
#undef BAND
    /* power basis on [T_l, T_{l+1}] */
    for (l = QK; l <= n - 1; l++) {
        int idx = l - QK, m, q, r;
        double a[3][QK + 1];
        for (d = 0; d < 3; d++)
            for (q = 0; q <= QK; q++) a[d][q] = x[(l - QK + q) * 3 + d];
        for (m = 0; m <= QK; m++) {
            double b[QK + 1];
            if (m > 0)
                for (d = 0; d < 3; d++)
                    for (q = QK; q >= m; q--) {
                        int j = l - QK + q;
                        a[d][q] = ((a[d][q] - a[d][q - 1]) * (double)(QK + 1 - m)) / (T[j + QK + 1 - m] - T[j]);
                    }
            bsplvb(T, l, T[l], QK - m, b);
            for (d = 0; d < 3; d++) {
                double v = 0.0;
                for (r = 0; r <= QK - m; r++) v = v + a[d][m + r] * b[r];
                c[((size_t)(QK - m) * nint + idx) * 3 + d] = v / fact[m];
            }
        }
    }
    free(T);
    free(A);
    free(x);
    return 0;
}

int recorded_spline(int kind, const double *s, const double *Y, int n, int *nint, double **breaks, double **c) {
    int i, d, ni, order;
    double *bk, *cc;
    if (kind == REC_CUBIC) {
        ni = n - 1;
        order = 4;
    } else {
        ni = n - QK;
        order = QK + 1;
    }
    bk = (double *)malloc((size_t)(ni + 1) * sizeof(double));
    cc = (double *)malloc((size_t)order * ni * 3 * sizeof(double));
    if (!bk || !cc) {
        free(bk);
        free(cc);
        return -1;
    }
    if (kind == REC_CUBIC) {
        for (i = 0; i < n; i++) bk[i] = s[i];
        for (d = 0; d < 3; d++)
            if (cubic_column(s, Y + d, 3, n, cc, d)) {
                free(bk);
                free(cc);
                return -1;
            }
    } else {
        bk[0] = s[0];
        for (i = 3; i <= n - 4; i++) bk[i - 2] = s[i];
        bk[ni] = s[n - 1];
        if (quintic(s, Y, n, cc)) {
            free(bk);
            free(cc);
            return -1;
        }
    }
    *nint = ni;
    *breaks = bk;
    *c = cc;
    return 0;
}

/* ==== the record ======================================================================== */

void recorded_free(RecordedMotion *r) {
    if (!r) return;
    free(r->breaks);
    free(r->c);
    free(r->source);
    memset(r, 0, sizeof *r);
}

int recorded_copy(RecordedMotion *dst, const RecordedMotion *src) {
    RecordedMotion t = *src;
    size_t nc = (size_t)src->order * src->nint * 3;
    t.breaks = (double *)malloc((size_t)(src->nint + 1) * sizeof(double));
    t.c = (double *)malloc(nc * sizeof(double));
    t.source = (char *)malloc(strlen(src->source ? src->source : "") + 1);
    if (!t.breaks || !t.c || !t.source) {
        free(t.breaks);
        free(t.c);
        free(t.source);
        return -1;
    }
    memcpy(t.breaks, src->breaks, (size_t)(src->nint + 1) * sizeof(double));
    memcpy(t.c, src->c, nc * sizeof(double));
    strcpy(t.source, src->source ? src->source : "");
    *dst = t;
    return 0;
}

int recorded_init(RecordedMotion *r, const double *time, const double *surge, const double *heave,
                  const double *pitch, int n, int kind, double ramp_time, const char *source, ShipError *err) {
    const double *cols[3];
    double *s = NULL, *Y = NULL;
    int i, d, rc;
    memset(r, 0, sizeof *r);
    cols[0] = surge;
    cols[1] = heave;
    cols[2] = pitch;
    if (n < 2) return ship_fail(err, "ParameterError", "recorded motion %s: need at least two samples", source);
    for (i = 0; i < n; i++)
        if (!isfinite(time[i]) || (i > 0 && !(time[i] - time[i - 1] > 0)))
            return ship_fail(err, "ParameterError", "recorded motion %s: time must be finite and strictly increasing",
                             source);
    if (kind == REC_QUINTIC && n < 6)
        return ship_fail(err, "ParameterError", "recorded motion %s: a quintic spline needs at least 6 samples, got %d",
                         source, n);
    if (kind == REC_CUBIC && n < 4)
        return ship_fail(err, "ParameterError", "recorded motion %s: a cubic spline needs at least 4 samples, got %d",
                         source, n);
    s = (double *)malloc((size_t)n * sizeof(double));
    Y = (double *)malloc((size_t)n * 3 * sizeof(double));
    if (!s || !Y) {
        free(s);
        free(Y);
        return ship_fail(err, "MemoryError", "out of memory (%d samples)", n);
    }
    for (d = 0; d < 3; d++)
        for (i = 0; i < n; i++) {
            double v = cols[d] ? cols[d][i] : 0.0;
            if (!isfinite(v)) {
                static const char *const names[3] = {"surge", "heave", "pitch"};
                free(s);
                free(Y);
                return ship_fail(err, "ParameterError", "recorded motion %s: %s has a non-finite sample", source,
                                 names[d]);
            }
            Y[i * 3 + d] = v;
        }
    for (i = 0; i < n; i++) s[i] = time[i] - time[0];
    r->kind = kind;
    r->order = kind == REC_CUBIC ? 4 : QK + 1;
    r->ramp_time = ramp_time;
    r->end = time[n - 1] - time[0];
    r->tol = 1e-9 * (1.0 > r->end ? 1.0 : r->end);
    for (d = 0; d < 3; d++) r->q0[d] = Y[d];
    rc = recorded_spline(kind, s, Y, n, &r->nint, &r->breaks, &r->c);
    free(s);
    free(Y);
    if (rc) return ship_fail(err, "LinAlgError", "recorded motion %s: the spline system is singular", source);
    r->source = (char *)malloc(strlen(source) + 1);
    if (!r->source) {
        recorded_free(r);
        return ship_fail(err, "MemoryError", "out of memory");
    }
    strcpy(r->source, source);
    return 0;
}

/* the header 'name [unit]' (re ^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[\s*([^\]]*?)\s*\]\s*$) */
static int parse_header(const char *col, char *name, size_t nname, char *unit, size_t nunit) {
    const char *p = col, *e = col + strlen(col), *nb, *ub, *ue, *close;
    size_t k;
    while (p < e && (k = py_space_len(p, e)) > 0) p += k;
    if (p >= e || !(isalpha((unsigned char)*p) || *p == '_') || (unsigned char)*p >= 0x80) return 0;
    nb = p;
    while (p < e && (unsigned char)*p < 0x80 && (isalnum((unsigned char)*p) || *p == '_')) p++;
    if ((size_t)(p - nb) >= nname) return 0;
    memcpy(name, nb, (size_t)(p - nb));
    name[p - nb] = '\0';
    while (p < e && (k = py_space_len(p, e)) > 0) p += k;
    if (p >= e || *p != '[') return 0;
    p++;
    close = memchr(p, ']', (size_t)(e - p));
    if (!close) return 0;
    /* after ']': only whitespace */
    {
        const char *q = close + 1;
        while (q < e && (k = py_space_len(q, e)) > 0) q += k;
        if (q != e) return 0;
    }
    ub = p;
    ue = close;
    py_strip(&ub, &ue);
    if ((size_t)(ue - ub) >= nunit) return 0;
    memcpy(unit, ub, (size_t)(ue - ub));
    unit[ue - ub] = '\0';
    for (k = 0; name[k]; k++) name[k] = (char)tolower((unsigned char)name[k]);
    return 1;
}

int recorded_read(RecordedMotion *r, const char *path, int kind, double ramp_time, ShipError *err) {
    /* name, units, factors */
    static const char *const names[4] = {"time", "surge", "heave", "pitch"};
    static const char *const units[4][2] = {{"s", NULL}, {"m", "mm"}, {"m", "mm"}, {"rad", "deg"}};
    static const double factors[4][2] = {{1.0, 0.0}, {1.0, 1e-3}, {1.0, 1e-3}, {1.0, PI / 180.0}};
    static const char *const ignored[3] = {"sway", "roll", "yaw"};
    static const char *const result_cols[4] = {"time", "ship.x", "ship.z", "ship.theta"};
    const char *kname = kind == REC_CUBIC ? "cubic" : "quintic";
    CsvTable t;
    int found_col[4] = {-1, -1, -1, -1}, j, q, rc = -1;
    double found_f[4] = {0, 0, 0, 0};
    double *vals[4] = {NULL, NULL, NULL, NULL};
    StrBuf m;
    memset(r, 0, sizeof *r);
    if (csv_read_file(path, "ship-motion record", &t, err)) return -1;
    sb_init(&m);
    for (j = 0; j < t.ncol; j++) {
        const char *col = t.columns[j];
        char name[256], unit[1024];
        int ni = -1, ui = -1, u;
        if (parse_header(col, name, sizeof name, unit, sizeof unit)) {
            /* name, unit from the header */
        } else {
            int rcol = -1;
            for (q = 0; q < 4; q++)
                if (strcmp(col, result_cols[q]) == 0) rcol = q;
            if (rcol >= 0) {
                strcpy(name, names[rcol]);
                strcpy(unit, units[rcol][0]);
            } else if (strchr(col, '.') || strcmp(col, "elevation") == 0) {
                continue;
            } else {
                data_file_error(err, path, 0, col, "column header must be 'name [unit]', e.g. 'heave [m]'");
                goto out;
            }
        }
        for (q = 0; q < 3; q++)
            if (strcmp(name, ignored[q]) == 0) break;
        if (q < 3) continue;
        for (q = 0; q < 4; q++)
            if (strcmp(name, names[q]) == 0) ni = q;
        if (ni < 0) {
            sb_puts(&m, "unknown column ");
            sb_repr_str(&m, name);
            sb_puts(&m, " (known: time, surge, heave, pitch, sway, roll, yaw)");
            data_file_error(err, path, 0, col, m.s);
            goto out;
        }
        for (u = 0; u < 2; u++)
            if (units[ni][u] && strcmp(unit, units[ni][u]) == 0) ui = u;
        if (ui < 0) {
            sb_puts(&m, "unknown unit ");
            sb_repr_str(&m, unit);
            sb_printf(&m, " for %s (known: ", name);
            for (u = 0; u < 2 && units[ni][u]; u++) sb_printf(&m, "%s%s", u ? ", " : "", units[ni][u]);
            sb_putc(&m, ')');
            data_file_error(err, path, 0, col, m.s);
            goto out;
        }
        if (found_col[ni] >= 0) {
            sb_printf(&m, "%s given twice", name);
            data_file_error(err, path, 0, col, m.s);
            goto out;
        }
        found_col[ni] = j;
        found_f[ni] = factors[ni][ui];
    }
    if (found_col[0] < 0) {
        sb_puts(&m, "missing column 'time [s]'; header is ");
        for (j = 0; j < t.ncol; j++) {
            if (j) sb_putc(&m, ',');
            sb_puts(&m, t.columns[j]);
        }
        data_file_error(err, path, 0, "time [s]", m.s);
        goto out;
    }
    if (found_col[1] < 0 && found_col[2] < 0 && found_col[3] < 0) {
        data_file_error(err, path, 0, NULL,
                        "missing columns: need at least one of 'surge [m]', 'heave [m]', 'pitch [rad]'");
        goto out;
    }
    if (csv_check_increasing(&t, found_col[0], err)) goto out;
    {
        size_t need = kind == REC_QUINTIC ? 6 : 4, i;
        if (t.nrow < need) {
            sb_printf(&m, "%lu samples; the %s spline needs at least %lu", (unsigned long)t.nrow, kname,
                      (unsigned long)need);
            data_file_error(err, path, 0, NULL, m.s);
            goto out;
        }
        for (q = 0; q < 4; q++) {
            if (found_col[q] < 0) continue;
            vals[q] = (double *)malloc(t.nrow * sizeof(double));
            if (!vals[q]) {
                ship_fail(err, "MemoryError", "out of memory");
                goto out;
            }
            for (i = 0; i < t.nrow; i++) vals[q][i] = csv_value(&t, i, found_col[q]) * found_f[q];
        }
    }
    rc = recorded_init(r, vals[0], vals[1], vals[2], vals[3], (int)t.nrow, kind, ramp_time, path, err);
out:
    for (q = 0; q < 4; q++) free(vals[q]);
    sb_free(&m);
    csv_free(&t);
    return rc;
}

/* RecordEndError */
static int record_end(const RecordedMotion *r, double t, double model_time, ShipError *err) {
    StrBuf m;
    sb_init(&m);
    sb_printf(&m, "recorded ship motion %s: requested t=", r->source);
    sb_num(&m, ".6g", t);
    sb_puts(&m, " s");
    if (!isnan(model_time)) {
        sb_puts(&m, " of the record (simulation time t=");
        sb_num(&m, ".6g", model_time);
        sb_puts(&m, " s: the record is Froude-scaled)");
    }
    if (t < 0) sb_puts(&m, ", before the start (t = 0 s)");
    else {
        sb_puts(&m, ", past the end of the record (it ends at t=");
        sb_num(&m, ".6g", r->end);
        sb_puts(&m, " s)");
    }
    ship_fail(err, "RecordEndError", "%s", m.s);
    sb_free(&m);
    return -1;
}

/* sum_j dx^(k-1-j) coef_j f_j over the k coefficients of piece i (PPoly derivative
 * factors f: 1, or k..1, or k(k-1)..) */
static void piece(const RecordedMotion *r, int i, double dx, int deriv, double out[3]) {
    int order = r->order, k = order - deriv, j, d;
    double p[6];
    for (j = 0; j < k; j++) p[j] = pow(dx, (double)(k - 1 - j));
    for (d = 0; d < 3; d++) {
        double v = 0.0;
        for (j = 0; j < k; j++) {
            double c = r->c[((size_t)j * r->nint + i) * 3 + d];
            if (deriv == 1) c = c * (double)(order - 1 - j);
            else if (deriv == 2) c = c * (double)((order - 1 - j) * (order - 2 - j));
            v = v + p[j] * c;
        }
        out[d] = v;
    }
}

int recorded_evaluate(const RecordedMotion *r, double t, double model_time, double out[9], ShipError *err) {
    double tt, v[3], vd[3], vdd[3], rr, dr, ddr;
    int lo, hi, i, d;
    if (!(-r->tol <= t && t <= r->end + r->tol)) return record_end(r, t, model_time, err);
    tt = t < 0.0 ? 0.0 : t; /* min(max(t, 0.0), end) */
    if (tt > r->end) tt = r->end;
    /* bisect_right(breaks, tt) - 1, clamped to [0, nint - 1] */
    lo = 0;
    hi = r->nint + 1;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (tt < r->breaks[mid]) hi = mid;
        else lo = mid + 1;
    }
    i = lo - 1;
    if (i < 0) i = 0;
    if (i > r->nint - 1) i = r->nint - 1;
    piece(r, i, tt - r->breaks[i], 0, v);
    piece(r, i, tt - r->breaks[i], 1, vd);
    piece(r, i, tt - r->breaks[i], 2, vdd);
    if (r->ramp_time > 0.0) {
        ship_smoothstep(t / r->ramp_time, &rr, &dr, &ddr);
        dr = dr / r->ramp_time;
        ddr = ddr / pow(r->ramp_time, 2.0);
    } else {
        rr = 1.0;
        dr = ddr = 0.0;
    }
    for (d = 0; d < 3; d++) {
        double dd = v[d] - r->q0[d];
        out[3 * d] = 0.0 + rr * dd;
        out[3 * d + 1] = dr * dd + rr * vd[d];
        out[3 * d + 2] = ddr * dd + 2.0 * dr * vd[d] + rr * vdd[d];
    }
    return 0;
}
