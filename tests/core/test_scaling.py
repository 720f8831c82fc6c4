"""Froude scaling (Appendix E, Table 7) of quantities, motions and scenarios
(dualcrane.core.scaling, dualcrane.engine.scaling).

The expected factors are not transcribed from Table 7: they follow from each quantity's SI
dimensions M^a L^b T^c.  Froude similarity keeps g (L T^-2) and the material densities
(M L^-3) unchanged, so L -> lambda, T -> sqrt(lambda), M -> lambda^3 and a quantity scales
by lambda^(3a + b + c/2) (an angle, a ratio of lengths, by 1).  `froude` does this from a
unit written in SI symbols; Table 7's own factors are then checked as a consequence.

Tolerances (measured on x86-64 with the numpy/scipy of pyproject):

* ``MOTION_TOL = 6e-13`` (relative): the exact rescaling of a ShipMotion against the generic
  ScaledMotion wrapper, and spot values against the full-scale motion; round-off, measured
  6.3e-14 (10x).
* ``IK_TOL = 8e-12`` (relative to the largest rate): IK rates of the scaled scenario against
  the Froude image of the full-scale ones, nine weightings; round-off through the
  configurator and the weighted solve, measured worst 7.5e-13 (luff1_off; 10x).
* ``RUN_TOL = 1e-6`` (relative): every metric of a 12 s closed-loop run at 1/32 against the
  Froude image of the full-scale run, both on the adaptive reference engine (rtol 1e-10);
  measured 2.8e-7 (3.6x).
* ``RUN_PAYLOAD_TOL = 1e-11`` (m, at full scale): the payload surge history, same runs;
  measured 3.0e-12 (3.3x) on the closed loop's Radau, whose Newton iterations do not
  scale bit for bit with time (4.5e-14 on DOP853).
* ``DRIVE_RUN_TOL = 6e-8`` (relative) and ``DRIVE_PAYLOAD_TOL = 1.5e-9`` (m, at full scale):
  the same for a 3 s run whose drives stick, slow down, lose bandwidth and hit rate,
  acceleration and position limits, with a W change (issue 15).  The limits' kinks are
  not located by the integrator, so the error depends on where its steps fall, which
  differs between the scales: measured worst metric 2.2e-8 (theta_max) and payload
  4.7e-10 m (2.7x, 3.2x).  Before the reference projected the state at a breakpoint (the
  stuck drive's rate jump left the payload off its velocity constraint for the first step
  of the segment): 4.8e-6 and 6.9e-7 m.
* ``RATE_AT_LIMIT_RTOL = 1e-10``: in the same runs the rate-limited drives reach their limit
  and stay on it; the reference's limit is a continuous band on the command, resolved to
  the integrator's tolerance (Radau, rtol 1e-11): measured up to 2.8e-11 over the limit (the
  value moves with the LU's rounding, e.g. 1 or 2 BLAS threads).
"""

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from dualcrane.experiments import paper

from dualcrane.engine import reference
from dualcrane.core.actuators import Drive
from dualcrane.core.errors import ParameterError
from dualcrane.core.ik import SCHEMES, IKController
from dualcrane.core.scaling import (EXPONENTS, METRIC_KINDS, ScaledMotion, factor, scale_drive, scale_metrics,
                                    scale_motion)
from dualcrane.engine.scaling import scale_scenario
from dualcrane.core.motion.seaway import Jonswap, Seaway, example_rao
from dualcrane.core.motion.sinusoids import ShipMotion, ShipState
from dualcrane.engine.scenario import sinusoids

LAM = 1.0 / 32.0
MOTION_TOL = 6e-13
IK_TOL = 8e-12
RUN_TOL = 1e-6
RUN_PAYLOAD_TOL = 1e-11
DRIVE_RUN_TOL = 6e-8
DRIVE_PAYLOAD_TOL = 1.5e-9
RATE_AT_LIMIT_RTOL = 1e-10

#: (M, L, T) exponents of the SI symbols the units below are written in; rad = m/m
SI_SYMBOLS = {"1": (0, 0, 0), "rad": (0, 0, 0), "kg": (1, 0, 0), "m": (0, 1, 0), "s": (0, 0, 1),
              "N": (1, 1, -2), "J": (1, 2, -2), "W": (1, 2, -3)}

#: the SI unit of each kind of quantity of `scaling.EXPONENTS` (what the quantity is)
SI_UNIT = {"length": "m", "displacement": "m", "time": "s", "velocity": "m/s", "acceleration": "m/s2",
           "angle": "rad", "angular_velocity": "rad/s", "angular_acceleration": "rad/s2", "frequency": "1/s",
           "mass": "kg", "force": "N", "torque": "N.m", "energy": "J", "power": "W", "inertia": "kg.m2",
           "linear_damping": "N.s/m", "rotational_damping": "N.m.s/rad", "dimensionless": "1"}

#: the SI unit of each metric of `metrics.all_metrics` (its definition in Chapters III-VI)
METRIC_UNITS = {"J_l": "m", "J_theta": "m", "J_l_theta": "m", "X_max": "m", "Z_max": "m", "theta_max": "rad",
                "J_rate": "m/s", "J_power": "W", "power_max": "W", "tension_max": "N", "torque_max": "N.m",
                "hoist_rate_max": "m/s", "luff_rate_max": "rad/s"}


def dimensions(unit: str):
    """(M, L, T) exponents of a unit such as 'N.m.s/rad', 'm/s2', 'kg.m2', '1/s'."""
    total = np.zeros(3)
    num, _, den = unit.partition("/")
    for sign, part in ((1, num), (-1, den)):
        for symbol in filter(None, part.split(".")):
            name, power = re.fullmatch(r"(1|[a-zA-Z]+)(\d*)", symbol).groups()
            total += sign * int(power or 1) * np.array(SI_SYMBOLS[name])
    return tuple(total)


def froude(unit: str, lam: float = LAM) -> float:
    """The Froude factor of a quantity in `unit`: L -> lam, T -> sqrt(lam), M -> lam^3."""
    M, L, T = dimensions(unit)
    return lam ** (3 * M + L + T / 2)


def test_exponents_follow_from_the_dimensions():
    assert set(EXPONENTS) == set(SI_UNIT)  # a new kind needs its dimension here
    for kind, unit in SI_UNIT.items():
        assert factor(kind, LAM) == pytest.approx(froude(unit), rel=1e-15), (kind, unit)
    with pytest.raises(Exception, match="unknown kind"):
        factor("colour", LAM)


def test_the_dimensional_argument_gives_table7():
    # Table 7 (Appendix E, lambda = model / full scale): the argument must reproduce it
    sq = math.sqrt(LAM)
    table7 = {"m": LAM, "s": sq, "m/s": sq, "m/s2": 1.0, "rad/s": 1 / sq, "rad/s2": 1 / LAM, "1/s": 1 / sq}
    for unit, f in table7.items():
        assert froude(unit) == pytest.approx(f, rel=1e-15), unit


def test_every_metric_scales_as_its_dimensions():
    assert set(METRIC_KINDS) == set(METRIC_UNITS)
    for key, unit in METRIC_UNITS.items():
        assert factor(METRIC_KINDS[key], LAM) == pytest.approx(froude(unit), rel=1e-15), key
    scaled = scale_metrics({"J_l": 2.0, "tension_max": [3.0, 4.0], "J_power": 5.0, "not_a_metric": 1.0}, LAM)
    assert set(scaled) == {"J_l", "tension_max", "J_power"}
    assert scaled["J_l"] == pytest.approx(2.0 * froude("m"), rel=1e-15)
    assert scaled["J_power"] == pytest.approx(5.0 * froude("W"), rel=1e-15)
    assert scaled["tension_max"] == pytest.approx([3.0 * froude("N"), 4.0 * froude("N")], rel=1e-15)


def test_scaled_ship_motion_exact_and_generic_agree():
    full = ShipMotion(sinusoids((1.0, 8.75), (1.0, 10.0), (5.0, 7.0)), 5.0)
    exact, generic = scale_motion(full, LAM), ScaledMotion(full, LAM)
    assert isinstance(exact, ShipMotion)
    assert exact.ramp_time == pytest.approx(5.0 * froude("s"), rel=MOTION_TOL)
    assert exact.components[0].amplitude == pytest.approx(1.0 * froude("m"), rel=MOTION_TOL)  # Chapter VII: 31.25 mm
    assert exact.components[0].period == pytest.approx(8.75 * froude("s"), rel=MOTION_TOL)
    assert exact.components[2].amplitude == pytest.approx(math.radians(5) * froude("rad"), rel=MOTION_TOL)
    for t in (0.3, 1.1, 2.7, 9.0):
        a, b = exact.evaluate(t), generic.evaluate(t)
        assert np.allclose(list(vars(a).values()), list(vars(b).values()), rtol=MOTION_TOL, atol=1e-15)
    f = full.evaluate(2.7 / froude("s"))
    m = exact.evaluate(2.7)
    for name, unit in (("x", "m"), ("x_dot", "m/s"), ("x_ddot", "m/s2"), ("z_dot", "m/s"), ("theta", "rad"),
                       ("theta_dot", "rad/s"), ("theta_ddot", "rad/s2")):
        assert getattr(m, name) == pytest.approx(froude(unit) * getattr(f, name), rel=MOTION_TOL), name
    # any other motion is wrapped; rescaling composes
    sea = Seaway(Jonswap(2.0, 9.0), example_rao(), seed=2)
    s = scale_motion(scale_motion(sea, 0.5), LAM / 0.5)
    assert isinstance(s, ScaledMotion) and s.lam == pytest.approx(LAM) and s.motion is sea
    assert scale_motion(full, 1.0) is full
    cubic = scale_motion(ShipMotion(full.components, 5.0, "cubic"), LAM)
    assert cubic.ramp_shape == "cubic" and cubic.breakpoints() == pytest.approx((5.0 * froude("s"),))


def _damped(sc):
    """The scenario with payload damping, so that its Froude laws take part."""
    return sc.with_(plant=replace(sc.plant, c_x=2000.0, c_z=1500.0, c_theta=2e5))


def test_scenario_fields():
    sc = _damped(paper.run_scenario("Run24J"))
    ss = scale_scenario(sc, LAM)
    g, gs = sc.geom, ss.geom
    assert ss.name == "Run24J_1to32"
    assert (gs.ds1, gs.Lb1, gs.dp2) == pytest.approx((g.ds1 * froude("m"), g.Lb1 * froude("m"), g.dp2 * froude("m")))
    assert gs.mp == pytest.approx(g.mp * froude("kg")) and gs.Jp == pytest.approx(g.Jp * froude("kg.m2"))
    assert ss.plant.Ib1 == pytest.approx(sc.plant.Ib1 * froude("kg.m2")) and gs.g == g.g * froude("m/s2")
    assert ss.plant.c_x == pytest.approx(sc.plant.c_x * froude("N.s/m"))
    assert ss.plant.c_z == pytest.approx(sc.plant.c_z * froude("N.s/m"))
    assert ss.plant.c_theta == pytest.approx(sc.plant.c_theta * froude("N.m.s/rad"))
    assert ss.height == pytest.approx(sc.height * froude("m")) and ss.rho_I == sc.rho_I
    assert ss.duration == pytest.approx(sc.duration * froude("s"))
    assert ss.output_step == pytest.approx(sc.output_step * froude("s"))
    assert ss.actuator_bandwidth == pytest.approx(sc.actuator_bandwidth * froude("rad/s"))
    assert ss.actuator_damping == sc.actuator_damping
    c, cs = sc.configuration(), ss.configuration()
    assert (cs.beta1, cs.rho_I2) == pytest.approx((c.beta1, c.rho_I2), rel=1e-10)
    assert cs.Lh1 == pytest.approx(c.Lh1 * froude("m"), rel=1e-10)
    assert scale_scenario(sc, 1.0).geom == sc.geom


@pytest.mark.parametrize("W", [s for s in SCHEMES if s != "dynamic_power"] + ["matrix"])
def test_ik_rates_map_exactly_for_every_weighting(W):
    """x = (b1', b2', L1', L2') must map as angular and linear velocities: W is rescaled."""
    sc = paper.run_scenario("Run33").with_(rho_I=math.radians(10), W_scale=(2.0, 1.0, 1.0, 3.0))
    if W == "matrix":
        sc = sc.with_(W=np.array([[4.0, 0.5, 0.1, 0], [0.5, 3.0, 0, 0.2], [0.1, 0, 2.0, 0.3], [0, 0.2, 0.3, 1.0]]))
    else:
        sc = sc.with_(W=W)
    ss = scale_scenario(sc, LAM)
    ship = ShipState(0.3, 0.4, -0.1, -0.2, 0.5, 0.2, 0.03, 0.02, -0.01)
    units = ("m", "m/s", "m/s2", "m", "m/s", "m/s2", "rad", "rad/s", "rad/s2")
    ship_s = ShipState(*(froude(u) * v for u, v in zip(units, vars(ship).values())))
    out = []
    for s, st, k in ((sc, ship, 1.0), (ss, ship_s, froude("m"))):
        c = s.configuration()
        ik = IKController(s.geom, s.weighting(), row3=s.ik_row3)
        pose = (c.x8 + 0.1 * k, c.z8 - 0.05 * k, 0.01)
        out.append(ik.rates(0.0, st, (c.beta1 + 0.01, c.beta2, c.Lh1, c.Lh2 * 1.01), pose)[0])
    want = np.array([froude("rad/s"), froude("rad/s"), froude("m/s"), froude("m/s")]) * np.array(out[0])
    err = np.max(np.abs(np.array(out[1]) - want)) / np.max(np.abs(want))
    assert err < IK_TOL, err


def test_short_closed_loop_run_obeys_the_scaling_laws():
    # 5 s ramp + 7 s (about 0.8 surge periods), with payload damping
    sc = _damped(paper.run_scenario("Run07").with_(duration=12.0))
    ss = scale_scenario(sc, LAM)
    full, model = reference.simulate(sc), reference.simulate(ss)
    assert full.ok and model.ok
    assert len(full["time"]) == len(model["time"]) == 1201
    m, ms = full.metrics(), model.metrics()
    assert set(m) >= set(METRIC_UNITS)
    for key, unit in METRIC_UNITS.items():
        assert np.allclose(ms[key], froude(unit) * np.asarray(m[key]), rtol=RUN_TOL, atol=0), key
    # time histories too: payload surge in model units is lambda times the full-scale one
    dx = (model["payload_x"] - model["payload_x"][0]) / froude("m") - (full["payload_x"] - full["payload_x"][0])
    assert np.max(np.abs(dx)) < RUN_PAYLOAD_TOL, np.max(np.abs(dx))


#: the SI unit of each channel's position (beta1, beta2: rad; Lh1, Lh2: m)
CHANNEL_UNITS = ("rad", "rad", "m", "m")


def _drive_scenario(duration=3.0):
    """Run07's ship with a 1 s cubic ramp and payload damping, and drives doing everything
    issue 15 gives them: luff1 sticks at 1.6 s and W moves off it at 1.8 s, luff2 is rate-
    and acceleration-limited, hoist1 position-limited (0.3 m below its start; it gets
    there) and loses half its bandwidth at 2.6 s, hoist2 rate-limited and runs at 0.7 from
    2.1 s."""
    sc = _damped(paper.run_scenario("Run07").with_(duration=duration))
    sc = sc.with_(ship=replace(sc.ship, ramp_time=1.0, ramp_shape="cubic"))
    L0 = sc.configuration().Lh1
    drives = (Drive(fault_mode="stuck", fault_time=1.6),
              Drive(rate_limit=0.02, acceleration_limit=0.02),
              Drive(position_limits=True, position_min=L0 - 0.3, position_max=L0 + 0.5, position_limit_time=0.1,
                    fault_mode="bandwidth", fault_time=2.6, fault_factor=0.5),
              Drive(rate_limit=0.6, fault_mode="slow", fault_time=2.1, fault_factor=0.7))
    return sc.with_(drives=drives, W_changes=((1.8, "luff1_off"),))


def test_drive_limits_and_faults_scale_as_their_dimensions():
    d = Drive(bandwidth=300.0, damping=0.9, rate_limit=0.4, acceleration_limit=2.0, position_limits=True,
              position_min=-1.5, position_max=2.5, position_limit_time=0.2, fault_mode="slow", fault_time=30.0,
              fault_factor=0.3)
    for unit in ("rad", "m"):
        s = scale_drive(d, LAM, {"rad": "angle", "m": "length"}[unit])
        assert s.position_min == pytest.approx(d.position_min * froude(unit), rel=1e-15)
        assert s.position_max == pytest.approx(d.position_max * froude(unit), rel=1e-15)
        assert s.rate_limit == pytest.approx(d.rate_limit * froude(f"{unit}/s"), rel=1e-15)
        assert s.acceleration_limit == pytest.approx(d.acceleration_limit * froude(f"{unit}/s2"), rel=1e-15)
        assert s.bandwidth == pytest.approx(d.bandwidth * froude("rad/s"), rel=1e-15)
        assert s.fault_time == pytest.approx(d.fault_time * froude("s"), rel=1e-15)
        assert s.position_limit_time == pytest.approx(d.position_limit_time * froude("s"), rel=1e-15)
        assert (s.damping, s.fault_factor, s.fault_mode, s.position_limits) == (0.9, 0.3, "slow", True)
    with pytest.raises(ParameterError, match="length or angle"):
        scale_drive(d, LAM, "mass")
    # in a scenario: luffs as angles, hoists as lengths; the IK's rate limits as the channels' rates
    sc = _drive_scenario().with_(ik_rate_limits=(0.03, 0.0, 0.5, 0.7))
    ss = scale_scenario(sc, LAM)
    for d0, d1, unit in zip(sc.drives, ss.drives, CHANNEL_UNITS):
        assert d1 == scale_drive(d0, LAM, {"rad": "angle", "m": "length"}[unit])
    assert ss.actuator_bandwidth == ss.drives[0].bandwidth == pytest.approx(sc.actuator_bandwidth * froude("rad/s"))
    assert ss.ik_rate_limits == pytest.approx([r * froude(f"{u}/s") for r, u in zip(sc.ik_rate_limits, CHANNEL_UNITS)],
                                              rel=1e-15)
    # the W change: its time x sqrt(lambda), its weighting D^-1 W D^-1 as the initial one's (`_scaled_weighting`)
    (t0, W0), = sc.W_changes
    (t1, W1), = ss.W_changes
    assert t1 == pytest.approx(t0 * froude("s"), rel=1e-15)
    d_inv = np.array([froude("rad/s"), froude("rad/s"), froude("m/s"), froude("m/s")]) ** -1
    for a, b in ((sc.weighting(W=W0), ss.weighting(W=W1)), (sc.weighting(), ss.weighting())):
        want = a * np.outer(d_inv, d_inv)
        assert np.allclose(b / want[0, 0], want / want[0, 0], rtol=1e-14, atol=0)  # up to a constant


def test_short_closed_loop_run_with_drive_limits_and_faults_obeys_the_scaling_laws():
    sc = _drive_scenario()
    ss = scale_scenario(sc, LAM)
    full, model = reference.simulate(sc), reference.simulate(ss)
    assert full.error is None and model.error is None, (full.error, model.error)
    assert len(full["time"]) == len(model["time"]) == 301
    m, ms = full.metrics(), model.metrics()
    for key, unit in METRIC_UNITS.items():
        assert np.allclose(ms[key], froude(unit) * np.asarray(m[key]), rtol=DRIVE_RUN_TOL, atol=0), key
    dx = (model["payload_x"] - model["payload_x"][0]) / froude("m") - (full["payload_x"] - full["payload_x"][0])
    assert np.max(np.abs(dx)) < DRIVE_PAYLOAD_TOL, np.max(np.abs(dx))
    # the drives did what they were told at both scales, at the Froude image of each time and limit
    for run, s in ((full, sc), (model, ss)):
        t = run["time"]
        stuck = t >= s.drives[0].fault_time - 1e-12  # the sample at a breakpoint is the left limit: rate 0 after it
        assert np.all(run["beta1"][stuck] == run["beta1"][stuck][0]) and np.all(run["beta1_dot"][stuck][1:] == 0.0)
        assert np.max(np.abs(run["beta1_dot"][~stuck])) > 0.0
        # the limits bind and hold: rates at their limit to 1e-12 relative (measured 0 and 9.9e-13), hoist1
        # within 1.7e-8 relative of position_min (it approaches it exponentially, position_limit_time 0.1 s)
        assert np.max(np.abs(run["beta2_dot"])) == pytest.approx(s.drives[1].rate_limit, rel=RATE_AT_LIMIT_RTOL)
        assert np.max(np.abs(run["Lh2_dot"])) == pytest.approx(s.drives[3].rate_limit, rel=RATE_AT_LIMIT_RTOL)
        assert np.min(run["Lh1"]) == pytest.approx(s.drives[2].position_min, rel=5e-8)
