"""`dualcrane new-controller` and `dualcrane build-fmus PATH...` (issue #17): the template
writes a working variant folder; user FMUs are built from any folder with their helpers,
naming the source folders, and never the shipped tree unasked; the core-hash check says
how to rebuild a user's FMU.

References: the built FMU's modelDescription (the README's table must list exactly its
variables, in value-reference order), the files in the FMU zip, and the generated test
itself (run with pytest in a fresh interpreter: it builds, runs 3 s of the default run and checks
J_L+theta against the hold controller's)."""

import argparse
import io
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from dualcrane.cli import controllers
from dualcrane.fmu import build as fmubuild

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """Both templates written and built (one build call, as `build-fmus A B` does)."""
    src = tmp_path_factory.mktemp("variants")
    folders = {"ik": controllers.new_controller("scaled_ik", "ik", src),
               "hold": controllers.new_controller("damped_hoist", "hold", src)}
    log = io.StringIO()
    out = tmp_path_factory.mktemp("variant_fmus")
    fmus = controllers.build_user_fmus([folders["ik"], folders["hold"] / "damped_hoist.py"], out, stream=log)
    return folders, dict(zip(("ik", "hold"), fmus)), log.getvalue(), out


def test_the_folder_holds_adapter_readme_and_test(variants):
    folders, _, _, _ = variants
    assert sorted(p.name for p in folders["ik"].iterdir()) == ["README.md", "scaled_ik.py", "test_scaled_ik.py"]
    assert sorted(p.name for p in folders["hold"].iterdir()) == ["README.md", "damped_hoist.py",
                                                                 "test_damped_hoist.py"]
    text = (folders["ik"] / "scaled_ik.py").read_text(encoding="utf-8")
    assert "class ScaledIk(IKController):" in text and "def commands(self, u):" in text
    assert "class DampedHoist(ControllerBase):" in (folders["hold"] / "damped_hoist.py").read_text(encoding="utf-8")


@pytest.mark.parametrize("which", ["ik", "hold"])
def test_the_readme_table_is_the_fmus_variables(variants, which):
    folders, fmus, _, _ = variants
    md = read_model_description(str(fmus[which]))
    readme = (folders[which] / "README.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([^`]+)` \| (\w+) \| (\w+) \| ([^|]*) \| ([^|]*) \|", readme, re.M)
    assert [(n, c, v) for n, c, v, _, _ in rows] == [(v.name, v.causality, v.variability)
                                                     for v in md.modelVariables]
    units = {v.name: v.unit or (v.declaredType.unit if v.declaredType else None) for v in md.modelVariables}
    for n, _, _, unit, _ in rows:
        assert (unit.strip() == units[n]) if units[n] else unit.strip().startswith("–"), n
    k = {n: start.strip() for n, _, _, _, start in rows}["k"]
    assert float(k) == {"ik": 1.0, "hold": 0.0}[which]
    assert md.modelVariables[-1].name == "k" and md.modelVariables[-1].variability == "tunable"


def test_build_paths_packs_the_helpers_and_names_the_source_folders(variants):
    folders, fmus, log, out = variants
    assert sorted(p.name for p in out.glob("*.fmu")) == ["DampedHoist.fmu", "ScaledIk.fmu"]  # nothing shipped
    with zipfile.ZipFile(fmus["ik"]) as zf:
        names = set(zf.namelist())
    assert {"resources/scaled_ik.py", "resources/ik_controller.py", "resources/README.md"} <= names
    assert not any("test_" in n for n in names)
    assert f"source folders {folders['ik']}, {fmubuild.FMUS_DIR / 'ik_controller'}" in log
    assert f"DampedHoist.fmu: adapter {folders['hold'] / 'damped_hoist.py'}; packed README.md; source folders " \
           f"{folders['hold']}" in log
    assert f"core and FMU runtime vendored from {fmubuild.PACKAGE_DIR}" in log


def test_a_path_without_an_adapter_is_refused_by_name(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.py").write_text("x = 1\n")
    for path, what in ((tmp_path / "empty", "no FMU adapter in this folder"), (tmp_path / "notes.py",
                                                                               "not an FMU adapter"),
                       (tmp_path / "missing", "no such file or folder")):
        with pytest.raises(fmubuild.BuildPathError, match=re.escape(f"{path}: {what}")):
            fmubuild.build_paths([path], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_copied_shipped_adapter_next_to_the_variant_is_built_once(variants, tmp_path):
    """The old `--fmus-dir` refused a copy of ik_controller.py as a duplicate adapter."""
    folders, _, _, _ = variants
    mine = tmp_path / "mine" / "scaled_ik"
    shutil.copytree(folders["ik"], mine)
    shutil.copy2(fmubuild.FMUS_DIR / "ik_controller" / "ik_controller.py", mine / "ik_controller.py")
    adapters = [p.name for p in fmubuild._unique_adapters(fmubuild.adapters_of(mine))]
    assert adapters == ["ik_controller.py", "scaled_ik.py"]  # two FMUs of one folder, no refusal


def test_the_version_check_says_how_to_rebuild_the_users_fmu(variants, tmp_path):
    folders, fmus, _, _ = variants
    from dualcrane.fmu.stamp import check_versions, read_fmu_stamp
    (ik,) = fmubuild.build_paths([fmubuild.FMUS_DIR / "ik_controller"], tmp_path / "shipped")
    assert check_versions([ik["fmu"], fmus["ik"]]) == read_fmu_stamp(fmus["ik"])["sha256"]
    other = tmp_path / "ScaledIk.fmu"
    shutil.copyfile(fmus["ik"], other)
    with zipfile.ZipFile(other) as zf:
        stamp = zf.read("resources/dualcrane_version.txt").decode()
    assert f"source:{folders['ik']}" in stamp
    fmubuild._rewrite_zip(other, {"resources/dualcrane_version.txt": re.sub(
        r"sha256:\w+", "sha256:" + "0" * 64, stamp).encode()})
    with pytest.raises(ValueError) as exc:
        check_versions([ik["fmu"], other])
    msg = str(exc.value)
    print("\n" + msg)
    assert "FMUs built from different dualcrane sources" in msg
    assert f"`dualcrane build-fmus {folders['ik']}` for ScaledIk.fmu" in msg
    assert "`dualcrane build-fmus` for the shipped FMUs" in msg


def test_refusals_name_the_problem(tmp_path):
    E = controllers.ControllerTemplateError
    for name, what in (("ScaledIK", "lower-case Python identifier"), ("1x", "lower-case"),
                       ("ik_controller", "taken by a shipped FMU module"), ("json", "standard library")):
        with pytest.raises(E, match=what):
            controllers.new_controller(name, "ik", tmp_path)
    with pytest.raises(E, match="--from 'pid'"):
        controllers.new_controller("mine", "pid", tmp_path)
    controllers.new_controller("mine", "hold", tmp_path)
    with pytest.raises(E, match="never overwrites"):
        controllers.new_controller("mine", "ik", tmp_path)
    with pytest.raises(E, match="no such adapter"):
        controllers.new_controller("other", "ik", tmp_path, readme_only=True)


def test_the_cli_parser_and_readme_only(tmp_path, capsys):
    p = argparse.ArgumentParser()
    controllers.add_parser(p.add_subparsers())
    args = p.parse_args(["new-controller", "my_ctl", "--from", "hold", "--out", str(tmp_path)])
    assert args.func(args) == 0
    assert "wrote" in capsys.readouterr().out
    readme = tmp_path / "my_ctl" / "README.md"
    readme.write_text("stale\n")
    args = p.parse_args(["new-controller", "my_ctl", "--out", str(tmp_path), "--readme-only"])
    assert args.func(args) == 0
    assert "| `k` | parameter | tunable | 1 | 0.0 |" in readme.read_text()


def test_a_plain_build_in_another_checkout_warns(tmp_path, monkeypatch, capsys):
    clone = tmp_path / "clone"
    for d in ("fmus", "src/dualcrane"):
        (clone / d).mkdir(parents=True)
    (clone / "pyproject.toml").write_text("[project]\nname = 'dualcrane'\n")
    monkeypatch.chdir(clone / "fmus")
    controllers.announce_shipped()
    err = capsys.readouterr().err
    assert f"building the FMUs of {fmubuild.FMUS_DIR}" in err
    assert f"warning: the working directory is the dualcrane checkout {clone.resolve()}" in err
    monkeypatch.chdir(ROOT)
    controllers.announce_shipped()
    assert "warning" not in capsys.readouterr().err


def _run_generated_test(folder: Path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    if "PYTHONPATH" in os.environ:  # the checkout under test (tests may run on a copy of the tree)
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", str(folder)],
                          capture_output=True, text=True, cwd=str(folder.parent), env=env, timeout=600)
    print(proc.stdout[-1500:])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    return proc.stdout


def test_the_generated_test_passes_from_ik(variants):
    folders, _, _, _ = variants
    out = _run_generated_test(folders["ik"])
    mine, hold = map(float, re.search(r"ScaledIk ([\d.e+-]+) m, HoldController ([\d.e+-]+) m", out).groups())
    assert mine < 0.5 * hold  # the IK (k = 1) compensates


@pytest.mark.slow
def test_the_generated_test_passes_from_hold(variants):
    folders, _, _, _ = variants
    out = _run_generated_test(folders["hold"])
    mine, hold = map(float, re.search(r"DampedHoist ([\d.e+-]+) m, HoldController ([\d.e+-]+) m", out).groups())
    assert mine == hold  # k = 0: the hold
