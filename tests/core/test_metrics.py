"""Metrics of Chapters III-VI on signals with known integrals."""

import math

import numpy as np
import pytest

from dualcrane.core import metrics
from dualcrane.experiments.paper import calibration_values
from dualcrane.experiments.paper_data import CALIBRATION

T = np.arange(0.0, 100.0 + 1e-9, 0.001)
W = 2 * math.pi / 10.0  # ten full periods in 100 s


def test_displacement_metrics_of_a_sinusoid():
    # mean |A sin| over whole periods = 2A/pi; Euler sum error ~ dt = 1e-3 relative
    x = 0.5 * np.sin(W * T)
    m = metrics.displacement_metrics(T, x, np.zeros_like(T), np.zeros_like(T), 24.0)
    assert m["J_l"] == pytest.approx(2 * 0.5 / math.pi, rel=1e-4)
    assert m["J_theta"] == 0.0 and m["J_l_theta"] == m["J_l"]
    assert m["X_max"] == pytest.approx(0.5, rel=1e-6)


def test_j_l_theta_adds_the_rotation_in_quadrature():
    # x = A sin and L theta = A sin: sqrt(x^2 + (L theta)^2) = sqrt(2) A |sin|, whose mean over
    # whole periods is sqrt(2) 2A/pi (the "+" that L642 misses; without it the product term
    # z^2 (L theta)^2 would vanish here, since z = 0)
    A = 0.3
    x, th = A * np.sin(W * T), A / 24.0 * np.sin(W * T)
    m = metrics.displacement_metrics(T, x, np.zeros_like(T), th, 24.0)
    assert m["J_l_theta"] == pytest.approx(math.sqrt(2) * 2 * A / math.pi, rel=1e-4)
    assert m["J_theta"] == pytest.approx(2 * A / math.pi, rel=1e-4)


def test_rate_and_power_metrics():
    b = 0.01 * np.sin(W * T)
    Jr = metrics.rate_metric(T, b, b, np.zeros_like(T), np.zeros_like(T), 30.0, 40.0)
    assert Jr == pytest.approx(50.0 * 0.01 * 2 / math.pi, rel=1e-4)  # sqrt(30^2 + 40^2) = 50
    assert metrics.power_metric(T, -1000.0 * np.sin(W * T)) == pytest.approx(2000 / math.pi, rel=1e-4)


def test_input_calibration_values_of_l1486():
    # the closed-loop heave and combined inputs: "within 1 %" (issue); the pitch value of the
    # text is a double degree-to-radian conversion (ERRATA.md): ~1.30 m instead of 0.0227 m
    cal = calibration_values()
    assert cal["heave"] == pytest.approx(CALIBRATION["heave"], rel=0.01)
    assert cal["combined"] == pytest.approx(CALIBRATION["combined"], rel=0.01)
    assert cal["pitch"] == pytest.approx(1.30, rel=0.01)
