"""dualcrane's own FMUs built from other sources (an old build/fmus after `git pull`) are
rebuilt before a run, in the default build folders only (#11): the Python flavour by its
stamp's core sha256, the native flavour by the source key `build_flavor` recorded for it
(else by its modelDescription version)."""

import shutil
import zipfile

from dualcrane.cosim.master import OWN_FMUS
from dualcrane.experiments import runner
from dualcrane.fmu import build as fmubuild

OWN = sorted(OWN_FMUS)


def _other_core(tmp_path):
    """A copy of the vendored package with one core file changed (a comment)."""
    pkg = tmp_path / "dualcrane"
    shutil.copytree(fmubuild.PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    f = pkg / "core" / "units.py"
    f.write_text(f.read_text() + "\n# another source\n")
    return pkg


def test_python_fmus_of_another_core_are_stale(fmu_dir, tmp_path):
    assert fmubuild.stale_fmus(fmu_dir, "python", OWN) == {}  # the session's FMUs: these sources
    stale = fmubuild.stale_fmus(fmu_dir, "python", OWN, package_dir=_other_core(tmp_path))
    assert sorted(stale) == OWN and all("another core" in why for why in stale.values())


def _native_like(path, guid, version):
    """An FMU file whose modelDescription says it is a native dualcrane FMU."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", f'<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" '
                                           f'modelName="X" guid="{guid}" version="{version}" '
                                           'generationTool="dualcrane native"/>')
    return path


def test_native_fmus_are_judged_by_the_key_they_were_built_from(tmp_path):
    d = tmp_path / "fmus-native"
    d.mkdir()
    ik = _native_like(d / "IKController.fmu", "g-ik", "0.0.0+gold")
    fmubuild._write_native_manifest(d, fmubuild.native_source_key(), [ik])
    assert fmubuild.stale_fmus(d, "native", OWN) == {}
    fmubuild._write_native_manifest(d, "another key", [ik])
    assert list(fmubuild.stale_fmus(d, "native", OWN)) == ["IKController.fmu"]
    # one build_flavor did not write (build-fmus --flavor native): by its version
    (d / fmubuild.NATIVE_MANIFEST).unlink()
    why = fmubuild.stale_fmus(d, "native", OWN)["IKController.fmu"]
    assert "0.0.0+gold" in why
    # anyone else's FMU of that name is never ours to rebuild
    (d / "IKController.fmu").write_bytes(b"not a zip")
    assert fmubuild.stale_fmus(d, "native", OWN) == {}


def test_the_default_folder_is_rebuilt_a_named_one_never(fmu_dir, tmp_path, monkeypatch):
    d = tmp_path / "fmus"
    shutil.copytree(fmu_dir, d)
    other = _other_core(tmp_path)
    real = fmubuild.stale_fmus
    monkeypatch.setattr(fmubuild, "stale_fmus", lambda folder, flavor, names: real(folder, flavor, names,
                                                                                   package_dir=other))
    monkeypatch.setattr(runner, "fmu_dir", lambda flavor="native": d)
    built, said = [], []
    monkeypatch.setattr(runner.FmuBuilder, "__call__", lambda self, folder: built.append((self.flavor, folder)))
    monkeypatch.delenv("DUALCRANE_FMU_DIR", raising=False)
    monkeypatch.delenv("DUALCRANE_NATIVE_FMU_DIR", raising=False)
    assert sorted(runner.refresh_stale_fmus("python", said.append)) == OWN
    assert built == [("python", d)]
    assert len(said) == 1 and said[0].startswith("rebuilding stale ") and "IKController.fmu" in said[0]
    assert f" in {d} (built from another core" in said[0]
    monkeypatch.setenv("DUALCRANE_FMU_DIR", str(d))  # a folder the user named: left as it is
    assert runner.refresh_stale_fmus("python", said.append) == [] and len(built) == 1
