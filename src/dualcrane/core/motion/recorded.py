"""Playback of a recorded ship-motion time series (a CSV file) as a ship motion with the
interface of `dualcrane.core.motion.sinusoids.ShipMotion`: ``evaluate(t) -> ShipState``.

File format (`dualcrane.core.datafile`): ``#`` comment lines, then a header of ``name [unit]``
columns, e.g. ``time [s],surge [m],heave [m],pitch [rad]``; names are case-insensitive:

* ``time`` (required): ``s``; strictly increasing; simulation time 0 is the first sample;
* ``surge``, ``heave``, ``pitch`` (at least one; a missing one is zero): surge and heave in
  ``m`` or ``mm``, pitch in ``rad`` or ``deg`` (converted to SI).  Signs as everywhere in
  dualcrane: surge + towards the bow, heave + **down**, pitch + bow up;
* ``sway``, ``roll``, ``yaw`` (out of the plane) are accepted and ignored;
* a result of ``dualcrane run`` or ``dualcrane seaway`` is a record too: its columns
  ``time``, ``ship.x``, ``ship.z``, ``ship.theta`` are SI by definition (no unit needed) and
  its other columns (``ship.*``, ``plant.*``, ``elevation``, ...) are ignored.

Interpolation: each DOF is an interpolating spline through the samples, ``kind``
"quintic" (default; the not-a-knot quintic of scipy's make_interp_spline k=5: position and
its first four derivatives are continuous, so velocity, acceleration and jerk are
continuous) or "cubic" (scipy's CubicSpline, not-a-knot: position, velocity and
acceleration are continuous, the acceleration is piecewise linear and its slope jumps at
the samples).  Velocities and accelerations are the spline's exact derivatives.  The
splines are computed by `dualcrane.core.motion.splines` in an operation order that the
native ShipMotion FMU repeats, so both flavours replay a record to the last bit.

``relative=True`` (default) subtracts the first sample, so the motion starts at the pose
(0, 0, 0) that `dualcrane.engine.scenario.Scenario` configures the cranes at; ``ramp_time`` > 0
blends in from rest: q(t) = q0 + r(t) (q_rec(t) - q0), with r the quintic ramp of ShipMotion
(q0 = 0 when relative, else the first sample).  Asking for a time before 0 or after the
record's end is an error (`RecordEndError`), never an extrapolation.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np

from dualcrane.core.datafile import DataFileError, check_increasing, read_table
from dualcrane.core.errors import ParameterError, SimulationError, check_nonnegative
from dualcrane.core.motion.sinusoids import DOFS, ShipState, ramp
from dualcrane.core.motion.splines import evaluate_pieces, spline_pieces

#: accepted units per column and their factor to SI
UNITS = {
    "time": {"s": 1.0},
    "surge": {"m": 1.0, "mm": 1e-3},
    "heave": {"m": 1.0, "mm": 1e-3},
    "pitch": {"rad": 1.0, "deg": math.pi / 180.0},
}
IGNORED = ("sway", "roll", "yaw")
#: a dualcrane result CSV (`dualcrane run`, `dualcrane seaway`) replays as a record: its SI
#: columns need no unit in the header
RESULT_COLUMNS = {"time": ("time", "s"), "ship.x": ("surge", "m"), "ship.z": ("heave", "m"),
                  "ship.theta": ("pitch", "rad")}
_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[\s*([^\]]*?)\s*\]\s*$")


class RecordEndError(SimulationError):
    """Ship motion was asked for outside the recorded time span."""

    def __init__(self, path: str, time: float, end: float, model_time: float | None = None):
        where = "before the start (t = 0 s)" if time < 0 else f"past the end of the record (it ends at t={end:.6g} s)"
        scaled = "" if model_time is None else \
            f" of the record (simulation time t={model_time:.6g} s: the record is Froude-scaled)"
        super().__init__(f"recorded ship motion {path}: requested t={time:.6g} s{scaled}, {where}",
                         time if model_time is None else model_time)
        self.path = path
        self.record_time = time
        self.end = end


class RecordedMotion:
    """A recorded ship motion, interpolated (see the module docstring)."""

    def __init__(self, time, surge=None, heave=None, pitch=None, *, kind: str = "quintic",
                 relative: bool = True, ramp_time: float = 0.0, source: str = "<arrays>"):
        t = np.asarray(time, dtype=float)
        self.source = source
        if t.ndim != 1 or t.size < 2:
            raise ParameterError(f"recorded motion {source}: need at least two samples")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ParameterError(f"recorded motion {source}: time must be finite and strictly increasing")
        if kind not in ("quintic", "cubic"):
            raise ParameterError(f"kind={kind!r} is not 'quintic' or 'cubic'")
        if kind == "quintic" and t.size < 6:
            raise ParameterError(f"recorded motion {source}: a quintic spline needs at least 6 samples, got {t.size}")
        if kind == "cubic" and t.size < 4:
            raise ParameterError(f"recorded motion {source}: a cubic spline needs at least 4 samples, got {t.size}")
        cols = []
        for name, v in zip(DOFS, (surge, heave, pitch)):
            y = np.zeros_like(t) if v is None else np.asarray(v, dtype=float)
            if y.shape != t.shape:
                raise ParameterError(f"recorded motion {source}: {name} has {y.size} samples, time has {t.size}")
            if not np.all(np.isfinite(y)):
                raise ParameterError(f"recorded motion {source}: {name} has a non-finite sample")
            cols.append(y)
        Y = np.column_stack(cols)
        self.kind = kind
        self.relative = bool(relative)
        self.ramp_time = check_nonnegative("ramp_time", ramp_time)
        self.t0 = float(t[0])
        self.end = float(t[-1] - t[0])
        self.samples = (t - t[0], Y)
        s = t - t[0]
        self._breaks, self._c = spline_pieces(s, Y, kind)  # [c, c', c''], (order, pieces, 3)
        self._q0 = Y[0].copy()
        self._base = np.zeros(3) if self.relative else Y[0].copy()
        self._tol = 1e-9 * max(1.0, self.end)

    @classmethod
    def from_csv(cls, path, **kw) -> "RecordedMotion":
        """Read a recording (format in the module docstring); errors name file, line, column."""
        path = os.fspath(path)
        tab = read_table(path, "ship-motion record")
        found = {}
        for j, col in enumerate(tab.columns):
            m = _HEADER.match(col)
            if m:
                name, unit = m.group(1).lower(), m.group(2)
            elif col in RESULT_COLUMNS:
                name, unit = RESULT_COLUMNS[col]
            elif "." in col or col == "elevation":
                continue  # another column of a dualcrane result or `dualcrane seaway` file
            else:
                raise DataFileError(path, "column header must be 'name [unit]', e.g. 'heave [m]'", None, col)
            if name in IGNORED:
                continue
            if name not in UNITS:
                raise DataFileError(path, f"unknown column {name!r} (known: {', '.join(list(UNITS) + list(IGNORED))})",
                                    None, col)
            if unit not in UNITS[name]:
                raise DataFileError(path, f"unknown unit {unit!r} for {name} (known: {', '.join(UNITS[name])})",
                                    None, col)
            if name in found:
                raise DataFileError(path, f"{name} given twice", None, col)
            found[name] = (j, col, UNITS[name][unit])
        if "time" not in found:
            raise DataFileError(path, f"missing column 'time [s]'; header is {','.join(tab.columns)}", None, "time [s]")
        if not any(d in found for d in DOFS):
            raise DataFileError(path, "missing columns: need at least one of 'surge [m]', 'heave [m]', 'pitch [rad]'")
        check_increasing(tab, found["time"][1])
        n = tab.data.shape[0]
        need = 6 if kw.get("kind", "quintic") == "quintic" else 4
        if n < need:
            raise DataFileError(path, f"{n} samples; the {kw.get('kind', 'quintic')} spline needs at least {need}")
        vals = {name: tab.data[:, j] * f for name, (j, _, f) in found.items()}
        return cls(vals["time"], vals.get("surge"), vals.get("heave"), vals.get("pitch"), source=path, **kw)

    def _check_time(self, t: float) -> float:
        if not (-self._tol <= t <= self.end + self._tol):
            raise RecordEndError(self.source, t, self.end)
        return min(max(t, 0.0), self.end)

    def raw(self, t: float):
        """Spline value, first and second derivative (3 arrays of (x, z, theta)) at t, before
        the relative offset and the ramp."""
        t = self._check_time(float(t))
        return evaluate_pieces(self._breaks, self._c, t)

    def evaluate(self, t: float) -> ShipState:
        v, vd, vdd = self.raw(t)
        r, dr, ddr = ramp(float(t), self.ramp_time)
        d = v - self._q0
        q = self._base + r * d
        qd = dr * d + r * vd
        qdd = ddr * d + 2.0 * dr * vd + r * vdd
        return ShipState(float(q[0]), float(qd[0]), float(qdd[0]), float(q[1]), float(qd[1]), float(qdd[1]),
                         float(q[2]), float(qd[2]), float(qdd[2]))
