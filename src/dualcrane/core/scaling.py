"""Froude scaling (Appendix E, section E.1, Table 7) of quantities, ship motions and
Scenarios.

lambda = model size / full-scale size (1/32 for the laboratory model of Chapter VII).
Table 7 assumes gravity is unchanged (linear acceleration ratio 1) and lists:

    length, displacement  lambda          time                 sqrt(lambda)
    linear velocity       sqrt(lambda)    linear acceleration  1
    angular velocity      1/sqrt(lambda)  angular acceleration 1/lambda
    frequency             1/sqrt(lambda)  (angles: 1)

Not in Table 7, derived here with the same material densities (mass ~ lambda^3):
mass, force lambda^3; torque, energy lambda^4; power lambda^3.5; mass moment of inertia
lambda^5; linear damping (N s/m) lambda^2.5; rotational damping (N m s/rad) lambda^4.5.

A drive channel (`dualcrane.core.actuators.Drive`, issue 15) whose position is a length
(a hoist, m) or an angle (a luff, rad) scales by the same laws: position limits as its
position (lambda or 1), rate limit as its rate (sqrt(lambda) or 1/sqrt(lambda)),
acceleration limit as its acceleration (1 or 1/lambda), bandwidth as a frequency
(1/sqrt(lambda)), fault_time and position_limit_time as times (sqrt(lambda)); damping
ratio, fault_factor (a ratio of rates or of bandwidths) and the modes are unchanged.
"""

from __future__ import annotations

import math

from dataclasses import replace

from dualcrane.core.actuators import Drive
from dualcrane.core.errors import ParameterError, check_positive
from dualcrane.core.motion.sinusoids import ShipMotion, ShipState, Sinusoid

#: exponent e of lambda^e per kind of quantity (Table 7, and derived as in the docstring)
EXPONENTS = {
    "length": 1.0, "displacement": 1.0, "time": 0.5, "velocity": 0.5, "acceleration": 0.0,
    "angle": 0.0, "angular_velocity": -0.5, "angular_acceleration": -1.0, "frequency": -0.5,
    "mass": 3.0, "force": 3.0, "torque": 4.0, "energy": 4.0, "power": 3.5, "inertia": 5.0,
    "linear_damping": 2.5, "rotational_damping": 4.5, "dimensionless": 0.0,
}

#: kind of each metric of `dualcrane.core.metrics.all_metrics`
METRIC_KINDS = {
    "J_l": "length", "J_theta": "length", "J_l_theta": "length", "X_max": "length", "Z_max": "length",
    "theta_max": "angle", "J_rate": "velocity", "J_power": "power", "power_max": "power",
    "tension_max": "force", "torque_max": "torque", "hoist_rate_max": "velocity",
    "luff_rate_max": "angular_velocity",
}


def factor(kind: str, lam: float) -> float:
    """lambda^e for a kind of quantity (see EXPONENTS)."""
    if kind not in EXPONENTS:
        raise ParameterError(f"unknown kind of quantity {kind!r}; known: {', '.join(EXPONENTS)}")
    return check_positive("lambda", lam) ** EXPONENTS[kind]


def scale_metrics(metrics: dict, lam: float) -> dict:
    """Full-scale metrics -> their model-scale values (per-crane lists scaled element-wise);
    unknown keys are left out."""
    out = {}
    for k, v in metrics.items():
        if k in METRIC_KINDS:
            f = factor(METRIC_KINDS[k], lam)
            out[k] = [f * x for x in v] if isinstance(v, (list, tuple)) else f * v
    return out


class ScaledMotion:
    """Any ship motion (``evaluate(t) -> ShipState``) at scale lambda: positions x lambda,
    time x sqrt(lambda), so x_m(t) = lambda x(t / sqrt(lambda)), x_m' = sqrt(lambda) x',
    x_m'' = x''; theta_m(t) = theta(t / sqrt(lambda)), theta_m' = theta' / sqrt(lambda),
    theta_m'' = theta'' / lambda (Table 7)."""

    def __init__(self, motion, lam: float):
        self.motion = motion
        self.lam = check_positive("lambda", lam)
        self._sq = math.sqrt(self.lam)

    def evaluate(self, t: float) -> ShipState:
        s = self.motion.evaluate(t / self._sq)
        L, v = self.lam, self._sq
        return ShipState(L * s.x, v * s.x_dot, s.x_ddot, L * s.z, v * s.z_dot, s.z_ddot,
                         s.theta, s.theta_dot / v, s.theta_ddot / L)

    def __repr__(self):
        return f"ScaledMotion({self.motion!r}, lam={self.lam!r})"


def scale_motion(motion, lam: float):
    """A ShipMotion is scaled exactly into a new ShipMotion (amplitudes of surge/heave x
    lambda, pitch x 1, periods and ramp x sqrt(lambda), phases and ramp shape kept); a ScaledMotion is
    re-scaled; anything else is wrapped in a ScaledMotion."""
    lam = check_positive("lambda", lam)
    if lam == 1.0:
        return motion
    sq = math.sqrt(lam)
    if isinstance(motion, ShipMotion):
        comps = tuple(Sinusoid(c.dof, c.amplitude * (1.0 if c.dof == "pitch" else lam), c.period * sq, c.phase)
                      for c in motion.components)
        return ShipMotion(comps, motion.ramp_time * sq, motion.ramp_shape)
    if isinstance(motion, ScaledMotion):
        return ScaledMotion(motion.motion, motion.lam * lam)
    return ScaledMotion(motion, lam)


#: the kinds of a drive channel's position, rate and acceleration, by the kind of its position
DRIVE_KINDS = {"length": ("length", "velocity", "acceleration"),
               "angle": ("angle", "angular_velocity", "angular_acceleration")}


def scale_drive(drive: Drive, lam: float, position: str) -> Drive:
    """A Drive at scale lambda (module docstring); ``position``: "length" (a hoist, m) or
    "angle" (a luff, rad), the kind of the channel's position."""
    if position not in DRIVE_KINDS:
        raise ParameterError(f"a drive's position is a {' or '.join(DRIVE_KINDS)}, not {position!r}")
    fp, fr, fa = (factor(k, lam) for k in DRIVE_KINDS[position])
    ft, fw = factor("time", lam), factor("frequency", lam)
    return replace(drive, bandwidth=drive.bandwidth * fw, rate_limit=drive.rate_limit * fr,
                   acceleration_limit=drive.acceleration_limit * fa, position_min=drive.position_min * fp,
                   position_max=drive.position_max * fp, position_limit_time=drive.position_limit_time * ft,
                   fault_time=drive.fault_time * ft)
