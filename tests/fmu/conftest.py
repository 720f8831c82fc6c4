"""Fixtures for the FMU infrastructure tests (tests/fmu)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"

if importlib.util.find_spec("dualcrane") is None:  # not installed: use the checkout
    sys.path.insert(0, str(SRC))

# pythonfmu and fmpy are hard dependencies (pyproject): without them this tier errors, it
# does not skip
import fmpy  # noqa: E402,F401
import pythonfmu  # noqa: E402,F401


@pytest.fixture(autouse=True)
def _restore_sys_path():
    """pythonfmu's C wrapper inserts each FMU's resources/ at sys.path[0] on every
    fmi2Instantiate and never removes it; keep that from leaking into other tests."""
    saved = list(sys.path)
    yield
    sys.path[:] = saved


@pytest.fixture(scope="session")
def fmu_out(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def fmus(session_fmus):
    """The subsystem FMUs (build_all, default wrapper), by model name: the session's one
    build of these sources (tests/conftest.py `session_fmus`, the one `fmu_dir` serves)."""
    return {p.stem: p for p in session_fmus()}


@pytest.fixture(scope="session")
def toy_fmu(fmu_out):
    from dualcrane.fmu.build import build_fmu

    return build_fmu(ROOT / "fmus" / "_toy" / "toy.py", fmu_out / "toy")
