"""Inverse kinematics of the 6-DOF motion base (Stewart platform) of Appendix F, section 3,
and the limit checks of its specification (Appendix F, sections C and 2).

Appendix F describes the method but gives no joint coordinates: frames {A} (base, inertial)
and {AH} (platform), six joint points in each at the centres of the legs' universal
joints, leg i the vector between corresponding points, "its magnitude ... the total
distance between the actuator joints", strokes measured from the mid-point the base is
extended to before a run ("+-4 inches of travel for each actuator").  The geometry below
is therefore a parameter; the **default values are assumptions** (a 6-6 semi-regular
hexapod sized to the specification: fits the 29 in cases, under 39 in tall, and reaches
every specified range within +-4 in of stroke, see tests/core/test_hexapod.py).

Frames (dualcrane's, not Figure 315's colours): base frame origin at the centre of the
base joint circle, x forward (surge, the bow, crane 1), y starboard (sway), **z down**
(heave); roll about x, pitch about y (positive **bow up**, as `dualcrane.core.geometry.rotate`),
yaw about z; R = Rz(yaw) Ry(pitch) Rx(roll).  The platform frame's origin is the motion
reference point, ``reference_offset`` m above the platform joint plane; at the neutral pose
it is ``neutral_height + reference_offset`` above the base joint plane.  With the pose
q = (surge, sway, heave, roll, pitch, yaw) (m, rad; displacements from neutral):

    l_i = p0 + (q1, q2, q3) + R b_i - a_i,         L_i = |l_i|,  stroke_i = L_i - L_i(neutral)
    L_i' = l_i . v_i / L_i,                        v_i = (q1', q2', q3') + R' b_i
    L_i'' = (|v_i|^2 + l_i . a_i - L_i'^2) / L_i,  a_i = (q1'', q2'', q3'') + R'' b_i

with p0 = (0, 0, -(neutral_height + reference_offset)), a_i = R_b (cos alpha_i, sin alpha_i, 0),
b_i = R_p (cos beta_i, sin beta_i, reference_offset).  Legs are numbered 1..6 in messages
(index 0..5 in arrays); leg i joins base joint i to platform joint i.

Limits (`HexapodLimits`, Appendix F): at least +-10 deg of pitch, roll and yaw, +-3 in of
heave, +-1.5 in of surge and sway (the specified ranges: motion beyond them is not
guaranteed and is flagged), +-4 in of actuator stroke about mid-stroke, 30 in/s and
700 in/s^2 actuator velocity and acceleration (TN-B23 actuators with AKM23D motors).
The base is a 1/32-scale model: feed it model-scale motion (`dualcrane.core.scaling`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dualcrane.core.errors import ParameterError, SimulationError, check_finite, check_positive, number_parameter

INCH = 0.0254
POSE_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class HexapodGeometry:
    """Joint geometry (m, deg).  Defaults are ASSUMED (Appendix F gives none): base joint
    circle radius 20 in, platform joint circle radius 12 in, joint pairs 20 deg apart
    centred at 0/120/240 deg (base) and 60/180/300 deg (platform), 20 in between the joint
    planes at mid-stroke (neutral leg length 24.0 in)."""

    base_radius: float = 20.0 * INCH
    platform_radius: float = 12.0 * INCH
    base_angles_deg: tuple = (-10.0, 10.0, 110.0, 130.0, 230.0, 250.0)
    platform_angles_deg: tuple = (-50.0, 50.0, 70.0, 170.0, 190.0, 290.0)
    neutral_height: float = 20.0 * INCH
    reference_offset: float = 0.0

    def __post_init__(self):
        check_positive("base_radius", self.base_radius)
        check_positive("platform_radius", self.platform_radius)
        check_positive("neutral_height", self.neutral_height)
        check_finite("reference_offset", self.reference_offset)
        for name in ("base_angles_deg", "platform_angles_deg"):
            v = tuple(float(check_finite(name, a)) for a in getattr(self, name))
            if len(v) != 6:
                raise ParameterError(f"parameter {name} needs 6 angles, got {len(v)}")
            object.__setattr__(self, name, v)

    @property
    def base_joints(self) -> np.ndarray:
        """a_i in the base frame, (6, 3) m."""
        a = np.radians(self.base_angles_deg)
        return np.column_stack([self.base_radius * np.cos(a), self.base_radius * np.sin(a), np.zeros(6)])

    @property
    def platform_joints(self) -> np.ndarray:
        """b_i in the platform frame, (6, 3) m."""
        b = np.radians(self.platform_angles_deg)
        return np.column_stack([self.platform_radius * np.cos(b), self.platform_radius * np.sin(b),
                                np.full(6, self.reference_offset)])

    @property
    def neutral_origin(self) -> np.ndarray:
        return np.array([0.0, 0.0, -(self.neutral_height + self.reference_offset)])

    @property
    def neutral_lengths(self) -> np.ndarray:
        """Leg lengths at the neutral pose (mid-stroke), (6,) m."""
        return np.linalg.norm(self.neutral_origin + self.platform_joints - self.base_joints, axis=1)


@dataclass(frozen=True)
class HexapodLimits:
    """Appendix F limits in SI units (m, rad, m/s, m/s^2); ``pose`` per POSE_DOFS."""

    surge: float = 1.5 * INCH
    sway: float = 1.5 * INCH
    heave: float = 3.0 * INCH
    roll: float = math.radians(10.0)
    pitch: float = math.radians(10.0)
    yaw: float = math.radians(10.0)
    stroke: float = 4.0 * INCH
    speed: float = 30.0 * INCH
    acceleration: float = 700.0 * INCH

    def __post_init__(self):
        for name in POSE_DOFS + ("stroke", "speed", "acceleration"):
            check_positive(name, getattr(self, name))


class HexapodLimitError(SimulationError):
    """A motion-base limit is exceeded; names the quantity, the leg (1..6) or pose DOF, the
    time and the value."""

    def __init__(self, quantity: str, channel, time: float, value: float, limit: float):
        units = {"stroke": ("m", "in"), "speed": ("m/s", "in/s"), "acceleration": ("m/s^2", "in/s^2")}
        if quantity in units:
            si, imp = units[quantity]
            what = f"leg {channel} {quantity} {value:.6g} {si} ({value / INCH:.4g} {imp})"
            lim = f"+-{limit:.6g} {si} ({limit / INCH:.4g} {imp})"
        elif channel in ("roll", "pitch", "yaw"):
            what = f"{channel} {value:.6g} rad ({math.degrees(value):.4g} deg)"
            lim = f"the specified range +-{math.degrees(limit):.4g} deg"
        else:
            what = f"{channel} {value:.6g} m ({value / INCH:.4g} in)"
            lim = f"the specified range +-{limit / INCH:.4g} in"
        super().__init__(f"motion base: {what} exceeds {lim} at t={time:.6f} s", time)
        self.quantity = quantity
        self.channel = channel
        self.value = value
        self.limit = limit


# --- rotations -------------------------------------------------------------------------------

def _axis_rot(axis: int, a):
    """R, dR/da, d2R/da2 for rotation about x (0), y (1) or z (2); a of any shape -> (..., 3, 3)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    if axis == 0:
        R = [[o, z, z], [z, c, -s], [z, s, c]]
        D = [[z, z, z], [z, -s, -c], [z, c, -s]]
        DD = [[z, z, z], [z, -c, s], [z, -s, -c]]
    elif axis == 1:
        R = [[c, z, s], [z, o, z], [-s, z, c]]
        D = [[-s, z, c], [z, z, z], [-c, z, -s]]
        DD = [[-c, z, -s], [z, z, z], [s, z, -c]]
    else:
        R = [[c, -s, z], [s, c, z], [z, z, o]]
        D = [[-s, -c, z], [c, -s, z], [z, z, z]]
        DD = [[-c, s, z], [-s, -c, z], [z, z, z]]
    f = lambda m: np.moveaxis(np.array(m), (0, 1), (-2, -1))  # noqa: E731
    return f(R), f(D), f(DD)


def rotation(roll, pitch, yaw, rates=(0.0, 0.0, 0.0), accelerations=(0.0, 0.0, 0.0)):
    """R = Rz(yaw) Ry(pitch) Rx(roll) and its first and second time derivatives (..., 3, 3)."""
    mats = []
    for axis, ang, rate, acc in zip((0, 1, 2), (roll, pitch, yaw), rates, accelerations):
        R, D, DD = _axis_rot(axis, ang)
        w = np.asarray(rate, dtype=float)[..., None, None]
        al = np.asarray(acc, dtype=float)[..., None, None]
        mats.append((R, D * w, DD * w * w + D * al))
    (X, Xd, Xdd), (Y, Yd, Ydd), (Z, Zd, Zdd) = mats
    m = np.matmul
    R = m(Z, m(Y, X))
    Rd = m(Zd, m(Y, X)) + m(Z, m(Yd, X)) + m(Z, m(Y, Xd))
    Rdd = (m(Zdd, m(Y, X)) + m(Z, m(Ydd, X)) + m(Z, m(Y, Xdd))
           + 2.0 * (m(Zd, m(Yd, X)) + m(Zd, m(Y, Xd)) + m(Z, m(Yd, Xd))))
    return R, Rd, Rdd


# --- inverse kinematics ----------------------------------------------------------------------

@dataclass
class LegState:
    """Leg lengths L (m), strokes L - L_neutral (m), rates L' (m/s), accelerations L''
    (m/s^2), each (..., 6); ``vectors`` l_i (..., 6, 3)."""

    length: np.ndarray
    stroke: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    vectors: np.ndarray = field(repr=False)


def _pose_array(name, v, shape=None):
    a = np.zeros(6) if v is None else np.asarray(v, dtype=float)
    if a.shape[-1:] != (6,):
        raise ParameterError(f"{name} must have 6 components {POSE_DOFS} in its last axis, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} has a non-finite value")
    if shape is not None:
        a = np.broadcast_to(a, shape)
    return a


def legs(geometry: HexapodGeometry, pose, rates=None, accelerations=None) -> LegState:
    """Leg kinematics for pose(s) (..., 6) = (surge, sway, heave, roll, pitch, yaw) in m and
    rad, with optional rates and accelerations of the same shape (zero if omitted)."""
    q = _pose_array("pose", pose)
    qd = _pose_array("rates", rates, q.shape)
    qdd = _pose_array("accelerations", accelerations, q.shape)
    R, Rd, Rdd = rotation(q[..., 3], q[..., 4], q[..., 5], (qd[..., 3], qd[..., 4], qd[..., 5]),
                          (qdd[..., 3], qdd[..., 4], qdd[..., 5]))
    b = geometry.platform_joints  # (6, 3)
    Rb = np.einsum("...jk,ik->...ij", R, b)
    l = geometry.neutral_origin + q[..., None, :3] + Rb - geometry.base_joints
    v = qd[..., None, :3] + np.einsum("...jk,ik->...ij", Rd, b)
    a = qdd[..., None, :3] + np.einsum("...jk,ik->...ij", Rdd, b)
    L = np.linalg.norm(l, axis=-1)
    Ld = np.sum(l * v, axis=-1) / L
    Ldd = (np.sum(v * v, axis=-1) + np.sum(l * a, axis=-1) - Ld * Ld) / L
    return LegState(L, L - geometry.neutral_lengths, Ld, Ldd, l)


def pose_from_ship(states):
    """Planar pose, rates and accelerations (..., 6) from a ShipState, a list of them, or a
    dict of arrays x, x_dot, ..., theta_ddot (sway, roll, yaw zero; same frames)."""
    if isinstance(states, dict):
        g = lambda k: np.asarray(states[k], dtype=float)  # noqa: E731
    else:
        seq = states if isinstance(states, (list, tuple)) else [states]
        g = lambda k: np.array([getattr(s, k) for s in seq], dtype=float)  # noqa: E731
    out = []
    for suffix in ("", "_dot", "_ddot"):
        x, z, th = g("x" + suffix), g("z" + suffix), g("theta" + suffix)
        zero = np.zeros_like(x)
        out.append(np.stack([x, zero, z, zero, th, zero], axis=-1))
    if not isinstance(states, (dict, list, tuple)):
        out = [o[0] for o in out]
    return tuple(out)


@dataclass
class Trajectory:
    """A motion-base trajectory: times (N,), pose/rates/accelerations (N, 6), legs."""

    time: np.ndarray
    pose: np.ndarray
    rates: np.ndarray
    accelerations: np.ndarray
    legs: LegState


def trajectory(motion, times, geometry: HexapodGeometry | None = None) -> Trajectory:
    """Leg kinematics along a ship motion (anything with ``evaluate(t) -> ShipState``), at
    the model scale of the motion base (scale full-scale motion first, `dualcrane.core.scaling`)."""
    geometry = geometry or HexapodGeometry()
    t = np.asarray(times, dtype=float)
    q, qd, qdd = pose_from_ship([motion.evaluate(float(tt)) for tt in t])
    return Trajectory(t, q, qd, qdd, legs(geometry, q, qd, qdd))


@dataclass
class LimitReport:
    """Flags of `check_limits`: ``legs[quantity]`` (N, 6) and ``pose[dof]`` (N,) booleans,
    True where the limit is exceeded; ``violations``: the first violation of every channel
    as HexapodLimitError objects, earliest first."""

    legs: dict
    pose: dict
    violations: list

    @property
    def ok(self) -> bool:
        return not self.violations


def check_limits(traj: Trajectory, limits: HexapodLimits | None = None, *, raise_error: bool = True,
                 check_pose: bool = True) -> LimitReport:
    """Check a trajectory against the Appendix F limits.  ``raise_error``: raise the
    earliest violation (ties: strokes, speeds, accelerations, then pose; lowest leg first)
    as HexapodLimitError; else return the flags."""
    limits = limits or HexapodLimits()
    t = np.atleast_1d(traj.time)
    leg_vals = {"stroke": traj.legs.stroke, "speed": traj.legs.rate, "acceleration": traj.legs.acceleration}
    leg_flags, pose_flags, found = {}, {}, []
    order = 0
    for qname, vals in leg_vals.items():
        vals = np.atleast_2d(vals)
        lim = getattr(limits, qname)
        flags = np.abs(vals) > lim
        leg_flags[qname] = flags
        for i in range(6):
            idx = np.nonzero(flags[:, i])[0]
            if idx.size:
                k = int(idx[0])
                found.append((t[k], order, HexapodLimitError(qname, i + 1, float(t[k]), float(vals[k, i]), lim)))
            order += 1
    if check_pose:
        P = np.atleast_2d(traj.pose)
        for j, dof in enumerate(POSE_DOFS):
            lim = getattr(limits, dof)
            flags = np.abs(P[:, j]) > lim
            pose_flags[dof] = flags
            idx = np.nonzero(flags)[0]
            if idx.size:
                k = int(idx[0])
                found.append((t[k], order, HexapodLimitError("range", dof, float(t[k]), float(P[k, j]), lim)))
            order += 1
    found.sort(key=lambda f: (f[0], f[1]))
    report = LimitReport(leg_flags, pose_flags, [f[2] for f in found])
    if raise_error and report.violations:
        raise report.violations[0]
    return report


class MotionBase:
    """The motion base followed one instant at a time (what the ShipMotion FMU does each
    communication point): ``at(state, t)`` gives the LegState (arrays of shape (6,)) and
    the limit violations at that instant, earliest-first order of `check_limits` (none
    looked for with ``check=False``)."""

    def __init__(self, geometry: HexapodGeometry | None = None, limits: HexapodLimits | None = None):
        self.geometry = geometry or HexapodGeometry()
        self.limits = limits or HexapodLimits()
        self._pose_limits = np.array([getattr(self.limits, d) for d in POSE_DOFS])

    def at(self, state, t: float, check: bool = True):
        q, qd, qdd = pose_from_ship([state])
        ls = legs(self.geometry, q, qd, qdd)
        out = LegState(ls.length[0], ls.stroke[0], ls.rate[0], ls.acceleration[0], ls.vectors[0])
        lim = self.limits
        if not check or (np.max(np.abs(out.stroke)) <= lim.stroke and np.max(np.abs(out.rate)) <= lim.speed
                and np.max(np.abs(out.acceleration)) <= lim.acceleration
                and np.all(np.abs(q[0]) <= self._pose_limits)):
            return out, []  # the usual case, without building the messages
        report = check_limits(Trajectory(np.array([float(t)]), q, qd, qdd, ls), lim, raise_error=False)
        return out, report.violations


LIMIT_MODES = ("error", "flag", "off")
_LIMIT_NAMES = POSE_DOFS + ("stroke", "speed", "acceleration")


def from_parameters(values: dict):
    """(MotionBase, mode) from the ShipMotion FMU's parameter names (SI, angles in rad):
    ``hexapod_base_radius``, ``hexapod_platform_radius``, ``hexapod_neutral_height``,
    ``hexapod_reference_offset``, ``hexapod_base_angle_1..6``, ``hexapod_platform_angle_1..6``,
    ``hexapod_limit_<surge|sway|heave|roll|pitch|yaw|stroke|speed|acceleration>`` and
    ``hexapod_limits`` (error | flag | off); absent names take the defaults."""
    g0, l0 = HexapodGeometry(), HexapodLimits()
    mode = str(values.get("hexapod_limits", "error")).strip().lower()
    if mode not in LIMIT_MODES:
        raise ParameterError(f"parameter 'hexapod_limits' = {values.get('hexapod_limits')!r} is invalid: must be "
                             f"one of {', '.join(LIMIT_MODES)}")

    def num(name, default, positive=True):
        if positive:
            return number_parameter(values, name, default, lambda v: v > 0.0, "finite and > 0")
        return number_parameter(values, name, default, lambda v: True, "finite")

    def angles(which, default_deg):
        return tuple(math.degrees(num(f"hexapod_{which}_angle_{i + 1}", math.radians(default_deg[i]), False))
                     for i in range(6))

    geometry = HexapodGeometry(
        num("hexapod_base_radius", g0.base_radius), num("hexapod_platform_radius", g0.platform_radius),
        angles("base", g0.base_angles_deg), angles("platform", g0.platform_angles_deg),
        num("hexapod_neutral_height", g0.neutral_height),
        num("hexapod_reference_offset", g0.reference_offset, positive=False))
    limits = HexapodLimits(**{n: num(f"hexapod_limit_{n}", getattr(l0, n)) for n in _LIMIT_NAMES})
    return MotionBase(geometry, limits), mode


def workspace_margin(geometry: HexapodGeometry | None = None, limits: HexapodLimits | None = None) -> dict:
    """Largest |stroke| (m) needed to hold each single-DOF extreme of the specified ranges
    (+-surge, +-sway, ...), per DOF; all must be below ``limits.stroke`` for a usable geometry."""
    geometry = geometry or HexapodGeometry()
    limits = limits or HexapodLimits()
    out = {}
    for j, dof in enumerate(POSE_DOFS):
        worst = 0.0
        for sgn in (-1.0, 1.0):
            q = np.zeros(6)
            q[j] = sgn * getattr(limits, dof)
            worst = max(worst, float(np.max(np.abs(legs(geometry, q).stroke))))
        out[dof] = worst
    return out


__all__ = ["INCH", "POSE_DOFS", "HexapodGeometry", "HexapodLimits", "HexapodLimitError", "rotation", "legs",
           "LegState", "MotionBase", "from_parameters", "LIMIT_MODES", "pose_from_ship", "Trajectory", "trajectory", "LimitReport", "check_limits",
           "workspace_margin"]
