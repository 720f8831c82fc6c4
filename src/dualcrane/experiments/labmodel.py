"""The 1/32 scale model of Chapter VII on its hexapod, and Table 6.

Chapter VII compares, for five forcing scenarios, J_L+theta (mm) of the MATLAB
"Simulation", the measured "Model" and the "Input" (the ship motion itself, as if the
payload followed it), uncontrolled and with the inverse-kinematic (IK) control.  The
text gives the forcing, rho and the payload height, but **not** the dimensions of the
scale model, the run length, the ramp-in, the weighting W or the actuator model used in
the lab simulation.  Everything below that is not a quoted fact is an ASSUMPTION, chosen
by running the core reference engine (`dualcrane.engine.reference`) against Table 6's
Simulation column; the study is summarized in `STUDY` and in the generated report.

Facts (Chapter VII)
-------------------
* Froude scale lambda = 1/32 (Chapter VII introduction, Appendix E Table 7).  "The amplitudes of the input
  forcing were scaled by 1/32 and the period by 1/sqrt(32)" (Chapter VII, the description of the five scenarios).
* Forcing (the captions of Figures 142-181): surge 31.25 mm at 2.65 s, heave 31.25 mm at
  2.65 s, pitch 5 deg at 2.12 s, and all three together ("the same amplitude and period as
  in the single axis cases", Chapter VII on Figures 174-177).  These are the Froude images of full-scale 1 m at
  15 s and 5 deg at 12 s (15 / sqrt(32) = 2.652 s, 12 / sqrt(32) = 2.121 s).
* rho = 0, except the "Surge, rho=10" rows (rho = 10 deg; the second row's "rho=11" is a
  typo: the captions of Figures 154-157 say 10 deg).
* Payload "P8/1,z = 12.7 mm" in every caption.

Assumptions (and the evidence for each)
---------------------------------------
1. Geometry: the exact 1/32 image of the dissertation's full-scale rig (docs/errata.md#e25, #e1, #e2):
   ds = 36/32 = 1.125 m, Lb = 24 sqrt(2)/32 = 1.0607 m, dp1 = dp2 = 12/32 = 0.375 m,
   mp = 2000/32^3 = 61.0 g, Jp x lambda^5.  Evidence: the uncontrolled pitch and combined
   responses (Table 6: 243.1 and 230.3 mm) are driven by the pendulum near its resonance
   (12 s pitch, natural period 9.9 s) and need tall jib tips and long hoists: a payload
   with dp1 + dp2 = 0.375 m (dp = 6 m full scale) gives only 62-66 mm; the 1/32 rig gives
   144-173 mm, and a 37 m jib (Section V.B.1, before Eq. V.11, docs/errata.md#e2; Appendix E's "1/36-scale jib of slightly more than
   1 m" also points to a ~37 m real jib) gives 280-400 mm: Table 6 lies between the two
   jib lengths, i.e. its simulation used dimensions the text does not give.  The 1/32
   rig is kept because it is the only choice without a fitted number, and because it
   reproduces the *measured* uncontrolled model (Model column) to within 2-11 % for
   surge, pitch and combined.
2. Payload height: 12.7 mm *below* the jib hinges (Scenario.height = -12.7 mm; full scale
   -0.4064 m).  The captions' P8/1,z is the listing's z-down coordinate (docs/errata.md#e3): Section VI.A's 99 % statement and
   Figures 64-68 write "P8/1,z = -5 m" for runs that Table 2/4 list as 5 m above the
   hinges (Lh = 19 m).  The other sign changes the uncontrolled pitch/combined J by
   5-10 % (see STUDY).
3. Ship motion: sinusoids with the quintic ramp-in of `dualcrane.core.motion.sinusoids` over 5 s full scale
   (0.884 s lab), the ramp of the paper's closed-loop runs (docs/errata.md#e8, #e25); duration 200 s
   full scale (35.36 s lab).  Evidence: the Input column.  Surge and heave inputs of
   19.8 mm (steady state 2/pi x 31.25 = 19.89 mm) allow at most ~1 % ramp loss: 100 s
   with a 5 s ramp gives 19.37 mm (rounds to 19.4), 200 s gives 19.76 mm.
4. Metric lever (the length that turns theta_p into a displacement in J_theta and
   J_L+theta): half the payload length, 0.375 m at lab scale (12 m full scale), not
   dp1 + dp2 = 0.75 m.  Evidence: the Input column's pitch (20.0 mm) and combined
   (36.4 mm) values: with 0.375 m we get 20.54 and 36.80 mm, with 0.75 m 41.1 and 52.6 mm.
   (A lever of 0.36 m would fit all four input values to their printed digits, for many
   ramp/duration pairs; it has no physical basis, so the round 12 m / 32 is kept, and the
   pitch input is 2.7 % high.)  The lever is `LEVER_FRACTION` x payload length, so it
   scales with the rig (12 m at full scale).
5. Actuators: the dissertation's drive model (double pole at -500 rad/s, "time constant
   0.002 s", Eq. IV.12) used *unchanged at lab scale*, i.e. 500 rad/s in the lab scenario
   and 500 sqrt(lambda) = 88.4 rad/s in its full-scale equivalent.  Evidence: the
   controlled heave value 0.2 mm, which is pure actuator lag: 0.19 mm with 500 rad/s at lab
   scale, 0.03 mm with the Froude-scaled 2828 rad/s.
6. Weighting: the listing's constant power weights (`ik.LISTING_POWER_WEIGHTS`, what the
   full-scale "Identity" runs used) with their *numbers unchanged at lab scale*, as
   hard-coded in the MATLAB listing: full-scale W_scale = (1/lambda, 1/lambda, lambda,
   lambda), so that `engine.scaling.scale_scenario` hands the lab IK exactly the listing's W.
   W matters little: identity, Froude-scaled and unscaled power weights change the
   controlled pitch/combined J by at most 0.6 mm (25 %), far less than the gap to Table 6
   (STUDY).  IK row 3: the listing's J55/J56, as in
   `paper.run_scenario` (the derived row changes the controlled pitch J by 0.1 %).

Known differences (see `write_report`): uncontrolled surge -7 %, pitch/combined -33 to
-37 % (the geometry, assumption 1); "Surge, rho=10" uncontrolled: Table 6 prints 11.8 mm,
less than the input, which no rho in -10..20 deg and no geometry tried gives (a pendulum
forced below its resonance moves more than its suspension; the measured model, 38.8 mm,
agrees with our ~48 mm); controlled surge, pitch, combined: ours 2, 3.8 and 5 times lower
(rho = 10: 1.2 times; the full-scale combined-motion runs show the same under the default frame, docs/errata.md#e24;
the text mentions a "non-zero mean drift" of the simulated controlled pitch that our
engine does not show).

`table6` and `write_report` print nothing; pass ``progress`` for feedback.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.metrics import displacement_metrics, input_calibration
from dualcrane.core.plant import PlantParams
from dualcrane.engine.scaling import scale_scenario
from dualcrane.engine.scenario import Scenario
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid

#: Froude scale of the laboratory model (Chapter VII introduction).
LAMBDA = 1.0 / 32.0
_SQ = math.sqrt(LAMBDA)

CASES = ("Lab_surge", "Lab_surge_rho10", "Lab_heave", "Lab_pitch", "Lab_combined")
CONTROLS = ("off", "ik")
_TABLE_ROW = {"Lab_surge": "Surge", "Lab_surge_rho10": "Surge, rho=10", "Lab_heave": "Heave",
              "Lab_pitch": "Pitch", "Lab_combined": "Combined"}

#: Table 6 (Chapter VII), mm and percent, as printed.  "reduction" is
#: "Motion Reduction (%)": relative to input 100 (1 - J / J_input) (negative values are
#: printed in parentheses), relative to uncontrolled 100 (1 - J_controlled / J_uncontrolled).
TABLE6 = {
    "Lab_surge": {
        "input": 19.8,
        "uncontrolled": {"simulation": 45.7, "model": 38.9,
                         "reduction_vs_input": {"simulation": -130.8, "model": -96.5}},
        "controlled": {"simulation": 1.3, "model": 5.1,
                       "reduction_vs_input": {"simulation": 93.4, "model": 74.2},
                       "reduction_vs_uncontrolled": {"simulation": 97.2, "model": 86.9}}},
    "Lab_surge_rho10": {  # the controlled row is printed "Surge, rho=11" (typo)
        "input": 19.8,
        "uncontrolled": {"simulation": 11.8, "model": 38.8,
                         "reduction_vs_input": {"simulation": 40.4, "model": -96.0}},
        "controlled": {"simulation": 0.8, "model": 5.3,
                       "reduction_vs_input": {"simulation": 96.0, "model": 73.2},
                       "reduction_vs_uncontrolled": {"simulation": 93.2, "model": 86.3}}},
    "Lab_heave": {
        "input": 19.8,
        "uncontrolled": {"simulation": 19.8, "model": 20.6,
                         "reduction_vs_input": {"simulation": 0.0, "model": -4.0}},
        "controlled": {"simulation": 0.2, "model": 0.6,
                       "reduction_vs_input": {"simulation": 99.0, "model": 97.0},
                       "reduction_vs_uncontrolled": {"simulation": 99.0, "model": 97.1}}},
    "Lab_pitch": {
        "input": 20.0,
        "uncontrolled": {"simulation": 243.1, "model": 165.4,
                         "reduction_vs_input": {"simulation": -1115.5, "model": -727.0}},
        "controlled": {"simulation": 9.9, "model": 10.9,
                       "reduction_vs_input": {"simulation": 50.5, "model": 45.5},
                       "reduction_vs_uncontrolled": {"simulation": 95.9, "model": 93.4}}},
    "Lab_combined": {
        "input": 36.4,
        "uncontrolled": {"simulation": 230.3, "model": 162.3,
                         "reduction_vs_input": {"simulation": -532.7, "model": -345.9}},
        "controlled": {"simulation": 12.9, "model": 35.5,
                       "reduction_vs_input": {"simulation": 64.6, "model": 2.5},
                       "reduction_vs_uncontrolled": {"simulation": 94.4, "model": 78.1}}},
}
TABLE6_SOURCE = "Table 6"

# --- assumptions (full-scale equivalents; see the module docstring) ------------------------
#: Full-scale forcing: 1 m at 15 s (surge, heave), 5 deg at 12 s (pitch).
FULL_SURGE = (1.0, 15.0)
FULL_HEAVE = (1.0, 15.0)
FULL_PITCH_DEG = (5.0, 12.0)
#: Lab payload height above the jib hinges, m (the captions' P8/1,z = +12.7 mm, z down).
LAB_HEIGHT = -0.0127
#: Ramp-in and duration of the full-scale equivalent, s (lab: x sqrt(lambda)).
RAMP_TIME = 5.0
DURATION = 200.0
OUTPUT_STEP = 0.01
#: Actuator bandwidth of the lab simulation, rad/s (the dissertation's -500 rad/s double pole).
LAB_ACTUATOR_BANDWIDTH = 500.0
#: The IK weights: the listing's constant power weights with their lab-scale numbers.
W_SCHEME = "constant_power"
W_SCALE_FULL = (1.0 / LAMBDA, 1.0 / LAMBDA, LAMBDA, LAMBDA)
IK_ROW3 = "listing"
#: Metric lever = LEVER_FRACTION x (dp1 + dp2): 0.375 m at lab scale, 12 m full scale.
LEVER_FRACTION = 0.5
#: The rho of each case, deg.
RHO_DEG = {"Lab_surge": 0.0, "Lab_surge_rho10": 10.0, "Lab_heave": 0.0, "Lab_pitch": 0.0, "Lab_combined": 0.0}

#: What was tried (exploratory runs with the core reference engine, lab mm; J at 100 s / 200 s
#: full-scale duration, 5 s ramp, metric lever 0.375 m unless stated).  Reproduced in the report.
STUDY = {
    "uncontrolled": [
        ("1/32 rig, payload 12.7 mm below the hinges (adopted)",
         {"Lab_surge": (39.7, 42.4), "Lab_surge_rho10": (48.7, 47.9), "Lab_pitch": (173.3, 162.4),
          "Lab_combined": (157.1, 144.1)}),
        ("1/32 rig, payload 12.7 mm above the hinges",
         {"Lab_surge": (40.3, 40.3), "Lab_surge_rho10": (46.6, 46.6), "Lab_pitch": (161.1, 158.6),
          "Lab_combined": (146.6, 147.3)}),
        ("payload dp1 + dp2 = 0.375 m (dp = 6 m full scale), 12.7 mm above",
         {"Lab_surge": (31.8, 32.0), "Lab_surge_rho10": (37.1, 39.1), "Lab_pitch": (61.6, 63.8),
          "Lab_combined": (65.9, 64.6)}),
        ("jib 37 m / 32 (Section V.B.1), 12.7 mm above",
         {"Lab_surge": (48.4, 47.7), "Lab_surge_rho10": (50.3, 54.4), "Lab_pitch": (315.8, 314.1),
          "Lab_combined": (282.3, 282.1)}),
        ("jib 37 m / 32 (Section V.B.1), 12.7 mm below",
         {"Lab_surge": (49.4, 48.2), "Lab_surge_rho10": (52.4, 54.9), "Lab_pitch": (402.4, 352.6),
          "Lab_combined": (363.6, 327.0)}),
        ("1/32 rig, payload 125 mm below the hinges (4 m full scale; contradicts the captions)",
         {"Lab_surge": (48.6, 47.7), "Lab_surge_rho10": (52.5, 55.0), "Lab_pitch": (269.7, 269.0),
          "Lab_combined": (242.9, 242.5)}),
    ],
    "controlled": [
        ("lab actuators 500 rad/s, Froude-scaled power weights, 12.7 mm below",
         {"Lab_surge": (0.53, 0.62), "Lab_surge_rho10": (0.59, 0.65), "Lab_heave": (0.19, 0.19),
          "Lab_pitch": (2.25, 2.32), "Lab_combined": (2.16, 2.38)}),
        ("lab actuators 500 rad/s, unscaled power weights, 12.7 mm above",
         {"Lab_surge": (0.54, 0.62), "Lab_surge_rho10": (0.58, 0.67), "Lab_heave": (0.19, 0.19),
          "Lab_pitch": (2.18, 2.48), "Lab_combined": (2.05, 2.46)}),
        ("lab actuators 500 rad/s, W = I (Froude-scaled), 12.7 mm above",
         {"Lab_surge": (0.53, 0.59), "Lab_surge_rho10": (0.57, 0.63), "Lab_heave": (0.19, 0.19),
          "Lab_pitch": (1.98, 1.96), "Lab_combined": (1.96, 2.02)}),
        ("Froude-scaled actuators (2828 rad/s at lab scale), 12.7 mm above",
         {"Lab_surge": (0.09, 0.11), "Lab_surge_rho10": (0.10, 0.11), "Lab_heave": (0.03, 0.03),
          "Lab_pitch": (0.36, 0.38), "Lab_combined": (0.36, 0.40)}),
        ("jib 37 m / 32, lab actuators 500 rad/s, 12.7 mm above",
         {"Lab_surge": (0.58, 0.63), "Lab_surge_rho10": (0.60, 0.68), "Lab_heave": (0.19, 0.19),
          "Lab_pitch": (3.19, 3.61), "Lab_combined": (3.26, 3.76)}),
    ],
    "input": [
        ("lever 0.375 m, 5 s ramp, 100 s", {"Lab_surge": 19.37, "Lab_heave": 19.37, "Lab_pitch": 20.45,
                                            "Lab_combined": 36.21}),
        ("lever 0.375 m, 5 s ramp, 200 s (adopted)", {"Lab_surge": 19.76, "Lab_heave": 19.76, "Lab_pitch": 20.54,
                                                      "Lab_combined": 36.80}),
        ("lever 0.75 m (dp1 + dp2), 5 s ramp, 200 s", {"Lab_surge": 19.76, "Lab_heave": 19.76, "Lab_pitch": 41.08,
                                                       "Lab_combined": 52.62}),
        ("lever 0.36 m, 3 s ramp, 191 s (best fit, no physical basis)",
         {"Lab_surge": 19.80, "Lab_heave": 19.80, "Lab_pitch": 20.00, "Lab_combined": 36.40}),
    ],
}


def _check_case(case: str) -> None:
    if case not in CASES:
        raise KeyError(f"unknown lab case {case!r}; known: {', '.join(CASES)}")


def _check_control(control: str) -> None:
    if control not in CONTROLS:
        raise ValueError(f"control={control!r} is not 'ik' or 'off'")


def full_scale_ship(case: str) -> ShipMotion:
    """The full-scale ship motion of a case (sinusoids, 5 s quintic ramp)."""
    _check_case(case)
    S = Sinusoid("surge", FULL_SURGE[0], FULL_SURGE[1])
    H = Sinusoid("heave", FULL_HEAVE[0], FULL_HEAVE[1])
    P = Sinusoid("pitch", math.radians(FULL_PITCH_DEG[0]), FULL_PITCH_DEG[1])
    comps = {"Lab_surge": (S,), "Lab_surge_rho10": (S,), "Lab_heave": (H,), "Lab_pitch": (P,),
             "Lab_combined": (S, H, P)}[case]
    return ShipMotion(comps, RAMP_TIME)


def full_scale_scenario(case: str, control: str = "ik") -> Scenario:
    """The full-scale equivalent of a Table 6 case (its Froude image at lambda = 1 / LAMBDA):
    the dissertation's rig, payload 0.4064 m below the hinges, the case's rho, sinusoidal
    ship motion, actuators at 500 sqrt(lambda) rad/s and W_SCALE_FULL (see the module
    docstring), 200 s."""
    _check_case(case)
    _check_control(control)
    rho = RHO_DEG[case]
    ship = full_scale_ship(case)
    return Scenario(
        name=f"{case}_full", plant=PlantParams(CraneGeometry()), height=LAB_HEIGHT / LAMBDA,
        rho_I=math.radians(rho), ship=ship, control=control, W=W_SCHEME, W_scale=W_SCALE_FULL,
        ik_row3=IK_ROW3, actuator_bandwidth=LAB_ACTUATOR_BANDWIDTH * _SQ,
        duration=DURATION, output_step=OUTPUT_STEP,
        description=_describe(case, control, ship, LAB_HEIGHT / LAMBDA, 1.0, "full-scale equivalent"))


def _describe(case, control, ship, height, unit, what):
    """One-line description; lengths in m (unit 1) or mm (unit 1e-3)."""
    u = "m" if unit == 1.0 else "mm"
    parts = [f"{c.dof} {math.degrees(c.amplitude):g} deg / {c.period:.4g} s" if c.dof == "pitch"
             else f"{c.dof} {c.amplitude / unit:.4g} {u} / {c.period:.4g} s" for c in ship.components]
    return (f"Table 6 {_TABLE_ROW[case]} ({'IK control' if control == 'ik' else 'uncontrolled'}), {what}: "
            f"{', '.join(parts)}, rho {RHO_DEG[case]:g} deg, payload {-height / unit:.4g} {u} below the hinges")


def lab_scenario(case: str, control: str = "ik") -> Scenario:
    """A Table 6 case at lab scale: `engine.scaling.scale_scenario` of `full_scale_scenario` with
    LAMBDA, named after the case (the uncontrolled twin keeps the name, control 'off')."""
    sc = scale_scenario(full_scale_scenario(case, control), LAMBDA, name=case)
    return sc.with_(description=_describe(case, control, sc.ship, sc.height, 1e-3, "1/32 scale model"))


def metric_lever(sc: Scenario) -> float:
    """The lever of J_theta and J_L+theta for a lab scenario (either scale), m."""
    return LEVER_FRACTION * sc.geom.payload_length


def metrics_of(columns: dict, sc: Scenario) -> dict:
    """Displacement metrics (SI) of a result's columns with the lab metric lever."""
    return displacement_metrics(columns["time"], columns["payload_x"], columns["payload_z"],
                                columns["payload_theta"], metric_lever(sc))


def input_j(sc: Scenario) -> float:
    """J_L+theta of the ship motion itself (Table 6's Input column), m, sampled like a run."""
    n = int(math.floor(sc.duration / sc.output_step + 1e-9)) + 1
    t = np.arange(n) * sc.output_step
    st = [sc.ship.evaluate(float(tt)) for tt in t]
    return input_calibration(t, [s.x for s in st], [s.z for s in st], [s.theta for s in st],
                             metric_lever(sc), include_pitch=True)


def reference_run(sc: Scenario) -> dict:
    """Default runner of `table6`: the core reference engine, lab metric lever (SI)."""
    from dualcrane.engine.reference import simulate
    res = simulate(sc)
    out = metrics_of(res.columns, sc)
    out["wall_time_s"] = res.info.get("wall_time_s")
    if res.error is not None:
        out["error"] = str(res.error)
    return out


def _as_metrics(value, sc: Scenario) -> dict:
    """A runner's answer as a metrics dict: a dict is taken as it is (its J_l_theta must use
    `metric_lever`); an object with ``columns`` (a Result) is evaluated with metrics_of."""
    if isinstance(value, dict):
        return value
    cols = getattr(value, "columns", None)
    if cols is None:
        raise TypeError(f"run() returned {type(value).__name__}; expected a metrics dict or a Result")
    out = metrics_of(cols, sc)
    err = getattr(value, "error", None)
    if err is not None:
        out["error"] = str(err)
    return out


def _rel(ours, paper):
    if ours is None or paper is None:
        return None
    if paper == 0.0:
        return 0.0 if abs(ours) < 0.05 else math.inf
    return (ours - paper) / abs(paper)


def _reduction(j, ref):
    return None if j is None or not ref else 100.0 * (1.0 - j / ref)


def _task(item):
    case, control = item
    sc = lab_scenario(case, control)
    return item, reference_run(sc)


def fmpy_request(sc: Scenario, flavor: str = "native"):
    """The FMU run of a Table 6 case: the shipped systems/lab_model set of its name (control
    off: open_loop with the same set), as `dualcrane lab --engine fmpy` runs it."""
    from dualcrane.experiments.request import RunRequest
    control = "on" if sc.control == "ik" else "off"
    label = sc.name if control == "on" else f"{sc.name}_off"
    return RunRequest(label, scenario=sc.name, control=control, engine="fmpy", flavor=flavor)


def _fmpy_task(item, request):
    """On a Dask worker: a case's FMU run from its archive (`fmpy_request`, travelled:
    `dualcrane.experiments.parallel.map_travelling`; a text: why it could not be packaged),
    as metrics like `_as_metrics` makes of the CLI runner's result."""
    from types import SimpleNamespace

    from dualcrane.core.results import FROM_CSV
    from dualcrane.experiments.runner import run_one
    case, control = item
    sc = lab_scenario(case, control)
    if isinstance(request, str):
        return item, {"J_l_theta": None, "error": request}
    res, _ = run_one(request)
    return item, _as_metrics(SimpleNamespace(columns={FROM_CSV.get(k, k): v for k, v in res.columns.items()},
                                             error=res.error), sc)


def table6(run=None, progress=None, jobs: int = 1, engine: str = "reference", scheduler=None,
           flavor: str = "native") -> dict:
    """Run the ten Table 6 cases (5 cases x uncontrolled / IK) at lab scale and compare.

    run(scenario) -> metrics dict in SI units with ``J_l_theta`` computed with
    `metric_lever` (or a Result, evaluated with `metrics_of`); default `reference_run`.
    jobs > 1 runs the default runner in that many processes.  progress(i, n, label) is
    called after each run.  Returns (mm and percent) per case: the input J (ours and the
    table's), per control the simulated J, the table's simulation and model values, our
    relative differences from both, and the reductions relative to the input and (IK) to
    the uncontrolled run as Table 6 defines them, ours next to the table's; ``engine`` is
    the label of what ``run`` runs (for the report), and ``motion_base`` what each case asks
    of the hexapod.
    """
    items = [(case, control) for case in CASES for control in CONTROLS]
    results = {}
    wall0 = _time.perf_counter()
    from dualcrane.experiments.scheduler import Scheduler, parse_scheduler
    sched = scheduler if isinstance(scheduler, Scheduler) or not scheduler else parse_scheduler(scheduler, jobs)
    if run is None and engine == "fmpy":  # on a Dask scheduler: the runs travel with their files (#14)
        if sched is None or sched.kind == "processes":
            raise ValueError("table6(engine='fmpy') without a runner is for a Dask scheduler (local:N, tcp://); "
                             "on local processes give run= (the CLI's runner)")
        from dualcrane.experiments.parallel import map_travelling
        results = dict(map_travelling(_fmpy_task, items, [fmpy_request(lab_scenario(*i), flavor) for i in items],
                                      sched, progress and (lambda i, n, item: progress(i, n, f"{item[0]} ({item[1]})"))))
    elif run is None and (jobs > 1 or scheduler):
        from dualcrane.experiments.parallel import map_tasks
        results = dict(map_tasks(_task, items, jobs, progress and (
            lambda i, n, item: progress(i, n, f"{item[0]} ({item[1]})")), scheduler=scheduler))
    else:
        runner = run or reference_run
        for i, (case, control) in enumerate(items):
            sc = lab_scenario(case, control)
            results[(case, control)] = _as_metrics(runner(sc), sc)
            if progress:
                progress(i + 1, len(items), f"{case} ({control})")
    out = {"lambda": LAMBDA, "source": TABLE6_SOURCE, "assumptions": assumptions(), "cases": {},
           "wall_time_s": _time.perf_counter() - wall0, "engine": engine,
           "motion_base": {case: motion_base(case) for case in CASES}}
    for case in CASES:
        paper = TABLE6[case]
        j_in = 1e3 * input_j(lab_scenario(case, "off"))
        row = {"input_mm": j_in, "table_input_mm": paper["input"],
               "input_rel_diff": _rel(j_in, paper["input"])}
        for control, key in (("off", "uncontrolled"), ("ik", "controlled")):
            m = results[(case, control)]
            j = 1e3 * m["J_l_theta"] if m.get("J_l_theta") is not None else None
            p = paper[key]
            entry = {"simulated_mm": j, "table_simulation_mm": p["simulation"], "table_model_mm": p["model"],
                     "rel_diff_simulation": _rel(j, p["simulation"]), "rel_diff_model": _rel(j, p["model"]),
                     "reduction_vs_input_pct": _reduction(j, j_in),
                     "table_reduction_vs_input_pct": dict(p["reduction_vs_input"])}
            if m.get("error"):
                entry["error"] = m["error"]
            if m.get("wall_time_s") is not None:
                entry["wall_time_s"] = m["wall_time_s"]
            row[key] = entry
        c, u = row["controlled"], row["uncontrolled"]
        c["reduction_vs_uncontrolled_pct"] = _reduction(c["simulated_mm"], u["simulated_mm"])
        c["table_reduction_vs_uncontrolled_pct"] = dict(paper["controlled"]["reduction_vs_uncontrolled"])
        out["cases"][case] = row
    return out


def motion_base(case: str) -> dict:
    """What the case asks of the hexapod (assumed geometry, `dualcrane.core.hexapod`): the
    largest |stroke|, |rate|, |acceleration| over the six legs (mm, mm/s, mm/s^2), the
    Appendix F limits in the same units and the violations (none expected: 31.25 mm and
    5 deg are inside the specified +-1.5 in surge, +-3 in heave, +-10 deg pitch)."""
    from dualcrane.core import hexapod
    sc = lab_scenario(case, "off")
    n = int(math.floor(sc.duration / sc.output_step + 1e-9)) + 1
    traj = hexapod.trajectory(sc.ship, np.arange(n) * sc.output_step)
    lim = hexapod.HexapodLimits()
    report = hexapod.check_limits(traj, lim, raise_error=False)
    return {"stroke_max_mm": 1e3 * float(np.max(np.abs(traj.legs.stroke))),
            "rate_max_mm_s": 1e3 * float(np.max(np.abs(traj.legs.rate))),
            "acceleration_max_mm_s2": 1e3 * float(np.max(np.abs(traj.legs.acceleration))),
            "limits_mm": {"stroke": 1e3 * lim.stroke, "rate": 1e3 * lim.speed, "acceleration": 1e3 * lim.acceleration},
            "violations": [str(v) for v in report.violations]}


def assumptions() -> list:
    """The assumed lab dimensions and settings: (quantity, lab value, full-scale value, evidence)."""
    full = full_scale_scenario("Lab_surge")
    lab = lab_scenario("Lab_surge")
    g, gl = full.geom, lab.geom
    mm = lambda v: f"{1e3 * v:.4g} mm"  # noqa: E731
    return [
        ("crane spacing ds1 = ds2", mm(gl.ds1), f"{g.ds1:g} m", "ASSUMED: 1/32 of the paper rig (docs/errata.md#e25)"),
        ("jib length Lb1 = Lb2", mm(gl.Lb1), f"{g.Lb1:.4f} m", "ASSUMED: 1/32 of 24 sqrt(2) m; see the study for 37 m"),
        ("payload half-lengths dp1 = dp2", mm(gl.dp1), f"{g.dp1:g} m",
         "ASSUMED: 1/32 of the paper rig; dp1 + dp2 = 0.375 m gives 1/4 of the pitch response"),
        ("payload mass mp", f"{1e3 * gl.mp:.4g} g", f"{g.mp:g} kg", "ASSUMED: Froude (lambda^3)"),
        ("payload inertia Jp", f"{gl.Jp:.4g} kg m^2", f"{g.Jp:.6g} kg m^2", "ASSUMED: Froude (lambda^5)"),
        ("payload height (above hinges)", mm(lab.height), f"{full.height:g} m",
         "captions: P8/1,z = 12.7 mm, z down as Section VI.A / Fig. 64 ('-5 m' = 5 m above; docs/errata.md#e3)"),
        ("rho", "0 (10 deg for Surge, rho=10)", "same", "captions"),
        ("forcing", "31.25 mm / 2.652 s, 5 deg / 2.121 s", "1 m / 15 s, 5 deg / 12 s", "captions, Chapter VII"),
        ("ramp-in (quintic)", f"{lab.ship.ramp_time:.4g} s", f"{full.ship.ramp_time:g} s",
         "ASSUMED: the paper's closed-loop ramp (docs/errata.md#e8)"),
        ("duration", f"{lab.duration:.4g} s", f"{full.duration:g} s",
         "ASSUMED: Input column (19.8 mm needs < ~1 % ramp loss)"),
        ("output step (Euler sums)", f"{1e3 * lab.output_step:.4g} ms", f"{full.output_step:g} s", "as the paper runs"),
        ("metric lever in J_theta, J_L+theta", mm(metric_lever(lab)), f"{metric_lever(full):g} m",
         "ASSUMED: Input column (pitch 20.0, combined 36.4 mm); dp1 + dp2 gives 41 / 53 mm"),
        ("actuators (double pole)", f"{lab.actuator_bandwidth:g} rad/s", f"{full.actuator_bandwidth:.4g} rad/s",
         "ASSUMED: Eq. IV.12 unchanged at lab scale; controlled heave 0.2 mm"),
        ("IK weights W", "listing's constant power weights (numbers unchanged)",
         f"same x diag({W_SCALE_FULL[0]:g}, {W_SCALE_FULL[1]:g}, 1/{1 / W_SCALE_FULL[2]:g}, 1/{1 / W_SCALE_FULL[3]:g})",
         "ASSUMED: the MATLAB listing's hard-coded W; other W change the controlled J by <= 0.6 mm"),
        ("IK row 3", "listing's J55/J56", "same", "as paper.run_scenario; the derived row differs by 0.1 %"),
    ]


# --- report -------------------------------------------------------------------------------

def _f(v, nd=1):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{nd}f}"


def _pct(r):
    if r is None:
        return "-"
    if math.isinf(r):
        return "inf"
    return f"{100 * r:+.1f} %" if abs(r) < 0.1 else f"{100 * r:+.0f} %"


def _red(v):
    """A reduction as Table 6 prints it: negative values in parentheses."""
    if v is None:
        return "-"
    return f"({-v:.1f})" if v < 0 else f"{v:.1f}"


_EXPLAIN = {
    ("Lab_surge", "uncontrolled"):
        "A pendulum (hoists {lh:.0f} mm, natural period {tn:.2f} s) forced below its resonance at 2.65 s, plus "
        "its undamped free swing. Ours ({ours:.1f}) is {d_sim} from the table's simulation and {d_model} from the "
        "measured model. The table's simulation probably used a somewhat taller rig: a 37 m / 32 jib gives "
        "48 mm (study below).",
    ("Lab_surge", "controlled"):
        "The residual is actuator lag plus the IK's neglect of the payload's inertia. Ours ({ours:.2f}) is "
        "{d_sim} from the table. None of the settings tried (W, payload sensing, IK row 3, jib length) brings it "
        "up to 1.3 mm.",
    ("Lab_surge_rho10", "uncontrolled"):
        "Not reproduced. Table 6's 11.8 mm is less than the input (19.8 mm), yet the payload is a pendulum forced "
        "below its resonance, which must move more than its suspension. No rho between -10 and 20 deg gives less "
        "than 35 mm. The measured model (38.8 mm) sides with ours ({ours:.1f}, {d_model} from it), so the "
        "printed simulation value is probably wrong; it is self-consistent with the printed reductions "
        "(40.4 %, 93.2 %).",
    ("Lab_surge_rho10", "controlled"):
        "The same mechanism as the rho = 0 surge. Ours ({ours:.2f}) is {d_sim} from the table.",
    ("Lab_heave", "uncontrolled"):
        "Exact: with symmetric cables the payload follows the heave rigidly, so J equals the input J (an analytic "
        "result, asserted to 1e-9 in the tests). The table's 19.8 is matched to the printed digit.",
    ("Lab_heave", "controlled"):
        "Pure actuator lag. It is reproduced ({ours:.2f} mm) only with the dissertation's 500 rad/s actuators "
        "at lab scale; Froude-scaled actuators give 0.03 mm.",
    ("Lab_pitch", "uncontrolled"):
        "Pitch moves the jib tips horizontally by (tip height) x theta_s. With a 12 s full-scale period close to "
        "the pendulum's resonance, the payload swings far more than the input, and the result is very sensitive "
        "to the tip height and hoist length: the 1/32 rig gives {ours:.0f} mm ({d_sim}), a 37 m / 32 jib 1.3-1.6 "
        "times the table's value. Ours is {d_model} from the measured model.",
    ("Lab_pitch", "controlled"):
        "Ours ({ours:.2f}) is {d_sim} from the table. The text says the simulated controlled pitch had a "
        "'non-zero mean drift'; our engine (adaptive, rtol 1e-10 or tighter) shows none. The full-scale "
        "combined-motion runs show a gap of the same kind under the default frame (docs/errata.md#e24).",
    ("Lab_combined", "uncontrolled"):
        "Dominated by the pitch-driven swing, hence the same geometry sensitivity and the same gap as the pitch "
        "case ({d_sim}). Ours is {d_model} from the measured model.",
    ("Lab_combined", "controlled"):
        "As for the pitch case: ours ({ours:.2f}) is {d_sim} from the table (the table's full-scale "
        "combined runs are 1.6-10 times higher than ours too under the default frame, docs/errata.md#e24).",
}


def write_report(table: dict, md_path, json_path) -> tuple:
    """Write the markdown section "Table 6: the 1/32 scale model" and the JSON numbers."""
    import json
    from pathlib import Path
    md_path, json_path = Path(md_path), Path(json_path)
    md_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    lab = lab_scenario("Lab_surge", "off")
    c0 = lab.configuration()
    lh = c0.Lh1
    tn = 2 * math.pi * math.sqrt(lh / lab.geom.g)
    cases = table["cases"]
    L = ["## Table 6: the 1/32 scale model", "",
         f"Chapter VII ({TABLE6_SOURCE}) compares J_L+theta (mm) of the dissertation's simulation and of the "
         "measured 1/32 scale model on a hexapod, uncontrolled and with the IK control, for five forcing cases. "
         "The text gives the forcing, rho and the payload height but not the model's dimensions, the run length, "
         "the weights or the actuator model: the values marked ASSUMED below were chosen by running the core "
         "reference engine against Table 6's simulation column (`dualcrane.experiments.labmodel`, which documents the "
         "evidence). Every lab scenario is the exact Froude image (lambda = 1/32, `engine.scaling.scale_scenario`) of "
         "its full-scale equivalent.", "",
         "### Assumed model", "", "| quantity | lab model | full-scale equivalent | source |", "|---|---|---|---|"]
    for q, v_lab, v_full, ev in table.get("assumptions") or assumptions():
        L.append(f"| {q} | {v_lab} | {v_full} | {ev} |")
    L += ["", f"At rest (rho = 0) the hoists are {1e3 * lh:.1f} mm long and the jibs at "
          f"{math.degrees(c0.beta1):.1f} deg: a {tn:.2f} s pendulum (full scale {tn / _SQ:.2f} s).", "",
          "### Ours versus Table 6", "",
          "J_L+theta in mm; rel. diff = (ours - table) / table.", "",
          "| case | control | input: ours / table | ours | Table 6 simulation | rel. diff | Table 6 model "
          "| ours vs model |", "|---|---|---|---|---|---|---|---|"]
    for case in CASES:
        row = cases[case]
        for key in ("uncontrolled", "controlled"):
            e = row[key]
            nd = 2 if (e["simulated_mm"] is not None and e["simulated_mm"] < 10) else 1
            err = f" (error: {e['error']})" if e.get("error") else ""
            L.append(f"| {_TABLE_ROW[case]} | {key} | {_f(row['input_mm'], 2)} / {_f(row['table_input_mm'])} | "
                     f"{_f(e['simulated_mm'], nd)}{err} | {_f(e['table_simulation_mm'])} | "
                     f"{_pct(e['rel_diff_simulation'])} | {_f(e['table_model_mm'])} | {_pct(e['rel_diff_model'])} |")
    L += ["", "### Motion reduction (%)", "",
          "Relative to input: 100 (1 - J / J_input); relative to uncontrolled: 100 (1 - J_IK / J_off); "
          "negative values in parentheses, as in Table 6. Each cell: ours / table simulation / table model.", "",
          "| case | control | relative to input | relative to uncontrolled |", "|---|---|---|---|"]
    for case in CASES:
        row = cases[case]
        for key in ("uncontrolled", "controlled"):
            e = row[key]
            ti = e["table_reduction_vs_input_pct"]
            vs_in = f"{_red(e['reduction_vs_input_pct'])} / {_red(ti['simulation'])} / {_red(ti['model'])}"
            if key == "controlled":
                tu = e["table_reduction_vs_uncontrolled_pct"]
                vs_unc = (f"{_red(e['reduction_vs_uncontrolled_pct'])} / {_red(tu['simulation'])} / "
                          f"{_red(tu['model'])}")
            else:
                vs_unc = "-"
            L.append(f"| {_TABLE_ROW[case]} | {key} | {vs_in} | {vs_unc} |")
    L += ["", "### The differences, case by case", ""]
    for case in CASES:
        for key in ("uncontrolled", "controlled"):
            e = cases[case][key]
            if e["simulated_mm"] is None:
                L.append(f"- **{_TABLE_ROW[case]}, {key}**: no result ({e.get('error', 'no value')})")
                continue
            L.append(f"- **{_TABLE_ROW[case]}, {key}**: " + _EXPLAIN[(case, key)].format(
                lh=1e3 * lh, tn=tn, ours=e["simulated_mm"], d_sim=_pct(e["rel_diff_simulation"]),
                d_model=_pct(e["rel_diff_model"])))
    mb = table.get("motion_base")
    if mb:
        lim = next(iter(mb.values()))["limits_mm"]
        L += ["", "### The motion base", "",
              "What each case asks of the hexapod (`dualcrane.core.hexapod`, assumed joint geometry: Appendix F gives "
              "none; the ShipMotion FMU outputs these leg signals next to the payload motion in every lab run), "
              f"largest over the six legs, against the Appendix F limits (stroke +-{lim['stroke']:.1f} mm, "
              f"{lim['rate']:.0f} mm/s, {lim['acceleration']:.0f} mm/s2):", "",
              "| case | max stroke (mm) | max leg rate (mm/s) | max leg acceleration (mm/s2) | limits |",
              "|---|---|---|---|---|"]
        for case in CASES:
            m = mb[case]
            ok = "within" if not m["violations"] else "; ".join(m["violations"])
            L.append(f"| {_TABLE_ROW[case]} | {m['stroke_max_mm']:.1f} | {m['rate_max_mm_s']:.0f} | "
                     f"{m['acceleration_max_mm_s2']:.0f} | {ok} |")
    L += ["", "Input column: surge and heave 19.76 mm (table 19.8) need a ramp-in that costs < ~1 % of the run, "
          "hence the 200 s (35.4 s lab) duration; pitch and combined are 2.7 % and 1.1 % high with the 0.375 m lever "
          "(0.75 m = dp1 + dp2 would give 41.1 and 52.6 mm; 0.36 m would fit all four to their digits).", "",
          "### What was tried", "",
          "Exploratory runs of the core reference engine (lab mm, J after 100 s / 200 s full scale = 17.7 s / "
          "35.4 s lab, 5 s ramp, lever 0.375 m). Uncontrolled:", "",
          "| variant | Surge | Surge, rho=10 | Pitch | Combined |", "|---|---|---|---|---|"]
    for label, vals in STUDY["uncontrolled"]:
        cells = [" / ".join(f"{x:g}" for x in vals[c]) if c in vals else "-"
                 for c in ("Lab_surge", "Lab_surge_rho10", "Lab_pitch", "Lab_combined")]
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    L.append("| **adopted (this run, 200 s only)** | " + " | ".join(
        _f(cases[c]["uncontrolled"]["simulated_mm"]) for c in ("Lab_surge", "Lab_surge_rho10", "Lab_pitch",
                                                               "Lab_combined")) + " |")
    L.append("| Table 6 simulation | 45.7 | 11.8 | 243.1 | 230.3 |")
    L.append("| Table 6 model | 38.9 | 38.8 | 165.4 | 162.3 |")
    L += ["", "Controlled:", "", "| variant | Surge | Surge, rho=10 | Heave | Pitch | Combined |",
          "|---|---|---|---|---|---|"]
    for label, vals in STUDY["controlled"]:
        cells = [" / ".join(f"{x:g}" for x in vals[c]) if c in vals else "-"
                 for c in ("Lab_surge", "Lab_surge_rho10", "Lab_heave", "Lab_pitch", "Lab_combined")]
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    L.append("| **adopted (this run, 200 s only)** | " + " | ".join(
        _f(cases[c]["controlled"]["simulated_mm"], 2) for c in CASES) + " |")
    L.append("| Table 6 simulation | 1.3 | 0.8 | 0.2 | 9.9 | 12.9 |")
    L += ["", "The weighting changes the controlled pitch and combined J by up to 25 % (0.6 mm, rows above); the "
          "IK's 'reference' payload sensing (no payload sensor) changes it by < 3 %, the derived IK row 3 by 0.1 %.",
          "",
          f"Engine: {table.get('engine', 'reference')}; wall time of the ten runs: "
          f"{table.get('wall_time_s', float('nan')):.0f} s. Regenerate with `dualcrane lab` "
          "(`--engine fmpy`: the same through the FMUs of systems/lab_model).", ""]
    md_path.write_text("\n".join(L) + "\n")
    clean = {k: v for k, v in table.items() if k != "assumptions"}
    clean["assumptions"] = [dict(zip(("quantity", "lab", "full_scale", "source"), a))
                            for a in (table.get("assumptions") or assumptions())]
    json_path.write_text(json.dumps(clean, indent=1, default=_json_default) + "\n")
    return md_path, json_path


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(f"not JSON serializable: {type(v).__name__}")


__all__ = ["LAMBDA", "CASES", "TABLE6", "full_scale_scenario", "lab_scenario", "metric_lever", "metrics_of",
           "input_j", "reference_run", "motion_base", "table6", "write_report", "assumptions"]
