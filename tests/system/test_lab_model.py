"""systems/lab_model: the Chapter VII scale model through the FMUs, against the monolithic
reference engine on the same parameter files (`dualcrane.experiments.runner.run_one`, both engines).

Tolerances (Lab_combined, 6 s, measured on x86-64):

* ``SAME_CORE = 1.1e-13`` (relative to the signal's peak): the ship motion and the hexapod
  legs are the same core functions of time in both engines (ShipMotion.fmu vs.
  `runner.ship_extras`), evaluated at the same communication points; round-off, measured
  1.1e-14 (10x).
* ``COSIM_PAYLOAD = 1.3e-3`` (relative to the payload motion's peak): the co-simulation at
  the lab set's own step (0.01 s x sqrt(1/32), the Froude image of the full-scale 0.01 s)
  against the adaptive reference; measured 4.3e-4 (theta), 4.2e-4 (x), 1.8e-5 (z) (3x).
  That is more than the few 1e-5 of the full-scale runs (validation/cosim_accuracy.md):
  the lab set keeps the unscaled 500 rad/s actuators, relatively faster.
* ``AMPLITUDE = 1e-12`` (relative): the base's peak surge and pitch against the Froude
  image of the full-scale 1 m and 5 deg; a sample falls on the crest, measured 0.
"""

import math

import numpy as np
import pytest

from dualcrane.experiments import labmodel

from dualcrane.experiments import runner
from dualcrane.experiments.request import RunRequest

SAME_CORE = 1.1e-13
COSIM_PAYLOAD = 1.3e-3
AMPLITUDE = 1e-12
LEGS = [f"ship.leg_{q}_{i}" for q in ("stroke", "rate", "acceleration") for i in range(1, 7)]
PAYLOAD = ("plant.payload_x", "plant.payload_z", "plant.payload_theta")


def both(case, control, stop, overrides=()):
    out = {}
    for engine in ("fmpy", "reference"):
        out[engine], _ = runner.run_one(RunRequest(case, scenario=case, control=control, engine=engine, stop_time=stop,
                                             overrides=list(overrides)))
    return out["fmpy"], out["reference"]


def peak_error(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def test_lab_combined_through_the_fmus_equals_the_reference_with_the_hexapod_legs(fmu_dir):
    fm, ref = both("Lab_combined", "on", 6.0)
    assert fm.error is None and ref.error is None
    assert len(fm.columns["time"]) == len(ref.columns["time"]) == int(round(6.0 / (0.01 * math.sqrt(1 / 32)))) + 1
    np.testing.assert_allclose(fm.columns["time"], ref.columns["time"], rtol=0, atol=1e-9)
    for k in LEGS + ["ship.x", "ship.z", "ship.theta"]:
        assert peak_error(fm.columns[k], ref.columns[k]) < SAME_CORE, k
    for k in PAYLOAD:
        assert peak_error(fm.columns[k], ref.columns[k]) < COSIM_PAYLOAD, k
    # the motion the base really makes: 31.25 mm surge and heave, 5 deg pitch, legs within the stroke
    assert np.max(np.abs(fm.columns["ship.x"])) == pytest.approx(1.0 / 32, rel=AMPLITUDE)
    assert np.max(np.abs(fm.columns["ship.theta"])) == pytest.approx(math.radians(5.0), rel=AMPLITUDE)
    assert 0.01 < np.max(np.abs(fm.columns["ship.leg_stroke_1"])) < 0.1016
    assert not np.any(fm.columns["ship.hexapod_limit_exceeded"])


def test_uncontrolled_lab_run_is_the_open_loop_system_on_the_same_set():
    system, params = runner.resolve("Lab_pitch", control="off")
    assert (system.name, params.parent.parent.name, params.name) == ("open_loop", "lab_model", "Lab_pitch")
    system, params = runner.resolve("Lab_pitch", control="on")
    assert system.name == "lab_model"


def test_a_motion_beyond_the_base_stops_both_engines_at_the_same_time_naming_the_limit(fmu_dir):
    """Twice the lab scale (1/16): 62.5 mm of surge exceeds the +-1.5 in (38.1 mm) range."""
    fm, ref = both("Lab_surge", "off", 3.0, overrides=["ship.froude_scale=0.0625"])
    for res in (fm, ref):
        assert res.error is not None and "motion base: surge" in str(res.error)
        assert "exceeds the specified range +-1.5 in" in str(res.error)
    n = len(fm.columns["time"])
    assert n == len(ref.columns["time"]) and n > 10  # the rows before the violation are kept
    # the first violating instant is the next communication point; its surge is beyond 1.5 in
    h = 0.01 * math.sqrt(1 / 32)
    t_bad = fm.columns["time"][-1] + h
    assert f"t={t_bad:.6f}" in str(fm.error)
    assert abs(labmodel.lab_scenario("Lab_surge").ship.evaluate(t_bad / math.sqrt(2)).x * 2) > 1.5 * 0.0254
