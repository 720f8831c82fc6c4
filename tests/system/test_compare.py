"""`dualcrane compare` and `dualcrane swap-controller` (#17): the same scenario with each
controller, a ranked metrics table in which a run that stopped is marked and ranked last,
and a runnable system copy with another controller FMU."""

import csv
import json
import math
import re
import zipfile
from pathlib import Path

import pytest

from .test_cli import _cli

ROOT = Path(__file__).resolve().parents[2]
SYSTEM = ROOT / "systems" / "ik_compensation"


def _table(path):
    return {r["controller"]: r for r in csv.DictReader(open(path, newline=""))}


def test_compare_ranks_the_controllers_and_writes_each_run(fmu_dir, tmp_path):
    out = tmp_path / "cmp"
    p = _cli(["compare", "--controllers", "hold,ik", "--scenario", "Run37", "--stop-time", "5", "--out", str(out),
              "--quiet"], tmp_path, fmu_dir)
    rows = _table(out / "compare.csv")
    assert (rows["ik"]["rank"], rows["hold"]["rank"]) == ("1", "2")  # ranked by J_L+theta, not by the order given
    assert float(rows["ik"]["J_l_theta"]) < 0.05 * float(rows["hold"]["J_l_theta"])
    for name in ("ik", "hold"):
        assert rows[name]["status"] == "completed" and rows[name]["fmu"].endswith(
            {"ik": "IKController.fmu", "hold": "HoldController.fmu"}[name])
        # the table's numbers are the run's CSV's (an independent path: `dualcrane metrics` on it)
        m = json.loads(_cli(["metrics", str(out / f"{name}.csv"), "--json"], tmp_path, fmu_dir).stdout)
        for k in ("J_l_theta", "J_rate", "J_power"):
            assert float(rows[name][k]) == m[k], (name, k)
        rec = json.loads((out / f"{name}.run.json").read_text())
        assert rec["completed"] and rec["stop_time"] == 5.0 and rec["compare"]["controller"] == name
        assert "W_11=" in rows[name]["parameters"] and "row3=" in rows[name]["parameters"]
    assert float(rows["hold"]["J_rate"]) == 0.0
    for png in ("payload_motion", "crane_motion", "tensions"):
        assert (out / "plots" / f"{png}.png").is_file()
    assert re.search(r"^\s+1 ik .* completed$", p.stdout, re.M)


def test_a_controller_that_stops_is_marked_and_ranked_last(fmu_dir, tmp_path):
    """A 4 m heave at 2 s: the held cranes let cable 1 go slack at t = 1.66 s, the IK keeps
    the payload still and finishes."""
    out = tmp_path / "cmp"
    p = _cli(["compare", "--controllers", "hold,ik", "--scenario", "Run21J", "--set", "ship.heave_amplitude_1=4.0",
              "--set", "ship.heave_period_1=2.0", "--stop-time", "3", "--out", str(out), "--quiet", "--plots", "none"],
             tmp_path, fmu_dir, check=False)
    assert p.returncode == 1
    rows = _table(out / "compare.csv")
    assert rows["hold"]["rank"] == "2" and rows["hold"]["status"] == "stopped at t = 1.65 s (cable 1 slack)"
    assert rows["hold"]["completed"] == "False" and float(rows["hold"]["stopped_at"]) == pytest.approx(1.65, abs=1e-12)
    assert rows["ik"]["status"] == "completed"
    assert re.search(r"^\s+2 hold .* stopped at t = 1\.65 s \(cable 1 slack\)$", p.stdout, re.M)
    assert not json.loads((out / "hold.run.json").read_text())["completed"]


def test_a_stopped_run_ranks_last_even_with_better_numbers():
    from dualcrane.cli.compare import _rank
    rows = [{"controller": "a", "completed": True, "J_l_theta": 0.5},
            {"controller": "crash", "completed": False, "J_l_theta": 0.001},
            {"controller": "b", "completed": True, "J_l_theta": 0.1},
            {"controller": "nan", "completed": True, "J_l_theta": math.nan}]
    assert [r["controller"] for r in _rank(rows)] == ["b", "a", "nan", "crash"]


def _variant(src: Path, dest: Path, add=None, drop=()):
    """A copy of an FMU with variables added to / removed from its modelDescription (for the
    swap's interface handling only: such an FMU is not run)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for name in drop:
                    text, n = re.subn(rf'\s*<ScalarVariable name="{name}".*?</ScalarVariable>', "", text, flags=re.S)
                    assert n == 1, name
                if add:
                    text = text.replace("</ModelVariables>", add + "</ModelVariables>", 1)
                data = text.encode()
            zout.writestr(item, data)
    return dest


K_VARIABLE = ('<ScalarVariable name="k_gain" valueReference="9000" causality="parameter" variability="tunable" '
              'description="gain scale"><Real start="0.5" unit="1"/></ScalarVariable>')


def test_swap_controller_writes_a_runnable_copy(fmu_dir, tmp_path):
    """A user's FMU (here the hold controller under another name) in a copy of
    ik_compensation: one attribute of the SSD changes, the FMU lies beside the copy, and the
    copy runs to the hold controller's numbers."""
    mine = tmp_path / "MyHold.fmu"
    mine.write_bytes((fmu_dir / "HoldController.fmu").read_bytes())
    _cli(["swap-controller", str(SYSTEM), "--fmu", str(mine), "--out", str(tmp_path / "sys")], tmp_path, fmu_dir)
    a = (SYSTEM / "SystemStructure.ssd").read_text(encoding="utf-8").splitlines()
    b = (tmp_path / "sys" / "SystemStructure.ssd").read_text(encoding="utf-8").splitlines()
    diff = [(x, y) for x, y in zip(a, b) if x != y]
    assert len(a) == len(b) and len(diff) == 1 and 'source="resources/MyHold.fmu"' in diff[0][1]
    assert (tmp_path / "sys" / "resources" / "MyHold.fmu").is_file()
    _cli(["run", str(tmp_path / "sys"), "--stop-time", "2", "--output", str(tmp_path / "mine.csv"), "--out",
          str(tmp_path), "--plots", "none", "--quiet"], tmp_path, fmu_dir)
    rec = json.loads((tmp_path / "mine.run.json").read_text())
    assert rec["fmus"]["ik"]["file"] == str((tmp_path / "sys" / "resources" / "MyHold.fmu").resolve())
    rows = list(csv.DictReader(open(tmp_path / "mine.csv")))
    assert len(rows) == 201 and all(float(r["ik.beta1_dot_cmd"]) == 0.0 for r in rows)
    # `dualcrane ssp` finds the FMUs as run does: the variant beside the copy, the others in the (python
    # flavour's, like fmu_dir) build folder
    _cli(["ssp", str(tmp_path / "sys"), "--flavor", "python", "--out", str(tmp_path / "sys.ssp")], tmp_path, fmu_dir)
    with zipfile.ZipFile(tmp_path / "sys.ssp") as zf:
        assert zf.read("resources/MyHold.fmu") == mine.read_bytes()
        assert zf.read("resources/DualCranePlant.fmu") == (fmu_dir / "DualCranePlant.fmu").read_bytes()


def test_swap_controller_exposes_the_variants_parameters(fmu_dir, tmp_path):
    fmu = _variant(fmu_dir / "HoldController.fmu", tmp_path / "Gain.fmu", add=K_VARIABLE)
    p = _cli(["swap-controller", str(SYSTEM), "--fmu", str(fmu), "--out", str(tmp_path / "sys")], tmp_path, fmu_dir)
    assert "k_gain = 0.5 1" in p.stdout
    from dualcrane.cosim import ssp
    files = sorted((tmp_path / "sys" / "parameters").rglob("ik.ssv"))
    assert files and len(files) == len(list((SYSTEM / "parameters").rglob("ik.ssv")))
    for f in files:
        params = {q.name: q for q in ssp.read_ssv(f)}
        assert params["k_gain"].value == 0.5 and params["k_gain"].unit == "1"
        orig = {q.name: q.value for q in ssp.read_ssv(SYSTEM / f.relative_to(tmp_path / "sys"))}
        assert {n: q.value for n, q in params.items() if n != "k_gain"} == orig  # the rest as it was
    # the scenario annotation survives: the run's stop time and step are still read from it
    from dualcrane.cosim.ssp_package import parameter_set_info
    info = parameter_set_info(tmp_path / "sys" / "parameters" / "Run37" / "ik.ssv")
    assert (info["scenario"], info["stopTime"], info["stepSize"]) == ("Run37", 100.0, 0.01)


def test_swap_controller_refuses_an_fmu_without_a_connected_input(fmu_dir, tmp_path):
    fmu = _variant(fmu_dir / "HoldController.fmu", tmp_path / "Blind.fmu", drop=("payload_theta",))
    p = _cli(["swap-controller", str(SYSTEM), "--fmu", str(fmu), "--out", str(tmp_path / "sys")], tmp_path, fmu_dir,
             check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "Blind.fmu cannot replace ik: it has no variable 'payload_theta', which the system connects" in p.stderr
    assert not (tmp_path / "sys").exists()


def test_compare_a_new_controller_variant(fmu_dir, tmp_path):
    """A variant from `dualcrane new-controller` (the IK scaled by a tunable k, default 1)
    built with `dualcrane build-fmus PATH`: in compare it runs the IK's numbers bit for bit;
    with --set ik.k=0 (left out for the IK, which has no k) it runs the hold controller's
    payload motion bit for bit."""
    _cli(["new-controller", "scaled_ik", "--out", str(tmp_path)], tmp_path, fmu_dir)
    _cli(["build-fmus", str(tmp_path / "scaled_ik"), "--out", str(tmp_path / "fmus")], tmp_path, fmu_dir)
    fmu = tmp_path / "fmus" / "ScaledIk.fmu"
    out = tmp_path / "cmp"
    p = _cli(["compare", "--controllers", f"ik,{fmu}", "--stop-time", "3", "--out", str(out), "--quiet", "--plots",
              "none"], tmp_path, fmu_dir)
    assert "exposed 1 parameters of ScaledIk.fmu" in p.stdout and "k = 1.0 1" in p.stdout
    assert (out / "ik.csv").read_text() == (out / "ScaledIk.csv").read_text()
    out0 = tmp_path / "cmp0"
    p = _cli(["compare", "--controllers", f"hold,{fmu}", "--stop-time", "3", "--set", "ik.k=0", "--out", str(out0),
              "--quiet", "--plots", "none"], tmp_path, fmu_dir)
    assert "hold: --set ik.k=0 left out (HoldController.fmu has no 'k')" in p.stdout
    rows = _table(out0 / "compare.csv")
    assert rows["ScaledIk"]["overrides"] == "ik.k=0" and rows["hold"]["overrides"] == ""
    hold = list(csv.DictReader(open(out0 / "hold.csv")))
    var = list(csv.DictReader(open(out0 / "ScaledIk.csv")))
    for col in ("plant.payload_x", "plant.payload_z", "plant.payload_theta", "plant.F1", "hoist1.position"):
        assert [r[col] for r in var] == [r[col] for r in hold], col
