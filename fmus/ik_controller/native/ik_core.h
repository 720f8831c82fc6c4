/* ik_core.h -- the inverse-kinematic motion compensator of dualcrane/core/ik.py in C99 (no FMI).
 *
 * Twins (expression for expression, compile with -ffp-contract=off):
 *   ik_jacobian_rows          ik._jacobian_rows        (A 3x4, y 3 of Eq. IV.8-IV.10)
 *   ik_min_norm_rows          ik._min_norm_rows        (x = W^-1 A^T (A W^-1 A^T)^-1 y)
 *   ik_rates                  ik.IKController.rates
 *   ik_rates_and_derivatives  ik.IKController.rates_and_derivatives
 *   ik_scale_to_rate_limits   actuators.scale_to_rate_limits (4 channels, issue 15)
 *   ik_rates_and_derivatives_limited  the controller base's outputs with rate limits
 *                             (fmu.controller.ControllerBase._commands and _compute_derivatives)
 *   ik_weighting_matrix       ik.weighting_matrix (the diagonal schemes)
 *   ik_check_weighting        ik.check_weighting       (W SPD -> W^-1)
 *   ik_cond2                  linalg.cond2             (2-norm condition number, 3x3)
 *
 * The linear algebra is written out in one operation order in both flavours (no LAPACK;
 * dualcrane.core.linalg is the Python side), so they agree to the bit:
 *   - W^-1: Cholesky W = L L^T (lower triangle of W), L^-1 by forward substitution,
 *     W^-1 = L^-T L^-1 (linalg.spd_inverse4, used by ik.check_weighting);
 *   - cond: one-sided Jacobi SVD of the 3x3 A W^-1 A^T, s_max / s_min (linalg.cond2);
 *   - smallest eigenvalue of a non-SPD W (message only): cyclic Jacobi (linalg.min_eigenvalue4),
 *     printed %.6g.
 */
#ifndef IK_CORE_H
#define IK_CORE_H

#include <stddef.h>

#include "crane_geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
    IK_OK = 0,
    IK_ZERODIV = 1,        /* ZeroDivisionError: float division by zero */
    IK_DOMAIN = 2,         /* ValueError: math domain error */
    IK_NONFINITE = 3,      /* NonFiniteInputError */
    IK_WEIGHTING = 4,      /* WeightingError */
    IK_CONFIGURATION = 5,  /* ConfigurationError (reference pose) */
    IK_ROW3 = 6            /* ParameterError: row3 is not 'derived' or 'listing' (the caller names it) */
};

enum { IK_ROW3_INVALID = -1, IK_ROW3_DERIVED = 0, IK_ROW3_LISTING = 1 };
enum { IK_SENSING_MEASURED = 0, IK_SENSING_REFERENCE = 1 };

#define IK_COND_LIMIT 1e12

/* ship.ShipState (the same 9 fields as the plant's). */
typedef struct {
    double x, x_dot, x_ddot, z, z_dot, z_ddot, theta, theta_dot, theta_ddot;
} ik_ship;

/* ik.IKController (non-dynamic W). */
typedef struct {
    cg_geometry geom;
    int payload_sensing; /* IK_SENSING_* */
    int row3;            /* IK_ROW3_* */
    double W[16];        /* row-major, as set */
    double Winv[16];     /* check_weighting(W) */
} ik_controller;

/* Number and names of the weighting schemes of ik.SCHEMES (dynamic_power last). */
#define IK_NSCHEMES 9
extern const char *const IK_SCHEME_NAMES[IK_NSCHEMES];
/* index into IK_SCHEME_NAMES, or -1 */
int ik_scheme_index(const char *name);
/* ik.weighting_matrix(scheme, geom) for the 8 constant schemes (W row-major); returns 0, or -1
 * for an unknown name or dynamic_power. */
int ik_weighting_matrix(const char *scheme, const cg_geometry *geom, double W[16]);

/* ik.check_weighting: 0 and Winv, or IK_WEIGHTING with the WeightingError text in msg. */
int ik_check_weighting(const double W[16], double Winv[16], char *msg, size_t msg_len);

/* numpy.linalg.cond(m) (2-norm) of a 3x3 matrix by one-sided Jacobi SVD. */
double ik_cond2(const double m[3][3]);

/* ik._jacobian_rows.  *err: IK_OK / IK_ZERODIV / IK_DOMAIN. */
void ik_jacobian_rows(const cg_geometry *g, double ts, double xsd, double zsd, double tsd, double b1,
                      double b2, double L1, double L2, double r1, double r2, double tp, double x8d,
                      double z8d, double tpd, int row3, double A[3][4], double y[3], int *err);

/* ik._min_norm_rows(A, y, Wi, t, exact_cond).  has_t = 0 means t=None.  Returns IK_OK or
 * IK_WEIGHTING (message in msg). */
int ik_min_norm_rows(double A[3][4], const double y[3], const double Wi[16], int has_t, double t,
                     int exact_cond, double x[4], double *cond, char *msg, size_t msg_len);

/* IKController.set_weighting(W): 0, or IK_WEIGHTING with the message (controller unchanged). */
int ik_set_weighting(ik_controller *c, const double W[16], char *msg, size_t msg_len);

/* IKController.rates(t, ship, crane_pos, payload_pose, x8_dot, z8_dot, exact_cond).
 * Returns IK_OK (x, rho1, rho2, cond) or an error code with the Python exception's text. */
int ik_rates(const ik_controller *c, double t, const ik_ship *ship, const double crane_pos[4],
             const double pose[3], double x8_dot, double z8_dot, int exact_cond, double x[4], double *rho1,
             double *rho2, double *cond, char *msg, size_t msg_len);

/* IKController.rates_and_derivatives(t, ship, crane_pos, crane_rates, payload_pose,
 * payload_velocity, x8_dot, z8_dot, eps). */
int ik_rates_and_derivatives(const ik_controller *c, double t, const ik_ship *ship, const double crane_pos[4],
                             const double crane_rates[4], const double pose[3], const double pose_vel[3],
                             double x8_dot, double z8_dot, double eps, double x[4], double xdot[4],
                             double *rho1, double *rho2, double *cond, char *msg, size_t msg_len);

/* actuators.scale_to_rate_limits: x scaled in place by one factor k in (0, 1] so that no
 * |x_i| exceeds limits[i] (0 or less = none; direction kept); returns k. */
double ik_scale_to_rate_limits(double x[4], const double limits[4]);

/* ik_rates_and_derivatives with the controller base's rate limits (limits NULL = none, as
 * ik_rates_and_derivatives): x is the command at t scaled by ik_scale_to_rate_limits (its
 * factor in *k if k is not NULL), xdot the central difference of the two probes, each scaled
 * by its own factor -- the derivative of the scaled command, as ControllerBase takes it. */
int ik_rates_and_derivatives_limited(const ik_controller *c, double t, const ik_ship *ship,
                                     const double crane_pos[4], const double crane_rates[4], const double pose[3],
                                     const double pose_vel[3], double x8_dot, double z8_dot, double eps,
                                     const double limits[4], double x[4], double xdot[4], double *k,
                                     double *rho1, double *rho2, double *cond, char *msg, size_t msg_len);

/* Smallest eigenvalue of the symmetric 4x4 whose lower triangle is that of W (cyclic Jacobi). */
double ik_min_eigenvalue4(const double W[16]);

#ifdef __cplusplus
}
#endif
#endif
