"""Fixtures shared by the test tiers, and the rule for a tier's missing prerequisite.

A test module that needs something outside the Python dependencies (a system library, an
optional host) declares it with ``pytestmark = pytest.mark.prerequisite(what, why, fix)``,
``why`` being None when it is usable and the reason otherwise.  On a developer's machine
such tests skip with that reason; in CI (environment variable CI=true, as CI services
set it and .ci/run exports it) they fail, so that a broken CI image cannot turn a whole
tier green by skipping it.
"""

import os

import pytest


def in_ci() -> bool:
    """True when the environment variable CI says so (true/1/yes, any case)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    # before any fixture is set up, so a skipped tier builds nothing
    for mark in item.iter_markers("prerequisite"):
        what, why, fix = mark.args
        if why is None:
            continue
        if in_ci():
            pytest.fail(f"CI=true and the prerequisite {what} is missing: {why} (fix: {fix})", pytrace=False)
        pytest.skip(f"{what} not usable on this machine: {why} (fix: {fix}; with CI=true this fails)")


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
