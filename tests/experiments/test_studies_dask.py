"""`dualcrane paper --engine fmpy` on a Dask scheduler (#14): its FMU runs travel as
`sweep`'s cases do (one self-contained .ssp per system, sets and overrides,
`parallel.map_travelling`), so a worker needs only the package, not our checkout.
Reference: the same runs on local processes, today's path, bit for bit."""

import dataclasses
import os
import pickle
from pathlib import Path

import pytest

from dualcrane.experiments import paper
from dualcrane.experiments.scheduler import Scheduler

ROOT = Path(__file__).resolve().parents[2]


def _python_flavor(monkeypatch):
    """paper's FMU runs on the python flavour (the session's FMUs: no native build here)."""
    own = paper._fmpy_request
    monkeypatch.setattr(paper, "_fmpy_request", lambda sc: dataclasses.replace(own(sc), flavor="python"))


def test_paper_fmpy_tasks_carry_no_checkout_path(fmu_dir, tmp_path, monkeypatch):
    """Cheap (nothing runs): what a Dask worker gets for one Table 4 run names no file of
    the checkout or the FMU folder, and its archive travels with it."""
    _python_flavor(monkeypatch)
    seen = {}

    def capture(self, fn, tasks, on_result=None, on_progress=None, shared=None):
        seen.update(fn=fn, tasks=list(tasks), shared=shared)
        return [(t[1], {}) for t in tasks]
    monkeypatch.setattr(Scheduler, "run", capture)
    paper.run_paper(runs=["Run07"], table2_rows=[], engine="fmpy", scheduler="local:1")
    tasks = seen["tasks"]
    assert [t[1][:2] for t in tasks] == [("run", "Run07")] + ([("run_inertial", "Run07")]
                                                              if paper.frame_matters("Run07") else [])
    assert all("row" not in t[2] for t in tasks)  # each packaged
    assert all("archive" in t[2] or t[2]["sha256"] in seen["shared"] for t in tasks)
    blob = pickle.dumps((seen["fn"], tasks, seen["shared"]))
    for path in (ROOT, fmu_dir, tmp_path):
        assert str(path).encode() not in blob


@pytest.mark.slow
def test_paper_fmpy_on_a_local_cluster_without_the_checkout_equals_processes(fmu_dir, tmp_path, monkeypatch,
        hide_checkout_after_packaging):
    """Run07 through the FMUs on local processes and on a LocalCluster whose worker starts
    after the runs are packaged with an empty DUALCRANE_SYSTEMS, no FMU folders and its cwd
    elsewhere: the same values bit for bit (the wall times aside)."""
    empty = hide_checkout_after_packaging  # hidden once the cases are packaged
    _python_flavor(monkeypatch)
    a = paper.run_paper(jobs=1, runs=["Run07"], table2_rows=[], engine="fmpy")
    b = paper.run_paper(runs=["Run07"], table2_rows=[], engine="fmpy", scheduler="local:1")

    def values(report):
        return {k: {n: {f: v for f, v in r.items() if f != "wall_time_s"} for n, r in report[k].items()}
                for k in ("runs", "runs_inertial")}
    assert "error" not in a["runs"]["Run07"]
    assert values(a) == values(b)
    assert os.listdir(empty) == []  # the worker wrote nothing in its cwd


@pytest.mark.slow
def test_accuracy_on_a_local_cluster_without_the_checkout_equals_processes(fmu_dir, tmp_path, monkeypatch,
        hide_checkout_after_packaging):
    """`dualcrane accuracy` of Run07 at h = 0.02 s (its reference run too reads the shipped
    set, so it travels as well): local processes and a LocalCluster with the checkout
    hidden give the same report bit for bit (the wall times aside)."""
    from dualcrane.experiments import accuracy
    own = accuracy._request
    monkeypatch.setattr(accuracy, "_request", lambda task: dataclasses.replace(own(task), flavor="python"))
    a = accuracy.measure(runs=("Run07",), steps=(0.02,), jobs=1)
    b = accuracy.measure(runs=("Run07",), steps=(0.02,), scheduler="local:1")
    for r in (a, b):
        r["runs"]["Run07"]["0.02"].pop("wall_time_s")
    assert "error" not in a["runs"]["Run07"]["0.02"]
    assert a == b


@pytest.mark.slow
def test_lab_fmpy_on_a_local_cluster_without_the_checkout_equals_the_cli_runner(fmu_dir, tmp_path, monkeypatch,
        hide_checkout_after_packaging):
    """One Table 6 case (both controls) through the FMUs: the CLI's in-process runner
    (`dualcrane lab --engine fmpy` today) and a LocalCluster with the checkout hidden
    (`labmodel.table6(engine="fmpy", scheduler=...)`) give the same table bit for bit."""
    from dualcrane.cli.main import _lab_fmpy_run
    from dualcrane.experiments import labmodel
    monkeypatch.setattr(labmodel, "CASES", labmodel.CASES[:1])
    a = labmodel.table6(run=_lab_fmpy_run(None, "python"), engine="fmpy")
    b = labmodel.table6(engine="fmpy", flavor="python", scheduler="local:1")
    for r in (a, b):
        r.pop("wall_time_s")
    row = a["cases"][labmodel.CASES[0]]
    assert "error" not in row["controlled"] and row["controlled"]["simulated_mm"] > 0
    assert a == b
