"""Static equilibrium of the payload on its two cables (Eq. IV.1-IV.3).

The vertical force and moment balance give the tensions F1, F2 (`static_tensions`); the
horizontal balance h = F1 sin rho_I1 - F2 sin rho_I2 = 0 (`force_balance`) is the one
remaining condition, which fixes rho_I2 for given theta_p and rho_I1
(`equilibrium_rho_I2`) and, with the cable lengths, the pose a crane state holds at rest
(`equilibrium_pose`).  Its derivative (`force_balance_jacobian`, the J1, J2 of Eq. IV.3)
is the third row of the IK's Eq. IV.8.  The configurator (`configurator.configure`) and the
IK controller (`ik`) both build on this module, which imports neither.
"""

from __future__ import annotations

import math

import numpy as np

from dualcrane.core.errors import ConfigurationError
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles, jib_tips_inertial
from dualcrane.core.linalg import solve3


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


def force_balance(geom: CraneGeometry, theta_p: float, rho1: float, rho2: float) -> float:
    """h = F1 sin rho_I1 - F2 sin rho_I2 (N) with F1, F2 from the vertical force and moment
    balance of Eq. IV.1; h = 0 is the remaining static-equilibrium condition."""
    mg = geom.mp * geom.g
    N = geom.dp2 * math.cos(theta_p - rho2) * math.sin(rho1) - geom.dp1 * math.cos(theta_p + rho1) * math.sin(rho2)
    D = geom.dp2 * math.cos(rho1) * math.cos(theta_p - rho2) + geom.dp1 * math.cos(rho2) * math.cos(theta_p + rho1)
    return mg * N / D


def force_balance_jacobian(geom: CraneGeometry, theta_p: float, rho1: float, rho2: float):
    """(J1, J2, J_theta) = partial derivatives of `force_balance` w.r.t. rho_I1, rho_I2,
    theta_p (N/rad); J1, J2 are the functions of Eq. IV.3."""
    d1, d2 = geom.dp1, geom.dp2
    mg = geom.mp * geom.g
    c1, s1, c2, s2 = math.cos(rho1), math.sin(rho1), math.cos(rho2), math.sin(rho2)
    cp1, sp1 = math.cos(theta_p + rho1), math.sin(theta_p + rho1)
    cm2, sm2 = math.cos(theta_p - rho2), math.sin(theta_p - rho2)
    N = d2 * cm2 * s1 - d1 * cp1 * s2
    D = d2 * c1 * cm2 + d1 * c2 * cp1
    dN = (d2 * cm2 * c1 + d1 * sp1 * s2,
          d2 * sm2 * s1 - d1 * cp1 * c2,
          -d2 * sm2 * s1 + d1 * sp1 * s2)
    dD = (-d2 * s1 * cm2 - d1 * c2 * sp1,
          d2 * c1 * sm2 - d1 * s2 * cp1,
          -d2 * c1 * sm2 - d1 * c2 * sp1)
    return tuple(mg * (dN[j] * D - N * dD[j]) / (D * D) for j in range(3))


def equilibrium_pose(geom: CraneGeometry, ship_pose, beta1: float, beta2: float, Lh1: float, Lh2: float,
                     guess=None, tol: float = 1e-12, max_iter: int = 50):
    """Inertial payload pose (x8, z8, theta_p) that hangs at rest from the given crane state:
    both cables at their lengths and the horizontal force balance h = 0 of Eq. IV.1.

    Solved by Newton's method with a finite-difference Jacobian from ``guess`` (default:
    below the midpoint of the jib tips).  Raises ConfigurationError if it does not converge.
    """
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
        try:
            step = solve3(J, [-v for v in r])  # the native FMUs' operation order (core/linalg)
        except np.linalg.LinAlgError:
            break
        q = [q[j] + float(step[j]) for j in range(3)]
    raise ConfigurationError(
        f"no static equilibrium of the payload found for beta1={beta1!r}, beta2={beta2!r}, "
        f"Lh1={Lh1!r}, Lh2={Lh2!r} (residual {residual(q)})")
