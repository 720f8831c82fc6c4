"""Prescribed ship motion: sums of sinusoids in surge, heave and pitch with a smooth ramp-in.

``x_s``, ``z_s`` (m) are the inertial position of the ship-frame origin (point 1), with z
down as everywhere in dualcrane; ``theta_s`` (rad) is the pitch angle (positive bow up).
Velocities and accelerations are analytic (product rule through the ramp), so the
plant sees exactly consistent derivatives.

The ramp is the quintic smoothstep r(u) = 10u^3 - 15u^4 + 6u^5 over ``ramp_time`` s: it
is C2, so the ship acceleration starts continuously from zero, and the payload can start
at rest in its static equilibrium (ERRATA.md: "ramped in smoothly").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dualcrane.core.errors import ParameterError, check_finite, check_nonnegative, check_positive

DOFS = ("surge", "heave", "pitch")


@dataclass(frozen=True)
class Sinusoid:
    """One component A sin(2 pi t / T + phase); A in m (surge, heave) or rad (pitch)."""

    dof: str
    amplitude: float
    period: float
    phase: float = 0.0

    def __post_init__(self):
        if self.dof not in DOFS:
            raise ParameterError(f"ship motion component dof={self.dof!r} is not one of {DOFS}")
        check_finite(f"{self.dof}.amplitude", self.amplitude)
        check_positive(f"{self.dof}.period", self.period)
        check_finite(f"{self.dof}.phase", self.phase)


@dataclass
class ShipState:
    """Ship pose and its first two derivatives at one instant (SI units, z down)."""

    x: float = 0.0
    x_dot: float = 0.0
    x_ddot: float = 0.0
    z: float = 0.0
    z_dot: float = 0.0
    z_ddot: float = 0.0
    theta: float = 0.0
    theta_dot: float = 0.0
    theta_ddot: float = 0.0

    @property
    def pose(self):
        return self.x, self.z, self.theta


def smoothstep(u: float):
    """Quintic ramp r(u) and its derivatives dr/du, d2r/du2 (0 <= u <= 1)."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return (u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
            30.0 * u2 * (1.0 - 2.0 * u + u2),
            60.0 * u * (1.0 - 3.0 * u + 2.0 * u2))


def ramp(t, ramp_time: float):
    """r(t), r'(t) (1/s), r''(t) (1/s^2) of the ramp-in over ``ramp_time`` s: the quintic
    `smoothstep` of t / ramp_time, or 1 throughout when ramp_time <= 0.  ``t`` is a float
    (floats back) or an array (arrays back).  The one ramp of every ship-motion source."""
    T = ramp_time
    if np.ndim(t) == 0:
        if T <= 0.0:
            return 1.0, 0.0, 0.0
        r, dr, ddr = smoothstep(float(t) / T)
        return r, dr / T, ddr / (T * T)
    if T <= 0.0:
        one = np.ones(np.shape(t))
        return one, 0.0 * one, 0.0 * one
    u = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    u2 = u * u
    return (u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - 2.0 * u + u2) / T,
            60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T * T))


@dataclass(frozen=True)
class ShipMotion:
    """Sum of sinusoids per degree of freedom, multiplied by a ramp of ``ramp_time`` s."""

    components: tuple[Sinusoid, ...] = field(default_factory=tuple)
    ramp_time: float = 5.0

    def __post_init__(self):
        object.__setattr__(self, "components", tuple(self.components))
        check_nonnegative("ramp_time", self.ramp_time)

    @classmethod
    def still(cls) -> "ShipMotion":
        return cls((), 0.0)

    def evaluate(self, t: float) -> ShipState:
        r, dr, ddr = ramp(t, self.ramp_time)
        out = [0.0] * 9
        for c in self.components:
            w = 2.0 * math.pi / c.period
            s = c.amplitude * math.sin(w * t + c.phase)
            sd = c.amplitude * w * math.cos(w * t + c.phase)
            sdd = -w * w * s
            k = 3 * DOFS.index(c.dof)
            out[k] += r * s
            out[k + 1] += dr * s + r * sd
            out[k + 2] += ddr * s + 2.0 * dr * sd + r * sdd
        return ShipState(*out)
