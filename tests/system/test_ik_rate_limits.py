"""A hold controller that knows its limits (issue 15), closed loop, both engines.

The default run (`Default`: Run37's rig, pose and motion) with rate limits on all four
drives (the actuators' rate_limit) and the same values told to the IK (ik.rate_limit_*),
set as a user would (--set); the FMUs run by our master (``engine fmpy``) and the
reference engine (``engine reference``: the runner maps ik.rate_limit_* to
Scenario.ik_rate_limits, `experiments.runner.scenario_from_values`).  LIMITS are below the
free run's peak commands over 0-5 s (0.055, 0.059 rad/s; 1.93, 2.44 m/s).

Checked, with the values measured on the 5 s default-suite run [the 20 s run under slow]:

* the commanded rates never exceed the limits: max |u_i| / R_i - 1 <= AT_LIMIT_RTOL
  [2.2e-16 = 1 ulp, in both engines], nor do the drives' rates (each drive also limits
  itself): the actuator FMUs to AT_LIMIT_RTOL [2.2e-16], the reference engine's integrated
  rates to REF_RATE_RTOL (DOP853 at rtol 1e-10, as tests/core/test_drive_limits.py) [1.9e-15];
* compensation_factor < 1 while a limit binds [min 0.482; 33 % of the samples], and then
  the tightest channel is at its limit (the direction of the command vector is kept);
* the engines agree: compensation_factor to K_ATOL [3.9e-6; 1.5e-5], the payload pose to
  POSE_ATOL [2.1e-4 m in z8; 2.1e-4 m; at h = 0.005 / 0.0025 s it is 3.1e-5 / 5.6e-6 m over
  5 s: the FMUs' step error at the kinks of k, not a model difference], J_L+theta to J_RTOL
  [2.2e-4; 3.4e-6 relative];
* [slow] what the limits cost: J_L+theta 2.122 m over 20 s against 0.0123 m free (k down
  to 0.276, < 1 on 69 % of the samples).
"""

import numpy as np
import pytest

from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one

from .conftest import assert_engines_agree

ACTUATORS = {"beta1": "luff1", "beta2": "luff2", "Lh1": "hoist1", "Lh2": "hoist2"}
LIMITS = {"beta1": 0.04, "beta2": 0.05, "Lh1": 1.2, "Lh2": 1.2}  # rad/s, rad/s, m/s, m/s
OVERRIDES = ([f"ik.rate_limit_{ch}={v!r}" for ch, v in LIMITS.items()]
             + [f"{ACTUATORS[ch]}.rate_limit={v!r}" for ch, v in LIMITS.items()])
#: a command scaled to its limit (k = R / |u|, then k u) is R to 1 ulp
AT_LIMIT_RTOL = 4.5e-16
REF_RATE_RTOL = 1e-9
K_ATOL = 3e-5
POSE_ATOL = 5e-4
J_RTOL = 1e-3
SHORT, LONG = 5.0, 20.0


def limited(engine, stop, overrides=OVERRIDES):
    res, metrics = run_one(RunRequest(engine, scenario="Default", engine=engine, stop_time=stop,
                                      overrides=list(overrides)))
    assert res.ok, res.error
    return res, metrics


@pytest.fixture(scope="module")
def short(fmu_dir):
    return {e: limited(e, SHORT) for e in ("fmpy", "reference")}


def check_limits(res, rate_rtol):
    """The limits hold; returns the compensation factor."""
    R = np.array(list(LIMITS.values()))
    cmd = np.c_[tuple(np.asarray(res[f"ik.{ch}_dot_cmd"]) for ch in LIMITS)]
    assert np.all(np.max(np.abs(cmd), axis=0) <= R * (1.0 + AT_LIMIT_RTOL)), np.max(np.abs(cmd), axis=0) / R - 1
    if "luff1.rate" in res.columns:
        rate = np.c_[tuple(np.asarray(res[f"{a}.rate"]) for a in ACTUATORS.values())]
        assert np.all(np.max(np.abs(rate), axis=0) <= R * (1.0 + rate_rtol)), np.max(np.abs(rate), axis=0) / R - 1
    k = np.asarray(res["ik.compensation_factor"])
    assert np.all((k > 0.0) & (k <= 1.0))
    at = k < 1.0
    assert 0.1 < np.mean(at) < 0.9 and np.min(k) < 0.6
    tight = np.max(np.abs(cmd[at]) / R, axis=1)  # scaled: the tightest channel exactly at its limit
    assert np.max(np.abs(tight - 1.0)) <= AT_LIMIT_RTOL
    return k


@pytest.mark.parametrize("engine", ["fmpy", "reference"])
def test_the_commanded_rates_stay_within_the_limits(short, engine):
    check_limits(short[engine][0], AT_LIMIT_RTOL if engine == "fmpy" else REF_RATE_RTOL)


def agree(runs):
    return assert_engines_agree(runs["fmpy"], runs["reference"], K_ATOL, POSE_ATOL, J_RTOL)


def test_the_engines_agree_on_the_limited_run(short):
    agree(short)


@pytest.mark.slow
def test_a_longer_limited_run_and_what_the_limits_cost(fmu_dir):
    """20 s: the limits hold throughout in both engines, the engines agree, and the
    compensation given up shows in J_L+theta against the free run."""
    runs = {e: limited(e, LONG) for e in ("fmpy", "reference")}
    for e, (r, _) in runs.items():
        check_limits(r, AT_LIMIT_RTOL if e == "fmpy" else REF_RATE_RTOL)
    agree(runs)
    free = limited("fmpy", LONG, overrides=())[1]["J_l_theta"]
    assert runs["fmpy"][1]["J_l_theta"] > 10.0 * free
