"""`dualcrane run --flavor native|python` (#11): native FMUs by default, the pythonfmu ones
on request; both flavours give the same run (two independent implementations of the same
physics), and the run record says which ran."""

import json

import numpy as np

from .test_cli import _cli

#: whole systems of the two flavours agree to 1e-9 relative (#11); measured on these 3 s of
#: Default: 0, bit for bit (the twin tests in tests/fmu bound each FMU per step)
SYSTEM_RTOL = 1e-9
STOP = "3"


def _run(fmu_dir, tmp_path, flavor):
    out = tmp_path / (flavor or "default")
    args = ["run", "--scenario", "Default", "--control", "on", "--stop-time", STOP, "--out", str(out), "--quiet",
            "--plots", "none"] + (["--flavor", flavor] if flavor else [])
    p = _cli(args, tmp_path, fmu_dir)
    rec = json.loads((out / "Default.run.json").read_text())
    with open(out / "Default.csv") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(out / "Default.csv", delimiter=",", skiprows=1)
    return p.stdout, rec, header, data


def test_native_by_default_python_on_request_and_the_same_run(fmu_dir, tmp_path):
    out_n, rec_n, head_n, native = _run(fmu_dir, tmp_path, None)
    out_p, rec_p, head_p, python = _run(fmu_dir, tmp_path, "python")
    assert "native FMUs" in out_n and "python FMUs" in out_p
    # the records say which flavour was asked for and which each FMU is (its modelDescription)
    assert rec_n["flavor"] == "native" and {f["flavor"] for f in rec_n["fmus"].values()} == {"native"}
    assert rec_p["flavor"] == "python" and {f["flavor"] for f in rec_p["fmus"].values()} == {"python"}
    assert all(f["file"].startswith(str(fmu_dir) + "-native/") for f in rec_n["fmus"].values())
    assert all(f["file"].startswith(str(fmu_dir) + "/") for f in rec_p["fmus"].values())
    assert len(rec_p["version"]["fmu_core_sha256"]) == 64 and rec_n["version"]["fmu_core_sha256"] is None
    # both flavours have the same variables (the native one takes its modelDescription from
    # its Python twin) and give the same run
    assert head_n == head_p and native.shape == python.shape == (301, len(head_p))
    scale = np.maximum(np.abs(python).max(axis=0), 1.0)
    err = (np.abs(native - python) / scale).max(axis=0)
    worst = int(np.argmax(err))
    assert err[worst] <= SYSTEM_RTOL, f"{head_p[worst]}: {err[worst]:.3g}"
    assert native[:, head_p.index("plant.payload_x")].std() > 0  # the run moved the payload
