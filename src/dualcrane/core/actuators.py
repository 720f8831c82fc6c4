"""Luff and hoist drive dynamics: the three-state model of Eq. IV.12.

State x = [position, rate, acceleration], input u = rate command:

    x1' = x2,   x2' = x3,   x3' = -wn^2 x2 - 2 zeta wn x3 + wn^2 u

so the rate follows the command through a second-order lag; the dissertation's
A = [[0,1,0],[0,0,1],[0,-2.5e5,-1000]], B = [0,0,2.5e5] is wn = 500 rad/s, zeta = 1 (a
double pole at -500 rad/s, "time constant 0.002 s").  `Actuator.step` integrates it
exactly over a step with the input held (zero-order hold, by matrix exponential), so it
is stable for any step size.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from dualcrane.core.errors import NonFiniteInputError, check_finite, check_positive

DEFAULT_BANDWIDTH = 500.0  # rad/s
DEFAULT_DAMPING = 1.0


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
    """One drive channel (luff angle in rad or hoist length in m)."""

    def __init__(self, position0: float = 0.0, bandwidth: float = DEFAULT_BANDWIDTH,
                 damping: float = DEFAULT_DAMPING, name: str = "actuator"):
        self.name = name
        self.bandwidth = check_positive(f"{name}.bandwidth", bandwidth)
        self.damping = check_positive(f"{name}.damping", damping)
        self.x = np.array([check_finite(f"{name}.position0", position0), 0.0, 0.0])
        self.A, self.B = state_space(self.bandwidth, self.damping)
        self._cache: dict[float, tuple] = {}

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
        key = float(h)
        if key not in self._cache:
            self._cache[key] = discretize(self.bandwidth, self.damping, key)
        Ad, Bd, Bd1 = self._cache[key]
        self.x = Ad @ self.x + Bd * u + Bd1 * u_dot
        return self.x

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
