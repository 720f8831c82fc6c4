/* ship_core.c -- see ship_core.h (port of dualcrane.ship, dualcrane.motion, dualcrane.scaling) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "ship_core.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <direct.h>
#define getcwd _getcwd
#else
#include <unistd.h>
#endif

static const double PI = 3.141592653589793;
static const char *const DOFS[3] = {"surge", "heave", "pitch"};

void ship_smoothstep(double u, double *r, double *dr, double *ddr) {
    double u2;
    if (u <= 0.0) {
        *r = *dr = *ddr = 0.0;
        return;
    }
    if (u >= 1.0) {
        *r = 1.0;
        *dr = *ddr = 0.0;
        return;
    }
    u2 = u * u;
    *r = u2 * u * (10.0 - 15.0 * u + 6.0 * u2);
    *dr = 30.0 * u2 * (1.0 - 2.0 * u + u2);
    *ddr = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2);
}

/* dualcrane.core.motion.sinusoids.smoothstep_cubic: r = 3u^2 - 2u^3 (C1), the same operations */
void ship_smoothstep_cubic(double u, double *r, double *dr, double *ddr) {
    if (u <= 0.0) {
        *r = *dr = *ddr = 0.0;
        return;
    }
    if (u >= 1.0) {
        *r = 1.0;
        *dr = *ddr = 0.0;
        return;
    }
    *r = u * u * (3.0 - 2.0 * u);
    *dr = 6.0 * u * (1.0 - u);
    *ddr = 6.0 - 12.0 * u;
}

void ship_default_params(ShipParams *p) {
    int d, k;
    memset(p, 0, sizeof *p);
    for (d = 0; d < 3; d++)
        for (k = 0; k < SHIP_N_SLOTS; k++) {
            p->amplitude[d][k] = 0.0;
            p->period[d][k] = 10.0;
            p->phase[d][k] = 0.0;
        }
    p->ramp_time = 5.0;
    p->ramp_shape = "quintic";
    p->froude_scale = 1.0;
    p->motion_source = "sinusoids";
    p->spectrum = "jonswap";
    p->hs = 2.0;
    p->tp = 10.0;
    p->gamma = 3.3;
    p->seed = 0;
    p->n_components = 200;
    p->rao_file = "";
    p->record_file = "";
    p->record_interpolation = "quintic";
}

/* ---- parameter checks (motion._choice, motion._number) ------------------------------ */

static int choice(const char *name, const char *value, const char *const *allowed, int n, int *out,
                  ShipError *err) {
    const char *v = value ? value : "", *b = v, *e = v + strlen(v);
    char low[64];
    size_t len;
    int i;
    py_strip(&b, &e);
    len = (size_t)(e - b);
    if (len < sizeof low) {
        for (i = 0; i < (int)len; i++) low[i] = (char)tolower((unsigned char)b[i]);
        low[len] = '\0';
        if (strcmp(low, "pm") == 0) strcpy(low, "pierson-moskowitz");
        for (i = 0; i < n; i++)
            if (strcmp(low, allowed[i]) == 0) {
                *out = i;
                return 0;
            }
    }
    {
        StrBuf m;
        sb_init(&m);
        sb_printf(&m, "parameter '%s' = ", name);
        sb_repr_str(&m, v);
        sb_puts(&m, " is invalid: must be one of ");
        for (i = 0; i < n; i++) sb_printf(&m, "%s%s", i ? ", " : "", allowed[i]);
        ship_fail(err, "ParameterError", "%s", m.s);
        sb_free(&m);
    }
    return -1;
}

static int real_param(const char *name, double v, int ok, const char *requirement, ShipError *err) {
    char r[40];
    if (isfinite(v) && ok) return 0;
    return ship_fail(err, "ParameterError", "parameter '%s' = %s is invalid: must be %s", name, py_repr_double(v, r),
                     requirement);
}

static int int_param(const char *name, int v, int ok, const char *requirement, ShipError *err) {
    if (ok) return 0;
    return ship_fail(err, "ParameterError", "parameter '%s' = %d is invalid: must be %s", name, v, requirement);
}

/* ---- file names ----------------------------------------------------------------------- */

static int hexval(int c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int is_abs(const char *p) {
#ifdef _WIN32
    if (p[0] == '\\' || p[0] == '/') return 1;
    if (p[0] && p[1] == ':' && (p[2] == '\\' || p[2] == '/')) return 1;
    return 0;
#else
    return p[0] == '/';
#endif
}

char *ship_resolve_path(const char *value, const char *base_dir) {
    const char *v = value ? value : "";
    char *text, *out;
    size_t n = strlen(v);
    text = (char *)malloc(n + 1);
    if (!text) return NULL;
    if (strncmp(v, "file:", 5) == 0) {
        /* unquote(urlparse(text).path): drop '\t\r\n', the //netloc, ?query and #fragment,
         * decode %XX */
        const char *p = v + 5, *end;
        size_t k = 0;
        char *clean = (char *)malloc(n + 1), *c;
        if (!clean) {
            free(text);
            return NULL;
        }
        for (c = clean; *p; p++)
            if (*p != '\t' && *p != '\r' && *p != '\n') *c++ = *p;
        *c = '\0';
        p = clean;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            while (*p && *p != '/' && *p != '?' && *p != '#') p++;
        }
        end = p;
        while (*end && *end != '?' && *end != '#') end++;
        while (p < end) {
            if (*p == '%' && end - p >= 3 && hexval((unsigned char)p[1]) >= 0 && hexval((unsigned char)p[2]) >= 0) {
                text[k++] = (char)(hexval((unsigned char)p[1]) * 16 + hexval((unsigned char)p[2]));
                p += 3;
            } else text[k++] = *p++;
        }
        text[k] = '\0';
        free(clean);
#ifdef _WIN32
        if (text[0] == '/' && isalpha((unsigned char)text[1]) && text[2] == ':') memmove(text, text + 1, strlen(text));
#endif
    } else {
        strcpy(text, v);
    }
    if (is_abs(text)) return text;
    {
        char cwd[4096];
        const char *base = base_dir;
        size_t nb;
        if (!base) {
            if (!getcwd(cwd, sizeof cwd)) cwd[0] = '\0';
            base = cwd;
        }
        nb = strlen(base);
        out = (char *)malloc(nb + strlen(text) + 2);
        if (!out) {
            free(text);
            return NULL;
        }
        strcpy(out, base);
#ifdef _WIN32
        if (nb && base[nb - 1] != '\\' && base[nb - 1] != '/') strcat(out, "\\");
#else
        if (nb && base[nb - 1] != '/') strcat(out, "/");
#endif
        strcat(out, text);
        free(text);
        return out;
    }
}

/* ---- building the motion ------------------------------------------------------------ */

void ship_motion_free(ShipMotion *m) {
    if (!m) return;
    if (m->sea) {
        seaway_free(m->sea);
        free(m->sea);
    }
    if (m->rec) {
        recorded_free(m->rec);
        free(m->rec);
    }
    memset(m, 0, sizeof *m);
}

int ship_motion_copy(ShipMotion *dst, const ShipMotion *src) {
    ShipMotion t = *src;
    t.sea = NULL;
    t.rec = NULL;
    if (src->sea) {
        t.sea = (Seaway *)calloc(1, sizeof(Seaway));
        if (!t.sea || seaway_copy(t.sea, src->sea)) {
            free(t.sea);
            return -1;
        }
    }
    if (src->rec) {
        t.rec = (RecordedMotion *)calloc(1, sizeof(RecordedMotion));
        if (!t.rec || recorded_copy(t.rec, src->rec)) {
            free(t.rec);
            if (t.sea) {
                seaway_free(t.sea);
                free(t.sea);
            }
            return -1;
        }
    }
    *dst = t;
    return 0;
}

int ship_motion_build(const ShipParams *p, const char *base_dir, ShipMotion *m, ShipError *err) {
    static const char *const sources[3] = {"sinusoids", "seaway", "recorded"};
    static const char *const spectra[2] = {"jonswap", "pierson-moskowitz"};
    static const char *const interps[2] = {"quintic", "cubic"};
    static const char *const shapes[2] = {"quintic", "cubic"}; /* sinusoids.RAMP_SHAPES */
    int source, shape, d, k;
    double ramp, lam;
    memset(m, 0, sizeof *m);
    if (choice("motion_source", p->motion_source, sources, 3, &source, err)) return -1;
    ramp = p->ramp_time;
    if (real_param("ramp_time", ramp, ramp >= 0.0, "finite and >= 0", err)) return -1;
    if (choice("ramp_shape", p->ramp_shape, shapes, 2, &shape, err)) return -1;
    lam = p->froude_scale;
    if (real_param("froude_scale", lam, lam > 0.0, "finite and > 0 (1 = full scale, 1/32 = the lab model)", err))
        return -1;
    if (shape != SHIP_RAMP_QUINTIC && source != SHIP_SRC_SINUSOIDS) /* the seaway and recorded cores: quintic only */
        return ship_fail(err, "ParameterError",
                         "parameter 'ramp_shape' = '%s' is invalid with motion_source '%s': the cubic ramp is "
                         "available for motion_source 'sinusoids' only",
                         shapes[shape], sources[source]);
    m->source = source;
    m->ramp_shape = shape;
    m->ramp_time = ramp;
    m->lam = lam;
    m->sq = sqrt(lam);
    if (source == SHIP_SRC_SINUSOIDS) {
        for (d = 0; d < 3; d++)
            for (k = 0; k < SHIP_N_SLOTS; k++) {
                char key[48], name[48], req[96];
                double a = p->amplitude[d][k];
                snprintf(key, sizeof key, "%s_amplitude_%d", DOFS[d], k + 1);
                if (real_param(key, a, 1, "finite", err)) return -1;
                if (a != 0.0) {
                    double per = p->period[d][k], ph = p->phase[d][k];
                    snprintf(name, sizeof name, "%s_period_%d", DOFS[d], k + 1);
                    snprintf(req, sizeof req, "finite and > 0 (since %s is not 0)", key);
                    if (real_param(name, per, per > 0.0, req, err)) return -1;
                    snprintf(name, sizeof name, "%s_phase_%d", DOFS[d], k + 1);
                    if (real_param(name, ph, 1, "finite", err)) return -1;
                    m->comp[m->ncomp].dof = d;
                    m->comp[m->ncomp].amplitude = a;
                    m->comp[m->ncomp].period = per;
                    m->comp[m->ncomp].phase = ph;
                    m->ncomp++;
                }
            }
        return 0;
    }
    if (source == SHIP_SRC_SEAWAY) {
        int kind, rc;
        SeaSpectrum spec;
        SeaRAO rao;
        if (choice("spectrum", p->spectrum, spectra, 2, &kind, err)) return -1;
        if (real_param("Hs", p->hs, p->hs > 0.0, "finite and > 0", err)) return -1;
        if (real_param("Tp", p->tp, p->tp > 0.0, "finite and > 0", err)) return -1;
        if (kind == 0 && real_param("gamma", p->gamma, p->gamma >= 1.0, "finite and >= 1", err)) return -1;
        if (sea_spectrum_init(&spec, kind == 0 ? SEAWAY_JONSWAP : SEAWAY_PM, p->hs, p->tp, p->gamma, err)) return -1;
        if (int_param("seed", p->seed, p->seed >= 0, "an integer >= 0", err)) return -1;
        if (int_param("n_components", p->n_components, p->n_components >= 1 && p->n_components <= 100000,
                      "an integer in 1..100000", err))
            return -1;
        if (p->rao_file && p->rao_file[0]) {
            char *path = ship_resolve_path(p->rao_file, base_dir);
            if (!path) return ship_fail(err, "MemoryError", "out of memory");
            rc = sea_rao_read(&rao, path, err);
            free(path);
        } else {
            rc = sea_rao_parse(&rao, SEA_EXAMPLE_RAO_NAME, SEA_EXAMPLE_RAO_CSV, SEA_EXAMPLE_RAO_CSV_LEN, err);
        }
        if (rc) return -1;
        m->sea = (Seaway *)calloc(1, sizeof(Seaway));
        if (!m->sea) {
            sea_rao_free(&rao);
            return ship_fail(err, "MemoryError", "out of memory");
        }
        rc = seaway_init(m->sea, &spec, &rao, p->n_components, (uint64_t)p->seed, ramp, err);
        sea_rao_free(&rao);
        if (rc) {
            free(m->sea);
            m->sea = NULL;
            return -1;
        }
        return 0;
    }
    {
        int kind, rc;
        char *path;
        if (!p->record_file || !p->record_file[0])
            return ship_fail(err, "ParameterError",
                             "parameter 'record_file' is empty: motion_source 'recorded' needs a CSV file (time [s] "
                             "and any of surge [m], heave [m], pitch [rad])");
        if (choice("record_interpolation", p->record_interpolation, interps, 2, &kind, err)) return -1;
        path = ship_resolve_path(p->record_file, base_dir);
        if (!path) return ship_fail(err, "MemoryError", "out of memory");
        m->rec = (RecordedMotion *)calloc(1, sizeof(RecordedMotion));
        if (!m->rec) {
            free(path);
            return ship_fail(err, "MemoryError", "out of memory");
        }
        rc = recorded_read(m->rec, path, kind == 0 ? REC_QUINTIC : REC_CUBIC, ramp, err);
        free(path);
        if (rc) {
            free(m->rec);
            m->rec = NULL;
            return -1;
        }
        return 0;
    }
}

/* ---- evaluation ----------------------------------------------------------------------- */

static void sinusoids(const ShipMotion *m, double t, double out[9]) {
    double r, dr, ddr;
    int i, k;
    if (m->ramp_time > 0.0) {
        if (m->ramp_shape == SHIP_RAMP_CUBIC) ship_smoothstep_cubic(t / m->ramp_time, &r, &dr, &ddr);
        else ship_smoothstep(t / m->ramp_time, &r, &dr, &ddr);
        dr = dr / m->ramp_time;
        ddr = ddr / pow(m->ramp_time, 2.0);
    } else {
        r = 1.0;
        dr = ddr = 0.0;
    }
    for (k = 0; k < 9; k++) out[k] = 0.0;
    for (i = 0; i < m->ncomp; i++) {
        const ShipSinusoid *c = &m->comp[i];
        double w = 2.0 * PI / c->period;
        double s = c->amplitude * sin(w * t + c->phase);
        double sd = c->amplitude * w * cos(w * t + c->phase);
        double sdd = -w * w * s;
        k = 3 * c->dof;
        out[k] += r * s;
        out[k + 1] += dr * s + r * sd;
        out[k + 2] += ddr * s + 2.0 * dr * sd + r * sdd;
    }
}

static int unscaled(const ShipMotion *m, double t, double model_time, double out[9], ShipError *err) {
    if (m->source == SHIP_SRC_SINUSOIDS) sinusoids(m, t, out);
    else if (m->source == SHIP_SRC_SEAWAY) seaway_evaluate(m->sea, t, out);
    else return recorded_evaluate(m->rec, t, model_time, out, err);
    return 0;
}

int ship_motion_evaluate(const ShipMotion *m, double t, double st[9], ShipError *err) {
    double s[9], L = m->lam, v = m->sq;
    if (m->lam == 1.0) return unscaled(m, t, NAN, st, err);
    if (unscaled(m, t / m->sq, t, s, err)) return -1;
    st[0] = L * s[0];
    st[1] = v * s[1];
    st[2] = s[2];
    st[3] = L * s[3];
    st[4] = v * s[4];
    st[5] = s[5];
    st[6] = s[6];
    st[7] = s[7] / v;
    st[8] = s[8] / L;
    return 0;
}

double ship_motion_elevation(const ShipMotion *m, double t) {
    if (!m->sea) return 0.0;
    return m->lam * seaway_elevation(m->sea, t / m->sq);
}

/* ---- serialization ------------------------------------------------------------------- */

#define W(ptr, n)                                   \
    do {                                            \
        if (w(ctx, (ptr), (n))) return -1;          \
    } while (0)
#define R(ptr, n)                                   \
    do {                                            \
        if (r(ctx, (ptr), (n))) goto bad;           \
    } while (0)

int ship_motion_serialize(const ShipMotion *m, ShipWriteFn w, void *ctx) {
    int has_sea = m->sea != NULL, has_rec = m->rec != NULL;
    W(m, sizeof *m);
    W(&has_sea, sizeof has_sea);
    W(&has_rec, sizeof has_rec);
    if (has_sea) {
        const Seaway *s = m->sea;
        W(s, sizeof *s);
        W(s->block, seaway_block_len(s->n) * sizeof(double));
    }
    if (has_rec) {
        const RecordedMotion *q = m->rec;
        unsigned long ns = (unsigned long)strlen(q->source ? q->source : "");
        W(q, sizeof *q);
        W(&ns, sizeof ns);
        W(q->source ? q->source : "", ns);
        W(q->breaks, (size_t)(q->nint + 1) * sizeof(double));
        W(q->c, (size_t)q->order * q->nint * 3 * sizeof(double));
    }
    return 0;
}

int ship_motion_deserialize(ShipMotion *m, ShipReadFn r, void *ctx) {
    int has_sea = 0, has_rec = 0;
    memset(m, 0, sizeof *m);
    R(m, sizeof *m);
    m->sea = NULL;
    m->rec = NULL;
    R(&has_sea, sizeof has_sea);
    R(&has_rec, sizeof has_rec);
    if (has_sea) {
        Seaway hdr;
        R(&hdr, sizeof hdr);
        if (hdr.n < 1 || hdr.n > 100000) goto bad;
        m->sea = (Seaway *)calloc(1, sizeof(Seaway));
        if (!m->sea) goto bad;
        *m->sea = hdr;
        if (seaway_from_block(m->sea, hdr.n)) {
            free(m->sea);
            m->sea = NULL;
            goto bad;
        }
        R(m->sea->block, seaway_block_len(hdr.n) * sizeof(double));
    }
    if (has_rec) {
        RecordedMotion hdr, *q;
        unsigned long ns;
        R(&hdr, sizeof hdr);
        R(&ns, sizeof ns);
        if (hdr.nint < 1 || (hdr.order != 4 && hdr.order != 6) || ns > 1000000UL) goto bad;
        q = m->rec = (RecordedMotion *)calloc(1, sizeof(RecordedMotion));
        if (!q) goto bad;
        *q = hdr;
        q->source = (char *)malloc(ns + 1);
        q->breaks = (double *)malloc((size_t)(hdr.nint + 1) * sizeof(double));
        q->c = (double *)malloc((size_t)hdr.order * hdr.nint * 3 * sizeof(double));
        if (!q->source || !q->breaks || !q->c) goto bad;
        R(q->source, ns);
        q->source[ns] = '\0';
        R(q->breaks, (size_t)(hdr.nint + 1) * sizeof(double));
        R(q->c, (size_t)hdr.order * hdr.nint * 3 * sizeof(double));
    }
    return 0;
bad:
    if (m->rec) {
        free(m->rec->source);
        free(m->rec->breaks);
        free(m->rec->c);
        free(m->rec);
        m->rec = NULL;
    }
    ship_motion_free(m);
    return -1;
}
