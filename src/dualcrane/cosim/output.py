"""Result rows on their way out: checking output paths before a run, and a CSV writer that
streams rows as they are computed.

:func:`check_output_path` is called for every file a run will write **before** anything is
loaded or simulated, so that a folder given as ``--output``, a missing parent folder or a
read-only place is one message naming the path, not a traceback after the run.

:class:`CsvSink` writes the header when it is opened and then whole blocks of rows; the
master hands it a block when the block is full or a second has passed, and the file is
flushed each time, so a killed run leaves every row up to about a second before.  Values
are written exactly (``repr`` of the double: the CSV round-trips), Integer and Boolean
columns as integers (Boolean 0/1), String columns quoted as the csv module does.
A write error (a full disk) is a :class:`OutputError` naming the file.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from dualcrane.core.errors import DualCraneError


class OutputError(DualCraneError, OSError):
    """An output file cannot be written; the message names it and says why."""

    exit_code = 2

    def __init__(self, message, path=None, time=None):
        super().__init__(message)
        self.path = path
        self.time = time
        self.instance = None


def check_output_path(path, what: str = "output file") -> Path:
    """Refuse a path that cannot become a file we write: an existing folder, a missing or
    non-folder parent, no write permission.  Returns the path; creates nothing."""
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"{what}: empty path", p)
    if p.is_dir():
        raise OutputError(f"{what} {p}: is a folder (give a file name, e.g. {p / 'result.csv'})", p)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise OutputError(f"{what} {p}: the folder {parent} does not exist", p)
    if not parent.is_dir():
        raise OutputError(f"{what} {p}: {parent} is not a folder", p)
    if p.exists():
        if not os.access(p, os.W_OK):
            raise OutputError(f"{what} {p}: no permission to write this file", p)
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: no permission to create files in {parent}", p)
    return p


def check_output_folder(path, what: str = "output folder", create: bool = True) -> Path:
    """A folder we will write into: created if missing (with its parents; with
    ``create=False`` only checked that it can be), refused if it or a parent is a file, or
    not writable."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{what} {p}: is a file, not a folder", p)
    if not p.exists():
        if not create:
            q = p
            while not q.exists() and q != q.parent:
                q = q.parent
            if not q.is_dir():
                raise OutputError(f"{what} {p}: {q} is a file, not a folder", p)
            if not os.access(q, os.W_OK | os.X_OK):
                raise OutputError(f"{what} {p}: no permission to create it in {q}", p)
            return p
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{what} {p}: cannot create it ({exc.strerror or exc})", p) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: no permission to write into it", p)
    return p


#: column kinds
REAL, INTEGER, BOOLEAN, STRING = "Real", "Integer", "Boolean", "String"


class CsvSink:
    """A CSV file receiving blocks of rows.  ``names``: the header; ``kinds``: each
    column's FMI type (default all Real; 'Enumeration' is written as Integer)."""

    def __init__(self, path, names, kinds=None):
        self.path = Path(path)
        self.names = list(names)
        self.kinds = [("Integer" if k == "Enumeration" else k) for k in (kinds or [REAL] * len(self.names))]
        self.rows = 0
        self._all_real = all(k == REAL for k in self.kinds)
        try:
            self._f = open(self.path, "w", encoding="utf-8", newline="")
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}", self.path) from None
        self._write(self._header())

    def _header(self) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.names)
        return buf.getvalue()

    def _write(self, text: str, time=None) -> None:
        try:
            self._f.write(text)
            self._f.flush()
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}"
                              + (f" (rows up to t = {time:.6g} s may be missing)" if time is not None else ""),
                              self.path, time) from None

    def write(self, block, strings=None, time=None) -> None:
        """Rows of ``block`` (a 2-D float array, one column per name; String columns hold
        placeholders and their text comes from ``strings``: per row, the list of that row's
        String values in column order)."""
        n = len(block)
        if n == 0:
            return
        rows = block.tolist()
        if self._all_real:
            text = "\n".join(",".join(map(repr, r)) for r in rows) + "\n"
        else:
            out = []
            fmt = [repr if k == REAL else None for k in self.kinds]
            for i, r in enumerate(rows):
                it = iter(strings[i]) if strings else iter(())
                cells = []
                for f, k, v in zip(fmt, self.kinds, r):
                    if f is not None:
                        cells.append(f(v))
                    elif k == STRING:
                        s = next(it)
                        cells.append('"' + s.replace('"', '""') + '"' if any(c in s for c in ',"\n\r') or s == ""
                                     else s)
                    else:
                        cells.append(str(int(v)))
                out.append(",".join(cells))
            text = "\n".join(out) + "\n"
        self._write(text, time)
        self.rows += n

    def close(self) -> None:
        f, self._f = getattr(self, "_f", None), None
        if f is not None:
            try:
                f.close()
            except OSError:
                pass
