"""A whole run (`Scenario`) at another scale: the Froude laws of `dualcrane.core.scaling`
(Table 7 and the laws derived there) applied to every quantity of a run, so that every
metric of the scaled run is the exact Froude image of the full-scale one."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dualcrane.core.errors import check_positive
from dualcrane.core.ik import weighting_matrix
from dualcrane.core.scaling import scale_motion


def _scaled_weighting(sc, lam: float, geom_scaled):
    """(W, W_scale) of the scaled scenario such that the IK's weighted minimum-norm solution
    (Eq. IV.11) maps exactly: x = (b1', b2', L1', L2') scales as D = diag(l^-1/2, l^-1/2,
    l^1/2, l^1/2), so W must become D^-1 W D^-1 (up to a constant).  Named schemes keep
    their name, with W_scale absorbing the change; dynamic_power (torques^2, tensions^2)
    already scales that way."""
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
