"""The configurator (Eq. III.2-III.5): the crane state (beta1, beta2, Lh1, Lh2) that holds
the payload at a given height above the jib hinges, angle theta_p and fall angle rho_I1,
with rho_I2 from the static force balance (`dualcrane.core.statics`) unless given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dualcrane.core.errors import ConfigurationError, check_finite
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.statics import equilibrium_rho_I2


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
        raise ConfigurationError(
            f"{name}: hoist length Lh={Lh:.6g} m <= 0 for this request: the payload end is above what the jib "
            f"(Lb={Lb:.6g} m) can hold on a hanging cable; lower the payload or lengthen the jib")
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
