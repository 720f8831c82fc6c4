"""`dualcrane sweep` on a Dask scheduler (#14): each case's system, parameter sets and
overrides travel as one self-contained .ssp archive (sent once per worker), so a worker
needs only the package, not our checkout; the CSVs and run records come back to the
client.  Reference: the same cases on local processes, today's path, bit for bit (summary
rows, each case's CSV bytes, its run record)."""

import json
import os
import pickle
import tempfile
from pathlib import Path

import pytest

from dualcrane.experiments import sweep
from dualcrane.experiments.request import RunRequest

ROOT = Path(__file__).resolve().parents[2]
OPEN_LOOP = ROOT / "systems" / "open_loop"


def _cases(out: Path, engine: str, flavor: str) -> list:
    """Two cases of 2 s of open_loop (the Default_off run) that differ by their heave."""
    (out / "res").mkdir(parents=True, exist_ok=True)
    cases = []
    for a in ("0.5", "1.5"):
        c = RunRequest(f"heave{a}", system=str(OPEN_LOOP), parameters=[str(OPEN_LOOP / "parameters" / "Default_off")],
                       overrides=[f"ship.heave_amplitude_1={a}", "plant.mp=3000"], engine=engine, stop_time=2.0,
                       flavor=flavor)
        c.output = str(out / "res" / f"heave{a}.csv")
        cases.append(c)
    return cases


def _same_outputs(a_rows, b_rows, a_dir: Path, b_dir: Path) -> None:
    assert len(a_rows) == len(b_rows) == 2
    for ra, rb in zip(a_rows, b_rows):
        assert {k: v for k, v in ra.items() if k != "csv"} == {k: v for k, v in rb.items() if k != "csv"}
        assert ra["completed"] is True
        assert Path(rb["csv"]).parent == b_dir / "res"
        name = Path(ra["csv"]).name
        assert (a_dir / "res" / name).read_bytes() == (b_dir / "res" / name).read_bytes()
        rec_a = json.loads((a_dir / "res" / name).with_suffix(".run.json").read_text())
        rec_b = json.loads((b_dir / "res" / name).with_suffix(".run.json").read_text())
        assert rec_a == rec_b  # names the original system, sets, overrides and this machine's FMUs
        assert rec_b["system"] == str(OPEN_LOOP) and rec_b["overrides"][0].startswith("ship.heave_amplitude_1=")
    assert a_rows[0]["J_l_theta"] != a_rows[1]["J_l_theta"]  # the overrides did reach the runs
    assert "Jp follows mp" in a_rows[0]["notes"]  # the reader's notes are the client's


def test_travelling_cases_carry_no_checkout_path_and_run_as_on_processes(fmu_dir, tmp_path, monkeypatch):
    """Cheap (reference engine, in this process): the tasks a Dask worker gets name no file
    of the checkout or the FMU folder, and running them from their archives gives what the
    cases give on local processes."""
    worker_tmp = tmp_path / "worker_tmp"  # the worker's temp folder: its archive cache
    worker_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(worker_tmp))
    a = sweep.run_sweep(_cases(tmp_path / "a", "reference", "python"), tmp_path / "a.csv", jobs=1)
    cases = _cases(tmp_path / "b", "reference", "python")
    tasks, archives, names = sweep.travelling_tasks(cases)
    # two distinct archives, each of one case: each goes with its task, none to every worker
    assert archives == {} and len({t["sha256"] for t in tasks}) == 2 and all(t["archive"] for t in tasks)
    blob = pickle.dumps([{k: v for k, v in t.items() if k != "archive"} for t in tasks])
    for path in (ROOT, fmu_dir, tmp_path):
        assert str(path).encode() not in blob
    b = []
    for case, t, n in zip(cases, tasks, names):
        row = sweep.run_travelled_case(t, archives)
        sweep._finish_travelled(case, n, row)
        b.append(row)
    _same_outputs(a, b, tmp_path / "a", tmp_path / "b")
    # the two archives (in the cache under their sha256), nothing else left behind
    assert sorted(p.name for p in worker_tmp.iterdir()) == sorted(
        f"dualcrane-case-{t['sha256'][:16]}.ssp" for t in tasks)


def test_cases_sharing_an_archive_get_it_once_per_worker(fmu_dir, tmp_path):
    cases = _cases(tmp_path, "reference", "python")
    cases[1].overrides = list(cases[0].overrides)
    tasks, archives, _ = sweep.travelling_tasks(cases + [cases[0]])
    assert len(archives) == 1 and not any("archive" in t for t in tasks)
    assert {t["sha256"] for t in tasks} == set(archives)


def test_a_case_that_cannot_be_packaged_fails_in_its_row(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    bad = RunRequest("bad", system=str(OPEN_LOOP), overrides=["plant.nonesuch=1"], engine="reference", flavor="python")
    tasks, archives, _ = sweep.travelling_tasks([bad])
    row = sweep.run_travelled_case(tasks[0], archives)
    assert row["completed"] is False and "nonesuch" in row["error"] and row["status"].startswith("failed: ")


@pytest.mark.slow
def test_local_cluster_without_the_checkout_equals_processes(fmu_dir, tmp_path, monkeypatch,
        hide_checkout_after_packaging):
    """The same 2-case sweep (fmpy engine) on local processes and on a LocalCluster whose
    worker starts after the cases are packaged with an empty DUALCRANE_SYSTEMS, no FMU
    folders and its cwd elsewhere: identical summaries, CSVs and records."""
    empty = hide_checkout_after_packaging  # hidden once the cases are packaged
    a = sweep.run_sweep(_cases(tmp_path / "a", "fmpy", "python"), tmp_path / "a.csv", jobs=1)
    b = sweep.run_sweep(_cases(tmp_path / "b", "fmpy", "python"), tmp_path / "b.csv", scheduler="local:1")
    _same_outputs(a, b, tmp_path / "a", tmp_path / "b")
    assert os.listdir(empty) == []  # the worker wrote nothing in its cwd
