"""Actuator model of Eq. IV.12, discretized exactly."""

import numpy as np
import pytest

from dualcrane.core.actuators import Actuator, state_space, step_response
from dualcrane.core.errors import NonFiniteInputError, ParameterError

#: Matrix-exponential discretization is exact up to round-off (~1e-15 relative per step).
EXACT_TOL = 1e-12


@pytest.mark.parametrize("h", [1e-4, 1e-3, 0.01, 0.1])
@pytest.mark.parametrize("bandwidth,damping", [(500.0, 1.0), (10.0, 1.0), (200.0, 0.5), (50.0, 2.0)])
def test_step_response_equals_analytic_second_order(h, bandwidth, damping):
    a = Actuator(0.0, bandwidth, damping)
    n = 20
    for _ in range(n):
        a.step(1.0, h)
    pos, rate, acc = step_response(n * h, bandwidth, damping)
    assert a.position == pytest.approx(float(pos), abs=EXACT_TOL * max(1.0, n * h))
    assert a.rate == pytest.approx(float(rate), abs=EXACT_TOL)
    assert a.acceleration == pytest.approx(float(acc), abs=EXACT_TOL * bandwidth)


def test_paper_matrices():
    A, B = state_space()  # Eq. IV.12: double pole at -500 rad/s
    assert np.array_equal(A, [[0, 1, 0], [0, 0, 1], [0, -2.5e5, -1000]])
    assert np.array_equal(B, [0, 0, 2.5e5])
    assert np.allclose(np.linalg.eigvals(A), [0.0, -500.0, -500.0], atol=1e-3)


def test_stable_for_any_step_size():
    # explicit Euler at h = 0.05 s would grow by |1 - 500 h| = 24 per step
    a = Actuator(1.0)
    for _ in range(100):
        a.step(0.0, 0.05)
    assert a.position == pytest.approx(1.0, abs=EXACT_TOL) and abs(a.rate) < EXACT_TOL


def test_first_order_hold_matches_fine_integration():
    from scipy.integrate import solve_ivp
    a = Actuator(0.2)
    h, u0, ud = 0.01, 0.3, 2.0
    for k in range(10):
        a.step(u0 + ud * k * h, h, u_dot=ud)
    sol = solve_ivp(lambda t, x: a.A @ x + a.B * (u0 + ud * t), (0, 0.1), [0.2, 0, 0], rtol=1e-12, atol=1e-14,
                    method="DOP853")
    assert np.allclose(a.x, sol.y[:, -1], rtol=1e-9, atol=1e-11)


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="bandwidth"):
        Actuator(0.0, bandwidth=-1.0)
    with pytest.raises(NonFiniteInputError, match=r"t=1\.500000"):
        Actuator(0.0).step(float("nan"), 0.01, t=1.5)
