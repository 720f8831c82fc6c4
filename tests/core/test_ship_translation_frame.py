"""The plant's protocol option ship_translation_frame = "inertial" | "ship" (issue #16).

"ship" is the dissertation's convention (docs/errata.md#e24): the payload responds to the ship
acceleration R(theta_s) a1 instead of a1, while the jib tips move with the inertial a1, and
the metric takes the dissertation's position R(theta_s) (P1 + P8/1).  Checked here:

* identical to "inertial" bit for bit when the ship does not pitch (and when it only
  pitches), for the plant step, the monolithic engine and the metrics;
* with pitch and translation, one step from rest: the payload velocity differs by the
  constrained response to (I - R(theta_s)) v, v = a1 h the ship velocity gained, i.e. the
  payload responds to the ship velocity R v = v + theta_s x v + O(theta_s^2) that the IK
  does not compensate -- predicted in closed form from the cable geometry;
* the exact equivalence behind it: relative to the rig, the payload under "ship" moves as
  under "inertial" with the ship acceleration rotated by theta_s;
* the metric's position against R(theta_s) (P1 + P8/1) formed independently.

Tolerances are named with the error measured on x86-64 (numpy/scipy of pyproject).
"""

import math

import numpy as np
import pytest

from dualcrane.core import plant
from dualcrane.core.configurator import configure
from dualcrane.core.errors import ParameterError
from dualcrane.core.geometry import CraneGeometry, jib_tips_inertial, payload_ends
from dualcrane.core.metrics import all_metrics, dissertation_position
from dualcrane.core.plant import PlantParams, PlantSimulator
from dualcrane.core.statics import equilibrium_pose
from dualcrane.core.motion.sinusoids import ShipState
from dualcrane.engine.reference import simulate
from dualcrane.experiments import paper

GEOM = CraneGeometry()
THETA_S = math.radians(5.0)       # constant pitch of the one-step case, rad
A1 = (0.4, 0.3)                   # ship acceleration (x_s'', z_s''), m/s^2
H = 0.01                          # the step, s
#: one step from rest: payload-velocity difference against the closed-form constrained
#: response P (I - R) v, relative: measured 8.0e-6 (velocity), 4.0e-6 (displacement) -- the
#: response changes inside the step (O(omega^2 h^2), omega ~ 0.7 rad/s)
ONE_STEP_REL = 2e-5
#: relative motion under "ship" against "inertial" with the acceleration rotated: measured
#: 4.4e-16 m (positions, round-off of ~5 m coordinates), 4.6e-15 m/s (velocities: the
#: plant's RK4 step sums four stages of ~1e-3 m/s each), 0 rad
EQUIVALENCE_POS, EQUIVALENCE_VEL = 4e-15, 2e-14
#: the metric's position against R(theta_s) (P1 + P8/1) from an independent rotation:
#: measured 1.8e-15 m
POSITION_TOL = 2e-14
#: length of the no-pitch / pitch-only engine runs, s (ramp-in and beyond)
SHORT_RUN = 8.0


def _crane(c):
    return (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.0, 0.0, c.Lh2, 0.0, 0.0)


def _R(th):
    """Ship-to-inertial rotation of the core, (x, z) -> (c x + s z, -s x + c z)."""
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, s], [-s, c]])


def test_the_option_is_checked_and_defaults_to_inertial():
    assert PlantParams().ship_translation_frame == "inertial" == plant.SHIP_TRANSLATION_FRAMES[0]
    with pytest.raises(ParameterError, match="ship_translation_frame='Ship' is not 'inertial' or 'ship'"):
        PlantParams(ship_translation_frame="Ship")


def test_the_extra_acceleration_is_exactly_zero_without_pitch_or_without_translation():
    assert plant.ship_frame_acceleration(ShipState(0.3, 0.2, 0.7, -0.1, 0.4, -0.9)) == (0.0, 0.0)
    assert plant.ship_frame_acceleration(ShipState(theta=0.08, theta_dot=0.1, theta_ddot=-0.2)) == (0.0, 0.0)
    th = 0.08
    got = plant.ship_frame_acceleration(ShipState(x_ddot=A1[0], z_ddot=A1[1], theta=th))
    want = np.array(A1) - _R(th) @ np.array(A1)
    assert np.array_equal(np.array(got), want) or np.allclose(got, want, rtol=1e-15, atol=0)


@pytest.mark.parametrize("ship", [ShipState(0.3, 0.2, 0.7, -0.1, 0.4, -0.9),          # surge + heave
                                  ShipState(theta=0.05, theta_dot=0.02, theta_ddot=-0.01)])  # pitch only
def test_plant_step_identical_bit_for_bit_without_combined_motion(ship):
    c = configure(GEOM, 5.0, 0.0, math.radians(10.0))
    y0 = plant.project(GEOM, (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0), ship, _crane(c))
    out = {}
    for frame in plant.SHIP_TRANSLATION_FRAMES:
        params = PlantParams(GEOM, ship_translation_frame=frame)
        sim = PlantSimulator(params, y0)
        ys = [sim.step(k * H, H, ship, _crane(c)) for k in range(20)]
        out[frame] = (np.array(ys), plant.outputs(params, ys[-1], ship, _crane(c)))
    assert out["ship"][0].tobytes() == out["inertial"][0].tobytes()
    assert out["ship"][1] == out["inertial"][1]


@pytest.mark.parametrize("run", ["Run26J", "Run24J"])  # surge + heave, no pitch; pitch only
def test_engine_runs_identical_bit_for_bit_without_combined_motion(run):
    """The monolithic engine and the metric: every column and every metric the same bits."""
    res = {f: simulate(paper.run_scenario(run, ship_translation_frame=f).with_(duration=SHORT_RUN))
           for f in plant.SHIP_TRANSLATION_FRAMES}
    a, b = res["ship"], res["inertial"]
    assert a.ok and b.ok and a.info["ship_translation_frame"] == "ship"
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        assert a[k].tobytes() == b[k].tobytes(), k
    ma, mb = a.metrics(), b.metrics()
    assert ma == mb and ma["J_l_theta"] > 0.0


def _one_step(frame, ship, y0, crane):
    sim = PlantSimulator(PlantParams(GEOM, ship_translation_frame=frame), y0)
    return np.array(sim.step(0.0, H, ship, crane))


def _rest_state():
    """Rest in the static equilibrium under the pitched ship (pitch constant, ship at rest)."""
    c = configure(GEOM, 5.0, 0.0, math.radians(10.0))
    crane = _crane(c)
    pose = equilibrium_pose(GEOM, (0.0, 0.0, THETA_S), c.beta1, c.beta2, c.Lh1, c.Lh2,
                            guess=(c.x8, c.z8, c.theta_p))
    y0 = plant.project(GEOM, tuple(pose) + (0.0, 0.0, 0.0), ShipState(theta=THETA_S), crane)
    return c, crane, y0


def test_one_step_the_payload_responds_to_the_ship_velocity_turned_by_theta_s_x_v():
    """From rest, pitch constant, ship acceleration a1 over one step: the ship gains the
    velocity v = a1 h.  Under "ship" the payload responds to R(theta_s) v instead of v: its
    velocity after the step differs from the "inertial" one by P (I - R) v, P the
    mass-weighted projection onto the motions the two cables allow (closed form from the
    cable vectors at rest); (R - I) v = theta_s x v + O(theta_s^2 |v|)."""
    c, crane, y0 = _rest_state()
    ship = ShipState(x_ddot=A1[0], z_ddot=A1[1], theta=THETA_S)
    d = _one_step("ship", ship, y0, crane) - _one_step("inertial", ship, y0, crane)

    # closed form: K = cable-constraint rows k_i = (r_x, r_z, r . de_i/dtheta_p) at rest
    x8, z8, tp = y0[:3]
    tips = jib_tips_inertial(GEOM, 0.0, 0.0, THETA_S, c.beta1, c.beta2)
    ends = payload_ends(GEOM, x8, z8, tp)
    dends = ((-GEOM.dp1 * math.sin(tp), -GEOM.dp1 * math.cos(tp)), (GEOM.dp2 * math.sin(tp), GEOM.dp2 * math.cos(tp)))
    K = []
    for tip, end, de in zip(tips, ends, dends):
        r = np.subtract(tip, end)
        K.append([r[0], r[1], r @ np.array(de)])
    K = np.array(K)
    Minv = np.diag([1.0 / GEOM.mp, 1.0 / GEOM.mp, 1.0 / GEOM.Jp])
    P = np.eye(3) - Minv @ K.T @ np.linalg.solve(K @ Minv @ K.T, K)
    v = np.array(A1) * H                                  # the ship velocity gained in the step
    turned = _R(THETA_S) @ v - v                          # (R - I) v
    theta_x_v = THETA_S * np.array([v[1], -v[0]])         # theta_s e_y x v in (x, z), z down
    assert np.linalg.norm(turned - theta_x_v) <= (THETA_S ** 2 / 2 + THETA_S ** 3 / 6) * math.sqrt(2) * np.linalg.norm(v)
    predicted = P @ np.array([-turned[0], -turned[1], 0.0])
    assert np.linalg.norm(predicted) > 0.3 * np.linalg.norm(turned)  # not vacuous: measured 0.56
    err = np.linalg.norm(d[3:6] - predicted) / np.linalg.norm(predicted)
    assert err < ONE_STEP_REL, err
    # and the displacement in the step is the same response, h/2 of it
    assert np.linalg.norm(d[0:3] - predicted * H / 2) / np.linalg.norm(predicted * H / 2) < ONE_STEP_REL


def test_relative_to_the_rig_ship_equals_inertial_with_the_acceleration_turned():
    """The exact statement behind the "theta_s x v": under "ship" with a1 the payload moves
    relative to the ship origin as under "inertial" with the ship acceleration R(theta_s) a1."""
    _, crane, y0 = _rest_state()
    a1 = np.array(A1)
    ra1 = _R(THETA_S) @ a1
    ys = _one_step("ship", ShipState(x_ddot=a1[0], z_ddot=a1[1], theta=THETA_S), y0, crane)
    yt = _one_step("inertial", ShipState(x_ddot=ra1[0], z_ddot=ra1[1], theta=THETA_S), y0, crane)
    # ship origin after the step: a1 h^2/2 (velocity a1 h) and R a1 h^2/2 (R a1 h)
    dpos = (ys[:2] - a1 * H * H / 2) - (yt[:2] - ra1 * H * H / 2)
    dvel = (ys[3:5] - a1 * H) - (yt[3:5] - ra1 * H)
    assert np.max(np.abs(dpos)) < EQUIVALENCE_POS and np.max(np.abs(dvel)) < EQUIVALENCE_VEL, (dpos, dvel)
    assert abs(ys[2] - yt[2]) < EQUIVALENCE_POS / GEOM.payload_length and abs(ys[5] - yt[5]) < EQUIVALENCE_VEL
    # and it is not the inertial run itself: the difference is the turned acceleration's
    yi = _one_step("inertial", ShipState(x_ddot=a1[0], z_ddot=a1[1], theta=THETA_S), y0, crane)
    assert np.max(np.abs(ys[3:5] - yi[3:5])) > 1e3 * EQUIVALENCE_VEL


def test_the_metric_takes_the_dissertations_position():
    rng = np.random.default_rng(16)
    n = 50
    x8, z8 = rng.normal(0.0, 1.0, n), rng.normal(-5.0, 1.0, n)
    xs, zs, th = rng.normal(0.0, 1.0, n), rng.normal(0.0, 1.0, n), rng.normal(0.0, 0.1, n)
    qx, qz = dissertation_position(x8, z8, xs, zs, th)
    for k in range(n):
        R = _R(th[k])
        r = R.T @ (np.array([x8[k], z8[k]]) - [xs[k], zs[k]])   # P8/1 in ship components
        q = R @ (np.array([xs[k], zs[k]]) + r)                   # R(theta_s) (P1 + P8/1)
        assert max(abs(qx[k] - q[0]), abs(qz[k] - q[1])) < POSITION_TOL
    # identical where the ship does not pitch or does not translate
    zero = np.zeros(n)
    assert [a.tobytes() for a in dissertation_position(x8, z8, xs, zs, zero)] == [x8.tobytes(), z8.tobytes()]
    assert [a.tobytes() for a in dissertation_position(x8, z8, zero, zero, th)] == [x8.tobytes(), z8.tobytes()]
    # all_metrics uses it under "ship" only
    t = np.arange(n) * 0.01
    series = {"time": t, "payload_x": x8, "payload_z": z8, "payload_theta": np.zeros(n), "x_s": xs, "z_s": zs,
              "theta_s": th}
    m_s = all_metrics(series, GEOM.Lb1, GEOM.Lb2, GEOM.payload_length, ship_translation_frame="ship")
    m_i = all_metrics(series, GEOM.Lb1, GEOM.Lb2, GEOM.payload_length)
    m_q = all_metrics(dict(series, payload_x=qx, payload_z=qz), GEOM.Lb1, GEOM.Lb2, GEOM.payload_length)
    assert m_s == m_q and m_s["J_l"] != m_i["J_l"]
    with pytest.raises(ValueError, match="ship_translation_frame='body'"):
        all_metrics(series, GEOM.Lb1, GEOM.Lb2, GEOM.payload_length, ship_translation_frame="body")
