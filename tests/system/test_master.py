"""The co-simulation master on the shipped systems: accuracy against the monolithic
reference, the two algorithms, and what happens with malformed input.

The master issue's criterion is 5 % at h = 0.01 s; the co-simulation does far better
(validation/cosim_accuracy.md), so the tolerances below sit at 3x the error measured on
x86-64 (the worst over the runs of each test), where a regression of the coupling (a lost
first-order hold, a one-step lag) shows.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import Master, simulate_system
from dualcrane.experiments.runner import resolve, run_one
from dualcrane.experiments.request import RunRequest

ROOT = Path(__file__).resolve().parents[2]
SYSTEMS = ROOT / "systems"
#: fmpy master (ordered, h = 0.01 s) against the monolithic reference, 100 s of Run07,
#: Run21J, Run24J: measured J_L+theta 4.1e-5 (Run21J), J_rate 1.7e-5 (Run24J), J_power
#: 6.8e-4 (Run24J), relative.
COSIM_TOL = {"J_l_theta": 1.3e-4, "J_rate": 5e-5, "J_power": 2.1e-3}
#: Jacobi against ordered, both fmpy at h = 0.01 s, 30 s of Run07: measured J_rate
#: 6.6e-5, J_L+theta 1.5e-3, J_power 1.6e-3 (Jacobi's one-step lag, compensated to first
#: order by the IK's predict_outputs; ordered is within 2.1e-4 of the reference here).
JACOBI_TOL = {"J_rate": 2e-4, "J_l_theta": 5e-3, "J_power": 5e-3}
#: `dualcrane run` on both engines, 20 s of Run21J: measured J_rate 1.1e-5, J_power 2.6e-5,
#: J_L+theta 3.3e-4.
ENGINES_TOL = {"J_rate": 4e-5, "J_power": 8e-5, "J_l_theta": 1e-3}


@pytest.mark.parametrize("run", ["Run07", "Run21J", "Run24J"])
def test_cosimulation_matches_the_monolithic_reference(fmu_dir, default_reproduction, run):
    ref = default_reproduction[("run", run)]
    res, m = run_one(RunRequest(run, scenario=run, engine="fmpy", step=0.01))
    assert res.ok, res.error
    for key, ref_value in (("J_l_theta", ref["J_L_theta"]), ("J_rate", ref["J_rate"]),
                           ("J_power", 1e3 * ref["J_power_kW"])):
        assert m[key] == pytest.approx(ref_value, rel=COSIM_TOL[key]), key
    # and the time grid is t0 + k h exactly
    assert np.array_equal(res["time"], np.arange(len(res["time"])) * 0.01)


def test_jacobi_runs_and_stays_close(fmu_dir):
    # libcosim's scheme; the IK predicts its outputs to t + h (predict_outputs), so the
    # one-step lag of a feedthrough component is compensated to first order
    res_gs, m_gs = run_one(RunRequest("gs", scenario="Run07", step=0.01, stop_time=30.0))
    res_j, m_j = run_one(RunRequest("j", scenario="Run07", step=0.01, stop_time=30.0, algorithm="jacobi"))
    assert res_gs.ok and res_j.ok
    for key, tol in JACOBI_TOL.items():
        assert m_j[key] == pytest.approx(m_gs[key], rel=tol), key


def _copy_system(name, tmp_path):
    dst = tmp_path / name
    shutil.copytree(SYSTEMS / name, dst)
    return dst


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def test_missing_connector_is_named(fmu_dir, tmp_path):
    d = _copy_system("open_loop", tmp_path)
    _edit(d / "SystemStructure.ssd", '<ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>', "")
    with pytest.raises(ssp.SystemFileError, match=r"ship\.x: component 'ship' has no connector 'x'"):
        ssp.load_system(d)


def test_connection_to_unknown_variable_is_named(fmu_dir, tmp_path):
    d = _copy_system("open_loop", tmp_path)
    ssd = d / "SystemStructure.ssd"
    _edit(ssd, 'name="x_s" kind="input"', 'name="x_ship" kind="input"')
    _edit(ssd, 'endElement="plant" endConnector="x_s"', 'endElement="plant" endConnector="x_ship"')
    with pytest.raises(ssp.SystemFileError, match=r"plant\.x_ship: the FMU DualCranePlant\.fmu has no variable 'x_ship'"):
        Master(ssp.load_system(d), fmu_dirs=[fmu_dir])


def test_unknown_parameter_is_named(fmu_dir, tmp_path):
    d = _copy_system("open_loop", tmp_path)
    ssv = d / "parameters" / "rig.ssv"  # the one rig (#13), bound to the plant
    _edit(ssv, 'name="mp"', 'name="payload_mass"')
    with pytest.raises(ssp.SystemFileError, match=r"rig\.ssv:\d+: parameter plant\.payload_mass: the FMU DualCranePlant\.fmu has no variable"):
        Master(ssp.load_system(d), fmu_dirs=[fmu_dir])


def test_parameter_type_mismatch_is_named(fmu_dir, tmp_path):
    d = _copy_system("open_loop", tmp_path)
    ssv = d / "parameters" / "rig.ssv"  # the one rig (#13), bound to the plant
    text = ssv.read_text()
    i = text.index('name="mp"')
    j = text.index("<ssv:Real", i)
    k = text.index("/>", j)
    ssv.write_text(text[:j] + '<ssv:String value="2000"' + text[k:])
    with pytest.raises(ssp.SystemFileError, match=r"rig\.ssv:\d+: parameter plant\.mp: the file gives a String but the variable is Real"):
        Master(ssp.load_system(d), fmu_dirs=[fmu_dir])


def test_ssp_entries_escaping_the_folder_are_refused(tmp_path):
    bad = tmp_path / "evil.ssp"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("SystemStructure.ssd", "<x/>")
        zf.writestr("../outside.txt", "gotcha")
    with pytest.raises(ssp.SystemFileError, match=r"entry '\.\./outside\.txt' escapes the extraction folder"):
        ssp.load_system(bad, workdir=tmp_path / "x")
    assert not (tmp_path / "outside.txt").exists()


def test_unit_conversion_and_linear_transformation(fmu_dir, tmp_path):
    # surge amplitude halved; the three surge connections ship -> plant double it back with
    # an ssc:LinearTransformation into plant connectors declared in mm, mm/s, mm/s2 (the
    # plant's variables are in m): (x/2 m) * 2000 = 1000 x mm = x m.  The co-simulation
    # must be the original one to round-off.
    d = _copy_system("open_loop", tmp_path)
    ssd = d / "SystemStructure.ssd"
    base = simulate_system(SYSTEMS / "open_loop", stop_time=5.0, fmu_dirs=[fmu_dir])
    for suffix, unit in (("", "m"), ("_dot", "m/s"), ("_ddot", "m/s2")):
        _edit(ssd, f'startElement="ship" startConnector="x{suffix}" endElement="plant" endConnector="x_s{suffix}"/>',
              f'startElement="ship" startConnector="x{suffix}" endElement="plant" endConnector="x_s{suffix}">'
              '<ssc:LinearTransformation factor="2000.0" offset="0.0"/></ssd:Connection>')
        _edit(ssd, f'<ssd:Connector name="x_s{suffix}" kind="input"><ssc:Real unit="{unit}"/>',
              f'<ssd:Connector name="x_s{suffix}" kind="input"><ssc:Real unit="m{unit}"/>')
    _edit(ssd, '<ssc:Unit name="m">', '<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
          '<ssc:Unit name="mm/s"><ssc:BaseUnit m="1" s="-1" factor="0.001"/></ssc:Unit>'
          '<ssc:Unit name="mm/s2"><ssc:BaseUnit m="1" s="-2" factor="0.001"/></ssc:Unit><ssc:Unit name="m">')
    amp = next(p for p in ssp.load_system(d).components["ship"].parameters if p.name == "surge_amplitude_1").value
    other = simulate_system(d, stop_time=5.0, fmu_dirs=[fmu_dir], overrides=[f"ship.surge_amplitude_1={amp / 2!r}"])
    assert base.ok and other.ok, other.error
    assert np.allclose(other["plant.payload_x"], base["plant.payload_x"], rtol=1e-9, atol=1e-12)
    assert np.allclose(other["ship.x"], base["ship.x"] / 2, rtol=0, atol=1e-15)
    # a connection between units of different dimension is refused with its line
    with pytest.raises(ssp.SystemFileError, match="different dimensions"):
        ssp.unit_conversion({}, "m", "rad", "test")


def test_slack_cable_keeps_the_rows_and_exits_nonzero(fmu_dir, tmp_path):
    out = tmp_path / "slack.csv"
    env = dict(os.environ, DUALCRANE_FMU_DIR=str(fmu_dir))
    p = subprocess.run([sys.executable, "-m", "dualcrane.cli", "run", str(SYSTEMS / "open_loop"),
                        "--set", "ship.heave_amplitude_1=4.0", "--set", "ship.heave_period_1=2.0",
                        "--stop-time", "20", "--output", str(out), "--plots", "none", "--quiet"],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "plant" in p.stderr and "slack" in p.stderr and "t=" in p.stderr
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "plant.F1" in header and "ship.x" in header
    assert 10 < len(data) < 2001  # stopped early, kept what it had
    assert np.all(data[:-1, header.index("plant.F1")] > 0)  # the last row may show the slack tension


def test_cli_reference_engine_runs_the_same_parameter_set(fmu_dir, tmp_path):
    a, ma = run_one(RunRequest("a", scenario="Run21J", engine="fmpy", stop_time=20.0))
    b, mb = run_one(RunRequest("b", scenario="Run21J", engine="reference", stop_time=20.0))
    assert a.ok and b.ok
    for k, tol in ENGINES_TOL.items():
        assert ma[k] == pytest.approx(mb[k], rel=tol), k


def test_shipped_runs_keep_their_own_duration():
    from dualcrane.experiments.runner import stop_time
    for name, expected in (("Table2_T8.75_rho10", 1000.0), ("Run24J", 100.0)):
        system_dir, params = resolve(name)
        assert stop_time(RunRequest(name, scenario=name), ssp.load_system(system_dir), [params]) == expected
    system_dir, params = resolve("Run24J")
    assert stop_time(RunRequest("x", scenario="Run24J", stop_time=7.0), ssp.load_system(system_dir), [params]) == 7.0


def test_resolve_shipped_scenarios():
    system, params = resolve("Run24J")
    assert system.name == "ik_compensation" and (params / "ik.ssv").exists()
    system, params = resolve("Run24J", control="off")
    assert system.name == "open_loop"
    with pytest.raises(Exception, match="unknown scenario 'Run99'"):
        resolve("Run99")
