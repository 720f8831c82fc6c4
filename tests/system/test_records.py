"""Results that carry their run (#13) and stopped runs that never look finished (#17):
the run record beside every result CSV, `dualcrane metrics` / `plot` reading the rig and
the frame from it, and the stopped-run marks of run, metrics and sweep."""

import csv
import json
import math

import numpy as np
import pytest

from .test_cli import _cli

#: an asymmetric rig: crane 1's jib 30 m instead of 33.94 m, payload arm dp2 10 m instead
#: of 12 m (Run21J's heave, payload 5 m above the hinges, theta_p = 0, rho_I1 = 0, rho_I2
#: from static equilibrium, Eq. IV.1); the derived IK row 3 (the listing's is wrong on an
#: asymmetric rig)
LB1, DP2, HEIGHT = 30.0, 10.0, 5.0
STOP = 5.0


#: the rig given once (`rig.*` reaches plant and IK alike) and the derived IK row 3 (the
#: listing's is wrong on an asymmetric rig); Run21J's pose (5 m, theta_p = 0, rho_I1 = 0)
#: gives the actuators' initial positions on this rig (the reader's configurator)
OVERRIDES = [f"rig.Lb1={LB1!r}", f"rig.dp2={DP2!r}", "ik.row3=derived"]


def _configuration():
    """The initial crane state of the asymmetric rig, computed here (Eq. III.2-III.5)."""
    from dualcrane.core.configurator import configure
    from dualcrane.core.geometry import CraneGeometry
    return configure(CraneGeometry(Lb1=LB1, dp2=DP2), height=HEIGHT, theta_p=0.0, rho_I1=0.0)


@pytest.fixture(scope="module")
def asymmetric(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("asym")
    args = ["run", "--scenario", "Run21J", "--stop-time", str(STOP), "--out", str(out), "--quiet", "--plots", "none"]
    for s in OVERRIDES:
        args += ["--set", s]
    p = _cli(args, out, fmu_dir)
    return out, p.stdout


def test_the_record_holds_the_run(asymmetric):
    out, stdout = asymmetric
    rec = json.loads((out / "Run21J.run.json").read_text())
    assert rec["completed"] is True and rec["stopped_at"] is None and rec["reason"] is None
    assert (rec["scenario"], rec["engine"], rec["step"], rec["stop_time"]) == ("Run21J", "fmpy", 0.01, STOP)
    assert rec["overrides"] == OVERRIDES
    assert rec["parameter_sets"][0].endswith("ik_compensation/parameters/Run21J")
    # the rig is the plant's resolved values, not the dissertation's
    assert (rec["rig"]["Lb1"], rec["rig"]["dp2"]) == (LB1, DP2)
    assert rec["rig"]["Lb2"] == pytest.approx(24 * math.sqrt(2), rel=1e-15) and rec["rig"]["dp1"] == 12.0
    assert rec["ship_translation_frame"] == "inertial"
    # Jp followed the payload arm (uniform bar, Eq. III.1), and the record says so
    assert rec["rig"]["Jp"] == pytest.approx(2000.0 / 12 * (3 + (12.0 + DP2) ** 2), rel=1e-12)
    assert any("Jp follows" in n for n in rec["parameter_notes"])
    assert rec["pose"]["height"] == HEIGHT
    # the run started where the configurator puts the cranes on this rig
    first = next(csv.DictReader(open(out / "Run21J.csv")))
    c = _configuration()
    for col, want in (("luff1.position", c.beta1), ("luff2.position", c.beta2), ("hoist1.position", c.Lh1),
                      ("hoist2.position", c.Lh2), ("plant.payload_z", c.z8)):
        assert float(first[col]) == pytest.approx(want, abs=1e-9), col
    from dualcrane import __version__
    assert rec["version"]["dualcrane"] == __version__
    # the default flavour: native FMUs, which vendor no Python core (the python flavour's
    # record carries the core hash: tests/system/test_flavors.py)
    assert rec["flavor"] == "native" and {f["flavor"] for f in rec["fmus"].values()} == {"native"}
    assert rec["version"]["fmu_core_sha256"] is None
    assert rec["fmus"]["ik"]["file"].endswith("-native/IKController.fmu")
    assert rec["rows"] == int(STOP / 0.01) + 1
    assert f"{STOP:g} s simulated" in stdout


def test_metrics_of_an_asymmetric_csv_equal_the_runs_own_summary(asymmetric, fmu_dir):
    """`dualcrane metrics CSV` with no flags takes the rig from the record: it prints the
    run's own J_L+theta and J_rate; the dissertation's rig would give another J_rate (the
    flags still override)."""
    out, stdout = asymmetric
    m = json.loads(_cli(["metrics", str(out / "Run21J.csv"), "--json"], out, fmu_dir).stdout)
    assert f"J_L+theta {m['J_l_theta']:.4f} m" in stdout and f"J_rate {m['J_rate']:.4f} m/s" in stdout
    # the same columns on the dissertation's rig: J_rate (Lb1 beta1_dot) differs
    paper = json.loads(_cli(["metrics", str(out / "Run21J.csv"), "--json", "--Lb1", str(24 * math.sqrt(2)),
                             "--dp2", "12"], out, fmu_dir).stdout)
    assert f"J_rate {paper['J_rate']:.4f} m/s" not in stdout
    assert abs(paper["J_rate"] / m["J_rate"] - 1) > 0.01
    # independent path: the core's metrics on the CSV with the rig given by hand
    from dualcrane.core.metrics import all_metrics
    from dualcrane.core.results import read_csv
    cols = read_csv(out / "Run21J.csv")
    want = all_metrics(cols, LB1, 24 * math.sqrt(2), 12.0 + DP2)
    for k in ("J_l_theta", "J_rate", "J_power", "J_theta"):
        assert m[k] == want[k], k


def test_a_csv_cut_after_the_run_is_flagged(asymmetric, fmu_dir, tmp_path):
    out, _ = asymmetric
    lines = (out / "Run21J.csv").read_text().splitlines()
    cut = tmp_path / "Run21J.csv"
    cut.write_text("\n".join(lines[:202]) + "\n")  # the header and 0 ... 2 s of the 5 s run
    (tmp_path / "Run21J.run.json").write_text((out / "Run21J.run.json").read_text())
    p = _cli(["metrics", str(cut)], tmp_path, fmu_dir)
    assert "warning" in p.stderr and "ends at t = 2 s, before the run's stop time 5 s" in p.stderr
    p = _cli(["metrics", str(cut), "--strict"], tmp_path, fmu_dir, check=False)
    assert p.returncode == 1


@pytest.fixture(scope="module")
def slack(fmu_dir, tmp_path_factory):
    """A run forced to stop: Run21J uncontrolled with a 4 m heave at 2 s, far beyond what
    the cables carry (cable 1 goes slack at t = 1.66 s)."""
    out = tmp_path_factory.mktemp("slack")
    p = _cli(["run", "--scenario", "Run21J", "--control", "off", "--set", "ship.heave_amplitude_1=4.0", "--set",
              "ship.heave_period_1=2.0", "--stop-time", "15", "--out", str(out), "--quiet"], out, fmu_dir, check=False)
    return out, p


def test_a_stopped_run_says_so(slack):
    out, p = slack
    assert p.returncode == 1
    assert "stopped at t = 1.65 s (cable 1 slack)" in p.stdout
    assert "15 s simulated" not in p.stdout
    line = next(ln for ln in p.stdout.splitlines() if "J_L+theta" in ln)
    assert line.strip().startswith("control off [stopped at t = 1.65 s (cable 1 slack)")
    rec = json.loads((out / "Run21J_off.run.json").read_text())
    assert rec["completed"] is False and rec["stopped_at"] == pytest.approx(1.65, abs=1e-12)
    assert rec["reason"] == "cable 1 slack" and "went slack" in rec["error"]
    assert rec["rows"] == 166


def test_metrics_warn_on_a_stopped_run_and_strict_fails(slack, fmu_dir):
    out, _ = slack
    csv_path = out / "Run21J_off.csv"
    p = _cli(["metrics", str(csv_path)], out, fmu_dir)
    assert "warning" in p.stderr and "stopped at t = 1.65 s of 15 s (cable 1 slack)" in p.stderr
    assert "not the whole run" in p.stdout
    p = _cli(["metrics", str(csv_path), "--json", "--strict"], out, fmu_dir, check=False)
    assert p.returncode == 1 and json.loads(p.stdout)["J_l_theta"] > 0  # the numbers, and the exit code


def test_a_plot_marks_a_stopped_run(slack, fmu_dir, tmp_path):
    out, _ = slack
    p = _cli(["plot", str(out / "Run21J_off.csv"), "--out", str(tmp_path)], tmp_path, fmu_dir)
    assert (tmp_path / "payload_motion.png").is_file() and "payload_motion.png" in p.stdout
    from dualcrane.cli.plots import run_labels
    from dualcrane.core.results import read_csv
    cols = read_csv(out / "Run21J_off.csv")
    label = run_labels({"a": cols}, {"a": {"rig": (24 * math.sqrt(2),) * 2 + (24.0,), "stopped": "stopped at t = 1.65 s"}})
    assert label["a"].startswith("a, J_L+theta ") and label["a"].endswith("[stopped at t = 1.65 s]")


def test_completion_of_a_run_ended_by_an_fmu():
    """fmi2Terminated is not an error, but the run did not reach its stop time."""
    from types import SimpleNamespace

    from dualcrane.experiments.record import completion
    note = "plant ended the simulation at t = 2 s (fmi2Discard, fmi2Terminated)"
    res = SimpleNamespace(columns={"time": np.arange(0, 2.005, 0.01)}, error=None, info={"note": note, "step": 0.01})
    c = completion(res, 5.0, 0.01)
    assert not c.completed and c.describe() == "stopped at t = 2 s (an FMU ended the run, fmi2Terminated)"
    # a stop time that is not a multiple of the step ends one partial step short: completed
    res = SimpleNamespace(columns={"time": np.arange(0, 5.0, 0.03)}, error=None, info={})
    assert completion(res, 5.0, 0.03).completed
    res = SimpleNamespace(columns={"time": np.arange(0, 4.97, 0.03)}, error=None, info={})
    assert not completion(res, 5.0, 0.03).completed


def test_a_single_fmu_run_that_keeps_no_signal_in_memory_is_complete(fmu_dir, tmp_path):
    """`dualcrane run X.fmu` streams its rows and keeps none of the metrics' signals: its
    completion comes from the CSV's last row."""
    p = _cli(["run", str(fmu_dir / "ShipMotion.fmu"), "--stop-time", "1", "--set", "heave_amplitude_1=2", "--out",
              str(tmp_path), "--quiet", "--plots", "none"], tmp_path, fmu_dir)
    assert "1 s simulated" in p.stdout
    rec = json.loads((tmp_path / "ShipMotion.run.json").read_text())
    assert rec["completed"] and rec["end_time"] == 1.0 and rec["rows"] == 101


def test_pose_option_sets_the_initial_state(fmu_dir, tmp_path):
    """`--pose height=8,theta_p=2,rho_I1=5` (m, deg) on the asymmetric example: the record
    holds the pose in SI, and the first row is the configurator's state on the record's rig
    (rho_I2 from static equilibrium, Eq. IV.1)."""
    from dualcrane.core.configurator import configure
    from dualcrane.core.geometry import CraneGeometry
    p = _cli(["run", "--scenario", "Asym_example", "--pose", "height=8,theta_p=2,rho_I1=5", "--stop-time", "0.1",
              "--out", str(tmp_path), "--quiet", "--plots", "none"], tmp_path, fmu_dir)
    assert "from static equilibrium (Eq. IV.1)" in p.stdout
    rec = json.loads((tmp_path / "Asym_example.run.json").read_text())
    assert rec["pose"]["height"] == 8.0 and rec["pose"]["theta_p"] == math.radians(2)
    assert rec["overrides"][:3] == ["pose.height=8.0", f"pose.theta_p={math.radians(2)!r}",
                                    f"pose.rho_I1={math.radians(5)!r}"]
    c = configure(CraneGeometry(**rec["rig"]), height=8.0, theta_p=math.radians(2), rho_I1=math.radians(5))
    first = next(csv.DictReader(open(tmp_path / "Asym_example.csv")))
    for col, want in (("luff1.position", c.beta1), ("luff2.position", c.beta2), ("hoist1.position", c.Lh1),
                      ("hoist2.position", c.Lh2), ("plant.payload_theta", c.theta_p)):
        assert float(first[col]) == pytest.approx(want, abs=1e-9), col


def test_a_bad_pose_is_a_usage_error(fmu_dir, tmp_path):
    p = _cli(["run", "--pose", "height=5,tilt=3", "--out", str(tmp_path), "--quiet"], tmp_path, fmu_dir, check=False)
    assert p.returncode == 2 and "'tilt=3' is not NAME=VALUE" in p.stderr and "Traceback" not in p.stderr


def test_metrics_take_the_frame_from_the_record(fmu_dir, tmp_path):
    """Run37 runs the dissertation's protocol (ship_translation_frame = ship): `dualcrane
    metrics` with no flags gives the run's own J_L+theta (the dissertation's payload
    position); --frame inertial overrides it and gives another number."""
    p = _cli(["run", "--scenario", "Run37", "--stop-time", "4", "--out", str(tmp_path), "--quiet", "--plots", "none"],
             tmp_path, fmu_dir)
    rec = json.loads((tmp_path / "Run37.run.json").read_text())
    assert rec["ship_translation_frame"] == "ship"
    m = json.loads(_cli(["metrics", str(tmp_path / "Run37.csv"), "--json"], tmp_path, fmu_dir).stdout)
    assert f"J_L+theta {m['J_l_theta']:.4f} m" in p.stdout
    inertial = json.loads(_cli(["metrics", str(tmp_path / "Run37.csv"), "--json", "--frame", "inertial"], tmp_path,
                               fmu_dir).stdout)
    assert abs(inertial["J_l_theta"] / m["J_l_theta"] - 1) > 0.1
