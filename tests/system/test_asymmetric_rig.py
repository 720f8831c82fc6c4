"""An asymmetric rig given once (issue #13): the shipped set
systems/ik_compensation/parameters/Asym_example/ -- its own rig.ssv (ds 30/40 m, Lb 30/36 m,
dp 10/14 m, mp 3000 kg; Jp the uniform bar's) and a pose (payload 4 m above the hinges,
theta_p 2 deg, rho_I1 5 deg, rho_I2 from static equilibrium) -- runs through both engines,
which read it with the one parameter reader and agree to the co-simulation tolerance.

Before the single rig, setting the geometry on the plant alone made the two engines solve
different problems (48x apart in J_L+theta on one asymmetric case, issue #13).

Tolerances, 10 s at h = 0.01 s, fmpy (ordered master) against the monolithic reference,
about 3x what was measured here: J_rate 2.2e-5, J_power 1.6e-3, J_L+theta 8.4e-4
(relative), payload position 3.5e-5 m.  The asymmetric rig is no harder than the paper's:
the symmetric Default (Run37's rig and motion) under the same conditions differs by 2.1e-5,
7.8e-3, 9.1e-4 and 3.5e-5 m (its J_power over 10 s is mostly the ramp-in; 20 s: 5.0e-3;
tests/system/test_master.py's COSIM_TOL allows 2.1e-3 over 100 s of Run24J).
"""

import math

import numpy as np
import pytest

from dualcrane.core.configurator import configure
from dualcrane.core.geometry import CraneGeometry
from dualcrane.experiments import paper
from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one

SET = paper.ASYM_NAME
STOP = 10.0
#: relative agreement of the two engines' metrics: measured J_rate 2.2e-5, J_power 1.6e-3,
#: J_L+theta 8.4e-4
ENGINES_TOL = {"J_rate": 7e-5, "J_power": 5e-3, "J_l_theta": 2.5e-3}
#: payload position, fmpy - reference, m: measured 3.5e-5 m (the ship surges 1 m)
COSIM_PAYLOAD = 1e-4


def peak(a):
    return float(np.max(np.abs(a)))


@pytest.fixture(scope="module")
def runs(fmu_dir):
    out = {}
    for engine in ("fmpy", "reference"):
        res, m = run_one(RunRequest(SET, scenario=SET, engine=engine, stop_time=STOP))
        assert res.error is None, (engine, res.error)
        out[engine] = (res, m)
    return out


def test_the_asymmetric_example_runs_on_both_engines_alike(runs):
    (fm, mf), (ref, mr) = runs["fmpy"], runs["reference"]
    a, b = fm.columns, ref.columns
    assert len(a["time"]) == len(b["time"]) == int(round(STOP / 0.01)) + 1
    # both started from the pose on the example's own rig (Eq. III.2-III.5)
    geom = CraneGeometry(**paper.ASYM_GEOMETRY)
    c = configure(geom, paper.ASYM_POSE["height"], math.radians(paper.ASYM_POSE["theta_p_deg"]),
                  math.radians(paper.ASYM_POSE["rho_I1_deg"]))
    for cols in (a, b):
        assert cols["luff1.position"][0] == pytest.approx(c.beta1, abs=1e-12)
        assert cols["hoist2.position"][0] == pytest.approx(c.Lh2, abs=1e-12)
        assert cols["plant.payload_z"][0] == pytest.approx(c.z8, abs=1e-9)
    assert abs(c.beta1 - c.beta2) > 0.03 and abs(c.Lh1 - c.Lh2) > 4.0  # really asymmetric
    for k in ("plant.payload_x", "plant.payload_z"):
        assert peak(a[k] - b[k]) <= COSIM_PAYLOAD, (k, peak(a[k] - b[k]))
    for key, tol in ENGINES_TOL.items():
        assert mf[key] == pytest.approx(mr[key], rel=tol), (key, mf[key], mr[key])
    # the derived row 3 compensates the asymmetric rig too: the payload stays within cm
    # while the ship surges 1 m, heaves 1 m and pitches 5 deg
    assert mr["J_l_theta"] < 0.05, mr["J_l_theta"]
    assert fm.info["ship_translation_frame"] == ref.info["ship_translation_frame"] == "inertial"
