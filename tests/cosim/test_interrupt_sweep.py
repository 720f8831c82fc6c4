"""SIGINT/SIGTERM during a sweep on worker processes (#12, "nothing computed is lost"):
the cases still running stop at their next step and keep what they computed -- their CSV
with every row up to the interrupt, their run record and their summary row marked
interrupted -- the summary keeps every finished case, and the sweep exits 130/143 saying
where it stopped."""

import csv
import json
import signal
import time

import pytest

from . import cfmu
from .conftest import Model, Var
from .test_streaming import _rows, _start

# 2 ms per step: a 100 s case takes 20 s, far longer than the test waits
SLOW = Model("SlowSweep", [Var("x", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
             prelude="#include <unistd.h>", hooks={"calc": "V(y) = V(x) * T;", "step": "usleep(2000);"})


@pytest.fixture
def slow_system(tmp_path, fmu_cache):
    return cfmu.write_system(tmp_path / "slow", {"slow": SLOW}, cache_dir=fmu_cache, stop_time=100.0, step=0.01)


@pytest.mark.parametrize("sig, code, name, scheduler", [
    (signal.SIGTERM, 143, "SIGTERM", "processes:2"), (signal.SIGINT, 130, "SIGINT", "processes:2"),
    # a Dask LocalCluster: the flag is set in its workers (about 10 s more to start it)
    pytest.param(signal.SIGTERM, 143, "SIGTERM", "local:2", marks=pytest.mark.slow)])
def test_a_signal_keeps_the_rows_of_the_running_cases(slow_system, tmp_path, sig, code, name, scheduler):
    out, results = tmp_path / "sweep.csv", tmp_path / "cases"
    p = _start(["sweep", slow_system, "--vary", "slow.x=1,2", "--scheduler", scheduler, "--output", out,
                "--results", results, "--quiet"], tmp_path)
    csvs = [results / "slow.x=1.csv", results / "slow.x=2.csv"]
    t0 = time.monotonic()
    while not all(len(_rows(c)) >= 2 for c in csvs):  # both cases are running in their workers
        assert p.poll() is None and time.monotonic() - t0 < 60, p.communicate()
        time.sleep(0.05)
    p.send_signal(sig)
    t1 = time.monotonic()
    stdout, stderr = p.communicate(timeout=60)
    stopped_in = time.monotonic() - t1
    assert p.returncode == code, stdout + stderr
    assert stopped_in < 10.0  # stopped at the next step, not run to the end (20 s); measured 0.3-1 s
    assert "Traceback" not in stderr, stderr
    summary = {r["label"]: r for r in csv.DictReader(open(out))}
    assert sorted(summary) == ["slow.x=1", "slow.x=2"]
    for label, path in zip(("slow.x=1", "slow.x=2"), csvs):
        rows = _rows(path)
        n = len(rows)
        # every row up to the interrupt, on the grid t_k = k h, none lost, y = x t exact
        assert 2 <= n < 10001
        x = float(label.split("=")[1])
        assert [float(r[0]) for r in rows] == [k * 0.01 for k in range(n)]
        # the FMU's own clock sums its steps: 1 ulp-level drift from k h (measured 7e-18 at t = 0.06)
        assert [float(r[1]) for r in rows] == pytest.approx([x * k * 0.01 for k in range(n)], rel=1e-12, abs=1e-15)
        t_last = float(rows[-1][0])
        r = summary[label]
        assert r["completed"] == "False" and r["reason"] == f"interrupted, {name}"
        assert r["status"] == f"stopped at t = {t_last:.6g} s (interrupted, {name})"
        assert float(r["stopped_at"]) == t_last and r["csv"] == str(path)
        rec = json.load(open(path.with_name(path.stem + ".run.json")))
        assert rec["completed"] is False and rec["reason"] == f"interrupted, {name}"
        assert rec["end_time"] == t_last and rec["rows"] == n
        assert f"t = {t_last:.6g} s ({label})" in stderr
    assert f"dualcrane sweep: interrupted at t = " in stderr and f"({name}): 0 of 2 cases finished, 2 stopped" in stderr
