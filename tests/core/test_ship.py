"""Ship motion: analytic derivatives and the ramp-in."""

import math

import numpy as np
import pytest

from dualcrane.core.errors import ParameterError
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid, smoothstep

MOTION = ShipMotion((Sinusoid("surge", 1.0, 8.75), Sinusoid("heave", 1.0, 10.0, 0.3),
                     Sinusoid("pitch", math.radians(5), 7.0), Sinusoid("surge", 0.2, 3.1, 1.0)), 5.0)


@pytest.mark.parametrize("t", [0.7, 2.5, 4.99, 5.01, 13.3])
def test_derivatives_match_central_differences(t):
    h = 1e-5  # central difference error ~ h^2 * x''' ~ 1e-10
    s, sp, sm = MOTION.evaluate(t), MOTION.evaluate(t + h), MOTION.evaluate(t - h)
    for q in ("x", "z", "theta"):
        assert getattr(s, q + "_dot") == pytest.approx((getattr(sp, q) - getattr(sm, q)) / (2 * h), abs=1e-8)
        assert getattr(s, q + "_ddot") == pytest.approx((getattr(sp, q + "_dot") - getattr(sm, q + "_dot")) / (2 * h), abs=1e-8)


def test_ramp_is_c2_and_starts_at_rest():
    s0 = MOTION.evaluate(0.0)
    assert (s0.x, s0.x_dot, s0.x_ddot, s0.z_dot, s0.theta_ddot) == (0.0, 0.0, 0.0, 0.0, 0.0)
    for u in (0.0, 1.0):  # value, slope and curvature continuous at both ends of the ramp
        r_in, r_out = smoothstep(u - 1e-9), smoothstep(u + 1e-9)
        assert np.allclose(r_in, r_out, atol=1e-6)
    assert MOTION.evaluate(20.0).x == pytest.approx(math.sin(2 * math.pi * 20 / 8.75) + 0.2 * math.sin(2 * math.pi * 20 / 3.1 + 1.0))


def test_bad_component_names_the_field():
    with pytest.raises(ParameterError, match="period"):
        Sinusoid("surge", 1.0, 0.0)
    with pytest.raises(ParameterError, match="roll"):
        Sinusoid("roll", 1.0, 5.0)
