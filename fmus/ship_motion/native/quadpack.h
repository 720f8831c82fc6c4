/*
 * quadpack.h -- the two QUADPACK integrators scipy.integrate.quad uses for a plain
 * Python integrand (no points, no weight): QAGS (finite interval, 21-point Gauss-Kronrod,
 * bisection + Wynn's epsilon extrapolation) and QAGI (semi-infinite interval mapped to
 * (0, 1], 15-point Gauss-Kronrod, same strategy), and Brent's root finder as
 * scipy.optimize.brentq implements it.
 *
 * QUADPACK: R. Piessens, E. de Doncker-Kapenga, C. Ueberhuber, D. Kahaner, "QUADPACK, a
 * subroutine package for automatic integration", Springer 1983 (public domain; netlib
 * quadpack).  This is an independent C implementation of those algorithms whose
 * floating-point operations are the same, in the same order, as in the C translation of
 * QUADPACK that scipy 1.17 runs (scipy/integrate/__quadpack.c), so that for the same
 * integrand values the results are bit for bit scipy's: the seaway band and the JONSWAP
 * normalization of the native ShipMotion then agree with the Python core to the last
 * digit or two (the integrand itself is evaluated with libm here and with numpy there).
 */
#ifndef SHIP_QUADPACK_H
#define SHIP_QUADPACK_H

#ifdef __cplusplus
extern "C" {
#endif

typedef double (*QuadFunction)(double x, void *ctx);

/* the most subintervals quad_* accept (scipy's quad(..., limit=200)) */
#define QUAD_LIMIT_MAX 200

/* integral of f over [a, b] (a < b), as scipy.integrate.quad(f, a, b, epsabs=epsabs,
 * epsrel=epsrel, limit=limit)[0]; *ier gets QUADPACK's ier (0 = converged) */
double quad_qags(QuadFunction f, void *ctx, double a, double b, double epsabs, double epsrel, int limit,
                 double *abserr, int *ier);
/* integral of f over [bound, +inf) (inf = 1), (-inf, bound] (inf = -1) or the whole line
 * (inf = 2), as scipy.integrate.quad with an infinite limit */
double quad_qagi(QuadFunction f, void *ctx, double bound, int inf, double epsabs, double epsrel, int limit,
                 double *abserr, int *ier);

/* scipy.optimize.brentq(f, xa, xb, xtol=xtol, rtol=rtol, maxiter=iter): 0 on
 * convergence, -1 if f(xa), f(xb) have the same sign, -2 if not converged in iter
 * iterations (*root: the last iterate) */
int brentq(QuadFunction f, void *ctx, double xa, double xb, double xtol, double rtol, int iter, double *root);

#ifdef __cplusplus
}
#endif

#endif
