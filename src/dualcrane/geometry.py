"""Geometry of the planar dual-crane system (Chapter II, Appendix D) and the configurator
of Eq. III.2-III.5.

Conventions (those of the Appendix D listing, see ERRATA.md):

* Every frame is right-handed with the x axis towards crane 1 (the bow in Figure 27),
  the **z axis pointing down** and angles positive about +y, so a positive angle turns
  the x axis towards -z (up).  ``rotate(theta, v)`` is that rotation.
* Ship frame {s}: origin at point 1 on the deck line; crane 1 hinge (point 2) at
  ``(+ds1, 0)``, crane 2 hinge (point 3) at ``(-ds2, 0)``.
* Jib tips: ``p4/2 = Lb1 (-cos beta1, -sin beta1)``, ``p5/3 = Lb2 (cos beta2, -sin beta2)``
  in {s}; beta is the luff angle above the deck, in rad.
* Payload ends: ``p6/8 = dp1 (cos theta_p, -sin theta_p)``,
  ``p7/8 = dp2 (-cos theta_p, sin theta_p)`` in {I}.
* Inertial hoist-fall angles rho_I1, rho_I2 (rad): positive when the jib tip is outboard
  of the payload end (Figure 27), i.e. ``P4/6 = Lh1 (sin rho_I1, -cos rho_I1)`` and
  ``P5/7 = Lh2 (-sin rho_I2, -cos rho_I2)``.

A payload "height" h above the jib hinges is ``z8 = -h`` in {s}.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .errors import ConfigurationError, check_finite, check_positive

#: Gravitational acceleration used by the dissertation, m/s^2.
G_STANDARD = 9.81
#: Jib length that reproduces the tables (L956 and ERRATA.md), m.
LB_PAPER = 24.0 * math.sqrt(2.0)


def rotate(theta: float, x: float, z: float) -> tuple[float, float]:
    """Rotate the planar vector (x, z) by theta (rad) about +y (z down)."""
    c, s = math.cos(theta), math.sin(theta)
    return x * c + z * s, -x * s + z * c


@dataclass(frozen=True)
class CraneGeometry:
    """Fixed parameters of the rig (Eq. III.1 with the errata).

    Lengths in m, mass in kg, inertia in kg m^2, g in m/s^2.  ``Jp=None`` means the
    uniform-bar value of Eq. III.1, mp/12 (3 + (dp1 + dp2)^2).
    """

    ds1: float = 36.0
    ds2: float = 36.0
    Lb1: float = LB_PAPER
    Lb2: float = LB_PAPER
    dp1: float = 12.0
    dp2: float = 12.0
    mp: float = 2000.0
    Jp: float | None = None
    g: float = G_STANDARD

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "Jp" and value is None:
                continue
            check_positive(f.name, value)
        if self.Jp is None:
            object.__setattr__(self, "Jp", self.mp / 12.0 * (3.0 + (self.dp1 + self.dp2) ** 2))

    def with_(self, **changes) -> "CraneGeometry":
        return replace(self, **changes)

    @property
    def payload_length(self) -> float:
        """L_p = dp1 + dp2, m (the lever that turns theta_p into a displacement)."""
        return self.dp1 + self.dp2


@dataclass(frozen=True)
class Configuration:
    """A consistent crane/payload configuration in the ship frame (rad, m)."""

    beta1: float
    beta2: float
    Lh1: float
    Lh2: float
    x8: float
    z8: float
    theta_p: float
    rho_I1: float
    rho_I2: float


def static_tensions(geom: CraneGeometry, theta_p: float, rho_I1: float, rho_I2: float):
    """Cable tensions F1, F2 (N) that hold the payload still (Eq. IV.1, vertical force and
    moment balance).  The horizontal balance is the residual ``h`` of `force_residual`."""
    D = (geom.dp2 * math.cos(rho_I1) * math.cos(theta_p - rho_I2)
         + geom.dp1 * math.cos(rho_I2) * math.cos(theta_p + rho_I1))
    mg = geom.mp * geom.g
    return mg * geom.dp2 * math.cos(theta_p - rho_I2) / D, mg * geom.dp1 * math.cos(theta_p + rho_I1) / D


def equilibrium_rho_I2(geom: CraneGeometry, theta_p: float, rho_I1: float) -> float:
    """rho_I2 (rad) that makes the horizontal force balance of Eq. IV.1 hold for the given
    theta_p and rho_I1; equals rho_I1 for a symmetric payload at theta_p = 0."""
    return math.atan2(geom.dp2 * math.cos(theta_p) * math.sin(rho_I1),
                      geom.dp1 * math.cos(theta_p + rho_I1) - geom.dp2 * math.sin(theta_p) * math.sin(rho_I1))


def _solve_crane(name: str, Lb: float, a: float, b: float, rho: float):
    """Solve Lb cos(beta) = a - Lh sin(rho), Lb sin(beta) = b + Lh cos(rho) for the
    largest root Lh (Eq. III.3, generalized) and beta (Eq. III.5)."""
    # Lh^2 + 2 Lh (b cos rho - a sin rho) + (a^2 + b^2 - Lb^2) = 0
    p = b * math.cos(rho) - a * math.sin(rho)
    q = a * a + b * b - Lb * Lb
    disc = p * p - q
    if disc < 0.0:
        raise ConfigurationError(
            f"{name}: no real hoist length reaches the payload (discriminant {disc:.6g} m^2 < 0); "
            f"the jib (Lb={Lb:.6g} m) is too short for this payload height and hoist-fall angle")
    Lh = -p + math.sqrt(disc)
    if Lh <= 0.0:
        raise ConfigurationError(f"{name}: hoist length Lh={Lh:.6g} m <= 0 for this request")
    beta = math.atan2(b + Lh * math.cos(rho), a - Lh * math.sin(rho))
    if not (0.0 < beta < math.pi):
        raise ConfigurationError(
            f"{name}: luff angle beta={math.degrees(beta):.6g} deg puts the jib below the deck")
    return beta, Lh


def configure(geom: CraneGeometry, height: float, theta_p: float, rho_I1: float,
              rho_I2: float | None = None, x8: float = 0.0) -> Configuration:
    """Crane states that hold the payload at rest (Eq. III.2-III.5, both cranes).

    height:  payload centre-of-mass height above the jib hinges, m (Table 4's "+5 m").
    theta_p: payload angle, rad.  rho_I1: inertial hoist-fall angle of crane 1, rad.
    rho_I2:  that of crane 2, rad; ``None`` picks the value that satisfies the horizontal
             force balance (Eq. IV.1), so the configuration is a static equilibrium.
    x8:      payload position along the deck, m (0: above the ship-frame origin).
    The ship frame coincides with the inertial frame (ship at rest).
    """
    for name, value in (("height", height), ("theta_p", theta_p), ("rho_I1", rho_I1), ("x8", x8)):
        check_finite(name, value)
    if rho_I2 is None:
        rho_I2 = equilibrium_rho_I2(geom, theta_p, rho_I1)
    check_finite("rho_I2", rho_I2)
    for name, rho in (("rho_I1", rho_I1), ("rho_I2", rho_I2)):
        if abs(rho) >= 0.5 * math.pi:
            raise ConfigurationError(f"{name}={math.degrees(rho):.6g} deg: a hoist fall must hang below its jib tip")
    z8 = -height
    # crane 1: tip (ds1 - Lb1 cos b1, -Lb1 sin b1) = end6 + Lh1 (sin rho1, -cos rho1)
    a1 = geom.ds1 - x8 - geom.dp1 * math.cos(theta_p)
    b1 = height + geom.dp1 * math.sin(theta_p)
    beta1, Lh1 = _solve_crane("crane 1", geom.Lb1, a1, b1, rho_I1)
    # crane 2: tip (-ds2 + Lb2 cos b2, -Lb2 sin b2) = end7 + Lh2 (-sin rho2, -cos rho2)
    a2 = geom.ds2 + x8 - geom.dp2 * math.cos(theta_p)
    b2 = height - geom.dp2 * math.sin(theta_p)
    beta2, Lh2 = _solve_crane("crane 2", geom.Lb2, a2, b2, rho_I2)
    return Configuration(beta1, beta2, Lh1, Lh2, x8, z8, theta_p, rho_I1, rho_I2)


# --- kinematic chain ---------------------------------------------------------------------

def jib_tips_ship(geom: CraneGeometry, beta1: float, beta2: float):
    """Jib tips 4 and 5 in the ship frame, m."""
    return ((geom.ds1 - geom.Lb1 * math.cos(beta1), -geom.Lb1 * math.sin(beta1)),
            (-geom.ds2 + geom.Lb2 * math.cos(beta2), -geom.Lb2 * math.sin(beta2)))


def payload_ends(geom: CraneGeometry, x8: float, z8: float, theta_p: float):
    """Payload ends 6 and 7 in the frame of (x8, z8), m."""
    c, s = math.cos(theta_p), math.sin(theta_p)
    return ((x8 + geom.dp1 * c, z8 - geom.dp1 * s), (x8 - geom.dp2 * c, z8 + geom.dp2 * s))


def jib_tips_inertial(geom: CraneGeometry, xs: float, zs: float, theta_s: float, beta1: float, beta2: float):
    """Jib tips 4 and 5 in the inertial frame for ship pose (xs, zs, theta_s), m."""
    (t1x, t1z), (t2x, t2z) = jib_tips_ship(geom, beta1, beta2)
    r1 = rotate(theta_s, t1x, t1z)
    r2 = rotate(theta_s, t2x, t2z)
    return (xs + r1[0], zs + r1[1]), (xs + r2[0], zs + r2[1])


def hoist_fall_angles(geom: CraneGeometry, ship_pose, beta1, beta2, x8, z8, theta_p):
    """Inertial hoist-fall angles rho_I1, rho_I2 (rad) and cable lengths |P4/6|, |P5/7| (m)
    for inertial payload pose (x8, z8, theta_p) and ship pose (xs, zs, theta_s)."""
    tip1, tip2 = jib_tips_inertial(geom, *ship_pose, beta1, beta2)
    e6, e7 = payload_ends(geom, x8, z8, theta_p)
    r1x, r1z = tip1[0] - e6[0], tip1[1] - e6[1]
    r2x, r2z = tip2[0] - e7[0], tip2[1] - e7[1]
    return (math.atan2(r1x, -r1z), math.atan2(-r2x, -r2z), math.hypot(r1x, r1z), math.hypot(r2x, r2z))


def equilibrium_pose(geom: CraneGeometry, ship_pose, beta1: float, beta2: float, Lh1: float, Lh2: float,
                     guess=None, tol: float = 1e-12, max_iter: int = 50):
    """Inertial payload pose (x8, z8, theta_p) that hangs at rest from the given crane state:
    both cables at their lengths and the horizontal force balance h = 0 of Eq. IV.1.

    Solved by Newton's method with a finite-difference Jacobian from ``guess`` (default:
    below the midpoint of the jib tips).  Raises ConfigurationError if it does not converge.
    """
    from .ik import force_balance  # the force balance lives with the controller that uses it

    tip1, tip2 = jib_tips_inertial(geom, *ship_pose, beta1, beta2)
    if guess is None:
        guess = (0.5 * (tip1[0] + tip2[0]), 0.5 * (tip1[1] + tip2[1]) + 0.5 * (Lh1 + Lh2), 0.0)

    def residual(q):
        rho1, rho2, n1, n2 = hoist_fall_angles(geom, ship_pose, beta1, beta2, *q)
        return (n1 - Lh1, n2 - Lh2, force_balance(geom, q[2], rho1, rho2) / (geom.mp * geom.g))

    q = [float(v) for v in guess]
    for _ in range(max_iter):
        r = residual(q)
        if max(abs(v) for v in r) < tol:
            return tuple(q)
        J = [[0.0] * 3 for _ in range(3)]
        for j in range(3):
            dq = 1e-7 * max(1.0, abs(q[j]))
            qp = list(q)
            qp[j] += dq
            rp = residual(qp)
            for i in range(3):
                J[i][j] = (rp[i] - r[i]) / dq
        import numpy as np
        try:
            step = np.linalg.solve(np.array(J), -np.array(r))
        except np.linalg.LinAlgError:
            break
        q = [q[j] + float(step[j]) for j in range(3)]
    raise ConfigurationError(
        f"no static equilibrium of the payload found for beta1={beta1!r}, beta2={beta2!r}, "
        f"Lh1={Lh1!r}, Lh2={Lh2!r} (residual {residual(q)})")
