"""Geometry of the planar dual-crane system (Chapter II, Appendix D): the rig and its
kinematic chain (the configurator of Eq. III.2-III.5 is `dualcrane.core.configurator`).

Conventions (those of the Appendix D listing, see docs/errata.md#e3):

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

from dualcrane.core.errors import check_positive

#: Gravitational acceleration used by the dissertation, m/s^2.
G_STANDARD = 9.81
#: Jib length that reproduces the tables (Section IV.C's 33.94 m; docs/errata.md#e1), m.
LB_PAPER = 24.0 * math.sqrt(2.0)


def rotate(theta: float, x: float, z: float) -> tuple[float, float]:
    """Rotate the planar vector (x, z) by theta (rad) about +y (z down)."""
    c, s = math.cos(theta), math.sin(theta)
    return x * c + z * s, -x * s + z * c


@dataclass(frozen=True)
class CraneGeometry:
    """Fixed parameters of the rig (Eq. III.1 with docs/errata.md#e1, #e2).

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
