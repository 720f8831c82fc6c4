"""Payload plant (Chapter II): analytic checks of the 5x5 solve and the integration.

Tolerances are named below with the error measured on x86-64 (numpy/scipy of pyproject);
round-off-level ones sit at about 10x the measured error, integration-error ones at 3-5x.
"""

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

#: static 5x5 solve against m g / (2 cos rho): measured 3.7e-16 relative (tension), 2.7e-15
#: m/s^2 (residual accelerations)
STATIC_REL, STATIC_ACC = 4e-15, 3e-14
#: small-oscillation period against 2 pi sqrt(L/g) (1 + theta0^2/16), 1 ms samples:
#: measured 3.0e-11 relative (the amplitude term itself is 6.9e-10)
PERIOD_TOL = 1e-10
#: energy drift of the undamped free run (100 s) relative to the oscillation energy:
#: measured 5.6e-10
ENERGY_TOL = 2e-9
#: cable-length residuals over 1000 s (projection tolerance 1e-13 m): measured 9.9e-14 m
DRIFT_TOL = 3e-13
#: stepped plant (the FMU's PlantSimulator: one RK4 step per 0.01 s, the native plant's
#: integrator) against the monolithic reference (adaptive DOP853), 5 s: measured 3.9e-11 m
#: (1.05e-13 m when the stepped plant was itself DOP853)
STEPPED_TOL = 1.2e-10
#: decay rate of the damped free swing against its small-oscillation value: measured
#: 2.3e-9 (decrement, c_x), 1.9e-10 (damped period), 9.5e-11 (c_theta), 1.3e-9 (c_x and c_theta)
DECAY_TOL = 1e-8


def _crane(c):
    return (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.0, 0.0, c.Lh2, 0.0, 0.0)


@pytest.mark.parametrize("rho_deg", [0.0, 10.0, -15.0, 35.0])
def test_static_tension_symmetric(rho_deg):
    c = configure(GEOM, 5.0, 0.0, math.radians(rho_deg))
    y = (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0)
    xdd, zdd, thdd, F1, F2 = plant.solve(PlantParams(GEOM), y, STILL, _crane(c))
    expected = GEOM.mp * GEOM.g / (2.0 * math.cos(math.radians(rho_deg)))
    assert F1 == pytest.approx(expected, rel=STATIC_REL) and F2 == pytest.approx(expected, rel=STATIC_REL)
    assert max(abs(xdd), abs(zdd), abs(thdd)) < STATIC_ACC


def test_gravity_is_in_the_force_balance():
    # Eq. II.28 omits gravity (docs/errata.md#e6); with it the table's static 9.81 kN per
    # cable follows
    c = configure(GEOM, 5.0, 0.0, 0.0)
    F1 = plant.solve(PlantParams(GEOM), (c.x8, c.z8, 0, 0, 0, 0), STILL, _crane(c))[3]
    assert F1 / 1e3 == pytest.approx(9.81, rel=STATIC_REL)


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
    # exactly a simple pendulum of length Lh: T = 2 pi sqrt(L/g) (1 + theta0^2/16 + ...),
    # the amplitude term 7e-10 at 2 mm / 19 m, the next one ~1e-19.
    c = configure(GEOM, 5.0, 0.0, 0.0)
    sc = Scenario(height=5.0, duration=60.0, output_step=0.001)
    y0 = _displaced(c, 0.002)
    model_result = _free_run(sc, y0)
    T = _zero_crossing_period(model_result["time"], model_result["payload_x"])
    theta0 = math.asin((y0[0] - c.x8) / c.Lh1)
    T_exact = 2 * math.pi * math.sqrt(c.Lh1 / GEOM.g) * (1 + theta0 ** 2 / 16)
    assert c.Lh1 == pytest.approx(19.0, rel=1e-12)
    assert T == pytest.approx(T_exact, rel=PERIOD_TOL)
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
    # relative to the energy of the oscillation itself (112 J; |E| is 6.4e5 J)
    assert np.max(np.abs(E - E[0])) / (E[0] - E_eq) < ENERGY_TOL


def test_cable_lengths_do_not_drift_over_1000_s():
    sc = Scenario(height=5.0, rho_I=math.radians(20), duration=1000.0, output_step=0.05,
                  ship=ShipMotion((Sinusoid("surge", 0.1, 8.05),), 3.0))
    res = simulate(sc)
    assert res.ok
    assert np.max(np.abs(res["residual1"])) < DRIFT_TOL and np.max(np.abs(res["residual2"])) < DRIFT_TOL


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
    assert sim.y[:3] == pytest.approx((ref["payload_x"][-1], ref["payload_z"][-1], ref["payload_theta"][-1]),
                                      abs=STEPPED_TOL)


# --- payload damping (PlantParams.c_x, c_z, c_theta) -------------------------------------------
def _peaks(t, x):
    """Times and values of the local maxima of a sampled signal (parabola through 3 samples)."""
    i = np.where((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1
    y0, y1, y2 = x[i - 1], x[i], x[i + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return t[i] + d * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * d


def _damped_swing(c, rho_deg, **damping):
    """60 s free swing from 2 mm off the equilibrium c: (peak times, peak values) of x8 - x8_eq."""
    sc = Scenario(plant=PlantParams(GEOM, **damping), height=5.0, rho_I=math.radians(rho_deg), duration=60.0,
                  output_step=0.01)
    res = _free_run(sc, _displaced(c, 0.002))
    return _peaks(np.asarray(res["time"]), np.asarray(res["payload_x"]) - c.x8)


def test_damped_pendulum_decays_at_the_analytic_rate():
    # rho = 0: the simple pendulum of the period test with a viscous force -c_x x8' on the
    # payload, m L phi'' + c_x L phi' + m g phi = 0: zeta = c_x / (2 m omega), omega = sqrt(g/L),
    # logarithmic decrement delta = ln(x_k / x_k+1) = 2 pi zeta / sqrt(1 - zeta^2), damped
    # period 2 pi / (omega sqrt(1 - zeta^2)).
    c = configure(GEOM, 5.0, 0.0, 0.0)
    omega = math.sqrt(GEOM.g / c.Lh1)
    zeta = 0.02
    tp, xp = _damped_swing(c, 0.0, c_x=2 * GEOM.mp * omega * zeta)
    assert len(xp) >= 6
    delta = np.mean(np.log(xp[:-1] / xp[1:]))
    assert delta == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rel=DECAY_TOL)
    assert np.mean(np.diff(tp)) == pytest.approx(2 * math.pi / (omega * math.sqrt(1 - zeta ** 2)), rel=DECAY_TOL)


def _swing_mode(c):
    """The payload's one degree of freedom at rest in c: the null vector v = (dx8, dz8,
    dtheta_p) of the two cable-length constraints |tip_i - end_i| = Lh_i, from the rig
    geometry alone (jib tips from beta, payload ends at +-dp along the payload)."""
    g, th = GEOM, c.theta_p
    ends = ((c.x8 + g.dp1 * math.cos(th), c.z8 - g.dp1 * math.sin(th)),
            (c.x8 - g.dp2 * math.cos(th), c.z8 + g.dp2 * math.sin(th)))
    d_ends = ((-g.dp1 * math.sin(th), -g.dp1 * math.cos(th)), (g.dp2 * math.sin(th), g.dp2 * math.cos(th)))
    tips = ((g.ds1 - g.Lb1 * math.cos(c.beta1), -g.Lb1 * math.sin(c.beta1)),
            (-g.ds2 + g.Lb2 * math.cos(c.beta2), -g.Lb2 * math.sin(c.beta2)))
    rows = [(ex - px, ez - pz, (ex - px) * dx + (ez - pz) * dz)
            for (ex, ez), (dx, dz), (px, pz) in zip(ends, d_ends, tips)]
    return np.linalg.svd(np.array(rows))[2][-1]


@pytest.mark.parametrize("damping", [{"c_theta": 4e4}, {"c_x": 50.0, "c_theta": 4e4}])
def test_rotational_damping_decays_at_the_rate_of_the_swing_mode(damping):
    # rho = 25 deg: the cables splay, the swing turns the payload (dtheta/dx8 = 0.039), so
    # c_theta takes part.  One degree of freedom s along the mode v: M s'' + C s' + K s = 0
    # with M = mp (vx^2 + vz^2) + Jp vtheta^2 and C = c_x vx^2 + c_z vz^2 + c_theta vtheta^2,
    # so every coordinate decays as exp(-sigma t), sigma = C / (2 M), whatever K is.
    c = configure(GEOM, 5.0, 0.0, math.radians(25.0))
    v = _swing_mode(c)
    assert abs(v[2] / v[0]) > 0.03
    M = GEOM.mp * (v[0] ** 2 + v[1] ** 2) + GEOM.Jp * v[2] ** 2
    C = damping.get("c_x", 0.0) * v[0] ** 2 + damping.get("c_z", 0.0) * v[1] ** 2 + damping["c_theta"] * v[2] ** 2
    tp, xp = _damped_swing(c, 25.0, **damping)
    assert len(xp) >= 6
    sigma = -np.polyfit(tp, np.log(xp), 1)[0]
    assert sigma == pytest.approx(C / (2 * M), rel=DECAY_TOL)


def test_vertical_damping_takes_its_share_of_the_tension_while_hoisting():
    # In every static equilibrium the cable lines meet above the centre of mass, so the swing
    # is horizontal there and c_z does not enter its decay; it acts when the payload is
    # lowered.  rho = 0, both hoists paying out at Lh' = 0.5 m/s from 19 m: the payload
    # sinks at z8' = Lh' with z8'' = 0, so F1 + F2 = mp g - c_z z8'.
    c = configure(GEOM, 5.0, 0.0, 0.0)
    Ld, c_z = 0.5, 3000.0
    crane = (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, Ld, 0.0, c.Lh2, Ld, 0.0)
    y = plant.project(GEOM, (c.x8, c.z8, 0.0, 0.0, 0.0, 0.0), STILL, crane)
    assert y[4] == pytest.approx(Ld, rel=STATIC_REL)
    xdd, zdd, thdd, F1, F2 = plant.solve(PlantParams(GEOM, c_z=c_z), y, STILL, crane)
    assert F1 + F2 == pytest.approx(GEOM.mp * GEOM.g - c_z * Ld, rel=STATIC_REL)
    assert max(abs(xdd), abs(zdd), abs(thdd)) < STATIC_ACC
