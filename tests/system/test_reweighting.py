"""Reweighting on line after a drive fault (issue 15): luff1 sticks, the IK's weight on it
rises (ramped, `dualcrane.cosim.schedule`), and the compensation goes on with the other
three drives.  Both engines: our master on the FMUs (``engine fmpy``) and the reference.

Default suite: a shortened copy of the shipped runs (fault at 2 s, W_11 x10^6 from 2.5 s
over 1 s, 6 s); measured J_L+theta over 3.5-6 s (m), fmpy / reference: healthy 0.00561 /
0.00559, fault 1.2346 / 1.2345, reweighted 0.03087 / 0.03085 (ratio 0.025).  The shipped
60 s runs (fault at 30 s, W from 31 s) under ``slow``: after (35-60 s) healthy 0.0374,
fault 3.884, reweighted 0.0769 (ratio 0.0198), before (25-30 s) 0.0609 for all three.
"""

import numpy as np
import pytest

from dualcrane.cosim import ecos_host, libcosim_host
from dualcrane.experiments import paper
from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one
from dualcrane.core.metrics import displacement_metrics

#: the reweighted run's J_L+theta after the fault is below this fraction of the fault run's
#: (measured 0.025 in the 6 s copy, 0.0198 in the shipped run, both engines)
REWEIGHT_RATIO = 0.04
#: the two engines' J_L+theta of one run agree to this (relative; measured <= 8e-4 in the
#: 6 s copy: the reference integrates adaptively, the FMUs on the 0.01 s grid)
ENGINE_RTOL = 3e-3


def J(r, a, b):
    t = np.asarray(r["time"])
    sel = (t >= a - 1e-9) & (t <= b + 1e-9)
    return displacement_metrics(t[sel], r["plant.payload_x"][sel], r["plant.payload_z"][sel],
                                r["plant.payload_theta"][sel], paper.default_scenario().geom.payload_length)["J_l_theta"]


def three_runs(engine, fault_time, reweight_time, stop):
    """healthy (Default), fault, reweighted: the shipped fault run folder with luff1's
    fault_time and the schedule moved to the given times (--set, --at)."""
    ov = [f"luff1.fault_time={fault_time!r}"]
    out = {"healthy": run_one(RunRequest("h", scenario="Default", engine=engine, stop_time=stop))[0],
           "fault": run_one(RunRequest("f", scenario=paper.FAULT_NAME, engine=engine, stop_time=stop, overrides=ov))[0]}
    if reweight_time == paper.REWEIGHT_TIME and fault_time == paper.FAULT_TIME:
        out["reweighted"] = run_one(RunRequest("r", scenario=paper.REWEIGHT_NAME, engine=engine, stop_time=stop))[0]
    else:
        out["reweighted"] = run_one(RunRequest("r", scenario=paper.FAULT_NAME, engine=engine, stop_time=stop,
                                               overrides=ov), schedule=paper.reweight_changes(reweight_time))[0]
    for r in out.values():
        assert r.ok, r.error
    return out


@pytest.fixture(scope="module")
def short():
    return {e: three_runs(e, 2.0, 2.5, 6.0) for e in ("fmpy", "reference")}


@pytest.mark.parametrize("engine", ["fmpy", "reference"])
def test_reweighting_recovers_the_compensation_after_a_stuck_luff_drive(short, engine):
    runs = short[engine]
    after = {k: J(r, 3.5, 6.0) for k, r in runs.items()}
    assert after["reweighted"] < REWEIGHT_RATIO * after["fault"], after
    assert after["healthy"] < after["reweighted"]  # the three remaining drives do worse than four
    # the healthy run is unchanged by the fault runs' files: before the fault all three are
    # one run, bit for bit, in each engine (no schedule reaches Default)
    k = int(np.searchsorted(runs["healthy"]["time"], 2.0 - 1e-9))
    for name in ("fault", "reweighted"):
        for col in ("plant.payload_x", "plant.payload_z", "plant.payload_theta"):
            assert np.array_equal(runs[name][col][:k], runs["healthy"][col][:k]), (name, col)
    assert "schedule" not in runs["healthy"].info


def test_both_engines_agree_on_the_reweighted_run(short):
    for name in ("healthy", "fault", "reweighted"):
        a, b = J(short["fmpy"][name], 3.5, 6.0), J(short["reference"][name], 3.5, 6.0)
        assert abs(a - b) <= ENGINE_RTOL * b, (name, a, b)
    sched = short["fmpy"]["reweighted"].info["schedule"]
    assert len(sched) == paper.REWEIGHT_STEPS and sched[0][0] == pytest.approx(2.5, abs=1e-12)


def test_a_stuck_drive_holds_its_position(short):
    r = short["fmpy"]["reweighted"]
    sel = r["time"] >= 2.0 + 0.01 - 1e-9
    assert np.max(np.abs(r["luff1.position"][sel] - r["luff1.position"][sel][0])) <= 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["fmpy", "reference"])
def test_the_shipped_fault_runs(engine):
    runs = three_runs(engine, paper.FAULT_TIME, paper.REWEIGHT_TIME, paper.FAULT_DURATION)
    before = {k: J(r, 25.0, 30.0) for k, r in runs.items()}
    after = {k: J(r, 35.0, 60.0) for k, r in runs.items()}
    assert before["fault"] == before["healthy"] == before["reweighted"]
    assert after["reweighted"] < REWEIGHT_RATIO * after["fault"], after
    assert len(runs["reweighted"].info.get("schedule", ())) == (paper.REWEIGHT_STEPS if engine == "fmpy" else 0)


def test_the_fault_plot_marks_the_fault_and_the_w_change(short, tmp_path):
    from dualcrane.cli.fault_plots import fault_figure, marks
    from dualcrane.experiments.runner import resolve_values, scenario_parameter_sets, values_of
    from dualcrane.cosim import ssp
    system_dir, sets = scenario_parameter_sets(paper.FAULT_NAME)
    values = values_of(resolve_values(ssp.load_system(system_dir), sets, ["luff1.fault_time=2.0"],
                                      skip_unknown_components=True))
    faults, ramps = marks(values, paper.reweight_changes(2.5))
    assert faults == [(2.0, "luff1 stuck")] and ramps == [(2.5, 3.5, "ik.W_11 x1e+06")]
    runs = {k: r.columns for k, r in short["fmpy"].items()}
    out = fault_figure(runs, tmp_path / "fault.png", faults, ramps, title="luff1 stuck at 2 s")
    assert out.stat().st_size > 20_000  # seven panels of three runs


#: libcosim and Ecos on the flattened archive against our Jacobi master on the factored
#: folder, the 6 s reweighted copy (measured 5.7e-14 m libcosim, 7.0e-14 m Ecos in x, z;
#: the same FMUs, steps and W instants; without the host's schedule the runs differ by
#: 1.1e-3 m, and setting W one step late in the host differs by the same)
HOST_ATOL = 1e-12


@pytest.mark.parametrize("host", [
    pytest.param("libcosim", marks=pytest.mark.prerequisite("libcosim (libcosimpy)", libcosim_host.available(),
                                                            "pip install -e .[test]")),
    pytest.param("ecos", marks=pytest.mark.prerequisite("Ecos (ecospy, libtbb12)", ecos_host.available(),
                                                        "pip install -e .[test]; apt-get install -y libtbb12"))])
def test_the_c_hosts_set_the_schedule_between_steps_as_our_master(host):
    """Reweighting on line in libcosim and Ecos (issue 15): the hosts set the tunable W_11
    between steps (libcosim's override manipulator, Ecos' set_real) on the flattened archive."""
    from dualcrane.cosim.master import simulate_system
    from dualcrane.experiments.runner import build_own_fmus, systems_dir
    mod = libcosim_host if host == "libcosim" else ecos_host
    system = systems_dir() / "ik_compensation"
    opts = dict(parameter_sets=[system / "parameters" / paper.FAULT_NAME], overrides=["luff1.fault_time=2.0"],
                stop_time=6.0, step=0.01, schedule=paper.reweight_changes(2.5),
                record=["plant.payload_x", "plant.payload_z", "plant.payload_theta"])
    ours = simulate_system(system, algorithm="jacobi", build_missing=build_own_fmus, **opts)
    theirs = mod.simulate_system(system, **opts)
    assert ours.ok and theirs.ok, (ours.error, theirs.error)
    assert np.max(np.abs(ours["time"] - theirs["time"])) < 1e-12
    for col in opts["record"]:
        assert np.max(np.abs(ours[col] - theirs[col])) <= HOST_ATOL, col
    # and the change mattered: without it the host's run is the fault run
    assert J(theirs, 3.5, 6.0) < REWEIGHT_RATIO * J(mod.simulate_system(system, **{**opts, "schedule": ()}), 3.5, 6.0)
    # a change due after the stop time changes nothing (libcosim returned no rows for it)
    short = {**opts, "stop_time": 1.0}
    a, b = mod.simulate_system(system, **short), mod.simulate_system(system, **{**short, "schedule": ()})
    assert a.ok and len(a["time"]) == 101, a.error
    for col in opts["record"]:
        assert np.array_equal(a[col], b[col]), col
