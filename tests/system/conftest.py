"""Session fixtures: the dissertation runs are computed once, two at a time."""

import concurrent.futures as cf
import multiprocessing as mp

import pytest

from dualcrane.experiments import paper
from dualcrane.experiments.paper_data import ASSERTED_RUNS

#: Table 2 rows of the default test run: two near resonance (8.75 s / rho 0 is the exact
#: 19 m pendulum resonance, 8.05 s / rho -7.5 is the nonlinear resonance next to the
#: excluded -10 row), one at the second (rotational) resonance and one far from both.
DEFAULT_TABLE2_ROWS = ((8.75, 0.0), (8.05, -7.5), (8.05, 30.0), (8.05, 5.0))


def _compute(rows, runs):
    tasks = [("table2", r) for r in rows] + [("run", n) for n in runs]
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn")) as ex:
        return dict(ex.map(paper._task, tasks))


@pytest.fixture(scope="session")
def default_reproduction():
    """{("table2", (T_F, rho)): values, ("run", name): values} for the default test set."""
    return _compute(DEFAULT_TABLE2_ROWS, ASSERTED_RUNS)


@pytest.fixture(scope="session")
def full_reproduction():
    from dualcrane.experiments.paper_data import TABLE2, TABLE4
    return _compute([r[:2] for r in TABLE2], list(TABLE4))


def assert_engines_agree(fmpy, reference, k_atol, pose_atol, j_rtol) -> tuple:
    """A limited run on the FMUs and on the reference engine, each (result, metrics): the
    same time grid, ik.compensation_factor within ``k_atol``, the payload pose within
    ``pose_atol`` (m, rad) and J_L+theta within ``j_rtol`` relative.  Returns (dk, dpose)."""
    import numpy as np
    (a, ma), (b, mb) = fmpy, reference
    assert np.array_equal(a["time"], b["time"])
    dk = np.max(np.abs(np.asarray(a["ik.compensation_factor"]) - np.asarray(b["ik.compensation_factor"])))
    dp = {c: float(np.max(np.abs(np.asarray(a[c]) - np.asarray(b[c]))))
          for c in ("plant.payload_x", "plant.payload_z", "plant.payload_theta")}
    assert dk <= k_atol and max(dp.values()) <= pose_atol, (dk, dp)
    assert abs(ma["J_l_theta"] - mb["J_l_theta"]) <= j_rtol * mb["J_l_theta"], (ma["J_l_theta"], mb["J_l_theta"])
    return dk, dp
