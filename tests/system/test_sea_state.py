"""The shipped irregular-sea set (ik_compensation/Sea_JONSWAP_Hs2_Tp10) through the FMUs
against the monolithic reference on the same parameter files.

Tolerances (20 s, measured on x86-64; round-off-level ones at 10x the measured error,
co-simulation errors at 3x, where a regression of the coupling shows):

* ``SAME_CORE = 4e-14`` (relative to the peak): ship motion and wave elevation are the same
  core `Seaway` evaluated at the same instants by the FMU and by the reference engine;
  measured 3.6e-15 (elevation).
* ``COSIM_RATE = 5e-5`` (relative to the peak): crane rates of the co-simulation (h = 0.01 s,
  first-order hold of the commands) against the adaptive reference; measured 1.6e-5 (luff 1).
* ``COSIM_PAYLOAD = 5e-4`` (relative to the ship's surge amplitude): the compensated payload
  barely moves, so its co-simulation error is judged on the scale of the motion it removes;
  measured 1.5e-4 (payload x).
* ``COSIM_J`` (relative): J_L+theta 2.2e-3, measured 7.1e-4 (the sinusoidal runs of
  validation/cosim_accuracy.md agree within 0.07 % too); J_rate 4e-5, measured 1.3e-5.
* ``REDUCTION = 0.99``: the controller leaves 0.29 % of J_L+theta without control (60 s,
  reference engine, measured reduction 99.71 %); the bound allows 1 % (3.4x).
"""

import numpy as np
import pytest

from dualcrane.experiments import runner
from dualcrane.experiments.request import RunRequest

SAME_CORE = 4e-14
COSIM_RATE = 5e-5
COSIM_PAYLOAD = 5e-4
COSIM_J = {"J_l_theta": 2.2e-3, "J_rate": 4e-5}
REDUCTION = 0.99
SET = "Sea_JONSWAP_Hs2_Tp10"


def peak(a):
    return float(np.max(np.abs(a)))


def test_sea_state_run_through_the_fmus_equals_the_reference(fmu_dir):
    runs = {eng: runner.run_one(RunRequest(SET, scenario=SET, control="on", engine=eng, stop_time=20.0))
            for eng in ("fmpy", "reference")}
    (fm, mf), (ref, mr) = runs["fmpy"], runs["reference"]
    assert fm.error is None and ref.error is None
    a, b = fm.columns, ref.columns
    for k in ("ship.x", "ship.z", "ship.theta", "ship.elevation"):
        assert peak(a[k] - b[k]) <= SAME_CORE * peak(b[k]), k
    assert 0.1 < peak(b["ship.elevation"]) < 3.0 and peak(b["ship.z"]) > 0.1  # a real sea was compared
    for k in ("luff1.rate", "luff2.rate", "hoist1.rate", "hoist2.rate"):
        assert peak(a[k] - b[k]) <= COSIM_RATE * peak(b[k]), k
    for k in ("plant.payload_x", "plant.payload_z"):
        assert peak(a[k] - b[k]) <= COSIM_PAYLOAD * peak(b["ship.x"]), k
    for key, tol in COSIM_J.items():
        assert mf[key] == pytest.approx(mr[key], rel=tol), key


def test_the_controller_removes_the_sea_induced_payload_motion():
    """Reference engine, 60 s: with the cranes held the payload swings with the sea; the IK
    compensation removes more than 99 % of J_L+theta (Run37 in sinusoids: 99.4 %)."""
    j = {c: runner.run_one(RunRequest(SET, scenario=SET, control=c, engine="reference", stop_time=60.0))[1]["J_l_theta"]
         for c in ("on", "off")}
    assert j["off"] > 0.5  # metres of payload motion without control
    assert 1.0 - j["on"] / j["off"] > REDUCTION
