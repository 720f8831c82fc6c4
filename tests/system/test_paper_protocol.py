"""The reproduction's protocol for the combined-motion runs (issue #16): the dissertation's
ship-translation convention, ship_translation_frame = "ship" (docs/errata.md#e24).

Default run: which runs and which shipped parameter sets use it (every combined run's set,
Run37's included; the default run `Default` -- Run37's rig, pose and motion, the default
`dualcrane run` --, the sea state, the asymmetric example, the lab model and the accuracy
study keep "inertial"); the run log and the recorded parameters say so; the plant FMU declares and
checks the parameter; the report flags the copy-error rows; and the Table 4/5 targets on
the reference engine for a subset: Run30J, the run the convention changes most (-91 % ->
-1.2 %), about 45 s on an idle core -- each combined run takes that long, so one run is
what fits in a minute.  Slow: the targets through the FMUs, and for every combined run on
the core.
"""

import concurrent.futures as cf
import math
import multiprocessing as mp
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from dualcrane.core.plant import SHIP_TRANSLATION_FRAMES
from dualcrane.cosim import ssp
from dualcrane.experiments import paper
from dualcrane.experiments import paper_data as pd

ROOT = Path(__file__).resolve().parents[2]
SYSTEMS = Path(os.environ.get("DUALCRANE_SYSTEMS") or ROOT / "systems")

#: the issue's target: J_L+theta of Run28J, Run30J, Run33-Run37 within 10 % of Table 5
TARGET = paper.COMBINED_TARGET
#: what we measure under "ship" on the reference core (relative to Table 5): Run28J -2.5 %,
#: Run30J -1.2 %, Run33 +0.7 %, Run34 +3.2 %, Run35 -4.3 %, Run36 -0.4 %, Run37 +0.6 %;
#: through the FMUs within 0.25 % of these (Run33 +0.21 %).  The tolerance sits just above
#: the largest.
JLT_TOL = 0.05
#: J_L+theta of the same runs under "inertial" (today's physics): 46-91 % low; the
#: subset's: Run30J 0.0085 m (-91 %), Run37 0.0440 m (-44 %).  A test of the subset
#: must see the convention matter: the inertial value is off by more than this.
INERTIAL_OFF = 0.40
#: today's (inertial) values of the peak rates and tensions, validation/report.json before
#: issue #16; under "ship" each must be at least as close to Table 4/5 (measured: Run30J
#: hoist 0.31 -> 0.02 %, luff 0.11 -> 0.07 %, tension 0.75 -> 0.34 %; Run37 0.16 -> 0.15 %,
#: 0.34 -> 0.21 %, 0.54 -> 0.25 %)
TODAY = {
    "Run30J": {"hoist_rate_max": [3.496974114946601, 4.111999643526453],
               "luff_rate_max_deg_s": [5.9967663717042194, 7.468050209908075],
               "tension_max_kN": [9.818341011771524, 9.817117486935349]},
    "Run37": {"hoist_rate_max": [3.584875368813257, 4.2160276669466805],
              "luff_rate_max_deg_s": [6.134884922130064, 7.657521671425016],
              "tension_max_kN": [9.839365295813504, 9.837677457621211]},
}
#: the default run's subset
SUBSET = ("Run30J",)
#: median peak-rate/tension error of the combined runs, "ship" over "inertial": measured 0.29
MEDIAN_RATIO = 0.4


def _jlt_error(name, ours):
    return ours["J_L_theta"] / paper.paper_run_values(name)["J_L_theta"] - 1.0


def _peak_error(name, key, value):
    return max(np.atleast_1d(paper._compare_run_value(paper.paper_run_values(name)[key], value)))


# --- which runs, which sets -------------------------------------------------------------------
def _bound_frame(set_dir: Path):
    """The frame a set binds: its own plant.ssv's (a run's copy of the shared file), else
    None (the shared plant.ssv binds none: the FMU's default, "inertial")."""
    if not (set_dir / "plant.ssv").is_file():
        return None
    plant = {p.name: p.value for p in ssp.read_ssv(set_dir / "plant.ssv")}
    return plant.get("ship_translation_frame")


def _sets(system):
    return sorted(d for d in (SYSTEMS / system / "parameters").iterdir() if d.is_dir())


def test_the_dissertations_convention_only_where_pitch_meets_a_translation():
    from dualcrane.experiments import accuracy

    ship_runs = [n for n in pd.TABLE4 if paper.paper_scenario(n).ship_translation_frame == "ship"]
    assert ship_runs == ["Run27J", "Run28J", "Run29J", "Run30J", "Run32", "Run33", "Run34", "Run35", "Run36",
                         "Run37", "Run38"]
    assert paper.paper_scenario("Run26J").ship_translation_frame == "inertial"  # surge + heave: no pitch
    # the shipped sets: exactly those (Run37's too: it carries the dissertation's protocol,
    # the default run is `Default`, which stays physically consistent)
    for d in _sets("ik_compensation"):
        want = "ship" if d.name in ship_runs else None
        assert _bound_frame(d) == want, d.name
        if d.name in pd.TABLE4:
            assert paper.run_scenario(d.name).ship_translation_frame == (want or "inertial"), d.name
    assert paper.run_scenario("Run37").ship_translation_frame == "ship"
    assert paper.default_scenario().ship_translation_frame == "inertial"
    assert {p.name: p.value for p in ssp.read_ssv(SYSTEMS / "ik_compensation" / "parameters" / "plant.ssv")}.get(
        "ship_translation_frame") is None  # the shared plant file: the FMU's default, inertial
    for system in ("open_loop", "lab_model"):
        for d in _sets(system):
            assert _bound_frame(d) is None, (system, d.name)
    # the accuracy study's runs are single-axis: identical under both, bound to neither
    for name in accuracy.RUNS:
        assert not paper.frame_matters(name) and _bound_frame(SYSTEMS / "ik_compensation" / "parameters" / name) is None


def test_a_run_under_ship_says_so_in_its_log_and_its_recorded_parameters():
    from dualcrane.experiments.request import RunRequest
    from dualcrane.experiments.runner import RunError, run_one

    def run(**kw):
        lines = []
        res, m = run_one(RunRequest("t", engine="reference", stop_time=0.5, **kw), log=lines.append)
        assert res.error is None and m
        return res, lines

    res, lines = run(scenario="Run30J")
    assert res.info["ship_translation_frame"] == "ship"
    assert any("plant.ship_translation_frame = ship" in ln and "dissertation" in ln for ln in lines), lines
    res, lines = run(scenario="Run37")  # Run37's own set: the dissertation's protocol
    assert res.info["ship_translation_frame"] == "ship" and any("= ship" in ln for ln in lines)
    res, lines = run(scenario="Default")  # the default run: consistent
    assert res.info["ship_translation_frame"] == "inertial" and not any("ship_translation_frame" in ln for ln in lines)
    res, lines = run(scenario="Default", overrides=["plant.ship_translation_frame=ship"])
    assert res.info["ship_translation_frame"] == "ship" and any("= ship" in ln for ln in lines)
    with pytest.raises(RunError, match=r"parameter 'plant.ship_translation_frame' = 'Ship' is invalid: must be "
                                       r"'inertial' or 'ship'"):
        run(scenario="Run30J", overrides=["plant.ship_translation_frame=Ship"])


def test_the_plant_fmu_declares_and_checks_the_option(fmu_dir):
    """A String parameter (fixed, start "inertial", described); an unknown value ends the
    initialization with fmi2Error naming the variable; "ship" reaches the core: one step
    from rest with pitch and a ship acceleration equals PlantSimulator's under "ship"."""
    from fmpy import read_model_description

    from dualcrane.core import plant as core_plant
    from dualcrane.core.configurator import configure
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.motion.sinusoids import ShipState
    from dualcrane.core.statics import equilibrium_pose

    sys.path.insert(0, str(ROOT / "tests" / "fmu"))
    from fmu_helpers import ERROR, Instance, run_py

    path = fmu_dir / "DualCranePlant.fmu"
    v = {x.name: x for x in read_model_description(str(path)).modelVariables}["ship_translation_frame"]
    assert (v.type, v.causality, v.variability, v.start) == ("String", "parameter", "fixed", "inertial")
    assert "'inertial'" in v.description and "'ship'" in v.description and "pitch" in v.description
    status, logs = run_py("""
        inst = H.Instance(sys.argv[1], name="bad")
        inst.setup(0.0, ship_translation_frame="Ship")
        try:
            inst.fmu.exitInitializationMode()
            status = 0
        except H.FMICallException as e:
            status = e.status
        print(json.dumps([status, inst.logs]))
    """, str(path))
    errors = [m for s, _, m in logs if s == ERROR]
    assert status == ERROR and errors
    assert "parameter 'ship_translation_frame' = 'Ship' is invalid: must be 'inertial' or 'ship'" in errors[0]

    geom, th, a1, h = CraneGeometry(), math.radians(5.0), (0.4, 0.3), 0.01
    c = configure(geom, 5.0, 0.0, 0.0)
    crane = (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.0, 0.0, c.Lh2, 0.0, 0.0)
    inputs = dict(theta_s=th, x_s_ddot=a1[0], z_s_ddot=a1[1])
    got = {}
    for frame in SHIP_TRANSLATION_FRAMES:
        inst = Instance(path, name=f"plant_{frame}")
        try:
            inst.init(ship_translation_frame=frame, **inputs)
            inst.step(0.0, h)
            got[frame] = np.array(inst.get_many(["payload_x", "payload_z", "payload_theta",
                                                 "payload_x_dot", "payload_z_dot", "payload_theta_dot"]))
        finally:
            inst.free()
    ship = ShipState(x_ddot=a1[0], z_ddot=a1[1], theta=th)
    pose = equilibrium_pose(geom, ship.pose, c.beta1, c.beta2, c.Lh1, c.Lh2, guess=(c.x8, c.z8, c.theta_p))
    y0 = core_plant.project(geom, tuple(pose) + (0.0, 0.0, 0.0), ship, crane)
    for frame in SHIP_TRANSLATION_FRAMES:
        sim = core_plant.PlantSimulator(core_plant.PlantParams(geom, ship_translation_frame=frame), y0)
        want = np.array(sim.step(0.0, h, ship, crane))
        assert np.max(np.abs(got[frame] - want)) < 1e-12, (frame, got[frame] - want)  # same code: round-off
    assert np.max(np.abs(got["ship"][3:5] - got["inertial"][3:5])) > 1e-5  # the option acts


def test_the_report_flags_the_copy_error_rows_and_shows_both_conventions(tmp_path):
    """write_report on a synthetic report: paper / ours under ship / ours under inertial,
    the copy-error rows named with the row they were copied from, targets, the peak gap."""
    def values(jlt):
        return {"hoist_rate_max": [1.0, 1.0], "luff_rate_max_deg_s": [1.0, 1.0], "tension_max_kN": [10.0, 10.0],
                "torque_max_kNm": [300.0, 300.0], "power_max_kW": 30.0, "J_rate": 3.0, "J_power_kW": 9.0,
                "J_L_theta": jlt}
    runs, inertial = {}, {}
    for n in ("Run26J", "Run27J", "Run29J", "Run30J", "Run36", "Run37", "Run38"):
        runs[n] = dict(values(pd.TABLE5[n][6] * 1.01), ship_translation_frame=paper.dissertation_frame(n))
        if paper.frame_matters(n):
            inertial[n] = dict(values(pd.TABLE5[n][6] * 0.2), ship_translation_frame="inertial")
    runs["Run30J"]["J_L_theta"] = pd.TABLE5["Run30J"][6] * 0.8  # a target missed
    report = {"engine": "reference", "table2": [], "runs": runs, "runs_inertial": inertial, "calibration": {}}
    md, js = paper.write_report(report, tmp_path)
    text = md.read_text()
    section = text[text.index("## Combined-motion runs"):]
    jlt = section[section.index("### J_L+theta"):section.index("### Peak rates")]
    row = {ln.split("|")[1].strip(): ln for ln in jlt.splitlines() if ln.startswith("| Run")}
    for n, src in paper.JLT_COPIED_FROM.items():
        assert "copy error" in row[n] and f"ours for {src}" in row[n], row[n]
    assert "no frame convention can change" in row["Run26J"] and "identical (no pitch)" in row["Run26J"]
    assert "**not met** (20.0 %)" in row["Run30J"] and "| met |" in row["Run37"]
    assert "(-80.00 %)" in row["Run37"]  # ours under inertial, signed
    assert "**unexplained**" in section and "Tried here:" in section
    import json
    saved = json.loads(js.read_text())
    assert saved["runs"]["Run30J"]["ship_translation_frame"] == "ship"
    assert saved["runs_inertial"]["Run30J"]["ship_translation_frame"] == "inertial"


# --- the targets ---------------------------------------------------------------------------------
def _reproduce(tasks):
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn")) as ex:
        return dict(ex.map(paper._task, tasks))


def _check_run(name, ours):
    """J_L+theta within JLT_TOL (the issue's 10 % target), where today's consistent
    convention misses it by far, and the peak rates and tensions at least as close as today."""
    assert "error" not in ours and ours["ship_translation_frame"] == "ship", (name, ours)
    e = _jlt_error(name, ours)
    assert abs(e) <= JLT_TOL <= TARGET, f"{name}: J_L+theta {ours['J_L_theta']:.5f} m, {100 * e:+.2f} %"
    assert abs(TODAY_JLT[name] / paper.paper_run_values(name)["J_L_theta"] - 1.0) > INERTIAL_OFF
    for key, today in TODAY[name].items():
        e_ship, e_today = _peak_error(name, key, ours[key]), _peak_error(name, key, today)
        assert e_ship <= e_today + paper.SAME_ERROR, f"{name} {key}: {100 * e_today:.2f} % -> {100 * e_ship:.2f} %"


@pytest.mark.parametrize("name", SUBSET)
def test_the_combined_targets_on_the_reference_engine(name):
    _check_run(name, paper.reproduce_run(name))


#: today's J_L+theta of the subset (inertial), validation/report.json before issue #16, m
TODAY_JLT = {"Run30J": 0.008487014183827432, "Run37": 0.043976362500097184}


@pytest.mark.slow
def test_the_combined_targets_through_the_fmus(fmu_dir):
    got = _reproduce([("run", n, "fmpy") for n in paper.COMBINED_TARGET_RUNS])
    bad = []
    for n in paper.COMBINED_TARGET_RUNS:
        ours = got[("run", n, "fmpy")]
        assert "error" not in ours and ours["ship_translation_frame"] == "ship", (n, ours)
        e = _jlt_error(n, ours)
        if abs(e) > JLT_TOL:
            bad.append(f"{n}: {ours['J_L_theta']:.5f} m, {100 * e:+.2f} %")
    assert not bad, "; ".join(bad)


@pytest.mark.slow
def test_every_combined_run_on_the_core_under_both_conventions():
    """The targets for all of them on the core, and the peak rates and tensions of the
    combined runs closer to the table under "ship" than under "inertial" in the median
    (measured: 0.10 % against 0.35 %, ratio 0.29; 4 of the 42 values move the other way,
    by up to 0.6 points, listed in validation/report.md)."""
    names = [n for n in pd.TABLE4 if paper.frame_matters(n)]
    got = _reproduce([("run", n) for n in names] + [("run_inertial", n) for n in names])
    for n in TODAY:
        _check_run(n, got[("run", n)])
    for n in paper.COMBINED_TARGET_RUNS:
        e = _jlt_error(n, got[("run", n)])
        assert abs(e) <= JLT_TOL, (n, e)
    es, ei = [], []
    for n in names:
        for key in TODAY["Run30J"]:
            for kind, acc in (("run", es), ("run_inertial", ei)):
                acc += list(np.atleast_1d(paper._compare_run_value(paper.paper_run_values(n)[key], got[(kind, n)][key])))
    assert np.median(es) < MEDIAN_RATIO * np.median(ei), (np.median(es), np.median(ei))
