"""What ship builders hand over: .ssp archives (extracted once, within limits, removed on
every way out), several .ssd in one archive, a single FMU, an OspSystemStructure.xml, and
component FMUs that are missing."""

import zipfile
from pathlib import Path

import numpy as np
import pytest

from dualcrane.cosim import master, ssp, tempfiles
from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one

from . import cfmu
from .conftest import Model, Var, assert_columns_equal, libcosim_or_skip
from .test_bad_input import cli

RAMP = Model("Ramp", [Var("rate", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
             hooks={"calc": "V(y) = V(rate) * T;"}, default_experiment={"startTime": "0", "stopTime": "0.5",
                                                                       "stepSize": "0.1"})
GAIN = Model("Gain", [Var("k", causality="parameter", start=2.0), Var("u", causality="input"),
                      Var("y", causality="output", depends=["u"])],
             hooks={"calc": "V(y) = V(k) * V(u);"})
PICKY = Model("Picky", [Var("m", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
              hooks={"exit_init": "if (!(V(m) > 0)) FAIL(\"parameter m = %g must be > 0\", V(m));"})


@pytest.fixture
def system(tmp_path, fmu_cache):
    return cfmu.write_system(tmp_path / "sys", {"ramp": RAMP, "gain": GAIN}, ["ramp.y -> gain.u"], {"gain.k": 3.0},
                             cache_dir=fmu_cache, stop_time=0.5, step=0.1)


def _zip(folder: Path, out: Path, extra=None) -> Path:
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file() and ".cfmu-cache" not in p.parts:
                zf.write(p, p.relative_to(folder).as_posix())
        for name, data in (extra or {}).items():
            zf.writestr(name, data)
    return out


def test_an_ssp_is_extracted_once_and_removed(system, tmp_path, monkeypatch):
    before = set(tempfiles.registered())
    archive = _zip(system, tmp_path / "sys.ssp")
    calls = []
    real = tempfiles.extract

    def counting(src, dest, **kw):
        calls.append((Path(src).name, kw.get("what")))
        return real(src, dest, **kw)
    monkeypatch.setattr(tempfiles, "extract", counting)
    res, _ = run_one(RunRequest("sys", system=str(archive)))
    assert res.ok, res.error
    assert [c for c in calls if c[1] == ".ssp archive"] == [("sys.ssp", ".ssp archive")]
    assert set(tempfiles.registered()) <= before  # the archive's folder and the FMUs' folder are gone
    np.testing.assert_allclose(res["gain.y"], 3.0 * res["time"], rtol=1e-15)


def test_temporary_folders_go_on_every_way_out(system, tmp_path, fmu_cache):
    before = set(tempfiles.registered())
    with pytest.raises(ssp.SystemFileError):
        master.simulate_system(system, overrides=["gain.nope=1"])
    assert set(tempfiles.registered()) <= before
    picky = cfmu.write_system(tmp_path / "picky", {"p": PICKY}, cache_dir=fmu_cache)
    res = master.simulate_system(_zip(picky, tmp_path / "picky.ssp"), overrides=["p.m=-1"])
    assert isinstance(res.error, master.InitializationError)
    assert set(tempfiles.registered()) <= before
    with pytest.raises(ssp.SystemFileError, match="before the start time"):
        master.simulate_system(_zip(picky, tmp_path / "p2.ssp"), stop_time=-1.0)
    assert set(tempfiles.registered()) <= before


def test_a_damaged_archive_entry_is_named(system, tmp_path):
    before = set(tempfiles.registered())
    archive = _zip(system, tmp_path / "sys.ssp")
    data = bytearray(archive.read_bytes())
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo("resources/Gain.fmu")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 20
    data[start:start + 40] = b"\xff" * 40  # damage the compressed data
    archive.write_bytes(bytes(data))
    with pytest.raises(ssp.SystemFileError, match=r"sys\.ssp: entry 'resources/Gain\.fmu' is damaged or truncated"):
        ssp.load_system(archive)
    assert set(tempfiles.registered()) <= before


def test_a_missing_fmu_is_built_only_when_it_is_ours(system, tmp_path):
    before = set(tempfiles.registered())
    calls = []

    def build(d):
        calls.append(d)
    build.fmu_names = {"Gain.fmu"}  # the hook says which FMUs it makes
    (system / "resources" / "Gain.fmu").unlink()
    with pytest.raises(ssp.SystemFileError, match=r"component 'gain': FMU 'resources/Gain\.fmu' not found; looked at "
                                                  r".*resources/Gain\.fmu, .*fmus/Gain\.fmu \(one of dualcrane's FMUs"):
        master.Master(ssp.load_system(system), fmu_dirs=[tmp_path / "fmus"], build_missing=build)
    assert calls == [tmp_path / "fmus"]
    (system / "resources" / "Ramp.fmu").unlink()
    calls.clear()
    ssd = system / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('source="resources/Gain.fmu"', 'source="resources/Vendor.fmu"'))
    with pytest.raises(ssp.SystemFileError, match=r"component 'ramp': FMU 'resources/Ramp\.fmu' not found"):
        master.Master(ssp.load_system(system), fmu_dirs=[tmp_path / "fmus"], build_missing=build)
    assert calls == []  # neither Ramp.fmu nor Vendor.fmu is one of ours: nothing was built
    assert set(tempfiles.registered()) <= before


def test_a_single_fmu_runs_with_set(system, tmp_path):
    fmu = system / "resources" / "Ramp.fmu"
    out = tmp_path / "ramp.csv"
    code, stdout, err = cli(["run", fmu, "--set", "rate=4", "--output", out, "--plots", "none", "--quiet", "--out",
                             tmp_path])
    assert code == 0, stdout + err
    rows = [list(map(float, ln.split(","))) for ln in out.read_text().splitlines()[1:]]
    assert out.read_text().splitlines()[0] == "time,Ramp.y"
    assert [r[0] for r in rows] == [0.0, 0.1, 0.2, 0.30000000000000004, 0.4, 0.5]  # the FMU's DefaultExperiment
    np.testing.assert_allclose([r[1] for r in rows], [4 * r[0] for r in rows], rtol=1e-15)
    code, _, _ = cli(["run", fmu, "--set", "Ramp.rate=4", "--output", out, "--plots", "none", "--quiet", "--out",
                      tmp_path])
    assert code == 0


def test_an_ssp_with_several_ssd_runs_the_one_chosen(system, tmp_path):
    before = set(tempfiles.registered())
    other = (system / "SystemStructure.ssd").read_text().replace('<ssv:Real value="3.0"/>', '<ssv:Real value="7.0"/>')
    archive = _zip(system, tmp_path / "multi.ssp", {"Other.ssd": other})
    for ssd, k in ((None, 3.0), ("Other", 7.0), ("Other.ssd", 7.0)):
        args = ["run", archive, "--plots", "none", "--quiet", "--out", tmp_path] + (["--ssd", ssd] if ssd else [])
        code, stdout, err = cli(args)
        assert code == 0, stdout + err
        label = "multi" if ssd is None else "Other"
        rows = [list(map(float, ln.split(","))) for ln in (tmp_path / f"{label}.csv").read_text().splitlines()[1:]]
        header = (tmp_path / f"{label}.csv").read_text().splitlines()[0].split(",")
        j = header.index("gain.y")
        np.testing.assert_allclose([r[j] for r in rows], [k * r[0] for r in rows], rtol=1e-15)
    assert set(tempfiles.registered()) <= before


OSP = """<?xml version="1.0" encoding="utf-8" ?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.1</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="ramp" source="resources/Ramp.fmu" stepSize="0.1"/>
        <Simulator name="gain" source="resources/Gain.fmu">
            <InitialValues><InitialValue variable="k"><Real value="3.0"/></InitialValue></InitialValues>
        </Simulator>
    </Simulators>
    <Connections>
        <VariableConnection>
            <Variable simulator="gain" name="u"/>
            <Variable simulator="ramp" name="y"/>
        </VariableConnection>
    </Connections>
</OspSystemStructure>
"""


def test_an_osp_system_structure_runs_directly(system, tmp_path):
    """libcosim's own format (either variable of a connection may come first), as the SSP
    system; and libcosim agrees with our Jacobi master on it."""
    xml = system / "OspSystemStructure.xml"
    xml.write_text(OSP)
    ours = master.simulate_system(xml, stop_time=1.0, algorithm="jacobi")
    assert ours.ok, ours.error
    ref = master.simulate_system(system, stop_time=1.0, algorithm="jacobi")
    assert_columns_equal(ref.columns, ours.columns, ["ramp.y", "gain.y"], rtol=0, atol=0, what="OSP vs SSD")
    assert len(ours["time"]) == 11  # the file's BaseStepSize
    lc = libcosim_or_skip().run_libcosim(xml, stop_time=1.0, step=None, osp=True, record=["ramp.y", "gain.y"])
    assert_columns_equal(lc, ours.columns, ["ramp.y", "gain.y"], what="OSP in libcosim vs ours")
    code, stdout, err = cli(["run", xml, "--plots", "none", "--quiet", "--out", tmp_path, "--stop-time", "0.3"])
    assert code == 0, stdout + err
