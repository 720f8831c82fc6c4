/* hexapod.c -- see hexapod.h (port of dualcrane.hexapod for the planar pose the FMU uses) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "hexapod.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

static const double PI = 3.141592653589793;
static const char *const POSE_DOFS[6] = {"surge", "sway", "heave", "roll", "pitch", "yaw"};
static const char *const LIMIT_NAMES[9] = {"surge", "sway", "heave", "roll", "pitch", "yaw",
                                           "stroke", "speed", "acceleration"};

static double deg2rad(double d) { return d * (PI / 180.0); } /* np.radians / math.radians */
static double rad2deg(double r) { return r * (180.0 / PI); } /* math.degrees */

void hex_default_geometry(HexGeometry *g) {
    static const double ba[6] = {-10.0, 10.0, 110.0, 130.0, 230.0, 250.0};
    static const double pa[6] = {-50.0, 50.0, 70.0, 170.0, 190.0, 290.0};
    int i;
    g->base_radius = 20.0 * HEX_INCH;
    g->platform_radius = 12.0 * HEX_INCH;
    g->neutral_height = 20.0 * HEX_INCH;
    g->reference_offset = 0.0;
    for (i = 0; i < 6; i++) {
        g->base_angles_deg[i] = ba[i];
        g->platform_angles_deg[i] = pa[i];
    }
}

void hex_default_limits(HexLimits *l) {
    l->surge = 1.5 * HEX_INCH;
    l->sway = 1.5 * HEX_INCH;
    l->heave = 3.0 * HEX_INCH;
    l->roll = deg2rad(10.0);
    l->pitch = deg2rad(10.0);
    l->yaw = deg2rad(10.0);
    l->stroke = 4.0 * HEX_INCH;
    l->speed = 30.0 * HEX_INCH;
    l->acceleration = 700.0 * HEX_INCH;
}

static double norm3(const double v[3]) { return sqrt((v[0] * v[0] + v[1] * v[1]) + v[2] * v[2]); }
static double dot3(const double a[3], const double b[3]) { return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]; }

void hex_init(MotionBase *base, const HexGeometry *g, const HexLimits *l) {
    int i, k;
    memset(base, 0, sizeof *base);
    base->geometry = *g;
    base->limits = *l;
    for (i = 0; i < 6; i++) {
        double a = deg2rad(g->base_angles_deg[i]), b = deg2rad(g->platform_angles_deg[i]);
        base->a[i][0] = g->base_radius * cos(a);
        base->a[i][1] = g->base_radius * sin(a);
        base->a[i][2] = 0.0;
        base->b[i][0] = g->platform_radius * cos(b);
        base->b[i][1] = g->platform_radius * sin(b);
        base->b[i][2] = g->reference_offset;
    }
    base->p0[0] = 0.0;
    base->p0[1] = 0.0;
    base->p0[2] = -(g->neutral_height + g->reference_offset);
    for (i = 0; i < 6; i++) {
        double v[3];
        for (k = 0; k < 3; k++) v[k] = (base->p0[k] + base->b[i][k]) - base->a[i][k];
        base->neutral[i] = norm3(v);
    }
}

static int number_param(ShipError *err, const char *name, double v, int positive) {
    if (!(isfinite(v) && (!positive || v > 0.0))) {
        char r[40];
        return ship_fail(err, "ParameterError", "parameter '%s' = %s is invalid: must be %s", name,
                         py_repr_double(v, r), positive ? "finite and > 0" : "finite");
    }
    return 0;
}

int hex_from_parameters(const HexParams *p, MotionBase *base, int *mode, ShipError *err) {
    HexGeometry g;
    HexLimits l;
    char name[64];
    int i;
    {
        /* str(...).strip().lower() */
        const char *s = p->limits_mode ? p->limits_mode : "error", *b = s, *e = s + strlen(s);
        char low[16];
        size_t n;
        py_strip(&b, &e);
        n = (size_t)(e - b);
        *mode = -1;
        if (n < sizeof low) {
            for (i = 0; i < (int)n; i++) low[i] = (char)tolower((unsigned char)b[i]);
            low[n] = '\0';
            if (strcmp(low, "error") == 0) *mode = HEX_MODE_ERROR;
            else if (strcmp(low, "flag") == 0) *mode = HEX_MODE_FLAG;
            else if (strcmp(low, "off") == 0) *mode = HEX_MODE_OFF;
        }
        if (*mode < 0) {
            StrBuf m;
            sb_init(&m);
            sb_puts(&m, "parameter 'hexapod_limits' = ");
            sb_repr_str(&m, s);
            sb_puts(&m, " is invalid: must be one of error, flag, off");
            ship_fail(err, "ParameterError", "%s", m.s);
            sb_free(&m);
            return -1;
        }
    }
    if (number_param(err, "hexapod_base_radius", p->base_radius, 1)) return -1;
    if (number_param(err, "hexapod_platform_radius", p->platform_radius, 1)) return -1;
    for (i = 0; i < 6; i++) {
        snprintf(name, sizeof name, "hexapod_base_angle_%d", i + 1);
        if (number_param(err, name, p->base_angle[i], 0)) return -1;
        g.base_angles_deg[i] = rad2deg(p->base_angle[i]);
    }
    for (i = 0; i < 6; i++) {
        snprintf(name, sizeof name, "hexapod_platform_angle_%d", i + 1);
        if (number_param(err, name, p->platform_angle[i], 0)) return -1;
        g.platform_angles_deg[i] = rad2deg(p->platform_angle[i]);
    }
    if (number_param(err, "hexapod_neutral_height", p->neutral_height, 1)) return -1;
    if (number_param(err, "hexapod_reference_offset", p->reference_offset, 0)) return -1;
    g.base_radius = p->base_radius;
    g.platform_radius = p->platform_radius;
    g.neutral_height = p->neutral_height;
    g.reference_offset = p->reference_offset;
    for (i = 0; i < 9; i++) {
        snprintf(name, sizeof name, "hexapod_limit_%s", LIMIT_NAMES[i]);
        if (number_param(err, name, p->limit[i], 1)) return -1;
    }
    l.surge = p->limit[0];
    l.sway = p->limit[1];
    l.heave = p->limit[2];
    l.roll = p->limit[3];
    l.pitch = p->limit[4];
    l.yaw = p->limit[5];
    l.stroke = p->limit[6];
    l.speed = p->limit[7];
    l.acceleration = p->limit[8];
    hex_init(base, &g, &l);
    return 0;
}

int hex_at(const MotionBase *base, const double st[9], double t, int check, HexLegs *legs, HexViolation *viol) {
    /* pose q = (x, 0, z, 0, theta, 0) and its derivatives; R = Ry(theta) (roll = yaw = 0) */
    double th = st[6], w = st[7], al = st[8];
    double c = cos(th), s = sin(th);
    double q[3], qd[3], qdd[3];
    /* R, R' = D w, R'' = DD w w + D al for the rotation about y */
    double R[3][3], Rd[3][3], Rdd[3][3];
    int i, k, nv = 0;
    q[0] = st[0];
    q[1] = 0.0;
    q[2] = st[3];
    qd[0] = st[1];
    qd[1] = 0.0;
    qd[2] = st[4];
    qdd[0] = st[2];
    qdd[1] = 0.0;
    qdd[2] = st[5];
    R[0][0] = c, R[0][1] = 0.0, R[0][2] = s;
    R[1][0] = 0.0, R[1][1] = 1.0, R[1][2] = 0.0;
    R[2][0] = -s, R[2][1] = 0.0, R[2][2] = c;
    Rd[0][0] = -s * w, Rd[0][1] = 0.0, Rd[0][2] = c * w;
    Rd[1][0] = 0.0, Rd[1][1] = 0.0, Rd[1][2] = 0.0;
    Rd[2][0] = -c * w, Rd[2][1] = 0.0, Rd[2][2] = -s * w;
    Rdd[0][0] = -c * w * w + -s * al, Rdd[0][1] = 0.0, Rdd[0][2] = -s * w * w + c * al;
    Rdd[1][0] = 0.0, Rdd[1][1] = 0.0, Rdd[1][2] = 0.0;
    Rdd[2][0] = s * w * w + -c * al, Rdd[2][1] = 0.0, Rdd[2][2] = -c * w * w + -s * al;
    for (i = 0; i < 6; i++) {
        const double *b = base->b[i];
        double l[3], v[3], a[3], L, Ld, Ldd;
        for (k = 0; k < 3; k++) {
            double Rb = (R[k][0] * b[0] + R[k][1] * b[1]) + R[k][2] * b[2];
            double Rdb = (Rd[k][0] * b[0] + Rd[k][1] * b[1]) + Rd[k][2] * b[2];
            double Rddb = (Rdd[k][0] * b[0] + Rdd[k][1] * b[1]) + Rdd[k][2] * b[2];
            l[k] = ((base->p0[k] + q[k]) + Rb) - base->a[i][k];
            v[k] = qd[k] + Rdb;
            a[k] = qdd[k] + Rddb;
        }
        L = norm3(l);
        Ld = dot3(l, v) / L;
        Ldd = (dot3(v, v) + dot3(l, a) - Ld * Ld) / L;
        legs->length[i] = L;
        legs->stroke[i] = L - base->neutral[i];
        legs->rate[i] = Ld;
        legs->acceleration[i] = Ldd;
    }
    if (!check) return 0;
    {
        const HexLimits *lim = &base->limits;
        double pose[6], plim[6];
        int qn;
        pose[0] = q[0], pose[1] = 0.0, pose[2] = q[2], pose[3] = 0.0, pose[4] = th, pose[5] = 0.0;
        plim[0] = lim->surge, plim[1] = lim->sway, plim[2] = lim->heave;
        plim[3] = lim->roll, plim[4] = lim->pitch, plim[5] = lim->yaw;
        for (qn = 0; qn < 3; qn++) {
            const double *vals = qn == 0 ? legs->stroke : (qn == 1 ? legs->rate : legs->acceleration);
            double l = qn == 0 ? lim->stroke : (qn == 1 ? lim->speed : lim->acceleration);
            for (i = 0; i < 6; i++)
                if (fabs(vals[i]) > l) {
                    viol[nv].quantity = qn;
                    viol[nv].channel = i + 1;
                    viol[nv].value = vals[i];
                    viol[nv].limit = l;
                    viol[nv].time = t;
                    nv++;
                }
        }
        for (i = 0; i < 6; i++)
            if (fabs(pose[i]) > plim[i]) {
                viol[nv].quantity = HEX_Q_RANGE;
                viol[nv].channel = i;
                viol[nv].value = pose[i];
                viol[nv].limit = plim[i];
                viol[nv].time = t;
                nv++;
            }
    }
    return nv;
}

int hex_violation_key(const HexViolation *v) {
    return v->quantity == HEX_Q_RANGE ? 18 + v->channel : 6 * v->quantity + (v->channel - 1);
}

void hex_violation_text(const HexViolation *v, StrBuf *out) {
    static const char *const qnames[3] = {"stroke", "speed", "acceleration"};
    static const char *const si[3] = {"m", "m/s", "m/s^2"};
    static const char *const imp[3] = {"in", "in/s", "in/s^2"};
    sb_puts(out, "motion base: ");
    if (v->quantity != HEX_Q_RANGE) {
        int q = v->quantity;
        sb_printf(out, "leg %d %s ", v->channel, qnames[q]);
        sb_num(out, ".6g", v->value);
        sb_printf(out, " %s (", si[q]);
        sb_num(out, ".4g", v->value / HEX_INCH);
        sb_printf(out, " %s) exceeds +-", imp[q]);
        sb_num(out, ".6g", v->limit);
        sb_printf(out, " %s (", si[q]);
        sb_num(out, ".4g", v->limit / HEX_INCH);
        sb_printf(out, " %s)", imp[q]);
    } else if (v->channel >= 3) { /* roll, pitch, yaw */
        sb_printf(out, "%s ", POSE_DOFS[v->channel]);
        sb_num(out, ".6g", v->value);
        sb_puts(out, " rad (");
        sb_num(out, ".4g", rad2deg(v->value));
        sb_puts(out, " deg) exceeds the specified range +-");
        sb_num(out, ".4g", rad2deg(v->limit));
        sb_puts(out, " deg");
    } else {
        sb_printf(out, "%s ", POSE_DOFS[v->channel]);
        sb_num(out, ".6g", v->value);
        sb_puts(out, " m (");
        sb_num(out, ".4g", v->value / HEX_INCH);
        sb_puts(out, " in) exceeds the specified range +-");
        sb_num(out, ".4g", v->limit / HEX_INCH);
        sb_puts(out, " in");
    }
    sb_puts(out, " at t=");
    sb_num(out, ".6f", v->time);
    sb_puts(out, " s");
}
