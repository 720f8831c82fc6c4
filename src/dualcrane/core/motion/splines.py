"""The splines of recorded ship motion (`dualcrane.core.motion.recorded`), computed
operation for operation as the native ShipMotion FMU computes them
(``fmus/ship_motion/native/recorded.c``), so that both flavours give the same motion to
the last bit.

* ``cubic``: scipy's CubicSpline (not-a-knot) itself -- the C code reproduces it operation
  for operation (the slope system solved the way LAPACK dgtsv does, then the Hermite
  coefficients), bit for bit on x86_64.
* ``quintic``: the same spline as make_interp_spline(s, y, k=5) (not-a-knot quintic,
  knots s_0 x6, s_3 .. s_{n-4}, s_{n-1} x6), computed by algorithm RECORDED_QUINTIC
  (below and in recorded.c) instead of scipy's banded LAPACK solve + FITPACK splev, whose
  rounding C cannot reproduce; the two differ by rounding only (about 1e-15 of the motion
  amplitude in the values, more in the acceleration of densely sampled records, where
  the spline's second derivative amplifies the rounding of any implementation by
  1/(h omega)^2).

RECORDED_QUINTIC (n >= 6 samples s_i, y_i):
 1. knots T: s_0 six times, s_3 .. s_{n-4}, s_{n-1} six times (n + 6 knots).
 2. sample i lies in knot span l(i) = 5 (i <= 2), i + 3 (3 <= i <= n-4), n - 1 (i >= n-3);
    row i of the collocation matrix holds B_{l-5..l}(s_i) (de Boor's BSPLVB recurrence,
    ``_bsplvb``) in columns l-5 .. l.
 3. Gaussian elimination WITHOUT pivoting (the collocation matrix is totally positive),
    band form: for pivot p = 0..n-1, rows i = p+1 .. min(p+5, n-1) with A[i][p] != 0:
    f = A[i][p] / A[p][p]; A[i][c] = A[i][c] - f * A[p][c] for c = p+1 .. min(p+5, n-1);
    rhs[i] = rhs[i] - f * rhs[p]; back substitution x_i = (rhs_i - A[i][i+1] x_{i+1} - ...)
    / A[i][i] (terms subtracted one by one, increasing column).
 4. piece [T_l, T_{l+1}], l = 5 .. n-1 (breaks s_0, s_3, .., s_{n-4}, s_{n-1}): a_q =
    x_{l-5+q}; for m = 0..5: if m >= 1, a_q = ((a_q - a_{q-1}) * (6 - m)) /
    (T[l-5+q+6-m] - T[l-5+q]) for q = 5 down to m; D_m = sum_{r=0}^{5-m} a_{m+r} B_r with
    B = bsplvb(T, l, T_l, 5 - m) (summed in increasing r); c[5 - m] = D_m / m!.
 The derivative pieces are c[j] * (5 - j) and c[j] * (5 - j) (4 - j), as PPoly.derivative.

Every operation is a correctly rounded IEEE double operation, as in C compiled without
FMA contraction: Python floats in the sequential elimination, elementwise numpy (never
fused) where rows or pieces are independent (collocation rows, conversion to pieces).
Cost: about 3 s for 100 000 samples (scipy: 0.7 s).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

K = 5
_FACT = (1.0, 1.0, 2.0, 6.0, 24.0, 120.0)


def _bsplvb(T, l, x, deg):
    """B_{l-deg..l}(x) of degree deg (de Boor's BSPLVB), x in [T_l, T_{l+1}]; T an array,
    l an int array and x a float array of the same length (one evaluation per element,
    elementwise numpy operations: each is the correctly rounded IEEE operation of the
    scalar recurrence, so the result is bit for bit the C code's).  Returns (deg+1, m)."""
    m = x.shape[0]
    b = np.zeros((deg + 1, m))
    b[0] = 1.0
    dl = [None] * deg
    dr = [None] * deg
    for j in range(deg):
        saved = np.zeros(m)
        dr[j] = T[l + 1 + j] - x
        dl[j] = x - T[l - j]
        for r in range(j + 1):
            term = b[r] / (dr[r] + dl[j - r])
            b[r] = saved + dr[r] * term
            saved = dl[j - r] * term
        b[j + 1] = saved
    return b


def quintic_pieces(s, Y):
    """(breaks, c) of the not-a-knot quintic through (s_i, Y_i): breaks (nint + 1,) list,
    c (6, nint, ncol) power-basis coefficients, highest power first (RECORDED_QUINTIC)."""
    s = np.asarray(s, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    n, ncol = Y.shape
    if n < 6:
        raise ValueError("a quintic spline needs at least 6 samples")
    T = np.concatenate([np.full(K + 1, s[0]), s[3:n - 3], np.full(K + 1, s[n - 1])])
    # 2. collocation rows (vectorized over the samples)
    i_all = np.arange(n)
    span = np.where(i_all <= 2, K, np.where(i_all >= n - 3, n - 1, i_all + 3))
    B = _bsplvb(T, span, s, K).T.tolist()          # (n, 6): B_{l-5..l}(s_i)
    # band rows: A[i] holds columns i-5 .. i+5 at offsets 0..10
    A = [[0.0] * (2 * K + 1) for _ in range(n)]
    for i in range(n):
        off = int(span[i]) - K - i + K
        A[i][off:off + K + 1] = B[i]
    rhs = Y.tolist()
    # 3. elimination without pivoting, back substitution (sequential, Python floats)
    for p in range(n):
        last = min(p + K, n - 1)
        Ap = A[p]
        piv = Ap[K]
        rp = rhs[p]
        for i in range(p + 1, last + 1):
            Ai = A[i]
            aip = Ai[p - i + K]
            if aip == 0.0:
                continue
            f = aip / piv
            for c in range(p + 1, last + 1):
                Ai[c - i + K] = Ai[c - i + K] - f * Ap[c - p + K]
            ri = rhs[i]
            for d in range(ncol):
                ri[d] = ri[d] - f * rp[d]
    x = [None] * n
    for i in range(n - 1, -1, -1):
        last = min(i + K, n - 1)
        Ai = A[i]
        xi = []
        for d in range(ncol):
            v = rhs[i][d]
            for c in range(i + 1, last + 1):
                v = v - Ai[c - i + K] * x[c][d]
            xi.append(v / Ai[K])
        x[i] = xi
    x = np.array(x)
    # 4. power basis, vectorized over the pieces l = 5 .. n-1 (row l-5+q = idx + q)
    nint = n - K
    idx = np.arange(nint)
    l = idx + K
    a = [x[q:q + nint].copy() for q in range(K + 1)]   # a[q]: (nint, ncol)
    c = np.empty((K + 1, nint, ncol))
    for m in range(K + 1):
        if m > 0:
            for q in range(K, m - 1, -1):
                j = idx + q
                a[q] = ((a[q] - a[q - 1]) * float(K + 1 - m)) / (T[j + K + 1 - m] - T[j])[:, None]
        b = _bsplvb(T, l, T[l], K - m)
        v = np.zeros((nint, ncol))
        for r in range(K - m + 1):
            v = v + a[m + r] * b[r][:, None]
        c[K - m] = v / _FACT[m]
    breaks = np.concatenate([[s[0]], s[3:n - 3], [s[n - 1]]]).tolist()
    return breaks, c


def spline_pieces(s, Y, kind="quintic"):
    """(self._breaks, self._c) of RecordedMotion for samples s (s[0] = 0) and Y (n, 3)."""
    Y = np.asarray(Y, dtype=float)
    if kind == "cubic":
        from scipy.interpolate import CubicSpline
        pp = CubicSpline(s, Y, axis=0)
        breaks, c = list(np.asarray(pp.x, dtype=float).tolist()), pp.c
    else:
        breaks, c = quintic_pieces(s, Y)
    order = c.shape[0]
    d1 = c[:-1] * np.arange(order - 1, 0, -1, dtype=float)[:, None, None]
    k2 = np.arange(order - 2, 0, -1, dtype=float)
    d2 = c[:-2] * (k2 * (k2 + 1.0))[:, None, None]
    return breaks, [np.ascontiguousarray(c), d1, d2]


def evaluate_pieces(breaks, cs, t):
    """[v, v', v''] (arrays of the 3 dofs) of the pieces cs = [c, c', c''] at t (already
    clamped to the record): piece i with breaks[i] <= t (bisect_right - 1, clamped),
    dx = t - breaks[i], sum_j dx^(k-1-j) c[j, i, d] with math.pow and a left-to-right sum
    (exactly the C code's recorded.c:piece)."""
    i = min(max(bisect.bisect_right(breaks, t) - 1, 0), len(breaks) - 2)
    dx = t - breaks[i]
    out = []
    for c in cs:
        k = c.shape[0]
        p = [math.pow(dx, k - 1 - j) for j in range(k)]
        rows = c[:, i, :].tolist()
        v = []
        for d in range(len(rows[0])):
            acc = 0.0
            for j in range(k):
                acc = acc + p[j] * rows[j][d]
            v.append(acc)
        out.append(np.array(v))
    return out
