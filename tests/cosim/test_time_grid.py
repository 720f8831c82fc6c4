"""The communication grid t_k = t0 + k h and the stop times the master accepts."""

import math

import numpy as np
import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import check_time_grid, simulate_system

from .conftest import Model, Var

CLOCK = Model("Clock", [Var("seen", causality="output", depends=[]), Var("steps", "Integer", "output", depends=[]),
                        Var("h_seen", causality="output", depends=[]), Var("cp", causality="output", depends=[])],
              hooks={"calc": "V(seen) = T;", "step": "V(steps) += 1; V(h_seen) = h; V(cp) = t;"})


def test_multiples_and_their_rounding():
    assert check_time_grid(0.0, 100.0, 0.01) == (10000, 0.0, "")
    assert check_time_grid(0.0, 35.35533905932738, 0.001767766952966369)[0] == 20000  # the lab set: 19999.999999999996
    assert check_time_grid(2.5, 2.5, 0.1)[0] == 0


@pytest.mark.parametrize("start, stop, step, message", [
    (0.0, float("nan"), 0.01, "stop time nan is not a finite number"),
    (0.0, float("inf"), 0.01, "stop time inf is not a finite number"),
    (float("-inf"), 1.0, 0.01, "start time -inf"),
    (0.0, 1.0, float("nan"), "step nan"),
    (0.0, 1.0, 0.0, "step 0.0 s must be > 0"),
    (0.0, 1.0, -0.01, "must be > 0"),
    (0.0, None, 0.01, "stop time None"),
    (5.0, 1.0, 0.01, "stop time 1 s is before the start time 5 s"),
])
def test_refused(start, stop, step, message):
    with pytest.raises(ssp.SystemFileError, match=message):
        check_time_grid(start, stop, step)


def test_not_a_multiple_refused_floored_or_partial():
    with pytest.raises(ssp.SystemFileError, match=r"3\.005 s is not a multiple of the step 0\.01 s .* give 3 or 3\.01"):
        check_time_grid(0.0, 3.005, 0.01, end="refuse")
    n, partial, note = check_time_grid(0.0, 3.005, 0.01, end="floor")
    assert n == 300 and partial == 0.0 and "ends at t = 3 s" in note
    n, partial, note = check_time_grid(0.0, 3.005, 0.01, end="partial")
    assert n == 300 and partial == pytest.approx(0.005) and "partial step" in note


def test_more_than_max_steps_needs_force():
    with pytest.raises(ssp.SystemFileError, match=r"20000000 steps .* give --force"):
        check_time_grid(0.0, 2e5, 0.01, max_steps=10**7)
    assert check_time_grid(0.0, 1e5, 0.01, max_steps=10**7)[0] == 10**7


def test_communication_points_are_counted_in_integers(make_system):
    """1000 steps of h = 0.1 from t0 = 0.3: every t_k is exactly 0.3 + k * 0.1 as the FMU sees
    it (summing h would drift by ~1e-13 s), and the FMU is stepped exactly n times."""
    d = make_system("clock", {"c": CLOCK}, stop_time=100.3, step=0.1)
    system = ssp.load_system(d)
    system.start_time = 0.3
    res = simulate_system(system, stop_time=100.3, step=0.1)
    assert res.ok, res.error
    k = np.arange(1001)
    assert np.array_equal(res["time"], 0.3 + k * 0.1)
    assert res["c.seen"][0] == 0.3  # fmi2SetupExperiment's start time
    assert np.array_equal(res["c.cp"][1:], 0.3 + k[:-1] * 0.1)  # each step's communication point, as passed
    assert res["c.steps"][-1] == 1000
    summed = 0.3
    for _ in range(1000):
        summed += 0.1
    assert summed != res["time"][-1]  # what accumulating would have given


def test_partial_last_step_is_taken_and_said(make_system):
    d = make_system("clock2", {"c": CLOCK})
    notes = []
    res = simulate_system(d, stop_time=0.25, step=0.1, end="partial", log=notes.append)
    assert res.ok
    assert list(res["time"]) == [0.0, 0.1, 0.2, 0.25]
    assert res["c.h_seen"][-1] == pytest.approx(0.05) and math.isclose(res["c.seen"][-1], 0.25)
    assert any("partial step" in n for n in notes) and "partial step" in res.info["note"]
    floor = simulate_system(d, stop_time=0.25, step=0.1, log=notes.append)  # the API's default
    assert list(floor["time"]) == [0.0, 0.1, 0.2] and "ends at t = 0.2 s" in floor.info["note"]
    with pytest.raises(ssp.SystemFileError, match="not a multiple"):
        simulate_system(d, stop_time=0.25, step=0.1, end="refuse")
