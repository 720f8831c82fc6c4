"""The shipped drive-limits runs (issue 15): `Limits_rate` (the default run with rate limits
on its four drives, told to the IK: one factor k on the command vector, ik.compensation_factor)
and its twin `Limits_rate_ik_unaware` (only the drives know them: each clips its own
command), as a user runs them (``scenario=``, the shipped parameter folders), through the
FMUs (``engine fmpy``) and on the reference engine.  paper.LIMITS_RATES are ~90 % of the
default run's peak rates (paper.py says why).

Default suite: SHORT s, where the limits first bind at 9.95 s (measured, both engines):

* no drive rate exceeds its limit: the actuator FMUs to AT_LIMIT_RTOL [measured 2.2e-16 =
  1 ulp, luff2; by 12 s the others stay 17-44 % below theirs], the reference engine's
  integrated rates to REF_RATE_RTOL [a continuous band resolved to the integrator's
  tolerance, Radau rtol 1e-11: measured 5.4e-14 (Limits_rate), 2.6e-14 (unaware) with two
  BLAS threads, 4.4e-12 with the one the engine now pins: it moves with the LU's rounding];
* Limits_rate: compensation_factor < 1 from 9.95 s [4.0 % of the samples, min 0.976], then
  the tightest command exactly at its limit (AT_LIMIT_RTOL); == 1 wherever every command is
  below its limit; the drives see commands within their limits;
* Limits_rate_ik_unaware: compensation_factor == 1 throughout, the drives clip instead
  (limit_active, time_in_limits > 0);
* the engines agree: compensation_factor to K_ATOL [3.7e-6], the payload pose to POSE_ATOL
  [6.5e-5 m in x; 6.1e-5 m unaware], J_L+theta to J_RTOL [3.7e-4; 1.2e-3 relative unaware].

[slow] the whole 100 s through the FMUs against `Default` (the numbers systems/README.md
reports): J_L+theta 0.3916 m (IK aware) and 0.1871 m (unaware) against 0.0438 m; k down
to 0.862, < 1 for 11.2 s; the drives' own limits act 0.50 s in the aware run (the
first-order hold of a command whose k kinks within a step) and 12.6 s in the unaware one.
"""

import numpy as np
import pytest

from dualcrane.experiments import paper
from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one

from .conftest import assert_engines_agree

DRIVES = ("luff1", "luff2", "hoist1", "hoist2")
CHANNELS = ("beta1", "beta2", "Lh1", "Lh2")
R = np.array(paper.LIMITS_RATES)
AT_LIMIT_RTOL = 4.5e-16
REF_RATE_RTOL = 1e-11
K_ATOL = 1e-5
POSE_ATOL = 2e-4
J_RTOL = 3e-3
SHORT = 12.0
#: the first time a limit binds in the shipped runs (s, measured 9.95 s in both engines)
FIRST_BIND = 9.9
NAMES = (paper.LIMITS_NAME, paper.LIMITS_UNAWARE_NAME)


def run(name, engine, stop):
    res, metrics = run_one(RunRequest(f"{name}-{engine}", scenario=name, engine=engine, stop_time=stop))
    assert res.ok, res.error
    return res, metrics


@pytest.fixture(scope="module")
def short(fmu_dir):
    return {(n, e): run(n, e, SHORT) for n in NAMES for e in ("fmpy", "reference")}


def columns(res, kind):
    return np.c_[tuple(np.asarray(res[f"{d}.{kind}"]) for d in DRIVES)]


def commands(res):
    return np.c_[tuple(np.asarray(res[f"ik.{c}_dot_cmd"]) for c in CHANNELS)]


def check_rates(res, rtol):
    peak = np.max(np.abs(columns(res, "rate")), axis=0)
    assert np.all(peak <= R * (1.0 + rtol)), peak / R - 1.0
    return peak


@pytest.mark.parametrize("engine", ["fmpy", "reference"])
@pytest.mark.parametrize("name", NAMES)
def test_no_drive_rate_exceeds_its_limit(short, name, engine):
    res = short[name, engine][0]
    peak = check_rates(res, AT_LIMIT_RTOL if engine == "fmpy" else REF_RATE_RTOL)
    assert peak[1] >= R[1] * (1.0 - 1e-12)  # luff2 reaches its limit (by 12 s the others stay 17-44 % below)


@pytest.mark.parametrize("engine", ["fmpy", "reference"])
def test_the_ik_that_knows_the_limits_scales_its_commands_only_while_one_binds(short, engine):
    res = short[paper.LIMITS_NAME, engine][0]
    t, k = np.asarray(res["time"]), np.asarray(res["ik.compensation_factor"])
    ratio = np.max(np.abs(commands(res)) / R, axis=1)
    binding = k < 1.0
    assert binding.any() and np.all(k > 0.9)
    assert np.all(t[binding] >= FIRST_BIND)
    assert np.max(np.abs(ratio[binding] - 1.0)) <= AT_LIMIT_RTOL  # scaled: the tightest channel at its limit
    assert np.all(ratio <= 1.0 + AT_LIMIT_RTOL)  # the drives get commands within their limits
    assert np.all(k[ratio < 1.0 - 1e-12] == 1.0)  # nothing binds: the command is the IK's own


def test_the_ik_that_does_not_know_them_leaves_the_clipping_to_the_drives(short):
    res = short[paper.LIMITS_UNAWARE_NAME, "fmpy"][0]
    assert np.all(np.asarray(res["ik.compensation_factor"]) == 1.0)
    active = columns(res, "limit_active")
    assert np.any(active[:, 1] > 0.0)  # luff2 clips
    assert np.max(np.abs(commands(res))[:, 1]) > R[1]  # the command they clip exceeds the limit
    assert columns(res, "time_in_limits")[-1, 1] > 0.0


def agree(runs, name):
    assert_engines_agree(runs[name, "fmpy"], runs[name, "reference"], K_ATOL, POSE_ATOL, J_RTOL)


@pytest.mark.parametrize("name", NAMES)
def test_the_engines_agree_on_the_shipped_limits_runs(short, name):
    agree(short, name)


@pytest.mark.slow
def test_what_the_limits_cost_over_the_whole_run(fmu_dir):
    """100 s through the FMUs: the limits hold throughout, and J_L+theta, the minimum k and the
    times in limits are the ones systems/README.md reports (to 1e-3 relative: the numbers
    are printed to 4 digits)."""
    aware, unaware = (run(n, "fmpy", paper.CLOSED_LOOP_DURATION) for n in NAMES)
    free = run(paper.DEFAULT_NAME, "fmpy", paper.CLOSED_LOOP_DURATION)
    for res, _ in (aware, unaware):
        check_rates(res, AT_LIMIT_RTOL)
    J = [m["J_l_theta"] for _, m in (free, aware, unaware)]
    assert J == pytest.approx([0.04385, 0.3916, 0.1871], rel=1e-3), J
    k = np.asarray(aware[0]["ik.compensation_factor"])
    assert k.min() == pytest.approx(0.8619, abs=1e-4) and np.mean(k < 1.0) == pytest.approx(0.1116, abs=2e-3)
    assert np.all(np.asarray(unaware[0]["ik.compensation_factor"]) == 1.0)
    # the drives' own limits (s): the aware IK leaves them little, the unaware one all of it
    t_aware, t_unaware = (float(np.sum(columns(r, "time_in_limits")[-1])) for r, _ in (aware, unaware))
    assert t_aware == pytest.approx(0.50, abs=0.02) and t_unaware == pytest.approx(12.61, abs=0.05)


def test_the_drives_figure_shows_the_loss_of_compensation(short):
    """drives.png of a limits run (`dualcrane.cli.fault_plots.fault_axes`): a last row with
    the IK's compensation_factor and the drives' time in limits, their extremes named, and
    the rate bands named in deg/s with the SI value."""
    import matplotlib.pyplot as plt

    from dualcrane.cli import fault_plots as fp
    runs = {n: short[n, "fmpy"][0].columns for n in NAMES}
    bands = {n: {"rate": [(r, "")]} for n, r in zip(DRIVES, paper.LIMITS_RATES)}
    fig = fp.fault_axes(runs, bands=bands)
    try:
        panel = {ax.get_ylabel(): ax for ax in fig.axes}
        assert len(fig.axes) == 14
        k_ax = panel["IK compensation factor k (1)"]
        k = np.asarray(runs[paper.LIMITS_NAME]["ik.compensation_factor"])
        assert np.array_equal(k_ax.get_lines()[0].get_ydata(), k)
        text = " ".join(t.get_text() for t in k_ax.texts)
        assert f"min k {k.min():.4g}" in text and paper.LIMITS_UNAWARE_NAME not in text  # its k stays 1
        t_ax = panel["drives' time in limits (s)"]
        clipped = float(np.asarray(runs[paper.LIMITS_UNAWARE_NAME]["luff2.time_in_limits"])[-1])
        assert f"luff2 {clipped:.4g} s" in " ".join(t.get_text() for t in t_ax.texts)
        assert "rate limit \u00b16.875 deg/s (0.12 rad/s)" in " ".join(t.get_text() for t in panel["luff2 rate (deg/s)"].texts)
    finally:
        plt.close(fig)
