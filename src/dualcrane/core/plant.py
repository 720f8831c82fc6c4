"""Payload dynamics: a rigid payload (3 DOF) on two inextensible hoist cables hanging from
two luffing jibs on a moving ship (Chapter II).

Formulation.  The dissertation writes Newton/Euler (Eq. II.8, II.9) in the rotating ship
frame and adds the second derivatives of the cable constraints ||P4/6||^2 = Lh1^2,
||P5/7||^2 = Lh2^2 (Eq. II.10, II.15-II.24) to get the 5x5 system A V = Y of Eq.
II.25-II.28 for V = (accelerations, F1, F2).  We write the same five equations with the
payload pose in the inertial frame, q = (x8, z8, theta_p), which removes the Coriolis
and transport terms of Eq. II.5 (they are then inside the jib-tip accelerations, which
are known analytically) and restores the gravity that Eq. II.28 omits (docs/errata.md#e6):

    M q''     = f + lambda_1 k_1 + lambda_2 k_2          (II.8, II.9)
    k_i . q'' = r_i . (a_tip,i - c_i) + |r_i'|^2 - Lh_i'^2 - Lh_i Lh_i''   (II.23, II.24)

with M = diag(mp, mp, Jp), f = (-cx x8', mp g - cz z8', -ctheta theta_p') (z down),
r_i = P4/6 or P5/7, k_i = (r_ix, r_iz, r_i . dP_end,i/dtheta_p), c_i the centripetal
acceleration of the payload end and F_i = lambda_i |r_i| the cable tension.  Eliminating
q'' leaves a 2x2 system for lambda (a Schur complement of the 5x5 A), solved in closed
form.  Drift of the cable lengths is removed by projecting (q, q') back onto the
position and velocity constraints after every integrator step (`project`).

Protocol option ``PlantParams.ship_translation_frame`` ("inertial" | "ship"): how the
ship's surge/heave states enter the payload dynamics; see `PlantParams` and
`ship_frame_acceleration`.

Slack cables (``PlantParams.cable_model``, issue 15).  "error" (the default): the cables
are bilateral, and a step that ends with a tension F_i <= 0 is refused with
SlackCableError (the two-cable model no longer holds).  "unilateral": each cable is the
unilateral constraint g_i = |r_i| - Lh_i <= 0 with tension F_i >= 0 and F_i g_i = 0.

* Taut set.  The state carries which cables are taut (``PlantSimulator.engaged``).  With
  both taut the dynamics are the equations above; with one, cable j, the 1x1 Schur
  complement a_jj lambda_j = b_j (a_jj = k_j M^-1 k_j, b_j = rhs_j - k_j M^-1 f); with none
  the payload flies freely, M q'' = f (gravity and the damping only): `solve_active`.
* Slackening.  A taut cable goes slack when its tension would become negative.  Where
  several cables are at their length (at the start, after a snap), the taut set is the
  solution of the contact problem F_i >= 0, g_i'' <= 0, F_i g_i'' = 0 (`tension_lcp`).
* Snap.  A slack cable re-engages when it reaches its length again, g_i >= 0 (|r_i| >= Lh_i),
  while stretching, w_i = g_i' > 0 (w_i = G_i . q' + c_i, G_i = dg_i/dq, c_i = u_i . v_tip,i
  - Lh_i' the rate the moving tip and hoist give it).  An impulse P_i >= 0 along the cable
  changes the payload velocity at once, q'+ = q'- - M^-1 G^T P, so that w_i+ = -e w_i-
  (restitution ``cable_restitution`` e in [0, 1]: 0 = plastic, the cable stays taut; 1 =
  elastic, the relative velocity reverses).  Alone, P_i = (1 + e) m_eff w_i-, with the
  effective mass m_eff = 1 / (G_i M^-1 G_i^T).  A taut cable takes part in the impulse (its
  w stays 0, or it goes slack if it would have to push); all of it is the impulse
  problem P >= 0, A P >= w- - w_target, P . (A P - w- + w_target) = 0, A = G M^-1 G^T
  (`snap_impulse`).  A rebound slower than REST_VELOCITY is taken as plastic.
* Energy.  Between events the cables do work on the payload only through the moving tips
  and hoists, sum F_i c_i.  At a snap the payload's energy changes by
  sum P_i c_i - sum P_i (w_i- + w_i+) / 2: the work of the moving cable ends and the loss
  (1/2) (w- - w+)^T m_eff (w- + w+) = (1 - e^2) (1/2) w-^T m_eff w- (m_eff = A^-1 over the
  cables taking the impulse): (1 - e^2) times the kinetic energy of the relative normal
  velocity in the effective mass.  e = 1 loses nothing, e = 0 all of it.
* Events inside the step.  The taut set is fixed inside an RK4 substep.  After every
  substep the tensions of the taut cables and the gaps of the slack ones are checked; an
  event (tension < 0, gap > GAP_TOL) is located by bisection of the substep length to
  EVENT_TIME_TOL = 1e-10 s, the substep is redone up to it, the snap and the new taut set
  applied and the rest of the substep integrated.  A slack cable found beyond its length
  at the start of a step (the inputs jump at a communication point, from the
  extrapolation the last step integrated to the new samples) is the event at t (its
  position is put back on its length); so is, at any event, a cable left more than
  SIMULTANEOUS_GAP beyond its length (a taut one that carried that jump and is let go).  A crossing that goes back within one substep (a
  graze shorter than h / n_substeps) is not seen.
* Peak snap tension.  An inextensible cable's snap force is unbounded (an impulse); the
  load that sizes the rigging is reported as the impulse over the substep in which it acts,
  P / (h / n_substeps), the mean cable force over that substep: it is inversely
  proportional to the step (halving h doubles it), so quote it with its step.  For an
  elastic cable of axial stiffness k the peak would be about w- sqrt(k m_eff) instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dualcrane.core.errors import (NonFiniteInputError, ParameterError, SimulationError, SlackCableError,
                     check_nonnegative)
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.motion.sinusoids import ShipState

#: Jib inertia about its hinge that reproduces J_power (docs/errata.md#e9), kg m^2.
IB_PAPER = 5.0e6
#: Values of ``PlantParams.ship_translation_frame``; the first is the default.
SHIP_TRANSLATION_FRAMES = ("inertial", "ship")
#: Values of ``PlantParams.cable_model``; the first is the default (a slack cable stops the run).
CABLE_MODELS = ("error", "unilateral")
#: Unilateral mode: the time tolerance of the event location by bisection inside a substep, s.
EVENT_TIME_TOL = 1e-10
#: Unilateral mode: a slack cable re-engages when its gap |r_i| - Lh_i exceeds this, m
#: (above the projection's 1e-13 m, so a cable that just went slack at its length does not
#: re-fire at once).
GAP_TOL = 1e-12
#: Unilateral mode: a second slack cable within this gap of its length and stretching at the
#: instant of a snap takes part in the same impulse (simultaneous snaps), m.
SIMULTANEOUS_GAP = 1e-9
#: Unilateral mode: a rebound slower than this (e w_n) is taken as plastic (the cable stays
#: engaged): it ends the infinite sequence of ever smaller bounces of 0 < e < 1, m/s.
REST_VELOCITY = 1e-4
#: Unilateral mode: at most this many events (slackening, snaps) in one substep, else the
#: step fails (SimulationError: a smaller step may do).
MAX_EVENTS = 64


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the payload plant.

    geom: rig geometry and payload mass/inertia.
    c_x, c_z (N s/m), c_theta (N m s/rad): optional viscous damping of the payload's
    inertial velocities ("a small amount of damping", end of Chapter II; zero reproduces
    Table 2 best).  Ib1, Ib2: jib inertias of Eq. V.2, kg m^2.

    ship_translation_frame: a protocol option, "inertial" (default) or "ship".

    * "inertial" (physically consistent): the ship states (x_s, z_s) and their derivatives
      are the inertial position of the ship-frame origin (point 1); the jib tips and the
      payload both feel the ship's true acceleration.
    * "ship" (the dissertation's convention, inferred in docs/errata.md#e24; it reproduces the
      J_L+theta of Tables 4/5 for the combined-motion runs): the dissertation writes
      Newton's law in the ship frame with a1 = (x_s'', z_s'') unrotated (Eq. II.25), i.e.
      it takes the surge/heave states as components along the *pitching* ship's axes,
      while its IK (Appendix D) uses x_s', z_s' as inertial velocities.  Here: the jib
      tips still move with the inertial (x_s, z_s), but the payload responds to the ship
      acceleration R(theta_s) a1 instead of a1 -- an extra force
      mp (I - R(theta_s)) a1 on the payload (`ship_frame_acceleration`).  Physically, the
      IK then compensates a ship velocity that differs from the one the payload responds
      to by about theta_s x v (v the surge/heave velocity: up to 0.09 m/s for 5 deg of
      pitch and 1 m/s), so the payload moves although the IK is exact.  The payload state
      stays the inertial P1 + R(theta_s) P8/1 that the IK measures (the listing's IK reads
      the plant's own ship-relative state); the dissertation's *reported* inertial
      position R(theta_s) (P1 + P8/1) is formed by the metric
      (`dualcrane.core.metrics.dissertation_position`).  Without pitch, or without surge
      and heave, the two conventions give identical results bit for bit.
    """

    geom: CraneGeometry = CraneGeometry()
    c_x: float = 0.0
    c_z: float = 0.0
    c_theta: float = 0.0
    Ib1: float = IB_PAPER
    Ib2: float = IB_PAPER
    ship_translation_frame: str = "inertial"
    cable_model: str = "error"
    cable_restitution: float = 0.0

    def __post_init__(self):
        for name in ("c_x", "c_z", "c_theta", "Ib1", "Ib2"):
            check_nonnegative(name, getattr(self, name))
        if self.ship_translation_frame not in SHIP_TRANSLATION_FRAMES:
            raise ParameterError(f"ship_translation_frame={self.ship_translation_frame!r} is not "
                                 + " or ".join(repr(f) for f in SHIP_TRANSLATION_FRAMES))
        if self.cable_model not in CABLE_MODELS:
            raise ParameterError(f"cable_model={self.cable_model!r} is not "
                                 + " or ".join(repr(f) for f in CABLE_MODELS))
        e = check_nonnegative("cable_restitution", self.cable_restitution)
        if e > 1.0:
            raise ParameterError(f"parameter cable_restitution={self.cable_restitution!r} must be <= 1")


def ship_frame_acceleration(ship):
    """The extra payload acceleration (I - R(theta_s)) a1 of ship_translation_frame = "ship"
    (m/s^2, inertial x and z): the payload responds to R(theta_s) a1, a1 = (x_s'', z_s''),
    while the jib tips move with a1.  Exactly (0, 0) when theta_s = 0 or a1 = 0."""
    c, s = math.cos(ship.theta), math.sin(ship.theta)
    ax, az = ship.x_ddot, ship.z_ddot
    # R(theta) (x, z) = (c x + s z, -s x + c z), the ship-to-inertial rotation of tip_kinematics
    return ax - (c * ax + s * az), az - (-s * ax + c * az)


def tip_kinematics(geom: CraneGeometry, ship, crane):
    """Inertial position, velocity and acceleration of the jib tips 4 and 5.

    ship: a ShipState; crane: (b1, b1d, b1dd, b2, b2d, b2dd, L1, L1d, L1dd, L2, L2d, L2dd).
    Returns ((p4x, p4z, v4x, v4z, a4x, a4z), (p5x, ...)) in m, m/s, m/s^2.
    """
    b1, b1d, b1dd, b2, b2d, b2dd = crane[:6]
    th, thd, thdd = ship.theta, ship.theta_dot, ship.theta_ddot
    c, s = math.cos(th), math.sin(th)
    out = []
    for hx, Lb, b, bd, bdd, sign in ((geom.ds1, geom.Lb1, b1, b1d, b1dd, -1.0),
                                     (-geom.ds2, geom.Lb2, b2, b2d, b2dd, 1.0)):
        cb, sb = math.cos(b), math.sin(b)
        # ship-frame tip: (hx + sign Lb cos b, -Lb sin b) and its derivatives
        px, pz = hx + sign * Lb * cb, -Lb * sb
        vx, vz = -sign * Lb * sb * bd, -Lb * cb * bd
        ax = -sign * Lb * (sb * bdd + cb * bd * bd)
        az = -Lb * (cb * bdd - sb * bd * bd)
        # d/dt R(th) p = R(th) (thd S p + p'), S(x, z) = (z, -x)
        wx, wz = thd * pz + vx, -thd * px + vz
        qx = thdd * pz - thd * thd * px + 2.0 * thd * vz + ax
        qz = -thdd * px - thd * thd * pz - 2.0 * thd * vx + az
        out.append((ship.x + px * c + pz * s, ship.z - px * s + pz * c,
                    ship.x_dot + wx * c + wz * s, ship.z_dot - wx * s + wz * c,
                    ship.x_ddot + qx * c + qz * s, ship.z_ddot - qx * s + qz * c))
    return out[0], out[1]


def _ends(geom: CraneGeometry, theta_p: float):
    """Payload end offsets e_i (from the centre of mass) and G_i = de_i/dtheta_p."""
    c, s = math.cos(theta_p), math.sin(theta_p)
    return ((geom.dp1 * c, -geom.dp1 * s, -geom.dp1 * s, -geom.dp1 * c),
            (-geom.dp2 * c, geom.dp2 * s, geom.dp2 * s, geom.dp2 * c))


def _solve_terms(params: PlantParams, y, ship, crane):
    """The pieces of Eq. II.25 that every active set shares: the constraint rows k_i, their
    right-hand sides, |r_i|, the applied forces (fx, fz, ft) and M^-1."""
    geom = params.geom
    x8, z8, th, xd, zd, thd = y
    tips = tip_kinematics(geom, ship, crane)
    ends = _ends(geom, th)
    mp, Jp = geom.mp, geom.Jp
    k, rhs, rn = [], [], []
    for i in range(2):
        px, pz, vx, vz, ax, az = tips[i]
        ex, ez, gx, gz = ends[i]
        L, Ld, Ldd = crane[6 + 3 * i: 9 + 3 * i]
        rx, rz = px - x8 - ex, pz - z8 - ez
        rdx, rdz = vx - xd - gx * thd, vz - zd - gz * thd
        # centripetal acceleration of the payload end: -thd^2 e
        cx, cz = -thd * thd * ex, -thd * thd * ez
        k.append((rx, rz, rx * gx + rz * gz))
        rhs.append(rx * (ax - cx) + rz * (az - cz) + rdx * rdx + rdz * rdz - Ld * Ld - L * Ldd)
        rn.append(math.hypot(rx, rz))
    fx = -params.c_x * xd
    fz = mp * geom.g - params.c_z * zd
    ft = -params.c_theta * thd
    if params.ship_translation_frame == "ship":
        dax, daz = ship_frame_acceleration(ship)
        if dax != 0.0 or daz != 0.0:  # an exact zero is skipped: no signed-zero differences
            fx += mp * dax
            fz += mp * daz
    minv = (1.0 / mp, 1.0 / mp, 1.0 / Jp)
    return k, rhs, rn, fx, fz, ft, minv


def solve(params: PlantParams, y, ship, crane):
    """The 5x5 solve of Eq. II.25: returns (x8'', z8'', theta_p'', F1, F2).

    y = (x8, z8, theta_p, x8', z8', theta_p') inertial (m, rad, m/s, rad/s).
    """
    k, rhs, rn, fx, fz, ft, minv = _solve_terms(params, y, ship, crane)
    k1, k2 = k
    a11 = k1[0] * k1[0] * minv[0] + k1[1] * k1[1] * minv[1] + k1[2] * k1[2] * minv[2]
    a12 = k1[0] * k2[0] * minv[0] + k1[1] * k2[1] * minv[1] + k1[2] * k2[2] * minv[2]
    a22 = k2[0] * k2[0] * minv[0] + k2[1] * k2[1] * minv[1] + k2[2] * k2[2] * minv[2]
    b1 = rhs[0] - (k1[0] * fx * minv[0] + k1[1] * fz * minv[1] + k1[2] * ft * minv[2])
    b2 = rhs[1] - (k2[0] * fx * minv[0] + k2[1] * fz * minv[1] + k2[2] * ft * minv[2])
    det = a11 * a22 - a12 * a12
    lam1 = (a22 * b1 - a12 * b2) / det
    lam2 = (a11 * b2 - a12 * b1) / det
    xdd = (fx + lam1 * k1[0] + lam2 * k2[0]) * minv[0]
    zdd = (fz + lam1 * k1[1] + lam2 * k2[1]) * minv[1]
    thdd = (ft + lam1 * k1[2] + lam2 * k2[2]) * minv[2]
    return xdd, zdd, thdd, lam1 * rn[0], lam2 * rn[1]


def derivatives(params: PlantParams, y, ship, crane):
    """State derivative of y = (x8, z8, theta_p, x8', z8', theta_p')."""
    xdd, zdd, thdd, _, _ = solve(params, y, ship, crane)
    return (y[3], y[4], y[5], xdd, zdd, thdd)


def solve_active(params: PlantParams, y, ship, crane, engaged):
    """Eq. II.25 with only the engaged cables (unilateral mode): (x8'', z8'', theta_p'', F1,
    F2), F = 0 on a slack cable.  Both engaged: exactly `solve`; one: the 1x1 Schur
    complement a_ii lambda_i = b_i; none: free flight M q'' = f.  The tension of an engaged
    cable may come out negative: that is the slackening event the integrator looks for."""
    if engaged[0] and engaged[1]:
        return solve(params, y, ship, crane)
    k, rhs, rn, fx, fz, ft, minv = _solve_terms(params, y, ship, crane)
    F1 = F2 = 0.0
    if engaged[0] or engaged[1]:
        i = 0 if engaged[0] else 1
        ki = k[i]
        a = ki[0] * ki[0] * minv[0] + ki[1] * ki[1] * minv[1] + ki[2] * ki[2] * minv[2]
        b = rhs[i] - (ki[0] * fx * minv[0] + ki[1] * fz * minv[1] + ki[2] * ft * minv[2])
        lam = b / a
        fx, fz, ft = fx + lam * ki[0], fz + lam * ki[1], ft + lam * ki[2]
        if i == 0:
            F1 = lam * rn[0]
        else:
            F2 = lam * rn[1]
    return fx * minv[0], fz * minv[1], ft * minv[2], F1, F2


def derivatives_active(params: PlantParams, y, ship, crane, engaged):
    """State derivative with only the engaged cables (`solve_active`)."""
    xdd, zdd, thdd, _, _ = solve_active(params, y, ship, crane, engaged)
    return (y[3], y[4], y[5], xdd, zdd, thdd)


def tension_lcp(params: PlantParams, y, ship, crane, candidates):
    """The engaged set among ``candidates`` (cables at their length and moving with it): the
    contact problem tension_i >= 0, gap acceleration g_i'' <= 0, tension_i g_i'' = 0, solved
    by enumeration (both, cable 1, cable 2, none; A = K M^-1 K^T is positive definite, so
    exactly one set fits).  At contact g_i'' has the sign of phi_i'' = rhs_i - k_i . q''
    (phi_i = (|r_i|^2 - Lh_i^2) / 2, Eq. II.23/II.24).  Returns an (engaged1, engaged2) tuple."""
    cand = (bool(candidates[0]), bool(candidates[1]))
    if not (cand[0] or cand[1]):
        return (False, False)
    k, rhs = _solve_terms(params, y, ship, crane)[:2]
    subsets = [s for s in ((True, True), (True, False), (False, True), (False, False))
               if (cand[0] or not s[0]) and (cand[1] or not s[1])]
    for sub in subsets:
        acc = solve_active(params, y, ship, crane, sub)
        F = (acc[3], acc[4])
        if any(sub[i] and F[i] < 0.0 for i in range(2)):
            continue
        if any(cand[i] and not sub[i] and rhs[i] - (k[i][0] * acc[0] + k[i][1] * acc[1] + k[i][2] * acc[2]) > 0.0
               for i in range(2)):
            continue
        return sub
    return (False, False)  # not reached for a positive definite A


def gaps(geom: CraneGeometry, y, ship, crane):
    """Unilateral mode: per cable (g_i, w_i, G_i, c_i): the gap g_i = |r_i| - Lh_i (m; < 0
    while slack), its rate w_i = g_i' = G_i . q' + c_i (m/s; > 0: stretching), the gradient
    G_i = dg_i/dq (the rows of `project`) and c_i = u_i . v_tip,i - Lh_i' (m/s), the rate the
    moving tip and hoist give the gap (u_i = r_i / |r_i| from the payload end to the tip)."""
    tips = tip_kinematics(geom, ship, crane)
    ends = _ends(geom, y[2])
    out = []
    for i in range(2):
        ex, ez, gx, gz = ends[i]
        rx, rz = tips[i][0] - y[0] - ex, tips[i][1] - y[1] - ez
        n = math.hypot(rx, rz)
        G = (-rx / n, -rz / n, -(rx * gx + rz * gz) / n)
        c = rx / n * tips[i][2] + rz / n * tips[i][3] - crane[7 + 3 * i]
        w = G[0] * y[3] + G[1] * y[4] + G[2] * y[5] + c
        out.append((n - crane[6 + 3 * i], w, G, c))
    return out


def snap_impulse(geom: CraneGeometry, y, ship, crane, members, target):
    """The snap (unilateral mode): cable impulses P_i >= 0 (N s) on the cables ``members``
    (the re-engaging ones and those already taut) that take their gap rates w_i to at most
    ``target[i]`` (-e w_i for a snapping cable, 0 for a taut one): the impulse problem
    P >= 0, A P >= d = w - target, P . (A P - d) = 0 with A = G M^-1 G^T (the inverse
    effective mass), enumerated.  The payload velocity jumps by q'+ = q'- - M^-1 G^T P.
    Returns (y+, P, w-, w+)."""
    gp = gaps(geom, y, ship, crane)
    minv = (1.0 / geom.mp, 1.0 / geom.mp, 1.0 / geom.Jp)
    G = (gp[0][2], gp[1][2])
    w = (gp[0][1], gp[1][1])
    A = [[G[i][0] * G[j][0] * minv[0] + G[i][1] * G[j][1] * minv[1] + G[i][2] * G[j][2] * minv[2]
          for j in range(2)] for i in range(2)]
    d = (w[0] - target[0], w[1] - target[1])
    P = (0.0, 0.0)
    if members[0] and members[1]:
        det = A[0][0] * A[1][1] - A[0][1] * A[0][1]
        p1 = (A[1][1] * d[0] - A[0][1] * d[1]) / det
        p2 = (A[0][0] * d[1] - A[0][1] * d[0]) / det
        if p1 >= 0.0 and p2 >= 0.0:
            P = (p1, p2)
        else:
            p1 = d[0] / A[0][0]
            p2 = d[1] / A[1][1]
            if p1 > 0.0 and A[1][0] * p1 - d[1] >= 0.0:
                P = (p1, 0.0)
            elif p2 > 0.0 and A[0][1] * p2 - d[0] >= 0.0:
                P = (0.0, p2)
    else:
        i = 0 if members[0] else 1
        p = d[i] / A[i][i]
        if p > 0.0:
            P = (p, 0.0) if i == 0 else (0.0, p)
    dv = [-(G[0][j] * P[0] + G[1][j] * P[1]) * minv[j] for j in range(3)]
    y_new = (y[0], y[1], y[2], y[3] + dv[0], y[4] + dv[1], y[5] + dv[2])
    w_new = (w[0] - (A[0][0] * P[0] + A[0][1] * P[1]), w[1] - (A[1][0] * P[0] + A[1][1] * P[1]))
    return y_new, P, w, w_new


def constraint_residuals(geom: CraneGeometry, y, ship, crane):
    """(|P4/6| - Lh1, |P5/7| - Lh2) in m."""
    tips = tip_kinematics(geom, ship, crane)
    ends = _ends(geom, y[2])
    out = []
    for i in range(2):
        out.append(math.hypot(tips[i][0] - y[0] - ends[i][0], tips[i][1] - y[1] - ends[i][1]) - crane[6 + 3 * i])
    return tuple(out)


def project(geom: CraneGeometry, y, ship, crane, tol: float = 1e-13, max_iter: int = 6):
    """Project the payload state onto the cable-length constraints and their time
    derivatives (mass-weighted least change); returns the corrected 6-tuple."""
    x8, z8, th, xd, zd, thd = y
    tips = tip_kinematics(geom, ship, crane)
    minv = (1.0 / geom.mp, 1.0 / geom.mp, 1.0 / geom.Jp)
    L = (crane[6], crane[9])
    Ld = (crane[7], crane[10])

    def rows(x8, z8, th):
        ends = _ends(geom, th)
        g, phi, rvec = [], [], []
        for i in range(2):
            ex, ez, gx, gz = ends[i]
            rx, rz = tips[i][0] - x8 - ex, tips[i][1] - z8 - ez
            n = math.hypot(rx, rz)
            g.append((-rx / n, -rz / n, -(rx * gx + rz * gz) / n))
            phi.append(n - L[i])
            rvec.append((rx / n, rz / n))
        return g, phi, rvec

    def correction(g, res):
        a11 = sum(g[0][j] * g[0][j] * minv[j] for j in range(3))
        a12 = sum(g[0][j] * g[1][j] * minv[j] for j in range(3))
        a22 = sum(g[1][j] * g[1][j] * minv[j] for j in range(3))
        det = a11 * a22 - a12 * a12
        m1 = (a22 * res[0] - a12 * res[1]) / det
        m2 = (a11 * res[1] - a12 * res[0]) / det
        return [-(g[0][j] * m1 + g[1][j] * m2) * minv[j] for j in range(3)]

    for _ in range(max_iter):
        g, phi, _ = rows(x8, z8, th)
        if max(abs(phi[0]), abs(phi[1])) <= tol:
            break
        dq = correction(g, phi)
        x8, z8, th = x8 + dq[0], z8 + dq[1], th + dq[2]
    g, phi, u = rows(x8, z8, th)
    # velocity constraint: g_i . v + u_i . v_tip,i = Lh_i'
    vres = [g[i][0] * xd + g[i][1] * zd + g[i][2] * thd + u[i][0] * tips[i][2] + u[i][1] * tips[i][3] - Ld[i]
            for i in range(2)]
    dv = correction(g, vres)
    return (x8, z8, th, xd + dv[0], zd + dv[1], thd + dv[2])


def _project_sets(geom: CraneGeometry, y, ship, crane, pos, vel, tol: float, max_iter: int):
    """`project_active` with the positions of the cables ``pos`` put on their lengths and the
    velocities of the cables ``vel`` (a subset) on their length rates: the same mass-weighted
    least change, with the rows of the selected cables (1 or 2)."""
    x8, z8, th, xd, zd, thd = y
    tips = tip_kinematics(geom, ship, crane)
    minv = (1.0 / geom.mp, 1.0 / geom.mp, 1.0 / geom.Jp)

    def rows(sel, x8, z8, th):
        ends = _ends(geom, th)
        out = []
        for i in sel:
            ex, ez, gx, gz = ends[i]
            rx, rz = tips[i][0] - x8 - ex, tips[i][1] - z8 - ez
            n = math.hypot(rx, rz)
            out.append(((-rx / n, -rz / n, -(rx * gx + rz * gz) / n), n - crane[6 + 3 * i], (rx / n, rz / n)))
        return out

    def correction(g, res):
        if len(g) == 1:
            a = g[0][0] * g[0][0] * minv[0] + g[0][1] * g[0][1] * minv[1] + g[0][2] * g[0][2] * minv[2]
            m = res[0] / a
            return [-(g[0][j] * m) * minv[j] for j in range(3)]
        a11 = g[0][0] * g[0][0] * minv[0] + g[0][1] * g[0][1] * minv[1] + g[0][2] * g[0][2] * minv[2]
        a12 = g[0][0] * g[1][0] * minv[0] + g[0][1] * g[1][1] * minv[1] + g[0][2] * g[1][2] * minv[2]
        a22 = g[1][0] * g[1][0] * minv[0] + g[1][1] * g[1][1] * minv[1] + g[1][2] * g[1][2] * minv[2]
        det = a11 * a22 - a12 * a12
        m1 = (a22 * res[0] - a12 * res[1]) / det
        m2 = (a11 * res[1] - a12 * res[0]) / det
        return [-(g[0][j] * m1 + g[1][j] * m2) * minv[j] for j in range(3)]

    sel_p = [i for i in range(2) if pos[i]]
    sel_v = [i for i in range(2) if vel[i]]
    if sel_p:
        for _ in range(max_iter):
            r = rows(sel_p, x8, z8, th)
            if max(abs(q[1]) for q in r) <= tol:
                break
            dq = correction([q[0] for q in r], [q[1] for q in r])
            x8, z8, th = x8 + dq[0], z8 + dq[1], th + dq[2]
    if sel_v:
        r = rows(sel_v, x8, z8, th)
        vres = [q[0][0] * xd + q[0][1] * zd + q[0][2] * thd + q[2][0] * tips[i][2] + q[2][1] * tips[i][3]
                - crane[7 + 3 * i] for q, i in zip(r, sel_v)]
        dv = correction([q[0] for q in r], vres)
        xd, zd, thd = xd + dv[0], zd + dv[1], thd + dv[2]
    return (x8, z8, th, xd, zd, thd)


def project_active(geom: CraneGeometry, y, ship, crane, engaged, tol: float = 1e-13, max_iter: int = 6,
                   positions=None):
    """`project` onto the constraints of the engaged cables only (unilateral mode): both ->
    `project`, one -> the same mass-weighted Newton iteration on its one row, none -> y.
    ``positions`` (a superset of ``engaged``): also put these cables' positions on their
    lengths, leaving their velocities (`_project_sets`)."""
    if positions is not None and (bool(positions[0]) and not engaged[0] or bool(positions[1]) and not engaged[1]):
        return _project_sets(geom, y, ship, crane, (bool(positions[0]) or bool(engaged[0]),
                                                    bool(positions[1]) or bool(engaged[1])), engaged, tol, max_iter)
    if engaged[0] and engaged[1]:
        return project(geom, y, ship, crane, tol, max_iter)
    if not (engaged[0] or engaged[1]):
        return tuple(y)
    i = 0 if engaged[0] else 1
    x8, z8, th, xd, zd, thd = y
    tip = tip_kinematics(geom, ship, crane)[i]
    minv = (1.0 / geom.mp, 1.0 / geom.mp, 1.0 / geom.Jp)
    L, Ld = crane[6 + 3 * i], crane[7 + 3 * i]

    def row(x8, z8, th):
        ex, ez, gx, gz = _ends(geom, th)[i]
        rx, rz = tip[0] - x8 - ex, tip[1] - z8 - ez
        n = math.hypot(rx, rz)
        return (-rx / n, -rz / n, -(rx * gx + rz * gz) / n), n - L, (rx / n, rz / n)

    def correction(g, res):
        a = g[0] * g[0] * minv[0] + g[1] * g[1] * minv[1] + g[2] * g[2] * minv[2]
        m = res / a
        return [-(g[j] * m) * minv[j] for j in range(3)]

    for _ in range(max_iter):
        g, phi, _ = row(x8, z8, th)
        if abs(phi) <= tol:
            break
        dq = correction(g, phi)
        x8, z8, th = x8 + dq[0], z8 + dq[1], th + dq[2]
    g, phi, u = row(x8, z8, th)
    vres = g[0] * xd + g[1] * zd + g[2] * thd + u[0] * tip[2] + u[1] * tip[3] - Ld
    dv = correction(g, vres)
    return (x8, z8, th, xd + dv[0], zd + dv[1], thd + dv[2])


def outputs(params: PlantParams, y, ship, crane, engaged=(True, True)):
    """Derived quantities at one instant: a dict of SI values.

    F1, F2 (N); rho_I1, rho_I2 (rad); tau1, tau2 jib torques (N m, Eq. V.2 with the sign
    and inertia term of docs/errata.md#e9: Ib1 (beta1'' - theta_s''), Ib2 (beta2'' + theta_s''),
    crane 2 mirrored so both hold the jib up when positive); power (W, Eq. V.3);
    residual1, residual2 = |P4/6| - Lh1, |P5/7| - Lh2 (m); constraint_residual = the
    largest |residual| of the engaged cables (m; 0 with none); accelerations.  ``engaged``
    (unilateral mode): the taut cables; a slack one carries F = 0 and its residual is the
    (negative) gap.  In the unilateral mode the tensions and accelerations are those of the
    contact problem among the engaged cables at these inputs (`tension_lcp`): a taut cable
    whose tension would be negative here (the inputs at a communication point differ from
    the extrapolation the step integrated to; the next step lets it go slack at once) reads
    F = 0, never a negative tension.
    """
    geom = params.geom
    taut = engaged
    if params.cable_model == "unilateral" and (engaged[0] or engaged[1]):
        taut = tension_lcp(params, y, ship, crane, engaged)
    xdd, zdd, thdd, F1, F2 = solve_active(params, y, ship, crane, taut)
    tips = tip_kinematics(geom, ship, crane)
    ends = _ends(geom, y[2])
    r = [(tips[i][0] - y[0] - ends[i][0], tips[i][1] - y[1] - ends[i][1]) for i in range(2)]
    n = [math.hypot(*r[i]) for i in range(2)]
    rho1 = math.atan2(r[0][0], -r[0][1])
    rho2 = math.atan2(-r[1][0], -r[1][1])
    b1, b1d, b1dd, b2, b2d, b2dd, L1, L1d, _, L2, L2d, _ = crane
    th_s = ship.theta
    # unit jib vectors P^4/2, P^5/3 (inertial) and unit cable vectors P^6/4 = -r1/|r1|, P^7/5
    j1 = (-math.cos(b1 - th_s), -math.sin(b1 - th_s))
    j2 = (math.cos(b2 + th_s), -math.sin(b2 + th_s))
    c1 = (-r[0][0] / n[0], -r[0][1] / n[0])
    c2 = (-r[1][0] / n[1], -r[1][1] / n[1])
    cross1 = j1[1] * c1[0] - j1[0] * c1[1]
    cross2 = j2[1] * c2[0] - j2[0] * c2[1]
    tau1 = 0.5 * geom.Lb1 * F1 * cross1 + params.Ib1 * (b1dd - ship.theta_ddot)
    tau2 = -0.5 * geom.Lb2 * F2 * cross2 + params.Ib2 * (b2dd + ship.theta_ddot)
    power = tau1 * b1d + F1 * L1d + tau2 * b2d + F2 * L2d
    return {
        "F1": F1, "F2": F2, "rho_I1": rho1, "rho_I2": rho2, "tau1": tau1, "tau2": tau2,
        "power": power, "residual1": n[0] - L1, "residual2": n[1] - L2,
        "constraint_residual": max(abs(n[0] - L1) if engaged[0] else 0.0, abs(n[1] - L2) if engaged[1] else 0.0),
        "payload_x_ddot": xdd, "payload_z_ddot": zdd, "payload_theta_ddot": thdd,
    }


def energy(geom: CraneGeometry, y) -> float:
    """Kinetic plus potential energy of the payload (J), potential zero at z8 = 0 (z down)."""
    return (0.5 * geom.mp * (y[3] ** 2 + y[4] ** 2) + 0.5 * geom.Jp * y[5] ** 2
            - geom.mp * geom.g * y[1])


def taylor(x0: float, x0_dot: float, x0_ddot: float, tau: float):
    """Second-order extrapolation of a signal from its value, rate and acceleration."""
    return x0 + tau * (x0_dot + 0.5 * tau * x0_ddot), x0_dot + tau * x0_ddot, x0_ddot


class PlantSimulator:
    """The payload plant as a stepped subsystem (what the plant FMU wraps).

    ``step(t, h, ship, crane)`` integrates over [t, t + h] with the ship and crane inputs
    sampled at t and extrapolated inside the step by their own first and second
    derivatives (``extrapolation="taylor"``, exact for the second-order-hold of the
    actuator states) or held (``"hold"``), then projects onto the cable constraints.
    A slack cable raises SlackCableError naming the cable and the time (cable_model =
    "error"; "unilateral" lets it go slack and snap, see the module docstring); a
    non-finite input raises NonFiniteInputError; the state is then left as it was at the
    start of the step.

    Integrator: ``n_substeps`` classical fourth-order Runge-Kutta steps per macro step
    (`rk4_integrate`), in an operation order that the native plant FMU repeats
    (fmus/dualcrane_plant/native/plant_core.c, pc_step), so both flavours agree to the bit.
    Against the adaptive DOP853 at rtol = atol = 1e-10, one RK4 step per 0.01 s differs by
    3.8e-10 m in the payload's x8 over Run37's 100 s (0.36 m excursion; 2.6e-11 m with two
    substeps): far below the co-simulation's coupling error.  ``rtol``/``atol`` are kept
    for the FMU's parameter interface and not used.
    """

    def __init__(self, params: PlantParams, y0, *, rtol: float = 1e-10, atol: float = 1e-10,
                 extrapolation: str = "taylor", n_substeps: int = 1, record_events: bool = False):
        if extrapolation not in ("taylor", "hold"):
            raise ParameterError(f"extrapolation={extrapolation!r} is not 'taylor' or 'hold'")
        if not (isinstance(n_substeps, int) and not isinstance(n_substeps, bool) and n_substeps >= 1):
            raise ParameterError(f"n_substeps={n_substeps!r} is not an integer >= 1")
        self.params = params
        self.y = tuple(float(v) for v in y0)
        self.rtol, self.atol = rtol, atol
        self.extrapolation = extrapolation
        self.n_substeps = n_substeps
        #: unilateral mode: which cables are taut (the error mode keeps both)
        self.engaged = (True, True)
        #: unilateral mode: the largest snap impulse so far (N s) and it over its substep (N)
        self.peak_snap_impulse = 0.0
        self.peak_snap_tension = 0.0
        #: the constraint drift: the largest |cable-length residual| of the taut cables at the
        #: end of the last step, against the inputs it integrated to (m; set by
        #: `initial_engagement` for the initial state)
        self.constraint_residual = 0.0
        #: unilateral mode, diagnostics: with ``record_events`` every event is appended to
        #: ``events`` as a dict (see `_apply_events`)
        self.record_events = record_events
        self.events = []

    def inputs_at(self, ship0, crane0, tau):
        """Ship state and crane tuple at tau seconds into a step that started from the
        sampled (ship0, crane0), by the chosen extrapolation."""
        if self.extrapolation == "hold":
            return ship0, tuple(crane0)
        sx = taylor(ship0.x, ship0.x_dot, ship0.x_ddot, tau)
        sz = taylor(ship0.z, ship0.z_dot, ship0.z_ddot, tau)
        st = taylor(ship0.theta, ship0.theta_dot, ship0.theta_ddot, tau)
        sh = ShipState(*sx, *sz, *st)
        cr = []
        for j in range(4):
            cr.extend(taylor(*crane0[3 * j: 3 * j + 3], tau))
        return sh, tuple(cr)

    def rk4_integrate(self, y, h: float, ship0, crane0):
        """The state after h seconds (before the projection): ``n_substeps`` RK4 steps of
        hs = h / n, k1..k4 at tau, tau + hs/2, tau + hs/2, tau + hs, and
        y + (hs / 6) (((k1 + 2 k2) + 2 k3) + k4), elementwise in this order."""
        params = self.params
        n = self.n_substeps
        hs = h / n
        half = 0.5 * hs
        sixth = hs / 6.0
        y = tuple(float(v) for v in y)

        def f(tau, yy):
            sh, cr = self.inputs_at(ship0, crane0, tau)
            return derivatives(params, yy, sh, cr)

        for j in range(n):
            tau = j * hs
            k1 = f(tau, y)
            k2 = f(tau + half, tuple(y[i] + half * k1[i] for i in range(6)))
            k3 = f(tau + half, tuple(y[i] + half * k2[i] for i in range(6)))
            k4 = f(tau + hs, tuple(y[i] + hs * k3[i] for i in range(6)))
            y = tuple(y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(6))
        return y

    # --- unilateral cables -----------------------------------------------------------------
    def initial_engagement(self, ship, crane):
        """Unilateral mode: the taut cables of the initial state: `tension_lcp` among the
        cables at their length (gap > -SIMULTANEOUS_GAP) that are not slackening (gap rate >
        -REST_VELOCITY); sets and returns ``engaged``."""
        if self.params.cable_model == "unilateral":
            gp = gaps(self.params.geom, self.y, ship, crane)
            cand = tuple(gp[i][0] > -SIMULTANEOUS_GAP and gp[i][1] > -REST_VELOCITY for i in range(2))
            self.engaged = tension_lcp(self.params, self.y, ship, crane, cand)
        self.constraint_residual = self._residual(self.y, ship, crane, self.engaged)
        return self.engaged

    def _residual(self, y, ship, crane, engaged):
        r = constraint_residuals(self.params.geom, y, ship, crane)
        return max(abs(r[0]) if engaged[0] else 0.0, abs(r[1]) if engaged[1] else 0.0)

    def rk4_substep(self, y, tau: float, hs: float, ship0, crane0, engaged):
        """One classical RK4 step of length hs from tau seconds into the macro step with the
        cables ``engaged`` (the operation order of `rk4_integrate`)."""
        params = self.params
        half = 0.5 * hs
        sixth = hs / 6.0

        def f(tt, yy):
            sh, cr = self.inputs_at(ship0, crane0, tt)
            return derivatives_active(params, yy, sh, cr, engaged)

        k1 = f(tau, y)
        k2 = f(tau + half, tuple(y[i] + half * k1[i] for i in range(6)))
        k3 = f(tau + half, tuple(y[i] + half * k2[i] for i in range(6)))
        k4 = f(tau + hs, tuple(y[i] + hs * k3[i] for i in range(6)))
        return tuple(y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(6))

    def _event(self, y, tau: float, ship0, crane0, engaged) -> bool:
        """True if, at tau seconds into the step, a taut cable's tension is < 0 or a slack
        cable's gap is > GAP_TOL."""
        sh, cr = self.inputs_at(ship0, crane0, tau)
        if engaged[0] or engaged[1]:
            o = solve_active(self.params, y, sh, cr, engaged)
            if (engaged[0] and o[3] < 0.0) or (engaged[1] and o[4] < 0.0):
                return True
        if not (engaged[0] and engaged[1]):
            gp = gaps(self.params.geom, y, sh, cr)
            if (not engaged[0] and gp[0][0] > GAP_TOL) or (not engaged[1] and gp[1][0] > GAP_TOL):
                return True
        return False

    def _apply_events(self, y, t_event: float, tau: float, ship0, crane0, engaged, fix_positions=False):
        """The events at tau seconds into the step (state y, just past them): the snap of the
        re-engaging cables (`snap_impulse`, restitution e: targets -e w_i, or 0 when e w_i <
        REST_VELOCITY), then the taut set by `tension_lcp` among the cables at their length
        (the taut ones, those that snapped plastically, and a taut one the impulse left at
        rest), then `project_active` onto the lengths of those candidates.  Returns (y,
        engaged, largest impulse)."""
        params = self.params
        geom = params.geom
        e = params.cable_restitution
        sh, cr = self.inputs_at(ship0, crane0, tau)
        gp = gaps(geom, y, sh, cr)
        snap = tuple((not engaged[i]) and (gp[i][0] > GAP_TOL or (gp[i][0] > -SIMULTANEOUS_GAP and gp[i][1] > 0.0))
                     for i in range(2))
        P, w0, w1 = (0.0, 0.0), (gp[0][1], gp[1][1]), (gp[0][1], gp[1][1])
        target = (0.0, 0.0)
        E0, y_before = energy(geom, y), y
        if snap[0] or snap[1]:
            members = (snap[0] or engaged[0], snap[1] or engaged[1])
            target = tuple(-e * w0[i] if snap[i] and e * w0[i] >= REST_VELOCITY else 0.0 for i in range(2))
            y, P, w0, w1 = snap_impulse(geom, y, sh, cr, members, target)
            cand = tuple(members[i] and target[i] == 0.0 and w1[i] > -REST_VELOCITY for i in range(2))
        else:
            cand = engaged
        E1 = energy(geom, y)
        new = tension_lcp(params, y, sh, cr, cand)
        # onto the lengths (positions and rates) of the cables at contact: the taut ones and
        # those the contact problem lets go slack at rest; and the positions of the cables
        # left beyond their lengths by more than SIMULTANEOUS_GAP (with fix_positions, at
        # the start of a step: by any amount), which would fire again at once.  They come
        # from the inputs' jump at a communication point (the new samples against the
        # extrapolation the last step integrated to): a slack cable found beyond its
        # length, or a taut one that carried the jump until the projection at the step's
        # end and is let go by a snap of the other.  The bisection's own overshoot, w x
        # EVENT_TIME_TOL, stays below SIMULTANEOUS_GAP and is left (no energy is moved).
        gp1 = gaps(geom, y, sh, cr)
        lim = 0.0 if fix_positions else SIMULTANEOUS_GAP
        y = project_active(geom, y, sh, cr, cand, positions=(gp1[0][0] > lim, gp1[1][0] > lim))
        if self.record_events:
            self.events.append({
                "time": t_event, "y_before": y_before, "engaged_before": engaged, "engaged_after": new, "snap": snap,
                "impulse": P, "w_before": w0, "w_after": w1, "target": target,
                "tip_rate": (gp[0][3], gp[1][3]), "energy_before": E0, "energy_after_impulse": E1,
                # energy the impulse removes from the motion relative to the tips, sum P_i (w-_i + w+_i) / 2
                "loss": 0.5 * (P[0] * (w0[0] + w1[0]) + P[1] * (w0[1] + w1[1])),
                # work of the moving tips and hoists on the payload during the impulse, sum P_i c_i
                "tip_work": P[0] * gp[0][3] + P[1] * gp[1][3]})
        return y, new, max(P[0], P[1])

    def _integrate_unilateral(self, t: float, h: float, ship0, crane0):
        """``n_substeps`` RK4 substeps with the taut set fixed inside each; after a substep,
        an event (`_event`) is located by bisection on the substep length to EVENT_TIME_TOL,
        the substep is redone up to it, the events applied (`_apply_events`) and the rest of
        the substep integrated.  Returns (y before the final projection, engaged, peak
        impulse, peak snap tension = impulse / substep length)."""
        n = self.n_substeps
        hs = h / n
        y = tuple(float(v) for v in self.y)
        engaged = self.engaged
        peak_P, peak_F = self.peak_snap_impulse, self.peak_snap_tension
        if not (engaged[0] and engaged[1]):
            # a slack cable beyond its length with the new inputs (their jump at t): the event now
            sh, cr = self.inputs_at(ship0, crane0, 0.0)
            gp = gaps(self.params.geom, y, sh, cr)
            if (not engaged[0] and gp[0][0] > GAP_TOL) or (not engaged[1] and gp[1][0] > GAP_TOL):
                y, engaged, P = self._apply_events(y, t, 0.0, ship0, crane0, engaged, fix_positions=True)
                if P > peak_P:
                    peak_P = P
                if P / hs > peak_F:
                    peak_F = P / hs
        for j in range(n):
            tau, rem, count = j * hs, hs, 0
            end = (j + 1) * hs
            while True:
                y1 = self.rk4_substep(y, tau, rem, ship0, crane0, engaged)
                if not self._event(y1, tau + rem, ship0, crane0, engaged):
                    y = y1
                    break
                count += 1
                if count > MAX_EVENTS:
                    raise SimulationError(f"plant: more than {MAX_EVENTS} cable events in one substep at "
                                          f"t={t + tau:.6f} s (cables chattering); a smaller step may do", t)
                lo, hi = 0.0, rem
                while hi - lo > EVENT_TIME_TOL:
                    mid = lo + 0.5 * (hi - lo)
                    if self._event(self.rk4_substep(y, tau, mid, ship0, crane0, engaged), tau + mid, ship0, crane0,
                                   engaged):
                        hi = mid
                    else:
                        lo = mid
                y = self.rk4_substep(y, tau, hi, ship0, crane0, engaged)
                tau = tau + hi
                y, engaged, P = self._apply_events(y, t + tau, tau, ship0, crane0, engaged)
                if P > peak_P:
                    peak_P = P
                if P / hs > peak_F:
                    peak_F = P / hs
                rem = end - tau
                if not rem > 0.0:
                    break
        return y, engaged, peak_P, peak_F

    def step(self, t: float, h: float, ship0, crane0):
        vals = (ship0.x, ship0.x_dot, ship0.x_ddot, ship0.z, ship0.z_dot, ship0.z_ddot,
                ship0.theta, ship0.theta_dot, ship0.theta_ddot) + tuple(crane0)
        if not all(math.isfinite(v) for v in vals):
            raise NonFiniteInputError(f"plant: non-finite input at t={t:.6f} s", t)
        params = self.params
        if params.cable_model == "unilateral":
            n_events = len(self.events)
            try:
                y_end, engaged, peak_P, peak_F = self._integrate_unilateral(t, h, ship0, crane0)
                sh, cr = self.inputs_at(ship0, crane0, h)
                y_new = project_active(params.geom, y_end, sh, cr, engaged)
            except BaseException:  # the state stays that of the step's start, events too
                del self.events[n_events:]
                raise
            if not all(math.isfinite(v) for v in y_new):
                del self.events[n_events:]
                raise SimulationError(f"plant state became non-finite at t={t + h:.6f} s", t + h)
            res = self._residual(y_new, sh, cr, engaged)
            self.y, self.engaged = y_new, engaged
            self.peak_snap_impulse, self.peak_snap_tension = peak_P, peak_F
            self.constraint_residual = res
            return y_new
        y_end = self.rk4_integrate(self.y, h, ship0, crane0)
        sh, cr = self.inputs_at(ship0, crane0, h)
        y_new = project(params.geom, y_end, sh, cr)
        if not all(math.isfinite(v) for v in y_new):
            raise SimulationError(f"plant state became non-finite at t={t + h:.6f} s", t + h)
        o = outputs(params, y_new, sh, cr)
        for i, key in ((1, "F1"), (2, "F2")):
            if o[key] <= 0.0:
                raise SlackCableError(i, t + h, o[key])
        self.y = y_new
        self.constraint_residual = o["constraint_residual"]
        return y_new

    def get_state(self):
        return tuple(self.y)

    def set_state(self, y) -> None:
        self.y = tuple(float(v) for v in y)
