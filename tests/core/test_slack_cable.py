"""Slack cables (issue 15): the plant's unilateral cable model (PlantParams.cable_model =
"unilateral"), checked against references that do not come from the model's own solve:
the ballistic parabola, energy conservation, the energy a snap must remove by its stated
restitution law, the work of moving tips, and the error mode it must leave unchanged.

Tolerances are named with the error measured on x86-64 (see each constant).
"""

import math

import numpy as np
import pytest

from dualcrane.core import plant
from dualcrane.core.configurator import configure
from dualcrane.core.errors import SlackCableError
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.motion.sinusoids import ShipMotion, ShipState, Sinusoid
from dualcrane.core.plant import PlantParams, PlantSimulator

GEOM = CraneGeometry()
STILL = ShipState()
H = 0.01

#: free flight against the exact parabola (RK4 integrates a quadratic exactly): measured
#: 8.9e-16 m over 0.3 s (round-off of the sums)
PARABOLA_TOL = 1e-14
#: free flight with viscous damping against exp(-c t / m): measured 9.1e-14 m (RK4's
#: truncation error at c h / m = 2e-3 per step)
DAMPED_FLIGHT_TOL = 1e-12
#: e = 1, still tips, no damping, 20 s of free flights and 153 snaps: |E - E0| measured
#: 1.2e-10 J, one ulp of E = 6.4e5 J (E0 - E_rest = 4.1e3 J)
ELASTIC_ENERGY_TOL = 1e-9
#: e < 1: energy lost at a snap against (1 - e^2) m_eff w^2 / 2: the loss is a difference of
#: two energies of 6.4e5 J (ulp 1.2e-10 J): measured 1.3e-11 J
SNAP_LOSS_ABS = 1e-9
#: e = 1 with moving tips: E - E0 against the tips' work sum P_i c_i (c_i from the test's
#: own tip kinematics): measured 2.9e-10 J of the 8.4e4 J of work done (89 snaps)
TIP_WORK_TOL = 3e-9
#: the first snap's impulse with 1 and 2 substeps per step (RK4 paths of the flight
#: differ by the truncation error; the flight is a parabola, so only the event location):
#: measured 1.1e-12 relative
SNAP_STEP_RTOL = 1e-11
#: a cable re-engages at its length: the gap at the snap, measured 2.8e-10 m (w x 1e-10 s)
SNAP_GAP_TOL = 1e-9


def _crane(c, Ld=0.0):
    return (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, Ld, 0.0, c.Lh2, Ld, 0.0)


def _thrown(c, v, params, crane=None, ship=STILL):
    """A simulator whose payload hangs in the configuration c with the velocity v = (x8',
    z8', theta_p') (both cables slackening for an upward throw), events recorded."""
    crane = crane or _crane(c)
    y = plant.project(GEOM, (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0), ship, crane)
    sim = PlantSimulator(params, y[:3] + tuple(v), record_events=True)
    sim.initial_engagement(ship, crane)
    return sim


def _unilateral(e=0.0, **kw):
    return PlantParams(GEOM, cable_model="unilateral", cable_restitution=e, **kw)


def test_parameters_are_checked():
    with pytest.raises(ValueError, match="cable_model='slack' is not 'error' or 'unilateral'"):
        PlantParams(GEOM, cable_model="slack")
    with pytest.raises(ValueError, match="cable_restitution=1.5 must be <= 1"):
        PlantParams(GEOM, cable_restitution=1.5)
    with pytest.raises(ValueError, match="cable_restitution=-0.1 must be >= 0"):
        PlantParams(GEOM, cable_restitution=-0.1)
    assert PlantParams().cable_model == "error"


def test_default_still_stops_with_the_named_error():
    # the thrown payload of the flight tests: in the error mode the first step is refused
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sim = _thrown(c, (0.3, -2.0, 0.01), PlantParams(GEOM))
    y0 = sim.y
    # the error mode projects the throw onto the cables: they jerk the payload back and
    # the tension of the jerk (computed on the projected velocity) is positive; a heave of
    # 4 m at 2 s (39 m/s^2 > g) makes them slack
    ship = ShipMotion((Sinusoid("heave", 4.0, 2.0),), 5.0)
    sim = PlantSimulator(PlantParams(GEOM), plant.project(GEOM, y0[:3] + (0, 0, 0), ship.evaluate(0.0), _crane(c)))
    with pytest.raises(SlackCableError) as exc:
        for k in range(1000):
            sim.step(k * H, H, ship.evaluate(k * H), _crane(c))
    err = exc.value
    assert err.cable in (1, 2) and 0.0 < err.time < 10.0
    assert f"cable {err.cable} went slack at t={err.time:.6f} s" in str(err)
    assert sim.engaged == (True, True) and not sim.events


def test_unilateral_without_slack_is_the_error_mode_bit_for_bit():
    # taut cables all along (Run37-like surge and pitch, cranes luffing): the unilateral
    # mode integrates the same substeps in the same order
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    ship = ShipMotion((Sinusoid("surge", 1.0, 8.75), Sinusoid("pitch", math.radians(5), 7.0)), 3.0)

    def crane(t):
        return (c.beta1 + 0.01 * t * t, 0.02 * t, 0.02, c.beta2 - 0.004 * t * t, -0.008 * t, -0.008,
                c.Lh1 + 0.02 * t * t, 0.04 * t, 0.04, c.Lh2, 0.0, 0.0)

    runs = []
    for params in (PlantParams(GEOM), _unilateral(0.3)):
        y0 = plant.project(GEOM, (c.x8, c.z8, c.theta_p, 0, 0, 0), ship.evaluate(0.0), crane(0.0))
        sim = PlantSimulator(params, y0, n_substeps=2)
        sim.initial_engagement(ship.evaluate(0.0), crane(0.0))
        rows = [sim.step(k * H, H, ship.evaluate(k * H), crane(k * H)) for k in range(500)]
        runs.append(rows)
        assert sim.engaged == (True, True)
    assert runs[0] == runs[1]


def test_free_flight_on_no_cable_follows_the_parabola():
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    v = (0.3, -2.0, 0.01)
    sim = _thrown(c, v, _unilateral())
    assert sim.engaged == (False, False)
    x0, z0, th0 = sim.y[:3]
    for k in range(30):
        sim.step(k * H, H, STILL, _crane(c))
        t = (k + 1) * H
        exact = (x0 + v[0] * t, z0 + v[1] * t + 0.5 * GEOM.g * t * t, th0 + v[2] * t,
                 v[0], v[1] + GEOM.g * t, v[2])
        assert sim.engaged == (False, False) and not sim.events
        assert max(abs(a - b) for a, b in zip(sim.y, exact)) < PARABOLA_TOL
        o = plant.outputs(sim.params, sim.y, STILL, _crane(c), sim.engaged)
        assert (o["F1"], o["F2"]) == (0.0, 0.0) and o["constraint_residual"] == 0.0
        assert o["residual1"] < 0.0 and o["residual2"] < 0.0  # both cables slack
        assert o["payload_z_ddot"] == GEOM.g


def test_free_flight_under_damping_follows_the_exponential():
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    v = (0.3, -2.0, 0.01)
    cx, cz, ct = 400.0, 100.0, 2000.0
    sim = _thrown(c, v, _unilateral(c_x=cx, c_z=cz, c_theta=ct))
    m, J, g = GEOM.mp, GEOM.Jp, GEOM.g
    x0, z0, th0 = sim.y[:3]
    for k in range(30):
        sim.step(k * H, H, STILL, _crane(c))
    t = 30 * H
    ax, az, at = cx / m, cz / m, ct / J
    # x'' = -a x', z'' = g - a z', theta'' = -a theta'
    x = x0 + v[0] * (1 - math.exp(-ax * t)) / ax
    zt = z0 + (g / az) * t + (v[1] - g / az) * (1 - math.exp(-az * t)) / az
    th = th0 + v[2] * (1 - math.exp(-at * t)) / at
    assert not sim.events
    assert max(abs(sim.y[0] - x), abs(sim.y[1] - zt), abs(sim.y[2] - th)) < DAMPED_FLIGHT_TOL


def _tip_positions(c):
    """Jib tips 4 and 5 of the still rig, from the geometry (Appendix D chain)."""
    return ((GEOM.ds1 - GEOM.Lb1 * math.cos(c.beta1), -GEOM.Lb1 * math.sin(c.beta1)),
            (-GEOM.ds2 + GEOM.Lb2 * math.cos(c.beta2), -GEOM.Lb2 * math.sin(c.beta2)))


def _cable(y, tip, i, Ldot=0.0, tip_v=(0.0, 0.0)):
    """Unit vector u from payload end i to its tip, the gradient row G = dg/dq, the gap rate w
    and the inverse effective mass a = G M^-1 G^T, written out here from the payload's
    rigid-body kinematics (ends at +-dp along the payload)."""
    x8, z8, th, xd, zd, thd = y
    d = GEOM.dp1 if i == 0 else -GEOM.dp2
    end = (x8 + d * math.cos(th), z8 - d * math.sin(th))
    dend = (-d * math.sin(th), -d * math.cos(th))  # d end / d theta
    r = (tip[0] - end[0], tip[1] - end[1])
    n = math.hypot(*r)
    u = (r[0] / n, r[1] / n)
    Grow = (-u[0], -u[1], -(u[0] * dend[0] + u[1] * dend[1]))
    w = Grow[0] * xd + Grow[1] * zd + Grow[2] * thd + u[0] * tip_v[0] + u[1] * tip_v[1] - Ldot
    a = (Grow[0] ** 2 + Grow[1] ** 2) / GEOM.mp + Grow[2] ** 2 / GEOM.Jp
    return u, n, w, a


def test_elastic_snaps_conserve_energy_with_still_tips():
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sim = _thrown(c, (0.3, -2.0, 0.01), _unilateral(1.0))
    E0 = plant.energy(GEOM, sim.y)
    worst = 0.0
    for k in range(2000):
        sim.step(k * H, H, STILL, _crane(c))
        worst = max(worst, abs(plant.energy(GEOM, sim.y) - E0))
        assert sim.engaged == (False, False)  # e = 1: every snap rebounds
    assert len(sim.events) > 100
    assert worst < ELASTIC_ENERGY_TOL
    tips = _tip_positions(c)
    for ev in sim.events:
        i = ev["snap"].index(True)
        _, n, _, _ = _cable(ev["y_before"], tips[i], i)
        assert abs(n - (c.Lh1, c.Lh2)[i]) < SNAP_GAP_TOL  # it snaps at its length
        assert ev["w_after"][i] == pytest.approx(-ev["w_before"][i], rel=1e-12)


@pytest.mark.parametrize("e", [0.0, 0.3, 0.8])
def test_energy_lost_at_each_snap_is_the_restitution_law(e):
    # still tips: a snap of cable i alone removes (1 - e^2) m_eff w^2 / 2, m_eff = 1 / (G M^-1 G^T)
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sim = _thrown(c, (0.3, -2.0, 0.01), _unilateral(e))
    for k in range(300):
        sim.step(k * H, H, STILL, _crane(c))
    tips = _tip_positions(c)
    single = [ev for ev in sim.events if sum(ev["snap"]) == 1 and not any(ev["engaged_before"])]
    assert len(single) >= (1 if e == 0.0 else 5)
    for ev in single:
        i = ev["snap"].index(True)
        _, _, w, a = _cable(ev["y_before"], tips[i], i)
        assert w > 0.0 and ev["w_before"][i] == pytest.approx(w, rel=1e-12)
        e_used = e if e * w >= plant.REST_VELOCITY else 0.0
        expected = (1.0 - e_used ** 2) * 0.5 * w * w / a
        lost = ev["energy_before"] - ev["energy_after_impulse"]
        assert abs(lost - expected) < SNAP_LOSS_ABS
        assert ev["impulse"][i] == pytest.approx((1.0 + e_used) * w / a, rel=1e-12)
    if e == 0.0:  # plastic: the cables stay taut from the first snaps on
        assert sim.engaged == (True, True)


def test_elastic_snaps_with_moving_tips_gain_exactly_the_tips_work():
    # both hoists reel in at 0.3 m/s and jib 1 luffs up at constant acceleration (exact for
    # the plant's Taylor extrapolation); e = 1, no damping, the payload thrown up: it is
    # always in free flight between snaps, so its energy changes only at the snaps, by the
    # work of the impulses on the moving cable ends, sum P_i c_i, c_i = u_i . v_tip,i - Lh_i'
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    Ld, bdd = -0.3, 0.002

    def crane(t):
        return (c.beta1 + 0.5 * bdd * t * t, bdd * t, bdd, c.beta2, 0.0, 0.0,
                c.Lh1 + Ld * t, Ld, 0.0, c.Lh2 + Ld * t, Ld, 0.0)

    sim = _thrown(c, (0.3, -2.0, 0.01), _unilateral(1.0), crane=crane(0.0))
    E0 = plant.energy(GEOM, sim.y)
    for k in range(1000):
        sim.step(k * H, H, STILL, crane(k * H))
        assert sim.engaged == (False, False)
    work = 0.0
    for ev in sim.events:
        t = ev["time"]
        b1, b1d = crane(t)[:2]
        tips = ((GEOM.ds1 - GEOM.Lb1 * math.cos(b1), -GEOM.Lb1 * math.sin(b1)),
                (-GEOM.ds2 + GEOM.Lb2 * math.cos(c.beta2), -GEOM.Lb2 * math.sin(c.beta2)))
        tip_v = ((GEOM.Lb1 * math.sin(b1) * b1d, -GEOM.Lb1 * math.cos(b1) * b1d), (0.0, 0.0))
        for i in range(2):
            if ev["impulse"][i]:
                u, _, _, _ = _cable(ev["y_before"], tips[i], i, Ld, tip_v[i])
                work += ev["impulse"][i] * (u[0] * tip_v[i][0] + u[1] * tip_v[i][1] - Ld)
    assert len(sim.events) > 30 and work > 1e4
    assert abs(plant.energy(GEOM, sim.y) - E0 - work) < TIP_WORK_TOL


def test_tension_is_never_negative_in_a_violent_heave():
    # the heave of the error test (4 m at 2 s, 39 m/s^2 > g): slackening, free flights and
    # snaps all along; at every communication point the tensions (with the inputs the plant
    # integrated to) are >= 0 and 0 on a slack cable
    c = configure(GEOM, 5.0, 0.0, 0.0)
    ship = ShipMotion((Sinusoid("heave", 4.0, 2.0),), 5.0)
    for e in (0.0, 0.5):
        p = _unilateral(e)
        sim = PlantSimulator(p, plant.project(GEOM, (c.x8, c.z8, 0, 0, 0, 0), ship.evaluate(0.0), _crane(c)),
                             record_events=True)
        F, slack = [], 0
        for k in range(1500):
            s0 = ship.evaluate(k * H)
            sim.step(k * H, H, s0, _crane(c))
            o = plant.outputs(p, sim.y, *sim.inputs_at(s0, _crane(c), H), sim.engaged)
            F.append((o["F1"], o["F2"]))
            for i in range(2):
                if not sim.engaged[i]:
                    assert F[-1][i] == 0.0
            slack += not all(sim.engaged)
            assert o["constraint_residual"] < 1e-12
        F = np.array(F)
        assert np.min(F) >= 0.0 and np.max(F) > 1e4
        assert slack > 100 and len(sim.events) > 10
        assert sim.peak_snap_tension == pytest.approx(sim.peak_snap_impulse / H, rel=1e-15)
        assert sim.peak_snap_impulse == max(max(ev["impulse"]) for ev in sim.events)


def test_a_failed_step_leaves_the_state_and_the_events(monkeypatch):
    # a step that fails in the middle of its events (here: the contact problem raises) keeps
    # the state, the taut set, the peaks and the event record of its start
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sim = _thrown(c, (0.3, -2.0, 0.01), _unilateral(0.5))
    k = 0
    while not sim.events:
        sim.step(k * H, H, STILL, _crane(c))
        k += 1
    before = (sim.y, sim.engaged, sim.peak_snap_impulse, len(sim.events))

    def broken(*args):
        raise ArithmeticError("broken on purpose")

    monkeypatch.setattr(plant, "tension_lcp", broken)
    with pytest.raises(ArithmeticError):
        while True:
            sim.step(k * H, H, STILL, _crane(c))
            before = (sim.y, sim.engaged, sim.peak_snap_impulse, len(sim.events))
            k += 1
    assert (sim.y, sim.engaged, sim.peak_snap_impulse, len(sim.events)) == before


def test_constraint_residual_is_the_drift_against_the_inputs_integrated_to():
    # PlantSimulator.constraint_residual (the FMU's constraint_residual), both cable models:
    # after each step the cable-length residuals of the state against the inputs at t + h
    # the step extrapolated to, here computed from the test's own tip positions
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    ship = ShipMotion((Sinusoid("surge", 1.0, 8.75), Sinusoid("heave", 1.0, 10.0)), 3.0)
    for params in (PlantParams(GEOM), _unilateral(0.5)):
        sim = PlantSimulator(params, plant.project(GEOM, (c.x8, c.z8, c.theta_p, 0, 0, 0), ship.evaluate(0.0),
                                                   _crane(c)))
        sim.initial_engagement(ship.evaluate(0.0), _crane(c))
        assert sim.constraint_residual < 1e-13
        worst = 0.0
        for k in range(300):
            s0 = ship.evaluate(k * H)
            sim.step(k * H, H, s0, _crane(c))
            sh = sim.inputs_at(s0, _crane(c), H)[0]
            ct, st = math.cos(sh.theta), math.sin(sh.theta)
            res = []
            for i, (px, pz) in enumerate(_tip_positions(c)):  # ship frame -> inertial
                tip = (sh.x + px * ct + pz * st, sh.z - px * st + pz * ct)
                res.append(abs(_cable(sim.y, tip, i)[1] - (c.Lh1, c.Lh2)[i]))
            assert sim.constraint_residual == pytest.approx(max(res), abs=1e-14)
            worst = max(worst, sim.constraint_residual)
        assert sim.engaged == (True, True) and worst < 1e-13


def test_peak_snap_tension_is_the_impulse_over_the_substep():
    # the same throw with 1 and 2 RK4 substeps per step: the snaps (located to 1e-10 s) give
    # the same impulse, and the snap tension P / (h / n_substeps) doubles with the substeps
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    peaks = []
    for n in (1, 2):
        y0 = _thrown(c, (0.3, -2.0, 0.01), _unilateral()).y
        sim = PlantSimulator(_unilateral(), y0, n_substeps=n, record_events=True)
        sim.initial_engagement(STILL, _crane(c))
        for k in range(100):
            sim.step(k * H, H, STILL, _crane(c))
        assert sim.events and sim.peak_snap_impulse == max(max(ev["impulse"]) for ev in sim.events)
        peaks.append((sim.peak_snap_impulse, sim.peak_snap_tension))
    (P1, F1), (P2, F2) = peaks
    assert P1 > 1e3 and P2 == pytest.approx(P1, rel=SNAP_STEP_RTOL)
    assert F1 == pytest.approx(P1 / H, rel=1e-15) and F2 == pytest.approx(2 * P2 / H, rel=1e-15)


def test_chattering_cables_fail_the_step_by_name(monkeypatch):
    # more than MAX_EVENTS events in one substep (here: any event, MAX_EVENTS = 0) end the
    # step with SimulationError (the FMU: fmi2Discard, a smaller step may do); the state of
    # the step's start is kept
    c = configure(GEOM, 5.0, 0.0, math.radians(10))
    sim = _thrown(c, (0.3, -2.0, 0.01), _unilateral(0.5))
    monkeypatch.setattr(plant, "MAX_EVENTS", 0)
    k = 0
    with pytest.raises(plant.SimulationError, match=r"more than 0 cable events in one substep at t=0\.3\d+ s "
                                                    r"\(cables chattering\); a smaller step may do"):
        while True:
            before = (sim.y, sim.engaged, len(sim.events))
            sim.step(k * H, H, STILL, _crane(c))
            k += 1
    assert (sim.y, sim.engaged, len(sim.events)) == before and k == 37
