"""`dualcrane sweep` bounds a case's step count as `dualcrane run` does (#12 "time grid and
limits"): more than 10^7 steps is refused before the first step with run's message, unless
--force (RunRequest.max_steps, passed by the runner to the master); `run` on the C++ hosts
too."""

import csv
import importlib

import pytest
from dualcrane.cosim.master import check_time_grid

from .conftest import libcosim_or_skip
from .test_bad_input import cli as run_cli
from .test_time_grid import CLOCK

cli = importlib.import_module("dualcrane.cli.main")  # the module (dualcrane.cli's attribute main is the function)


def _sweep(system, tmp_path, *extra):
    out = tmp_path / "sweep.csv"
    code = cli.main(["sweep", str(system), "--output", str(out), "--jobs", "1", "--quiet", *extra])
    return code, list(csv.DictReader(open(out)))


def test_a_case_of_more_than_1e7_steps_is_refused_with_runs_message(make_system, tmp_path, capsys):
    d = make_system("clock_force", {"c": CLOCK})
    # 1.1e7 steps of 1 us: refused before any step is taken (the test takes well under a second)
    code, rows = _sweep(d, tmp_path, "--stop-time", "11", "--step", "1e-6")
    with pytest.raises(Exception) as run_says:
        check_time_grid(0.0, 11.0, 1e-6, max_steps=cli.MAX_STEPS)
    assert code == 1 and rows[0]["completed"] == "False" and rows[0]["status"].startswith("failed")
    assert str(run_says.value) in rows[0]["error"], rows[0]["error"]
    assert "11000000 steps (11 s at 1e-06 s) are more than 1e+07: give --force to run them" in rows[0]["error"]
    assert "give --force" in capsys.readouterr().err


def test_force_runs_the_case(make_system, tmp_path, monkeypatch):
    """The same plumbing at a bound of 5 steps, so that the forced case is cheap (10 steps)."""
    monkeypatch.setattr(cli, "MAX_STEPS", 5)
    d = make_system("clock_force5", {"c": CLOCK})
    code, rows = _sweep(d, tmp_path, "--stop-time", "1", "--step", "0.1")
    assert code == 1 and "10 steps (1 s at 0.1 s) are more than 5: give --force to run them" in rows[0]["error"]
    code, rows = _sweep(d, tmp_path, "--stop-time", "1", "--step", "0.1", "--force", "--results", str(tmp_path / "r"))
    assert code == 0 and rows[0]["completed"] == "True", rows[0]
    data = list(csv.DictReader(open(rows[0]["csv"])))
    assert len(data) == 11 and data[-1]["c.steps"] == "10"


def test_run_on_libcosim_is_bounded_too(make_system, tmp_path):
    libcosim_or_skip()
    d = make_system("clock_force_lc", {"c": CLOCK})
    code, stdout, err = run_cli(["run", d, "--engine", "libcosim", "--stop-time", "11", "--step", "1e-6", "--plots",
                                 "none", "--quiet", "--out", tmp_path])
    assert code == 2, stdout + err
    assert "11000000 steps (11 s at 1e-06 s) are more than 1e+07: give --force to run them" in err
    assert "Traceback" not in err
