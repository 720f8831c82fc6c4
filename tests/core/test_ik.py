"""IK controller (Chapter IV, Appendix B, Appendix D): Jacobian, min-norm solution, weights."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from dualcrane.core import ik, statics
from dualcrane.core.errors import WeightingError
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles
from dualcrane.core.configurator import configure
from dualcrane.core.motion.sinusoids import ShipState

SYMMETRIC = CraneGeometry()
ASYMMETRIC = CraneGeometry(ds1=30.0, ds2=38.0, Lb1=30.0, Lb2=36.0, dp1=10.0, dp2=13.0)
#: Central differences with step 1e-6 on O(10) m quantities: truncation ~1e-12, round-off
#: ~1e-10 relative; the fit tolerance sits well above both and far below any real error.
FD_TOL = 1e-7


def _state(geom, rho_deg, height=5.0, theta_p=0.0, ship_pose=(0.3, -0.2, math.radians(2.0)),
           ship_rates=(0.4, -0.3, 0.05), x8_dot=0.0, z8_dot=0.0):
    """An IK input: a configuration, moved by a ship pose, payload held at its inertial pose."""
    c = configure(geom, height, theta_p, math.radians(rho_deg))
    # keep the payload where it is and find the crane state of a pitched/shifted ship by
    # rotating the configuration: simplest is to use the configured cranes with the given ship
    # pose and to place the payload where those cables hang it.
    from dualcrane.core.statics import equilibrium_pose
    pose = equilibrium_pose(geom, ship_pose, c.beta1, c.beta2, c.Lh1, c.Lh2, guess=(c.x8, c.z8, c.theta_p))
    rho1, rho2, _, _ = hoist_fall_angles(geom, ship_pose, c.beta1, c.beta2, *pose)
    s = ik.IKInputs(ship_pose[2], ship_rates[0], ship_rates[1], ship_rates[2], c.beta1, c.beta2, c.Lh1, c.Lh2,
                    rho1, rho2, pose[2], x8_dot, z8_dot)
    return s, c, pose, ship_pose, ship_rates


def _constraints(geom, q, ship_pose, pose):
    """Phi(q; ship, payload): the two cable-length residuals and the force balance h/(mg)
    with geometric hoist-fall angles (the constraints the IK rows differentiate)."""
    b1, b2, L1, L2 = q
    rho1, rho2, n1, n2 = hoist_fall_angles(geom, ship_pose, b1, b2, *pose)
    return np.array([n1 - L1, n2 - L2, statics.force_balance(geom, pose[2], rho1, rho2) / (geom.mp * geom.g)])


def _fd_rows(geom, s, ship_pose, pose, ship_rates, payload_rates=(0.0, 0.0)):
    q = np.array([s.beta1, s.beta2, s.Lh1, s.Lh2])
    h = 1e-6
    J = np.zeros((3, 4))
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = h
        J[:, j] = (_constraints(geom, q + dq, ship_pose, pose) - _constraints(geom, q - dq, ship_pose, pose)) / (2 * h)
    # time derivative from the ship (and the commanded payload motion) at fixed q
    def phi_t(tau):
        sp = (ship_pose[0] + ship_rates[0] * tau, ship_pose[1] + ship_rates[1] * tau, ship_pose[2] + ship_rates[2] * tau)
        pp = (pose[0] + payload_rates[0] * tau, pose[1] + payload_rates[1] * tau, pose[2])
        return _constraints(geom, q, sp, pp)
    dphi_dt = (phi_t(h) - phi_t(-h)) / (2 * h)
    return J, -dphi_dt


@pytest.mark.parametrize("geom,rho,theta_p,payload_rates", [
    (SYMMETRIC, 10.0, 0.0, (0.0, 0.0)),
    (SYMMETRIC, -5.0, 0.0, (0.2, -0.1)),
    (ASYMMETRIC, 12.0, 0.04, (0.0, 0.0)),
    (ASYMMETRIC, 0.0, -0.03, (0.1, 0.3)),
])
def test_jacobian_spans_the_finite_difference_jacobian(geom, rho, theta_p, payload_rates):
    s, c, pose, sp, sr = _state(geom, rho, theta_p=theta_p, x8_dot=payload_rates[0], z8_dot=payload_rates[1])
    A, y = ik.jacobian(geom, s, row3="derived")
    J, yfd = _fd_rows(geom, s, sp, pose, sr, payload_rates)
    # A x = y and J x = yfd must be the same equations: A = S J, y = S yfd for one invertible S
    S = A @ np.linalg.pinv(J)
    assert np.linalg.norm(A - S @ J) <= FD_TOL * np.linalg.norm(A)
    assert np.linalg.norm(y - S @ yfd) <= FD_TOL * (np.linalg.norm(y) + 1.0)
    # rows 1-2 are the listing's: the cable-length rows divided by cos(rho_I)
    assert A[0] * math.cos(s.rho_I1) == pytest.approx(-J[0], rel=1e-7, abs=1e-7)
    assert A[1] * math.cos(s.rho_I2) == pytest.approx(-J[1], rel=1e-7, abs=1e-7)


def test_listing_row3_only_holds_for_symmetric_states():
    # docs/errata.md#e13: J55/J56 of Appendix D are not the derivative of Eq. IV.1 ...
    s, c, pose, sp, sr = _state(ASYMMETRIC, 12.0, theta_p=0.04)
    J, yfd = _fd_rows(ASYMMETRIC, s, sp, pose, sr)
    A, y = ik.jacobian(ASYMMETRIC, s, row3="listing")
    S = A @ np.linalg.pinv(J)
    assert np.linalg.norm(A - S @ J) > 1e-3 * np.linalg.norm(A)
    # ... but give the same solution while rig and motion are symmetric
    s, c, pose, sp, sr = _state(SYMMETRIC, 10.0, ship_pose=(0.3, -0.2, 0.0), ship_rates=(0.4, -0.3, 0.0))
    W = np.eye(4)
    x_list, _ = ik.min_norm(*ik.jacobian(SYMMETRIC, s, row3="listing"), W)
    x_der, _ = ik.min_norm(*ik.jacobian(SYMMETRIC, s, row3="derived"), W)
    assert x_list == pytest.approx(x_der, rel=1e-10, abs=1e-12)


def test_row3_rhs_is_the_listing_rhs3():
    # literal transcription of rhs3 of Appendix D (with J55/J56), any state, x8' = 0
    g = SYMMETRIC
    s, *_ = _state(g, 7.0)
    J55, J56 = ik.listing_J55_J56(g, s.theta_p, s.rho_I1, s.rho_I2)
    ds1, ds2, Lb, xsd, tsd, ts = g.ds1, g.ds2, g.Lb1, s.xs_dot, s.theta_s_dot, s.theta_s
    rI1, rI2, b1, b2, Lh1, Lh2 = s.rho_I1, s.rho_I2, s.beta1, s.beta2, s.Lh1, s.Lh2
    t2, t6, t7 = math.cos(rI2), J55 * ds1, tsd * Lh2
    t9, t13, t16 = math.sin(rI2 + ts), math.sin(rI2 - ts), J55 * Lb
    t18, t22, t26 = math.sin(rI2 + b1 - ts), math.sin(-rI2 + b1 - ts), math.cos(rI1)
    t30, t31, t33, t37 = J56 * ds2, tsd * Lh1, math.sin(rI1 + ts), math.sin(-rI1 + ts)
    t40, t42, t46 = J56 * Lb, math.sin(rI1 + b2 + ts), math.sin(-rI1 + b2 + ts)
    t50, t52, t55 = Lh1 * Lh2, math.cos(-rI1 + rI2), math.cos(rI1 + rI2)
    rhs3 = ((-2 * J55 * xsd * Lh2 * t2 + t6 * t7 * t9 - t6 * t7 * t13 + t16 * t7 * t18 + t16 * t7 * t22
             + 2 * J56 * xsd * Lh1 * t26 + t30 * t31 * t33 + t30 * t31 * t37 - t40 * t31 * t42 - t40 * t31 * t46)
            / (t50 * t52 + t50 * t55))
    A, y = ik.jacobian(g, s, row3="listing")
    assert y[2] == pytest.approx(rhs3, rel=1e-12)
    assert A[2, 0] == pytest.approx(J55 * Lb * math.sin(b1 - ts) / Lh1 / math.cos(rI1), rel=1e-12)


def test_force_balance_jacobian_is_its_derivative():
    for geom in (SYMMETRIC, ASYMMETRIC):
        args = (0.03, 0.2, 0.15)
        J = statics.force_balance_jacobian(geom, *args)
        h = 1e-7
        for k, idx in ((0, 1), (1, 2), (2, 0)):  # J1 = d/d rho1, J2 = d/d rho2, Jt = d/d theta_p
            p, m = list(args), list(args)
            p[idx] += h
            m[idx] -= h
            fd = (statics.force_balance(geom, *p) - statics.force_balance(geom, *m)) / (2 * h)
            assert J[k] == pytest.approx(fd, rel=1e-6)


def _random_spd(rng, n=4):
    M = rng.normal(size=(n, n))
    return M @ M.T + 0.1 * np.eye(n)


def test_min_norm_solves_and_minimizes_random_cases():
    rng = np.random.default_rng(7)
    for _ in range(20):
        A = rng.normal(size=(3, 4))
        y = rng.normal(size=3)
        W = _random_spd(rng)
        x, cond = ik.min_norm(A, y, ik.check_weighting(W))
        assert np.linalg.norm(A @ x - y) <= 1e-10 * np.linalg.norm(y)
        res = minimize(lambda v: v @ W @ v, np.zeros(4), jac=lambda v: 2 * W @ v, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda v: A @ v - y, "jac": lambda v: A}],
                       options={"ftol": 1e-14, "maxiter": 500})
        assert res.success
        # our x is feasible and no worse than the general solver (to its 1e-8 accuracy)
        assert x @ W @ x <= res.fun * (1 + 1e-8) + 1e-14
        assert x == pytest.approx(res.x, rel=1e-5, abs=1e-6)
        # the fast path used inside the ODE gives the same numbers, up to cond * eps
        xf, _ = ik._min_norm_rows(A.tolist(), y.tolist(), ik.check_weighting(W).tolist())
        assert np.linalg.norm(np.array(xf) - x) <= cond * 1e-14 * np.linalg.norm(x)


def test_raising_a_weight_lowers_that_actuators_share():
    s, *_ = _state(SYMMETRIC, 10.0)
    A, y = ik.jacobian(SYMMETRIC, s)
    for k in range(4):
        shares = []
        for w in (1.0, 10.0, 100.0, 1e3, 1e6):
            d = np.ones(4)
            d[k] = w
            x, _ = ik.min_norm(A, y, ik.check_weighting(np.diag(d)))
            shares.append(abs(x[k]))
        assert all(a > b for a, b in zip(shares, shares[1:])), (k, shares)
        # Eq. V.8-V.10: a 1e6 weight effectively switches the actuator off
        assert shares[-1] < 1e-2 * shares[0]


@pytest.mark.parametrize("W,match", [
    (np.diag([1.0, 1.0, -1.0, 1.0]), "not positive definite"),
    (np.array([[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]), "not symmetric"),
    (np.eye(3), "4x4"),
    (np.diag([1.0, np.nan, 1.0, 1.0]), "non-finite"),
])
def test_bad_weighting_is_refused(W, match):
    with pytest.raises(WeightingError, match=match):
        ik.check_weighting(W)


def test_singular_system_names_the_condition_number():
    A = np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0], [0, 0, 1.0, 0]])
    with pytest.raises(WeightingError, match=r"condition number .* at t=3\.000000 s|t=3\.000000 s: condition number"):
        ik.min_norm(A, np.ones(3), np.eye(4), t=3.0)
    with pytest.raises(WeightingError, match="condition number"):
        ik._min_norm_rows(A.tolist(), [1.0, 1.0, 1.0], np.eye(4).tolist(), t=3.0)


def test_controller_holds_the_payload_still_to_first_order():
    # the IK rates, applied to the cranes, keep both cable lengths and the force balance
    # stationary while the ship moves (dPhi/dt = 0): the definition of the compensator
    s, c, pose, sp, sr = _state(SYMMETRIC, 10.0)
    ctrl = ik.IKController(SYMMETRIC, np.eye(4))
    ship = ShipState(x=sp[0], x_dot=sr[0], z=sp[1], z_dot=sr[1], theta=sp[2], theta_dot=sr[2])
    x, rho1, rho2, cond = ctrl.rates(0.0, ship, (c.beta1, c.beta2, c.Lh1, c.Lh2), pose)
    J, yfd = _fd_rows(SYMMETRIC, s, sp, pose, sr)
    assert np.linalg.norm(J @ np.array(x) - yfd) < 1e-8
    assert cond >= 1.0
