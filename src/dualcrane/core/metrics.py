"""Performance metrics of Chapters III-VI, computed as Euler sums over sampled time series
(the dissertation: "the continuous integrals are approximated by Euler integration").

All inputs and outputs in SI units (m, rad, m/s, rad/s, N, N m, W); displacements are
taken relative to the first sample, x~ = x - x(0), in the inertial frame (docs/errata.md#e16).

With the protocol option ship_translation_frame = "ship" (the dissertation's convention,
`dualcrane.core.plant.PlantParams`) the payload displacement is that of the
dissertation's inertial position R(theta_s) (P1 + P8/1) (`dissertation_position`).
"""

from __future__ import annotations


import numpy as np


def _euler_mean(t, f):
    """(1 / (tf - t0)) sum f_k dt_k over the left-point Euler rule."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    if t.size < 2:
        return float("nan")
    dt = np.diff(t)
    return float(np.sum(f[:-1] * dt) / (t[-1] - t[0]))


def displacement_metrics(t, x, z, theta, payload_length: float):
    """J_l, J_theta, J_l+theta (m) of Chapter III (with the "+" that the printed J_l+theta
    misses, docs/errata.md#e16)."""
    xt = np.asarray(x) - x[0]
    zt = np.asarray(z) - z[0]
    tht = payload_length * (np.asarray(theta) - theta[0])
    return {
        "J_l": _euler_mean(t, np.hypot(xt, zt)),
        "J_theta": _euler_mean(t, np.abs(tht)),
        "J_l_theta": _euler_mean(t, np.sqrt(xt * xt + zt * zt + tht * tht)),
        "X_max": float(np.max(np.abs(xt))),
        "Z_max": float(np.max(np.abs(zt))),
        "theta_max": float(np.max(np.abs(np.asarray(theta) - theta[0]))),
    }


def rate_metric(t, beta1_dot, beta2_dot, Lh1_dot, Lh2_dot, Lb1: float, Lb2: float) -> float:
    """J_rate (m/s), Eq. IV.13."""
    b1, b2 = Lb1 * np.asarray(beta1_dot), Lb2 * np.asarray(beta2_dot)
    return _euler_mean(t, np.sqrt(b1 * b1 + b2 * b2 + np.asarray(Lh1_dot) ** 2 + np.asarray(Lh2_dot) ** 2))


def power_metric(t, power) -> float:
    """J_power (W), Eq. IV.14: the time average of |power|."""
    return _euler_mean(t, np.abs(np.asarray(power)))


def crane_maxima(series: dict) -> dict:
    """Per-crane maxima of Tables 4-5 ([crane 1, crane 2]) and the peak |power|."""
    m = lambda key: float(np.max(np.abs(series[key])))  # noqa: E731
    return {
        "tension_max": [m("F1"), m("F2")],
        "torque_max": [m("tau1"), m("tau2")],
        "hoist_rate_max": [m("Lh1_dot"), m("Lh2_dot")],
        "luff_rate_max": [m("beta1_dot"), m("beta2_dot")],
        "power_max": m("power"),
    }


def dissertation_position(x8, z8, x_s, z_s, theta_s):
    """The dissertation's "inertial" payload position R(theta_s) (P1 + P8/1) (docs/errata.md#e24)
    from the plant's payload position (x8, z8) = P1 + R(theta_s) P8/1 and the ship states
    P1 = (x_s, z_s): (x8, z8) + (R(theta_s) - I) (x_s, z_s), R the ship-to-inertial
    rotation (c x + s z, -s x + c z).  Arrays or floats, m; identical to (x8, z8) where
    theta_s = 0 or x_s = z_s = 0."""
    th = np.asarray(theta_s, dtype=float)
    c, s = np.cos(th), np.sin(th)
    xs, zs = np.asarray(x_s, dtype=float), np.asarray(z_s, dtype=float)
    return (np.asarray(x8, dtype=float) + ((c - 1.0) * xs + s * zs),
            np.asarray(z8, dtype=float) + ((c - 1.0) * zs - s * xs))


def payload_position(series: dict, ship_translation_frame: str = "inertial"):
    """(x, z) of the payload that the displacement metrics use: the plant's inertial
    position, or with ship_translation_frame = "ship" the dissertation's
    (`dissertation_position`, which needs the x_s, z_s, theta_s columns)."""
    if ship_translation_frame == "inertial":
        return series["payload_x"], series["payload_z"]
    if ship_translation_frame != "ship":
        raise ValueError(f"ship_translation_frame={ship_translation_frame!r} is not 'inertial' or 'ship'")
    return dissertation_position(series["payload_x"], series["payload_z"], series["x_s"], series["z_s"],
                                 series["theta_s"])


def all_metrics(series: dict, Lb1: float, Lb2: float, payload_length: float,
                ship_translation_frame: str = "inertial") -> dict:
    """Every metric of Tables 2-5 from a result's columns (SI units).

    series needs time, payload_x, payload_z, payload_theta and, for the actuator metrics,
    beta1_dot ... Lh2_dot, F1, F2, tau1, tau2, power; with ship_translation_frame =
    "ship" also x_s, z_s, theta_s (the displacements are then the dissertation's,
    `payload_position`).
    """
    t = series["time"]
    x, z = payload_position(series, ship_translation_frame)
    out = displacement_metrics(t, x, z, series["payload_theta"], payload_length)
    if "beta1_dot" in series:
        out["J_rate"] = rate_metric(t, series["beta1_dot"], series["beta2_dot"], series["Lh1_dot"],
                                    series["Lh2_dot"], Lb1, Lb2)
    if "power" in series:
        out["J_power"] = power_metric(t, series["power"])
        out.update(crane_maxima(series))
    return out


def input_calibration(t, x_s, z_s, theta_s, payload_length: float, include_pitch: bool = True) -> float:
    """J_l+theta of the ship motion itself, as if the payload followed it exactly (the
    "input calibration" values of Section VI.A, docs/errata.md#e22)."""
    th = theta_s if include_pitch else np.zeros_like(np.asarray(theta_s, dtype=float))
    return displacement_metrics(t, x_s, z_s, th, payload_length)["J_l_theta"]
