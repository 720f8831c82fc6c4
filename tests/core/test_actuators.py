"""Actuator model of Eq. IV.12, discretized exactly.

Every comparison is against the analytic solution of the rate lag
``r'' + 2 zeta wn r' + wn^2 r = wn^2 u`` (position p' = r, acceleration a = r'), written
out here from its characteristic roots (not `actuators.step_response`, which is checked
against the same formula), or against an independent adaptive integration.  States start
away from equilibrium (non-zero rate and acceleration), so a scheme that is only right at
rest cannot pass: explicit Euler fails every test below (at h = 0.05 s it grows by
|1 - wn h| = 24 per step; at h = 1e-3 s its error is ~1e-2 of the state).

Tolerances (relative to the component's scale, see `relative_error`; these are
round-off-level comparisons, set at about 10x the worst error measured on x86-64 with the
numpy/scipy of pyproject, since round-off depends on the platform's BLAS and libm):

* ``EXACT_TOL = 4e-14``: matrix-exponential steps against the closed form, 40 steps, four
  (wn, zeta) pairs, h = 1e-4 ... 0.1 s; measured worst 3.6e-15 (acceleration).
* ``STEP_TOL = 1.5e-14``: `actuators.step_response` against the same closed form; measured
  worst 1.25e-15 (position).
* ``FOH_TOL = 5e-15``: first-order hold against DOP853 at rtol 1e-13; measured 4.5e-16
  (acceleration).
"""

import math

import numpy as np
import pytest

from dualcrane.core.actuators import Actuator, state_space, step_response
from dualcrane.core.errors import NonFiniteInputError, ParameterError

EXACT_TOL = 4e-14
STEP_TOL = 1.5e-14
FOH_TOL = 5e-15

#: (bandwidth rad/s, damping ratio): the paper's double pole, a slow one, under- and over-damped
DRIVES = [(500.0, 1.0), (10.0, 1.0), (200.0, 0.5), (50.0, 2.0)]
#: an off-equilibrium start: position (m or rad), rate, acceleration
X0 = (0.3, 0.2, -40.0)


def analytic(t, x0, u, wn, zeta):
    """Closed-form state at t of Eq. IV.12 from x0 = (p0, r0, a0) under a held command u.

    r(t) = u + C1 e^{s1 t} + C2 e^{s2 t} with s1,2 the roots of s^2 + 2 zeta wn s + wn^2
    (complex for zeta < 1; (C0 + C1 t) e^{-wn t} for the double root), p = p0 + integral r."""
    p0, r0, a0 = x0
    d0 = r0 - u
    if zeta == 1.0:
        c1 = a0 + wn * d0
        e = math.exp(-wn * t)
        r = u + (d0 + c1 * t) * e
        a = (c1 - wn * (d0 + c1 * t)) * e
        p = p0 + u * t + d0 * (1.0 - e) / wn + c1 * (1.0 - e * (1.0 + wn * t)) / wn ** 2
        return np.array([p, r, a])
    root = np.sqrt(complex(zeta * zeta - 1.0))
    s1, s2 = wn * (-zeta + root), wn * (-zeta - root)
    c2 = (a0 - s1 * d0) / (s2 - s1)
    c1 = d0 - c2
    e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
    r = u + c1 * e1 + c2 * e2
    a = c1 * s1 * e1 + c2 * s2 * e2
    p = p0 + u * t + c1 * (e1 - 1.0) / s1 + c2 * (e2 - 1.0) / s2
    return np.array([p.real, r.real, a.real])


def relative_error(got, want, x0, u, wn):
    """max over time of |got - want| per component, over that component's scale: its peak
    magnitude along the trajectory, at the start, or the command's own (u/wn, u, wn u)."""
    got, want = np.asarray(got), np.asarray(want)
    scale = np.maximum.reduce([np.max(np.abs(want), axis=0), np.abs(x0), abs(u) * np.array([1 / wn, 1.0, wn])])
    return np.max(np.abs(got - want), axis=0) / scale


@pytest.mark.parametrize("h", [1e-4, 1e-3, 0.01, 0.1])
@pytest.mark.parametrize("bandwidth,damping", DRIVES)
def test_off_equilibrium_response_equals_the_closed_form(h, bandwidth, damping):
    a = Actuator(0.0, bandwidth, damping)
    a.set_state(X0)
    u, got, want = 0.5, [], []
    for k in range(1, 41):
        got.append(a.step(u, h).copy())
        want.append(analytic(k * h, X0, u, bandwidth, damping))
    err = relative_error(got, want, X0, u, bandwidth)
    assert np.all(err < EXACT_TOL), err


@pytest.mark.parametrize("h", [1e-4, 1e-3, 0.01, 0.1])
@pytest.mark.parametrize("bandwidth,damping", DRIVES)
def test_step_response_helper_equals_the_closed_form(h, bandwidth, damping):
    t = h * np.arange(1, 21)
    pos, rate, acc = step_response(t, bandwidth, damping)
    want = [analytic(tk, (0.0, 0.0, 0.0), 1.0, bandwidth, damping) for tk in t]
    err = relative_error(np.column_stack([pos, rate, acc]), want, (0.0, 0.0, 0.0), 1.0, bandwidth)
    assert np.all(err < STEP_TOL), err


def test_paper_matrices():
    A, B = state_space()  # Eq. IV.12: double pole at -500 rad/s
    assert np.array_equal(A, [[0, 1, 0], [0, 0, 1], [0, -2.5e5, -1000]])
    assert np.array_equal(B, [0, 0, 2.5e5])
    assert np.allclose(np.linalg.eigvals(A), [0.0, -500.0, -500.0], atol=1e-3)


def test_stable_for_any_step_size_from_off_equilibrium():
    # h = 0.05 s = 25 / wn: explicit Euler would grow by |1 - 500 h| = 24 per step.  From
    # (p0, r0, a0) with u = 0 the exact motion settles at p0 + 2 r0 / wn + a0 / wn^2.
    a = Actuator(0.0)
    a.set_state(X0)
    for _ in range(100):
        a.step(0.0, 0.05)
    p0, r0, a0 = X0
    want = np.array([p0 + 2 * r0 / 500.0 + a0 / 500.0 ** 2, 0.0, 0.0])
    assert np.all(np.abs(a.x - want) < EXACT_TOL * np.abs(X0)), a.x - want


def test_first_order_hold_matches_fine_integration():
    from scipy.integrate import solve_ivp
    a = Actuator(0.2)
    a.set_state((0.2, -0.1, 30.0))
    h, u0, ud = 0.01, 0.3, 2.0
    for k in range(10):
        a.step(u0 + ud * k * h, h, u_dot=ud)
    sol = solve_ivp(lambda t, x: a.A @ x + a.B * (u0 + ud * t), (0, 0.1), [0.2, -0.1, 30.0], rtol=1e-13,
                    atol=1e-16, method="DOP853")
    err = np.abs(a.x - sol.y[:, -1]) / np.max(np.abs(sol.y), axis=1)
    assert np.all(err < FOH_TOL), err


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="bandwidth"):
        Actuator(0.0, bandwidth=-1.0)
    with pytest.raises(NonFiniteInputError, match=r"t=1\.500000"):
        Actuator(0.0).step(float("nan"), 0.01, t=1.5)
