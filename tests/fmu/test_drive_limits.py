"""Drive limits, faults (issue 15) and the ship's ramp shape (issue 13) through the FMUs:
the native twins bit for bit with the Python flavour on the new parameters, the FMU
outputs against the core model they wrap, and the FMU engine against the monolithic
reference engine, both as `dualcrane run --engine fmpy|reference` runs them (the
reference reads the same parameters through `dualcrane.fmu.interface.drives_from_values`
and `motion_from_parameters`).

Tolerances:

* twins: bit for bit (np.array_equal, NaN = NaN), as the native flavour is today on every
  shipped set (tests/fmu/test_native.py allows 1e-12 of the peak; these new code paths are
  held to what they measure: 0).
* ``COSIM_CLOSED_LOOP = 6.5e-4`` m: FMU engine against the reference engine, max of |dx|,
  |dz|, L_p |dtheta| over a closed-loop run at h = 0.01 s: the co-simulation tolerance of
  tests/system/test_systems.py (JACOBI_CLOSED_LOOP, 4 s of the Default run).  Measured
  here over 3 s of the Default run with a 1 s ramp: cubic 1.9e-4 m (quintic 1.4e-4 m).
* ``COSIM_ZOH = 2e-2`` m and ``ZOH_ORDER = 1.5``: a fault makes the payload swing (0.67 m
  in L_p theta within 1.5 s when luff1 sticks), and the engines' difference is the ZOH
  coupling's first-order error of that motion: the bound of the seven-instance check in
  tests/fmu/test_fmus.py (closed loop, ZOH, h = 0.01 s), and halving h must halve it
  (0.75 x the order 2, as there).  Measured: 4.1e-3 m at h = 0.01 s, 2.0e-3 m at 0.005 s
  (ratio 2.008).
* ``HOLD_ATOL = 1e-12``: a stuck luff drive in a closed-loop run (measured: exactly 0).
* ``REF_RATE_RTOL = 3e-9``: the reference engine's rate limit is a continuous-time band on
  the command (`Drive.govern`) that the adaptive integrator resolves to its tolerance;
  measured 1.5e-9 over the limit on the closed loop's Radau (rtol 1e-11).  The FMUs clip
  the rate exactly (1e-15).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import dualcrane  # noqa: F401 -- the host copy first, before any Python-flavour FMU is loaded

import native_helpers as H

COSIM_CLOSED_LOOP = 6.5e-4
COSIM_ZOH = 2e-2
ZOH_ORDER = 1.5
HOLD_ATOL = 1e-12
REF_RATE_RTOL = 3e-9

#: actuator parameter sets around the shipped operating points (luff 45 deg, hoist 19 m)
#: with every limit and fault, alone and together
LUFF_CASES = {
    "rate": {"rate_limit": 0.02},
    "acceleration": {"acceleration_limit": 0.05},
    "position": {"position_limits": True, "position_min": 0.78, "position_max": 0.79},
    "all": {"rate_limit": 0.03, "acceleration_limit": 0.2, "position_limits": True, "position_min": 0.7,
            "position_max": 0.8},
    "stuck": {"fault_mode": "stuck", "fault_time": 1.0},
    "slow + position": {"fault_mode": " SLOW", "fault_time": 1.0, "fault_factor": 0.6, "position_limits": True,
                        "position_min": 0.784, "position_max": 0.787},
    "bandwidth + acceleration": {"fault_mode": "bandwidth", "fault_time": 0.5, "fault_factor": 0.02,
                                 "acceleration_limit": 0.5},
}
HOIST_CASES = {
    "rate": {"rate_limit": 0.05},
    "position + acceleration": {"position_limits": True, "position_min": 18.95, "position_max": 19.05,
                                "acceleration_limit": 0.3},
    "stuck at 0.2 s": {"fault_mode": "stuck", "fault_time": 0.2},
}
SHIP_CASES = {
    "cubic": {"ramp_shape": "cubic", "ramp_time": 1.5},
    "cubic, Froude 1/4": {"ramp_shape": "Cubic ", "ramp_time": 1.5, "froude_scale": 0.25},
}
#: refused at initialization, in the same words by both flavours
BAD = {
    "LuffActuator": [{"fault_mode": "jammed"}, {"rate_limit": -1.0}, {"acceleration_limit": math.nan},
                     {"position_limits": True, "position_min": 0.9, "position_max": 1.0},
                     {"position_limits": True, "position_min": 1.0, "position_max": 0.5}, {"fault_factor": 0.0},
                     {"position_limit_time": -1.0}],
    "ShipMotion": [{"ramp_shape": "linear"}, {"ramp_shape": "cubic", "motion_source": "seaway"}],
}


@pytest.fixture(scope="module")
def built(fmu_dir, tmp_path_factory):
    """{model: (Python FMU, native FMU)} for the actuators and the ship."""
    py = {p.stem: p for p in fmu_dir.glob("*.fmu")}
    mids = ["LuffActuator", "HoistActuator", "ShipMotion"]
    nat = H.build_native(py, tmp_path_factory.mktemp("native_drive_limits"), ["linux64"], mids)
    for m in mids:
        assert not isinstance(nat.get(m), str) and nat.get(m) is not None, f"native {m}: {nat.get(m)}"
    return {m: (py[m], nat[m]) for m in mids}


#: the operating point of the cases (Run37's: jibs at 45 deg, hoists 19 m); the shipped sets give the
#: initial positions by pose (computed by the configurator), not as position0
POSITION0 = {"LuffActuator": math.pi / 4, "HoistActuator": 19.0}


def _case(mid, params, steps=300):
    case = H.make_case(mid, "Run37", steps, 20261215)
    if mid in POSITION0:
        case.params.setdefault("position0", POSITION0[mid])
    case.params.update(params)
    return case


def _bitwise(a: H.Run, b: H.Run):
    assert a.error == b.error, (a.error, b.error, a.log[-2:], b.log[-2:])
    assert [m for s, m in a.log if s >= 1] == [m for s, m in b.log if s >= 1]
    assert a.labels == b.labels and np.array_equal(a.rows, b.rows, equal_nan=True)


CASES = {"LuffActuator": LUFF_CASES, "HoistActuator": HOIST_CASES, "ShipMotion": SHIP_CASES}


@pytest.mark.parametrize("mid,label", [(m, k) for m, cases in CASES.items() for k in cases])
def test_native_twin_is_bit_identical_with_limits_faults_and_the_cubic_ramp(built, mid, label):
    params = CASES[mid][label]
    case = _case(mid, params)
    py, nat = built[mid]
    a, b = H.drive(nat, case), H.drive(py, case)
    assert b.error is None, b.log[-3:]
    _bitwise(a, b)
    if mid != "ShipMotion":
        i = b.outputs.index("time_in_limits")
        acts = any(k in params for k in ("rate_limit", "acceleration_limit", "position_limits"))
        assert (b.rows[-1, i] > 0.0) == acts, "the limit never acted" if acts else "a limit acted without one"


@pytest.mark.parametrize("mid,params", [(m, p) for m, ps in BAD.items() for p in ps])
def test_bad_new_parameters_are_refused_alike(built, mid, params):
    case = _case(mid, params, 5)
    py, nat = built[mid]
    a, b = H.drive(nat, case), H.drive(py, case)
    assert b.error is not None and b.error[0] == "fmi2ExitInitializationMode" and b.error[1] == 3
    _bitwise(a, b)


def test_the_fmus_outputs_are_the_core_drive(built):
    """The Python FMU against dualcrane.core.actuators.Actuator with the same Drive, step by
    step (the native one is its twin): position, rate, acceleration, limit_active,
    time_in_limits, fault_active bit for bit."""
    from dualcrane.core.actuators import Actuator
    from dualcrane.fmu.interface import drive_from_parameters
    params = {**LUFF_CASES["all"], "fault_mode": "slow", "fault_time": 1.2, "fault_factor": 0.5}
    case = _case("LuffActuator", params)
    run = H.drive(built["LuffActuator"][0], case)
    act = Actuator(float(case.params["position0"]), drive=drive_from_parameters(case.params))
    names = ["position", "rate", "acceleration", "limit_active", "time_in_limits", "fault_active"]
    cols = [run.outputs.index(n) for n in names]
    posts = [i for i, lab in enumerate(run.labels) if lab.startswith("post")]
    for k, i in enumerate(posts):
        t, h = float(case.times[k]), float(case.times[k + 1] - case.times[k])
        act.step(case.inputs["rate_command"][k], h, t=t, u_dot=case.inputs["rate_command_dot"][k])
        want = [*act.x, act.limit_active, act.time_in_limits, act.fault_active]
        assert list(run.rows[i, cols]) == want, (k, list(run.rows[i, cols]), want)
    assert act.time_in_limits > 0.0 and act.fault_active == 1.0
    assert np.max(np.abs(run.rows[:, run.outputs.index("rate")])) <= 0.03 * (1 + 1e-15)


#: the engines' comparisons run the Default scenario (Run37's rig, pose and motion; derived IK row 3,
#: inertial frame): the run behind COSIM_CLOSED_LOOP
SCENARIO = "Default"


def _both_engines(overrides, stop, h=0.01):
    """SCENARIO with ``overrides`` on both engines, as `dualcrane run --engine fmpy|reference`
    does (experiments.runner.run_one); columns 'instance.variable' in both."""
    from dualcrane.experiments.request import RunRequest
    from dualcrane.experiments.runner import run_one
    out = []
    for engine in ("fmpy", "reference"):
        res, _ = run_one(RunRequest(engine, scenario=SCENARIO, overrides=overrides, engine=engine, stop_time=stop,
                                    step=h))
        out.append(res)
    return out


def _payload_error(fmu, ref):
    col = lambda r, k: np.asarray(r.columns[k], dtype=float)  # noqa: E731
    n = min(len(col(ref, "time")), len(col(fmu, "time")))
    err = max(float(np.max(np.abs(col(fmu, f"plant.payload_{q}")[:n] - col(ref, f"plant.payload_{q}")[:n])))
              for q in ("x", "z"))
    dth = col(fmu, "plant.payload_theta")[:n] - col(ref, "plant.payload_theta")[:n]
    return max(err, float(np.max(np.abs(dth))) * ref.scenario.geom.payload_length)  # L_p of the run's rig


def test_fmu_engine_agrees_with_the_reference_on_a_cubic_ramp(fmu_dir):
    fmu, ref = _both_engines(["ship.ramp_time=1.0", "ship.ramp_shape=cubic"], 3.0)
    assert fmu.error is None and ref.ok and ref.info["breakpoints"] == [1.0]  # the reference stopped at the ramp's end
    assert ref.scenario.ship.full_scale.ramp_shape == "cubic"
    err = _payload_error(fmu, ref)
    assert err < COSIM_CLOSED_LOOP, err


def test_fmu_engine_agrees_with_the_reference_on_a_fault(fmu_dir):
    """luff1 sticks at 1.5 s, hoist2 is rate limited: both engines hold luff1 (to
    HOLD_ATOL), keep hoist2 within its limit, and the FMU engine converges to the
    reference on the payload (first order, the ZOH coupling)."""
    ov = ["luff1.fault_mode=stuck", "luff1.fault_time=1.5", "hoist2.rate_limit=0.05"]
    errors = []
    for h in (0.01, 0.005):
        fmu, ref = _both_engines(ov, 3.0, h)
        assert fmu.error is None and ref.ok and ref.info["breakpoints"] == [1.5]
        for r, rtol in ((fmu, 1e-15), (ref, REF_RATE_RTOL)):
            t, beta1 = np.asarray(r.columns["time"]), np.asarray(r.columns["luff1.position"])
            assert np.max(np.abs(beta1[t >= 1.5] - beta1[t >= 1.5][0])) <= HOLD_ATOL, r.info.get("engine")
            assert np.max(np.abs(r.columns["hoist2.rate"])) <= 0.05 * (1 + rtol)
        assert float(np.asarray(fmu.columns["hoist2.time_in_limits"])[-1]) > 0.1  # the limit acted
        errors.append(_payload_error(fmu, ref))
    assert errors[0] < COSIM_ZOH and errors[0] / errors[1] > ZOH_ORDER, errors


@pytest.mark.parametrize("flavour", ["python", "native"])
def test_fmu_state_carries_the_limiter_and_the_fault(built, flavour):
    """Saved before the fault (step 60 of 120; the fault at t = 0.8 s, step ~70) and before
    the limits act most: the replay after fmi2SetFMUstate, and in a second instance after
    (de)serialization, is bit for bit the first run (ramp limiter state, time_in_limits,
    fault_active included)."""
    params = {**LUFF_CASES["all"], "fault_mode": "bandwidth", "fault_time": 0.8, "fault_factor": 0.1}
    path = built["LuffActuator"][0 if flavour == "python" else 1]
    case = _case("LuffActuator", params, 120)
    d = H.Driver(path, case, "one").start()
    for _ in range(60):
        d.step()
    fmu, ovr = d.s.fmu, d.ovr
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    n0 = len(d.rows)
    while not d.done:
        d.step()
    tail = d.rows[n0:]
    assert d.error is None and tail[-1][d.outputs.index("fault_active")] == 1.0
    assert tail[-1][d.outputs.index("time_in_limits")] > d.rows[n0 - 1][d.outputs.index("time_in_limits")]
    fmu.setFMUstate(state)
    d.k, d.rows = 60, d.rows[:n0]
    while not d.done:
        d.step()
    assert d.rows[n0:] == tail, "replay after fmi2SetFMUstate differs"
    e = H.Driver(path, case, "two")
    st2 = e.s.fmu.deSerializeFMUstate(blob)
    e.s.fmu.setFMUstate(st2)
    e.s.fmu.freeFMUstate(st2)
    e.k = 60
    while not e.done:
        e.step()
    assert e.rows == tail, "replay in a second instance after deserialization differs"
    fmu.freeFMUstate(state)
    e.finish()
    d.finish()
