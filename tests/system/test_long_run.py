"""Long closed-loop runs (issue 15): Run37's combined surge, heave and pitch with the IK
compensation on (the Default scenario), through our master on the six FMUs
(ik_compensation).  Each run shows

* no constraint drift: the plant's ``constraint_residual`` (the largest cable-length
  residual |P4/6| - Lh1, |P5/7| - Lh2 of its state against the inputs it integrated to,
  after every step) stays below 1e-9 m, and the residuals at the communication points
  (``residual1/2``, against the inputs as the master sets them: they also hold the
  co-simulation coupling error, the jump of the inputs from their extrapolation to the
  new samples) do not grow;
* bit-identical results when repeated (a second master, fresh FMU instances);
* identical continuation from a saved and restored FMU state: every instance's
  fmi2GetFMUstate at t_s, the run on to the end, fmi2SetFMUstate back to t_s and the
  same part again.

The default suite runs 200 s on the Python flavour of the FMUs; the slow one 10,000 s on
the native flavour (the same numbers bit for bit, tests/fmu/test_native.py; about 80 s a
run instead of 20 min).  The repeated run takes the same protocol (a run to t_s, then on
from t_s: t_k = t_s + k h there), so "identical" means identical to the bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import Master
from dualcrane.experiments import runner

H = 0.01
RECORD = ["plant.payload_x", "plant.payload_z", "plant.payload_theta", "plant.payload_x_dot",
          "plant.payload_z_dot", "plant.payload_theta_dot", "plant.F1", "plant.F2",
          "plant.residual1", "plant.residual2", "plant.constraint_residual",
          "luff1.position", "luff2.position", "hoist1.position", "hoist2.position",
          "ik.beta1_dot_cmd", "ik.Lh1_dot_cmd"]

#: the plant's constraint drift against the inputs it integrated to (the projection's
#: 1e-13 m tolerance): measured 1.1e-14 m over 200 s and 1.8e-14 m over 10,000 s; the
#: issue's bound
DRIFT_TOL = 1e-9
#: residual1/2 at the communication points (the coupling error of h = 0.01 s, removed by
#: each step's projection): peaks per tenth of the 10,000 s run measured 4.0e-7 / 6.7e-7 m
#: in the first tenth (cable 1 / 2), 3.8e-7 .. 4.5e-7 / 2.9e-7 .. 3.6e-7 m later (they
#: change a little as the cranes wander, see SCENARIO); an accumulating drift would grow
#: with the 10^6 steps, so no tenth may exceed the first tenth's peak by more than this
GROWTH_FACTOR = 1.5


#: the shipped Default scenario: Run37's rig, pose (payload 5 m above the hinges) and ship
#: motion, the IK with its third row the true derivative of Eq. IV.1 (docs/errata.md#e13;
#: Run37 itself keeps the Appendix D listing's J55/J56) and the inertial frame.  The IK
#: compensates rates only, so over hours the payload and the cranes wander (measured over
#: 10,000 s: x8 +4.4 m, z8 -2.2 m, theta_p -0.15 rad, Lh1 19 -> 34 m).  With the listing's
#: row in the inertial frame the run ended at t = 6399 s (A W^-1 A^T singular, cond
#: 1.7e12); the shipped Run37 (listing row, ship frame) runs through but luffs jib 1 to
#: 2.3 rad and pays out 51 m of cable 1.
SCENARIO = "Default"


def _master(fmu_dirs=None):
    system_dir, sets = runner.scenario_parameter_sets(SCENARIO, "on")
    return Master(ssp.load_system(system_dir), parameter_sets=sets, skip_unknown_components=True,
                  fmu_dirs=fmu_dirs)


def _run(m: Master, t0: float, t1: float):
    res = m.run(t1, H, start_time=t0, record=RECORD)
    assert res.error is None, res.error
    return {k: np.asarray(v) for k, v in res.columns.items()}


def _check_drift(cols, stretches=10):
    assert np.max(np.abs(cols["plant.constraint_residual"])) < DRIFT_TOL
    for name in ("plant.residual1", "plant.residual2"):
        r = np.abs(cols[name])
        parts = np.array_split(r, stretches)
        peaks = [float(np.max(p)) for p in parts]
        assert 1e-9 < peaks[0] < 1e-5  # the coupling error is there, and small
        assert max(peaks) < GROWTH_FACTOR * peaks[0], (name, peaks)


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), f"{k} differs: max |a - b| = {np.max(np.abs(a[k] - b[k])):.3g}"


def long_run_checks(stop: float, t_save: float, fmu_dirs=None):
    """Run A: 0 -> t_save, every FMU state saved, t_save -> stop; run B: the same on a fresh
    master (repeatability); then A's FMUs set back to t_save and t_save -> stop again
    (continuation)."""
    with _master(fmu_dirs) as a:
        a1 = _run(a, 0.0, t_save)
        states = {name: inst.fmu.getFMUstate() for name, inst in a.instances.items()}
        a2 = _run(a, t_save, stop)
        for name, inst in a.instances.items():
            inst.fmu.setFMUstate(states[name])
        # the FMUs are back at t_save behind the master's back; the master propagates at
        # t_save again because its last propagation was at the stop time
        a3 = _run(a, t_save, stop)
        for name, inst in a.instances.items():
            inst.fmu.freeFMUstate(states[name])
    with _master(fmu_dirs) as b:
        b1 = _run(b, 0.0, t_save)
        b2 = _run(b, t_save, stop)
    assert a2["time"][0] == t_save and a2["time"][-1] == pytest.approx(stop, abs=1e-9)
    _check_drift({k: np.concatenate([a1[k], a2[k][1:]]) for k in a1})
    _same(a1, b1)
    _same(a2, b2)
    _same(a3, a2)
    return a1, a2


def test_200_s_closed_loop_no_drift_repeatable_and_restorable(fmu_dir):
    a1, a2 = long_run_checks(200.0, 150.0)
    assert len(a1["time"]) == 15001 and len(a2["time"]) == 5001


@pytest.fixture(scope="module")
def native_fmu_dir(fmu_dir, tmp_path_factory):
    from dualcrane.fmu import native
    out = tmp_path_factory.mktemp("native_fmus")
    built, failed = native.build_all(fmu_dir, out, targets=("linux64",))
    assert not failed, failed
    return out


@pytest.mark.slow
def test_10000_s_closed_loop_no_drift_repeatable_and_restorable(native_fmu_dir):
    a1, a2 = long_run_checks(10000.0, 9000.0, fmu_dirs=[native_fmu_dir])
    assert len(a1["time"]) == 900001 and len(a2["time"]) == 100001
