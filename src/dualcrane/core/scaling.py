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
"""

from __future__ import annotations

import math

import numpy as np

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
    lambda, pitch x 1, periods and ramp x sqrt(lambda), phases kept); a ScaledMotion is
    re-scaled; anything else is wrapped in a ScaledMotion."""
    lam = check_positive("lambda", lam)
    if lam == 1.0:
        return motion
    sq = math.sqrt(lam)
    if isinstance(motion, ShipMotion):
        comps = tuple(Sinusoid(c.dof, c.amplitude * (1.0 if c.dof == "pitch" else lam), c.period * sq, c.phase)
                      for c in motion.components)
        return ShipMotion(comps, motion.ramp_time * sq)
    if isinstance(motion, ScaledMotion):
        return ScaledMotion(motion.motion, motion.lam * lam)
    return ScaledMotion(motion, lam)


def _scaled_weighting(sc, lam: float, geom_scaled):
    """(W, W_scale) of the scaled scenario such that the IK's weighted minimum-norm solution
    (Eq. IV.11) maps exactly: x = (b1', b2', L1', L2') scales as D = diag(l^-1/2, l^-1/2,
    l^1/2, l^1/2), so W must become D^-1 W D^-1 (up to a constant).  Named schemes keep
    their name, with W_scale absorbing the change; dynamic_power (torques^2, tensions^2)
    already scales that way."""
    from dualcrane.core.ik import weighting_matrix
    s2 = np.array([lam, lam, 1.0 / lam, 1.0 / lam])  # diagonal of D^-2
    if isinstance(sc.W, str):
        if sc.W == "dynamic_power":
            return sc.W, sc.W_scale
        target = np.diag(sc.weighting()) * s2
        base = np.diag(weighting_matrix(sc.W, geom_scaled))
        return sc.W, tuple(float(v) for v in target / base)
    W = np.asarray(sc.W, dtype=float)
    s = np.sqrt(s2)
    return W * np.outer(s, s), sc.W_scale


def scale_scenario(sc, lam: float = 1.0, name: str | None = None):
    """A Scenario at scale lambda (Table 7 plus the derived laws of the module docstring).

    Geometry lengths x lambda, payload mass x lambda^3, payload and jib inertias x lambda^5,
    damping c_x, c_z x lambda^2.5 and c_theta x lambda^4.5, g unchanged; payload height,
    initial hoist lengths x lambda, angles unchanged; operator rates x8', z8' x sqrt(lambda);
    ship motion by `scale_motion`; duration and output step x sqrt(lambda); actuator
    bandwidth (rad/s) x 1/sqrt(lambda), damping ratio unchanged; W as `_scaled_weighting`.
    Then every metric scales as in METRIC_KINDS (J_l... x lambda, J_rate x sqrt(lambda),
    tensions x lambda^3, torques x lambda^4, J_power x lambda^3.5).
    """
    lam = check_positive("lambda", lam)
    sq = math.sqrt(lam)
    p = sc.plant
    g = p.geom
    geom = g.with_(ds1=g.ds1 * lam, ds2=g.ds2 * lam, Lb1=g.Lb1 * lam, Lb2=g.Lb2 * lam, dp1=g.dp1 * lam,
                   dp2=g.dp2 * lam, mp=g.mp * lam ** 3, Jp=g.Jp * lam ** 5)
    from dataclasses import replace
    plant = replace(p, geom=geom, c_x=p.c_x * lam ** 2.5, c_z=p.c_z * lam ** 2.5, c_theta=p.c_theta * lam ** 4.5,
                    Ib1=p.Ib1 * lam ** 5, Ib2=p.Ib2 * lam ** 5)
    W, W_scale = _scaled_weighting(sc, lam, geom)
    init = None
    if sc.initial_crane is not None:
        b1, b2, L1, L2 = (float(v) for v in sc.initial_crane)
        init = (b1, b2, L1 * lam, L2 * lam)
    if name is None:
        inv = 1.0 / lam
        tag = f"1to{round(inv)}" if abs(inv - round(inv)) < 1e-9 else f"lambda{lam:g}"
        name = sc.name if lam == 1.0 else f"{sc.name}_{tag}"
    desc = sc.description if lam == 1.0 else f"{sc.description} [Froude-scaled, lambda = {lam:g}]".strip()
    return sc.with_(name=name, plant=plant, height=sc.height * lam, ship=scale_motion(sc.ship, lam),
                    W=W, W_scale=W_scale, x8_dot=sc.x8_dot * sq, z8_dot=sc.z8_dot * sq,
                    actuator_bandwidth=sc.actuator_bandwidth / sq, duration=sc.duration * sq,
                    output_step=sc.output_step * sq, initial_crane=init, description=desc)
