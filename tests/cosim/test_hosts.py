"""The reference hosts' helpers (libcosim_host, ecos_host): every sample kept, only what was
asked recorded, each variable with its own type."""

import numpy as np
import pytest

from dualcrane.cosim import ecos_host
from dualcrane.cosim.master import simulate_system

from . import cfmu
from .conftest import Model, Var, assert_columns_equal, libcosim_or_skip

KINDS = Model("Kinds", [
    Var("x", causality="output", depends=[]), Var("n", "Integer", "output", depends=[]),
    Var("b", "Boolean", "output", depends=[]), Var("s", "String", "output", depends=[])],
    prelude="#define SB 32",
    hooks={"calc": "static char buf[SB]; V(x) = 0.5 * S(0); V(n) = (int)S(0); V(b) = ((int)S(0)) % 3 == 0;"
                   "snprintf(buf, SB, \"k%d\", (int)S(0)); free(V(s)); V(s) = strdup(buf);",
           "step": "S(0) += 1.0;"})


@pytest.fixture
def kinds_system(tmp_path, fmu_cache):
    return cfmu.write_system(tmp_path / "kinds", {"k": KINDS}, cache_dir=fmu_cache, stop_time=1.0, step=0.001)


def test_libcosim_keeps_every_sample(kinds_system):
    """12,001 samples: more than the 10,000 libcosimc's default observer buffer keeps."""
    lc = libcosim_or_skip().run_libcosim(kinds_system, stop_time=12.0, step=0.001, record=["k.x"])
    assert len(lc["time"]) == 12001 and set(lc) == {"time", "k.x", "_log"}
    np.testing.assert_allclose(lc["k.x"], 0.5 * np.arange(12001))


def test_libcosim_with_the_systems_own_step(kinds_system):
    """step=None: the file's osp:FixedStepAlgorithm (1 ms here), all 1001 samples."""
    lc = libcosim_or_skip().run_libcosim(kinds_system, stop_time=1.0, step=None, record=["k.n"])
    assert len(lc["time"]) == 1001 and lc["time"][1] == pytest.approx(0.001)


def test_libcosim_records_each_type_with_its_getter(kinds_system):
    rec = ["k.x", "k.n", "k.b", "k.s"]
    lc = libcosim_or_skip().run_libcosim(kinds_system, stop_time=0.01, step=0.001, record=rec)
    ours = simulate_system(kinds_system, stop_time=0.01, step=0.001, record=rec, algorithm="jacobi")
    assert lc["k.n"].dtype.kind == "i" and lc["k.b"].dtype == bool and lc["k.s"].dtype == object
    assert list(lc["k.s"]) == [f"k{i}" for i in range(11)] and list(lc["k.b"]) == [i % 3 == 0 for i in range(11)]
    assert_columns_equal(lc, ours.columns, rec, rtol=0, atol=0, what="libcosim, every type")


def test_ecos_records_each_type_with_its_getter(kinds_system):
    why = ecos_host.available()
    if why is not None:
        pytest.skip(why)
    rec = ["k.x", "k.n", "k.b", "k.s"]
    ec = ecos_host.run_ecos(kinds_system, stop_time=0.01, step=0.001, record=rec)
    assert set(ec) == {"time", "_log", *rec}
    assert ec["k.n"].dtype.kind == "i" and ec["k.b"].dtype == bool and ec["k.s"].dtype == object
    assert list(ec["k.n"]) == list(range(11)) and list(ec["k.s"]) == [f"k{i}" for i in range(11)]
    default = ecos_host.run_ecos(kinds_system, stop_time=0.01, step=0.001)
    assert set(default) == {"time", "_log", "k.x"}  # by default the Real outputs only
