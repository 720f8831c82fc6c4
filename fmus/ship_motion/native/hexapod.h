/*
 * hexapod.h -- the Stewart-platform motion base of dualcrane.hexapod (Appendix F) in C:
 * leg inverse kinematics (strokes, rates, accelerations) for the planar ship pose and the
 * limit checks (pose ranges, stroke, speed, acceleration) with HexapodLimitError's texts.
 */
#ifndef SHIP_HEXAPOD_H
#define SHIP_HEXAPOD_H

#include "ship_util.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HEX_INCH 0.0254
#define HEX_MODE_ERROR 0
#define HEX_MODE_FLAG 1
#define HEX_MODE_OFF 2

/* quantities of a violation (the order of check_limits' ties) */
#define HEX_Q_STROKE 0
#define HEX_Q_SPEED 1
#define HEX_Q_ACCELERATION 2
#define HEX_Q_RANGE 3

typedef struct {
    double base_radius, platform_radius, neutral_height, reference_offset;
    double base_angles_deg[6], platform_angles_deg[6];
} HexGeometry;

typedef struct {
    double surge, sway, heave, roll, pitch, yaw, stroke, speed, acceleration;
} HexLimits;

typedef struct {
    HexGeometry geometry;
    HexLimits limits;
    double a[6][3], b[6][3]; /* base and platform joints */
    double p0[3];            /* neutral origin */
    double neutral[6];       /* neutral leg lengths */
} MotionBase;

/* the parameter values hexapod.from_parameters reads (SI, angles in rad) */
typedef struct {
    const char *limits_mode; /* hexapod_limits */
    double base_radius, platform_radius, neutral_height, reference_offset;
    double base_angle[6], platform_angle[6];
    double limit[9]; /* surge, sway, heave, roll, pitch, yaw, stroke, speed, acceleration */
} HexParams;

typedef struct {
    double length[6], stroke[6], rate[6], acceleration[6];
} HexLegs;

typedef struct {
    int quantity; /* HEX_Q_* */
    int channel;  /* leg 1..6, or pose dof 0..5 (surge, sway, heave, roll, pitch, yaw) */
    double value, limit, time;
} HexViolation;

/* the defaults (HexapodGeometry(), HexapodLimits()) */
void hex_default_geometry(HexGeometry *g);
void hex_default_limits(HexLimits *l);
/* from_parameters: 0 (base, mode) or -1 with a ParameterError */
int hex_from_parameters(const HexParams *p, MotionBase *base, int *mode, ShipError *err);
/* MotionBase(geometry, limits) */
void hex_init(MotionBase *base, const HexGeometry *g, const HexLimits *l);
/* MotionBase.at(state, t, check): legs for the planar pose of state (x, z, theta and
 * derivatives, ShipState order); the violations (earliest-first order, at most 24) */
int hex_at(const MotionBase *base, const double state[9], double t, int check, HexLegs *legs,
           HexViolation *violations);
/* str(HexapodLimitError) */
void hex_violation_text(const HexViolation *v, StrBuf *out);
/* index 0..23 of the (quantity, channel) key of a violation (the warned-once set) */
int hex_violation_key(const HexViolation *v);

#ifdef __cplusplus
}
#endif

#endif
