"""Stewart-platform inverse kinematics and the Appendix F limits (dualcrane.core.hexapod)."""

import math

import numpy as np
import pytest

from dualcrane.core.hexapod import (INCH, HexapodGeometry, HexapodLimitError, HexapodLimits, Trajectory, check_limits,
                               legs, pose_from_ship, rotation, trajectory, workspace_margin)
from dualcrane.core.scaling import ScaledMotion, scale_motion
from dualcrane.engine.scenario import sinusoids
from dualcrane.core.motion.sinusoids import ShipMotion

G = HexapodGeometry()
#: leg pairs mirrored by y -> -y (the xz plane, the plane of the cranes)
MIRROR = (1, 0, 5, 4, 3, 2)


def _sine_pose(t, amp, period, phase):
    """A smooth 6-DOF pose and its two derivatives, arrays (N, 6)."""
    w = 2 * np.pi / np.asarray(period)
    arg = np.outer(t, w) + phase
    return amp * np.sin(arg), amp * w * np.cos(arg), -amp * w * w * np.sin(arg)


AMP = np.array([0.02, 0.015, 0.04, 0.08, 0.1, 0.07])
PER = np.array([2.65, 3.1, 2.4, 2.9, 2.12, 3.3])
PH = np.array([0.1, 0.7, 1.3, 2.1, 0.4, 2.9])


def test_neutral_lengths_equal_the_geometric_value():
    a, b = np.radians(G.base_angles_deg), np.radians(G.platform_angles_deg)
    horiz = np.hypot(G.base_radius * np.cos(a) - G.platform_radius * np.cos(b),
                     G.base_radius * np.sin(a) - G.platform_radius * np.sin(b))
    expected = np.sqrt(G.neutral_height ** 2 + horiz ** 2)
    L = legs(G, np.zeros(6))
    assert np.allclose(L.length, expected, rtol=1e-14)
    assert np.allclose(G.neutral_lengths / INCH, 24.006, atol=1e-3)
    assert np.all(L.stroke == 0.0) and np.all(L.rate == 0.0) and np.all(L.acceleration == 0.0)
    # an offset motion reference point does not change the neutral legs
    assert np.allclose(legs(HexapodGeometry(reference_offset=0.2), np.zeros(6)).length, expected, rtol=1e-14)


def test_leg_rates_and_accelerations_equal_finite_differences():
    geo = HexapodGeometry(reference_offset=0.15)
    h = 1e-5
    t = np.array([0.37, 1.9, 4.44])
    q, qd, qdd = _sine_pose(t, AMP, PER, PH)
    L = legs(geo, q, qd, qdd)
    qp, qdp, _ = _sine_pose(t + h, AMP, PER, PH)
    qm, qdm, _ = _sine_pose(t - h, AMP, PER, PH)
    Lp, Lm = legs(geo, qp, qdp), legs(geo, qm, qdm)
    assert np.allclose(L.rate, (Lp.length - Lm.length) / (2 * h), rtol=1e-7, atol=1e-10)
    assert np.allclose(L.acceleration, (Lp.rate - Lm.rate) / (2 * h), rtol=1e-6, atol=1e-8)
    assert np.abs(L.rate).min() > 1e-4  # every leg moves: the check is not vacuous


def test_rotation_is_orthonormal_with_consistent_derivatives():
    ang, rate, acc = np.array([0.1, -0.15, 0.12]), np.array([0.3, 0.5, -0.2]), np.array([-1.0, 0.4, 0.7])
    R, Rd, Rdd = rotation(*ang, rate, acc)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-15) and np.linalg.det(R) == pytest.approx(1.0)
    h = 1e-5
    Rp, Rdp, _ = rotation(*(ang + h * rate + 0.5 * h * h * acc), rate + h * acc)
    Rm, Rdm, _ = rotation(*(ang - h * rate + 0.5 * h * h * acc), rate - h * acc)
    assert np.allclose(Rd, (Rp - Rm) / (2 * h), atol=1e-9)
    assert np.allclose(Rdd, (Rdp - Rdm) / (2 * h), atol=1e-8)
    # pitch positive lifts the bow: +x rotates towards -z (z down), as dualcrane.core.geometry.rotate
    Ry = rotation(0.0, 0.1, 0.0)[0]
    assert (Ry @ [1.0, 0, 0])[2] == pytest.approx(-math.sin(0.1))


def test_pure_heave_moves_all_legs_equally():
    for dz in (-3 * INCH, -0.01, 0.02, 3 * INCH):
        L = legs(G, [0, 0, dz, 0, 0, 0], [0, 0, 0.1, 0, 0, 0])
        assert np.ptp(L.length) < 1e-14 and np.ptp(L.rate) < 1e-14
        horiz2 = G.neutral_lengths[0] ** 2 - G.neutral_height ** 2
        assert L.length[0] == pytest.approx(math.sqrt((G.neutral_height - dz) ** 2 + horiz2), rel=1e-14)
        assert np.sign(L.stroke[0]) == -np.sign(dz)  # z is down: heave down shortens the legs


def test_symmetries():
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, z, th = rng.uniform(-0.03, 0.03), rng.uniform(-0.05, 0.05), rng.uniform(-0.15, 0.15)
        planar = legs(G, [x, 0, z, 0, th, 0], [0.1, 0, -0.2, 0, 0.3, 0], [1.0, 0, 2.0, 0, -3.0, 0])
        for i, j in enumerate(MIRROR):  # planar motion: mirrored legs are equal
            assert planar.length[i] == pytest.approx(planar.length[j], rel=1e-13)
            assert planar.acceleration[i] == pytest.approx(planar.acceleration[j], rel=1e-10, abs=1e-12)
        y, roll, yaw = rng.uniform(-0.03, 0.03), rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15)
        a = legs(G, [x, y, z, roll, th, yaw]).length
        b = legs(G, [x, -y, z, -roll, th, -yaw]).length  # mirror image of the pose
        assert np.allclose(a, b[list(MIRROR)], rtol=1e-13)
    # yaw: three-fold symmetric
    L = legs(G, [0, 0, 0, 0, 0, 0.12]).length
    assert np.ptp(L[0::2]) < 1e-14 and np.ptp(L[1::2]) < 1e-14 and abs(L[0] - L[1]) > 1e-4
    # pitch bow up lengthens the forward legs (pair at 0 deg) and shortens the aft ones
    s = legs(G, [0, 0, 0, 0, math.radians(5), 0]).stroke
    assert s[0] > 0 and s[3] < 0


def test_default_geometry_reaches_the_specified_ranges():
    """The assumed geometry meets Appendix F: every single-DOF range within +-4 in of stroke,
    and joint planes at most 24 in apart (under the 39 in height limit)."""
    margin = workspace_margin()
    lim = HexapodLimits()
    assert set(margin) == {"surge", "sway", "heave", "roll", "pitch", "yaw"}
    assert all(v < lim.stroke for v in margin.values()), margin
    assert (lim.stroke, lim.speed, lim.acceleration) == pytest.approx((0.1016, 0.762, 17.78))
    assert (lim.surge, lim.heave, lim.pitch) == pytest.approx((0.0381, 0.0762, math.radians(10)))
    assert G.neutral_height + 4 * INCH < 39 * INCH


def test_scaled_ship_motion_of_chapter_vii_is_within_limits():
    # Run37's combined motion (surge 1 m / 8.75 s, heave 1 m / 10 s, pitch 5 deg / 7 s) at 1/32
    full = ShipMotion(sinusoids((1.0, 8.75), (1.0, 10.0), (5.0, 7.0)), 5.0)
    for model in (scale_motion(full, 1 / 32), ScaledMotion(full, 1 / 32)):
        t = np.arange(0.0, 20.0, 0.01)
        tr = trajectory(model, t)
        report = check_limits(tr, raise_error=False)
        assert report.ok, report.violations[:1]
        assert np.max(np.abs(tr.pose[:, 0])) == pytest.approx(1 / 32, rel=0.01)


def _heave_trajectory(amplitude, period, t):
    ship = ShipMotion(sinusoids(heave=(amplitude, period)), 0.0)
    return trajectory(ship, t)


def test_stroke_violation_names_leg_time_and_value():
    t = np.arange(0.0, 3.0, 0.001)
    tr = _heave_trajectory(6 * INCH, 2.0, t)  # the heave range is +-3 in, the stroke +-4 in
    with pytest.raises(HexapodLimitError) as err:
        check_limits(tr, check_pose=False)
    e = err.value
    k = int(np.argmax(np.abs(tr.legs.stroke[:, 0]) > 4 * INCH))
    assert (e.quantity, e.channel) == ("stroke", 1)  # all legs equal: the lowest leg number
    assert e.time == pytest.approx(t[k]) and abs(e.value) > 4 * INCH
    assert "leg 1 stroke" in str(e) and f"t={t[k]:.6f} s" in str(e) and "(4 in)" in str(e)
    # the pose range check trips first (heave beyond +-3 in before any stroke limit)
    with pytest.raises(HexapodLimitError, match=r"heave .* exceeds the specified range \+-3 in"):
        check_limits(tr)


def test_speed_acceleration_and_pitch_violations_are_flagged():
    t = np.arange(0.0, 2.0, 0.001)
    tr = _heave_trajectory(2.0 * INCH, 0.3, t)  # 42 in/s peak, 1750 in/s^2: both limits exceeded
    rep = check_limits(tr, raise_error=False)
    assert not rep.ok
    assert rep.legs["speed"].any() and rep.legs["acceleration"].any() and not rep.legs["stroke"].any()
    kinds = {(v.quantity, v.channel) for v in rep.violations}
    assert ("speed", 4) in kinds and ("acceleration", 6) in kinds
    first_speed = min(v.time for v in rep.violations if v.quantity == "speed")
    k = int(np.argmax(np.abs(tr.legs.rate[:, 0]) > 30 * INCH))
    assert first_speed == pytest.approx(t[k])
    # a pitch beyond +-10 deg, with a single-leg case: only some legs exceed the stroke
    q = np.zeros((3, 6))
    q[:, 4] = np.radians([0.0, 8.0, 30.0])
    tr2 = Trajectory(np.array([0.0, 1.0, 2.0]), q, np.zeros_like(q), np.zeros_like(q), legs(G, q))
    rep2 = check_limits(tr2, raise_error=False)
    assert rep2.pose["pitch"].tolist() == [False, False, True]
    bad_legs = set(np.nonzero(rep2.legs["stroke"][2])[0] + 1)
    assert bad_legs == {4, 5}  # the aft pair (platform joints at 170 and 190 deg)
    # at one instant stroke violations come before pose ones, the lowest leg first
    with pytest.raises(HexapodLimitError, match=r"leg 4 stroke -0.114196 m \(-4.496 in\) exceeds \+-0.1016 m \(4 in\) "
                                                r"at t=2.000000 s"):
        check_limits(tr2)
    q[2, 4] = math.radians(12.0)  # within the stroke, beyond the specified range
    tr3 = Trajectory(tr2.time, q, np.zeros_like(q), np.zeros_like(q), legs(G, q))
    with pytest.raises(HexapodLimitError, match=r"pitch 0.20944 rad \(12 deg\) exceeds the specified range "
                                                r"\+-10 deg at t=2.000000 s"):
        check_limits(tr3)
    assert check_limits(tr3, check_pose=False).ok


def test_pose_from_ship_and_bad_input():
    s = ShipMotion(sinusoids((1.0, 8.75), (1.0, 10.0), (5.0, 7.0)), 0.0).evaluate(3.0)
    q, qd, qdd = pose_from_ship(s)
    assert q.tolist() == [s.x, 0.0, s.z, 0.0, s.theta, 0.0] and qdd[4] == s.theta_ddot
    with pytest.raises(Exception, match="6 components"):
        legs(G, [0, 0, 0])
    with pytest.raises(Exception, match="base_angles_deg needs 6"):
        HexapodGeometry(base_angles_deg=(0, 1))
