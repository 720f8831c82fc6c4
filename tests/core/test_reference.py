"""Monolithic reference: convergence in the integrator tolerance, bad input."""

import numpy as np
import pytest

from dualcrane.core.errors import ParameterError
from dualcrane.experiments.paper import run_scenario
from dualcrane.engine.reference import simulate
from dualcrane.engine.scenario import Scenario


def test_closed_loop_metrics_converge_in_the_tolerance():
    # 8 s of Run24J (pitch): the default rtol 1e-10 against 1e-8 and 1e-12; the metrics
    # must agree to 1e-6 relative, far below the 1-6 % of the acceptance tolerances.
    sc = run_scenario("Run24J").with_(duration=8.0)
    ms = [simulate(sc, rtol=r).metrics() for r in (1e-8, 1e-10, 1e-12)]
    for key in ("J_l_theta", "J_rate", "J_power", "power_max"):
        assert ms[1][key] == pytest.approx(ms[2][key], rel=1e-6), key
        assert ms[0][key] == pytest.approx(ms[2][key], rel=1e-5), key


def test_output_grid_has_no_drift():
    res = simulate(Scenario(duration=3.0, output_step=0.1))
    assert np.array_equal(res["time"], np.arange(31) * 0.1)


@pytest.mark.parametrize("field,value", [("duration", -1.0), ("output_step", 0.0), ("height", float("nan")),
                                         ("actuator_bandwidth", -500.0)])
def test_bad_scenario_names_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        Scenario(**{field: value})


def test_results_do_not_depend_on_the_blas_thread_count():
    """Radau's LU factorizations round differently with 1 and 2 OpenBLAS threads (measured:
    Run06, 5 s, J_l 4e-12 relative apart); the engine pins one thread while it integrates,
    so a run repeats bit for bit on any machine and in any scheduler's workers."""
    from threadpoolctl import threadpool_limits

    from dualcrane.engine import reference
    from dualcrane.experiments.paper import run_scenario
    sc = run_scenario("Run06", duration=5.0)
    runs = []
    for n in (1, 2):
        with threadpool_limits(limits=n, user_api="blas"):
            runs.append(reference.simulate(sc))
    assert all(r.ok for r in runs)
    for k in ("payload_x", "payload_z", "payload_theta", "F1", "Lh1", "beta1"):
        assert np.array_equal(runs[0][k], runs[1][k]), k
