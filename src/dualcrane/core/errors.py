"""Errors of the physics core and the argument checks that raise them.

Every error names the item that is wrong and its value (and the simulation time where
there is one), so that a user running a sweep can tell which case failed and why.
"""

from __future__ import annotations

import math


class DualCraneError(Exception):
    """Base class of all errors raised by dualcrane."""


class ParameterError(DualCraneError, ValueError):
    """A parameter is out of range, not finite, or of the wrong shape."""


class ConfigurationError(DualCraneError, ValueError):
    """A requested crane/payload configuration cannot be reached."""


class WeightingError(DualCraneError, ValueError):
    """The weighting matrix W is not symmetric positive definite, or A W^-1 A^T is singular."""


class SimulationError(DualCraneError, RuntimeError):
    """The model became invalid during a run; ``time`` (s) says when."""

    def __init__(self, message: str, time: float | None = None):
        super().__init__(message)
        self.time = time


class SlackCableError(SimulationError):
    """A hoist cable lost tension (F <= 0): the inextensible-cable model no longer holds."""

    def __init__(self, cable: int, time: float, tension: float):
        super().__init__(f"cable {cable} went slack at t={time:.6f} s (tension {tension:.6g} N <= 0); "
                         "the two-cable model is invalid from here on", time)
        self.cable = cable
        self.tension = tension


class NonFiniteInputError(SimulationError):
    """An input signal is NaN or infinite."""


def check_finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"parameter {name}={value!r} is not a number") from None
    if not math.isfinite(v):
        raise ParameterError(f"parameter {name}={value!r} is not finite")
    return v


def check_positive(name: str, value) -> float:
    v = check_finite(name, value)
    if v <= 0.0:
        raise ParameterError(f"parameter {name}={value!r} must be > 0")
    return v


def check_nonnegative(name: str, value) -> float:
    v = check_finite(name, value)
    if v < 0.0:
        raise ParameterError(f"parameter {name}={value!r} must be >= 0")
    return v


def number_parameter(values: dict, name: str, default, ok, requirement: str, integer: bool = False):
    """``values[name]`` (or ``default``) as a float (an int with ``integer``) that is finite
    and satisfies ``ok``; else ParameterError "parameter 'name' = raw is invalid: must be
    <requirement>" (the wording of the FMUs' own parameter checks)."""
    raw = values.get(name, default)
    try:
        v = float(raw)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and (not integer or v == int(v)) and ok(v)):
        raise ParameterError(f"parameter '{name}' = {raw!r} is invalid: must be {requirement}")
    return int(v) if integer else v


def parse_boolean(value) -> bool:
    """A Boolean as SSP/FMI files and ``--set`` give it: a bool, 0/1, or the xs:boolean words
    'true'/'false'/'1'/'0' (any case); anything else raises ValueError."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "1", "1.0"):
        return True
    if text in ("false", "0", "0.0"):
        return False
    raise ValueError(f"{value!r} is not a Boolean (true, false, 1 or 0)")
