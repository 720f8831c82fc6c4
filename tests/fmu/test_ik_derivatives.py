"""IKController.fmu: the command derivatives (first-order hold) and ``predict_outputs``
(Jacobi masters), against a closed-loop monolithic reference run.

The input trajectory is ``dualcrane.engine.reference.simulate(run_scenario("Run37"),
duration 10 s)``: ship signals, actuator states, payload pose and velocity, sampled every
0.01 s, and the monolithic ``beta1_dot_cmd ...`` that the reference computed from them.

Tolerances (measured values in brackets):

* rate outputs vs the monolithic command columns: 1e-12 relative (floor 1) -- the same
  core function on the same doubles [0.0: bit-identical];
* derivative outputs vs finite differences of the rate outputs along the trajectory:
  the central difference D_h has an O(h^2) truncation error [4.7e-5 of max|x'|], so the
  check is against the Richardson combination (4 D_h - D_2h)/3, O(h^4): 1e-7 of
  max|x'| [5.5e-9], and D_2h / D_h error ratio 4 +- 10 % [4.00] (proves the residual is
  truncation, not a wrong derivative); samples whose stencil touches t = 0 or the end of
  the ramp-in (t = 5 s, where the ship jerk jumps: the commands are only C2 there) are
  left out;
* predict_outputs, read right after doStep(t, h) before new inputs (a Jacobi master):
  equal to the core map of the inputs extrapolated to t + h (1e-12), and its error
  against the commands at t + h below 2 % of the error without prediction
  [8e-5 vs 1.1e-2 of the command amplitude].
"""

import math

import numpy as np
import pytest

import dualcrane  # noqa: F401  (host copy first, see fmuvars.bootstrap)
from dualcrane.core import ik as core_ik
from dualcrane.experiments import paper
from dualcrane.engine import reference
from dualcrane.fmu.build import build_fmu
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.motion.sinusoids import ShipState

from fmu_helpers import ROOT, Instance

SAME_CORE = 1e-12
H = 0.01
CMD = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd")
DCMD = ("beta1_ddot_cmd", "beta2_ddot_cmd", "Lh1_ddot_cmd", "Lh2_ddot_cmd")
ORIGINAL_IN = ("x_s", "z_s", "theta_s", "x_s_dot", "z_s_dot", "theta_s_dot", "beta1", "beta2", "Lh1", "Lh2",
               "payload_x", "payload_z", "payload_theta", "x8_dot_cmd", "z8_dot_cmd")
RATE_IN = ("x_s_ddot", "z_s_ddot", "theta_s_ddot", "beta1_dot", "beta2_dot", "Lh1_dot", "Lh2_dot",
           "payload_x_dot", "payload_z_dot", "payload_theta_dot")
#: IK input -> reference column (the same names)
FED = tuple(n for n in ORIGINAL_IN + RATE_IN if not n.endswith("_cmd"))


@pytest.fixture(scope="module")
def ik_fmu(tmp_path_factory):
    return build_fmu(ROOT / "fmus" / "ik_controller" / "ik_controller.py", tmp_path_factory.mktemp("ik"))


@pytest.fixture(scope="module")
def run37():
    sc = paper.run_scenario("Run37").with_(duration=10.0, output_step=H)
    res = reference.simulate(sc)
    assert res.ok, res.error
    return sc, res.columns


def ik_parameters(sc):
    W = sc.weighting()
    assert np.count_nonzero(W - np.diag(np.diag(W))) == 0
    return {**{f"W_{i}{i}": float(W[i - 1, i - 1]) for i in range(1, 5)},
            "row3": sc.ik_row3, "payload_sensing": sc.payload_sensing}


def sample(cols, k):
    return {n: float(cols[n][k]) for n in FED}


def test_new_variables_follow_the_contract(ik_fmu):
    from fmpy import read_model_description

    md = read_model_description(str(ik_fmu))
    v = {x.name: x for x in md.modelVariables}
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    units = dict(zip(RATE_IN, ("m/s2", "m/s2", "rad/s2", "rad/s", "rad/s", "m/s", "m/s", "m/s", "m/s", "rad/s")))
    for n, unit in units.items():
        assert (v[n].causality, v[n].variability, v[n].unit, float(v[n].start)) == ("input", "continuous", unit, 0.0)
    for n, unit in zip(DCMD, ("rad/s2", "rad/s2", "m/s2", "m/s2")):
        assert (v[n].causality, v[n].unit) == ("output", unit)
        assert deps[n] == sorted(ORIGINAL_IN + RATE_IN)  # the derivative uses every input
    for n in CMD:  # the rate commands do not depend on the new inputs
        assert deps[n] == sorted(ORIGINAL_IN)
    p = v["predict_outputs"]
    assert (p.causality, p.variability, p.type, p.start) == ("parameter", "fixed", "Boolean", "false")
    # the new variables come after the original ones: the original value references are unchanged
    # and the rate limits (#15) after those
    new = set(RATE_IN + DCMD + ("predict_outputs",))
    newer = {n for n in v if n.startswith("rate_limit_")} | {"compensation_factor"}
    assert len(newer) == 5
    original = [x.valueReference for x in v.values() if x.name not in new | newer]
    assert min(v[n].valueReference for n in new) > max(original)
    assert min(v[n].valueReference for n in newer) > max(v[n].valueReference for n in new)


def test_rates_equal_the_monolithic_commands_and_derivatives_match_finite_differences(ik_fmu, run37):
    sc, cols = run37
    n = len(cols["time"])
    ik = Instance(ik_fmu).init(**ik_parameters(sc), **sample(cols, 0))
    rates, ders = np.zeros((n, 4)), np.zeros((n, 4))
    try:
        for k in range(n):
            ik.set_many(sample(cols, k))
            rates[k], ders[k] = ik.get_many(CMD), ik.get_many(DCMD)
            ik.step(float(cols["time"][k]), H)
    finally:
        ik.free()
    want = np.column_stack([cols[c] for c in CMD])
    assert np.all(np.abs(rates - want) <= SAME_CORE * np.maximum(1.0, np.abs(want)))
    assert np.abs(want).max(axis=0).min() > 0.05  # all four actuators work in this run

    t = cols["time"][2:-2]
    keep = (t > 2.5 * H) & (np.abs(t - sc.ship.ramp_time) > 2.5 * H)
    Dh = (rates[3:-1] - rates[1:-3]) / (2 * H)
    D2h = (rates[4:] - rates[:-4]) / (4 * H)
    richardson = (4.0 * Dh - D2h) / 3.0
    scale = np.abs(ders).max(axis=0)
    d = ders[2:-2]
    err_h = np.abs(d - Dh)[keep].max(axis=0) / scale
    err_2h = np.abs(d - D2h)[keep].max(axis=0) / scale
    err_r = np.abs(d - richardson)[keep].max(axis=0) / scale
    assert np.all(err_r < 1e-7), err_r
    assert np.all(np.abs(err_2h / err_h - 4.0) < 0.4), (err_h, err_2h)


def core_rates(sc, u, t=0.0):
    ctrl = core_ik.IKController(CraneGeometry(), sc.weighting(), row3=sc.ik_row3)
    ship = ShipState(x=u["x_s"], x_dot=u["x_s_dot"], z=u["z_s"], z_dot=u["z_s_dot"], theta=u["theta_s"],
                     theta_dot=u["theta_s_dot"])
    return ctrl.rates(t, ship, (u["beta1"], u["beta2"], u["Lh1"], u["Lh2"]),
                      (u["payload_x"], u["payload_z"], u["payload_theta"]))[0]


def extrapolated(u, h):
    """The documented prediction: ship to second order, positions to first order."""
    out = dict(u)
    for p in ("x_s", "z_s", "theta_s"):
        out[p] = u[p] + h * u[f"{p}_dot"] + 0.5 * h * h * u[f"{p}_ddot"]
        out[f"{p}_dot"] = u[f"{p}_dot"] + h * u[f"{p}_ddot"]
    for p in ("beta1", "beta2", "Lh1", "Lh2", "payload_x", "payload_z", "payload_theta"):
        out[p] = u[p] + h * u[f"{p}_dot"]
    return out


def jacobi(ik_fmu, sc, cols, predict, check=None):
    """Set the inputs at t_k, doStep, read the commands (what libcosim/Ecos do)."""
    n = len(cols["time"])
    ik = Instance(ik_fmu).init(**ik_parameters(sc), predict_outputs=predict, **sample(cols, 0))
    out = np.zeros((n - 1, 4))
    try:
        for k in range(n - 1):
            u = sample(cols, k)
            ik.set_many(u)
            ik.step(float(cols["time"][k]), H)
            out[k] = ik.get_many(CMD)
            if check is not None and k in check:
                check[k](ik, u)
    finally:
        ik.free()
    return out


def test_predict_outputs_gives_a_jacobi_master_the_commands_for_the_end_of_the_step(ik_fmu, run37):
    sc, cols = run37
    want = np.column_stack([c for c in (cols[x][1:] for x in CMD)])
    amplitude = np.abs(want).max(axis=0)

    def exact(ik, u):  # right after the step: the core map of the extrapolated inputs
        got, ref = ik.get_many(CMD), core_rates(sc, extrapolated(u, H))
        assert all(abs(a - b) <= SAME_CORE * max(1.0, abs(b)) for a, b in zip(got, ref)), (got, ref)

    def fresh(ik, u):  # an input set after the step is used as set, the others stay extrapolated
        e = extrapolated(u, H)
        ik.set("beta1", u["beta1"] + 1e-3)
        ref = core_rates(sc, dict(e, beta1=u["beta1"] + 1e-3))
        assert all(abs(a - b) <= SAME_CORE * max(1.0, abs(b)) for a, b in zip(ik.get_many(CMD), ref))

    held = jacobi(ik_fmu, sc, cols, False)
    predicted = jacobi(ik_fmu, sc, cols, True, check={300: exact, 700: exact, 701: fresh})
    err_held = np.abs(held - want).max(axis=0) / amplitude
    err_pred = np.abs(predicted - want).max(axis=0) / amplitude
    assert np.all(err_held > 3e-3), err_held  # one step late: O(h)
    assert np.all(err_pred < 0.02 * err_held), (err_pred, err_held)


def test_predict_outputs_without_a_step_and_with_a_gauss_seidel_master_changes_nothing(ik_fmu, run37):
    sc, cols = run37
    a = Instance(ik_fmu, name="plain").init(**ik_parameters(sc), **sample(cols, 0))
    b = Instance(ik_fmu, unzip_dir=a.unzip, name="predicting").init(**ik_parameters(sc), predict_outputs=True,
                                                                    **sample(cols, 0))
    try:
        assert a.get_many(CMD + DCMD) == b.get_many(CMD + DCMD)  # initialization: no step yet
        for k in range(0, 60, 3):
            for inst in (a, b):  # ordered: every connected input set before reading
                inst.set_many(sample(cols, k))
            assert a.get_many(CMD + DCMD) == b.get_many(CMD + DCMD), k
            for inst in (a, b):
                inst.step(float(cols["time"][k]), H)
    finally:
        a.free()
        b.free()


def test_state_restore_with_prediction_is_bit_identical(ik_fmu, run37):
    sc, cols = run37
    ik = Instance(ik_fmu).init(**ik_parameters(sc), predict_outputs=True, **sample(cols, 0))
    try:
        for k in range(3):
            ik.set_many(sample(cols, k))
            ik.step(float(cols["time"][k]), H)
        state = ik.fmu.getFMUstate()

        def run():
            rows = [ik.get_many(CMD + DCMD)]  # the prediction pending at the saved state
            for k in range(3, 8):
                ik.set_many(sample(cols, k))
                ik.step(float(cols["time"][k]), H)
                rows.append(ik.get_many(CMD + DCMD))
            return rows

        first = run()
        ik.fmu.setFMUstate(state)
        assert run() == first
        ik.fmu.freeFMUstate(state)
        assert not any(math.isnan(x) for row in first for x in row)
    finally:
        ik.free()


def test_a_nan_rate_input_is_refused_by_the_step_like_any_input(ik_fmu):
    from fmu_helpers import ERROR, OK

    ik = Instance(ik_fmu).init()
    try:
        assert ik.try_step(0.0, 0.01) == OK
        ik.set("payload_theta_dot", float("nan"))
        assert all(math.isnan(x) for x in ik.get_many(DCMD)) and not any(math.isnan(x) for x in ik.get_many(CMD))
        assert ik.try_step(0.01, 0.01) == ERROR  # a NaN input: fmi2Error with the input and the time
        assert "payload_theta_dot=nan" in ik.messages(ERROR)[-1] and "at t=0.01" in ik.messages(ERROR)[-1]
        ik.set("payload_theta_dot", 0.0)
        assert ik.try_step(0.01, 0.01) == OK
    finally:
        ik.free()
