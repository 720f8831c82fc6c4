"""Payload plant (Chapter II): analytic checks of the 5x5 solve and the integration."""

import math

import numpy as np
import pytest

from dualcrane.core import plant
from dualcrane.core.errors import SlackCableError
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.configurator import configure
from dualcrane.core.plant import PlantParams, PlantSimulator
from dualcrane.engine.reference import simulate
from dualcrane.engine.scenario import Scenario
from dualcrane.core.motion.sinusoids import ShipMotion, ShipState, Sinusoid

GEOM = CraneGeometry()
STILL = ShipState()


def _crane(c):
    return (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.0, 0.0, c.Lh2, 0.0, 0.0)


@pytest.mark.parametrize("rho_deg", [0.0, 10.0, -15.0, 35.0])
def test_static_tension_symmetric(rho_deg):
    c = configure(GEOM, 5.0, 0.0, math.radians(rho_deg))
    y = (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0)
    xdd, zdd, thdd, F1, F2 = plant.solve(PlantParams(GEOM), y, STILL, _crane(c))
    expected = GEOM.mp * GEOM.g / (2.0 * math.cos(math.radians(rho_deg)))
    # a round-off-level solve of O(1e4) N: 1e-9 relative
    assert F1 == pytest.approx(expected, rel=1e-9) and F2 == pytest.approx(expected, rel=1e-9)
    assert max(abs(xdd), abs(zdd), abs(thdd)) < 1e-9


def test_gravity_is_in_the_force_balance():
    # ERRATA.md: Eq. II.28 omits gravity; with it the table's static 9.81 kN per cable follows
    c = configure(GEOM, 5.0, 0.0, 0.0)
    F1 = plant.solve(PlantParams(GEOM), (c.x8, c.z8, 0, 0, 0, 0), STILL, _crane(c))[3]
    assert F1 / 1e3 == pytest.approx(9.81, abs=1e-9)


def _displaced(c, dx):
    y = (c.x8 + dx, c.z8, c.theta_p, 0.0, 0.0, 0.0)
    return plant.project(GEOM, y, STILL, _crane(c))


def _zero_crossing_period(t, x):
    s = np.sign(x - np.mean(x))
    idx = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
    tc = t[idx] - (x[idx] - np.mean(x)) * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return np.mean(np.diff(tc))


def test_small_oscillation_period_is_the_simple_pendulum():
    # rho = 0: both cables parallel (19 m), the payload translates without rotating,
    # exactly a simple pendulum of length Lh: T = 2 pi sqrt(L/g) (amplitude correction
    # theta0^2/16 ~ 1e-8 at 2 mm / 19 m).
    c = configure(GEOM, 5.0, 0.0, 0.0)
    sc = Scenario(height=5.0, duration=60.0, output_step=0.001)
    y0 = _displaced(c, 0.002)
    model_result = _free_run(sc, y0)
    T = _zero_crossing_period(model_result["time"], model_result["payload_x"])
    assert T == pytest.approx(2 * math.pi * math.sqrt(19.0 / GEOM.g), rel=1e-6)
    assert np.max(np.abs(model_result["payload_theta"])) < 1e-12


def _free_run(sc, y0):
    """Reference run from a given initial payload state (cranes and ship still)."""
    from dualcrane.engine import reference
    model = reference.OpenLoopModel(sc)
    model.y0 = np.array(y0)
    orig = reference.build_model
    reference.build_model = lambda s, crane_fn=None: model
    try:
        res = simulate(sc)
    finally:
        reference.build_model = orig
    assert res.ok, res.error
    return res


def test_energy_is_conserved_without_damping():
    # rho = 10 deg couples swing and rotation; no damping, still ship and cranes
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sc = Scenario(height=5.0, rho_I=math.radians(10), duration=100.0, output_step=0.05)
    res = _free_run(sc, _displaced(c, 0.5))
    E = np.array([plant.energy(GEOM, (res["payload_x"][k], res["payload_z"][k], res["payload_theta"][k],
                                      res["payload_x_dot"][k], res["payload_z_dot"][k], res["payload_theta_dot"][k]))
                  for k in range(len(res["time"]))])
    E_eq = plant.energy(GEOM, (c.x8, c.z8, 0, 0, 0, 0))
    # relative to the energy of the oscillation itself (stricter than relative to |E|)
    assert np.max(np.abs(E - E[0])) / (E[0] - E_eq) < 1e-8
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-8


def test_cable_lengths_do_not_drift_over_1000_s():
    sc = Scenario(height=5.0, rho_I=math.radians(20), duration=1000.0, output_step=0.05,
                  ship=ShipMotion((Sinusoid("surge", 0.1, 8.05),), 3.0))
    res = simulate(sc)
    assert res.ok
    assert np.max(np.abs(res["residual1"])) < 1e-9 and np.max(np.abs(res["residual2"])) < 1e-9


def test_slack_cable_stops_the_run_and_keeps_the_rows():
    # heave 4 m at 2 s: peak ship acceleration 39 m/s^2 > g, so the cables go slack
    sc = Scenario(height=5.0, duration=30.0, ship=ShipMotion((Sinusoid("heave", 4.0, 2.0),), 5.0))
    res = simulate(sc)
    assert isinstance(res.error, SlackCableError)
    assert res.error.cable in (1, 2) and 0.0 < res.error.time < 30.0
    assert f"t={res.error.time:.6f} s" in str(res.error) and f"cable {res.error.cable}" in str(res.error)
    t = res["time"]
    assert len(t) > 10 and t[-1] <= res.error.time and np.all(res["F1"] > 0) and np.all(res["F2"] > 0)


def test_stepped_plant_matches_monolithic_under_prescribed_crane_motion():
    # cranes move with quadratic-in-time profiles, which the Taylor extrapolation of the
    # stepped plant reproduces exactly; the ship holds still.  Both integrate the same ODE
    # with tight tolerances, so they agree to integration accuracy.
    c = configure(GEOM, 5.0, 0.0, math.radians(10))

    def crane_fn(t):
        return (c.beta1 + 0.01 * t * t, 0.02 * t, 0.02, c.beta2 - 0.004 * t * t, -0.008 * t, -0.008,
                c.Lh1 + 0.02 * t * t, 0.04 * t, 0.04, c.Lh2, 0.0, 0.0)

    sc = Scenario(height=5.0, rho_I=math.radians(10), duration=5.0, output_step=0.01)
    ref = simulate(sc, crane_fn=crane_fn)
    sim = PlantSimulator(PlantParams(GEOM), (c.x8, c.z8, c.theta_p, 0, 0, 0))
    for k in range(500):
        t = k * 0.01
        sim.step(t, 0.01, STILL, crane_fn(t))
    assert sim.y[:3] == pytest.approx((ref["payload_x"][-1], ref["payload_z"][-1], ref["payload_theta"][-1]), abs=1e-8)
