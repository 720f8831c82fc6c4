"""The one unit table of dualcrane: every unit a variable, a parameter file or a data file
may carry, as SI base-unit exponents and the factor (and offset) to SI.

    value_SI = factor * value + offset

The FMUs declare the SI units (factor 1) in their ``<UnitDefinitions>``, with the display
units of `DISPLAY` (FMI 2.0: value_display = value_SI / factor_display - offset); the SSP
reader converts parameter values given in any unit of this table (or of the file's own
``ssv:Units``) to the variable's unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The SI base units of FMI 2.0 / SSP 1.0 ``BaseUnit``, in the order of `Unit.exponents`.
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit: ``name``, SI base-unit ``exponents`` (in the order of `BASE`), and
    ``factor``/``offset`` to SI."""

    name: str
    exponents: tuple
    factor: float = 1.0
    offset: float = 0.0

    @property
    def base(self) -> dict:
        """The non-zero exponents by base-unit name (FMI's ``<BaseUnit kg="1" .../>``)."""
        return {b: e for b, e in zip(BASE, self.exponents) if e}

    @property
    def is_si(self) -> bool:
        return self.factor == 1.0 and self.offset == 0.0


def _u(name: str, factor: float = 1.0, **exps: int) -> Unit:
    return Unit(name, tuple(int(exps.get(b, 0)) for b in BASE), float(factor))


_DEG = math.pi / 180.0

UNITS: dict[str, Unit] = {u.name: u for u in (
    _u("1"), _u("m", m=1), _u("s", s=1), _u("kg", kg=1), _u("rad", rad=1),
    _u("m/s", m=1, s=-1), _u("m/s2", m=1, s=-2),
    _u("rad/s", rad=1, s=-1), _u("rad/s2", rad=1, s=-2),
    _u("N", kg=1, m=1, s=-2), _u("N.m", kg=1, m=2, s=-2), _u("W", kg=1, m=2, s=-3),
    _u("kg.m2", kg=1, m=2), _u("1/s", s=-1), _u("m2", m=2), _u("m3", m=3), _u("m3/s", m=3, s=-1),
    _u("Pa", kg=1, m=-1, s=-2), _u("N/m", kg=1, s=-2), _u("N.s/m", kg=1, s=-1), _u("N.s", kg=1, m=1, s=-1),
    _u("N.m/rad", kg=1, m=2, s=-2, rad=-1), _u("N.m.s/rad", kg=1, m=2, s=-1, rad=-1),
    # not SI: accepted in parameter files and shown as display units
    _u("deg", _DEG, rad=1), _u("deg/s", _DEG, rad=1, s=-1), _u("deg/s2", _DEG, rad=1, s=-2),
    _u("mm", 1e-3, m=1), _u("kN", 1e3, kg=1, m=1, s=-2), _u("kW", 1e3, kg=1, m=2, s=-3),
)}

#: SI unit -> the display unit its FMU variables declare (and show by default).
DISPLAY = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}
