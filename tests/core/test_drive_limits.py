"""Drive limits and faults of `dualcrane.core.actuators` (issue 15), the model both actuator
FMUs run (tests/fmu/test_drive_limits.py checks the FMUs and the native twins) and the
reference engine's continuous form of it.

References: the commands' own numbers (when and how long a command exceeds a limit,
computed here from the command), the analytic step response of Eq. IV.12
(`actuators.step_response`, checked against its closed form in test_actuators.py), the
exact identity s' = u of the stopping point s, and an unlimited drive on the same
command (to show the run would exceed the limit).

Tolerances:

* ``RATE_RTOL = 1e-15``: |rate| <= R (1 + RATE_RTOL); measured 1.4e-16 (one ulp of R).
* ``ACC_RTOL = 1e-13``: |acceleration| <= A (1 + ACC_RTOL); measured 9.1e-15 (the
  first-order-hold step's round-off against wn^2 = 2.5e5).
* ``POS_ATOL = 1e-12`` (m or rad): the position stays within [p_min, p_max] + POS_ATOL;
  measured: inside by >= 6e-17.
* time_in_limits against the time computed from the command: to one step (h).
* ``HOLD_ATOL = 1e-12``: a stuck drive holds its position (measured: exactly, 0).
* ``FAULT_RTOL = 5e-14``: a slow or low-bandwidth drive against the analytic response
  with the factor applied (measured 6.2e-15, the position at wn = 10 rad/s).
* ``REF_RATE_RTOL = 1e-9``: the reference engine's rate within its limit (DOP853 at rtol
  1e-10 overshoots the exact solution by its error; measured 0: the band holds it).
"""

import math

import numpy as np
import pytest

from dualcrane.core.actuators import Actuator, Drive, step_response
from dualcrane.core.errors import ParameterError

RATE_RTOL = 1e-15
ACC_RTOL = 1e-13
POS_ATOL = 1e-12
HOLD_ATOL = 1e-12
FAULT_RTOL = 5e-14
REF_RATE_RTOL = 1e-9
#: J_L+theta after reweighting on line over that of the same fault without it (measured 0.021)
STUCK_REWEIGHT_RATIO = 0.05

H = 0.01
ONE_STEP = H * (1 + 1e-9)  # "to one step": time_in_limits is a sum of 0.01 s steps (round-off ~1e-13 s)


def run(drive, u, h=H, p0=0.0, u_dot=None):
    """States after each step of an actuator with ``drive`` under the commands u[k]."""
    a = Actuator(p0, drive=drive)
    xs = []
    for k, uk in enumerate(u):
        a.step(float(uk), h, t=k * h, u_dot=0.0 if u_dot is None else float(u_dot[k]))
        xs.append(a.x.copy())
    return np.array(xs), a


def test_no_limits_no_fault_is_eq_iv12_bit_for_bit():
    rng = np.random.default_rng(15)
    u, ud = rng.normal(0, 0.2, 500), rng.normal(0, 2.0, 500) * (rng.random(500) < 0.5)
    plain, _ = run(None, u, u_dot=ud)
    for d in (Drive(), Drive(fault_mode="none", fault_time=1.0, fault_factor=0.2)):
        same, a = run(d, u, u_dot=ud)
        assert np.array_equal(plain, same) and a.time_in_limits == 0.0 and a.limit_active == 0.0


def test_rate_limit_is_never_exceeded_and_time_in_limits_is_the_commands_time_above_it():
    R = 0.1
    t = np.arange(0.0, 20.0, H)
    u = 0.2 * np.sin(2 * np.pi * t / 5.0) + 0.02 * np.sin(2 * np.pi * t / 0.7)
    free, _ = run(None, u)
    lim, a = run(Drive(rate_limit=R), u)
    assert np.max(np.abs(free[:, 1])) > 1.9 * R  # the run would exceed it
    assert np.max(np.abs(lim[:, 1])) <= R * (1 + RATE_RTOL)
    above = H * np.count_nonzero(np.abs(u) > R)  # how long the unlimited command asks for more than R
    assert above > 5.0 and abs(a.time_in_limits - above) <= ONE_STEP, (a.time_in_limits, above)
    # with the first-order hold too: a step counts when its command ramp goes beyond R
    ud = np.gradient(u, H)
    lim2, a2 = run(Drive(rate_limit=R), u, u_dot=ud)
    assert np.max(np.abs(lim2[:, 1])) <= R * (1 + RATE_RTOL)
    above2 = H * np.count_nonzero((np.abs(u) > R) | (np.abs(u + ud * H) > R))
    assert abs(a2.time_in_limits - above2) <= ONE_STEP, (a2.time_in_limits, above2)


def test_acceleration_limit_is_never_exceeded_and_the_ramp_limiter_takes_the_time_it_must():
    A = 0.05
    t = np.arange(0.0, 8.0, H)
    # a trapezoid: the command ramps at 2A for 1 s (to 0.1), holds, ramps back at -2A from 4 s
    u = np.clip(np.minimum(2 * A * t, 0.1 - 2 * A * (t - 4.0)), 0.0, 0.1)
    free, _ = run(None, u, u_dot=np.gradient(u, H))  # the command's own ramp (first-order hold): accelerates at 2A
    lim, a = run(Drive(acceleration_limit=A), u)
    assert np.max(np.abs(free[:, 2])) > 1.9 * A
    assert np.max(np.abs(lim[:, 2])) <= A * (1 + ACC_RTOL)
    # the limiter follows at A: it needs 0.1 / A = 2 s for each ramp (the command 1 s), 4 s in all,
    # to one step per ramp (the last step of a ramp reaches the command: not limited)
    assert abs(a.time_in_limits - 2 * 0.1 / A) <= 2 * ONE_STEP, a.time_in_limits
    # and a random command: the bound holds whatever the command does
    rng = np.random.default_rng(3)
    lim, _ = run(Drive(acceleration_limit=A, rate_limit=0.08), rng.normal(0, 0.3, 2000))
    assert np.max(np.abs(lim[:, 2])) <= A * (1 + ACC_RTOL)
    assert np.max(np.abs(lim[:, 1])) <= 0.08 * (1 + RATE_RTOL)


def test_position_limits_hold_and_the_approach_starts_where_the_stopping_point_says():
    pmin, pmax, tau, u0 = -0.05, 0.12, 0.05, 0.04
    d = Drive(position_limits=True, position_min=pmin, position_max=pmax, position_limit_time=tau)
    t = np.arange(0.0, 6.0, H)
    lim, a = run(d, np.full(t.size, u0))
    assert np.max(lim[:, 0]) <= pmax + POS_ATOL and np.max(lim[:, 0]) > pmax - 1e-6  # at the limit, not beyond
    # s' = u (exact), s(0) = 0: the band (pmax - s) / tau first cuts u0 when s = pmax - u0 tau
    t_star = (pmax - u0 * tau) / u0
    assert abs(a.time_in_limits - (t[-1] + H - t_star)) <= ONE_STEP, (a.time_in_limits, t[-1] + H - t_star)
    # a command that swings far beyond both limits
    u = 0.4 * np.cos(2 * np.pi * t / 3.0)  # position +-0.19
    free, _ = run(None, u)
    lim, a = run(d, u)
    assert free[:, 0].max() > pmax + 0.05 and free[:, 0].min() < pmin - 0.05
    assert lim[:, 0].max() <= pmax + POS_ATOL and lim[:, 0].min() >= pmin - POS_ATOL
    # together with rate and acceleration limits (the end stop wins)
    lim, _ = run(Drive(position_limits=True, position_min=pmin, position_max=pmax, rate_limit=0.15,
                       acceleration_limit=0.5), u)
    assert lim[:, 0].max() <= pmax + POS_ATOL and lim[:, 0].min() >= pmin - POS_ATOL


def test_stuck_drive_holds_its_position_from_the_fault_time():
    rng = np.random.default_rng(7)
    u = rng.normal(0.0, 0.1, 600)
    x, a = run(Drive(fault_mode="stuck", fault_time=2.0), u)
    free, _ = run(None, u)
    k = 200  # the step from t = 2.0 s is the first stuck one; x[k - 1] is the state at 2.0 s
    assert np.array_equal(x[:k], free[:k])
    assert np.max(np.abs(x[k:, 0] - free[k - 1, 0])) <= HOLD_ATOL
    assert np.all(x[k:, 1:] == 0.0) and a.fault_active == 1.0 and abs(free[k - 1, 1]) > 1e-3


def test_slow_and_bandwidth_faults_scale_the_command_and_the_bandwidth():
    n, k0 = 400, 100  # fault at t = 1 s; a unit rate command throughout, settled by then
    u = np.ones(n)
    x, _ = run(Drive(fault_mode="slow", fault_time=1.0, fault_factor=0.3), u)
    assert abs(x[k0 - 1, 1] - 1.0) < 1e-12
    # from the settled state at rate 1 a command 0.3: the step response of -0.7 from rate 1
    tt = H * np.arange(1, n - k0 + 1)
    pos, rate, acc = step_response(tt)
    assert np.max(np.abs(x[k0:, 1] - (1.0 - 0.7 * rate))) < FAULT_RTOL
    assert np.max(np.abs(x[k0:, 2] + 0.7 * acc)) < FAULT_RTOL * 500.0
    # bandwidth: from rest at t = 1 s (command 0 before), a unit command with wn x 0.02 = 10 rad/s
    u = np.r_[np.zeros(k0), np.ones(n - k0)]
    x, _ = run(Drive(fault_mode="bandwidth", fault_time=1.0, fault_factor=0.02), u)
    pos, rate, acc = step_response(tt, bandwidth=10.0)
    assert np.max(np.abs(x[k0:, 1] - rate)) < FAULT_RTOL and np.max(np.abs(x[k0:, 0] - pos)) < FAULT_RTOL


def test_bad_drive_parameters_are_refused_in_the_fmus_words():
    for kw, msg in (({"rate_limit": -1.0}, "'rate_limit' = -1.0 is invalid: must be finite and >= 0"),
                    ({"acceleration_limit": math.inf}, "'acceleration_limit' = inf is invalid"),
                    ({"position_limits": True, "position_min": 1.0, "position_max": 1.0},
                     "'position_max' = 1.0 is invalid: must be finite and > position_min"),
                    ({"fault_mode": "jammed"}, "'fault_mode' = 'jammed' is invalid: must be one of none, stuck, slow"),
                    ({"fault_factor": 0.0}, "'fault_factor' = 0.0 is invalid: must be finite and > 0"),
                    ({"position_limit_time": 0.0}, "'position_limit_time' = 0.0 is invalid")):
        with pytest.raises(ParameterError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            Drive(**kw)
    with pytest.raises(ParameterError, match=r"'position0' = 2.0 is invalid: must be within \[position_min"):
        Actuator(2.0, drive=Drive(position_limits=True, position_min=0.0, position_max=1.5))
    assert Drive(fault_mode=" Stuck\n").fault_mode == "stuck"


def test_reference_engine_models_the_limits_and_faults_per_channel():
    from dualcrane.engine import reference
    from dualcrane.experiments.paper import run_scenario
    sc = run_scenario("Run37", duration=3.0)
    free = reference.simulate(sc)
    R = 0.5 * float(np.max(np.abs(free["Lh2_dot"])))
    d0 = Drive(sc.actuator_bandwidth, sc.actuator_damping)
    drives = (Drive(fault_mode="stuck", fault_time=1.5), d0, d0, Drive(rate_limit=R))
    res = reference.simulate(sc.with_(drives=drives))
    assert res.ok and res.info["breakpoints"] == [1.5]
    after = res["time"] >= 1.5
    assert np.max(np.abs(res["beta1"][after] - res["beta1"][after][0])) <= HOLD_ATOL
    assert np.all(res["beta1_dot"][res["time"] > 1.5] == 0.0)  # the sample at 1.5 s is the left limit
    assert np.max(np.abs(res["Lh2_dot"])) <= R * (1 + REF_RATE_RTOL)
    assert np.max(np.abs(free["beta1"][after] - free["beta1"][after][0])) > 1e-4  # the healthy drive moves


def test_scale_to_rate_limits_keeps_the_direction():
    from dualcrane.core.actuators import scale_to_rate_limits
    rng = np.random.default_rng(11)
    for _ in range(200):
        u = rng.normal(0.0, 0.2, 4)
        R = np.where(rng.random(4) < 0.3, 0.0, rng.uniform(0.05, 0.3, 4))  # some channels unlimited
        got, k = scale_to_rate_limits(u, R)
        got = np.array(got)
        over = [(r / abs(x)) for x, r in zip(u, R) if r > 0 and abs(x) > r]
        assert k == min([1.0] + over)  # the tightest channel sets the factor
        assert np.all((R <= 0) | (np.abs(got) <= R * (1 + RATE_RTOL)))
        assert np.array_equal(got, u * k)  # one factor: the direction is kept
    assert scale_to_rate_limits([0.1, -0.4], [0.2, 0.2]) == ([0.05, -0.2], 0.5)
    assert scale_to_rate_limits([0.1, -0.1], [0.0, 0.2]) == ([0.1, -0.1], 1.0)
    with pytest.raises(ParameterError, match="2 commands but 3 limits"):
        scale_to_rate_limits([0.1, 0.2], [1, 1, 1])


def test_a_scenario_whose_drives_were_not_changed_with_its_bandwidth_is_refused():
    """actuator_bandwidth / actuator_damping mirror the first drive: a change of them alone
    in a scenario with drives is refused by name instead of running unchanged drives
    (engine.scaling's Froude scaling scales the drives, tests/core/test_scaling.py)."""
    from dualcrane.engine.scaling import scale_scenario
    from dualcrane.engine.scenario import Scenario
    sc = Scenario(drives=(Drive(rate_limit=0.1),) + (Drive(),) * 3)
    assert sc.drive_list()[0].rate_limit == 0.1
    with pytest.raises(ParameterError, match="with drives given, actuator_bandwidth and actuator_damping must be"):
        sc.with_(actuator_bandwidth=sc.actuator_bandwidth / 2)
    with pytest.raises(ParameterError, match="drives must be four Drive objects"):
        Scenario(drives=(Drive(),) * 3)
    assert scale_scenario(Scenario(), 1 / 32).drives is None  # without drives: as before


# --------------------------------------------------------------------------------------
# The reference engine's other hybrid part: the plant's unilateral cables (issue 15,
# PlantParams.cable_model = "unilateral"), integrated with the event machinery the faults
# use (DOP853 stopped and restarted).  Reference: the plant FMU's own stepped simulator
# (core.plant.PlantSimulator: RK4 substeps, events by bisection of the substep) at
# h = 0.5 ms -- another integrator and another event search on the same event rule.
# --------------------------------------------------------------------------------------
#: payload (x8, z8, L_p theta) against the simulator: measured 3.9e-6 m (e = 0), 1.35e-5 m (e = 0.5)
SLACK_PAYLOAD_TOL = 1e-4
#: snap times: measured 8.9e-6 s; a slackening the simulator finds at a communication point (its
#: ship inputs are extrapolated from the step's start, so the tension it sees jumps there): <= h
SNAP_TIME_TOL = 1e-4
#: snap impulses, relative to the largest: measured 1.5e-6
SNAP_IMPULSE_RTOL = 1e-4


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_reference_engine_lets_cables_slacken_and_snap_like_the_plant(e):
    from dualcrane.core import plant
    from dualcrane.core.configurator import configure
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid
    from dualcrane.core.plant import PlantParams, PlantSimulator
    from dualcrane.engine import reference
    from dualcrane.engine.scenario import Scenario
    g = CraneGeometry()
    ship = ShipMotion((Sinusoid("heave", 4.0, 2.0),), 5.0)  # 39 m/s^2 > g: free flights and snaps
    p = PlantParams(g, cable_model="unilateral", cable_restitution=e)
    r = reference.simulate(Scenario(plant=p, height=5.0, ship=ship, control="off", duration=6.0, output_step=0.01))
    assert r.ok, r.error
    assert np.min(r["F1"]) >= 0.0 and np.min(r["F2"]) >= 0.0
    assert np.all(r["F1"][r["cable1_slack"] == 1.0] == 0.0) and np.all(r["F2"][r["cable2_slack"] == 1.0] == 0.0)
    assert np.count_nonzero(r["cable1_slack"]) > 50 and np.max(r["constraint_residual"]) < 1e-12
    c = configure(g, 5.0, 0.0, 0.0)
    crane = (c.beta1, 0, 0, c.beta2, 0, 0, c.Lh1, 0, 0, c.Lh2, 0, 0)
    h = 0.0005
    sim = PlantSimulator(p, plant.project(g, (c.x8, c.z8, c.theta_p, 0, 0, 0), ship.evaluate(0.0), crane),
                         record_events=True)
    sim.initial_engagement(ship.evaluate(0.0), crane)
    X = [sim.y]
    for k in range(int(round(6.0 / h))):
        sim.step(k * h, h, ship.evaluate(k * h), crane)
        if (k + 1) % 20 == 0:
            X.append(sim.y)
    X = np.array(X)
    log = r.info["cable_event_log"]
    assert len(log) == len(sim.events) >= 5
    peak = max(ev[3] for ev in log)
    assert peak == r.info["peak_snap_impulse"] == r["peak_snap_impulse"][-1] > 1e4
    for (t, before, after, P), ev in zip(log, sim.events):
        assert (before, after) == (ev["engaged_before"], ev["engaged_after"])
        assert abs(t - ev["time"]) <= (SNAP_TIME_TOL if P > 0.0 else h + 1e-9), (t, ev["time"], P)
        assert abs(P - max(ev["impulse"])) <= SNAP_IMPULSE_RTOL * peak
    got = np.c_[r["payload_x"], r["payload_z"], r["payload_theta"] * g.payload_length]
    assert np.max(np.abs(X[:, :3] * (1.0, 1.0, g.payload_length) - got)) < SLACK_PAYLOAD_TOL


def test_reference_engine_unilateral_without_slack_is_the_error_mode_bit_for_bit():
    from dualcrane.core.plant import PlantParams
    from dualcrane.engine import reference
    from dualcrane.experiments.paper import run_scenario
    sc = run_scenario("Run37", duration=2.0)
    a = reference.simulate(sc)
    kw = {k: getattr(sc.plant, k) for k in ("c_x", "c_z", "c_theta", "Ib1", "Ib2", "ship_translation_frame")}
    b = reference.simulate(sc.with_(plant=PlantParams(sc.plant.geom, cable_model="unilateral", **kw)))
    assert b.info["cable_events"] == 0 and all(np.array_equal(a[k], b[k]) for k in a.columns)
    assert np.all(b["cable1_slack"] == 0.0) and np.all(b["peak_snap_impulse"] == 0.0)


def test_reference_engine_ik_that_knows_the_rate_limits_scales_its_commands():
    """Scenario.ik_rate_limits: the IK's command vector times one factor k (the IK FMU's
    RATE_LIMITS rule): every command within its limit, the tightest one at it while k < 1,
    and the drives' rates within the limits (the lag of Eq. IV.12 does not overshoot)."""
    from dualcrane.engine import reference
    from dualcrane.experiments.paper import run_scenario
    sc = run_scenario("Run37", duration=3.0)
    free = reference.simulate(sc)
    peak = [float(np.max(np.abs(free[f"{n}_dot_cmd"]))) for n in ("beta1", "beta2", "Lh1", "Lh2")]
    lim = (0.5 * peak[0], 0.0, 0.0, 0.6 * peak[3])  # luff1 and hoist2 limited, the others free
    r = reference.simulate(sc.with_(ik_rate_limits=lim))
    assert r.ok
    k = r["compensation_factor"]
    cmd = np.c_[r["beta1_dot_cmd"], r["beta2_dot_cmd"], r["Lh1_dot_cmd"], r["Lh2_dot_cmd"]]
    assert np.min(k) < 0.6 and np.max(k) == 1.0
    for i in (0, 3):
        assert np.max(np.abs(cmd[:, i])) <= lim[i] * (1 + RATE_RTOL)
        assert np.max(np.abs(r[("beta1_dot", "", "", "Lh2_dot")[i]])) <= lim[i] * (1 + REF_RATE_RTOL)
    at = k < 1.0  # scaled: the tightest limited channel is at its limit
    tight = np.maximum(np.abs(cmd[at, 0]) / lim[0], np.abs(cmd[at, 3]) / lim[3])
    assert np.max(np.abs(tight - 1.0)) < 1e-12
    with pytest.raises(ParameterError, match="ik_rate_limits must be four finite values >= 0"):
        sc.with_(ik_rate_limits=(0.1, -1.0, 0.0, 0.0))


def test_reference_engine_reweights_on_line_after_a_fault():
    """Scenario.W_changes (reweighting on line, #15): luff1 sticks at 1.5 s and the IK's
    weight on it rises x10^6 in 20 steps over 1.5-2.5 s (log-linear; a single step of
    x10^6 lets cable 1 go slack within 0.01 s in this run: the commands jump).  Then
    J_L+theta over 2.5-4.5 s is below STUCK_REWEIGHT_RATIO x that of the same fault
    without reweighting (measured 0.021: 0.0176 m against 0.821 m; over 3-6 s of a 6 s run
    with the fault at 2 s: 0.016 m against 1.49 m, healthy 0.0054 m), and from the last
    change on the commands are the IK's with the new W on the recorded state, bit for bit."""
    from dualcrane.core.ik import IKController
    from dualcrane.core.metrics import all_metrics
    from dualcrane.engine import reference
    from dualcrane.experiments.paper import default_scenario
    sc = default_scenario().with_(duration=4.5)
    d0 = Drive(sc.actuator_bandwidth, sc.actuator_damping)
    stuck = (Drive(sc.actuator_bandwidth, sc.actuator_damping, fault_mode="stuck", fault_time=1.5), d0, d0, d0)
    W0 = sc.weighting()
    ramp = []
    for k in range(1, 21):
        W = W0.copy()
        W[0, 0] = W0[0, 0] * 10 ** (6 * k / 20)
        ramp.append((1.5 + k / 20, W))
    g = sc.geom

    def J(r):
        sel = r["time"] >= 2.5
        return all_metrics({k: v[sel] for k, v in r.columns.items()}, g.Lb1, g.Lb2, g.payload_length)["J_l_theta"]

    fault = reference.simulate(sc.with_(drives=stuck))
    rew = reference.simulate(sc.with_(drives=stuck, W_changes=tuple(ramp)))
    assert fault.ok and rew.ok and rew.info["breakpoints"][:2] == [1.5, 1.55]
    assert J(rew) < STUCK_REWEIGHT_RATIO * J(fault), (J(rew), J(fault))
    ik = IKController(g, ramp[-1][1], payload_sensing=sc.payload_sensing, row3=sc.ik_row3)
    for i in np.flatnonzero(rew["time"] > 2.5)[::25]:
        ship = sc.ship.evaluate(rew["time"][i])
        cmd, *_ = ik.rates(rew["time"][i], ship, tuple(rew[n][i] for n in ("beta1", "beta2", "Lh1", "Lh2")),
                           tuple(rew[f"payload_{q}"][i] for q in ("x", "z", "theta")), sc.x8_dot, sc.z8_dot)
        assert list(cmd) == [rew[f"{n}_dot_cmd"][i] for n in ("beta1", "beta2", "Lh1", "Lh2")]
    with pytest.raises(ParameterError, match="W_changes must be"):
        sc.with_(W_changes=((2.0, "identity"), (1.0, "identity")))
