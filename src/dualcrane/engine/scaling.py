"""A whole run (`Scenario`) at another scale: the Froude laws of `dualcrane.core.scaling`
(Table 7 and the laws derived there) applied to every quantity of a run, so that every
metric of the scaled run is the exact Froude image of the full-scale one."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dualcrane.core.errors import check_positive
from dualcrane.core.ik import weighting_matrix
from dualcrane.core.scaling import DRIVE_KINDS, factor, scale_drive, scale_motion

#: the kind of each channel's position (beta1, beta2, Lh1, Lh2): the drives' and the IK's
#: rate limits scale by it (`dualcrane.core.scaling.scale_drive`)
CHANNELS = ("angle", "angle", "length", "length")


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


def _scaled_changes(sc, lam: float, W_scale_scaled):
    """``W_changes`` of the scaled scenario: each time x sqrt(lambda), each W as a matrix M
    such that the scaled run's weighting (M with the scaled W_scale, `Scenario.weighting`)
    is D^-1 W' D^-1 of the full-scale run's weighting W' (`_scaled_weighting`).  A scheme
    name becomes a matrix: the scaled W_scale was chosen for sc.W's scheme, and another
    scheme's diagonal need not scale by the same factors."""
    if not sc.W_changes:
        return ()
    s = np.sqrt(np.array([lam, lam, 1.0 / lam, 1.0 / lam]))
    ws = np.ones(4) if W_scale_scaled is None else np.asarray(W_scale_scaled, dtype=float)
    out = []
    for t, W in sc.W_changes:
        target = sc.weighting(W=W) * np.outer(s, s)
        out.append((t * math.sqrt(lam), target / np.sqrt(np.outer(ws, ws))))
    return tuple(out)


def scale_scenario(sc, lam: float = 1.0, name: str | None = None):
    """A Scenario at scale lambda (Table 7 plus the derived laws of the module docstring).

    Geometry lengths x lambda, payload mass x lambda^3, payload and jib inertias x lambda^5,
    damping c_x, c_z x lambda^2.5 and c_theta x lambda^4.5, g unchanged; payload height,
    initial hoist lengths x lambda, angles unchanged; operator rates x8', z8' x sqrt(lambda);
    ship motion by `scale_motion`; duration and output step x sqrt(lambda); actuator
    bandwidth (rad/s) x 1/sqrt(lambda), damping ratio unchanged; W as `_scaled_weighting`;
    the drives' limits and faults by `dualcrane.core.scaling.scale_drive` (luffs as angles,
    hoists as lengths); the IK's rate limits as the channels' rates; the W changes as
    `_scaled_changes` (times x sqrt(lambda)).  Then every metric scales as in METRIC_KINDS
    (J_l... x lambda, J_rate x sqrt(lambda), tensions x lambda^3, torques x lambda^4,
    J_power x lambda^3.5).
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
    drives = None
    bandwidth = sc.actuator_bandwidth / sq
    if sc.drives is not None:
        drives = tuple(scale_drive(d, lam, kind) for d, kind in zip(sc.drives, CHANNELS))
        bandwidth = drives[0].bandwidth  # the Scenario mirrors the first drive's (same product, same float)
    rate_limits = None
    if sc.ik_rate_limits is not None:
        rate_limits = tuple(r * factor(DRIVE_KINDS[k][1], lam) for r, k in zip(sc.ik_rate_limits, CHANNELS))
    desc = sc.description if lam == 1.0 else f"{sc.description} [Froude-scaled, lambda = {lam:g}]".strip()
    return sc.with_(name=name, plant=plant, height=sc.height * lam, ship=scale_motion(sc.ship, lam),
                    W=W, W_scale=W_scale, x8_dot=sc.x8_dot * sq, z8_dot=sc.z8_dot * sq,
                    actuator_bandwidth=bandwidth, duration=sc.duration * sq,
                    output_step=sc.output_step * sq, initial_crane=init, description=desc, drives=drives,
                    ik_rate_limits=rate_limits, W_changes=_scaled_changes(sc, lam, W_scale))
