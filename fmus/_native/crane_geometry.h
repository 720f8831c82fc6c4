/* crane_geometry.h -- geometry of the planar dual-crane rig (C99 twin of dualcrane/geometry.py
 * and of the force balance of dualcrane/ik.py).
 *
 * Conventions (dualcrane/geometry.py, Appendix D listing): every frame has x towards crane 1,
 * z DOWN, angles positive about +y (a positive angle turns +x towards -z).  Ship frame origin
 * at point 1 on the deck line, hinges at (+ds1, 0) and (-ds2, 0); jib tips
 * p4/2 = Lb1 (-cos b1, -sin b1), p5/3 = Lb2 (cos b2, -sin b2); payload ends
 * p6/8 = dp1 (cos tp, -sin tp), p7/8 = dp2 (-cos tp, sin tp) (inertial).
 *
 * Every function reproduces the Python expression it is named after operation for
 * operation (same order of floating-point operations), so that a build without FMA
 * contraction (-ffp-contract=off) gives the same bits as CPython on the same libm.
 * Pure functions, no globals: safe for any number of instances and threads.
 *
 * Error reporting: functions that can fail return 0 on success and nonzero on failure
 * and write the message of the Python exception they mirror into (msg, msg_len)
 * (class name not included; see each function).
 */
#ifndef CRANE_GEOMETRY_H
#define CRANE_GEOMETRY_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* dualcrane.geometry.CraneGeometry (lengths m, mass kg, inertia kg m^2, g m/s^2). */
typedef struct {
    double ds1, ds2, Lb1, Lb2, dp1, dp2, mp, Jp, g;
} cg_geometry;

/* Defaults of CraneGeometry(): ds = 36, Lb = 24 sqrt(2), dp = 12, mp = 2000,
 * Jp = mp/12 (3 + (dp1+dp2)^2) = 96500, g = 9.81. */
void cg_geometry_default(cg_geometry *g);

/* Names of the 9 geometry parameters in FMU order (ds1 ds2 Lb1 Lb2 dp1 dp2 mp Jp g). */
extern const char *const CG_GEOMETRY_NAMES[9];
/* mp / 12 (3 + (dp1 + dp2)^2): the uniform-bar Jp of Eq. III.1 */
double cg_uniform_bar_Jp(double mp, double dp1, double dp2);
/* CraneGeometry.__post_init__ (check_positive per field, FMU order): 0, or -1 and the
 * ParameterError text "parameter ds1=-1.0 must be > 0" / "parameter Jp=nan is not finite"
 * in err (err may be NULL). */
int cg_geometry_check(const cg_geometry *g, char *err, size_t cap);
/* Pointer to the i-th field (i = 0..8, FMU order). */
double *cg_geometry_field(cg_geometry *g, int i);

/* CPython's math.hypot(x, y), bit for bit (NOT libm hypot: they differ in the last bit). */
double cg_hypot(double x, double y);

/* geometry.rotate: (x c + z s, -x s + z c). */
void cg_rotate(double theta, double x, double z, double *ox, double *oz);

/* geometry.jib_tips_ship / jib_tips_inertial / payload_ends. out: (t1x, t1z, t2x, t2z). */
void cg_jib_tips_ship(const cg_geometry *g, double beta1, double beta2, double out[4]);
void cg_jib_tips_inertial(const cg_geometry *g, double xs, double zs, double theta_s,
                          double beta1, double beta2, double out[4]);
void cg_payload_ends(const cg_geometry *g, double x8, double z8, double theta_p, double out[4]);

/* geometry.hoist_fall_angles: out = (rho_I1, rho_I2, |P4/6|, |P5/7|).  Returns 0, or -1 with
 * out = NaN where Python raises ValueError (math domain error: theta_s, beta1, beta2 or
 * theta_p infinite); NaN inputs propagate (return 0). */
int cg_hoist_fall_angles(const cg_geometry *g, double xs, double zs, double theta_s,
                         double beta1, double beta2, double x8, double z8, double theta_p,
                         double out[4]);

/* geometry.static_tensions: F1, F2 (N) holding the payload still (Eq. IV.1); no zero check. */
void cg_static_tensions(const cg_geometry *g, double theta_p, double rho_I1, double rho_I2, double *F1, double *F2);

/* ik.force_balance: h = F1 sin rho1 - F2 sin rho2 (N).  *zerodiv set to 1 where Python
 * raises ZeroDivisionError (D == 0). */
double cg_force_balance(const cg_geometry *g, double theta_p, double rho1, double rho2, int *zerodiv);
/* ik.force_balance_jacobian: J = (dh/drho1, dh/drho2, dh/dtheta_p). */
void cg_force_balance_jacobian(const cg_geometry *g, double theta_p, double rho1, double rho2,
                               double J[3], int *zerodiv);
/* ik.listing_J55_J56. */
void cg_listing_J55_J56(const cg_geometry *g, double theta_p, double rI1, double rI2,
                        double *J55, double *J56, int *zerodiv);

/* geometry.equilibrium_rho_I2. */
double cg_equilibrium_rho_I2(const cg_geometry *g, double theta_p, double rho_I1);

/* geometry.Configuration */
typedef struct {
    double beta1, beta2, Lh1, Lh2, x8, z8, theta_p, rho_I1, rho_I2;
} cg_configuration;

/* geometry.configure (rho_I2 NULL = equilibrium value).  Returns 0, or 1 with the
 * ParameterError / ConfigurationError text in msg. */
int cg_configure(const cg_geometry *g, double height, double theta_p, double rho_I1,
                 const double *rho_I2, double x8, cg_configuration *out, char *msg, size_t msg_len);

/* geometry.equilibrium_pose(geom, (xs, zs, theta_s), beta1, beta2, Lh1, Lh2, guess, tol,
 * max_iter): Newton with the same forward-difference Jacobian; the 3x3 linear solve has the
 * operation order of numpy.linalg.solve (OpenBLAS dgesv, with fma) -- bit-identical to numpy on
 * the reference machine; portable twin: dualcrane.core.linalg.solve3.
 * guess NULL = below the midpoint of the jib tips.  Python default tol = 1e-12,
 * max_iter = 50.  Returns 0 (q = pose), 1 (ConfigurationError: message in msg),
 * 2 (ZeroDivisionError "float division by zero"). */
int cg_equilibrium_pose(const cg_geometry *g, double xs, double zs, double theta_s,
                        double beta1, double beta2, double Lh1, double Lh2,
                        const double *guess, double tol, int max_iter, double q[3],
                        char *msg, size_t msg_len);

/* Python repr() of a float (shortest round-trip, 'r' style: '1.0', '1e-05', 'nan', 'inf').
 * buf needs >= 40 bytes; returns buf. */
char *cg_repr(double v, char *buf);
/* numpy 2 repr of np.float64: 'np.float64(1.0)'; buf >= 48 bytes. */
char *cg_repr_np(double v, char *buf);
/* Python repr of a tuple of n floats: '(1.0, 2.0)' ('(1.0,)' for n = 1).  Truncated
 * safely to len. */
char *cg_repr_tuple(const double *v, int n, char *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif
