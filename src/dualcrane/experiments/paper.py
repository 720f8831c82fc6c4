"""The dissertation's runs as Scenarios (with the settings of docs/errata.md), and their
comparison with Tables 2, 4 and 5.

This module is the single table of scenario definitions: the `paper` command, the tests
and the generated parameter sets all build their runs from `table2_scenario` and
`run_scenario`; `paper_scenario` is a run under the reproduction's protocol.

Protocol: the combined-motion runs (pitch together with surge or heave) are reproduced
under the dissertation's ship-translation convention, ship_translation_frame = "ship"
(`dualcrane.core.plant.PlantParams`, docs/errata.md#e24); every other run is identical under both
conventions and keeps "inertial".  `dualcrane paper` also runs the combined runs under
"inertial", and the report shows both side by side.
"""

from __future__ import annotations

import math

from dualcrane.experiments import paper_data as pd
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.plant import PlantParams
from dualcrane.engine.scenario import Scenario
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid

#: Ramp-in of the ship motion (docs/errata.md#e8: 3 s open loop, 5 s closed loop, assumed), s.
OPEN_LOOP_RAMP = 3.0
CLOSED_LOOP_RAMP = 5.0
OPEN_LOOP_DURATION = 1000.0
CLOSED_LOOP_DURATION = 100.0

#: Weighting of each Table 4 label (docs/errata.md#e15).
_W_BY_LABEL = {
    "Power": "constant_power_symmetric",
    "Coord. Balance": "coordinate_balance",
    "Jib1-off": "luff1_off",
    "Hoist2-off": "hoist2_off",
    "Jib2-slo": "luff2_slow",
    "FP": "franklin_powell",
}
#: The runs labelled "Identity" that really used W = I; the others used the listing's
#: constant power weights.
_TRUE_IDENTITY = {"Run06", "Run07"}


#: Table 5 rows whose printed J_L+theta is most likely a copy of another row's (docs/errata.md#e21):
#: row -> the row copied from.
JLT_COPIED_FROM = pd.TABLE5_JLT_COPIED_FROM
#: The issue's J_L+theta target for the combined runs under the dissertation's convention.
COMBINED_TARGET_RUNS = ("Run28J", "Run30J", "Run33", "Run34", "Run35", "Run36", "Run37")
COMBINED_TARGET = 0.10
#: The default run (`dualcrane run` without arguments, the default set of
#: systems/ik_compensation): Run37's rig, pose and ship motion with the physically
#: consistent settings -- the derived IK row 3 (docs/errata.md#e13) and the inertial
#: ship-translation frame -- so that Run37's own set can carry the dissertation's protocol.
DEFAULT_NAME = "Default"
#: The run whose rig, pose and motion the default run takes.
DEFAULT_BASE = "Run37"
#: The shipped asymmetric example (systems/ik_compensation/parameters/Asym_example/): unequal
#: hinge spacing, jib lengths and payload arms, in Run37's ship motion.
ASYM_NAME = "Asym_example"
ASYM_GEOMETRY = dict(ds1=30.0, ds2=40.0, Lb1=30.0, Lb2=36.0, dp1=10.0, dp2=14.0, mp=3000.0)
#: its pose: payload 4 m above the hinges, theta_p 2 deg, rho_I1 5 deg (rho_I2 from Eq. IV.1)
ASYM_POSE = dict(height=4.0, theta_p_deg=2.0, rho_I1_deg=5.0)


def paper_plant(ship_translation_frame: str = "inertial") -> PlantParams:
    return PlantParams(CraneGeometry(), ship_translation_frame=ship_translation_frame)


def is_combined(name: str) -> bool:
    """A Table 4 run with more than one excitation (surge, heave, pitch together)."""
    return len(pd.TABLE4[name][3]) > 1


def frame_matters(name: str) -> bool:
    """True where the two ship-translation conventions differ: pitch together with surge or
    heave (elsewhere they are identical bit for bit)."""
    dofs = {d for d, _, _ in pd.TABLE4[name][3]}
    return "pitch" in dofs and bool(dofs & {"surge", "heave"})


def dissertation_frame(name: str) -> str:
    """The ship_translation_frame under which `dualcrane paper` reproduces a Table 4 run:
    the dissertation's "ship" where it matters (docs/errata.md#e24), else "inertial"."""
    return "ship" if frame_matters(name) else "inertial"


def table2_scenario(T_F: float, rho_deg: float, duration: float = OPEN_LOOP_DURATION) -> Scenario:
    """Open-loop Table 2 run: 0.1 m surge at period T_F, payload 5 m above the hinges."""
    return Scenario(
        name=f"Table2_T{T_F:g}_rho{rho_deg:g}", plant=paper_plant(), height=5.0,
        rho_I=math.radians(rho_deg),
        ship=ShipMotion((Sinusoid("surge", 0.1, T_F),), OPEN_LOOP_RAMP),
        control="off", duration=duration, output_step=0.01,
        description=f"Table 2: open loop, surge 0.1 m at {T_F:g} s, rho = {rho_deg:g} deg, payload +5 m")


def _components(excitation):
    out = []
    for dof, amp, period in excitation:
        out.append(Sinusoid(dof, math.radians(amp) if dof == "pitch" else amp, period))
    return tuple(out)


def run_weighting(name: str) -> str:
    label = pd.TABLE4[name][0]
    if label == "Identity":
        return "identity" if name in _TRUE_IDENTITY else "constant_power"
    return _W_BY_LABEL[label]


def run_scenario(name: str, control: str = "ik", duration: float = CLOSED_LOOP_DURATION,
                 ship_translation_frame: str | None = None) -> Scenario:
    """Closed-loop run of Table 4 (control='off' gives the same run with the cranes held),
    as its shipped parameter set has it.

    ship_translation_frame: None = the shipped set's: the dissertation's convention
    (`dissertation_frame`) -- those sets reproduce Tables 4/5, and the two conventions
    differ only where pitch acts together with surge or heave.  The consistent twin of
    Run37 is `default_scenario`.
    """
    if name not in pd.TABLE4:
        raise KeyError(f"unknown run {name!r}; known: {', '.join(pd.TABLE4)}")
    if ship_translation_frame is None:
        ship_translation_frame = dissertation_frame(name)
    label, rho, height, excitation, _ = pd.TABLE4[name]
    bandwidth = 10.0 if name == "Run08A" else 500.0  # Run08A: double pole at -10 rad/s (docs/errata.md#e10)
    desc = ", ".join(f"{d} {a:g}{' deg' if d == 'pitch' else ' m'} / {p:g} s" for d, a, p in excitation)
    return Scenario(
        name=name if control == "ik" else f"{name}_off", plant=paper_plant(ship_translation_frame),
        height=float(height),
        rho_I=math.radians(rho), ship=ShipMotion(_components(excitation), CLOSED_LOOP_RAMP),
        control=control, W=run_weighting(name), actuator_bandwidth=bandwidth,
        # The tables were made with the listing's J55/J56 (docs/errata.md#e13): identical to the
        # derived row 3 for symmetric motion, but not for Runs 31-34 (one actuator held).
        ik_row3="listing",
        duration=duration, output_step=0.01,
        description=f"Table 4 {name}: W {label}, rho {rho} deg, payload {height:+g} m, {desc}")


def default_scenario(control: str = "ik") -> Scenario:
    """The default run `Default` (DEFAULT_NAME): Run37's rig, pose, weighting and ship motion
    with the derived IK row 3 (right for any rig, docs/errata.md#e13) and the inertial
    ship-translation frame (physically consistent); control 'off' gives `Default_off`."""
    base = run_scenario(DEFAULT_BASE, control=control, ship_translation_frame="inertial")
    return base.with_(name=DEFAULT_NAME if control == "ik" else f"{DEFAULT_NAME}_off", ik_row3="derived",
                      description=f"the default run: {DEFAULT_BASE}'s rig, pose and ship motion "
                                  f"({base.description.split(': ', 1)[1]}), derived IK row 3, inertial frame")


def asym_scenario(control: str = "ik") -> Scenario:
    """The shipped asymmetric example (ASYM_NAME): ASYM_GEOMETRY and ASYM_POSE (rho_I2 from
    static equilibrium, Eq. IV.1) in Run37's ship motion and weighting, derived row 3,
    inertial frame."""
    base = default_scenario(control)
    geom = CraneGeometry(**ASYM_GEOMETRY)
    g = ASYM_GEOMETRY
    return base.with_(
        name=ASYM_NAME if control == "ik" else f"{ASYM_NAME}_off", plant=PlantParams(geom),
        height=ASYM_POSE["height"], theta_p0=math.radians(ASYM_POSE["theta_p_deg"]),
        rho_I=math.radians(ASYM_POSE["rho_I1_deg"]), rho_I2=None,
        description=(f"asymmetric example: ds {g['ds1']:g}/{g['ds2']:g} m, Lb {g['Lb1']:g}/{g['Lb2']:g} m, "
                     f"dp {g['dp1']:g}/{g['dp2']:g} m, mp {g['mp']:g} kg; payload {ASYM_POSE['height']:+g} m, "
                     f"theta_p {ASYM_POSE['theta_p_deg']:g} deg, rho_I1 {ASYM_POSE['rho_I1_deg']:g} deg, rho_I2 "
                     f"from equilibrium; Run37's ship motion, derived row 3"))


#: The shipped fault runs (issue 15: reweighting on line), on the default run's rig, pose and
#: motion: luff1 sticks at FAULT_TIME; in REWEIGHT_NAME the IK's weight on luff1 (W_11) then
#: rises by REWEIGHT_FACTOR from REWEIGHT_TIME on, log-linear in REWEIGHT_STEPS steps over
#: REWEIGHT_RAMP s (a single x10^6 step makes the commands jump and lets cable 1 go slack
#: within 0.01 s); FAULT_NAME is the same fault without reweighting.  The healthy twin is
#: `Default`.  60 s: the before (25-30 s) and after (35-60 s) windows of the report.
FAULT_NAME = "Fault_luff1_stuck"
REWEIGHT_NAME = "Fault_luff1_stuck_reweighted"
FAULT_TIME = 30.0
REWEIGHT_TIME = 31.0
REWEIGHT_RAMP = 1.0
REWEIGHT_STEPS = 20
REWEIGHT_FACTOR = 1.0e6
FAULT_DURATION = 60.0


def reweight_changes(time: float = REWEIGHT_TIME) -> tuple:
    """The schedule of the reweighted fault run (`dualcrane.cosim.schedule.Change`s): W_11
    of the ik x REWEIGHT_FACTOR from ``time`` on, ramped."""
    from dualcrane.cosim.schedule import Change
    return (Change(float(time), "ik", "W_11", factor=REWEIGHT_FACTOR, ramp=REWEIGHT_RAMP, steps=REWEIGHT_STEPS,
                   law="log-linear"),)


def fault_scenario(reweight: bool, fault_time: float = FAULT_TIME, reweight_time: float = REWEIGHT_TIME,
                   duration: float = FAULT_DURATION, control: str = "ik") -> Scenario:
    """FAULT_NAME (``reweight`` False) or REWEIGHT_NAME: the default run with luff1 stuck from
    ``fault_time`` on, and the ramped W_11 of `reweight_changes` from ``reweight_time`` on as
    ``W_changes`` (the staircase both engines apply, `dualcrane.experiments.runner.w_changes`).
    Other times make the short copies the tests run; control 'off': the open-loop twin
    (the drives' fault, no IK, no W)."""
    from dualcrane.core.actuators import Drive
    base = default_scenario(control)
    d0 = Drive(base.actuator_bandwidth, base.actuator_damping)
    stuck = Drive(base.actuator_bandwidth, base.actuator_damping, fault_mode="stuck", fault_time=float(fault_time))
    what = (f"luff1 stuck at {fault_time:g} s" + (f", W_11 x{REWEIGHT_FACTOR:g} from {reweight_time:g} s "
                                                   f"(log-linear, {REWEIGHT_STEPS} steps over {REWEIGHT_RAMP:g} s)"
                                                   if reweight else ", no reweighting"))
    name = REWEIGHT_NAME if reweight else FAULT_NAME
    sc = base.with_(name=name if control == "ik" else f"{name}_off", drives=(stuck, d0, d0, d0),
                    duration=float(duration), description=f"the default run with {what}")
    if reweight and control == "ik":
        from dualcrane.experiments.runner import w_changes
        sc = sc.with_(W_changes=w_changes(sc.weighting(), reweight_changes(reweight_time), sc.output_step))
    return sc


#: The shipped drive-limits runs (issue 15): the default run with rate limits on all four
#: drives below what it needs.  Its peak rates (fmpy, h = 0.01 s, 100 s): luff 0.107 /
#: 0.134 rad/s, hoist 3.58 / 4.22 m/s (cranes 1 / 2).  LIMITS_RATES is ~90 % of the larger
#: peak of each kind, rounded, one value per kind as for two cranes of one make: crane 2's
#: drives need more than that for ~6 s of the 100 s, crane 1's stay below it.  Not lower:
#: the uncompensated share of the ship motion excites the payload's pendulum, which builds
#: up over the run -- at 60 % (0.08 rad/s, 2.5 m/s) the payload swings by 11 m and cable 1
#: goes slack at 85 s, at 80 % by 6 m.  LIMITS_NAME: the IK knows the limits
#: (Scenario.ik_rate_limits: one factor on the whole command vector, ik.compensation_factor
#: < 1 while one binds); LIMITS_UNAWARE_NAME: only the drives know them (each clips its
#: own command, the IK's compensation_factor stays 1).  The healthy twin is `Default`.
LIMITS_NAME = "Limits_rate"
LIMITS_UNAWARE_NAME = "Limits_rate_ik_unaware"
LIMITS_RATES = (0.12, 0.12, 3.8, 3.8)  # beta1, beta2 (rad/s), Lh1, Lh2 (m/s)


def limits_scenario(ik_aware: bool = True, rates=LIMITS_RATES, duration: float = CLOSED_LOOP_DURATION,
                    control: str = "ik") -> Scenario:
    """LIMITS_NAME (``ik_aware``) or LIMITS_UNAWARE_NAME: the default run with the rate limits
    ``rates`` (beta1, beta2 in rad/s, Lh1, Lh2 in m/s) on its four drives and, if
    ``ik_aware``, told to the IK.  Other durations make the short copies the tests run;
    control 'off': the open-loop twin (the limited drives, holding still)."""
    from dualcrane.core.actuators import Drive
    base = default_scenario(control)
    rates = tuple(float(r) for r in rates)
    drives = tuple(Drive(base.actuator_bandwidth, base.actuator_damping, rate_limit=r) for r in rates)
    name = LIMITS_NAME if ik_aware else LIMITS_UNAWARE_NAME
    what = (f"rate limits {rates[0]:g}/{rates[1]:g} rad/s (luff 1/2), {rates[2]:g}/{rates[3]:g} m/s (hoist 1/2) on "
            "the drives, " + ("told to the IK (one factor on its command vector)" if ik_aware
                              else "not told to the IK (each drive clips its command)"))
    sc = base.with_(name=name if control == "ik" else f"{name}_off", drives=drives, duration=float(duration),
                    description=f"the default run with {what}")
    if ik_aware and control == "ik":
        sc = sc.with_(ik_rate_limits=rates)
    return sc


#: {run: its schedule} of the shipped runs that change parameters during the run
SCHEDULES = {REWEIGHT_NAME: reweight_changes()}


def paper_scenario(name: str, control: str = "ik", ship_translation_frame: str | None = None) -> Scenario:
    """A Table 4 run as `dualcrane paper` reproduces it: under the dissertation's
    convention where it matters (`dissertation_frame`), or under the given frame."""
    return run_scenario(name, control, ship_translation_frame=ship_translation_frame or dissertation_frame(name))


def table2_values(metrics: dict, scenario: Scenario) -> dict:
    """Our Table 2 row (table units) from a result's metrics."""
    c = scenario.configuration()
    return {"L_h": c.Lh1, "X_max": metrics["X_max"], "Z_max": metrics["Z_max"],
            "theta_max_deg": math.degrees(metrics["theta_max"]), "J_l": metrics["J_l"],
            "J_theta": metrics["J_theta"], "J_l_theta": metrics["J_l_theta"]}


def run_values(metrics: dict) -> dict:
    """Our Table 4/5 values (table units, per crane [c1, c2]) from a result's metrics."""
    return {
        "hoist_rate_max": metrics["hoist_rate_max"],
        "luff_rate_max_deg_s": [math.degrees(v) for v in metrics["luff_rate_max"]],
        "tension_max_kN": [v / 1e3 for v in metrics["tension_max"]],
        "torque_max_kNm": [v / 1e3 for v in metrics["torque_max"]],
        "power_max_kW": metrics["power_max"] / 1e3,
        "J_rate": metrics["J_rate"],
        "J_power_kW": metrics["J_power"] / 1e3,
        "J_L_theta": metrics["J_l_theta"],
    }


def paper_run_values(name: str) -> dict:
    """The table's values for a run in the layout of `run_values` (per crane where given)."""
    tq, hr, lr, pw, jr, jp, jl = pd.TABLE5[name]
    ten = pd.TABLE4[name][4]
    return {"hoist_rate_max": hr, "luff_rate_max_deg_s": lr, "tension_max_kN": ten,
            "torque_max_kNm": [v * 100.0 for v in tq] if isinstance(tq, list) else tq * 100.0,
            "power_max_kW": pw, "J_rate": jr, "J_power_kW": jp, "J_L_theta": jl}


def compare_value(paper, ours):
    """Relative error |ours - paper| / |paper|; per-crane values compare crane by crane,
    a single table value with the larger of our two cranes (docs/errata.md#e5)."""
    if isinstance(paper, list):
        return [compare_value(p, o) for p, o in zip(paper, ours)]
    if isinstance(ours, list):
        ours = max(ours)
    if paper == 0.0:
        return 0.0 if abs(ours) < 1e-6 else math.inf
    return abs(ours - paper) / abs(paper)


# --- reproduction of the tables -----------------------------------------------------------

def _fmpy_request(sc: Scenario):
    """The FMU run of a scenario: the shipped system and parameter set of the same name."""
    from dualcrane.experiments.request import RunRequest
    # a Table 4 run gets its protocol's frame explicitly: the reproduction does not depend
    # on what the shipped set binds (today the same: paper_scenario = run_scenario)
    over = [f"plant.ship_translation_frame={sc.ship_translation_frame}"] if sc.control == "ik" else []
    return RunRequest(sc.name, scenario=sc.name, engine="fmpy", step=sc.output_step, overrides=over)


def _metrics(sc: Scenario, engine: str, request=None):
    """(metrics, error, wall time) of a scenario on the reference core or through the FMUs
    (`_fmpy_request`; ``request``: that request as it travelled to a Dask worker, or the
    text of why it could not be packaged, `dualcrane.experiments.parallel.map_travelling`)."""
    if engine == "reference":
        from dualcrane.engine.reference import simulate
        res = simulate(sc)
        return (res.metrics() if res.error is None else None), res.error, res.info["wall_time_s"]
    from dualcrane.experiments.runner import run_one
    if isinstance(request, str):
        return None, request, None
    res, m = run_one(request or _fmpy_request(sc))
    return (m if res.error is None else None), res.error, res.info.get("wall_time_s")


def reproduce_table2_row(row, engine: str = "reference", request=None) -> dict:
    """Run one Table 2 row; returns our values (table units).  ``request``: `_metrics`'."""
    T_F, rho = row[0], row[1]
    sc = table2_scenario(T_F, rho)
    m, err, wall = _metrics(sc, engine, request)
    out = {"T_F": T_F, "rho_deg": rho}
    if err is not None:
        out["error"] = str(err)
        return out
    out.update(table2_values(m, sc))
    out["wall_time_s"] = wall
    return out


def reproduce_run(name: str, engine: str = "reference", ship_translation_frame: str | None = None,
                  request=None) -> dict:
    """Run one Table 4 run (control on) under the reproduction's protocol (`paper_scenario`),
    or under the given ship_translation_frame; our values in table units, with the frame.
    ``request``: `_metrics`'."""
    sc = paper_scenario(name, ship_translation_frame=ship_translation_frame)
    m, err, wall = _metrics(sc, engine, request)
    if err is not None:
        return {"error": str(err), "ship_translation_frame": sc.ship_translation_frame}
    out = run_values(m)
    out["ship_translation_frame"] = sc.ship_translation_frame
    out["wall_time_s"] = wall
    return out


def calibration_values() -> dict:
    """J_L+theta of the ship motion itself (Section VI.A, docs/errata.md#e22) for the closed-loop heave and combined
    inputs, computed like a closed-loop run (100 s, 5 s ramp, sampled every 0.01 s).

    The combined value is reproduced by the linear part only: the table's ship pitch
    enters J_L+theta of the payload, not of the "input" (see the validation report)."""
    import numpy as np

    from dualcrane.core.metrics import input_calibration
    t = np.arange(0.0, CLOSED_LOOP_DURATION + 1e-9, 0.01)
    out = {}
    for key, exc, pitch in (("heave", [pd.H], False), ("combined", [pd.S, pd.H, pd.P], False),
                            ("pitch", [("pitch", 5.0, 12.0)], True)):
        ship = ShipMotion(_components(exc), CLOSED_LOOP_RAMP)
        st = [ship.evaluate(tt) for tt in t]
        out[key] = input_calibration(t, [s.x for s in st], [s.z for s in st], [s.theta for s in st],
                                     CraneGeometry().payload_length, include_pitch=pitch)
    return out


TABLE2_KEYS = ("L_h", "X_max", "Z_max", "theta_max_deg", "J_l", "J_theta", "J_l_theta")
RUN_KEYS = ("hoist_rate_max", "luff_rate_max_deg_s", "tension_max_kN", "torque_max_kNm", "power_max_kW",
            "J_rate", "J_power_kW", "J_L_theta")


def paper_table2_row(T_F: float, rho: float) -> dict:
    for row in pd.TABLE2:
        if row[0] == T_F and row[1] == rho:
            return dict(zip(pd.TABLE2_FIELDS, row))
    raise KeyError(f"no Table 2 row for T_F={T_F}, rho={rho}")


def _task_scenario(task) -> Scenario:
    """The scenario a `_task` runs."""
    kind, key = task[:2]
    if kind == "table2":
        return table2_scenario(key[0], key[1])
    return paper_scenario(key, ship_translation_frame="inertial" if kind == "run_inertial" else None)


def _task(task, request=None):
    """("table2", row[, engine]), ("run", name[, engine]) (the reproduction's protocol) or
    ("run_inertial", name[, engine]) (a run under the consistent convention).  ``request``:
    its FMU run as it travelled to a Dask worker (`dualcrane.experiments.parallel.map_travelling`)."""
    kind, key = task[:2]
    engine = task[2] if len(task) > 2 else "reference"
    if kind == "table2":
        return task, reproduce_table2_row(key, engine, request)
    if kind == "run_inertial":
        return task, reproduce_run(key, engine, ship_translation_frame="inertial", request=request)
    return task, reproduce_run(key, engine, request=request)


def run_paper(jobs: int = 2, runs=None, table2_rows=None, progress=None, engine: str = "reference",
              scheduler=None) -> dict:
    """Run Table 2 and the Table 4 runs (all by default) in ``jobs`` worker processes and
    return the report dictionary (table units, per-crane values as [crane 1, crane 2]).

    ``runs`` are reproduced under the paper's protocol (`paper_scenario`); those where the
    ship-translation convention matters (`frame_matters`) also under "inertial"
    (``report["runs_inertial"]``).  On a Dask scheduler the FMU runs (``engine`` fmpy)
    travel with their FMUs and parameter files (`dualcrane.experiments.parallel.map_travelling`)."""
    from dualcrane.experiments.parallel import map_tasks, map_travelling
    from dualcrane.experiments.scheduler import Scheduler, parse_scheduler

    rows = list(table2_rows) if table2_rows is not None else [r[:2] for r in pd.TABLE2]
    names = list(runs) if runs is not None else list(pd.TABLE4)
    twins = [n for n in names if frame_matters(n)]
    tasks = ([("run", n, engine) for n in names] + [("run_inertial", n, engine) for n in twins]
             + [("table2", r, engine) for r in rows])
    sched = scheduler if isinstance(scheduler, Scheduler) else parse_scheduler(scheduler, jobs)
    if engine == "fmpy" and sched.kind != "processes":
        requests = [_fmpy_request(_task_scenario(t)) for t in tasks]
        results = dict(map_travelling(_task, tasks, requests, sched, progress))
    else:
        results = dict(map_tasks(_task, tasks, jobs, progress, scheduler=sched))
    report = {"engine": engine, "table2": [], "runs": {}, "runs_inertial": {}, "calibration": {}}
    for r in rows:
        report["table2"].append(results[("table2", r, engine)])
    for n in names:
        report["runs"][n] = results[("run", n, engine)]
    for n in twins:
        report["runs_inertial"][n] = results[("run_inertial", n, engine)]
    report["calibration"] = calibration_values()
    return report


def _fmt(v, nd=4):
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x, nd) for x in v) + "]"
    if v is None:
        return "-"
    return f"{v:.{nd}f}" if abs(v) < 1e4 else f"{v:.4g}"


def _err(e):
    if isinstance(e, list):
        return "[" + ", ".join(_err(x) for x in e) + "]"
    return "inf" if e == float("inf") else f"{100 * e:.2f} %"


def compare_report(report: dict) -> dict:
    """Relative errors of every reported value against the tables."""
    import statistics
    cmp = {"table2": [], "runs": {}, "summary": {}}
    per_key = {k: [] for k in TABLE2_KEYS}
    for ours in report["table2"]:
        paper = paper_table2_row(ours["T_F"], ours["rho_deg"])
        excluded = (ours["T_F"], ours["rho_deg"]) in pd.TABLE2_NOT_REPRODUCIBLE
        row = {"T_F": ours["T_F"], "rho_deg": ours["rho_deg"], "excluded": excluded}
        for k in TABLE2_KEYS:
            if "error" in ours:
                row[k] = math.inf
                continue
            p = paper[k]
            # a printed 0 means |value| < half of the last printed digit (4 decimals)
            row[k] = (0.0 if abs(ours[k]) < 5e-5 else math.inf) if p == 0.0 else abs(ours[k] - p) / abs(p)
            if not excluded and p != 0.0:
                per_key[k].append(row[k])
        cmp["table2"].append(row)
    cmp["summary"]["table2_median"] = {k: statistics.median(v) if v else None for k, v in per_key.items()}
    cmp["summary"]["table2_max"] = {k: max(v) if v else None for k, v in per_key.items()}
    for name, ours in report["runs"].items():
        if "error" in ours:
            cmp["runs"][name] = {"error": ours["error"]}
            continue
        paper = paper_run_values(name)
        cmp["runs"][name] = {k: _compare_run_value(paper[k], ours[k]) for k in RUN_KEYS}
    cmp["runs_inertial"] = {}
    for name, ours in report.get("runs_inertial", {}).items():
        cmp["runs_inertial"][name] = ({"error": ours["error"]} if "error" in ours else
                                      {k: _compare_run_value(paper_run_values(name)[k], ours[k]) for k in RUN_KEYS})
    cal = report.get("calibration", {})
    cmp["calibration"] = {k: abs(cal[k] - v) / v for k, v in pd.CALIBRATION.items() if k in cal}
    return cmp


def _compare_run_value(paper, ours):
    if isinstance(paper, list):
        return [(0.0 if abs(o) < 5e-5 else math.inf) if p == 0.0 else abs(o - p) / abs(p)
                for p, o in zip(paper, ours)]
    return compare_value(paper, ours)


def _signed(ours, paper):
    return "-" if paper in (0.0, None) else f"{100 * (ours / paper - 1):+.2f} %"


def _worst(e):
    return max(e) if isinstance(e, list) else e


#: Peak rate and tension columns of the "at least as close" comparison.
PEAK_KEYS = ("hoist_rate_max", "luff_rate_max_deg_s", "tension_max_kN")
#: Two relative errors count as the same when they print alike (0.01 % steps).
SAME_ERROR = 5e-5
#: What else was tried against the peak torque / peak power gap (report text).
PEAK_GAP_TRIED = (
    "a shorter ramp-in for Run29J, the largest gap (measured under `ship`, not part of this report's runs): peak "
    "torque 24 % low with the 5 s ramp, 13 % with 3.75 s, 14 % with 2.5 s; peak power 34 %, 20 %, 11 % low; "
    "J_power moves by up to 1.7 % -- so the start-up explains part of Run29J's gap, not all of it, while the "
    "heave calibration value (Section VI.A) is reproduced only with the 5 s ramp; for Run28J the 3.75 s ramp moves the peaks by "
    "less than 0.5 points. Varied without closing the gap by an independent re-implementation (docs/errata.md#e23): the ramp-in (a 3.75 s smoothstep fixes "
    "the surge-only peaks, not the pitch ones), the jib inertia Ib, the sign of its inertia term, the "
    "integrator, the output sampling, the torque lever, the jib weight and the drum inertia.")


def combined_section(report: dict, cmp: dict) -> list:
    """report.md lines: the combined-motion runs under both ship-translation conventions
    (J_L+theta with the copy-error rows, peak rates and tensions, peak torque and power)."""
    import statistics

    import numpy as np
    runs, inertial = report["runs"], report.get("runs_inertial", {})
    names = [n for n in runs if is_combined(n) and "error" not in runs[n]]
    if not names:
        return []
    L = ["", "## Combined-motion runs: the two ship-translation conventions", "",
         "The plant option `ship_translation_frame` (`dualcrane.core.plant.PlantParams`, docs/errata.md#e24): `inertial` "
         "(physically consistent) takes the ship's surge/heave states as the inertial position of the ship origin; "
         "`ship` (the dissertation's convention, inferred) takes them as components along the pitching ship's axes: "
         "the payload responds to the ship acceleration R(theta_s) a1 while the jib tips and the IK use the inertial "
         "a1, so the IK compensates a ship velocity that differs from the payload's by about theta_s x v, and "
         "J_L+theta is taken of the dissertation's inertial position R(theta_s) (P1 + P8/1). The two differ only "
         "where pitch acts together with surge or heave; every other run (all single-axis runs, Run26J, Run31) is "
         "identical under both, bit for bit (tests/core/test_ship_translation_frame.py). `dualcrane paper` "
         "reproduces Tables 4/5 under `ship` where it matters, and the shipped parameter sets of those runs bind it "
         "(Run37's too: the default `dualcrane run` is the set `Default`, Run37's rig, pose and motion under "
         "`inertial` with the derived IK row 3). Sea-state and lab-model sets, the accuracy study and every "
         "non-paper run keep `inertial`.", "",
         f"### J_L+theta (m); target: within {100 * COMBINED_TARGET:.0f} % under `ship` for "
         + ", ".join(COMBINED_TARGET_RUNS), "",
         "| run | excitation | paper | ours, `ship` | ours, `inertial` | target | note |",
         "|---|---|---|---|---|---|---|"]
    for n in names:
        p = paper_run_values(n)["J_L_theta"]
        ours = runs[n]["J_L_theta"]
        exc = "+".join(d for d, _, _ in pd.TABLE4[n][3])
        frame = runs[n].get("ship_translation_frame", "inertial")
        src = JLT_COPIED_FROM.get(n)
        # a copied value is not this run's: no error against it
        err = (lambda v: "") if src else (lambda v: f" ({_signed(v, p)})")
        cell_s = f"{ours:.4f}{err(ours)}"
        if not frame_matters(n):
            cell_i = "identical (no pitch)"
        elif n in inertial and "error" not in inertial[n]:
            oi = inertial[n]["J_L_theta"]
            cell_i = f"{oi:.4f}{err(oi)}"
        else:
            cell_i = "-"
        if frame_matters(n) and frame != "ship":
            cell_s += f" [ran under {frame}]"
        target, note = "-", ""
        if n in COMBINED_TARGET_RUNS:
            e = abs(ours / p - 1)
            target = "met" if e <= COMBINED_TARGET else f"**not met** ({100 * e:.1f} %)"
        if n in pd.TABLE4_NOT_REPRODUCIBLE:
            note = "does not reproduce with the payload 5 m above deck (docs/errata.md#e19; see its other columns above)"
        if n == "Run32":
            note = "pitch period 12 s (docs/errata.md#e19); not among the issue's targets"
        if src is not None:
            note = (f"**copy error**: the table prints {src}'s J_L+theta ({paper_run_values(src)['J_L_theta']:.4f}) "
                    f"while every other column differs, so ours is not compared with it")
            if src in runs and "error" not in runs[src]:
                o2 = runs[src]["J_L_theta"]
                note += f"; ours for {src} (the row copied from): {o2:.4f} ({_signed(o2, p)} against the printed value)"
            if not frame_matters(n):
                note += "; no pitch, so no frame convention can change this row"
        L.append(f"| {n} | {exc} | {p:.4f} | {cell_s} | {cell_i} | {target} | {note} |")
    # peak rates and tensions
    pairs = [n for n in names if n in inertial and "error" not in inertial[n]]
    if pairs:
        L += ["", "### Peak rates and tensions: relative error against the table, `ship` / `inertial`", "",
              "Per crane where the table gives both, else the larger of our two cranes.", "",
              "| run | " + " | ".join(PEAK_KEYS) + " |", "|---|" + "---|" * len(PEAK_KEYS)]
        es, ei, worse = [], [], []
        for n in pairs:
            cells = []
            for k in PEAK_KEYS:
                a, b = cmp["runs"][n][k], cmp["runs_inertial"][n][k]
                a_l, b_l = (a, b) if isinstance(a, list) else ([a], [b])
                es += a_l
                ei += b_l
                for i, (x, y) in enumerate(zip(a_l, b_l)):
                    if x > y + SAME_ERROR:
                        worse.append(f"{n} {k}{'' if len(a_l) == 1 else f'[crane {i + 1}]'}: "
                                     f"{100 * y:.2f} % -> {100 * x:.2f} %")
                cells.append(f"{_err(a)} / {_err(b)}")
            L.append(f"| {n} | " + " | ".join(cells) + " |")
        L += ["", f"Over these {len(es)} values: median {100 * statistics.median(es):.2f} % under `ship`, "
              f"{100 * statistics.median(ei):.2f} % under `inertial`; maximum {100 * max(es):.2f} % / "
              f"{100 * max(ei):.2f} %. "
              + ("Every value is at least as close under `ship`." if not worse else
                 f"Farther under `ship` ({len(worse)} of {len(es)}): " + "; ".join(worse) + ".")]
        L += ["", "### Peak torque and peak power: `ship` / `inertial` (relative error against the table)", "",
              "| run | torque_max_kNm | power_max_kW | J_power_kW |", "|---|---|---|---|"]
        for n in pairs:
            L.append(f"| {n} | " + " | ".join(f"{_err(cmp['runs'][n][k])} / {_err(cmp['runs_inertial'][n][k])}"
                                               for k in ("torque_max_kNm", "power_max_kW", "J_power_kW")) + " |")
        kept = [n for n in names if n not in pd.TABLE4_NOT_REPRODUCIBLE]
        gap_keys = ("torque_max_kNm", "power_max_kW", "J_power_kW")
        worst = {k: max(_worst(cmp["runs"][n][k]) for n in kept) for k in gap_keys}
        moved = max(abs(a - b) for n in pairs if n not in pd.TABLE4_NOT_REPRODUCIBLE for k in gap_keys[:2]
                    for a, b in zip(np.atleast_1d(cmp["runs"][n][k]), np.atleast_1d(cmp["runs_inertial"][n][k])))
        L += ["", f"The peak torque / peak power gap (up to {100 * worst['torque_max_kNm']:.0f} % / "
              f"{100 * worst['power_max_kW']:.0f} % in the combined runs other than "
              f"{', '.join(sorted(pd.TABLE4_NOT_REPRODUCIBLE))}, while J_power, the time average of the same power, "
              f"agrees within {100 * worst['J_power_kW']:.1f} %) is **unexplained**. Tried here: the frame "
              f"convention (the table above: it changes these errors by at most {100 * moved:.1f} percentage "
              "points, either way); "
              + PEAK_GAP_TRIED]
    return L


def write_report(report: dict, out_dir) -> tuple:
    """Write report.json (our values) and report.md (paper, ours, relative error); on the
    FMUs (engine fmpy) report_fmu.json and report_fmu.md, as `dualcrane lab` names its own,
    so the two reports live side by side in validation/."""
    import json
    from pathlib import Path
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = "report" if report.get("engine", "reference") == "reference" else "report_fmu"
    cmp = compare_report(report)
    clean = {"table2": [{k: v for k, v in r.items() if k != "wall_time_s"} for r in report["table2"]],
             "runs": {n: {k: v for k, v in r.items() if k != "wall_time_s"} for n, r in report["runs"].items()},
             "runs_inertial": {n: {k: v for k, v in r.items() if k != "wall_time_s"}
                               for n, r in report.get("runs_inertial", {}).items()},
             "calibration": report.get("calibration", {})}
    (out / f"{stem}.json").write_text(json.dumps(clean, indent=1, sort_keys=False) + "\n")
    engine = report.get("engine", "reference")
    how = ("the monolithic reference (closed loop: Radau, rtol 1e-11; open loop: DOP853, rtol 1e-10)" if engine == "reference" else
           "the FMU co-simulation (shipped systems and parameter sets, our fmpy master, h = 0.01 s)")
    L = ["# Reproduction of the dissertation's tables", "",
         f"Generated by `dualcrane paper --engine {engine}`: {how}. Settings: those of `docs/errata.md` (jib 33.9411 m, "
         "payload at rest in static equilibrium, quintic ramp-in of the ship motion over 3 s open loop / 5 s "
         "closed loop, no damping, 1000 s open-loop and 100 s closed-loop runs, metrics as Euler sums over "
         "0.01 s samples, x~ = x - x(0), jib inertia 5e6 kg m^2, the listing's constant power weights for the "
         "runs labelled Identity from Run07J on, the dissertation's ship-translation convention for the runs "
         "where pitch acts together with surge or heave). Each cell: paper / ours / relative error.", ""]
    L += ["## Table 2 (open loop, 0.1 m surge)", "",
          "| T_F (s) | rho (deg) | " + " | ".join(TABLE2_KEYS) + " |",
          "|---|---|" + "---|" * len(TABLE2_KEYS)]
    for ours, c in zip(report["table2"], cmp["table2"]):
        paper = paper_table2_row(ours["T_F"], ours["rho_deg"])
        if "error" in ours:
            L.append(f"| {ours['T_F']} | {ours['rho_deg']} | error: {ours['error']} |")
            continue
        cells = [f"{paper[k]:.4f} / {ours[k]:.4f} / {_err(c[k])}" for k in TABLE2_KEYS]
        mark = " (not reproducible, excluded)" if c["excluded"] else ""
        L.append(f"| {ours['T_F']} | {ours['rho_deg']}{mark} | " + " | ".join(cells) + " |")
    med, mx = cmp["summary"]["table2_median"], cmp["summary"]["table2_max"]
    L += ["", "Median / maximum relative error over the reproducible rows (rows where the paper prints 0 are "
          "compared absolutely and left out of the median):", "",
          "| | " + " | ".join(TABLE2_KEYS) + " |", "|---|" + "---|" * len(TABLE2_KEYS),
          "| median | " + " | ".join(_err(med[k]) if med[k] is not None else "-" for k in TABLE2_KEYS) + " |",
          "| max | " + " | ".join(_err(mx[k]) if mx[k] is not None else "-" for k in TABLE2_KEYS) + " |", ""]
    L += ["## Tables 4 and 5 (closed loop, IK control on)", "",
          "Per-crane values are [crane 1, crane 2]; where the table prints one value it is compared with the "
          "larger of our two cranes (docs/errata.md#e5). Column *frame*: the plant's ship_translation_frame; the runs "
          "where pitch acts together with surge or heave are reproduced under the dissertation's convention "
          "(`ship`), see the next section.", "",
          "| run | W | frame | " + " | ".join(RUN_KEYS) + " |", "|---|---|---|" + "---|" * len(RUN_KEYS)]
    for name, ours in report["runs"].items():
        if "error" in ours:
            L.append(f"| {name} | | | error: {ours['error']} |")
            continue
        paper = paper_run_values(name)
        c = cmp["runs"][name]
        cells = [f"{_fmt(paper[k])} / {_fmt(ours[k])} / {_err(c[k])}" for k in RUN_KEYS]
        L.append(f"| {name} | {run_weighting(name)} | {ours.get('ship_translation_frame', 'inertial')} | "
                 + " | ".join(cells) + " |")
    L += combined_section(report, cmp)
    cal = report.get("calibration", {})
    L += ["", "## Input calibration values (Section VI.A)", "", "| input | paper | ours | rel. error |", "|---|---|---|---|"]
    for k, v in pd.CALIBRATION.items():
        if k in cal:
            L.append(f"| {k} | {v:.4f} | {cal[k]:.4f} | {_err(cmp['calibration'][k])} |")
    if "pitch" in cal:
        L.append(f"| pitch 5 deg / 12 s (paper prints 0.0227, see docs/errata.md#e22) | 0.0227 | {cal['pitch']:.4f} | - |")
    L.append("")
    notes = Path(__file__).with_name("paper_notes.md")
    if notes.exists():
        L += [notes.read_text()]
    (out / f"{stem}.md").write_text("\n".join(L) + "\n")
    return out / f"{stem}.md", out / f"{stem}.json"
