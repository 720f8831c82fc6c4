"""Performance metrics of Chapters III-VI, computed as Euler sums over sampled time series
(the dissertation: "the continuous integrals are approximated by Euler integration").

All inputs and outputs in SI units (m, rad, m/s, rad/s, N, N m, W); displacements are
taken relative to the first sample, x~ = x - x(0), in the inertial frame (docs/errata.md#e16).

With the protocol option ship_translation_frame = "ship" (the dissertation's convention,
`dualcrane.core.plant.PlantParams`) the payload displacement is that of the
dissertation's inertial position R(theta_s) (P1 + P8/1) (`dissertation_position`).
"""

from __future__ import annotations

import math

import numpy as np


def _sum(terms) -> float:
    """The correctly rounded sum of ``terms`` (math.fsum): the same float whatever the order
    or blocks the terms come in, so metrics summed on line (`MetricSums`) equal these bit
    for bit.  Non-finite terms (or an overflowing sum): numpy's sum (nan / inf)."""
    terms = np.asarray(terms, dtype=float)
    if np.all(np.isfinite(terms)):
        try:
            return math.fsum(terms.tolist())
        except OverflowError:
            pass
    return float(np.sum(terms))


def _euler_mean(t, f):
    """(1 / (tf - t0)) sum f_k dt_k over the left-point Euler rule (the sum correctly
    rounded, `_sum`)."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    if t.size < 2:
        return float("nan")
    dt = np.diff(t)
    return float(_sum(f[:-1] * dt) / (t[-1] - t[0]))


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


#: the signals `all_metrics` reads (core names, `dualcrane.core.results.FROM_CSV`): what a run
#: must provide for its metrics; the rest of a run is for its CSV only
SIGNALS = ("time", "payload_x", "payload_z", "payload_theta", "beta1_dot", "beta2_dot", "Lh1_dot", "Lh2_dot",
           "F1", "F2", "tau1", "tau2", "power", "x_s", "z_s", "theta_s")

_MAXIMA = ("F1", "F2", "tau1", "tau2", "Lh1_dot", "Lh2_dot", "beta1_dot", "beta2_dot", "power")


def _expansion(values: list) -> list:
    """A few floats whose exact sum is the exact sum of ``values`` (finite floats): the
    correctly rounded sum (math.fsum), then the rounded rest, until the rest is 0 (each
    step leaves less than half an ulp of the last: two or three floats in practice)."""
    out = []
    while True:
        s = math.fsum(values + [-x for x in out]) if out else math.fsum(values)
        if s == 0.0:
            return out
        out.append(s)


class MetricSums:
    """`all_metrics` on line: fed block after block of rows (``add``), it holds a few numbers,
    not the series, so a run's memory does not grow with its length.

    Each integrand and each term f_k (t_{k+1} - t_k) is the same elementwise expression as in
    `all_metrics` (bit for bit, also across block boundaries), every maximum is exact, and
    each sum is kept exactly (a few floats whose exact sum is that of the terms so far:
    `_expansion`) and rounded once at the end, as `_sum` rounds the whole series' sum: every
    metric equals `all_metrics`'s bit for bit (tests/cosim/test_metric_sums.py).  Cost: about
    0.1 s per 10^6 rows and metric.  Non-finite terms: numpy's sums (nan / inf, as
    `all_metrics`).
    """

    def __init__(self, Lb1: float, Lb2: float, payload_length: float, ship_translation_frame: str = "inertial"):
        if ship_translation_frame not in ("inertial", "ship"):
            raise ValueError(f"ship_translation_frame={ship_translation_frame!r} is not 'inertial' or 'ship'")
        self.Lb1, self.Lb2, self.Lp, self.frame = Lb1, Lb2, payload_length, ship_translation_frame
        self.rows = 0
        self.missing = None  # the signal a block lacked (no metrics then, as all_metrics's KeyError)
        self._first = None  # (t0, x0, z0, theta0)
        self._prev = None  # (t, {integrand: f}) of the last row so far
        self._sums = {}  # name: the exact sum so far (`_expansion`), or a float once a term is not finite
        self._max = {}

    def _integrands(self, series, x, z, theta) -> dict:
        t0, x0, z0, th0 = self._first
        xt, zt = np.asarray(x) - x0, np.asarray(z) - z0
        tht = self.Lp * (np.asarray(theta) - th0)
        f = {"J_l": np.hypot(xt, zt), "J_theta": np.abs(tht), "J_l_theta": np.sqrt(xt * xt + zt * zt + tht * tht)}
        peaks = {"X_max": np.abs(xt), "Z_max": np.abs(zt), "theta_max": np.abs(np.asarray(theta) - th0)}
        if "beta1_dot" in series:
            b1, b2 = self.Lb1 * np.asarray(series["beta1_dot"]), self.Lb2 * np.asarray(series["beta2_dot"])
            f["J_rate"] = np.sqrt(b1 * b1 + b2 * b2 + np.asarray(series["Lh1_dot"]) ** 2
                                  + np.asarray(series["Lh2_dot"]) ** 2)
        if "power" in series:
            f["J_power"] = np.abs(np.asarray(series["power"]))
            for k in _MAXIMA:
                peaks[k] = np.abs(np.asarray(series[k]))
        return f, peaks

    def add(self, series: dict) -> None:
        """One block of rows: {core name: array}, all of one length, in time order."""
        if self.missing is not None:
            return
        try:
            t = np.asarray(series["time"], dtype=float)
            if not t.size:
                return
            x, z = payload_position(series, self.frame)
            theta = series["payload_theta"]
            if self._first is None:
                self._first = (t[0], x[0], z[0], theta[0])
            f, peaks = self._integrands(series, x, z, theta)
        except KeyError as exc:
            self.missing = exc.args[0]
            return
        for k, v in peaks.items():
            m = np.max(v)
            self._max[k] = m if k not in self._max else np.maximum(self._max[k], m)
        if self._prev is not None:  # the term of the previous block's last row
            tp, fp = self._prev
            tt = np.concatenate(([tp], t))
            f = {k: np.concatenate(([fp[k]], v)) for k, v in f.items()}
        else:
            tt = t
        dt = np.diff(tt)
        for k, v in f.items():
            terms = v[:-1] * dt
            acc = self._sums.get(k, [])
            if isinstance(acc, list) and np.all(np.isfinite(terms)):
                try:
                    self._sums[k] = _expansion(acc + _expansion(terms.tolist()))
                    continue
                except OverflowError:
                    pass
            # nan / inf (or an overflowing sum): numpy's, as all_metrics gives them
            before = math.fsum(acc) if isinstance(acc, list) else acc
            self._sums[k] = float(before + np.sum(terms))
        self._prev = (tt[-1], {k: v[-1] for k, v in f.items()})
        self.rows += t.size

    def result(self) -> dict:
        """The metrics of `all_metrics` ({} with fewer than two rows or without the payload
        signals; no J_rate / J_power and crane maxima without their signals)."""
        if self.missing is not None or self.rows < 2:
            return {}
        span = self._prev[0] - self._first[0]

        def mean(k):
            acc = self._sums[k]
            return float((math.fsum(acc) if isinstance(acc, list) else acc) / span)
        out = {k: mean(k) for k in ("J_l", "J_theta", "J_l_theta")}
        for k in ("X_max", "Z_max", "theta_max"):
            out[k] = float(self._max[k])
        if "J_rate" in self._sums:
            out["J_rate"] = mean("J_rate")
        if "J_power" in self._sums:
            out["J_power"] = mean("J_power")
            m = lambda key: float(self._max[key])  # noqa: E731
            out.update({"tension_max": [m("F1"), m("F2")], "torque_max": [m("tau1"), m("tau2")],
                        "hoist_rate_max": [m("Lh1_dot"), m("Lh2_dot")],
                        "luff_rate_max": [m("beta1_dot"), m("beta2_dot")], "power_max": m("power")})
        return out

    def observer(self, rename=None):
        """An ``observe(names, rows)`` for `dualcrane.cosim.master.Master.run`: the blocks'
        columns renamed by ``rename`` (e.g. `dualcrane.core.results.FROM_CSV`), SIGNALS only."""
        cache = {}

        def observe(names, rows):
            key = id(names)
            if key not in cache:
                cache.clear()
                cache[key] = [(j, (rename or {}).get(n, n)) for j, n in enumerate(names)
                              if (rename or {}).get(n, n) in SIGNALS]
            self.add({n: rows[:, j] for j, n in cache[key]})
        return observe
