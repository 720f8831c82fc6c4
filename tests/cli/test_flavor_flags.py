"""--flavor of `dualcrane ssp` and `dualcrane lab`, and build-fmus' default (issue #11:
native is the default for the shipped systems and for `dualcrane run`).  No FMU is built
or run here: the commands' FMU folder and run requests are captured."""

import importlib
from pathlib import Path

import pytest

from dualcrane.experiments import runner

cli = importlib.import_module("dualcrane.cli.main")


@pytest.fixture
def flavor_dirs(monkeypatch, tmp_path):
    monkeypatch.setenv("DUALCRANE_FMU_DIR", str(tmp_path / "py"))
    monkeypatch.setenv("DUALCRANE_NATIVE_FMU_DIR", str(tmp_path / "native"))
    return {"python": tmp_path / "py", "native": tmp_path / "native"}


def _ssp_folder(monkeypatch, argv):
    seen = {}
    monkeypatch.setattr(cli, "_ensure_fmus", lambda system, d, what, flavor="native": seen.update(ensured=(d, flavor)))
    import dualcrane.cosim.ssp_package as pkg
    monkeypatch.setattr(pkg, "package_ssp", lambda system, d, out, **kw: seen.update(packed=d) or out)
    args = cli.build_parser().parse_args(argv)
    assert args.func(args) == 0
    return seen


@pytest.mark.parametrize("extra, flavor", [([], "native"), (["--flavor", "native"], "native"),
                                           (["--flavor", "python"], "python")])
def test_ssp_packs_the_flavours_build_folder_native_by_default(monkeypatch, tmp_path, flavor_dirs, extra, flavor):
    seen = _ssp_folder(monkeypatch, ["ssp", "systems/open_loop", "--out", str(tmp_path / "a.ssp"), *extra])
    assert seen["packed"] == flavor_dirs[flavor] == runner.fmu_dir(flavor)
    assert seen["ensured"] == (flavor_dirs[flavor], flavor)


def test_ssp_fmus_folder_wins_over_the_flavour(monkeypatch, tmp_path, flavor_dirs):
    seen = _ssp_folder(monkeypatch, ["ssp", "systems/open_loop", "--fmus", str(tmp_path / "mine"),
                                     "--out", str(tmp_path / "a.ssp"), "--flavor", "python"])
    assert seen["packed"] == Path(tmp_path / "mine")


@pytest.mark.parametrize("extra, flavor", [([], "native"), (["--flavor", "python"], "python")])
def test_lab_fmpy_runs_the_chosen_flavour(monkeypatch, extra, flavor):
    args = cli.build_parser().parse_args(["lab", "--engine", "fmpy", *extra])
    assert args.flavor == flavor
    cases = []
    monkeypatch.setattr(runner, "run_one", lambda case: cases.append(case) or (_Res(), None))
    from types import SimpleNamespace
    cli._lab_fmpy_run(None, args.flavor)(SimpleNamespace(name="Lab1", control="ik"))
    assert [c.flavor for c in cases] == [flavor]


class _Res:
    columns: dict = {}
    error = None


def test_build_fmus_defaults_to_python_and_says_why():
    # kept on purpose: `build-fmus PATH` builds a user's Python variants (no C sources)
    p = cli.build_parser()
    assert p.parse_args(["build-fmus"]).flavor == "python"
    sub = next(a for a in p._subparsers._group_actions[0].choices.values() if a.prog.endswith("build-fmus"))
    text = next(a.help for a in sub._actions if a.dest == "flavor")
    assert "Default python" in text and "user's Python" in text


@pytest.mark.parametrize("scheduler, dask", [("processes", False), ("local:2", True), ("tcp://h:1", True)])
def test_lab_fmpy_on_dask_sends_the_flavour_with_the_scheduler(monkeypatch, tmp_path, scheduler, dask):
    from dualcrane.experiments import labmodel
    calls = []
    monkeypatch.setattr(labmodel, "table6", lambda **kw: calls.append(kw) or {"cases": {}})
    monkeypatch.setattr(labmodel, "write_report", lambda table, md, js: (md, js))
    args = cli.build_parser().parse_args(["lab", "--engine", "fmpy", "--flavor", "python", "--scheduler", scheduler,
                                          "--out", str(tmp_path), "--quiet"])
    args.func(args)
    (kw,) = calls
    if dask:
        assert kw["flavor"] == "python" and kw["scheduler"].kind != "processes" and "run" not in kw
    else:
        assert callable(kw["run"]) and "scheduler" not in kw


def test_lab_results_on_dask_is_refused(tmp_path):
    args = cli.build_parser().parse_args(["lab", "--engine", "fmpy", "--scheduler", "local:1", "--results",
                                          str(tmp_path / "r"), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--results needs --scheduler processes"):
        args.func(args)
