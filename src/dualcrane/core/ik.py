"""Inverse-kinematic motion compensator (Chapter IV, Appendix B, Appendix D listing).

The controller computes the four actuator rates x = (beta1', beta2', Lh1', Lh2') that keep
the payload still in inertial space (or moving at operator-commanded rates x8', z8') from
the sensed ship motion.  Three linear equations A x = y (Eq. IV.8) constrain them:

* rows 1 and 2: the z components of the two kinematic loops (Eq. IV.5, eq. 2 and 4) with
  rho_I' eliminated through the x components (Eq. IV.7); these are the Appendix D rows
  Jac11..Jac24 and rhs1, rhs2 (with x8', z8' of Eq. IV.10 and cos(rho_I2) in y(2)),
  generalized to two jib lengths Lb1, Lb2 (docs/errata.md#e12);
* row 3: the time derivative of the horizontal force balance h(theta_p, rho_I1, rho_I2) =
  F1 sin rho_I1 - F2 sin rho_I2 = 0 of Eq. IV.1, with F1, F2 from the vertical force and
  moment balance, i.e. J1 rho_I1' + J2 rho_I2' (+ J_theta theta_p') = 0 (Eq. IV.2-IV.3).
  The listing's J55/J56 are not this derivative (docs/errata.md#e13): they coincide with it only
  for symmetric rigs and motions.  `force_balance_jacobian` is the true one;
  ``row3="listing"`` reproduces the listing for comparison.

The weighted minimum-norm solution (Eq. IV.11, B.8) is x = W^-1 A^T (A W^-1 A^T)^-1 y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualcrane.core.errors import NonFiniteInputError, ParameterError, WeightingError
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles
from dualcrane.core.linalg import cond2, spd_inverse4
from dualcrane.core.statics import force_balance_jacobian

#: A W^-1 A^T with a 2-norm condition number above this is treated as singular.
COND_LIMIT = 1e12




def listing_J55_J56(geom: CraneGeometry, theta_p: float, rI1: float, rI2: float):
    """J55, J56 transcribed from the Appendix D listing (with its cos(tp + rI2)); kept to
    show where the listing departs from Eq. IV.1 (docs/errata.md#e13)."""
    dp1, dp2, mg, tp = geom.dp1, geom.dp2, geom.mp * geom.g, theta_p
    t1 = mg * dp1
    t3, t4 = math.sin(tp + rI1), math.cos(tp + rI1)
    t6, t8 = math.cos(rI2), math.cos(rI1)
    t11 = math.cos(tp + rI2)
    t13 = dp1 * t4 * t6 + dp2 * t8 * t11
    t14, t21 = 1.0 / t13, 1.0 / (t13 * t13)
    t16, t35 = math.sin(rI1), math.sin(rI2)
    t27 = -dp1 * t3 * t6 - dp2 * t16 * t11
    J55 = -t1 * t3 * t14 * t16 - t1 * t4 * t21 * t16 * t27 + t1 * t4 * t14 * t8 + t21 * dp2 * mg * t11 * t35 * t27
    t5 = dp1 * t4
    t9 = dp2 * t8
    t20 = math.sin(tp + rI2)
    t22 = -t5 * t35 - t9 * t20
    t15 = t21
    t31 = dp2 / t13
    J56 = (-mg * dp1 * t4 * t15 * t16 * t22 + t15 * dp2 * mg * t11 * t35 * t22
           + t31 * mg * t20 * t35 - t31 * mg * t11 * t6)
    return J55, J56


# --- A and y ---------------------------------------------------------------------------------

@dataclass
class IKInputs:
    """What the controller senses (SI, z down).  Payload pose is inertial."""

    theta_s: float
    xs_dot: float
    zs_dot: float
    theta_s_dot: float
    beta1: float
    beta2: float
    Lh1: float
    Lh2: float
    rho_I1: float
    rho_I2: float
    theta_p: float
    x8_dot: float = 0.0
    z8_dot: float = 0.0
    theta_p_dot: float = 0.0


def jacobian(geom: CraneGeometry, s: IKInputs, row3: str = "derived"):
    """A (3x4) and y (3) of Eq. IV.8-IV.10 for the rates (beta1', beta2', Lh1', Lh2')."""
    A, y = _jacobian_rows(geom, s.theta_s, s.xs_dot, s.zs_dot, s.theta_s_dot, s.beta1, s.beta2, s.Lh1, s.Lh2,
                          s.rho_I1, s.rho_I2, s.theta_p, s.x8_dot, s.z8_dot, s.theta_p_dot, row3)
    return np.array(A), np.array(y)


def _jacobian_rows(geom, ts, xsd, zsd, tsd, b1, b2, L1, L2, r1, r2, tp, x8d, z8d, tpd, row3="derived"):
    """`jacobian` on plain floats (the controller calls it inside the ODE right-hand side)."""
    Lb1, Lb2, ds1, ds2, dp1, dp2 = geom.Lb1, geom.Lb2, geom.ds1, geom.ds2, geom.dp1, geom.dp2
    c1, sn1, c2, sn2 = math.cos(r1), math.sin(r1), math.cos(r2), math.sin(r2)
    # rows 1, 2: Appendix D Jac11, Jac13, Jac22, Jac24, rhs1, rhs2 (+ Eq. IV.10 operator terms)
    cb1 = math.cos(-ts - r1 + b1)
    cb2 = math.cos(ts - r2 + b2)
    A0 = [-Lb1 * cb1 / c1, 0.0, 1.0 / c1, 0.0]
    A1 = [0.0, -Lb2 * cb2 / c2, 0.0, 1.0 / c2]
    y0 = (-zsd * c1 + ds1 * tsd * math.cos(r1 + ts) - Lb1 * tsd * cb1 + sn1 * xsd
          - sn1 * x8d + z8d * c1 - dp1 * tpd * math.cos(tp + r1)) / c1
    y1 = (-zsd * c2 - ds2 * tsd * math.cos(r2 - ts) + Lb2 * tsd * cb2 - sn2 * xsd
          + dp2 * tpd * math.cos(-tp + r2) + sn2 * x8d + z8d * c2) / c2
    # row 3: d/dt h = J1 rho1' + J2 rho2' + Jt theta_p' = 0 with rho' from Eq. IV.7
    if row3 == "derived":
        J1, J2, Jt = force_balance_jacobian(geom, tp, r1, r2)
    elif row3 == "listing":
        J1, J2 = listing_J55_J56(geom, tp, r1, r2)
        Jt = 0.0
    else:
        raise ParameterError(f"row3={row3!r} is not 'derived' or 'listing'")
    # rho1' = (a1 b1' - sin(rho1) L1' + f1) / (L1 cos rho1), likewise rho2' (Eq. IV.7)
    sbt1, sbt2 = math.sin(b1 - ts), math.sin(b2 + ts)
    sts = math.sin(ts)
    f1 = xsd - ds1 * sts * tsd - Lb1 * sbt1 * tsd + dp1 * math.sin(tp) * tpd - x8d
    f2 = -xsd - ds2 * sts * tsd + Lb2 * sbt2 * tsd + dp2 * math.sin(tp) * tpd + x8d
    g1, g2 = J1 / (L1 * c1), J2 / (L2 * c2)
    A2 = [g1 * Lb1 * sbt1, g2 * Lb2 * sbt2, -g1 * sn1, -g2 * sn2]
    y2 = -(g1 * f1 + g2 * f2 + Jt * tpd)
    return [A0, A1, A2], [y0, y1, y2]


# --- weighting matrices (Chapter V) ------------------------------------------------------------

#: Constant power weights active in the Appendix D listing ("power weighting scheme #3").
LISTING_POWER_WEIGHTS = ((2.8056e5) ** 2, (2.2112e5) ** 2, (9.8112e3) ** 2, (9.8113e3) ** 2)
#: Symmetric variant that reproduces Runs 03-05 (docs/errata.md#e15).
SYMMETRIC_POWER_WEIGHTS = ((2.8056e5) ** 2, (2.8056e5) ** 2, (9.8112e3) ** 2, (9.8112e3) ** 2)

SCHEMES = {
    "identity": "W = I",
    "luff1_off": "actuator selectivity, Eq. V.8: W = diag(1e6, 1, 1, 1)",
    "luff2_slow": "actuator selectivity, Eq. V.9: W = diag(1, 1e3, 1, 1)",
    "hoist2_off": "actuator selectivity, Eq. V.10: W = diag(1, 1, 1, 1e6)",
    "coordinate_balance": "Eq. V.11: W = diag(Lb1, Lb2, 1, 1)",
    "franklin_powell": "Eq. V.12: W = diag(Lb1/m1^2, Lb2/m2^2, 1/m3^2, 1/m4^2), m = peak rates (7, 9 deg/s, 4, 5 m/s)",
    "constant_power": "Appendix D power weighting scheme #3: diag(2.8056e5^2, 2.2112e5^2, 9.8112e3^2, 9.8113e3^2)",
    "constant_power_symmetric": "diag(2.8056e5^2, 2.8056e5^2, 9.8112e3^2, 9.8112e3^2) (Runs 03-05)",
    "dynamic_power": "Eq. V.7: W = diag(tau1^2, tau2^2, F1^2, F2^2) from the current torques and tensions; "
                     "UNSTABLE (Figure 90: it feeds the jib acceleration back through the torques)",
}


def weighting_matrix(scheme: str = "identity", geom: CraneGeometry | None = None, *,
                     franklin_powell_peaks=(7.0, 9.0, 4.0, 5.0), torques=None, tensions=None,
                     scale=None) -> np.ndarray:
    """The 4x4 W of a named scheme of Chapter V (see `SCHEMES`).

    scale: optional 4 factors multiplying the diagonal (e.g. actuator selectivity on top of
    the power weights).  dynamic_power needs torques=(tau1, tau2) and tensions=(F1, F2).
    """
    geom = geom or CraneGeometry()
    if scheme == "identity":
        d = (1.0, 1.0, 1.0, 1.0)
    elif scheme == "luff1_off":
        d = (1e6, 1.0, 1.0, 1.0)
    elif scheme == "luff2_slow":
        d = (1.0, 1e3, 1.0, 1.0)
    elif scheme == "hoist2_off":
        d = (1.0, 1.0, 1.0, 1e6)
    elif scheme == "coordinate_balance":
        d = (geom.Lb1, geom.Lb2, 1.0, 1.0)
    elif scheme == "franklin_powell":
        m = franklin_powell_peaks
        d = (geom.Lb1 / m[0] ** 2, geom.Lb2 / m[1] ** 2, 1.0 / m[2] ** 2, 1.0 / m[3] ** 2)
    elif scheme == "constant_power":
        d = LISTING_POWER_WEIGHTS
    elif scheme == "constant_power_symmetric":
        d = SYMMETRIC_POWER_WEIGHTS
    elif scheme == "dynamic_power":
        if torques is None or tensions is None:
            raise ParameterError("scheme 'dynamic_power' needs the current torques and tensions")
        d = (torques[0] ** 2, torques[1] ** 2, tensions[0] ** 2, tensions[1] ** 2)
    else:
        raise ParameterError(f"unknown weighting scheme {scheme!r}; known: {', '.join(SCHEMES)}")
    d = np.array(d, dtype=float)
    if scale is not None:
        d = d * np.asarray(scale, dtype=float)
    return np.diag(d)


def check_weighting(W) -> np.ndarray:
    """Return W^-1 for a symmetric positive definite 4x4 W, or raise WeightingError."""
    W = np.asarray(W, dtype=float)
    if W.shape != (4, 4):
        raise WeightingError(f"W must be 4x4, got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise WeightingError("W has a non-finite entry")
    if not np.allclose(W, W.T, rtol=1e-12, atol=1e-300):
        i, j = np.unravel_index(np.argmax(np.abs(W - W.T)), W.shape)
        raise WeightingError(f"W is not symmetric: W[{i},{j}]={W[i, j]!r} but W[{j},{i}]={W[j, i]!r}")
    return spd_inverse4(W)  # in the operation order of the native IK (core/linalg)


def min_norm(A, y, Winv, t: float | None = None):
    """x = W^-1 A^T (A W^-1 A^T)^-1 y (Eq. IV.11); returns (x, cond(A W^-1 A^T))."""
    AWA = np.asarray(A) @ Winv @ np.asarray(A).T
    cond = cond2(AWA)
    _check_cond(cond, t)
    return Winv @ np.asarray(A).T @ np.linalg.solve(AWA, y), cond


def _check_cond(cond: float, t):
    if not math.isfinite(cond) or cond > COND_LIMIT:
        at = "" if t is None else f" at t={t:.6f} s"
        raise WeightingError(f"A W^-1 A^T is numerically singular{at}: condition number {cond:.3g} "
                             f"> {COND_LIMIT:.0e} (the cranes cannot compensate in this configuration)")


def _min_norm_rows(A, y, Wi, t=None, exact_cond=False):
    """`min_norm` on nested lists (no numpy overhead inside the ODE right-hand side).

    Singularity is screened with the Frobenius condition number of the 3x3 A W^-1 A^T,
    which bounds the 2-norm one from above (and by at most a factor 3); the exact value is
    computed when it is asked for or when the screen trips."""
    a0, a1, a2 = A
    # B = W^-1 A^T (4x3), unrolled: this runs ~1e5 times per simulated minute
    B = []
    for w in Wi:
        B.append((w[0] * a0[0] + w[1] * a0[1] + w[2] * a0[2] + w[3] * a0[3],
                  w[0] * a1[0] + w[1] * a1[1] + w[2] * a1[2] + w[3] * a1[3],
                  w[0] * a2[0] + w[1] * a2[1] + w[2] * a2[2] + w[3] * a2[3]))
    b0, b1, b2, b3 = B
    m = [[a[0] * b0[j] + a[1] * b1[j] + a[2] * b2[j] + a[3] * b3[j] for j in range(3)] for a in (a0, a1, a2)]
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    c00 = m11 * m22 - m12 * m21
    c01 = m12 * m20 - m10 * m22
    c02 = m10 * m21 - m11 * m20
    det = m00 * c00 + m01 * c01 + m02 * c02
    if det == 0.0 or not math.isfinite(det):
        _check_cond(math.inf, t)
    r = 1.0 / det
    i00, i01, i02 = c00 * r, (m02 * m21 - m01 * m22) * r, (m01 * m12 - m02 * m11) * r
    i10, i11, i12 = c01 * r, (m00 * m22 - m02 * m20) * r, (m02 * m10 - m00 * m12) * r
    i20, i21, i22 = c02 * r, (m01 * m20 - m00 * m21) * r, (m00 * m11 - m01 * m10) * r
    fro = math.sqrt((m00 * m00 + m01 * m01 + m02 * m02 + m10 * m10 + m11 * m11 + m12 * m12
                     + m20 * m20 + m21 * m21 + m22 * m22)
                    * (i00 * i00 + i01 * i01 + i02 * i02 + i10 * i10 + i11 * i11 + i12 * i12
                       + i20 * i20 + i21 * i21 + i22 * i22))
    cond = fro
    if exact_cond or fro > COND_LIMIT:
        cond = cond2(m)
        _check_cond(cond, t)
    y0, y1, y2 = y
    l0 = i00 * y0 + i01 * y1 + i02 * y2
    l1 = i10 * y0 + i11 * y1 + i12 * y2
    l2 = i20 * y0 + i21 * y1 + i22 * y2
    return [b[0] * l0 + b[1] * l1 + b[2] * l2 for b in B], cond


class IKController:
    """The feedforward compensator of Chapter IV as a reusable object.

    payload_sensing:
      "measured"  - rho_I and theta_p from the measured payload pose (what the Appendix D
                    listing does: its inputs u(1..3) are the plant's payload state);
      "reference" - from the reference pose the payload is meant to hold (its initial
                    inertial pose, moved by the commanded rates): needs no payload sensing,
                    only ship motion and crane states, as Chapter IV claims.
    """

    def __init__(self, geom: CraneGeometry, W=None, *, scheme: str | None = None,
                 payload_sensing: str = "measured", row3: str = "derived"):
        self.geom = geom
        if payload_sensing not in ("measured", "reference"):
            raise ParameterError(f"payload_sensing={payload_sensing!r} is not 'measured' or 'reference'")
        self.payload_sensing = payload_sensing
        self.row3 = row3
        self.dynamic = scheme == "dynamic_power"
        if not self.dynamic:
            self.set_weighting(weighting_matrix(scheme, geom) if W is None and scheme else
                               (np.eye(4) if W is None else W))

    def set_weighting(self, W) -> None:
        self.Winv = check_weighting(W)
        self.W = np.array(W, dtype=float)
        self._Wi = self.Winv.tolist()

    def rates(self, t, ship, crane_pos, payload_pose, x8_dot=0.0, z8_dot=0.0, torques=None, tensions=None,
              exact_cond=True):
        """Rate commands [beta1', beta2', Lh1', Lh2'] plus (rho_I1, rho_I2, cond).

        ship: ShipState; crane_pos: (beta1, beta2, Lh1, Lh2); payload_pose: inertial
        (x8, z8, theta_p), measured or reference according to ``payload_sensing``.
        cond is the 2-norm condition number of A W^-1 A^T when ``exact_cond``, else an
        upper bound (at most 3x too large).
        """
        vals = (ship.theta, ship.x_dot, ship.z_dot, ship.theta_dot, *crane_pos, *payload_pose, x8_dot, z8_dot)
        if not math.isfinite(sum(vals)):
            raise NonFiniteInputError(f"IK controller: non-finite input at t={t:.6f} s: {vals}", t)
        b1, b2, L1, L2 = crane_pos
        rho1, rho2, _, _ = hoist_fall_angles(self.geom, ship.pose, b1, b2, *payload_pose)
        A, y = _jacobian_rows(self.geom, ship.theta, ship.x_dot, ship.z_dot, ship.theta_dot, b1, b2, L1, L2,
                              rho1, rho2, payload_pose[2], x8_dot, z8_dot, 0.0, self.row3)
        if self.dynamic:
            Wi = check_weighting(weighting_matrix("dynamic_power", torques=torques, tensions=tensions)).tolist()
        else:
            Wi = self._Wi
        x, cond = _min_norm_rows(A, y, Wi, t, exact_cond)
        return x, rho1, rho2, cond

    def rates_and_derivatives(self, t, ship, crane_pos, crane_rates, payload_pose, payload_velocity=(0.0, 0.0, 0.0),
                              x8_dot=0.0, z8_dot=0.0, eps: float = 1e-4):
        """Rate commands and their time derivatives (the commanded accelerations).

        The derivative follows the inputs along their own rates (ship: velocities and
        accelerations; cranes: ``crane_rates``; payload: ``payload_velocity``) by a central
        difference over +-eps seconds (error ~ eps^2 * third derivative).  A co-simulation
        master can then hold the command as a first-order (ramp) hold over a step instead of
        a zero-order hold, which removes the h/2 delay a zero-order hold adds.

        Returns (x, x_dot, rho_I1, rho_I2, cond).
        """
        from dualcrane.core.motion.sinusoids import ShipState

        def at(tau):
            sh = ShipState(ship.x + tau * (ship.x_dot + 0.5 * tau * ship.x_ddot), ship.x_dot + tau * ship.x_ddot,
                           ship.x_ddot,
                           ship.z + tau * (ship.z_dot + 0.5 * tau * ship.z_ddot), ship.z_dot + tau * ship.z_ddot,
                           ship.z_ddot,
                           ship.theta + tau * (ship.theta_dot + 0.5 * tau * ship.theta_ddot),
                           ship.theta_dot + tau * ship.theta_ddot, ship.theta_ddot)
            cp = tuple(p + tau * r for p, r in zip(crane_pos, crane_rates))
            if self.payload_sensing == "measured":
                pp = tuple(p + tau * v for p, v in zip(payload_pose, payload_velocity))
            else:
                pp = (payload_pose[0] + tau * x8_dot, payload_pose[1] + tau * z8_dot, payload_pose[2])
            return self.rates(t + tau, sh, cp, pp, x8_dot, z8_dot, exact_cond=False)[0]

        x, rho1, rho2, cond = self.rates(t, ship, crane_pos, payload_pose, x8_dot, z8_dot)
        xp, xm = at(eps), at(-eps)
        return x, [(a - b) / (2.0 * eps) for a, b in zip(xp, xm)], rho1, rho2, cond
