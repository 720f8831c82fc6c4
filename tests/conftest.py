"""Fixtures shared by the test tiers."""

import os

import pytest


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """Every FMU of fmus/ (fmubuild.build_all) built once per session; $DUALCRANE_FMU_DIR
    points at it, so the master and the CLI use these FMUs."""
    from dualcrane.fmu import build as fmubuild
    d = tmp_path_factory.mktemp("fmus")
    fmubuild.build_all(d)
    old = os.environ.get("DUALCRANE_FMU_DIR")
    os.environ["DUALCRANE_FMU_DIR"] = str(d)
    yield d
    if old is None:
        os.environ.pop("DUALCRANE_FMU_DIR", None)
    else:
        os.environ["DUALCRANE_FMU_DIR"] = old
