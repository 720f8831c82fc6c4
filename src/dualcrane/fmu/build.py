"""Build FMI 2.0 co-simulation FMUs from the adapters in ``fmus/<name>/<adapter>.py``.

Physics-independent tooling on top of pythonfmu 0.7.0. pythonfmu and fmpy are imported
lazily inside functions only, so ``import dualcrane.fmu.build`` works without them.

Pipeline of :func:`build_fmu` (by default in a fresh subprocess, so the caller's
``sys.modules`` is not polluted and the checkout's ``src/`` is what gets imported):

1. stage the vendored part of the ``dualcrane`` package (`RUNTIME_PARTS`: the core and
   the FMU runtime, no ``__pycache__``) under the name ``dualcrane_<first 12 hex of its
   sha256>`` (`dualcrane.fmu.stamp.vendored_name`), with the NAME tokens ``dualcrane``
   renamed in its code and in the adapter and helper modules (`rename_package`:
   ``tokenize``, so strings and comments stay as they are), plus
   ``dualcrane_version.txt`` (version from git, sha256, package name:
   `source_version`, `dualcrane.fmu.stamp`), and hand them to pythonfmu; they land in
   ``resources/``, which the wrapper puts on ``sys.path`` before importing the adapter,
   so the FMU imports its own copy and never the host's ``dualcrane``;
2. ``pythonfmu.FmuBuilder.build_FMU`` (with ``canGetAndSetFMUstate``/
   ``canSerializeFMUstate`` when the adapter uses ``fmuvars.FmuStateMixin``);
3. instantiate the adapter class once to read the unit/description map recorded by
   ``fmuvars.register`` and rewrite modelDescription.xml inside the zip: version stamp,
   ``<UnitDefinitions>``, ``unit``/``displayUnit``/``description`` on every variable,
   round-trip ``start`` values, and a complete ``<ModelStructure>`` (Outputs with
   optional dependencies + InitialUnknowns), so that ``fmpy.validate_fmu`` is clean;
4. ``wrapper="own"`` (the default when a C compiler and a shared libpython are found):
   replace pythonfmu's prebuilt ``binaries/linux64/<modelIdentifier>.so`` by our own FMI
   2.0 wrapper ``fmus/_wrapper/pyfmi2.c`` (compiled once per process by
   :func:`compile_wrapper`, linked against libpython with a RUNPATH to its LIBDIR) and
   add ``resources/python_env.txt`` (the build interpreter's site-packages, for C hosts).
   ``wrapper="pythonfmu"`` keeps pythonfmu's binary. See ``fmus/README.md``.

Steps 1-4 happen in a private temporary folder (pythonfmu writes its ``<Model>.fmu``
there, not in ``out_dir``); the finished FMU is written to a uniquely named
``<Model>.<random>.fmu.tmp`` in ``out_dir``, checked (complete zip, modelDescription.xml
parses) and renamed over ``<Model>.fmu`` (`atomic_output`). So builds into one folder may
run at once, a reader never sees a half-written FMU, and a failed or interrupted build
leaves the previous FMU and no temporary (a killed build's is removed by the next build
into that folder after `STALE_TMP_AGE`).

An adapter is a ``fmus/<name>/*.py`` defining a class derived directly from ``Fmi2Slave``
(one FMU each; a folder may hold several). The other files of its folder -- helper
modules imported by module name, README, data -- are shipped in its ``resources/``.

CLI: ``dualcrane build-fmus [--out DIR] [ADAPTER.py ...]`` (no adapter: build all, with
:func:`build_all`).  :func:`build_flavor` builds the shipped FMUs of one flavour (python, or
native for this machine's platform only): what a run builds when one of them is missing.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tokenize
import warnings
import zipfile
from pathlib import Path
from typing import Iterable, Sequence
from xml.etree import ElementTree as ET

from dualcrane.core.errors import DualCraneError
from dualcrane.fmu.stamp import (  # noqa: F401  (re-exported)
    VERSION_FILE, VERSION_RE, check_versions, read_fmu_stamp, read_fmu_version, stamp_text, vendored_name)

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # src/dualcrane
PACKAGE_NAME = PACKAGE_DIR.name  # "dualcrane"
PROJECT_ROOT = PACKAGE_DIR.parents[1]  # <repo> in the src layout
FMUS_DIR = PROJECT_ROOT / "fmus"
WRAPPER_DIR = FMUS_DIR / "_wrapper"  # pyfmi2.c, pyfmi2.h, pyfmi2_support.py
PYTHON_ENV_FILE = "python_env.txt"

__all__ = [
    "build_fmu",
    "build_all",
    "build_flavor",
    "FLAVORS",
    "stale_fmus",
    "native_source_key",
    "host_platform",
    "build_paths",
    "adapters_of",
    "adapter_files",
    "imported_modules",
    "BuildPathError",
    "discover_adapters",
    "package_version",
    "source_version",
    "git_source",
    "rename_package",
    "RUNTIME_PARTS",
    "postprocess_model_description",
    "unit_definitions_element",
    "read_fmu_version",
    "read_fmu_stamp",
    "check_versions",
    "find_libpython",
    "find_patchelf",
    "add_libpython_needed",
    "WRAPPER_DIR",
    "python_build_info",
    "find_c_compiler",
    "wrapper_problem",
    "compile_wrapper",
    "python_env_text",
    "atomic_output",
    "check_fmu_file",
    "remove_stale_temporaries",
    "TMP_SUFFIX",
]


# --------------------------------------------------------------------------------------
# Versions
# --------------------------------------------------------------------------------------
def package_version(package_dir: Path = PACKAGE_DIR) -> str:
    """``__version__`` parsed from ``<package_dir>/__init__.py`` (not imported)."""
    text = (Path(package_dir) / "__init__.py").read_text(encoding="utf-8")
    m = VERSION_RE.search(text)
    if not m:
        raise ValueError(f"no __version__ in {package_dir}/__init__.py")
    return m.group(1)


#: What an FMU vendors of the package: the physics core and the FMU runtime the adapters
#: import, nothing else (no master, CLI, plots or this build module), so that an FMU's stamp
#: changes only when code it runs changes.
RUNTIME_PARTS = ("__init__.py", "core", "fmu/__init__.py", "fmu/runtime.py", "fmu/controller.py", "fmu/interface.py",
                 "fmu/stamp.py")


def _vendorable(rel_parts: Sequence[str]) -> bool:
    """Whether a file at these path parts (relative to the package) is vendored: not in a
    cache, not hidden, not build metadata, not compiled."""
    return not (any(part == "__pycache__" or part.startswith(".") or part.endswith(".egg-info")
                    for part in rel_parts) or rel_parts[-1].endswith((".pyc", ".pyo")))


def _tree_files(root: Path, parts: Sequence[str] | None = RUNTIME_PARTS) -> list[Path]:
    """The files of the package tree ``root`` an FMU vendors (``parts``; None: all),
    without caches and hidden files, sorted."""
    root = Path(root)
    bases = [root] if parts is None else [root / part for part in parts]
    out = set()
    for base in bases:
        for p in ([base] if base.is_file() else base.rglob("*")):
            if p.is_file() and _vendorable(p.relative_to(root).parts):
                out.add(p)
    return sorted(out)


def _snapshot(root: Path, parts: Sequence[str] | None = RUNTIME_PARTS) -> list[tuple[str, bytes]]:
    """(posix path relative to ``root``, bytes) of every vendored file, read once: the hash,
    the dirty check and the copy all see the same bytes even while the tree is edited."""
    root = Path(root)
    return [(p.relative_to(root).as_posix(), p.read_bytes()) for p in _tree_files(root, parts)]


def _snapshot_sha256(snapshot: Iterable[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for rel, data in snapshot:
        h.update(rel.encode() + b"\0")
        h.update(data + b"\0")
    return h.hexdigest()


def _tree_sha256(root: Path, parts: Sequence[str] | None = RUNTIME_PARTS) -> str:
    """sha256 of the vendored tree (paths and contents) of the package at ``root``."""
    return _snapshot_sha256(_snapshot(root, parts))


# --------------------------------------------------------------------------------------
# The version stamp from git
# --------------------------------------------------------------------------------------
def _git(args: Sequence[str], cwd: Path) -> str | None:
    """stdout of ``git args`` in ``cwd``, None if git is missing or fails."""
    try:
        proc = subprocess.run(["git", *args], cwd=str(cwd), capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout if proc.returncode == 0 else None


def _git_blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def git_source(package_dir: Path = PACKAGE_DIR, snapshot: Sequence[tuple[str, bytes]] | None = None,
               parts: Sequence[str] = RUNTIME_PARTS) -> tuple[str, bool] | None:
    """``(short commit, dirty)`` of the git checkout that holds ``package_dir``, or None
    outside a git work tree (or without a commit, or without git). ``dirty``: the vendored
    tree (``snapshot``, default: read now) differs from HEAD's, byte for byte -- a
    modified, added or deleted vendored file; changes elsewhere in the checkout do not count."""
    package_dir = Path(package_dir).resolve()
    top = _git(["rev-parse", "--show-toplevel"], package_dir)
    head = _git(["rev-parse", "--short", "HEAD"], package_dir) if top else None
    if not head:
        return None
    try:
        prefix = package_dir.relative_to(Path(top.strip()).resolve()).as_posix()
    except ValueError:
        return None
    prefix = "" if prefix == "." else prefix + "/"
    listing = _git(["ls-tree", "-r", "-z", "--full-tree", "HEAD", "--", *[prefix + part for part in parts]],
                   package_dir)
    if listing is None:
        return None
    committed = {}
    for entry in listing.split("\0"):
        if not entry:
            continue
        meta, path = entry.split("\t", 1)
        _mode, kind, oid = meta.split()
        rel = path[len(prefix):]
        if kind == "blob" and path.startswith(prefix) and _vendorable(rel.split("/")):
            committed[rel] = oid
    snapshot = _snapshot(package_dir, parts) if snapshot is None else snapshot
    working = {rel: _git_blob_id(data) for rel, data in snapshot}
    return head.strip(), working != committed


def source_version(package_dir: Path = PACKAGE_DIR,
                   snapshot: Sequence[tuple[str, bytes]] | None = None) -> str:
    """The version stamped into an FMU: the package's ``__version__`` plus the git commit
    of its checkout as a PEP 440 local label, ``0.1.0+g<short hash>``, with ``.dirty``
    when the vendored tree differs from HEAD (`git_source`); just ``__version__`` outside
    a git checkout (e.g. an installed package)."""
    version = package_version(package_dir)
    src = git_source(package_dir, snapshot)
    if src is None:
        return version
    label = f"g{src[0]}" + (".dirty" if src[1] else "")
    return f"{version}.{label}" if "+" in version else f"{version}+{label}"


# --------------------------------------------------------------------------------------
# Renaming the vendored package
# --------------------------------------------------------------------------------------
#: calls whose first argument names a module: a literal "dualcrane..." there is not renamed
_IMPORT_CALLS = {"import_module", "__import__", "find_spec", "find_module", "run_module", "reload"}


def _fstring_names(tok: tokenize.TokenInfo, old: str) -> list[tuple[int, int]]:
    """(row, column) of the names ``old`` in the replacement fields of an f-string token
    (before Python 3.12 the tokenizer returns an f-string as one STRING token)."""
    prefix = re.match(r"[A-Za-z]*", tok.string).group(0)
    if "f" not in prefix.lower() or old not in tok.string:
        return []
    lines = tok.string.split("\n")
    out = []
    for node in ast.walk(ast.parse(tok.string, mode="eval")):
        if isinstance(node, ast.Name) and node.id == old:
            col = len(lines[node.lineno - 1].encode()[:node.col_offset].decode())  # ast: UTF-8 bytes
            out.append((tok.start[0] + node.lineno - 1, col + (tok.start[1] if node.lineno == 1 else 0)))
    return out


def rename_package(source: str, new: str, old: str = PACKAGE_NAME) -> str:
    """``source`` with every NAME token ``old`` replaced by ``new`` (``import dualcrane``,
    ``from dualcrane.core import x``, ``dualcrane.__path__``, a name inside an f-string's
    replacement field). Everything else is kept character for character: strings,
    comments, docstrings, other names that merely contain ``old`` (``dualcrane_plant``),
    line endings. Uses the stdlib ``tokenize``."""
    lines = io.StringIO(source).readlines()
    starts = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.NAME and tok.string == old:
            starts.add(tok.start)
        elif tok.type == tokenize.STRING:
            starts.update(_fstring_names(tok, old))
    for row, col in sorted(starts, reverse=True):  # right to left: earlier columns stay valid
        line = lines[row - 1]
        if line[col:col + len(old)] != old:  # cannot happen: tokenize and ast agree on positions
            raise ValueError(f"line {row}, column {col}: expected {old!r} in {line!r}")
        lines[row - 1] = line[:col] + new + line[col + len(old):]
    return "".join(lines)


def _plain_references(source: str, old: str = PACKAGE_NAME) -> list[str]:
    """What still reaches the package ``old`` in renamed code: imports and names the
    tokenizer did not see (inside an f-string before Python 3.12) and module names given
    as string literals to import functions. Empty for clean code."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [f"line {node.lineno}: import {a.name}" for a in node.names
                      if a.name == old or a.name.startswith(old + ".")]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module and (
                node.module == old or node.module.startswith(old + ".")):
            found.append(f"line {node.lineno}: from {node.module} import ...")
        elif isinstance(node, ast.Name) and node.id == old:
            found.append(f"line {node.lineno}: name {old!r}")
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            fn = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", None)
            arg = node.args[0].value
            if fn in _IMPORT_CALLS and isinstance(arg, str) and (arg == old or arg.startswith(old + ".")):
                found.append(f"line {node.lineno}: {fn}({arg!r})")
    return found


def _renamed_module(data: bytes, new: str, origin) -> bytes:
    """The bytes of a Python file with the package renamed (its own source encoding);
    raises ValueError if something would still reach the host's package."""
    encoding, _ = tokenize.detect_encoding(io.BytesIO(data).readline)
    try:
        text = rename_package(data.decode(encoding), new)
        left = _plain_references(text)
    except (SyntaxError, tokenize.TokenError, UnicodeDecodeError) as exc:
        raise ValueError(f"{origin}: cannot rename the package in this file: {exc}") from exc
    if left:
        raise ValueError(f"{origin}: the FMU would import the host's {PACKAGE_NAME} instead of its vendored copy "
                         f"({'; '.join(left)}): use import statements (`import {PACKAGE_NAME}...`, "
                         f"`from {PACKAGE_NAME}... import`) and plain names, which the build renames")
    return text.encode(encoding)


def _write_renamed(snapshot: Iterable[tuple[str, bytes]], dest: Path, new: str, origin: Path) -> None:
    """Write a snapshot under ``dest``, ``*.py`` files renamed (`_renamed_module`)."""
    for rel, data in snapshot:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(_renamed_module(data, new, origin / rel) if rel.endswith(".py") else data)


def _stage_project_file(path: Path, dest_dir: Path, new: str) -> Path:
    """What goes into ``resources/`` for one project file: a ``*.py`` file (or a folder
    with ``*.py`` files) renamed into ``dest_dir``, anything else as it is."""
    path = Path(path)
    if path.is_dir():
        snapshot = _snapshot(path, None)
        if not any(rel.endswith(".py") for rel, _ in snapshot):
            return path
        target = dest_dir / path.name
        _write_renamed(snapshot, target, new, path)
        return target
    if path.suffix != ".py":
        return path
    target = dest_dir / path.name
    target.write_bytes(_renamed_module(path.read_bytes(), new, path))
    return target


# --------------------------------------------------------------------------------------
# Units and modelDescription post-processing (stdlib only)
# --------------------------------------------------------------------------------------
def _units_table() -> dict:
    from dualcrane.fmu.runtime import UNITS  # same package; no pythonfmu import at module level

    return UNITS


def _num(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def unit_definitions_element(unit_names: Iterable[str]) -> ET.Element:
    """``<UnitDefinitions>`` for the given unit names (sorted), FMI 2.0 syntax."""
    table = _units_table()
    root = ET.Element("UnitDefinitions")
    for name in sorted(set(unit_names)):
        if name not in table:
            raise ValueError(f"unknown unit {name!r}")
        base, displays, _ = table[name]
        u = ET.SubElement(root, "Unit", name=name)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in base.items()})
        for dname, (factor, offset) in displays.items():
            attrs = {"name": dname, "factor": repr(float(factor))}
            if offset:
                attrs["offset"] = repr(float(offset))
            ET.SubElement(u, "DisplayUnit", attrs)
    return root


def _insert_after(root: ET.Element, new: ET.Element, after: Sequence[str]) -> None:
    idx = 0
    for i, child in enumerate(list(root)):
        if child.tag in after:
            idx = i + 1
    root.insert(idx, new)


def postprocess_model_description(xml_bytes: bytes, meta: dict, *, version: str,
                                  generation_tool: str) -> bytes:
    """Rewrite pythonfmu's modelDescription.xml using the ``fmuvars.metadata`` dict."""
    from dualcrane.fmu.runtime import default_initial

    root = ET.fromstring(xml_bytes)
    root.set("version", version)
    root.set("generationTool", generation_tool)
    if not root.get("description") and meta.get("description"):
        root.set("description", meta["description"])

    by_name = {v["name"]: v for v in meta["variables"]}
    svs = root.findall("ModelVariables/ScalarVariable")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    missing = [sv.get("name") for sv in svs if sv.get("name") not in by_name]
    if missing:
        raise ValueError(f"variables not registered through fmuvars.register (no unit/description): {missing}")

    used_units = set()
    outputs, initial_unknowns = [], []
    for i, sv in enumerate(svs, start=1):
        m = by_name[sv.get("name")]
        sv.set("description", m["description"])
        typ = sv[0]
        if typ.tag == "Real":
            typ.set("unit", m["unit"])
            used_units.add(m["unit"])
            if m["display_unit"]:
                typ.set("displayUnit", m["display_unit"])
            value = m.get("value")
            if typ.get("start") is not None and isinstance(value, (int, float)):
                typ.set("start", repr(float(value)))  # pythonfmu writes only 16 digits
        causality = sv.get("causality", "local")
        variability = sv.get("variability", "continuous")
        initial = sv.get("initial") or default_initial(causality, variability)
        if causality == "output":
            outputs.append((i, m))
            if initial in ("approx", "calculated"):
                initial_unknowns.append(i)
        elif causality == "calculatedParameter":
            initial_unknowns.append(i)

    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    if used_units:
        _insert_after(root, unit_definitions_element(used_units), ("ModelExchange", "CoSimulation"))

    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for i, m in outputs:
            attrs = {"index": str(i)}
            if m.get("depends_on") is not None:
                deps = []
                for dep in m["depends_on"]:
                    if dep not in index or by_name[dep]["causality"] != "input":
                        raise ValueError(f"{m['name']}: depends_on entry {dep!r} is not an input")
                    deps.append(index[dep])
                attrs["dependencies"] = " ".join(str(d) for d in sorted(deps))
            ET.SubElement(node, "Unknown", attrs)
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for i in initial_unknowns:
            ET.SubElement(node, "Unknown", index=str(i))

    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# --------------------------------------------------------------------------------------
# Atomic outputs: several processes may build into one folder at once (a sweep's workers,
# two CLI runs, `dualcrane run` while `build-fmus` runs), and a build may be interrupted.
# Every FMU (and wrapper binary) is written to a temporary file of a unique name in its
# destination folder, checked, and renamed over the destination (os.replace, atomic on one
# file system): a reader sees the old file or the new one, never a half-written one, and
# a failed build leaves the previous file as it was.
# --------------------------------------------------------------------------------------
#: Suffix of a build's temporary file in the destination folder (``<Model>.<random>.fmu.tmp``).
TMP_SUFFIX = ".fmu.tmp"
#: A temporary older than this (s) is a leftover of a killed build (a live build writes
#: its temporary within seconds): the next build into that folder removes it.
STALE_TMP_AGE = 3600.0
_UMASK: list = []


def _umask() -> int:
    if not _UMASK:  # os.umask can only be read by setting it: once per process
        old = os.umask(0o022)
        os.umask(old)
        _UMASK.append(old)
    return _UMASK[0]


def remove_stale_temporaries(folder: Path, max_age: float = STALE_TMP_AGE,
                             patterns: Sequence[str] = ("*" + TMP_SUFFIX, "*.so.tmp")) -> list[Path]:
    """Remove the build temporaries in ``folder`` last modified more than ``max_age``
    seconds ago (left by a build killed before its cleanup ran); returns them. Younger ones
    may belong to a build running now and are kept."""
    now = time.time()
    removed = []
    for pattern in patterns:
        for p in Path(folder).glob(pattern):
            try:
                if now - p.lstat().st_mtime > max_age:
                    p.unlink()
                    removed.append(p)
            except FileNotFoundError:  # another build removed or renamed it meanwhile
                pass
    return removed


def check_fmu_file(path: Path) -> None:
    """Raise ValueError unless ``path`` is a complete zip (every member's CRC checks) with
    a parseable ``modelDescription.xml``."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            if bad is not None:
                raise ValueError(f"{path}: member {bad} is corrupt")
            ET.fromstring(zf.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError, ET.ParseError, OSError) as exc:
        raise ValueError(f"{path}: not a complete FMU ({exc})") from exc


@contextlib.contextmanager
def atomic_output(dest: Path, *, suffix: str = TMP_SUFFIX, check=check_fmu_file):
    """``with atomic_output(dest) as tmp: <write tmp>``: ``tmp`` is a new file of a unique
    name in ``dest``'s folder (mkstemp); when the block ends normally it is checked
    (``check(tmp)``, default `check_fmu_file`; None: no check), flushed to disk and renamed
    over ``dest``. On any exit (an exception, KeyboardInterrupt, SystemExit from SIGTERM in
    a build subprocess) the temporary is removed and ``dest`` is untouched. Stale
    temporaries of killed builds in that folder are removed first (`remove_stale_temporaries`)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(dest.parent)
    fd, name = tempfile.mkstemp(dir=dest.parent, prefix=dest.stem + ".", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if check is not None:
            check(tmp)
        with open(tmp, "rb") as f:  # the data on disk before the name points at it
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; a built file is a normal file
        os.replace(tmp, dest)
    finally:
        try:
            tmp.unlink()
        except FileNotFoundError:  # renamed into place
            pass


def _atomic_copy(src: Path, dest: Path, *, check=None) -> Path:
    """Copy ``src`` to ``dest`` through `atomic_output` (a shared binary or FMU)."""
    dest = Path(dest)
    with atomic_output(dest, suffix=dest.suffix + ".tmp", check=check) as tmp:
        shutil.copyfile(src, tmp)
    return dest


def _rewrite_zip(fmu_path: Path, replace: dict[str, bytes], dest: Path | None = None) -> Path:
    """Write the zip ``fmu_path`` with the members ``replace`` replaced or added to
    ``dest`` (default: ``fmu_path`` itself), atomically (`atomic_output`); returns ``dest``."""
    dest = Path(dest) if dest is not None else Path(fmu_path)
    with atomic_output(dest) as tmp:
        with zipfile.ZipFile(fmu_path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            names = zin.namelist()
            for name in names:
                data = replace.get(name)
                zout.writestr(name, data if data is not None else zin.read(name))
            for name, data in replace.items():
                if name not in names:
                    zout.writestr(name, data)
    return dest


# --------------------------------------------------------------------------------------
# Build
# --------------------------------------------------------------------------------------
_RESERVED = {"dualcrane", "pythonfmu", "numpy", "scipy", "fmpy", "matplotlib", "slavemodule"}


def _check_adapter_name(adapter: Path) -> None:
    import importlib.util

    stem = adapter.stem
    if not stem.isidentifier():
        raise ValueError(f"adapter file name {stem!r}.py is not a Python identifier")
    clash = stem in _RESERVED or stem in sys.stdlib_module_names or re.fullmatch(r"dualcrane_[0-9a-f]{12}", stem)
    if not clash and stem not in sys.modules:
        try:
            spec = importlib.util.find_spec(stem)
        except (ImportError, ValueError):
            spec = None
        # a namespace package (a plain folder of that name, e.g. the variant's own folder in the
        # working directory) never shadows a module: the import system tries it last
        clash = spec is not None and spec.origin is not None and Path(spec.origin).resolve() != adapter.resolve()
    if clash:
        raise ValueError(
            f"adapter module name {stem!r} would shadow/clash with an installed module: all FMUs "
            "share one interpreter and pythonfmu imports the adapter by module name")


def build_fmu(
    adapter_script: Path,
    out_dir: Path,
    *,
    project_files: Iterable[Path] | None = None,
    version: str | None = None,
    package_dir: Path = PACKAGE_DIR,
    isolated: bool = True,
    python: str | None = None,
    wrapper: str | None = None,
    wrapper_binary: Path | None = None,
) -> Path:
    """Build one FMU from ``adapter_script`` into ``out_dir`` and return its path.

    Atomic and safe to run concurrently with other builds into ``out_dir``: the FMU
    appears complete under its name or not at all (`atomic_output`; the module docstring).

    Args:
        adapter_script: the pythonfmu adapter (one ``Fmi2Slave`` subclass using fmuvars).
        out_dir: destination folder (created); the FMU is ``<ClassName>.fmu``.
        project_files: extra files/folders copied into ``resources/``; None (default): the
            adapter's own (`adapter_files`: its folder's helpers, README and data, and the
            modules it imports from a shipped adapter folder).
        version: version stamp; default `source_version` (``__version__`` of the vendored
            package + the git commit of its checkout, ``.dirty`` if the vendored tree
            differs from it). Checks compare the vendored tree's sha256, not this string.
        package_dir: the ``dualcrane`` package directory to vendor (default: this one).
        isolated: run the build in a fresh ``python`` subprocess (default True) with
            ``package_dir``'s parent first on PYTHONPATH.
        python: interpreter for the subprocess (default ``sys.executable``).
        wrapper: the FMU's binary: ``"own"`` (our ``fmus/_wrapper/pyfmi2.c``, linked
            against ``python``'s libpython), ``"pythonfmu"`` (pythonfmu's prebuilt
            binary), or None = ``"own"`` if it can be built here (C compiler, shared
            libpython, Python.h), else ``"pythonfmu"`` with a warning on stderr.
        wrapper_binary: a binary from :func:`compile_wrapper` to use (skips compiling).
    """
    adapter_script = Path(adapter_script).resolve()
    out_dir = Path(out_dir).resolve()
    package_dir = Path(package_dir).resolve()
    _check_adapter_name(adapter_script)
    if project_files is None:
        project_files = adapter_files(adapter_script)
    project_files = [str(Path(p).resolve()) for p in project_files]
    wrap = _resolve_wrapper(wrapper, python if isolated else None, wrapper_binary)
    if not isolated:
        return _build_in_process(adapter_script, out_dir, project_files, version, package_dir, wrap)

    args = {"adapter": str(adapter_script), "out": str(out_dir), "project_files": project_files,
            "version": version, "package_dir": str(package_dir), "wrapper": wrap}
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(package_dir.parent)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("PYTHONHOME", None)
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # keep __pycache__ out of fmus/ and src/
    # SIGTERM ends the child through SystemExit, so its cleanup (the temporary FMU in
    # out_dir, `atomic_output`) runs; an interrupted parent terminates the child that way
    code = ("import json, signal, sys; signal.signal(signal.SIGTERM, lambda *_: sys.exit(143)); "
            "from dualcrane.fmu.build import _build_in_process as b; "
            "a = json.loads(sys.argv[1]); "
            "p = b(a['adapter'], a['out'], a['project_files'], a['version'], a['package_dir'], a['wrapper']); "
            "print('FMUBUILD-RESULT ' + str(p))")
    proc = subprocess.Popen([python or sys.executable, "-c", code, json.dumps(args)],
                            cwd=str(adapter_script.parent), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = proc.communicate()
    except BaseException:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        raise
    lines = [ln for ln in stdout.splitlines() if ln.startswith("FMUBUILD-RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"building {adapter_script} failed (rc={proc.returncode}):\n"
                           f"{stdout}\n{stderr}")
    return Path(lines[-1].split(" ", 1)[1])


def _build_in_process(adapter_script, out_dir, project_files, version, package_dir, wrapper=None) -> Path:
    import pythonfmu
    from pythonfmu.builder import FmuBuilder, get_model_class

    from dualcrane.fmu import runtime as fmuvars

    adapter_script, out_dir, package_dir = Path(adapter_script), Path(out_dir), Path(package_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    snapshot = _snapshot(package_dir)
    sha = _snapshot_sha256(snapshot)
    package = vendored_name(sha)
    version = version or source_version(package_dir, snapshot)
    before = {m for m in sys.modules if m == package or m.startswith(package + ".")}

    with tempfile.TemporaryDirectory(prefix="fmubuild_") as tmp:
        stage = Path(tmp)
        vendored = stage / package
        _write_renamed(snapshot, vendored, package, package_dir)
        (stage / VERSION_FILE).write_text(stamp_text(version, sha, package, str(adapter_script.parent.resolve())))
        code = stage / "code"  # the adapter and its helper modules, renamed like the package
        code.mkdir()
        staged_adapter = code / adapter_script.name
        staged_adapter.write_bytes(_renamed_module(adapter_script.read_bytes(), package, adapter_script))
        staged_files = [_stage_project_file(Path(p), code, package) for p in project_files]

        # the unit/description map, from the adapter's source (the checkout's package)
        # (the folders of the modules it imports from elsewhere, e.g. a shipped adapter, after its own)
        for folder in reversed([adapter_script.parent] + [Path(p).parent for p in project_files
                                                          if str(p).endswith(".py")]):
            if str(folder) not in sys.path:
                sys.path.insert(0, str(folder))
        cls = get_model_class(adapter_script)
        instance = cls(instance_name="fmubuild", resources=str(adapter_script.parent))
        meta = fmuvars.metadata(instance)
        options = {}
        if meta["state"]:
            options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}

        # pythonfmu instantiates the renamed adapter on the renamed copy (a first check that
        # the artefact's code imports) and zips the staged files into resources/. It writes
        # <dest>/<Model>.fmu in place, so its dest is a private folder: only the finished,
        # post-processed FMU reaches out_dir, by an atomic rename (`_rewrite_zip`)
        private = stage / "pythonfmu_out"
        try:
            raw = FmuBuilder.build_FMU(
                staged_adapter, dest=private,
                project_files=[vendored, stage / VERSION_FILE, *staged_files],
                **options)
        finally:  # an in-process build leaves no module of the staged copy behind
            for m in [m for m in sys.modules if (m == package or m.startswith(package + ".")) and m not in before]:
                del sys.modules[m]
            sys.path[:] = [p for p in sys.path if p != str(code)]

        raw = Path(raw)
        wrapper = wrapper or {"kind": "pythonfmu"}
        tool = f"PythonFMU {pythonfmu.__version__} + dualcrane.fmu.build (dualcrane {version})"
        if wrapper["kind"] == "own":
            tool += f" + {wrapper['id']} wrapper"
        with zipfile.ZipFile(raw) as zf:
            xml = zf.read("modelDescription.xml")
        new_xml = postprocess_model_description(xml, meta, version=version, generation_tool=tool)
        replace = {"modelDescription.xml": new_xml}
        if wrapper["kind"] == "own":
            cs = ET.fromstring(new_xml).find("CoSimulation")
            ident = cs.get("modelIdentifier")
            replace[f"binaries/linux64/{ident}.so"] = Path(wrapper["binary"]).read_bytes()
            replace[f"resources/{PYTHON_ENV_FILE}"] = wrapper["env"].encode()
        return _rewrite_zip(raw, replace, dest=out_dir.resolve() / raw.name)


#: Direct base classes that make a class an FMU model: pythonfmu's and the controller base
#: (dualcrane.fmu.controller.ControllerBase, itself an Fmi2Slave).
MODEL_BASES = ("Fmi2Slave", "ControllerBase")
#: Files of an adapter's folder that never go into its FMU: tests (the `new-controller`
#: template writes one beside the adapter).
_TEST_FILE = re.compile(r"(test_.*|.*_test|conftest)\.py")


def _shipped_module_dirs() -> list[Path]:
    """The folders of the shipped adapters (fmus/<name>/, not ``_*``): where an adapter's
    import of a shipped adapter or helper module (``from ik_controller import
    IKController``) is resolved when its own folder does not have the module."""
    if not FMUS_DIR.is_dir():
        return []
    return sorted(p for p in FMUS_DIR.iterdir() if p.is_dir() and not p.name.startswith(("_", ".")))


def _resolve_module(name: str, folder: Path) -> Path | None:
    """``<name>.py`` in ``folder``, else in a sibling folder (a tree laid out like fmus/:
    its own copy of a shipped adapter wins), else in a shipped adapter folder; None
    (stdlib, a package, the vendored dualcrane: not a module the FMU must ship)."""
    if name == PACKAGE_NAME:
        return None
    folder = Path(folder)
    siblings = sorted(p for p in folder.parent.iterdir()
                      if p.is_dir() and p != folder and not p.name.startswith(("_", ".")))
    for d in [folder] + siblings + _shipped_module_dirs():
        p = d / f"{name}.py"
        if p.is_file():
            return p.resolve()
    return None


def _parse(path: Path):
    try:
        return ast.parse(Path(path).read_text(encoding="utf-8"))
    except SyntaxError:
        return None


def _top_imports(tree) -> list[tuple[str, list[str]]]:
    """(top-level module name, imported names) of every absolute import in a module."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name.split(".")[0], []) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.append((node.module.split(".")[0], [a.name for a in node.names] if "." not in node.module else []))
    return out


def _model_class_names(path: Path, _seen=None) -> set[str]:
    """Names of the top-level classes of ``path`` that are FMU models: derived directly from
    one of `MODEL_BASES`, or from a model class imported from another module the FMU
    ships (its folder or a shipped adapter folder), e.g. ``class Mine(IKController)``."""
    path = Path(path).resolve()
    _seen = set() if _seen is None else _seen
    if path in _seen:
        return set()
    _seen.add(path)
    tree = _parse(path)
    if tree is None:
        return set()
    imported = {}
    for module, names in _top_imports(tree):
        for n in names:
            imported[n] = module
    found = set()
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        for base in node.bases:
            name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", None)
            if name in MODEL_BASES or name in found:
                found.add(node.name)
            elif name in imported:
                src = _resolve_module(imported[name], path.parent)
                if src is not None and name in _model_class_names(src, _seen):
                    found.add(node.name)
    return found


def _defines_fmi2slave_class(source: str) -> bool:
    """True if the module source defines, at top level, a class with one of `MODEL_BASES`
    (or ``<module>.Fmi2Slave``) among its *direct* bases. A mention in a docstring or comment,
    or a mixin meant to be combined with Fmi2Slave in an adapter, does not count."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return "Fmi2Slave" in source  # let the build report the syntax error
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            for base in node.bases:
                name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", None)
                if name in MODEL_BASES:
                    return True
    return False


def _is_adapter(path: Path) -> bool:
    """An adapter is a ``*.py`` (not ``_*``, not a test file) defining an FMU model class
    (`_model_class_names`). Other ``*.py`` files in an FMU folder are helper modules shipped
    in ``resources/``."""
    path = Path(path)
    if path.suffix != ".py" or path.name.startswith("_") or _TEST_FILE.fullmatch(path.name):
        return False
    if _defines_fmi2slave_class(path.read_text(encoding="utf-8")):
        return True
    return bool(_model_class_names(path))


def _helper_files(adapter: Path) -> list[Path]:
    """Files next to ``adapter`` that go into its ``resources/``: everything in the folder
    except adapters, ``_*``, ``.*``, ``__pycache__``, ``native/`` (the C model of the
    native flavour: not what the Python FMU runs) and test files -- helpers, README, data."""
    return sorted(p for p in adapter.parent.iterdir()
                  if p != adapter and not p.name.startswith(("_", ".")) and p.name not in ("__pycache__", "native")
                  and not _TEST_FILE.fullmatch(p.name) and not (p.is_file() and _is_adapter(p)))


def imported_modules(adapter: Path) -> list[Path]:
    """The ``*.py`` modules the adapter imports, directly or through one another, that
    live in its folder, a sibling folder or a shipped adapter folder (`_resolve_module`): they must be in
    its FMU's ``resources/``, adapters among them (a variant of the shipped IK imports
    ``ik_controller``). Sorted; the adapter itself is not included."""
    adapter = Path(adapter).resolve()
    todo, found = [adapter], {}
    while todo:
        path = todo.pop()
        tree = _parse(path)
        if tree is None:
            continue
        for module, _ in _top_imports(tree):
            src = _resolve_module(module, path.parent)
            if src is not None and src != adapter and src not in found:
                found[src] = True
                todo.append(src)
    return sorted(found)


def adapter_files(adapter: Path) -> list[Path]:
    """Everything an adapter's FMU packs besides the adapter: its folder's helper files
    (`_helper_files`) and the modules it imports from elsewhere (`imported_modules`)."""
    adapter = Path(adapter).resolve()
    helpers = _helper_files(adapter)
    have = {p.resolve() for p in helpers}
    return helpers + [p for p in imported_modules(adapter) if p not in have]


def discover_adapters(fmus_dir: Path = FMUS_DIR) -> list[Path]:
    """``fmus/<name>/<adapter>.py`` files defining an Fmi2Slave subclass; folders starting
    with ``_`` are skipped. A folder may hold several adapters (one FMU each) sharing
    helper modules. Module names (adapters and helper ``*.py``) must be unique across
    all FMUs: pythonfmu imports them by module name into the one shared interpreter."""
    adapters = []
    for folder in sorted(p for p in Path(fmus_dir).iterdir() if p.is_dir()):
        if folder.name.startswith(("_", ".")):
            continue
        adapters += sorted(p for p in folder.glob("*.py") if _is_adapter(p))
    return _unique_adapters(adapters)


def _unique_adapters(adapters: list[Path]) -> list[Path]:
    """``adapters`` without byte-identical copies (a copied shipped adapter next to a variant
    that imports it is the same module, built once); refuses two different modules of one
    name, and helper modules of one name with different contents."""
    stems: dict[str, Path] = {}
    unique = []
    for a in adapters:
        if a.stem in stems:
            if stems[a.stem].read_bytes() == a.read_bytes():
                continue
            raise ValueError(f"duplicate adapter module name {a.stem!r}: {stems[a.stem]} and {a} "
                             "(pythonfmu imports adapters by module name into one interpreter)")
        stems[a.stem] = a
        unique.append(a)
    adapters = unique
    helpers: dict[str, Path] = {}
    for a in adapters:
        for h in adapter_files(a):
            if h.suffix != ".py":
                continue
            other = stems.get(h.stem) or helpers.get(h.stem)
            if other is not None and other.resolve() != h.resolve() and other.read_bytes() != h.read_bytes():
                raise ValueError(f"duplicate module name {h.stem!r}: {other} and {h} (helper modules of "
                                 "different FMUs share one sys.modules)")
            helpers[h.stem] = h
    return adapters


def build_all(
    out_dir: Path,
    *,
    fmus_dir: Path = FMUS_DIR,
    version: str | None = None,
    package_dir: Path = PACKAGE_DIR,
    project_files: Iterable[Path] = (),
    isolated: bool = True,
    python: str | None = None,
    wrapper: str | None = None,
) -> list[Path]:
    """Build every adapter found by :func:`discover_adapters` into ``out_dir``; returns
    the paths of the built ``.fmu`` files (in discovery order).

    Other files in an adapter's folder (helper modules, README, data; not ``_*``,
    ``.*``, ``__pycache__`` or other adapters) are added to that FMU's ``resources/``;
    ``project_files`` are added to every FMU. The other arguments are those of
    :func:`build_fmu`; the wrapper binary is compiled once and shared by all FMUs (it
    is the same for every FMU). ``dualcrane build-fmus --out DIR`` calls ``build_all(DIR)``."""
    common = [Path(p) for p in project_files]
    wrap = _resolve_wrapper(wrapper, python, None)
    binary = Path(wrap["binary"]) if wrap["kind"] == "own" else None
    wrapper = wrap["kind"]
    out = []
    for adapter in discover_adapters(fmus_dir):
        extras = adapter_files(adapter) + common
        for h in extras:
            if h.suffix == ".py":
                _check_adapter_name(h)
        out.append(build_fmu(adapter, out_dir, project_files=extras, version=version,
                             package_dir=package_dir, isolated=isolated, python=python,
                             wrapper=wrapper, wrapper_binary=binary))
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise ValueError(f"two adapters produced the same FMU (model class) name: {names}")
    return out


# --------------------------------------------------------------------------------------
# Flavours: what `dualcrane run` builds when one of its FMUs is missing
# --------------------------------------------------------------------------------------
#: the FMU flavours: native (C99 binaries, no Python at run time; the default of the runs)
#: and python (pythonfmu adapters over the Python core: how a controls engineer writes a variant)
FLAVORS = ("native", "python")


def host_platform() -> str:
    """The FMI 2.0 platform folder of this machine (linux64, win64 or darwin64): the one
    native target a run here needs."""
    if sys.platform.startswith("win"):
        return "win64"
    if sys.platform == "darwin":
        return "darwin64"
    return "linux64"


def build_flavor(out_dir: Path, flavor: str, *, targets: Sequence[str] | None = None,
                 fmus_dir: Path = FMUS_DIR, jobs: int | None = None) -> list[Path]:
    """Build dualcrane's shipped FMUs of one flavour into ``out_dir``; returns their paths.

    ``python``: `build_all`.  ``native``: the C models of ``fmus/<name>/native``
    (`dualcrane.fmu.native`) for ``targets`` (default: only `host_platform`, which is all a
    run on this machine loads, and a third of the time of all three), each with the
    variables of its Python twin's modelDescription; those twins are built into a private
    temporary folder first (the modelDescription is generated from the adapters, so it is
    always current) and are not kept.  The zig compilations run in ``jobs`` threads
    (default: the number of CPUs, at most 4): each is a subprocess."""
    import concurrent.futures

    from dualcrane.fmu import native  # native imports this module: import it when used

    if flavor not in FLAVORS:
        raise ValueError(f"flavor must be one of {', '.join(FLAVORS)}, not {flavor!r}")
    out_dir = Path(out_dir)
    if flavor == "python":
        return build_all(out_dir, fmus_dir=fmus_dir)
    targets = tuple(targets or (host_platform(),))
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dualcrane-twins-") as tmp:
        twins = {p.stem: p for p in build_all(Path(tmp), fmus_dir=fmus_dir)}
        todo = [(mid, Path(fmus_dir) / folder) for mid, folder in native.MODEL_FOLDERS.items()
                if mid in twins and any((Path(fmus_dir) / folder).glob("*.c"))]
        workers = max(1, min(jobs or min(os.cpu_count() or 1, 4), len(todo) or 1))
        key = native_source_key(fmus_dir)  # before the build: the sources it reads
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(native.build_native_fmu, model, twins[mid], out_dir / f"{mid}.fmu", targets)
                       for mid, model in todo]
            built = [f.result() for f in futures]
    _write_native_manifest(out_dir, key, built)
    return built


# --------------------------------------------------------------------------------------
# Stale FMUs: ours, built from other sources than the checkout's (after a `git pull`)
# --------------------------------------------------------------------------------------
#: in a native build folder: the source key each native FMU `build_flavor` wrote was built
#: from (a native FMU holds its binaries and modelDescription only, no stamp file)
NATIVE_MANIFEST = ".dualcrane-native.json"


def native_source_key(fmus_dir: Path = FMUS_DIR, package_dir: Path = PACKAGE_DIR) -> str:
    """sha256 of what a native FMU is built from: the vendored tree (its Python twin's
    modelDescription is generated from it), the adapters' folders and the C sources
    (fmus/_native, fmus/<name>/native), caches and hidden files left out."""
    h = hashlib.sha256(_tree_sha256(package_dir).encode() + b"\0")
    root = Path(fmus_dir)
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        rel = f.relative_to(root)
        if not _vendorable(rel.parts) or rel.parts[0] in ("_toy", "_wrapper"):
            continue
        h.update(rel.as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _md_attrs(fmu: Path) -> dict:
    with zipfile.ZipFile(fmu) as zf:
        return dict(ET.fromstring(zf.read("modelDescription.xml")).attrib)


def _write_native_manifest(out_dir: Path, key: str, fmus: Iterable[Path]) -> None:
    path = Path(out_dir) / NATIVE_MANIFEST
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        old = {}
    entries = dict(old.get("fmus", {})) if isinstance(old, dict) else {}
    for f in fmus:
        entries[Path(f).stem] = {"guid": _md_attrs(Path(f)).get("guid"), "key": key}
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"fmus": entries}, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)  # atomic: concurrent builds into one folder


def stale_fmus(folder: Path, flavor: str, names: Iterable[str], *, fmus_dir: Path = FMUS_DIR,
               package_dir: Path = PACKAGE_DIR) -> dict:
    """{file name: why} of dualcrane's FMUs ``names`` in ``folder`` that were built from
    other sources than these (missing ones are not listed; anyone else's FMU never is).
    python: the stamp's sha256 of the vendored tree differs from the tree's now.  native:
    `build_flavor` recorded another source key for it (`native_source_key`, the folder's
    `NATIVE_MANIFEST`); one it did not build (``dualcrane build-fmus --flavor native``) is
    judged by its modelDescription version, its Python twin's stamp, against `source_version`
    (the same commit and dirty state: current)."""
    folder = Path(folder)
    present = [folder / n for n in names if (folder / n).is_file()]
    out = {}
    if not present:
        return out
    if flavor == "python":
        tree = _tree_sha256(package_dir)
        for f in present:
            try:
                stamp = read_fmu_stamp(f)
            except Exception:  # noqa: BLE001 - not one of ours (or not an FMU): not ours to rebuild
                continue
            if stamp.get("sha256") != tree:
                out[f.name] = f"built from another core (sha256 {str(stamp.get('sha256'))[:12]}, now {tree[:12]})"
        return out
    try:
        manifest = json.loads((folder / NATIVE_MANIFEST).read_text(encoding="utf-8")).get("fmus", {})
    except (OSError, ValueError, AttributeError):
        manifest = {}
    key = version = None
    for f in present:
        try:
            attrs = _md_attrs(f)
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, ET.ParseError):
            continue
        if attrs.get("generationTool") != "dualcrane native":
            continue
        entry = manifest.get(f.stem) if isinstance(manifest, dict) else None
        if isinstance(entry, dict) and entry.get("guid") == attrs.get("guid"):
            key = key or native_source_key(fmus_dir, package_dir)
            if entry.get("key") != key:
                out[f.name] = "built from other sources (native source key differs)"
            continue
        version = version or source_version(package_dir)
        if attrs.get("version") != version or version.endswith(".dirty"):
            out[f.name] = f"built from version {attrs.get('version')}, the sources are {version}"
    return out


class BuildPathError(DualCraneError, ValueError):
    """A path given to `build_paths` that holds no adapter (a user's mistake: the CLI
    prints the message, no traceback)."""


def adapters_of(path: Path) -> list[Path]:
    """The adapters a user path stands for: an adapter file itself; a folder's own
    adapters (a variant folder of ``dualcrane new-controller``); or, for a folder without
    any, those of its subfolders (a folder laid out like fmus/: `discover_adapters`).
    Raises BuildPathError naming the path when there is none."""
    path = Path(path)
    if not path.exists():
        raise BuildPathError(f"{path}: no such file or folder")
    if path.is_file():
        if not _is_adapter(path):
            raise BuildPathError(f"{path}: not an FMU adapter (no class derived from "
                                 f"{' or '.join(MODEL_BASES)} or from a shipped controller such as IKController)")
        return [path.resolve()]
    own = sorted(p.resolve() for p in path.glob("*.py") if _is_adapter(p))
    found = own or [p.resolve() for p in discover_adapters(path)]
    if not found:
        raise BuildPathError(f"{path}: no FMU adapter in this folder or its subfolders (an adapter is a *.py "
                             f"defining a class derived from {' or '.join(MODEL_BASES)}; `dualcrane new-controller "
                             "NAME` writes one)")
    return found


def build_paths(paths: Iterable[Path], out_dir: Path, *, version: str | None = None,
                package_dir: Path = PACKAGE_DIR, python: str | None = None,
                wrapper: str | None = None) -> list[dict]:
    """Build the FMUs of user paths (`adapters_of`: adapter files, variant folders, folders
    laid out like fmus/) into ``out_dir``: each with its helper files and the modules it
    imports from a shipped adapter folder (`adapter_files`), on the core and FMU runtime
    of ``package_dir``. Never builds anything the paths do not name.

    Returns one record per FMU: ``fmu`` (its path), ``adapter``, ``packed`` (the files put
    into resources/ besides the adapter), ``sources`` (the folders the adapter and its
    modules came from), ``core`` (the package folder vendored)."""
    adapters = _unique_adapters([a for p in paths for a in adapters_of(p)])
    wrap = _resolve_wrapper(wrapper, python, None)
    binary = Path(wrap["binary"]) if wrap["kind"] == "own" else None
    out = []
    for adapter in adapters:
        extras = adapter_files(adapter)
        for h in extras:
            if h.suffix == ".py":
                _check_adapter_name(h)
        fmu = build_fmu(adapter, out_dir, project_files=extras, version=version, package_dir=package_dir,
                        python=python, wrapper=wrap["kind"], wrapper_binary=binary)
        folders = [adapter.parent] + [h.parent for h in extras if h.suffix == ".py"]
        out.append({"fmu": fmu, "adapter": adapter, "packed": extras,
                    "sources": list(dict.fromkeys(f.resolve() for f in folders)), "core": Path(package_dir).resolve()})
    names = [r["fmu"].name for r in out]
    if len(set(names)) != len(names):
        raise BuildPathError(f"two adapters produced the same FMU (model class) name: {names}")
    return out


# --------------------------------------------------------------------------------------
# Our own FMI 2.0 wrapper binary (fmus/_wrapper/pyfmi2.c)
# --------------------------------------------------------------------------------------
_INFO_CODE = r"""
import json, site, sys, sysconfig
cv = sysconfig.get_config_var
try:
    sites = [p for p in site.getsitepackages()]
except AttributeError:
    sites = []
packages = {}
try:
    from importlib.metadata import version
    for name in ("numpy", "scipy"):
        try:
            packages[name] = version(name)
        except Exception:
            pass
except Exception:
    pass
print(json.dumps({
    "version": "%d.%d.%d" % sys.version_info[:3],
    "ldversion": cv("LDVERSION") or cv("VERSION"),
    "include": sysconfig.get_paths()["include"],
    "libdir": cv("LIBDIR"),
    "instsoname": cv("INSTSONAME"),
    "ldlibrary": cv("LDLIBRARY"),
    "shared": bool(cv("Py_ENABLE_SHARED")),
    "cc": cv("CC"),
    "executable": sys.executable,
    "prefix": sys.prefix,
    "base_prefix": sys.base_prefix,
    "site": sites,
    "packages": packages,
}))
"""
_INFO_CACHE: dict = {}
_WRAPPER_CACHE: dict = {}
_WRAPPER_TMP: list = []  # TemporaryDirectory objects living as long as the process


def python_build_info(python: str | None = None) -> dict:
    """Build facts of the interpreter ``python`` (default: this one): version, include
    dir, LIBDIR, libpython names, shared or static, prefixes, site-packages, numpy/scipy
    versions. Queried in a subprocess for another interpreter; cached."""
    key = str(python or sys.executable)
    if key not in _INFO_CACHE:
        if python is None or Path(python).resolve() == Path(sys.executable).resolve():
            import contextlib
            import io

            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                exec(compile(_INFO_CODE, "<python_build_info>", "exec"), {})
            text = buf.getvalue()
        else:
            text = subprocess.run([python, "-c", _INFO_CODE], check=True, capture_output=True, text=True).stdout
        _INFO_CACHE[key] = json.loads(text)
    return dict(_INFO_CACHE[key])


def find_c_compiler(info: dict | None = None) -> str | None:
    """``$CC``, else the compiler Python was built with (sysconfig CC), else cc/gcc/clang."""
    import shlex

    candidates = []
    if os.environ.get("CC"):
        candidates.append(shlex.split(os.environ["CC"])[0])
    if info and info.get("cc"):
        candidates.append(shlex.split(info["cc"])[0])
    candidates += ["cc", "gcc", "clang"]
    for c in candidates:
        path = shutil.which(c)
        if path:
            return path
    return None


def wrapper_problem(python: str | None = None) -> str | None:
    """Why our wrapper cannot be built for ``python`` here (None: it can)."""
    if not sys.platform.startswith("linux"):
        return f"the own wrapper is built for Linux only (this is {sys.platform})"
    try:
        info = python_build_info(python)
    except (OSError, subprocess.CalledProcessError, ValueError) as exc:
        return f"cannot query the Python interpreter {python}: {exc}"
    if find_c_compiler(info) is None:
        return "no C compiler found (set CC or install gcc)"
    if not info["shared"]:
        return "Python is not built with --enable-shared: there is no libpython to link against"
    if not (Path(info["include"]) / "Python.h").is_file():
        return f"Python.h not found in {info['include']} (install the Python development headers)"
    if not (Path(info["libdir"]) / info["ldlibrary"]).exists():
        return f"{info['ldlibrary']} not found in {info['libdir']}"
    for name in ("pyfmi2.c", "pyfmi2.h", "pyfmi2_support.py"):
        if not (WRAPPER_DIR / name).is_file():
            return f"wrapper source {WRAPPER_DIR / name} is missing"
    return None


def _wrapper_sources() -> dict[str, bytes]:
    return {name: (WRAPPER_DIR / name).read_bytes() for name in ("pyfmi2.c", "pyfmi2.h", "pyfmi2_support.py")}


def wrapper_id() -> str:
    """``pyfmi2 <12 hex>``: hash of the wrapper sources (C, header, Python support)."""
    h = hashlib.sha256()
    for name, data in sorted(_wrapper_sources().items()):
        h.update(name.encode() + b"\0" + data + b"\0")
    return "pyfmi2 " + h.hexdigest()[:12]


def _support_header(source: bytes, ident: str) -> str:
    body = ",".join(str(b) for b in source + b"\0")
    tag = ident.split()[-1]
    return ("/* generated by dualcrane.fmu.build from pyfmi2_support.py -- do not edit */\n"
            f'#define PYFMI2_WRAPPER_ID "{ident}"\n'
            f'#define PYFMI2_SUPPORT_NAME "_pyfmi2_support_{tag}"\n'
            f"static const char PYFMI2_SUPPORT_SOURCE[] = {{{body}}};\n")


def compile_wrapper(out_path: Path | None = None, *, python: str | None = None, cc: str | None = None,
                    official_headers: Path | None = None, extra_flags: Sequence[str] = ()) -> Path:
    """Compile ``fmus/_wrapper/pyfmi2.c`` into a shared library for ``python`` (default:
    this interpreter) and return its path (``out_path`` if given, else a cached file that
    lives as long as this process in a private folder; one compilation per
    sources/interpreter/flags). ``out_path`` is written atomically (`atomic_output`).

    Flags come from that interpreter's sysconfig: ``-I INCLUDEPY``, ``-L LIBDIR
    -lpythonX.Y`` with ``-Wl,-rpath,LIBDIR --enable-new-dtags`` (RUNPATH), hidden
    visibility except the fmi2 functions, ``-Bsymbolic``, ``--no-undefined``.
    ``official_headers``: a directory with the standard's fmi2Functions.h to compile
    against instead of our transcription (a conformance check)."""
    problem = wrapper_problem(python)
    if problem:
        raise RuntimeError(f"cannot build the pyfmi2 wrapper: {problem}")
    info = python_build_info(python)
    cc = cc or find_c_compiler(info)
    sources = _wrapper_sources()
    ident = wrapper_id()
    key = (ident, json.dumps(info, sort_keys=True), cc, str(official_headers), tuple(extra_flags))
    cached = _WRAPPER_CACHE.get(key)
    if cached is None or not Path(cached).exists():
        tmp = tempfile.TemporaryDirectory(prefix="pyfmi2_")
        _WRAPPER_TMP.append(tmp)
        work = Path(tmp.name)
        (work / "pyfmi2_support.h").write_text(_support_header(sources["pyfmi2_support.py"], ident))
        cached = work / "pyfmi2.so"
        libdir = info["libdir"]
        cmd = [cc, "-std=gnu11", "-O2", "-g0", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
               "-Wno-unused-parameter", "-Wno-missing-field-initializers",
               "-I", str(work), "-I", str(WRAPPER_DIR), "-I", info["include"]]
        if official_headers is not None:
            cmd += ["-DPYFMI2_OFFICIAL_HEADERS", "-I", str(official_headers)]
        part = work / "pyfmi2.so.part"  # renamed to pyfmi2.so only when the compiler succeeded
        cmd += [*extra_flags, str(WRAPPER_DIR / "pyfmi2.c"), "-o", str(part),
                "-L", libdir, f"-lpython{info['ldversion']}", "-ldl", "-lpthread", "-lm",
                f"-Wl,-rpath,{libdir}", "-Wl,--enable-new-dtags", "-Wl,--no-undefined", "-Wl,-Bsymbolic"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the pyfmi2 wrapper failed:\n{' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
        os.replace(part, cached)
        _WRAPPER_CACHE[key] = cached
    if out_path is None:
        return Path(cached)
    return _atomic_copy(cached, out_path)  # a folder other processes may read or write


def python_env_text(info: dict, ident: str | None = None) -> str:
    """``resources/python_env.txt``: what a C host needs to find the build's Python
    packages (read by the wrapper only when it initializes Python itself)."""
    lines = ["# Python environment this FMU was built with (dualcrane.fmu.build, pyfmi2 wrapper).",
             "# Used only when the host is not Python: the wrapper then adds the site= directories.",
             f"wrapper={ident or wrapper_id()}",
             f"python_version={info['version']}",
             f"libpython={Path(info['libdir']) / (info['instsoname'] or info['ldlibrary'])}",
             f"base_prefix={info['base_prefix']}",
             f"prefix={info['prefix']}"]
    lines += [f"site={d}" for d in info["site"]]
    lines += [f"package={k}=={v}" for k, v in sorted(info.get("packages", {}).items())]
    return "\n".join(lines) + "\n"


def _resolve_wrapper(wrapper: str | None, python: str | None, wrapper_binary: Path | None) -> dict:
    """{"kind": "pythonfmu"} or {"kind": "own", "binary", "env", "id"}."""
    if wrapper not in (None, "auto", "own", "pythonfmu"):
        raise ValueError(f"wrapper must be 'own' or 'pythonfmu' (or None = auto), not {wrapper!r}")
    if wrapper == "pythonfmu":
        return {"kind": "pythonfmu"}
    problem = None if wrapper_binary is not None else wrapper_problem(python)
    if problem:
        if wrapper == "own":
            raise RuntimeError(f"wrapper='own' requested but the pyfmi2 wrapper cannot be built: {problem}")
        warnings.warn(f"dualcrane.fmu.build: {problem}; falling back to pythonfmu's prebuilt binary "
                      "(Python exceptions end in fmi2Fatal, C hosts need LD_PRELOAD; see fmus/README.md)",
                      RuntimeWarning, stacklevel=2)
        return {"kind": "pythonfmu"}
    binary = Path(wrapper_binary) if wrapper_binary is not None else compile_wrapper(python=python)
    ident = wrapper_id()
    return {"kind": "own", "binary": str(binary), "env": python_env_text(python_build_info(python), ident),
            "id": ident}


# --------------------------------------------------------------------------------------
# Non-Python hosts: libpython dependency (prototype)
# --------------------------------------------------------------------------------------
def find_libpython() -> Path:
    """The shared libpython of the running interpreter (raises if Python is static)."""
    import sysconfig

    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise RuntimeError("this Python is not built with --enable-shared: no libpython to depend on")
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = libdir / soname
    if not path.exists():
        raise FileNotFoundError(path)
    return path


def find_patchelf() -> str | None:
    """``patchelf`` on PATH or next to the interpreter (the PyPI ``patchelf`` wheel)."""
    return shutil.which("patchelf") or shutil.which("patchelf", path=str(Path(sys.executable).parent))


def add_libpython_needed(fmu_path: Path, *, out_path: Path | None = None,
                         libpython: Path | None = None, rpath: bool = True,
                         patchelf: str | None = None) -> Path:
    """Record the libpython dependency (DT_NEEDED, optionally DT_RUNPATH) in the FMU's
    ``binaries/linux64/*.so`` so that a C host's ``dlopen`` resolves ``_Py_NoneStruct`` &c.

    Only for pythonfmu's binary (``build_fmu(wrapper="pythonfmu")``): our own wrapper is
    linked against libpython with that RUNPATH and promotes it to RTLD_GLOBAL itself.

    Caveats (see notes): the FMU becomes tied to that Python installation; a host that
    dlopens with RTLD_LOCAL still cannot import C-extension modules such as numpy (their
    Python symbols are looked up in the global scope), so LD_PRELOAD / RTLD_GLOBAL is
    still needed for numpy-based models; the embedded interpreter does not see a venv's
    site-packages unless PYTHONPATH says so.
    """
    fmu_path = Path(fmu_path)
    out_path = Path(out_path) if out_path else fmu_path
    libpython = Path(libpython) if libpython else find_libpython()
    patchelf = patchelf or find_patchelf()
    if not patchelf:
        raise FileNotFoundError("patchelf not found (pip install patchelf, or apt-get install patchelf)")
    replace = {}
    with zipfile.ZipFile(fmu_path) as zf, tempfile.TemporaryDirectory() as tmp:
        for name in zf.namelist():
            if not (name.startswith("binaries/linux64/") and name.endswith(".so")):
                continue
            so = Path(tmp) / Path(name).name
            so.write_bytes(zf.read(name))
            needed = subprocess.run([patchelf, "--print-needed", str(so)], check=True,
                                    capture_output=True, text=True).stdout.split()
            if libpython.name not in needed:
                subprocess.run([patchelf, "--add-needed", libpython.name, str(so)], check=True)
            if rpath:
                current = subprocess.run([patchelf, "--print-rpath", str(so)], check=True,
                                         capture_output=True, text=True).stdout.strip().split(":")
                if str(libpython.parent) not in current:
                    subprocess.run([patchelf, "--add-rpath", str(libpython.parent), str(so)], check=True)
            replace[name] = so.read_bytes()
    if not replace:
        raise FileNotFoundError(f"{fmu_path} has no binaries/linux64/*.so")
    return _rewrite_zip(fmu_path, replace, dest=out_path)
