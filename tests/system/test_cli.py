"""The command line as a user runs it (subprocesses, short runs)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _cli(args, cwd, fmu_dir, check=True):
    env = dict(os.environ, DUALCRANE_FMU_DIR=str(fmu_dir), MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, "-m", "dualcrane.cli", *args], capture_output=True, text=True, env=env, cwd=cwd)
    if check:
        assert p.returncode == 0, p.stdout + p.stderr
    return p


def test_run_metrics_and_plot(fmu_dir, tmp_path):
    _cli(["run", "--scenario", "Run21J", "--stop-time", "12", "--out", str(tmp_path), "--quiet"], tmp_path, fmu_dir)
    csv_path = tmp_path / "Run21J.csv"
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "plant.payload_x" in header and "ik.beta1_dot_cmd" in header
    assert len(list((tmp_path / "plots").glob("*.png"))) == 6
    p = _cli(["metrics", str(csv_path), "--json"], tmp_path, fmu_dir)
    m = json.loads(p.stdout)
    for key in ("J_l", "J_theta", "J_l_theta", "J_rate", "J_power", "tension_max", "torque_max", "hoist_rate_max",
                "luff_rate_max", "power_max"):
        assert key in m
    # heave compensation: both hoists pay out alike, the payload barely moves (Table 5: J_L+theta 0.0016 m)
    assert m["hoist_rate_max"][0] == pytest.approx(m["hoist_rate_max"][1], rel=1e-6)
    assert m["J_l_theta"] < 0.01
    # metrics of the CSV equal those the run printed from memory: the CSV round-trips exactly
    p2 = _cli(["metrics", str(csv_path)], tmp_path, fmu_dir)
    assert f"{m['J_rate']:.6g}" in p2.stdout


def test_sweep_reports_a_failing_case_and_finishes_the_others(fmu_dir, tmp_path):
    """Two cases on two workers, one of which stops (cable 1 slack at 1.66 s under a 4 m
    heave at 2 s): its row says so (status, stopped_at, reason, #17) and the other finishes;
    --results writes each case's CSV with its run record, and `metrics --strict` knows
    which one stopped."""
    out = tmp_path / "sweep.csv"
    p = _cli(["sweep", "--scenarios", "Run21J", "--control", "off", "--vary", "ship.heave_amplitude_1=0.5,4.0", "--set",
              "ship.heave_period_1=2.0", "--stop-time", "3", "--output", str(out), "--results", str(tmp_path / "cases"),
              "--quiet", "--jobs", "2"], tmp_path, fmu_dir, check=False)
    assert p.returncode == 1 and "1 cases completed, 1 stopped" in p.stdout
    rows = {r["label"]: r for r in csv.DictReader(out.open())}
    assert len(rows) == 2
    ok, bad = rows["Run21J[ship.heave_amplitude_1=0.5]"], rows["Run21J[ship.heave_amplitude_1=4.0]"]
    assert (ok["completed"], ok["status"], ok["error"]) == ("True", "completed", "") and float(ok["J_l"]) > 0.01
    assert (bad["completed"], bad["status"], bad["reason"]) == ("False", "stopped at t = 1.65 s (cable 1 slack)",
                                                                "cable 1 slack")
    assert float(bad["stopped_at"]) == pytest.approx(1.65, abs=1e-12) and "slack" in bad["error"]
    for row, completed in ((ok, True), (bad, False)):
        rec = json.loads(Path(row["csv"][:-4] + ".run.json").read_text())
        assert rec["completed"] is completed and rec["label"] == row["label"]
        p = _cli(["metrics", row["csv"], "--strict"], tmp_path, fmu_dir, check=False)
        assert p.returncode == (0 if completed else 1)


def test_a_sweep_over_mp_says_that_jp_followed(fmu_dir, tmp_path):
    """#13: varying the payload mass moves its inertia with it (uniform bar, Eq. III.1:
    Jp = mp / 12 (3 + (dp1 + dp2)^2), by hand 48250 and 144750 kg.m2 on the Default rig's
    24 m payload) and the sweep says so: per case in the notes column, once on stderr."""
    out = tmp_path / "mp.csv"
    p = _cli(["sweep", "--scenarios", "Default", "--vary", "rig.mp=1000,3000", "--stop-time", "0.5", "--engine",
              "reference", "--output", str(out), "--quiet", "--jobs", "1"], tmp_path, fmu_dir)
    rows = {r["label"]: r for r in csv.DictReader(out.open())}
    for mp, jp in ((1000, 48250), (3000, 144750)):
        assert f"Jp follows mp: Jp = {jp} kg.m2 (uniform bar, Eq. III.1)" in rows[f"Default[rig.mp={mp}]"]["notes"]
        assert f"Jp = {jp} kg.m2" in p.stderr
    assert "2 distinct parameter note(s)" in p.stderr


def test_unknown_scenario_is_a_clear_error(fmu_dir, tmp_path):
    p = _cli(["run", "--scenario", "Run99", "--quiet"], tmp_path, fmu_dir, check=False)
    assert p.returncode == 2 and "unknown scenario 'Run99'" in p.stderr


def test_ssp_archive_runs(fmu_dir, tmp_path):
    _cli(["ssp", str(ROOT / "systems" / "open_loop"), "--fmus", str(fmu_dir), "--out", str(tmp_path / "ol.ssp")],
         tmp_path, fmu_dir)
    _cli(["run", str(tmp_path / "ol.ssp"), "--stop-time", "2", "--out", str(tmp_path), "--plots", "none", "--quiet"],
         tmp_path, fmu_dir)
    rows = (tmp_path / "ol.csv").read_text().splitlines()
    assert len(rows) == 1 + 201


def test_seaway_command_is_reproducible_and_has_the_sea_state(tmp_path):
    # Hs = 4 sqrt(m0) of a 30 min record within 5 % (the criterion for a long record)
    outs = []
    for name, seed in (("a.csv", 4), ("b.csv", 4), ("c.csv", 5)):
        p = subprocess.run([sys.executable, "-m", "dualcrane.cli", "seaway", "--spectrum", "jonswap", "--hs", "2.5",
                            "--tp", "9", "--duration", "1800", "--seed", str(seed), "--output", str(tmp_path / name)],
                           capture_output=True, text=True, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        outs.append((tmp_path / name).read_text())
    assert outs[0] == outs[1] and outs[0] != outs[2]
    header = outs[0].splitlines()[0].split(",")
    assert header[:3] == ["time", "elevation", "ship.x"]
    import numpy as np
    eta = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1, usecols=1)
    assert 4 * np.std(eta) == pytest.approx(2.5, rel=0.05)


def test_lab_run_writes_the_hexapod_legs_next_to_the_payload_motion(fmu_dir, tmp_path):
    """Uncontrolled heave of the lab model (Table 6): with symmetric cables the payload follows
    the heave rigidly (payload z - z0 = z_s to the integration tolerance), and the CSV carries
    the six leg strokes equal to the core's leg kinematics of the same motion."""
    import math

    import numpy as np

    from dualcrane.core import hexapod

    from dualcrane.experiments import labmodel
    p = _cli(["run", "--scenario", "Lab_heave", "--control", "off", "--stop-time", "4", "--out", str(tmp_path),
              "--quiet"], tmp_path, fmu_dir)
    assert f"step {0.01 * math.sqrt(1 / 32):.6g} s" in p.stdout  # the lab set's own step, printed
    rows = list(csv.DictReader((tmp_path / "Lab_heave_off.csv").open()))
    t = np.array([float(r["time"]) for r in rows])
    assert t[1] == pytest.approx(0.01 * math.sqrt(1 / 32), rel=1e-12)  # the lab set's own step
    z_s = np.array([float(r["ship.z"]) for r in rows])
    z = np.array([float(r["plant.payload_z"]) for r in rows])
    assert np.max(np.abs(z_s)) == pytest.approx(0.03125, rel=1e-2)
    # rigid heave: the plant FMU integrates each of the 2263 steps with atol 1e-10 (m), so the
    # error may accumulate to ~2e-7 m; 1e-7 m is still 3e-6 of the 31.25 mm motion
    assert np.max(np.abs((z - z[0]) - z_s)) < 1e-7
    traj = hexapod.trajectory(labmodel.lab_scenario("Lab_heave").ship, t)
    for i in range(6):
        got = np.array([float(r[f"ship.leg_stroke_{i + 1}"]) for r in rows])
        assert np.max(np.abs(got - traj.legs.stroke[:, i])) < 1e-12  # the same core function, repr floats
    assert (tmp_path / "plots" / "motion_base_legs.png").is_file()


def test_a_sea_state_file_replays_as_recorded_motion_through_the_fmus(fmu_dir, tmp_path):
    """`dualcrane seaway` writes a sea; the ship FMU replays that file (motion_source =
    recorded, quintic spline through the 0.05 s samples) in a run of the open-loop system and
    reproduces the sea's analytic motion; running past the record's end stops the run with
    the file and the time named, keeping the rows before."""
    import numpy as np

    from dualcrane.core.motion import seaway
    _cli(["seaway", "--hs", "2", "--tp", "10", "--duration", "40", "--step", "0.05", "--seed", "3", "--ramp-time", "5",
          "--output", "sea.csv"], tmp_path, fmu_dir)
    replay = ["run", "--scenario", "Default", "--control", "off", "--set", "ship.motion_source=recorded",
              "--set", "ship.record_file=sea.csv", "--set", "ship.ramp_time=0", "--out", str(tmp_path), "--quiet",
              "--plots", "none"]
    _cli(replay + ["--stop-time", "30"], tmp_path, fmu_dir)
    rows = list(csv.DictReader((tmp_path / "Default_off.csv").open()))
    t = np.array([float(r["time"]) for r in rows])
    sea = seaway.Seaway(seaway.Jonswap(2.0, 10.0, 3.3), seaway.example_rao(), n_components=200, seed=3, ramp_time=5.0)
    want = sea.motion(t)
    for col, key in (("ship.x", "x"), ("ship.z", "z"), ("ship.theta", "theta"), ("ship.z_ddot", "z_ddot")):
        got = np.array([float(r[col]) for r in rows])
        # quintic interpolation of a sea whose energy lies below ~2.3 rad/s, sampled at 0.05 s:
        # error ~ (omega h)^6 of the motion, far below 1e-4 of its peak; the accelerations are
        # worst where the sea's own 5 s ramp ends (its jerk jumps there and the spline
        # smooths it): measured 3.6e-3 of the peak at t = 5 s, scipy's make_interp_spline alike
        tol = (5e-3 if key.endswith("ddot") else 1e-4) * np.max(np.abs(want[key]))
        assert np.max(np.abs(got - want[key])) < tol, col
    p = _cli(replay + ["--stop-time", "45"], tmp_path, fmu_dir, check=False)
    assert p.returncode == 1
    assert "sea.csv" in p.stderr and "past the end of the record (it ends at t=40 s)" in p.stderr
    n = len((tmp_path / "Default_off.csv").read_text().splitlines()) - 1
    assert n == 4001  # 0 ... 40 s at 0.01 s: the rows up to the record's end are kept


def _host_prerequisite(name):
    from dualcrane.cosim import ecos_host, libcosim_host
    host = {"libcosim": libcosim_host, "ecos": ecos_host}[name]
    fix = {"libcosim": "pip install libcosimpy", "ecos": "pip install ecospy; apt-get install -y libtbb12"}[name]
    return pytest.mark.prerequisite(name, host.available(), fix)


def _csv(path):
    import numpy as np
    lines = Path(path).read_text().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in r.split(",")] for r in lines[1:]])


#: libcosim against our Jacobi master: the host round-off bound of tests/interop/conftest.py
#: (RTOL of the signal's peak + ATOL; the accelerations' scale is g), measured there at 12x
#: below the bound; Ecos (which samples after its transfer) against our master: metrics to
#: HOST_METRICS_TOL of tests/interop (J_L+theta 1.1 %, J_rate 0.025 %, J_power 2 %)
RTOL, ATOL = 1e-9, 1e-12
SCALE = {"plant.payload_x_ddot": 9.81, "plant.payload_z_ddot": 9.81, "plant.payload_theta_ddot": 9.81}
HOST_METRICS_TOL = {"J_l_theta": 1.1e-2, "J_rate": 2.5e-4, "J_power": 2e-2}


#: a 4 m heave at 2 s on Run21J: the IK pays the hoists out at up to 12 m/s and keeps the
#: payload still (the --set values must reach the host through the flattened archive: with
#: the set's own 1 m / 10 s heave J_rate would be 0.26 m/s, not 2.3)
HEAVY = ["--set", "ship.heave_amplitude_1=4.0", "--set", "ship.heave_period_1=2.0"]


@pytest.mark.parametrize("host", [pytest.param("libcosim", marks=_host_prerequisite("libcosim")),
                                  pytest.param("ecos", marks=_host_prerequisite("ecos"))])
def test_run_on_a_cpp_host_writes_the_same_csv(fmu_dir, tmp_path, host):
    """`dualcrane run --engine libcosim|ecos` takes the same --set values and writes the
    CSV our master writes (same header, t = 0 row included): libcosim equals our master in
    Jacobi mode to the host round-off of tests/interop; Ecos samples its outputs after the
    transfer, so there the metrics agree to the Jacobi hosts' tolerance."""
    import numpy as np

    common = ["run", "--scenario", "Run21J", *HEAVY, "--stop-time", "3", "--plots", "none", "--quiet"]
    _cli(common + ["--algorithm", "jacobi", "--out", str(tmp_path / "ours")], tmp_path, fmu_dir)
    p = _cli(common + ["--engine", host, "--out", str(tmp_path / host)], tmp_path, fmu_dir)
    assert "3 s simulated" in p.stdout
    h0, ours = _csv(tmp_path / "ours" / "Run21J.csv")
    h1, theirs = _csv(tmp_path / host / "Run21J.csv")
    assert h0 == h1 and ours.shape == theirs.shape == (301, len(h0))
    assert theirs[0, 0] == 0.0 and abs(theirs[-1, 0] - 3.0) < 1e-12
    rec = json.loads((tmp_path / host / "Run21J.run.json").read_text())
    assert rec["engine"] == host and rec["completed"] and rec["overrides"] == HEAVY[1::2]
    m0 = json.loads(_cli(["metrics", str(tmp_path / "ours" / "Run21J.csv"), "--json"], tmp_path, fmu_dir).stdout)
    m1 = json.loads(_cli(["metrics", str(tmp_path / host / "Run21J.csv"), "--json"], tmp_path, fmu_dir).stdout)
    assert m0["J_rate"] > 2.0  # the heavy heave reached the host
    if host == "libcosim":
        for j, name in enumerate(h0):
            scale = max(float(np.max(np.abs(ours[:, j]))), SCALE.get(name, 0.0))
            assert np.max(np.abs(theirs[:, j] - ours[:, j])) <= RTOL * scale + ATOL, name
    else:
        for k, tol in HOST_METRICS_TOL.items():
            assert m1[k] == pytest.approx(m0[k], rel=tol), k


@pytest.mark.parametrize("host", [pytest.param("libcosim", marks=_host_prerequisite("libcosim")),
                                  pytest.param("ecos", marks=_host_prerequisite("ecos"))])
def test_a_run_a_cpp_host_stops_is_marked_with_its_rows(fmu_dir, tmp_path, host):
    """The held cranes under the 4 m heave: cable 1 goes slack at 1.66 s in every host; the
    rows up to 1.65 s are kept (166, as our master keeps) and the run says it stopped."""
    p = _cli(["run", str(ROOT / "systems" / "open_loop"), *HEAVY, "--stop-time", "3", "--engine", host, "--output",
              str(tmp_path / "ol.csv"), "--out", str(tmp_path), "--plots", "none", "--quiet"], tmp_path, fmu_dir,
             check=False)
    assert p.returncode == 1
    assert "stopped at t = 1.65 s (cable 1 slack)" in p.stdout and "3 s simulated" not in p.stdout
    assert len((tmp_path / "ol.csv").read_text().splitlines()) == 1 + 166
    rec = json.loads((tmp_path / "ol.run.json").read_text())
    assert (rec["completed"], rec["reason"]) == (False, "cable 1 slack")
