"""Small, strict reader for the numeric CSV tables of the core (RAO tables, recorded ship
motion): every error names the file, the line (1-based, as an editor shows it) and the
column, and the offending value.

Format: UTF-8 text; lines whose first non-blank character is ``#`` and blank lines are
comments; the first other line is the header (comma separated column names); every
following line holds one number per column.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from dualcrane.core.errors import ParameterError


class DataFileError(ParameterError):
    """A data file is malformed; ``path``, ``line`` (1-based or None), ``column`` (name or
    None) say where."""

    def __init__(self, path, message: str, line: int | None = None, column: str | None = None):
        where = str(path)
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {message}")
        self.path = str(path)
        self.line = line
        self.column = column


@dataclass
class Table:
    """A parsed table: ``columns`` (header names, stripped), ``data`` (rows x columns float
    array) and ``lines`` (the file line of each data row)."""

    path: str
    columns: list
    data: np.ndarray
    lines: np.ndarray
    header_line: int = 1

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def line_of(self, row: int) -> int:
        return int(self.lines[row])


def read_table(path, what: str = "table", *, finite: bool = True, skip=()) -> Table:
    """Read ``path``; raise DataFileError on a missing file, an empty table, a row with the
    wrong number of fields, a value that is not a number, or (with ``finite``) a
    NaN/infinite value.  Columns named in ``skip`` (e.g. String outputs) are left out
    unread."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8-sig") as f:
            text = f.read()
    except OSError as exc:
        raise DataFileError(path, f"cannot read the {what}: {exc.strerror or exc}") from None
    header = None
    rows, lines = [], []
    for no, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        fields = [c.strip() for c in s.split(",")]
        if header is None:
            if any(not c for c in fields):
                raise DataFileError(path, f"empty column name in the header {s!r}", no)
            dup = {c for c in fields if fields.count(c) > 1}
            if dup:
                raise DataFileError(path, f"duplicate column {sorted(dup)[0]!r} in the header", no)
            header = fields
            header_line = no
            keep = [j for j, c in enumerate(header) if c not in skip]
            continue
        if len(fields) != len(header):
            raise DataFileError(path, f"{len(fields)} values but the header (line {header_line}) has "
                                      f"{len(header)} columns", no)
        vals = []
        for name, v in ((header[j], fields[j]) for j in keep):
            try:
                x = float(v)
            except ValueError:
                raise DataFileError(path, f"value {v!r} is not a number", no, name) from None
            if finite and not math.isfinite(x):
                raise DataFileError(path, f"value {v!r} is not finite (NaN or infinite)", no, name)
            vals.append(x)
        rows.append(vals)
        lines.append(no)
    if header is None:
        raise DataFileError(path, f"the {what} has no header line")
    if not rows:
        raise DataFileError(path, f"the {what} has a header but no data rows")
    return Table(path, [header[j] for j in keep], np.array(rows, dtype=float).reshape(len(rows), len(keep)),
                 np.array(lines, dtype=int), header_line)


def check_increasing(table: Table, name: str) -> None:
    """Raise DataFileError at the first row whose ``name`` value is not larger than the
    previous row's."""
    x = table.column(name)
    bad = np.nonzero(np.diff(x) <= 0.0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        raise DataFileError(table.path, f"{name} must increase strictly: {float(x[i])!r} after {float(x[i - 1])!r} "
                                        f"(line {table.line_of(i - 1)})", table.line_of(i), name)
