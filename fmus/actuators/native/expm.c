/*
 * expm.c -- the matrix exponential of a small dense matrix, as scipy.linalg.expm
 * computes it (the algorithm the Python flavour's dualcrane.actuators.discretize uses).
 *
 * Algorithm: Al-Mohy & Higham, "A New Scaling and Squaring Algorithm for the Matrix
 * Exponential", SIAM J. Matrix Anal. Appl. 31(3), 2009 -- Pade approximant r_m of degree
 * m in {3, 5, 7, 9, 13} with scaling 2^-s, chosen as scipy does (pick_pade_structure):
 *   normA = ||A||_1 estimate (one product |A|^T 1), d_k = ||A^k||_1^(1/k) from the exact
 *   powers A^2, A^4, A^6 (A^8, A^10), eta_0 = max(d4, d6) ...; the "l" correction from
 *   ||(|A|^T)^(2m+1) 1|| / normA against u * c_m (u = 2^-53) per order; for m = 13
 *   s = max(0, ceil(log2(min(eta_2, eta_3) / theta_13))) plus the correction at 27 spins.
 * Then U = A * odd polynomial, V = even polynomial (scipy's grouping of the terms),
 * X = (V - U)^-1 U by LU with partial pivoting, exp = I + 2 X, squared s times.
 *
 * Twin requirement: the operation order is the one of scipy 1.17.1's expm on its row-major
 * arrays with its OpenBLAS (0.3.31) kernels for these small sizes, found and verified
 * empirically: matrix products = fused multiply-adds over k ascending; LAPACK getrf =
 * OpenBLAS's left-looking getf2 with fused dot products; getrs('T') = OpenBLAS's blocked
 * trsm order (getrs_t below); the BLAS "beta" terms as in scipy's calls (including the
 * extra + A^6 of its degree-13 U, see EXPM_SCIPY_U_PLUS_A6).  Result: bit-identical with
 * scipy.linalg.expm on all 588 augmented actuator matrices tested (wn 1..2000 rad/s,
 * zeta 0.3..5, h 1e-6..1 s; every m).  Elementwise parts of scipy's C code are plain
 * (not fused) multiply-adds in source order; compile with -ffp-contract=off.
 * Only the generic (not triangular, not diagonal) branch of scipy.linalg.expm is
 * implemented: the actuator's augmented matrix is always generic (A[2][1] = -wn^2 h).
 *
 * Row-major storage, n <= EXPM_NMAX.  No allocation, no static data.
 */
#include <math.h>
#include <string.h>

#include "expm.h"

#define N EXPM_NMAX

/* 1: reproduce scipy 1.17's U of the degree-13 approximant exactly (see below) */
#ifndef EXPM_SCIPY_U_PLUS_A6
#define EXPM_SCIPY_U_PLUS_A6 1
#endif
#define AT(M, i, j) (M)[(i) * N + (j)]

/* Z = X @ Y: fused multiply-adds over k in ascending order from 0 (what OpenBLAS's
 * dgemm does for these small matrices: bit-identical with numpy's matmul here) */
static void matmul(const double *X, const double *Y, double *Z, int n) {
    int i, j, k;
    double t[N * N];
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) {
            double acc = 0.0;
            for (k = 0; k < n; ++k) acc = fma(AT(X, i, k), AT(Y, k, j), acc);
            AT(t, i, j) = acc;
        }
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) AT(Z, i, j) = AT(t, i, j);
}

/* max column sum */
static double norm1(const double *X, int n) {
    double work[N], best = 0.0;
    int i, j;
    for (j = 0; j < n; ++j) work[j] = fabs(AT(X, 0, j));
    for (i = 1; i < n; ++i)
        for (j = 0; j < n; ++j) work[j] += fabs(AT(X, i, j));
    for (j = 0; j < n; ++j)
        if (work[j] > best) best = work[j];
    return best;
}

/* v := (|A|^T)^spins v (|A| stored in absA), returns max(v) */
static double spin(const double *absA, double *v, int n, int spins) {
    double w[N], best = 0.0;
    int k, i, j;
    for (k = 0; k < spins; ++k) {
        for (j = 0; j < n; ++j) {
            double acc = 0.0;
            for (i = 0; i < n; ++i) acc += AT(absA, i, j) * v[i];
            w[j] = acc;
        }
        for (j = 0; j < n; ++j) v[j] = w[j];
    }
    for (j = 0; j < n; ++j)
        if (v[j] > best) best = v[j];
    return best;
}

static int ell(double temp, double normA, double coeff, double denom) {
    int l = (int)ceil(log2(temp / normA / coeff) / denom);
    return l < 0 ? 0 : l;
}

/* Am[0] = A on entry; returns m and sets *s; Am[1..4] = A^2, A^4, A^6 (A^8 / A^10),
 * scaled by 2^-s (A^2k by 2^-2ks) when s > 0 */
static int pick_pade_structure(double Am[5][N * N], int n, int *s) {
    const double u = 0x1p-53;
    const double theta[5] = {1.495585217958292e-002, 2.539398330063230e-001, 9.504178996162932e-001,
                             2.097847961257068e+000, 4.250000000000000e+000};
    const double coeff[5] = {u * 100800.0, u * 10059033600.0, u * 4487938430976000.0,
                             u * 5914384781877411840000.0, u * 113250775606021113483283660800000000.0};
    double absA[N * N], v[N];
    double normA, d4, d6, d8, d10, eta0, eta1, eta2, eta3, eta4, temp;
    int i, j, lm;
    *s = 0;
    for (i = 0; i < n; ++i) {
        v[i] = 1.0;
        for (j = 0; j < n; ++j) AT(absA, i, j) = fabs(AT(Am[0], i, j));
    }
    normA = spin(absA, v, n, 1);
    matmul(Am[0], Am[0], Am[1], n);
    matmul(Am[1], Am[1], Am[2], n);
    matmul(Am[2], Am[1], Am[3], n);
    d4 = pow(norm1(Am[2], n), 0.25);
    d6 = pow(norm1(Am[3], n), 1.0 / 6.0);
    eta0 = fmax(d4, d6);
    eta1 = eta0;

    temp = spin(absA, v, n, 6);
    lm = ell(temp, normA, coeff[0], 6);
    if (eta0 < theta[0] && lm == 0) return 3;

    temp = spin(absA, v, n, 4);
    lm = ell(temp, normA, coeff[1], 10);
    if (eta1 < theta[1] && lm == 0) return 5;

    matmul(Am[2], Am[2], Am[4], n);
    d8 = pow(norm1(Am[4], n), 0.125);
    eta2 = fmax(d6, d8);
    temp = spin(absA, v, n, 4);
    lm = ell(temp, normA, coeff[2], 14);
    if (eta2 < theta[2] && lm == 0) return 7;

    temp = spin(absA, v, n, 4);
    lm = ell(temp, normA, coeff[3], 18);
    if (eta2 < theta[3] && lm == 0) return 9;

    matmul(Am[3], Am[2], Am[4], n);
    d10 = pow(norm1(Am[4], n), 0.1);
    eta3 = fmax(d8, d10);
    eta4 = fmin(eta2, eta3);
    *s = (int)ceil(log2(eta4 / theta[4]));
    if (*s < 0) *s = 0;
    if (*s != 0) {
        double f = pow(2.0, -(double)*s);
        for (i = 0; i < n * n; ++i) absA[i] *= f;
        f = pow(2.0, -19.0 * *s); /* v has been multiplied 19 times */
        for (i = 0; i < n; ++i) v[i] *= f;
        normA *= pow(2.0, -(double)*s);
    }
    temp = spin(absA, v, n, 8);
    *s += ell(temp, normA, coeff[4], 26.0);
    if (*s != 0) { /* exact: powers of two */
        const double f1 = ldexp(1.0, -*s), f2 = ldexp(1.0, -2 * *s), f4 = ldexp(1.0, -4 * *s),
                     f6 = ldexp(1.0, -6 * *s);
        for (i = 0; i < n * n; ++i) {
            Am[0][i] *= f1;
            Am[1][i] *= f2;
            Am[2][i] *= f4;
            Am[3][i] *= f6;
        }
    }
    return 13;
}

/* LAPACK dgetrf on the column-major n x n array a[i + j n] as OpenBLAS computes it for
 * small n (getf2, left-looking: per column the pivots of the previous columns, the U
 * part by fused dot products, the rest minus a fused dot product, the first largest
 * |pivot|, multipliers times the reciprocal pivot); ipiv 0-based.  Returns the zero
 * pivot's column + 1, or 0. */
static int getf2(double *a, int n, int *ipiv) {
    int i, j, k, p;
    for (j = 0; j < n; ++j) {
        double *b = a + j * n, big, r;
        for (i = 0; i < j; ++i)
            if (ipiv[i] != i) {
                double t = b[i];
                b[i] = b[ipiv[i]];
                b[ipiv[i]] = t;
            }
        for (i = 1; i < j; ++i) {
            double d = 0.0;
            for (k = 0; k < i; ++k) d = fma(a[i + k * n], b[k], d);
            b[i] -= d;
        }
        for (i = j; i < n; ++i) {
            double d = 0.0;
            for (k = 0; k < j; ++k) d = fma(a[i + k * n], b[k], d);
            b[i] -= d;
        }
        p = j;
        big = fabs(b[j]);
        for (i = j + 1; i < n; ++i)
            if (fabs(b[i]) > big) {
                big = fabs(b[i]);
                p = i;
            }
        ipiv[j] = p;
        if (b[p] == 0.0) return j + 1;
        r = 1.0 / b[p];
        if (p != j)
            for (k = 0; k <= j; ++k) {
                double t = a[j + k * n];
                a[j + k * n] = a[p + k * n];
                a[p + k * n] = t;
            }
        for (i = j + 1; i < n; ++i) b[i] *= r;
    }
    return 0;
}

/* LAPACK dgetrs('T'): A^T X = B with A = P L U from getf2, B column-major n x nrhs, as
 * OpenBLAS's trsm kernels do it: rows in blocks (8, 4, 2, 1 from the top for U^T; 1, 2,
 * 4, 8 from the bottom for L^T), a block first minus the fused dot product with the
 * solved rows, then solved by reciprocal multiplication and fused updates inside it */
static void getrs_t(const double *lu, int n, const int *ipiv, double *B, int nrhs) {
    int start[4], size[4], nb = 0, s = 0, w, j, i, k, bl;
    int bstart[4], bsize[4], nb2 = 0, top = n;
    for (w = 8; w >= 1; w >>= 1)
        if (n & w) {
            start[nb] = s;
            size[nb++] = w;
            s += w;
        }
    for (w = 1; w <= 8; w <<= 1)
        if (n & w) {
            top -= w;
            bstart[nb2] = top;
            bsize[nb2++] = w;
        }
    for (j = 0; j < nrhs; ++j) {
        double *c = B + j * n;
        for (bl = 0; bl < nb; ++bl) { /* U^T y = c (U^T[i][k] = lu[k + i n]) */
            int r0 = start[bl], m = size[bl];
            for (i = r0; i < r0 + m; ++i) {
                double acc = 0.0;
                for (k = 0; k < r0; ++k) acc = fma(lu[k + i * n], c[k], acc);
                c[i] -= acc;
            }
            for (i = r0; i < r0 + m; ++i) {
                c[i] = c[i] * (1.0 / lu[i + i * n]);
                for (k = i + 1; k < r0 + m; ++k) c[k] = fma(-c[i], lu[i + k * n], c[k]);
            }
        }
        for (bl = 0; bl < nb2; ++bl) { /* L^T z = y (unit upper, L^T[i][k] = lu[k + i n]) */
            int r0 = bstart[bl], m = bsize[bl];
            for (i = r0; i < r0 + m; ++i) {
                double acc = 0.0;
                for (k = r0 + m; k < n; ++k) acc = fma(lu[k + i * n], c[k], acc);
                c[i] -= acc;
            }
            for (i = r0 + m - 1; i >= r0; --i)
                for (k = r0; k < i; ++k) c[k] = fma(-c[i], lu[i + k * n], c[k]);
        }
        for (i = n - 1; i >= 0; --i)
            if (ipiv[i] != i) {
                double t = c[i];
                c[i] = c[ipiv[i]];
                c[ipiv[i]] = t;
            }
    }
}

/* E = I + 2 (V - U)^-1 U, exactly as scipy does it on its row-major arrays: LU of the
 * memory of V - U read column-major ((V - U)^T), getrs('T') on U (the column-major
 * view of the transposed copy), times 2, plus I */
static void finish(const double *U, const double *V, double *E, int n) {
    double F[N * N], X[N * N];
    int piv[N], i, j;
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) {
            F[i * n + j] = AT(V, i, j) - AT(U, i, j); /* column-major view: (V - U)^T */
            X[j * n + i] = AT(U, i, j);               /* column-major U */
        }
    if (getf2(F, n, piv) != 0) { /* singular (LAPACK info > 0): scipy raises; NaN here */
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) AT(E, i, j) = NAN;
        return;
    }
    getrs_t(F, n, piv, X, n);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) AT(E, i, j) = 2.0 * X[j * n + i] + (i == j ? 1.0 : 0.0);
}

int expm_small(const double *A, int n, double *E) {
    double Am[5][N * N], U[N * N], V[N * N], W[N * N];
    int m, s, i, j, k;
    if (n < 1 || n > N) return -1;
    memset(Am, 0, sizeof Am);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) {
            double a = A[i * n + j];
            if (!isfinite(a)) return -2;
            AT(Am[0], i, j) = a;
        }
    m = pick_pade_structure(Am, n, &s);
    memset(U, 0, sizeof U);
    memset(V, 0, sizeof V);
    /* U (odd part) and V (even part) with scipy's grouping and evaluation order; a
     * product X @ Y + C (BLAS beta = 1) is the fused dot product plus C */
    if (m == 3) {
        for (k = 0; k < N * N; ++k) W[k] = 0.0;
        matmul(Am[0], Am[1], U, n); /* U = A @ A^2 + 60 A */
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) {
                AT(U, i, j) = fma(60.0, AT(Am[0], i, j), AT(U, i, j)); /* BLAS beta = 60 */
                AT(V, i, j) = 12.0 * AT(Am[1], i, j) + (i == j ? 120.0 : 0.0);
            }
    } else if (m == 5 || m == 7) {
        static const double b5[5] = {30240.0, 15120.0, 3360.0, 420.0, 30.0};
        static const double b7[7] = {17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0};
        const double *b = m == 5 ? b5 : b7;
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) {
                double a2 = AT(Am[1], i, j), a4 = AT(Am[2], i, j), a6 = AT(Am[3], i, j);
                if (m == 5) {
                    AT(W, i, j) = a4 + b[3] * a2;
                    if (i == j) AT(W, i, j) += b[1];
                    AT(V, i, j) = b[4] * a4 + b[2] * a2;
                } else {
                    AT(W, i, j) = a6 + b[5] * a4 + b[3] * a2;
                    if (i == j) AT(W, i, j) += b[1];
                    AT(V, i, j) = b[6] * a6 + b[4] * a4 + b[2] * a2;
                }
                if (i == j) AT(V, i, j) += b[0];
            }
        matmul(Am[0], W, U, n);
    } else if (m == 9) {
        static const double b[9] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
                                    2162160.0, 110880.0, 3960.0, 90.0};
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) {
                double a2 = AT(Am[1], i, j), a4 = AT(Am[2], i, j), a6 = AT(Am[3], i, j), a8 = AT(Am[4], i, j);
                AT(W, i, j) = a8 + b[7] * a6 + b[5] * a4 + b[3] * a2;
                AT(V, i, j) = b[8] * a8 + b[6] * a6 + b[4] * a4 + b[2] * a2;
                if (i == j) {
                    AT(W, i, j) += b[1];
                    AT(V, i, j) += b[0];
                }
            }
        matmul(Am[0], W, U, n);
    } else {
        static const double b[13] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                     1187353796428800.0,  129060195264000.0,   10559470521600.0,
                                     670442572800.0,      33522128640.0,       1323241920.0,
                                     40840800.0,          960960.0,            16380.0,
                                     182.0};
        double work[N * N], P[N * N], R[N * N], Q[N * N];
        memset(work, 0, sizeof work);
        memset(P, 0, sizeof P);
        memset(R, 0, sizeof R);
        memset(Q, 0, sizeof Q);
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) {
                double t1 = AT(Am[1], i, j), t2 = AT(Am[2], i, j), t3 = AT(Am[3], i, j);
                AT(Q, i, j) = b[7] * t3 + b[5] * t2 + b[3] * t1;   /* N (odd, low) */
                AT(P, i, j) = b[12] * t3 + b[10] * t2 + b[8] * t1; /* Q (even, high) */
                AT(R, i, j) = b[6] * t3 + b[4] * t2 + b[2] * t1;   /* R (even, low) */
                AT(work, i, j) = t3 + b[11] * t2 + b[9] * t1;      /* M (odd, high) */
                if (i == j) {
                    AT(Q, i, j) += b[1];
                    AT(R, i, j) += b[0];
                }
            }
        matmul(Am[3], P, V, n); /* V = A^6 @ Q + R */
        for (k = 0; k < N * N; ++k) V[k] = V[k] + R[k];
        matmul(Am[3], work, W, n); /* U = A @ (A^6 @ M + N) */
        for (k = 0; k < N * N; ++k) W[k] = W[k] + Q[k];
        matmul(Am[0], W, U, n);
#if EXPM_SCIPY_U_PLUS_A6
        /* scipy 1.17's pade_UV_calc (m = 13) calls the last dgemm with beta = 1 onto the
         * array that still holds A^6, so its U carries an extra + A^6 (about 1e-13
         * relative to U); reproduced so that the result is bit-identical */
        for (k = 0; k < N * N; ++k) U[k] = U[k] + Am[3][k];
#endif
    }
    finish(U, V, W, n);
    for (k = 0; k < s; ++k) matmul(W, W, W, n);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) E[i * n + j] = AT(W, i, j);
    return 0;
}
