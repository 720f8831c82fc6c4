"""IKController.fmu that knows its drives' rate limits (issue 15): rate_limit_beta1 ...
rate_limit_Lh2 (0 = none) and compensation_factor, in both flavours.

References:

* the rule itself, `dualcrane.core.actuators.scale_to_rate_limits` of the core IK's rates
  (one factor k in (0, 1], direction kept): the Python FMU's commands are that, bit for bit;
* the two flavours: the native twin (fmus/ik_controller/native) against the Python FMU on
  the seeded inputs of tests/fmu/test_native.py (Run37 parameter set, 200 steps, 20 % of
  them at other step sizes) with limits that bind on 60 % of the reads: every output,
  compensation_factor and the command derivatives (the central difference of the scaled
  probes) included, to TWIN_RTOL x the output's peak [measured 0.0: bit-identical];
* a limit tuned between steps, a bad one refused by both with the same message.
"""

import math

import numpy as np
import pytest

import dualcrane  # noqa: F401  (host copy first, see fmuvars.bootstrap)

import native_helpers as H
from fmu_helpers import DISCARD, ERROR, Instance

TWIN_RTOL = 1e-12
CMD = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd")
DCMD = ("beta1_ddot_cmd", "beta2_ddot_cmd", "Lh1_ddot_cmd", "Lh2_ddot_cmd")
LIMITS = ("rate_limit_beta1", "rate_limit_beta2", "rate_limit_Lh1", "rate_limit_Lh2")
#: a command scaled to its limit: k = R / |u|, then k u, is R to 1 ulp (measured 2.2e-16)
AT_LIMIT_RTOL = 4.5e-16


@pytest.fixture(scope="module")
def native_ik(fmus, tmp_path_factory):
    """The native IKController (linux64) of this checkout, built from the session's Python
    FMU (zig caches the objects: ~1 s when test_native.py built it already)."""
    got = H.build_native(fmus, tmp_path_factory.mktemp("native_ik"), ["linux64"], mids=["IKController"])
    r = got.get("IKController")
    if r is None:
        pytest.fail(f"no native IKController: {H.missing_sources('IKController')}", pytrace=False)
    if isinstance(r, str):
        pytest.fail(f"the native IKController does not build: {r}", pytrace=False)
    return r


def _col(run, name):
    return run.rows[:, run.outputs.index(name)]


def test_the_twins_agree_with_rate_limits_binding(fmus, native_ik):
    case = H.make_case("IKController", "Run37", 200, 7)
    free = H.drive(fmus["IKController"], case)
    assert free.error is None
    peak = {n: float(np.max(np.abs(_col(free, n)))) for n in CMD}
    # luff 1 at half its peak, hoist 2 at 60 %: the two bind at different times
    lim = {"rate_limit_beta1": 0.5 * peak["beta1_dot_cmd"], "rate_limit_Lh2": 0.6 * peak["Lh2_dot_cmd"]}
    case.params.update(lim)
    a, b = H.drive(native_ik, case), H.drive(fmus["IKController"], case)
    assert a.error is None and b.error is None, (a.error, b.error, b.log[-3:])
    assert a.labels == b.labels and "compensation_factor" in b.outputs
    worst = {n: err for n, (err, _, _) in H.compare_runs(a, b).items()}
    assert max(worst.values()) <= TWIN_RTOL, {n: e for n, e in worst.items() if e > TWIN_RTOL}
    k = _col(b, "compensation_factor")
    assert 0.4 < np.min(k) < 0.6 and np.max(k) == 1.0 and 0.3 < np.mean(k < 1.0) < 0.9  # [0.50, 60 % scaled]
    cmd = np.c_[tuple(_col(b, n) for n in CMD)]
    R = np.array([lim.get(n, 0.0) for n in LIMITS])
    bound = R > 0
    assert np.all(np.abs(cmd[:, bound]) <= R[bound] * (1.0 + AT_LIMIT_RTOL))
    at = k < 1.0  # scaled: the tightest limited channel is at its limit, the direction is the free one's
    tight = np.max(np.abs(cmd[at][:, bound]) / R[bound], axis=1)
    assert np.max(np.abs(tight - 1.0)) <= AT_LIMIT_RTOL
    free_cmd = np.c_[tuple(_col(free, n) for n in CMD)]
    np.testing.assert_array_equal(cmd, free_cmd * k[:, None])  # a static map of the same inputs: k x the free one
    # the derivatives are those of the scaled command: they differ from the free ones where k < 1
    assert not np.array_equal(_col(b, "Lh2_ddot_cmd")[at], _col(free, "Lh2_ddot_cmd")[at])


def test_limits_off_are_the_free_controller_bit_for_bit(fmus, native_ik):
    """rate_limit_* = 0 (the default) leaves every output as it was: the dissertation's runs
    do not change, in either flavour."""
    case = H.make_case("IKController", "Run08A", 60, 11)
    ref = H.drive(fmus["IKController"], case)
    case.params.update({n: 0.0 for n in LIMITS})
    for path in (fmus["IKController"], native_ik):
        r = H.drive(path, case)
        same = H.compare_runs(r, ref)
        assert all(err <= (0.0 if path == fmus["IKController"] else TWIN_RTOL) for err, _, _ in same.values())
        assert np.all(_col(r, "compensation_factor") == 1.0)


def test_a_limit_tuned_between_steps_and_a_bad_one(fmus, native_ik):
    from dualcrane.core.actuators import scale_to_rate_limits
    pair = [Instance(fmus["IKController"], name="py"), Instance(native_ik, name="nat")]
    try:
        for i in pair:
            i.init(x_s_dot=0.3, z_s_dot=-0.2, theta_s_dot=0.01, x_s_ddot=0.05)
        free = pair[0].get_many(CMD)
        for i in pair:
            i.set("rate_limit_Lh1", 0.5 * abs(free[2]))  # tunable: set between steps
            assert i.try_step(0.0, 0.01) == 0
        got = [i.get_many(CMD + DCMD + ("compensation_factor",)) for i in pair]
        want, k = scale_to_rate_limits(free, [0.0, 0.0, 0.5 * abs(free[2]), 0.0])
        assert got[0][:4] == want and got[0][-1] == k == 0.5
        assert got[1] == got[0]  # native = Python, derivatives included
        for i in pair:
            i.set("rate_limit_beta2", -1.0)
            assert i.try_step(0.01, 0.01) == DISCARD
            assert any("tunable parameter 'rate_limit_beta2' = -1.0 is invalid: must be finite and >= 0; step not "
                       "taken" in m for m in i.messages(DISCARD)), i.messages()
            i.set("rate_limit_beta2", 0.0)  # repaired: the step goes on
            assert i.try_step(0.01, 0.01) == 0
    finally:
        for i in pair:
            i.free()
    for path in (fmus["IKController"], native_ik):  # a bad limit at initialization: fmi2Error naming it
        i = Instance(path, name="bad")
        try:
            i.setup(rate_limit_Lh2=math.nan)
            with pytest.raises(Exception):
                i.fmu.exitInitializationMode()
            assert any("parameter 'rate_limit_Lh2' = nan is invalid: must be finite and >= 0" in m
                       for m in i.messages(ERROR)), i.messages()
        finally:
            i.free()
