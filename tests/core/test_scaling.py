"""Froude scaling (Table 7) of quantities, motions and scenarios (dualcrane.core.scaling)."""

import math

import numpy as np
import pytest

from dualcrane.experiments import paper

from dualcrane.engine import reference
from dualcrane.core.ik import SCHEMES, IKController
from dualcrane.core.scaling import EXPONENTS, ScaledMotion, factor, scale_metrics, scale_motion
from dualcrane.engine.scaling import scale_scenario
from dualcrane.core.motion.seaway import Jonswap, Seaway, example_rao
from dualcrane.core.motion.sinusoids import ShipMotion, ShipState
from dualcrane.engine.scenario import sinusoids

LAM = 1.0 / 32.0


def test_table7_factors():
    sq = math.sqrt(LAM)
    table7 = {"length": LAM, "time": sq, "displacement": LAM, "velocity": sq, "acceleration": 1.0,
              "angular_velocity": 1 / sq, "angular_acceleration": 1 / LAM, "frequency": 1 / sq}
    for kind, f in table7.items():
        assert factor(kind, LAM) == pytest.approx(f, rel=1e-14)
    derived = {"angle": 1.0, "mass": LAM ** 3, "force": LAM ** 3, "torque": LAM ** 4, "power": LAM ** 3.5,
               "inertia": LAM ** 5}
    for kind, f in derived.items():
        assert factor(kind, LAM) == pytest.approx(f, rel=1e-14)
    assert set(table7) | set(derived) <= set(EXPONENTS)
    with pytest.raises(Exception, match="unknown kind"):
        factor("colour", LAM)


def test_scaled_ship_motion_exact_and_generic_agree():
    full = ShipMotion(sinusoids((1.0, 8.75), (1.0, 10.0), (5.0, 7.0)), 5.0)
    exact, generic = scale_motion(full, LAM), ScaledMotion(full, LAM)
    assert isinstance(exact, ShipMotion) and exact.ramp_time == pytest.approx(5.0 * math.sqrt(LAM))
    assert exact.components[0].amplitude == pytest.approx(1 / 32)  # Chapter VII: 31.25 mm
    assert exact.components[0].period == pytest.approx(8.75 / math.sqrt(32))
    assert exact.components[2].amplitude == pytest.approx(math.radians(5))  # angles unchanged
    for t in (0.3, 1.1, 2.7, 9.0):
        a, b = exact.evaluate(t), generic.evaluate(t)
        assert np.allclose(list(vars(a).values()), list(vars(b).values()), rtol=1e-12, atol=1e-15)
    f = full.evaluate(2.7 / math.sqrt(LAM))
    m = exact.evaluate(2.7)
    assert m.x_dot == pytest.approx(math.sqrt(LAM) * f.x_dot) and m.x_ddot == pytest.approx(f.x_ddot)
    assert m.theta_ddot == pytest.approx(f.theta_ddot / LAM)
    # any other motion is wrapped; rescaling composes
    sea = Seaway(Jonswap(2.0, 9.0), example_rao(), seed=2)
    s = scale_motion(scale_motion(sea, 0.5), LAM / 0.5)
    assert isinstance(s, ScaledMotion) and s.lam == pytest.approx(LAM) and s.motion is sea
    assert scale_motion(full, 1.0) is full


def test_scenario_fields():
    sc = paper.run_scenario("Run24J")
    ss = scale_scenario(sc, LAM)
    g, gs = sc.geom, ss.geom
    assert ss.name == "Run24J_1to32"
    assert (gs.ds1, gs.Lb1, gs.dp2) == pytest.approx((g.ds1 * LAM, g.Lb1 * LAM, g.dp2 * LAM))
    assert gs.mp == pytest.approx(g.mp * LAM ** 3) and gs.Jp == pytest.approx(g.Jp * LAM ** 5)
    assert ss.plant.Ib1 == pytest.approx(sc.plant.Ib1 * LAM ** 5) and gs.g == g.g
    assert ss.height == pytest.approx(sc.height * LAM) and ss.rho_I == sc.rho_I
    assert ss.duration == pytest.approx(sc.duration * math.sqrt(LAM))
    assert ss.actuator_bandwidth == pytest.approx(sc.actuator_bandwidth / math.sqrt(LAM))
    assert ss.actuator_damping == sc.actuator_damping
    c, cs = sc.configuration(), ss.configuration()
    assert (cs.beta1, cs.rho_I2) == pytest.approx((c.beta1, c.rho_I2), rel=1e-10)
    assert cs.Lh1 == pytest.approx(c.Lh1 * LAM, rel=1e-10)
    assert scale_scenario(sc, 1.0).geom == sc.geom


@pytest.mark.parametrize("W", [s for s in SCHEMES if s != "dynamic_power"] + ["matrix"])
def test_ik_rates_map_exactly_for_every_weighting(W):
    """x = (b1', b2', L1', L2') must map as (l^-1/2, l^-1/2, l^1/2, l^1/2): W is rescaled."""
    sc = paper.run_scenario("Run33").with_(rho_I=math.radians(10), W_scale=(2.0, 1.0, 1.0, 3.0))
    if W == "matrix":
        sc = sc.with_(W=np.array([[4.0, 0.5, 0.1, 0], [0.5, 3.0, 0, 0.2], [0.1, 0, 2.0, 0.3], [0, 0.2, 0.3, 1.0]]))
    else:
        sc = sc.with_(W=W)
    ss = scale_scenario(sc, LAM)
    ship = ShipState(0.3, 0.4, -0.1, -0.2, 0.5, 0.2, 0.03, 0.02, -0.01)
    sq = math.sqrt(LAM)
    ship_s = ShipState(LAM * ship.x, sq * ship.x_dot, ship.x_ddot, LAM * ship.z, sq * ship.z_dot, ship.z_ddot,
                       ship.theta, ship.theta_dot / sq, ship.theta_ddot / LAM)
    out = []
    for s, st, k in ((sc, ship, 1.0), (ss, ship_s, LAM)):
        c = s.configuration()
        ik = IKController(s.geom, s.weighting(), row3=s.ik_row3)
        pose = (c.x8 + 0.1 * k, c.z8 - 0.05 * k, 0.01)
        out.append(ik.rates(0.0, st, (c.beta1 + 0.01, c.beta2, c.Lh1, c.Lh2 * 1.01), pose)[0])
    D = np.array([1 / sq, 1 / sq, sq, sq])
    assert np.allclose(out[1], D * np.array(out[0]), rtol=1e-9, atol=1e-14)


def test_short_closed_loop_run_obeys_the_scaling_laws():
    sc = paper.run_scenario("Run07").with_(duration=12.0)  # 5 s ramp + 7 s (about 0.8 surge periods)
    ss = scale_scenario(sc, LAM)
    full, model = reference.simulate(sc), reference.simulate(ss)
    assert full.ok and model.ok
    assert len(full["time"]) == len(model["time"]) == 1201
    m, ms = full.metrics(), model.metrics()
    expected = scale_metrics(m, LAM)
    assert set(expected) >= {"J_l_theta", "J_rate", "J_power", "tension_max", "torque_max"}
    for key, v in expected.items():
        assert np.allclose(ms[key], v, rtol=1e-5, atol=0), key
    # spot checks of the laws themselves
    assert ms["J_l_theta"] == pytest.approx(LAM * m["J_l_theta"], rel=1e-5)
    assert ms["J_rate"] == pytest.approx(math.sqrt(LAM) * m["J_rate"], rel=1e-5)
    assert ms["tension_max"][0] == pytest.approx(LAM ** 3 * m["tension_max"][0], rel=1e-5)
    assert ms["J_power"] == pytest.approx(LAM ** 3.5 * m["J_power"], rel=1e-5)
    # time histories too: payload surge in model units is lambda times the full-scale one
    assert np.allclose(model["payload_x"] - model["payload_x"][0], LAM * (full["payload_x"] - full["payload_x"][0]),
                       rtol=0, atol=1e-9 * LAM)
