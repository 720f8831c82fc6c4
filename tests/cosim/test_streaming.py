"""Nothing computed is lost: rows stream to the CSV while the run goes on, memory does not
grow with the run's length, and SIGINT/SIGTERM stop a run (and `--control both`, and a
sweep) between two steps with every row computed written."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import cfmu
from .conftest import Model, Var

SLOW = Model("Slow", [Var("x", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
             prelude="#include <unistd.h>", hooks={"calc": "V(y) = V(x) * T;", "step": "usleep(2000);"})
CHEAP = Model("Cheap", [Var("a", causality="parameter", start=1.0), Var("y", causality="output", depends=[]),
                        Var("z", causality="output", depends=[])],
              hooks={"calc": "V(y) = V(a) * T; V(z) = -T;"})
#: a cheap stand-in of our crane system: every signal the metrics read (core.metrics.SIGNALS,
#: under the CSV names of core.results: plant.payload_x, luff1.rate, ship.theta, ...), so a
#: run that kept them in memory for its metrics would grow with its length
_PLANT_OUT = ("payload_x", "payload_z", "payload_theta", "F1", "F2", "tau1", "tau2", "power")
CHEAP_PLANT = Model("CheapPlant", [Var(n, causality="output", depends=[]) for n in _PLANT_OUT],
                    prelude="#include <math.h>",
                    hooks={"calc": " ".join(f"V({n}) = {j + 1}.0 * sin(0.01 * T + {j});"
                                            for j, n in enumerate(_PLANT_OUT))})
CHEAP_DRIVE = Model("CheapDrive", [Var("rate", causality="output", depends=[])],
                    prelude="#include <math.h>", hooks={"calc": "V(rate) = cos(0.02 * T);"})
CHEAP_SHIP = Model("CheapShip", [Var(n, causality="output", depends=[]) for n in ("x", "z", "theta")],
                   prelude="#include <math.h>",
                   hooks={"calc": "V(x) = 0.1 * T; V(z) = sin(T); V(theta) = 0.01 * cos(T);"})
CHEAP_CRANE = {"plant": CHEAP_PLANT, "luff1": CHEAP_DRIVE, "luff2": CHEAP_DRIVE, "hoist1": CHEAP_DRIVE,
               "hoist2": CHEAP_DRIVE, "ship": CHEAP_SHIP}


def _start(args, cwd, env=None):
    return subprocess.Popen([sys.executable, "-m", "dualcrane.cli", *map(str, args)], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, MPLBACKEND="Agg", **(env or {})))


def _rows(path: Path) -> list:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.reader(f))[1:]


def _wait_for_rows(path, proc, n=2, timeout=120.0):
    """Until the CSV has ``n`` data rows; returns (seconds from the header to the first rows)."""
    t0 = time.monotonic()
    header_at = None
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"the run ended early: {proc.communicate()}")
        if header_at is None and path.exists() and path.stat().st_size:
            header_at = time.monotonic()
        if len(_rows(path)) >= n:
            return time.monotonic() - (header_at or t0)
        time.sleep(0.05)
    raise AssertionError(f"no rows in {path} after {timeout} s")


@pytest.fixture
def slow_system(tmp_path, fmu_cache):
    # 10,000 steps of 2 ms each: 20 s, far longer than the tests wait
    return cfmu.write_system(tmp_path / "slow", {"slow": SLOW}, cache_dir=fmu_cache, stop_time=100.0, step=0.01)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_between_steps_and_keeps_every_row(slow_system, tmp_path, sig, code):
    out = tmp_path / "out.csv"
    p = _start(["run", slow_system, "--output", out, "--plots", "none", "--quiet"], tmp_path)
    waited = _wait_for_rows(out, p)
    assert waited < 5.0  # rows reach the file while the run goes on (flushed at least every second)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == code, stdout + stderr
    rows = _rows(out)
    t_last = float(rows[-1][0])
    assert f"interrupted at t = {t_last:.6g} s" in stderr, stderr
    assert f"the {len(rows)} rows computed are in {out}" in stderr and "Traceback" not in stderr
    assert 2 <= len(rows) < 10001
    assert [float(r[0]) for r in rows] == [k * 0.01 for k in range(len(rows))]  # complete, in order, none lost


def test_control_both_stops_too(fmu_dir, tmp_path):
    """SIGINT during the first case of `--control both`: the second is not started."""
    p = _start(["run", "--scenario", "Run37", "--control", "both", "--stop-time", "100", "--out", tmp_path,
                "--plots", "none", "--quiet"], tmp_path, env={"DUALCRANE_FMU_DIR": str(fmu_dir)})
    _wait_for_rows(tmp_path / "Run37.csv", p, timeout=300)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stdout + stderr
    assert "Run37 interrupted at t = " in stderr and not (tmp_path / "Run37_off.csv").exists()
    assert "Run37_off" not in stdout and "Traceback" not in stderr


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_sweep_stops_and_keeps_the_finished_cases(slow_system, tmp_path, jobs):
    out = tmp_path / "sweep.csv"
    p = _start(["sweep", slow_system, "--vary", "slow.x=1,2,3,4", "--jobs", str(jobs), "--output", out, "--quiet"],
               tmp_path)
    t0 = time.monotonic()
    while not out.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    time.sleep(2.0)  # the first cases are running (each takes 20 s)
    p.send_signal(signal.SIGTERM)
    t1 = time.monotonic()
    stdout, stderr = p.communicate(timeout=60)
    assert time.monotonic() - t1 < 30  # the running cases were stopped, not waited for
    assert p.returncode == 143, stdout + stderr
    assert "dualcrane sweep: interrupted at t = " in stderr and "Traceback" not in stderr
    rows = list(csv.DictReader(open(out)))
    # the running cases (one in this process, one per worker: a worker slow to start may not
    # have begun its case yet) stopped at their next step, their rows say so
    # (tests/cosim/test_interrupt_sweep.py checks their CSVs)
    assert 1 <= len(rows) <= jobs and all("interrupted at t = " in r["error"] for r in rows)
    assert f"(SIGTERM): 0 of 4 cases finished, {len(rows)} stopped with their rows up to there" in stderr
    assert f"; {4 - len(rows)} not run" in stderr
    assert all(r["reason"] == "interrupted, SIGTERM" for r in rows)


_DRIVER = """
import sys
from dualcrane.cli.main import main
code = main(sys.argv[1:])
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")][0].split()[1]
print("VMHWM", hwm, code)
"""


def _peak_kib(system, stop, step, out, cwd):
    p = subprocess.run([sys.executable, "-c", _DRIVER, "run", str(system), "--stop-time", str(stop), "--step",
                        str(step), "--output", str(out), "--plots", "none", "--quiet"], capture_output=True,
                       text=True, cwd=cwd, timeout=1800)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("VMHWM")]
    assert line and line[0].split()[2] == "0", p.stdout + p.stderr
    return int(line[0].split()[1]), p.stdout


def _memory_check(tmp_path, fmu_cache, step):
    d = cfmu.write_system(tmp_path / "cheap", CHEAP_CRANE, cache_dir=fmu_cache)
    short, _ = _peak_kib(d, 100.0, step, tmp_path / "short.csv", tmp_path)
    long, out = _peak_kib(d, 10000.0, step, tmp_path / "long.csv", tmp_path)
    n = len(open(tmp_path / "long.csv").readlines()) - 1
    assert n == int(round(10000 / step)) + 1
    print(f"\npeak memory: 100 s {short} KiB, 10,000 s {long} KiB ({n} rows)")
    assert long <= 1.10 * short, (short, long)
    # the metrics were computed (summed on line, core.metrics.MetricSums), and are those of
    # the written CSV (core.metrics.all_metrics; the printed 4 decimals agree)
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.metrics import all_metrics
    from dualcrane.core.results import read_csv
    g = CraneGeometry()
    m = all_metrics(read_csv(tmp_path / "long.csv"), g.Lb1, g.Lb2, g.payload_length)
    assert f"J_L+theta {m['J_l_theta']:.4f} m" in out and f"J_power {m['J_power'] / 1e3:.4f} kW" in out, out


def test_memory_does_not_grow_with_the_run(tmp_path, fmu_cache):
    """10,000 s against 100 s (h = 0.1 s: 100,001 rows against 1,001) through `dualcrane run`
    of a system with every signal the metrics read: the same peak memory within 10 %
    (measured: 100 s 48488 KiB, 10,000 s 48236 KiB; keeping the columns: 64032 KiB)."""
    _memory_check(tmp_path, fmu_cache, 0.1)


@pytest.mark.slow
def test_memory_does_not_grow_with_the_run_at_h_001(tmp_path, fmu_cache):
    """The same at h = 0.01 s: 1,000,001 rows."""
    _memory_check(tmp_path, fmu_cache, 0.01)


