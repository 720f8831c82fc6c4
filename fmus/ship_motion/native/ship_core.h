/*
 * ship_core.h -- the native (C99, libc + libm) core of the ShipMotion FMU: the prescribed
 * ship motion of dualcrane.motion.motion_from_parameters (sinusoids with the quintic
 * ramp of dualcrane.ship, irregular seas of dualcrane.seaway, recorded motion of
 * dualcrane.recorded), Froude-scaled (dualcrane.scaling.ScaledMotion), and the motion base
 * of dualcrane.hexapod (hexapod.h).  Pure functions of their arguments: no globals, no
 * FMI; model.c binds it to the FMI glue.
 *
 * Every error is a ShipError with the Python exception's type name and its str() text.
 */
#ifndef SHIP_CORE_H
#define SHIP_CORE_H

#include <stddef.h>

#include "hexapod.h"
#include "recorded.h"
#include "seaway.h"
#include "ship_util.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SHIP_N_SLOTS 3
#define SHIP_SRC_SINUSOIDS 0
#define SHIP_SRC_SEAWAY 1
#define SHIP_SRC_RECORDED 2

/* ShipState: x, x', x'', z, z', z'', theta, theta', theta'' (SI, z down) */
enum { SHIP_X, SHIP_X_DOT, SHIP_X_DDOT, SHIP_Z, SHIP_Z_DOT, SHIP_Z_DDOT, SHIP_TH, SHIP_TH_DOT, SHIP_TH_DDOT };

/* r(u) = 10u^3 - 15u^4 + 6u^5 and its derivatives (0 / 1 outside [0, 1]) */
void ship_smoothstep(double u, double *r, double *dr, double *ddr);
/* r(u) = 3u^2 - 2u^3 (C1) and its derivatives (0 / 1 outside [0, 1]) */
void ship_smoothstep_cubic(double u, double *r, double *dr, double *ddr);
#define SHIP_RAMP_QUINTIC 0
#define SHIP_RAMP_CUBIC 1

typedef struct {
    int dof; /* 0 surge, 1 heave, 2 pitch */
    double amplitude, period, phase;
} ShipSinusoid;

/* the FMU parameters motion_from_parameters reads (strings: NUL-terminated UTF-8) */
typedef struct {
    double amplitude[3][SHIP_N_SLOTS], period[3][SHIP_N_SLOTS], phase[3][SHIP_N_SLOTS]; /* [dof][k-1] */
    double ramp_time, froude_scale;
    const char *ramp_shape; /* "quintic" | "cubic" */
    const char *motion_source, *spectrum;
    double hs, tp, gamma;
    int seed, n_components;
    const char *rao_file, *record_file, *record_interpolation;
} ShipParams;

/* the FMU's defaults (motion.DEFAULTS; sinusoid slots unused, periods 10 s) */
void ship_default_params(ShipParams *p);

/* PrescribedMotion */
typedef struct {
    int source;                          /* SHIP_SRC_* */
    double ramp_time, lam, sq;           /* ramp (full scale), Froude scale, sqrt(lam) */
    int ramp_shape;                      /* SHIP_RAMP_*: sinusoids only (the others are quintic) */
    int ncomp;
    ShipSinusoid comp[3 * SHIP_N_SLOTS]; /* sinusoids: the used slots */
    Seaway *sea;                         /* seaway (heap) */
    RecordedMotion *rec;                 /* recorded (heap) */
} ShipMotion;

/* motion_from_parameters(values): relative file names are joined to base_dir (NULL: the
 * current working directory).  0, or -1 with err. */
int ship_motion_build(const ShipParams *p, const char *base_dir, ShipMotion *m, ShipError *err);
void ship_motion_free(ShipMotion *m);
int ship_motion_copy(ShipMotion *dst, const ShipMotion *src);
/* PrescribedMotion.evaluate(t): 0, or -1 with a RecordEndError */
int ship_motion_evaluate(const ShipMotion *m, double t, double state[9], ShipError *err);
/* PrescribedMotion.elevation(t) (0 unless seaway) */
double ship_motion_elevation(const ShipMotion *m, double t);

/* resolve_path(value, base_dir): a heap string (free it) */
char *ship_resolve_path(const char *value, const char *base_dir);

/* serialization of a built motion (for FMU states); write/read return 0 on success */
typedef int (*ShipWriteFn)(void *ctx, const void *data, size_t n);
typedef int (*ShipReadFn)(void *ctx, void *data, size_t n);
int ship_motion_serialize(const ShipMotion *m, ShipWriteFn w, void *ctx);
int ship_motion_deserialize(ShipMotion *m, ShipReadFn r, void *ctx);

#ifdef __cplusplus
}
#endif

#endif
