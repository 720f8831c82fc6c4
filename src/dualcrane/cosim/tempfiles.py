"""Temporary folders of a run (extracted .ssp archives and FMUs), removed on every way out.

Each folder is made by :func:`make` and registered; whoever made it removes it with
:func:`remove` when done, and whatever is left at process exit (an error path, an
interrupted run) goes with :func:`remove_all`, registered with ``atexit`` and called by
the command line and the sweep workers after every case.

Extraction of zip archives (.ssp, .fmu) is here too, with limits: an archive may hold at
most ``MAX_ENTRIES`` entries and ``MAX_BYTES`` of extracted data (counted while copying,
not taken from the archive's own size fields), entries may not leave the folder and may
not be symbolic links.  The limits can be raised with $DUALCRANE_EXTRACT_MAX_MB and
$DUALCRANE_EXTRACT_MAX_ENTRIES.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from dualcrane.core.errors import DualCraneError

_DIRS: set = set()
#: extraction limits; None: from $DUALCRANE_EXTRACT_MAX_MB / $DUALCRANE_EXTRACT_MAX_ENTRIES,
#: read at each extraction (a bad value is then an error naming the variable, not a failed import)
MAX_BYTES = None
MAX_ENTRIES = None
DEFAULT_MAX_MB = 2048
DEFAULT_MAX_ENTRIES = 20000
_CHUNK = 1 << 20


class ArchiveError(DualCraneError, ValueError):
    """An archive that cannot or may not be extracted; the message names it."""

    exit_code = 2


def _env_limit(var: str, default, integer: bool) -> float:
    text = os.environ.get(var)
    if text is None or not text.strip():
        return default
    try:
        v = int(text) if integer else float(text)
    except ValueError:
        v = None
    if v is None or not (v > 0) or v == float("inf"):
        raise ArchiveError(f"${var}={text!r} is not a positive {'whole ' if integer else ''}number "
                           f"(the default is {default})")
    return v


def limits() -> tuple:
    """(bytes, entries): the extraction limits in force (`MAX_BYTES`, `MAX_ENTRIES`)."""
    max_bytes = MAX_BYTES if MAX_BYTES is not None else int(
        _env_limit("DUALCRANE_EXTRACT_MAX_MB", DEFAULT_MAX_MB, False) * 2**20)
    max_entries = MAX_ENTRIES if MAX_ENTRIES is not None else _env_limit(
        "DUALCRANE_EXTRACT_MAX_ENTRIES", DEFAULT_MAX_ENTRIES, True)
    return max_bytes, max_entries


def _mib(n) -> str:
    return f"{n / 2**20:.4g} MiB"


def make(prefix: str = "dualcrane-") -> Path:
    d = Path(tempfile.mkdtemp(prefix=prefix))
    _DIRS.add(d)
    return d


def remove(path) -> None:
    if path is None:
        return
    p = Path(path)
    _DIRS.discard(p)
    shutil.rmtree(p, ignore_errors=True)


def remove_all() -> None:
    for d in list(_DIRS):
        remove(d)


def remove_since(before) -> None:
    """Remove the folders made since ``before`` (a `registered()` list) and not removed."""
    keep = set(before)
    for d in list(_DIRS):
        if d not in keep:
            remove(d)


def registered() -> list:
    """The folders made and not yet removed (forgetting those someone else deleted)."""
    for d in [d for d in _DIRS if not d.exists()]:
        _DIRS.discard(d)
    return sorted(_DIRS)


atexit.register(remove_all)


def extract(archive, dest, *, what: str = "archive", max_bytes: int | None = None,
            max_entries: int | None = None) -> Path:
    """Extract the zip ``archive`` into ``dest`` (created), within the limits."""
    if max_bytes is None or max_entries is None:
        env_bytes, env_entries = limits()
        max_bytes = env_bytes if max_bytes is None else max_bytes
        max_entries = env_entries if max_entries is None else max_entries
    archive = Path(archive)
    dest = Path(dest).resolve()
    try:
        if archive.stat().st_size == 0:
            raise ArchiveError(f"{archive}: the {what} is an empty file")
        zf = zipfile.ZipFile(archive)
    except FileNotFoundError:
        raise ArchiveError(f"{archive}: no such {what}") from None
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise ArchiveError(f"{archive}: not a readable {what} (a zip archive): {exc}") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > max_entries:
            raise ArchiveError(f"{archive}: {len(infos)} entries, more than the limit of {max_entries} "
                               "($DUALCRANE_EXTRACT_MAX_ENTRIES); refused")
        declared = sum(i.file_size for i in infos)
        if declared > max_bytes:
            raise ArchiveError(f"{archive}: would extract to {_mib(declared)}, more than the limit of "
                               f"{_mib(max_bytes)} ($DUALCRANE_EXTRACT_MAX_MB); refused")
        targets = []
        for info in infos:
            name = info.filename
            p = PurePosixPath(name.replace("\\", "/"))
            target = (dest / Path(*p.parts)).resolve() if p.parts else dest
            if p.is_absolute() or ".." in p.parts or (target != dest and dest not in target.parents):
                raise ArchiveError(f"{archive}: entry {name!r} escapes the extraction folder; refused")
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                raise ArchiveError(f"{archive}: entry {name!r} is a symbolic link; refused")
            targets.append((info, target))
        dest.mkdir(parents=True, exist_ok=True)
        total = 0
        for info, target in targets:
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with zf.open(info) as src, open(target, "wb") as out:
                    while True:
                        chunk = src.read(_CHUNK)
                        if not chunk:
                            break
                        total += len(chunk)
                        if total > max_bytes:
                            raise ArchiveError(f"{archive}: entry {info.filename!r} extracts to more than the limit "
                                               f"of {_mib(max_bytes)} ($DUALCRANE_EXTRACT_MAX_MB); refused")
                        out.write(chunk)
            except ArchiveError:
                raise
            except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError, RuntimeError, zlib.error) as exc:
                raise ArchiveError(f"{archive}: entry {info.filename!r} is damaged or truncated ({exc})") from None
            except OSError as exc:
                raise ArchiveError(f"{archive}: extracting {info.filename!r} into {dest} failed: "
                                   f"{exc.strerror or exc}") from None
    return dest
