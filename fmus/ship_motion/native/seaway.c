/* seaway.c -- see seaway.h (port of dualcrane.seaway) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "seaway.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csvtable.h"
#include "quadpack.h"
#include "ship_core.h"

static const double PI = 3.141592653589793;
static const char *const DOF_NAMES[3] = {"surge", "heave", "pitch"};

/* ---- spectra ------------------------------------------------------------------------- */

static double omega_peak(const SeaSpectrum *s) { return 2.0 * PI / s->tp; }

/* _pm_shape: 5/16 Hs^2 / wp (wp/w)^5 exp(-5/4 (wp/w)^4), 0 for w <= 0 */
static double pm_shape(double w, double hs, double wp) {
    double wr;
    if (!(w > 0.0)) return 0.0;
    wr = wp / w;
    return 5.0 / 16.0 * hs * hs / wp * pow(wr, 5.0) * exp(-1.25 * pow(wr, 4.0));
}

/* Jonswap._raw (without the normalization) */
static double jonswap_raw(const SeaSpectrum *s, double w) {
    double wp = omega_peak(s);
    double sigma = w <= wp ? s->sigma_low : s->sigma_high;
    double d = w - wp;
    return pm_shape(w, s->hs, wp) * pow(s->gamma, exp(-(d * d) / (2.0 * sigma * sigma * wp * wp)));
}

double sea_spectrum_value(const SeaSpectrum *s, double omega) {
    if (s->kind == SEAWAY_PM) return pm_shape(omega, s->hs, omega_peak(s));
    return s->norm * jonswap_raw(s, omega);
}

static double raw_cb(double w, void *ctx) { return jonswap_raw((const SeaSpectrum *)ctx, w); }
static double value_cb(double w, void *ctx) { return sea_spectrum_value((const SeaSpectrum *)ctx, w); }

#define QUAD_EPS 1.49e-8 /* scipy.integrate.quad's default epsabs and epsrel */

int sea_spectrum_init(SeaSpectrum *s, int kind, double hs, double tp, double gamma, ShipError *err) {
    memset(s, 0, sizeof *s);
    s->kind = kind;
    s->hs = hs;
    s->tp = tp;
    s->gamma = kind == SEAWAY_PM ? 1.0 : gamma;
    s->sigma_low = 0.07;
    s->sigma_high = 0.09;
    s->norm = 1.0;
    if (kind == SEAWAY_JONSWAP) {
        double wp = omega_peak(s), m0;
        m0 = quad_qags(raw_cb, s, 0.0, wp, QUAD_EPS, QUAD_EPS, 200, NULL, NULL) +
             quad_qags(raw_cb, s, wp, 3.0 * wp, QUAD_EPS, QUAD_EPS, 200, NULL, NULL) +
             quad_qagi(raw_cb, s, 3.0 * wp, 1, QUAD_EPS, QUAD_EPS, 200, NULL, NULL);
        s->norm = (hs * hs / 16.0) / m0;
    }
    (void)err;
    return 0;
}

double sea_spectrum_cumulative(const SeaSpectrum *s, double omega) {
    double wp = omega_peak(s), w = omega, edges[5], total = 0.0;
    int ne = 0, i;
    if (w <= 0.0) return 0.0;
    if (s->kind == SEAWAY_PM) return exp(-1.25 * pow(wp / w, 4.0));
    edges[ne++] = 0.0;
    if (0.5 * wp < w) edges[ne++] = 0.5 * wp;
    if (wp < w) edges[ne++] = wp;
    if (1.5 * wp < w) edges[ne++] = 1.5 * wp;
    edges[ne++] = w;
    for (i = 0; i + 1 < ne; i++)
        total = total + quad_qags(value_cb, (void *)s, edges[i], edges[i + 1], QUAD_EPS, QUAD_EPS, 200, NULL, NULL);
    return total / (s->hs * s->hs / 16.0);
}

typedef struct {
    const SeaSpectrum *s;
    double target;
} BandCtx;

static double band_cb(double w, void *ctx) {
    const BandCtx *c = (const BandCtx *)ctx;
    return sea_spectrum_cumulative(c->s, w) - c->target;
}

static int brent_error(int rc, double root, ShipError *err) {
    char r[40];
    if (rc == -1) return ship_fail(err, "ValueError", "f(a) and f(b) must have different signs");
    return ship_fail(err, "RuntimeError", "Failed to converge after 100 iterations, value is %s",
                     py_repr_double(root, r));
}

int sea_spectrum_band(const SeaSpectrum *s, double energy_fraction, double *lo, double *hi, ShipError *err) {
    double tail = 0.5 * (1.0 - energy_fraction), wp = omega_peak(s);
    const double rtol = 4.0 * 2.220446049250313e-16;
    BandCtx c;
    int rc;
    c.s = s;
    c.target = tail;
    rc = brentq(band_cb, &c, 1e-3 * wp, wp, 1e-10 * wp, rtol, 100, lo);
    if (rc) return brent_error(rc, *lo, err);
    c.target = 1.0 - tail;
    rc = brentq(band_cb, &c, wp, 1e3 * wp, 1e-10 * wp, rtol, 100, hi);
    if (rc) return brent_error(rc, *hi, err);
    return 0;
}

/* ---- RAO tables -------------------------------------------------------------------------- */

void sea_rao_free(SeaRAO *r) {
    int d;
    if (!r) return;
    free(r->omega);
    for (d = 0; d < 3; d++) {
        free(r->amp[d]);
        free(r->phase[d]);
        free(r->unwrapped[d]);
    }
    free(r->source);
    memset(r, 0, sizeof *r);
}

/* numpy's float remainder (np.mod): fmod, moved to the sign of b */
static double np_mod(double a, double b) {
    double mod = fmod(a, b);
    if (!b) return mod;
    if (mod) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* np.unwrap(p) (discont pi, period 2 pi) */
static void np_unwrap(const double *p, double *up, int n) {
    const double period = 2.0 * PI, high = period / 2.0, low = -high;
    double cum = 0.0;
    int i;
    if (n <= 0) return;
    up[0] = p[0];
    for (i = 1; i < n; i++) {
        double dd = p[i] - p[i - 1];
        double ddmod = np_mod(dd - low, period) + low, corr;
        if (ddmod == low && dd > 0) ddmod = high;
        corr = ddmod - dd;
        if (fabs(dd) < high) corr = 0.0;
        cum = cum + corr; /* cumsum */
        up[i] = p[i] + cum;
    }
}

static int starts_with(const char *s, const char *prefix) { return strncmp(s, prefix, strlen(prefix)) == 0; }

/* seaway.same_heading: a and b (deg) are the same direction modulo 360 (HEADING_TOL_DEG) */
static int same_heading(double a, double b) { return fabs(np_mod(a - b + 180.0, 360.0) - 180.0) <= 1e-9; }

/* seaway._select_heading(t, None): a heading_deg column of one heading is read as it is (the
 * column is then ignored), one of several is refused with the Python flavour's text (the FMU
 * has no heading parameter: `dualcrane operability --heading` hands it a one-heading table).
 * Returns the column's index (-1: none) or -2 with err. */
static int heading_column(const CsvTable *t, ShipError *err) {
    int hcol = csv_column(t, "heading_deg"), nh = 0, k;
    size_t i;
    double *hs;
    StrBuf m;
    if (hcol < 0) return -1;
    hs = (double *)malloc((t->nrow ? t->nrow : 1) * sizeof(double));
    if (!hs) {
        ship_fail(err, "MemoryError", "out of memory");
        return -2;
    }
    for (i = 0; i < t->nrow; i++) {
        double h = csv_value(t, i, hcol);
        int seen = 0;
        for (k = 0; k < nh; k++)
            if (same_heading(h, hs[k])) seen = 1;
        if (!seen) hs[nh++] = h;
    }
    if (nh <= 1) {
        free(hs);
        return hcol;
    }
    sb_init(&m);
    sb_printf(&m, "the table has %d wave headings (", nh);
    for (k = 0; k < nh; k++) {
        if (k) sb_puts(&m, ", ");
        sb_num(&m, ".6g", hs[k]); /* Python's f"{h:g}" */
    }
    sb_puts(&m, " deg); choose one (the heading to read)");
    data_file_error(err, t->path, 0, "heading_deg", m.s);
    sb_free(&m);
    free(hs);
    return -2;
}

static int rao_from_table(SeaRAO *r, const CsvTable *t, const char *source, ShipError *err) {
    static const char *const amp_units[3][2] = {{"m_per_m", NULL}, {"m_per_m", NULL}, {"rad_per_m", "deg_per_m"}};
    static const double amp_factor[3][2] = {{1.0, 0.0}, {1.0, 0.0}, {1.0, PI / 180.0}};
    static const char *const phase_units[2] = {"rad", "deg"};
    static const double phase_factor[2] = {1.0, PI / 180.0};
    int *known = NULL, d, kind, j, wcol, hcol, rc = -1;
    size_t i, n = t->nrow;
    StrBuf m;
    sb_init(&m);
    memset(r, 0, sizeof *r);
    hcol = heading_column(t, err);
    if (hcol == -2) goto out;
    wcol = csv_column(t, "omega_rad_s");
    if (wcol < 0) {
        int hint = 0;
        for (j = 0; j < t->ncol; j++)
            if (starts_with(t->columns[j], "period")) hint = 1;
        sb_puts(&m, "missing column 'omega_rad_s'");
        if (hint) sb_puts(&m, " (frequencies must be given as omega in rad/s: omega_rad_s = 2 pi / period)");
        sb_puts(&m, "; header is ");
        for (j = 0; j < t->ncol; j++) {
            if (j) sb_putc(&m, ',');
            sb_puts(&m, t->columns[j]);
        }
        data_file_error(err, t->path, 0, "omega_rad_s", m.s);
        goto out;
    }
    known = (int *)calloc((size_t)t->ncol, sizeof(int));
    if (!known) goto oom;
    known[wcol] = 1;
    if (hcol >= 0) known[hcol] = 1;
    r->n = (int)n;
    r->omega = (double *)malloc(n * sizeof(double));
    if (!r->omega) goto oom;
    for (d = 0; d < 3; d++) {
        for (kind = 0; kind < 2; kind++) {
            char prefix[32];
            int found[2], nfound = 0, c, u, nunits = 0, ui = -1;
            const char *const *units = kind == 0 ? amp_units[d] : phase_units;
            const char *unit;
            double factor;
            double *v;
            snprintf(prefix, sizeof prefix, "%s_%s_", DOF_NAMES[d], kind == 0 ? "amp" : "phase");
            for (j = 0; j < t->ncol; j++)
                if (starts_with(t->columns[j], prefix)) {
                    if (nfound < 2) found[nfound] = j;
                    nfound++;
                }
            for (u = 0; u < 2; u++)
                if (units[u]) nunits++;
            if (nfound == 0) {
                char col[64];
                sb_printf(&m, "missing column %s<unit> (units: ", prefix);
                for (u = 0; u < nunits; u++) sb_printf(&m, "%s%s", u ? ", " : "", units[u]);
                sb_putc(&m, ')');
                snprintf(col, sizeof col, "%s%s", prefix, units[0]);
                data_file_error(err, t->path, 0, col, m.s);
                goto out;
            }
            if (nfound > 1) {
                int first = 1;
                sb_printf(&m, "%s %s given twice: [", DOF_NAMES[d], kind == 0 ? "amp" : "phase");
                for (j = 0; j < t->ncol; j++)
                    if (starts_with(t->columns[j], prefix)) {
                        if (!first) sb_puts(&m, ", ");
                        sb_repr_str(&m, t->columns[j]);
                        first = 0;
                    }
                sb_putc(&m, ']');
                data_file_error(err, t->path, 0, t->columns[found[1]], m.s);
                goto out;
            }
            c = found[0];
            unit = t->columns[c] + strlen(prefix);
            for (u = 0; u < nunits; u++)
                if (strcmp(unit, units[u]) == 0) ui = u;
            if (ui < 0) {
                sb_puts(&m, "unknown unit ");
                sb_repr_str(&m, unit);
                sb_puts(&m, " (known: ");
                for (u = 0; u < nunits; u++) sb_printf(&m, "%s%s", u ? ", " : "", units[u]);
                sb_putc(&m, ')');
                data_file_error(err, t->path, 0, t->columns[c], m.s);
                goto out;
            }
            known[c] = 1;
            factor = kind == 0 ? amp_factor[d][ui] : phase_factor[ui];
            v = (double *)malloc(n * sizeof(double));
            if (!v) goto oom;
            if (kind == 0) r->amp[d] = v;
            else r->phase[d] = v;
            for (i = 0; i < n; i++) v[i] = csv_value(t, i, c) * factor;
            if (kind == 0)
                for (i = 0; i < n; i++)
                    if (v[i] < 0) {
                        sb_puts(&m, "negative amplitude ");
                        sb_repr(&m, csv_value(t, i, c));
                        data_file_error(err, t->path, t->lines[i], t->columns[c], m.s);
                        goto out;
                    }
        }
    }
    for (j = 0; j < t->ncol; j++)
        if (!known[j]) {
            sb_puts(&m, "unknown column ");
            sb_repr_str(&m, t->columns[j]);
            data_file_error(err, t->path, 0, t->columns[j], m.s);
            goto out;
        }
    if (csv_check_increasing(t, wcol, err)) goto out;
    for (i = 0; i < n; i++) r->omega[i] = csv_value(t, i, wcol);
    if (r->omega[0] <= 0) {
        sb_puts(&m, "omega must be > 0, got np.float64(");
        sb_repr(&m, r->omega[0]);
        sb_putc(&m, ')');
        data_file_error(err, t->path, t->lines[0], "omega_rad_s", m.s);
        goto out;
    }
    /* RAO.__post_init__ */
    if (n < 2) {
        ship_fail(err, "ParameterError", "RAO omega must be at least two positive, finite, strictly increasing values");
        goto out;
    }
    for (d = 0; d < 3; d++) {
        r->unwrapped[d] = (double *)malloc(n * sizeof(double));
        if (!r->unwrapped[d]) goto oom;
        np_unwrap(r->phase[d], r->unwrapped[d], (int)n);
    }
    r->source = (char *)malloc(strlen(source) + 1);
    if (!r->source) goto oom;
    strcpy(r->source, source);
    rc = 0;
    goto out;
oom:
    ship_fail(err, "MemoryError", "out of memory");
out:
    free(known);
    sb_free(&m);
    if (rc) sea_rao_free(r);
    return rc;
}

int sea_rao_read(SeaRAO *r, const char *path, ShipError *err) {
    CsvTable t;
    int rc;
    memset(r, 0, sizeof *r);
    if (csv_read_file(path, "RAO table", &t, err)) return -1;
    rc = rao_from_table(r, &t, path, err);
    csv_free(&t);
    return rc;
}

int sea_rao_parse(SeaRAO *r, const char *source, const char *text, unsigned long n, ShipError *err) {
    CsvTable t;
    int rc;
    memset(r, 0, sizeof *r);
    if (csv_parse_text(source, text, (size_t)n, "RAO table", &t, err)) return -1;
    rc = rao_from_table(r, &t, source, err);
    csv_free(&t);
    return rc;
}

/* np.interp(x, xp, fp) for one x (left/right: the end values) */
static double np_interp(double x, const double *xp, const double *fp, int n) {
    int lo = 0, hi = n - 1, j;
    double slope, res;
    if (x > xp[n - 1]) return fp[n - 1];
    if (x < xp[0]) return fp[0];
    if (x == xp[n - 1]) return fp[n - 1];
    while (hi - lo > 1) { /* xp[lo] <= x < xp[hi] */
        int mid = lo + (hi - lo) / 2;
        if (xp[mid] <= x) lo = mid;
        else hi = mid;
    }
    j = lo;
    if (xp[j] == x) return fp[j];
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    res = slope * (x - xp[j]) + fp[j];
    if (isnan(res)) {
        res = slope * (x - xp[j + 1]) + fp[j + 1];
        if (isnan(res) && fp[j] == fp[j + 1]) res = fp[j];
    }
    return res;
}

int sea_rao_eval(const SeaRAO *r, int dof, double omega, double *amp, double *phase, ShipError *err) {
    double lo = r->omega[0], hi = r->omega[r->n - 1];
    if (omega < lo * (1 - 1e-12) || omega > hi * (1 + 1e-12)) {
        StrBuf m;
        sb_init(&m);
        sb_puts(&m, "RAO");
        if (r->source && r->source[0]) sb_printf(&m, " %s", r->source);
        sb_puts(&m, ": omega=");
        sb_num(&m, ".6g", omega);
        sb_puts(&m, " rad/s is outside the table [");
        sb_num(&m, ".6g", lo);
        sb_puts(&m, ", ");
        sb_num(&m, ".6g", hi);
        sb_puts(&m, "] rad/s");
        ship_fail(err, "ParameterError", "%s", m.s);
        sb_free(&m);
        return -1;
    }
    *amp = np_interp(omega, r->omega, r->amp[dof], r->n);
    *phase = np_interp(omega, r->omega, r->unwrapped[dof], r->n);
    return 0;
}

/* ---- the generator ------------------------------------------------------------------------ */

void sea_rng_seed(SeaRng *g, uint64_t seed) { g->state = seed; }

uint64_t sea_rng_next(SeaRng *g) {
    uint64_t z;
    g->state += UINT64_C(0x9E3779B97F4A7C15);
    z = g->state;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

double sea_rng_uniform(SeaRng *g) { return (double)(sea_rng_next(g) >> 11) * (1.0 / 9007199254740992.0); }

/* ---- the realization ------------------------------------------------------------------------ */

unsigned long seaway_block_len(int n) { return (unsigned long)(3 + 18) * (unsigned long)n; }

int seaway_from_block(Seaway *s, int n) {
    double *b;
    int r;
    s->n = n;
    s->block = (double *)calloc(seaway_block_len(n) ? seaway_block_len(n) : 1, sizeof(double));
    if (!s->block) return -1;
    b = s->block;
    s->omega = b;
    s->amplitude = b + n;
    s->phase = b + 2 * n;
    for (r = 0; r < 9; r++) {
        s->kc[r] = b + (3 + 2 * r) * (size_t)n;
        s->ks[r] = b + (4 + 2 * r) * (size_t)n;
    }
    return 0;
}

void seaway_free(Seaway *s) {
    if (!s) return;
    free(s->block);
    memset(s, 0, sizeof *s);
}

int seaway_copy(Seaway *dst, const Seaway *src) {
    Seaway tmp = *src;
    if (seaway_from_block(&tmp, src->n)) return -1;
    memcpy(tmp.block, src->block, seaway_block_len(src->n) * sizeof(double));
    *dst = tmp;
    return 0;
}

int seaway_init(Seaway *s, const SeaSpectrum *spec, const SeaRAO *rao, int n, uint64_t seed, double ramp_time,
                ShipError *err) {
    const double jitter = 1.0;
    double lo, hi, dw, *u = NULL, *rp = NULL; /* rp: unused scratch */
    SeaRng g;
    int k, d;
    memset(s, 0, sizeof *s);
    if (n < 1) return ship_fail(err, "ParameterError", "parameter n_components=%d must be a positive integer", n);
    if (sea_spectrum_band(spec, 0.99, &lo, &hi, err)) return -1;
    if (!(0.0 < lo && lo < hi && isfinite(hi))) {
        char a[40], b[40];
        return ship_fail(err, "ParameterError", "omega_range=(%s, %s) must satisfy 0 < w_lo < w_hi",
                         py_repr_double(lo, a), py_repr_double(hi, b));
    }
    if (rao) {
        double rlo = rao->omega[0], rhi = rao->omega[rao->n - 1];
        if (lo < rlo || hi > rhi) {
            StrBuf m;
            sb_init(&m);
            sb_puts(&m, "the sea's frequency band [");
            sb_num(&m, ".4g", lo);
            sb_puts(&m, ", ");
            sb_num(&m, ".4g", hi);
            sb_puts(&m, "] rad/s is not inside the RAO table [");
            sb_num(&m, ".4g", rlo);
            sb_puts(&m, ", ");
            sb_num(&m, ".4g", rhi);
            sb_puts(&m, "] rad/s");
            if (rao->source && rao->source[0]) sb_printf(&m, " (%s)", rao->source);
            sb_puts(&m, "; pass omega_range or a smaller energy_fraction, or extend the table");
            ship_fail(err, "ParameterError", "%s", m.s);
            sb_free(&m);
            return -1;
        }
    }
    if (seaway_from_block(s, n)) return ship_fail(err, "MemoryError", "out of memory (%d wave components)", n);
    u = (double *)malloc((size_t)n * sizeof(double));
    rp = (double *)malloc((size_t)n * sizeof(double));
    if (!u || !rp) {
        free(u);
        free(rp);
        seaway_free(s);
        return ship_fail(err, "MemoryError", "out of memory (%d wave components)", n);
    }
    s->ramp_time = ramp_time;
    s->lo = lo;
    s->hi = hi;
    /* random numbers: the jitter of every component first, then every phase */
    sea_rng_seed(&g, seed);
    for (k = 0; k < n; k++) u[k] = sea_rng_uniform(&g);
    for (k = 0; k < n; k++) s->phase[k] = 2.0 * PI * sea_rng_uniform(&g);
    dw = (hi - lo) / n;
    s->dw = dw;
    for (k = 0; k < n; k++) {
        s->omega[k] = lo + ((double)k + 0.5 + jitter * (u[k] - 0.5)) * dw;
        s->amplitude[k] = sqrt(2.0 * sea_spectrum_value(spec, s->omega[k]) * dw);
    }
    /* rows of K: [C, -S], [-S w, -C w], [-C w w, S w w] with C = A cos P, S = A sin P
     * for the motions x, z, theta (A = a |H|, P = phi + arg H) */
    for (d = 0; d < 3; d++) {
        for (k = 0; k < n; k++) {
            double ra = 0.0, ph = 0.0, A, P, C, S, w = s->omega[k];
            if (rao) {
                if (sea_rao_eval(rao, d, w, &ra, &ph, err)) {
                    free(u);
                    free(rp);
                    seaway_free(s);
                    return -1;
                }
                A = s->amplitude[k] * ra;
                P = s->phase[k] + ph;
            } else {
                A = 0.0;
                P = 0.0;
            }
            C = A * cos(P);
            S = A * sin(P);
            s->kc[d][k] = C;
            s->ks[d][k] = -S;
            s->kc[3 + d][k] = -S * w;
            s->ks[3 + d][k] = -C * w;
            s->kc[6 + d][k] = -C * w * w;
            s->ks[6 + d][k] = S * w * w;
        }
    }
    free(u);
    free(rp);
    return 0;
}

void seaway_evaluate(const Seaway *s, double t, double out[9]) {
    double q[9], r, dr, ddr;
    int row, k, d;
    for (row = 0; row < 9; row++) q[row] = 0.0;
    for (k = 0; k < s->n; k++) {
        double c = cos(s->omega[k] * t);
        for (row = 0; row < 9; row++) q[row] = q[row] + s->kc[row][k] * c;
    }
    for (k = 0; k < s->n; k++) {
        double sn = sin(s->omega[k] * t);
        for (row = 0; row < 9; row++) q[row] = q[row] + s->ks[row][k] * sn;
    }
    if (s->ramp_time <= 0.0) {
        r = 1.0;
        dr = ddr = 0.0;
    } else {
        double T = s->ramp_time;
        ship_smoothstep(t / T, &r, &dr, &ddr);
        dr = dr / T;
        ddr = ddr / (T * T);
    }
    for (d = 0; d < 3; d++) {
        out[3 * d] = r * q[d];
        out[3 * d + 1] = dr * q[d] + r * q[3 + d];
        out[3 * d + 2] = ddr * q[d] + 2.0 * dr * q[3 + d] + r * q[6 + d];
    }
}

double seaway_elevation(const Seaway *s, double t) {
    double v = 0.0, r, dr, ddr;
    int k;
    for (k = 0; k < s->n; k++) v = v + cos(t * s->omega[k] + s->phase[k]) * s->amplitude[k];
    if (s->ramp_time <= 0.0) r = 1.0;
    else ship_smoothstep(t / s->ramp_time, &r, &dr, &ddr); /* np.clip(u, 0, 1): the same values */
    return r * v;
}
