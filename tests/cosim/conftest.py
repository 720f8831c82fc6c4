"""Fixtures of the master's tests: small C FMUs that behave like exported third-party ones
(`cfmu`), systems of them, and the hosts to compare with."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from . import cfmu
from .cfmu import Model, Var  # noqa: F401

HERE = Path(__file__).resolve().parent

ROOT = HERE.parents[1]


@pytest.fixture(scope="session")
def cc():
    exe = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if exe is None:
        pytest.skip("no C compiler for the test FMUs")
    return exe


@pytest.fixture(scope="session")
def fmu_cache(tmp_path_factory, cc):
    return tmp_path_factory.mktemp("cfmu-cache")


@pytest.fixture
def make_system(tmp_path, fmu_cache):
    """make_system(name, {instance: Model}, connections, parameters, **kw) -> folder."""
    def make(name, components, connections=(), parameters=None, **kw):
        return cfmu.write_system(tmp_path / name, components, connections, parameters, name=name,
                                 cache_dir=fmu_cache, **kw)
    return make


def run_cli(args, cwd, env=None, timeout=300):
    """`python -m dualcrane.cli ARGS` -> CompletedProcess (text)."""
    full_env = dict(os.environ, MPLBACKEND="Agg", **(env or {}))
    return subprocess.run([sys.executable, "-m", "dualcrane.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=full_env, timeout=timeout)


def libcosim_or_skip():
    from dualcrane.cosim import libcosim_host
    why = libcosim_host.available()
    if why is not None:
        pytest.skip(why)
    return libcosim_host


def assert_columns_equal(host: dict, ours: dict, names, rtol=1e-12, atol=1e-12, start=0, what=""):
    """Same times and, for each name, the same values (numbers to rtol/atol, others equal)."""
    assert len(host["time"]) == len(ours["time"]), (what, len(host["time"]), len(ours["time"]))
    np.testing.assert_allclose(host["time"], ours["time"], rtol=0, atol=1e-12, err_msg=what)
    for k in names:
        a, b = np.asarray(host[k])[start:], np.asarray(ours[k])[start:]
        if a.dtype.kind in "fiub" and b.dtype.kind in "fiub":
            np.testing.assert_allclose(a.astype(float), b.astype(float), rtol=rtol, atol=atol, err_msg=f"{what}: {k}")
        else:
            assert list(map(str, a)) == list(map(str, b)), f"{what}: {k}"


# --------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------
def mass_spring(declare=True) -> Model:
    """A unit mass on a spring, forced by input ``F``: outputs position ``x`` and velocity
    ``v`` (states: no direct feedthrough), explicit Euler; with ``declare=False`` no
    dependency declarations (FMI: depends on every input)."""
    deps = [] if declare else None
    return Model("MassSpring", [
        Var("k", causality="parameter", start=4.0), Var("x0", causality="parameter", start=1.0),
        Var("F", causality="input", start=0.0),
        Var("x", causality="output", depends=deps), Var("v", causality="output", depends=deps)],
        hooks={"enter_init": "S(0) = V(x0); S(1) = 0.0;",
               "calc": "V(x) = S(0); V(v) = S(1);",
               "step": "double a = -V(k) * S(0) + V(F); S(0) += h * S(1); S(1) += h * a;"})


def damper_controller(declare=True) -> Model:
    """F = -c v - kp x, direct feedthrough; ``declare=False``: no declarations."""
    deps = ["x", "v"] if declare else None
    return Model("Damper", [
        Var("c", causality="parameter", start=0.8), Var("kp", causality="parameter", start=0.5),
        Var("x", causality="input"), Var("v", causality="input"),
        Var("F", causality="output", depends=deps)],
        hooks={"calc": "V(F) = -V(c) * V(v) - V(kp) * V(x);"})
