/*
 * recorded.h -- playback of a recorded ship motion (dualcrane.recorded) in C.
 *
 * File format and errors: those of RecordedMotion.from_csv (header 'name [unit]' columns
 * time [s], surge [m|mm], heave [m|mm], pitch [rad|deg]; sway/roll/yaw ignored; the SI
 * result columns time, ship.x, ship.z, ship.theta of a dualcrane result CSV; other
 * dotted columns and 'elevation' ignored).
 *
 * Interpolation, per DOF through the samples (s_i = t_i - t_0, y_i):
 *
 *  cubic   -- scipy.interpolate.CubicSpline(s, Y) (not-a-knot), reproduced operation for
 *             operation: the slope system of CubicSpline solved as LAPACK dgtsv does it
 *             (tridiagonal elimination with row interchanges), then CubicHermiteSpline's
 *             power-basis coefficients.
 *  quintic -- the not-a-knot quintic interpolating spline of make_interp_spline(s, y, k=5)
 *             (knots s_0 x6, s_3 .. s_{n-4}, s_{n-1} x6), computed by the algorithm
 *             RECORDED_QUINTIC documented in recorded.c (B-spline collocation, banded
 *             Gaussian elimination without pivoting, de Boor conversion to the power
 *             basis); its Python twin is dualcrane.core.motion.splines.quintic_pieces.
 *
 * Evaluation as RecordedMotion.raw/evaluate: the piece i with breaks[i] <= t (bisect),
 * dx = t - breaks[i], sum_j dx^(k-1-j) c[j] with the derivative polynomials' coefficients
 * c'[j] = c[j] * (5 - j)... (PPoly.derivative), the first sample subtracted, the ramp.
 */
#ifndef SHIP_RECORDED_H
#define SHIP_RECORDED_H

#include "ship_util.h"

#ifdef __cplusplus
extern "C" {
#endif

#define REC_QUINTIC 0
#define REC_CUBIC 1

typedef struct {
    int kind;       /* REC_QUINTIC / REC_CUBIC */
    int order;      /* 6 / 4 */
    int nint;       /* number of polynomial pieces */
    double *breaks; /* nint + 1 */
    double *c;      /* order x nint x 3: c[(j * nint + i) * 3 + dof], highest power first */
    double q0[3];   /* the first sample (subtracted: relative) */
    double end;     /* t[-1] - t[0] */
    double tol;     /* 1e-9 max(1, end) */
    double ramp_time;
    char *source;   /* the file (messages) */
} RecordedMotion;

/* RecordedMotion.from_csv(path, kind=..., ramp_time=...): 0, or -1 with err */
int recorded_read(RecordedMotion *r, const char *path, int kind, double ramp_time, ShipError *err);
/* RecordedMotion(time, surge, heave, pitch, kind=..., ramp_time=..., source=...); the
 * columns may be NULL (zero) */
int recorded_init(RecordedMotion *r, const double *time, const double *surge, const double *heave,
                  const double *pitch, int n, int kind, double ramp_time, const char *source, ShipError *err);
void recorded_free(RecordedMotion *r);
int recorded_copy(RecordedMotion *dst, const RecordedMotion *src);
/* evaluate(t): 0, or -1 with a RecordEndError (model_time: NaN = none, else the
 * simulation time of a Froude-scaled record) */
int recorded_evaluate(const RecordedMotion *r, double t, double model_time, double out[9], ShipError *err);

/* the spline coefficients alone (for tests): breaks (nint+1) and c (order x nint x 3)
 * of RecordedMotion._breaks / _c[0] for samples s (s[0] = 0), Y (n x 3 row-major) */
int recorded_spline(int kind, const double *s, const double *Y, int n, int *nint, double **breaks, double **c);

#ifdef __cplusplus
}
#endif

#endif
