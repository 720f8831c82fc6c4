"""Names of recorded signals: the core's short names and the ``instance.variable`` headers
of result CSV files (the instance names of the shipped systems), both ways.

A CSV written by the reference engine and one written by the FMU master share these
headers, so `dualcrane metrics` and `dualcrane plot` read either.
"""

from __future__ import annotations

from dualcrane.core.datafile import DataFileError, read_table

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


def read_csv(path) -> dict:
    """Read a result CSV into {core name: array}; unknown headers keep their own name.
    Errors (`DataFileError`) name the file, the line and the column."""
    table = read_table(path, "result file", finite=False)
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
