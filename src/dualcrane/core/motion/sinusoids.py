"""Prescribed ship motion: sums of sinusoids in surge, heave and pitch with a smooth ramp-in.

``x_s``, ``z_s`` (m) are the inertial position of the ship-frame origin (point 1), with z
down as everywhere in dualcrane; ``theta_s`` (rad) is the pitch angle (positive bow up).
Velocities and accelerations are analytic (product rule through the ramp), so the
plant sees exactly consistent derivatives.

The ramp of ``ramp_time`` s has one of two shapes (``ramp_shape``), u = t / ramp_time:

* ``quintic`` (default): r(u) = 10u^3 - 15u^4 + 6u^5, C2: the ship acceleration starts
  continuously from zero, so the payload can start at rest in its static equilibrium
  (docs/errata.md#e8);
* ``cubic``: the C1 smoothstep r(u) = 3u^2 - 2u^3.  Its second derivative
  r''(u) = 6 - 12u jumps from 0 to 6 / ramp_time^2 at t = 0 and from -6 / ramp_time^2
  to 0 at t = ramp_time, so the ship acceleration jumps there: an adaptive integrator
  must stop at t = ramp_time (`dualcrane.engine.reference` integrates [0, ramp_time] and
  [ramp_time, T] separately, see `ShipMotion.breakpoints`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dualcrane.core.errors import ParameterError, check_finite, check_nonnegative, check_positive

DOFS = ("surge", "heave", "pitch")
#: ramp shapes (module docstring); the first is the default
RAMP_SHAPES = ("quintic", "cubic")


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


def smoothstep_cubic(u: float):
    """Cubic (C1) ramp r(u) = 3u^2 - 2u^3 and its derivatives dr/du = 6u(1 - u),
    d2r/du2 = 6 - 12u (0 <= u <= 1; 0 and 1 outside, so r'' jumps at u = 0 and 1).
    The native twin (fmus/ship_motion/native/ship_core.c) uses the same operations."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u), 6.0 - 12.0 * u


def check_ramp_shape(shape) -> str:
    """``shape`` as one of RAMP_SHAPES (case and surrounding blanks ignored), else a
    ParameterError naming the parameter."""
    v = str(shape).strip().lower()
    if v not in RAMP_SHAPES:
        raise ParameterError(f"parameter 'ramp_shape' = {shape!r} is invalid: must be one of {', '.join(RAMP_SHAPES)}")
    return v


def ramp(t, ramp_time: float, shape: str = "quintic"):
    """r(t), r'(t) (1/s), r''(t) (1/s^2) of the ramp-in over ``ramp_time`` s: the
    `smoothstep` (``shape`` "quintic") or `smoothstep_cubic` ("cubic") of t / ramp_time,
    or 1 throughout when ramp_time <= 0.  ``t`` is a float (floats back) or an array
    (arrays back).  The one ramp of every ship-motion source."""
    T = ramp_time
    cubic = shape == "cubic"
    if np.ndim(t) == 0:
        if T <= 0.0:
            return 1.0, 0.0, 0.0
        r, dr, ddr = (smoothstep_cubic if cubic else smoothstep)(float(t) / T)
        return r, dr / T, ddr / (T * T)
    if T <= 0.0:
        one = np.ones(np.shape(t))
        return one, 0.0 * one, 0.0 * one
    tt = np.asarray(t, dtype=float)
    u = np.clip(tt / T, 0.0, 1.0)
    if cubic:  # r'' is 0 outside (0, 1), not 6 - 12u clipped
        inside = (tt > 0.0) & (tt < T)
        return (u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / T,
                np.where(inside, 6.0 - 12.0 * u, 0.0) / (T * T))
    u2 = u * u
    return (u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - 2.0 * u + u2) / T,
            60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T * T))


@dataclass(frozen=True)
class ShipMotion:
    """Sum of sinusoids per degree of freedom, multiplied by a ramp of ``ramp_time`` s of
    shape ``ramp_shape`` ("quintic" | "cubic", module docstring)."""

    components: tuple[Sinusoid, ...] = field(default_factory=tuple)
    ramp_time: float = 5.0
    ramp_shape: str = "quintic"

    def __post_init__(self):
        object.__setattr__(self, "components", tuple(self.components))
        check_nonnegative("ramp_time", self.ramp_time)
        object.__setattr__(self, "ramp_shape", check_ramp_shape(self.ramp_shape))

    def breakpoints(self) -> tuple[float, ...]:
        """Times t > 0 where the motion's second derivative jumps: ramp_time for the
        cubic ramp (C1 only), none for the quintic one (C2).  An adaptive integrator
        must stop there (`dualcrane.engine.reference`)."""
        if self.ramp_shape == "cubic" and self.ramp_time > 0.0 and self.components:
            return (float(self.ramp_time),)
        return ()

    @classmethod
    def still(cls) -> "ShipMotion":
        return cls((), 0.0)

    def evaluate(self, t: float) -> ShipState:
        r, dr, ddr = ramp(t, self.ramp_time, self.ramp_shape)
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
