/* expm.h -- exp(A) of a small dense matrix like scipy.linalg.expm (see expm.c) */
#ifndef DUALCRANE_EXPM_H
#define DUALCRANE_EXPM_H

#define EXPM_NMAX 6

/* E = exp(A); A and E: n x n row-major (n <= EXPM_NMAX).  Returns 0, or -1 (bad n),
 * -2 (a non-finite entry in A). */
int expm_small(const double *A, int n, double *E);

#endif
