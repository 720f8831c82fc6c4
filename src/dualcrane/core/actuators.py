"""Luff and hoist drive dynamics: the three-state model of Eq. IV.12.

State x = [position, rate, acceleration], input u = rate command:

    x1' = x2,   x2' = x3,   x3' = -wn^2 x2 - 2 zeta wn x3 + wn^2 u

so the rate follows the command through a second-order lag; the dissertation's
A = [[0,1,0],[0,0,1],[0,-2.5e5,-1000]], B = [0,0,2.5e5] is wn = 500 rad/s, zeta = 1 (a
double pole at -500 rad/s, "time constant 0.002 s").  `Actuator.step` integrates it
exactly over a step with the input held (zero-order hold, by matrix exponential), so it
is stable for any step size.

Drive limits and faults (issue 15; each optional, `Drive`; all off by default, and then
the step is bit for bit the one above).  They act on the rate command, as a drive's
controller does, so the state stays that of Eq. IV.12 (position, rate and acceleration
consistent); only the command u is replaced by a governed one:

* fault (from ``fault_time``): ``slow`` multiplies the command by ``fault_factor`` (the
  drive runs slower, the dissertation's "Jib2-slo" case), ``bandwidth`` multiplies wn by
  ``fault_factor``, ``stuck`` holds the position (rate and acceleration 0) and ignores
  the command;
* rate limit R: the command is clipped to [-R, R].  For zeta >= 1 the impulse response
  of the rate, wn^2 t exp(-wn t) (zeta = 1), is >= 0 with integral 1, so |x2| <= R from
  rest: the rate never exceeds R (an underdamped lag, zeta < 1, overshoots it);
* position limits [p_min, p_max]: with s = x1 + 2 zeta x2 / wn + x3 / wn^2, the position
  the drive comes to rest at if the command became 0 now, Eq. IV.12 gives s' = u exactly.
  The command is clipped to [(p_min - s) / tau, (p_max - s) / tau] (tau =
  ``position_limit_time``, at least the step), so s approaches a limit exponentially,
  and x1 stays behind s while the drive moves towards it (x1 = s - (2 zeta x2 / wn +
  x3 / wn^2)).  With an acceleration limit A the band is also within
  +-sqrt(2 A d), d the distance of s from the limit (slow enough to brake at A), and the
  position limits win over the acceleration limit where both cannot hold;
* acceleration limit A.  In a step (`Actuator.step`): the governed command v is a ramp
  limiter, continuous and of slope |v'| <= A: it moves from its value at the step's
  start towards the (rate- and position-limited) command by at most A h, and the step
  is the exact first-order hold of that ramp.  As for the rate, |x3| <= A follows for
  zeta >= 1 (x3 is the impulse response convolved with v').  The price: with the limit
  on, a command change reaches the drive across the step (first-order hold) instead of
  at its start.  In continuous time (the reference engine, `Drive.govern`): the command
  is clipped to x2 +- 2 zeta A / wn, so x3' = 2 zeta wn (a* - x3) with a target a* in
  [-A, A], and |x3| <= A holds exactly.

`Actuator.limit_active` says whether a limit changed the command in the last step,
`Actuator.time_in_limits` sums the lengths of such steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from dualcrane.core.errors import NonFiniteInputError, ParameterError, check_finite, check_positive

DEFAULT_BANDWIDTH = 500.0  # rad/s
DEFAULT_DAMPING = 1.0
#: fault modes of `Drive` (the first: no fault)
FAULT_MODES = ("none", "stuck", "slow", "bandwidth")
DEFAULT_POSITION_LIMIT_TIME = 0.05  # s
DEFAULT_FAULT_FACTOR = 0.5
#: a fault acts from the first step that starts at t >= fault_time - FAULT_TIME_TOL (s), so
#: that a fault time on the communication grid t0 + k h is not missed by round-off
FAULT_TIME_TOL = 1e-9


def _invalid(name, value, requirement):
    return ParameterError(f"parameter '{name}' = {value!r} is invalid: must be {requirement}")


@dataclass(frozen=True)
class Drive:
    """What a drive channel is: Eq. IV.12's bandwidth (rad/s) and damping, and the
    optional limits and fault of the module docstring.  Units are the channel's (rad or
    m for positions).  ``rate_limit`` / ``acceleration_limit`` 0 = no limit;
    ``position_limits`` False = no position limits.  The checks and their messages are
    the actuator FMUs' (both flavours)."""

    bandwidth: float = DEFAULT_BANDWIDTH
    damping: float = DEFAULT_DAMPING
    rate_limit: float = 0.0
    acceleration_limit: float = 0.0
    position_limits: bool = False
    position_min: float = 0.0
    position_max: float = 0.0
    position_limit_time: float = DEFAULT_POSITION_LIMIT_TIME
    fault_mode: str = "none"
    fault_time: float = 0.0
    fault_factor: float = DEFAULT_FAULT_FACTOR

    def __post_init__(self):
        for name, ok, req in (
                ("bandwidth", self.bandwidth > 0, "finite and > 0"),
                ("damping", self.damping > 0, "finite and > 0"),
                ("rate_limit", self.rate_limit >= 0, "finite and >= 0 (0 = no limit)"),
                ("acceleration_limit", self.acceleration_limit >= 0, "finite and >= 0 (0 = no limit)"),
                ("position_min", True, "finite"),
                ("position_max", self.position_max > self.position_min or not self.position_limits,
                 "finite and > position_min"),
                ("position_limit_time", self.position_limit_time > 0, "finite and > 0"),
                ("fault_time", True, "finite"),
                ("fault_factor", self.fault_factor > 0, "finite and > 0")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and ok):
                raise _invalid(name, v, req)
        mode = str(self.fault_mode).strip(" \t\n\r\x0b\x0c").lower()
        if mode not in FAULT_MODES:
            raise _invalid("fault_mode", self.fault_mode, "one of " + ", ".join(FAULT_MODES))
        object.__setattr__(self, "fault_mode", mode)
        object.__setattr__(self, "position_limits", bool(self.position_limits))

    @property
    def limited(self) -> bool:
        """True if any limit is on."""
        return self.rate_limit > 0.0 or self.acceleration_limit > 0.0 or self.position_limits

    def check_position(self, name: str, position0: float) -> None:
        """The initial position must lie within the position limits (when on)."""
        if self.position_limits and not (self.position_min <= position0 <= self.position_max):
            raise _invalid(name, position0, f"within [position_min, position_max] = [{self.position_min!r}, "
                                            f"{self.position_max!r}] (position_limits is on)")

    def fault_at(self, t: float) -> str:
        """The fault mode acting in a step that starts at t ("none" before fault_time)."""
        if self.fault_mode != "none" and t >= self.fault_time - FAULT_TIME_TOL:
            return self.fault_mode
        return "none"

    def effective(self, fault: str):
        """(wn, command gain) under the fault mode ``fault`` (`fault_at`)."""
        wn = self.bandwidth * self.fault_factor if fault == "bandwidth" else self.bandwidth
        gain = self.fault_factor if fault == "slow" else 1.0
        return wn, gain

    def bands(self, x, wn: float, tau: float):
        """The bands (lo, hi) of the governed command for the state x at wn, in the order
        they are applied (module docstring): [(lo, hi) acceleration (continuous-time
        form), rate, position], None for a limit that is off.  Scalar float arithmetic in
        the native twin's operation order (fmus/actuators/native/actuator.c)."""
        x1, x2, x3 = float(x[0]), float(x[1]), float(x[2])
        z = self.damping
        acc = rate = pos = None
        if self.acceleration_limit > 0.0:
            c = 2.0 * z * self.acceleration_limit / wn
            acc = (x2 - c, x2 + c)
        if self.rate_limit > 0.0:
            rate = (-self.rate_limit, self.rate_limit)
        if self.position_limits:
            s = x1 + 2.0 * z * x2 / wn + x3 / (wn * wn)
            lo, hi = (self.position_min - s) / tau, (self.position_max - s) / tau
            if self.acceleration_limit > 0.0:  # and slow enough to brake at A before the limit
                lo = max(lo, -math.sqrt(2.0 * self.acceleration_limit * max(s - self.position_min, 0.0)))
                hi = min(hi, math.sqrt(2.0 * self.acceleration_limit * max(self.position_max - s, 0.0)))
            pos = (lo, hi)
        return acc, rate, pos

    def govern(self, u: float, x, wn: float, tau: float) -> float:
        """The continuous-time governed command for the command u (faults applied) in
        state x: the reference engine's drive limits (module docstring)."""
        for band in self.bands(x, wn, tau):
            if band is not None:
                u = min(max(u, band[0]), band[1])
        return u


def scale_to_rate_limits(command, limits):
    """A controller that knows its drives' rate limits (issue 15): the rate command vector
    scaled by one factor k in (0, 1] so that no channel exceeds its limit, keeping the
    direction of the vector (a drive clipping on its own would turn it).

    ``command``: the channels' rate commands; ``limits``: their rate limits, 0 (or less)
    = none.  k = min(1, min over limited channels with |u_i| > R_i of R_i / |u_i|);
    returns (k * command as a list of floats, k).  1 - k is the share of the command
    (and of the compensation it stands for) that is given up.  Scalar float arithmetic,
    channels in order: a native twin (C) repeats it bit for bit with
    ``k = 1; for i: if (R_i > 0 && fabs(u_i) > R_i) { q = R_i / fabs(u_i); if (q < k) k = q; }``
    and ``u_i * k``."""
    u = [float(v) for v in command]
    R = [float(v) for v in limits]
    if len(u) != len(R):
        raise ParameterError(f"scale_to_rate_limits: {len(u)} commands but {len(R)} limits")
    k = 1.0
    for ui, ri in zip(u, R):
        if ri > 0.0 and abs(ui) > ri:
            q = ri / abs(ui)
            if q < k:
                k = q
    return [ui * k for ui in u], k


def state_space(bandwidth: float = DEFAULT_BANDWIDTH, damping: float = DEFAULT_DAMPING):
    """(A, B) of Eq. IV.12 for natural frequency ``bandwidth`` (rad/s) and damping ratio."""
    wn = check_positive("bandwidth", bandwidth)
    zeta = check_positive("damping", damping)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -wn * wn, -2.0 * zeta * wn]])
    B = np.array([0.0, 0.0, wn * wn])
    return A, B


def discretize(bandwidth: float, damping: float, h: float):
    """Exact discretization over a step h (s) for an input that is affine in the step,
    u(tau) = u0 + u1 tau:  x[k+1] = Ad x[k] + Bd u0 + Bd1 u1.  With u1 = 0 this is the
    zero-order hold; with u1 = the command's rate it is the first-order hold."""
    check_positive("step", h)
    A, B = state_space(bandwidth, damping)
    M = np.zeros((5, 5))
    M[:3, :3] = A * h
    M[:3, 3] = B * h
    M[3, 4] = h  # d u0/dtau-scaled: the u1 channel enters as tau * u1
    E = expm(M)
    return E[:3, :3], E[:3, 3], E[:3, 4]


def zoh(bandwidth: float, damping: float, h: float):
    """Exact zero-order-hold discretization x[k+1] = Ad x[k] + Bd u[k] over a step h (s)."""
    Ad, Bd, _ = discretize(bandwidth, damping, h)
    return Ad, Bd


class Actuator:
    """One drive channel (luff angle in rad or hoist length in m); ``drive`` (a `Drive`)
    adds limits and a fault, and then its bandwidth and damping are the drive's."""

    def __init__(self, position0: float = 0.0, bandwidth: float = DEFAULT_BANDWIDTH,
                 damping: float = DEFAULT_DAMPING, name: str = "actuator", drive: Drive | None = None):
        self.name = name
        if drive is not None:
            bandwidth, damping = drive.bandwidth, drive.damping
        self.bandwidth = check_positive(f"{name}.bandwidth", bandwidth)
        self.damping = check_positive(f"{name}.damping", damping)
        self.x = np.array([check_finite(f"{name}.position0", position0), 0.0, 0.0])
        self.A, self.B = state_space(self.bandwidth, self.damping)
        self._cache: dict[tuple, tuple] = {}
        self.drive = drive if drive is not None and (drive.limited or drive.fault_mode != "none") else None
        if self.drive is not None:
            self.drive.check_position("position0", float(self.x[0]))
        self.limit_active = 0.0    # 1 if the governor changed the command in the last step
        self.time_in_limits = 0.0  # s, steps where it did
        self.fault_active = 0.0    # 1 from the first step at or after fault_time
        self.v = 0.0               # the ramp limiter's command (acceleration limit), the rate at rest
        self._t = 0.0

    @property
    def position(self) -> float:
        return float(self.x[0])

    @property
    def rate(self) -> float:
        return float(self.x[1])

    @property
    def acceleration(self) -> float:
        return float(self.x[2])

    def derivative(self, x: np.ndarray, u: float) -> np.ndarray:
        return self.A @ x + self.B * u

    def step(self, u: float, h: float, t: float | None = None, u_dot: float = 0.0) -> np.ndarray:
        """Advance by h seconds with the rate command u (held, or ramped at u_dot units/s
        across the step: first-order hold); returns the new state."""
        if not (np.isfinite(u) and np.isfinite(u_dot)):
            at = "" if t is None else f" at t={t:.6f} s"
            raise NonFiniteInputError(f"{self.name}: rate command is {u!r} (rate {u_dot!r}){at}", t)
        t = self._t if t is None else float(t)
        self._t = t + h
        wn = self.bandwidth
        if self.drive is not None:  # limits and faults (module docstring); without them, Eq. IV.12 as is
            u, u_dot, wn = self._govern(float(u), float(u_dot), float(h), t)
            if u is None:  # stuck: the position is held exactly
                return self.x
        key = (float(h), wn)
        if key not in self._cache:
            self._cache[key] = discretize(wn, self.damping, key[0])
        Ad, Bd, Bd1 = self._cache[key]
        self.x = Ad @ self.x + Bd * u + Bd1 * u_dot
        return self.x

    def _govern(self, u: float, u_dot: float, h: float, t: float):
        """(u_g, u_dot_g, wn) for a step of h from t (module docstring); u_g None if the
        drive is stuck.  Scalar float arithmetic in the native twin's operation order."""
        d = self.drive
        fault = d.fault_at(t)
        if fault != "none":
            self.fault_active = 1.0
        if fault == "stuck":
            self.x = np.array([float(self.x[0]), 0.0, 0.0])
            self.v = 0.0
            self.limit_active = 0.0
            return None, 0.0, self.bandwidth
        wn, gain = d.effective(fault)
        u = u * gain
        u_dot = u_dot * gain
        _, rate, pos = d.bands(self.x, wn, max(d.position_limit_time, h))

        def clip(w):
            if rate is not None:
                w = min(max(w, rate[0]), rate[1])
            if pos is not None:
                w = min(max(w, pos[0]), pos[1])
            return w

        if d.acceleration_limit > 0.0:
            # ramp limiter: v moves towards the command's end-of-step value by at most A h
            want = u + u_dot * h
            target = clip(want)
            lim = d.acceleration_limit * h
            dv = min(max(target - self.v, -lim), lim)
            start, end = self.v, self.v + dv
            active = target != want or dv != target - self.v
            if pos is not None:  # the end stop wins over the acceleration limit
                end = min(max(end, pos[0]), pos[1])
            self.v = end
            ug, u_dot = start, (end - start) / h
        else:
            ug = clip(u)
            active = ug != u
            if active:
                u_dot = 0.0  # governed: held over the step
            elif u_dot != 0.0:
                end = u + u_dot * h
                if clip(end) != end:  # the ramp would leave the band: hold instead
                    u_dot = 0.0
                    active = True
        self.limit_active = 1.0 if active else 0.0
        if active:
            self.time_in_limits = self.time_in_limits + h
        return ug, u_dot, wn

    def get_state(self) -> np.ndarray:
        return self.x.copy()

    def set_state(self, x) -> None:
        self.x = np.array(x, dtype=float).reshape(3)


def step_response(t, bandwidth: float = DEFAULT_BANDWIDTH, damping: float = DEFAULT_DAMPING):
    """Analytic rate response to a unit rate-command step from rest (for tests/docs).

    Returns (position, rate, acceleration) arrays for the under-, critically and
    over-damped cases of the second-order rate lag."""
    t = np.asarray(t, dtype=float)
    wn, z = bandwidth, damping
    if abs(z - 1.0) < 1e-12:
        e = np.exp(-wn * t)
        rate = 1.0 - e * (1.0 + wn * t)
        acc = wn * wn * t * e
        pos = t - 2.0 / wn + e * (2.0 / wn + t)
    else:
        if z < 1.0:
            wd = wn * np.sqrt(1.0 - z * z)
            e = np.exp(-z * wn * t)
            rate = 1.0 - e * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t))
            acc = e * wn * wn / wd * np.sin(wd * t)
        else:
            r = wn * np.sqrt(z * z - 1.0)
            s1, s2 = -z * wn + r, -z * wn - r
            rate = 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)
            acc = s1 * s2 * (np.exp(s1 * t) - np.exp(s2 * t)) / (s1 - s2)
        # position = integral of rate: t - 2 zeta/wn + (acc-free remainder) via rate'' relation
        # rate'' + 2 z wn rate' + wn^2 rate = wn^2  =>  integral(rate) = t - (2 z/wn) - (rate' + 2 z wn (rate-1)) / wn^2
        pos = t - 2.0 * z / wn - (acc + 2.0 * z * wn * (rate - 1.0)) / (wn * wn)
    return pos, rate, acc
