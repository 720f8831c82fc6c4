"""Results of a run: the one result type of both engines (`Result`), the result-file reader
and writer, and the names of recorded signals (the core's short names and the
``instance.variable`` headers of result CSV files, both ways).

The headers are the instance names of the shipped systems (systems/*: ship, plant, luff1,
luff2, hoist1, hoist2, ik): a CSV written by the reference engine and one written by the
FMU master on a shipped system share them, so `dualcrane metrics` and `dualcrane plot`
read either.  A system with other instance names keeps its own headers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dualcrane.core.datafile import DataFileError, read_table


@dataclass
class Result:
    """One run's time series (SI units) and, if it stopped early, the error that stopped it
    (the columns then hold every sample computed before).

    The one result type: the monolithic reference engine (`dualcrane.engine.reference`,
    core column names, ``scenario`` set) and the co-simulation master and the libcosim/Ecos
    helpers (`dualcrane.cosim`, ``instance.variable`` column names, no scenario) return it.
    ``info`` holds what the engine reports (steps, wall time, the stop's time, ...)."""

    columns: dict = field(default_factory=dict)
    error: Exception | None = None
    info: dict = field(default_factory=dict)
    #: the reference engine's `dualcrane.engine.scenario.Scenario` (typed loosely: the core
    #: imports no other room); None for co-simulation results
    scenario: object | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def __getitem__(self, key):
        return self.columns[key]

    def metrics(self) -> dict:
        """All metrics (`dualcrane.core.metrics.all_metrics`) of a reference-engine result,
        under its scenario's rig and ship_translation_frame (with "ship", the displacements
        are the dissertation's).  A co-simulation result has no scenario: its metrics come
        from its run record (`dualcrane.experiments.record`)."""
        from dualcrane.core.metrics import all_metrics
        if self.scenario is None:
            raise ValueError("this result has no scenario (a co-simulation result): compute its metrics with "
                             "dualcrane.experiments.record, which reads the rig from the run record")
        g = self.scenario.geom
        return all_metrics(self.columns, g.Lb1, g.Lb2, g.payload_length,
                           ship_translation_frame=self.scenario.ship_translation_frame)

    def to_csv(self, path, header: dict | None = None) -> None:
        """Write every column (`write_csv`); ``header`` maps a column to the header written
        for it (e.g. `TO_CSV`)."""
        write_csv(path, self.columns, header)

_SHIP = {f"{d}_s{s}": f"ship.{d}{s}" for d in ("x", "z", "theta") for s in ("", "_dot", "_ddot")}
_PLANT = {k: f"plant.{k}" for k in (
    "payload_x", "payload_z", "payload_theta", "payload_x_dot", "payload_z_dot", "payload_theta_dot",
    "F1", "F2", "rho_I1", "rho_I2", "tau1", "tau2", "power", "residual1", "residual2",
    "cable1_slack", "cable2_slack", "peak_snap_impulse", "constraint_residual")}
_ACT = {}
for _core, _inst in (("beta1", "luff1"), ("beta2", "luff2"), ("Lh1", "hoist1"), ("Lh2", "hoist2")):
    _ACT[_core] = f"{_inst}.position"
    _ACT[f"{_core}_dot"] = f"{_inst}.rate"
    _ACT[f"{_core}_ddot"] = f"{_inst}.acceleration"
_IK = {k: f"ik.{k}" for k in ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd", "cond",
                               "compensation_factor")}

#: core name -> CSV header
TO_CSV = {"time": "time", **_SHIP, **_PLANT, **_ACT, **_IK}
#: CSV header -> core name
FROM_CSV = {v: k for k, v in TO_CSV.items()}


def read_csv(path, skip=()) -> dict:
    """Read a result CSV into {core name: array}; unknown headers keep their own name;
    columns (headers) in ``skip``, e.g. String outputs, are left out.  Errors
    (`DataFileError`) name the file, the line and the column."""
    table = read_table(path, "result file", finite=False, skip=skip)
    if table.columns[0] != "time":
        raise DataFileError(path, f"the first column must be 'time', not {table.columns[0]!r}", table.header_line, "time")
    return {FROM_CSV.get(h, h): table.data[:, i] for i, h in enumerate(table.columns)}


def write_csv(path, columns: dict, header: dict | None = None) -> None:
    """Write equal-length columns as CSV (repr floats: exact round trip); ``header`` maps
    a column name to the header written for it."""
    import numpy as np
    names = list(columns)
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(header.get(n, n) if header else n for n in names) + "\n")
        if names and len(columns[names[0]]):
            for row in np.column_stack([np.asarray(columns[n], dtype=float) for n in names]):
                f.write(",".join(repr(float(v)) for v in row) + "\n")
