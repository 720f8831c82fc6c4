"""A sweep's case whose stop time is not a multiple of its step takes the last partial step
and says so, as `dualcrane run` does (#12 "time grid"): it used to end one step short and
call itself completed."""

import csv
import math

from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.sweep import run_sweep

from .test_time_grid import CLOCK


def test_a_sweep_case_takes_the_last_partial_step_and_says_so(make_system, tmp_path):
    d = make_system("clock_sweep", {"c": CLOCK})
    cases = [RunRequest("a", system=str(d), stop_time=0.25, step=0.1, output=str(tmp_path / "a.csv"))]
    rows = run_sweep(cases, tmp_path / "sweep.csv", jobs=1)
    assert rows[0]["completed"] is True and rows[0]["status"] == "completed", rows[0]
    assert "a partial step to the stop time 0.25 s" in rows[0]["notes"]
    data = list(csv.DictReader(open(tmp_path / "a.csv")))
    assert [float(r["time"]) for r in data] == [0.0, 0.1, 0.2, 0.25]
    assert math.isclose(float(data[-1]["c.h_seen"]), 0.05)  # the FMU stepped 0.05 s last
    summary = list(csv.DictReader(open(tmp_path / "sweep.csv")))
    assert "partial step" in summary[0]["notes"]
