"""Small dense linear algebra (3x3 solve, 4x4 SPD inverse, 3x3 condition number) in a
fixed order of correctly rounded operations, which the native FMUs repeat in C
(fmus/_native/crane_geometry.c cg_solve3; fmus/ik_controller/native/ik_core.c
ik_check_weighting, ik_cond2, ik_min_eigenvalue4), so both flavours agree to the last bit
on every machine.  numpy's LAPACK/BLAS kernels are chosen per CPU at run time and use fused
multiply-adds, so their last bits are not reproducible; for matrices this small the cost
of plain Python is negligible.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from dualcrane.core.errors import WeightingError


def _fma(a: float, b: float, c: float) -> float:
    """Correctly rounded a*b + c (C99 fma; math.fma exists only from Python 3.13): exact in
    rationals, rounded once by float(Fraction) (CPython's int/int true division is correctly
    rounded).  Non-finite operands: the plain expression."""
    if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
        r = Fraction(a) * Fraction(b) + Fraction(c)
        return float(r) if r != 0 else (a * b + c)
    return a * b + c


def solve3(J, b):
    """Solve J x = b (3x3) with the operation order of numpy.linalg.solve on the reference
    machine (OpenBLAS dgesv: left-looking getf2 -- per column: the earlier row swaps, the U
    part by dot products, the rest minus a dot product, first largest |pivot|, multipliers
    times the reciprocal pivot -- then the swaps of b and the two triangular solves; dot
    products and updates are fused multiply-adds).  Order found by helper "glue"; this is
    cg_solve3 of crane_geometry.c.  Raises np.linalg.LinAlgError for an exactly zero pivot."""
    A = [[float(v) for v in row] for row in J]
    b = [float(v) for v in b]
    piv = [0, 0, 0]
    for j in range(3):
        for i in range(j):
            if piv[i] != i:
                A[i][j], A[piv[i]][j] = A[piv[i]][j], A[i][j]
        for i in range(1, j):
            d = 0.0
            for k in range(i):
                d = _fma(A[i][k], A[k][j], d)
            A[i][j] -= d
        for i in range(j, 3):
            d = 0.0
            for k in range(j):
                d = _fma(A[i][k], A[k][j], d)
            A[i][j] -= d
        p = j
        big = abs(A[j][j])
        for i in range(j + 1, 3):
            if abs(A[i][j]) > big:
                big = abs(A[i][j])
                p = i
        piv[j] = p
        if A[p][j] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        r = 1.0 / A[p][j]
        if p != j:
            for k in range(j + 1):
                A[j][k], A[p][k] = A[p][k], A[j][k]
        for i in range(j + 1, 3):
            A[i][j] *= r
    for k in range(3):
        if piv[k] != k:
            b[k], b[piv[k]] = b[piv[k]], b[k]
    for j in range(3):
        for i in range(j + 1, 3):
            b[i] = _fma(-b[j], A[i][j], b[i])
    for j in (2, 1, 0):
        b[j] /= A[j][j]
        for i in range(j):
            b[i] = _fma(-b[j], A[i][j], b[i])
    return b


def min_eigenvalue4(W):
    """Smallest eigenvalue of the symmetric matrix with W's lower triangle (cyclic Jacobi);
    only used for the 'not positive definite' message (printed with 6 digits)."""
    a = [[0.0] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(i + 1):
            a[i][j] = a[j][i] = float(W[i][j])
    for _ in range(100):
        off = 0.0
        for p in range(4):
            for q in range(p + 1, 4):
                off += a[p][q] * a[p][q]
        if off == 0.0:
            break
        for p in range(4):
            for q in range(p + 1, 4):
                if a[p][q] == 0.0:
                    continue
                theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(4):
                    akp, akq = a[k][p], a[k][q]
                    a[k][p] = c * akp - s * akq
                    a[k][q] = s * akp + c * akq
                for k in range(4):
                    apk, aqk = a[p][k], a[q][k]
                    a[p][k] = c * apk - s * aqk
                    a[q][k] = s * apk + c * aqk
    return min(a[i][i] for i in range(4))


def spd_inverse4(W) -> np.ndarray:
    """W^-1 of a symmetric 4x4 W from the lower triangle: Cholesky W = L L^T (off-diagonals
    times the reciprocal of the pivot), L^-1 by forward substitution, W^-1 = L^-T L^-1
    summed from k = max(i, j) up.  Raises WeightingError naming the smallest eigenvalue if
    W is not positive definite."""
    w = W.tolist()
    L = [[0.0] * 4 for _ in range(4)]
    for j in range(4):
        s = w[j][j]
        for k in range(j):
            s -= L[j][k] * L[j][k]
        if not s > 0.0:
            raise WeightingError(f"W is not positive definite (smallest eigenvalue {min_eigenvalue4(w):.6g})")
        L[j][j] = math.sqrt(s)
        for i in range(j + 1, 4):
            t = w[i][j]
            for k in range(j):
                t -= L[i][k] * L[j][k]
            L[i][j] = t * (1.0 / L[j][j])
    Li = [[0.0] * 4 for _ in range(4)]
    for j in range(4):
        Li[j][j] = 1.0 / L[j][j]
        for i in range(j + 1, 4):
            t = 0.0
            for k in range(j, i):
                t += L[i][k] * Li[k][j]
            Li[i][j] = -t / L[i][i]
    out = [[0.0] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(4):
            k0 = max(i, j)
            t = Li[k0][i] * Li[k0][j]
            for k in range(k0 + 1, 4):
                t += Li[k][i] * Li[k][j]
            out[i][j] = t
    return np.array(out)


def cond2(m) -> float:
    """numpy.linalg.cond(m) (2-norm) by one-sided Jacobi SVD: rotate column pairs until
    orthogonal (|a_p . a_q| <= 1e-16 |a_p| |a_q|, at most 60 sweeps); s = column norms."""
    a = [[float(v) for v in row] for row in m]
    for _ in range(60):
        rotated = False
        for p in range(3):
            for q in range(p + 1, 3):
                alpha = beta = gamma = 0.0
                for i in range(3):
                    alpha += a[i][p] * a[i][p]
                    beta += a[i][q] * a[i][q]
                    gamma += a[i][p] * a[i][q]
                if gamma == 0.0 or abs(gamma) <= 1e-16 * math.sqrt(alpha) * math.sqrt(beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(3):
                    ap, aq = a[i][p], a[i][q]
                    a[i][p] = c * ap - sn * aq
                    a[i][q] = sn * ap + c * aq
        if not rotated:
            break
    s = [math.sqrt(a[0][j] * a[0][j] + a[1][j] * a[1][j] + a[2][j] * a[2][j]) for j in range(3)]
    smax = smin = s[0]
    for j in (1, 2):
        if s[j] > smax:
            smax = s[j]
        if s[j] < smin:
            smin = s[j]
    try:
        return smax / smin
    except ZeroDivisionError:  # C: x / 0.0 = inf (nan for 0/0)
        return math.inf if smax > 0.0 else math.nan
