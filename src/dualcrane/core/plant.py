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

    def __post_init__(self):
        for name in ("c_x", "c_z", "c_theta", "Ib1", "Ib2"):
            check_nonnegative(name, getattr(self, name))
        if self.ship_translation_frame not in SHIP_TRANSLATION_FRAMES:
            raise ParameterError(f"ship_translation_frame={self.ship_translation_frame!r} is not "
                                 + " or ".join(repr(f) for f in SHIP_TRANSLATION_FRAMES))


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


def solve(params: PlantParams, y, ship, crane):
    """The 5x5 solve of Eq. II.25: returns (x8'', z8'', theta_p'', F1, F2).

    y = (x8, z8, theta_p, x8', z8', theta_p') inertial (m, rad, m/s, rad/s).
    """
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


def outputs(params: PlantParams, y, ship, crane):
    """Derived quantities at one instant: a dict of SI values.

    F1, F2 (N); rho_I1, rho_I2 (rad); tau1, tau2 jib torques (N m, Eq. V.2 with the sign
    and inertia term of docs/errata.md#e9: Ib1 (beta1'' - theta_s''), Ib2 (beta2'' + theta_s''),
    crane 2 mirrored so both hold the jib up when positive); power (W, Eq. V.3);
    residual1, residual2 = |P4/6| - Lh1, |P5/7| - Lh2 (m); accelerations.
    """
    geom = params.geom
    xdd, zdd, thdd, F1, F2 = solve(params, y, ship, crane)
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
    A slack cable raises SlackCableError naming the cable and the time; a non-finite input
    raises NonFiniteInputError; the state is then left as it was at the start of the step.

    Integrator: ``n_substeps`` classical fourth-order Runge-Kutta steps per macro step
    (`rk4_integrate`), in an operation order that the native plant FMU repeats
    (fmus/dualcrane_plant/native/plant_core.c, pc_step), so both flavours agree to the bit.
    Against the adaptive DOP853 at rtol = atol = 1e-10, one RK4 step per 0.01 s differs by
    3.8e-10 m in the payload's x8 over Run37's 100 s (0.36 m excursion; 2.6e-11 m with two
    substeps): far below the co-simulation's coupling error.  ``rtol``/``atol`` are kept
    for the FMU's parameter interface and not used.
    """

    def __init__(self, params: PlantParams, y0, *, rtol: float = 1e-10, atol: float = 1e-10,
                 extrapolation: str = "taylor", n_substeps: int = 1):
        if extrapolation not in ("taylor", "hold"):
            raise ParameterError(f"extrapolation={extrapolation!r} is not 'taylor' or 'hold'")
        if not (isinstance(n_substeps, int) and not isinstance(n_substeps, bool) and n_substeps >= 1):
            raise ParameterError(f"n_substeps={n_substeps!r} is not an integer >= 1")
        self.params = params
        self.y = tuple(float(v) for v in y0)
        self.rtol, self.atol = rtol, atol
        self.extrapolation = extrapolation
        self.n_substeps = n_substeps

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

    def step(self, t: float, h: float, ship0, crane0):
        vals = (ship0.x, ship0.x_dot, ship0.x_ddot, ship0.z, ship0.z_dot, ship0.z_ddot,
                ship0.theta, ship0.theta_dot, ship0.theta_ddot) + tuple(crane0)
        if not all(math.isfinite(v) for v in vals):
            raise NonFiniteInputError(f"plant: non-finite input at t={t:.6f} s", t)
        params = self.params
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
        return y_new

    def get_state(self):
        return tuple(self.y)

    def set_state(self, y) -> None:
        self.y = tuple(float(v) for v in y)
