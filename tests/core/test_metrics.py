"""Metrics of Chapters III-VI on signals with known integrals.

Every expected value is computed here independently of `dualcrane.core.metrics`: closed-form
means of |sin| over whole periods, an adaptive quadrature (scipy.integrate.quad) of the
ship's pitch written out from its definition, or the dissertation's own numbers (the input
calibration values of Section VI.A).
No expected value is a previous output of ours.

Tolerances (measured on x86-64 with the numpy/scipy of pyproject):

* ``EULER_TOL = 1e-7`` (relative): the left-point Euler sum (dt = 1 ms) of |A sin| over whole
  periods against its integral 2A/pi; measured 3.3e-8, which is the rule's own error
  (pi dt / T)^2 / 3 at T = 10 s (3x).
* ``PITCH_TOL = 1e-5`` (relative): the input calibration of a 5 deg / 12 s pitch (100 s,
  10 ms samples) against the quadrature of its integral with the Euler-Maclaurin end
  correction -dt/2 (f(T) - f(0)); measured 2.3e-6, the O(dt^2) error of the kinks of |theta|
  (4.4x).
* ``PAPER_DIGITS = 5e-5`` (m): the half unit in the last digit of Section VI.A's 0.6207 m
  (heave); measured 2.2e-6 m.
* ``COMBINED_TOL = 5e-3`` (relative): Section VI.A's combined value 0.9412 m; measured -0.23 %,
  the linear part of the motion only, as the validation report explains (2.2x).
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from dualcrane.core import metrics
from dualcrane.core.geometry import CraneGeometry
from dualcrane.experiments.paper import calibration_values
from dualcrane.experiments.paper_data import CALIBRATION

EULER_TOL = 1e-7
PITCH_TOL = 1e-5
PAPER_DIGITS = 5e-5
COMBINED_TOL = 5e-3

T = np.arange(0.0, 100.0 + 1e-9, 0.001)
W = 2 * math.pi / 10.0  # ten full periods in 100 s
S = np.sin(W * T)
MEAN_ABS_SIN = 2 / math.pi  # over whole periods


def test_displacement_metrics_are_relative_to_the_first_sample():
    # x = 3 + A sin, z = -7 + A cos: relative to the start x~ = A sin, z~ = A (cos - 1), so
    # |(x~, z~)| = A sqrt(2 - 2 cos) = 2 A |sin(W t / 2)|, whose mean over whole periods is 4A/pi;
    # theta = 0.1 + B sin with the 24 m lever: mean |24 B sin| = 24 B 2/pi
    A, B = 0.5, 0.02
    m = metrics.displacement_metrics(T, 3.0 + A * S, -7.0 + A * np.cos(W * T), 0.1 + B * S, 24.0)
    assert m["J_l"] == pytest.approx(4 * A / math.pi, rel=EULER_TOL)
    assert m["J_theta"] == pytest.approx(24 * B * MEAN_ABS_SIN, rel=EULER_TOL)
    assert m["X_max"] == pytest.approx(A, rel=1e-15) and m["Z_max"] == pytest.approx(2 * A, rel=1e-15)
    assert m["theta_max"] == pytest.approx(B, rel=1e-14)


def test_j_l_theta_adds_the_rotation_in_quadrature():
    # x = A sin and L theta = A sin: sqrt(x^2 + (L theta)^2) = sqrt(2) A |sin|, whose mean over
    # whole periods is sqrt(2) 2A/pi (the "+" that the printed J_l+theta misses,
    # docs/errata.md#e16; without it the product term z^2 (L theta)^2 would vanish here,
    # since z = 0)
    A = 0.3
    m = metrics.displacement_metrics(T, A * S, np.zeros_like(T), A / 24.0 * S, 24.0)
    assert m["J_l_theta"] == pytest.approx(math.sqrt(2) * A * MEAN_ABS_SIN, rel=EULER_TOL)
    assert m["J_theta"] == pytest.approx(A * MEAN_ABS_SIN, rel=EULER_TOL)
    assert m["J_l"] == pytest.approx(A * MEAN_ABS_SIN, rel=EULER_TOL)


def test_rate_and_power_metrics():
    # Eq. IV.13 with every rate in phase: sqrt((30 b)^2 + (40 b)^2 + L1'^2 + L2'^2) = sqrt(0.45) |sin|
    b = 0.01 * S
    Jr = metrics.rate_metric(T, b, b, 0.2 * S, -0.4 * S, 30.0, 40.0)
    assert Jr == pytest.approx(math.sqrt(0.3 ** 2 + 0.4 ** 2 + 0.2 ** 2 + 0.4 ** 2) * MEAN_ABS_SIN, rel=EULER_TOL)
    assert metrics.power_metric(T, -1000.0 * S) == pytest.approx(1000.0 * MEAN_ABS_SIN, rel=EULER_TOL)


def test_all_metrics_reads_every_column():
    n = len(T)
    series = {"time": T, "payload_x": 0.5 * S, "payload_z": np.zeros(n), "payload_theta": np.zeros(n),
              "beta1_dot": 0.01 * S, "beta2_dot": np.zeros(n), "Lh1_dot": np.zeros(n), "Lh2_dot": -0.25 * S,
              "F1": 9810.0 + 500.0 * S, "F2": 9810.0 - 700.0 * S, "tau1": -3e5 * S, "tau2": 2e5 * S,
              "power": 4000.0 * S}
    m = metrics.all_metrics(series, 30.0, 40.0, 24.0)
    assert m["J_l_theta"] == pytest.approx(0.5 * MEAN_ABS_SIN, rel=EULER_TOL)
    assert m["J_rate"] == pytest.approx(math.hypot(0.3, 0.25) * MEAN_ABS_SIN, rel=EULER_TOL)
    assert m["J_power"] == pytest.approx(4000.0 * MEAN_ABS_SIN, rel=EULER_TOL)
    # the maxima: sin reaches +-1 on the 1 ms grid (t = 2.5 s, 7.5 s, ...)
    assert m["tension_max"] == pytest.approx([10310.0, 10510.0], rel=1e-15)
    assert m["torque_max"] == pytest.approx([3e5, 2e5], rel=1e-15)
    assert m["hoist_rate_max"] == pytest.approx([0.0, 0.25], rel=1e-15)
    assert m["luff_rate_max"] == pytest.approx([0.01, 0.0], rel=1e-15)
    assert m["power_max"] == pytest.approx(4000.0, rel=1e-15)


def _ramp(u):
    """The C2 quintic smoothstep 10u^3 - 15u^4 + 6u^5 of the ship motion's ramp-in."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def test_input_calibration_of_a_pitch_against_its_integral():
    # the third input of Section VI.A, 5 deg at 12 s after a 5 s ramp (100 s, 10 ms
    # samples): the text's value is a double degree-to-radian conversion
    # (docs/errata.md#e22), so the reference is the integral
    # (1/100) int_0^100 L_p |r(t/5) 5 deg sin(2 pi t / 12)| dt, split at its kinks
    L = CraneGeometry().payload_length
    amp = math.radians(5.0)

    def f(t):
        return L * abs(_ramp(t / 5.0) * amp * math.sin(2 * math.pi * t / 12.0))

    cuts = sorted({0.0, 5.0, 100.0, *(6.0 * k for k in range(1, 17))})
    integral = sum(quad(f, a, b, epsabs=1e-13, epsrel=1e-13, limit=200)[0] for a, b in zip(cuts[:-1], cuts[1:]))
    dt = 0.01
    euler = (integral - 0.5 * dt * (f(100.0) - f(0.0))) / 100.0
    assert calibration_values()["pitch"] == pytest.approx(euler, rel=PITCH_TOL)


def test_input_calibration_values_of_l1486():
    # the closed-loop heave and combined inputs against the dissertation's printed values
    cal = calibration_values()
    assert cal["heave"] == pytest.approx(CALIBRATION["heave"], abs=PAPER_DIGITS)
    assert cal["combined"] == pytest.approx(CALIBRATION["combined"], rel=COMBINED_TOL)
