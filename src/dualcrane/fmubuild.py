"""Build FMI 2.0 co-simulation FMUs from the adapters in ``fmus/<name>/<adapter>.py``.

Physics-independent tooling on top of pythonfmu 0.7.0. pythonfmu and fmpy are imported
lazily inside functions only, so ``import dualcrane.fmubuild`` works without them.

Pipeline of :func:`build_fmu` (by default in a fresh subprocess, so the caller's
``sys.modules`` is not polluted and the checkout's ``src/`` is what gets imported):

1. stage a clean copy of the ``dualcrane`` package (no ``__pycache__``) plus
   ``dualcrane_version.txt`` and hand them to pythonfmu as ``project_files``; they land
   in ``resources/``, which pythonfmu's C wrapper puts at ``sys.path[0]`` before
   importing the adapter, so ``import dualcrane`` works without dualcrane installed;
2. ``pythonfmu.FmuBuilder.build_FMU`` (with ``canGetAndSetFMUstate``/
   ``canSerializeFMUstate`` when the adapter uses ``fmuvars.FmuStateMixin``);
3. instantiate the adapter class once to read the unit/description map recorded by
   ``fmuvars.register`` and rewrite modelDescription.xml inside the zip: version stamp,
   ``<UnitDefinitions>``, ``unit``/``displayUnit``/``description`` on every variable,
   round-trip ``start`` values, and a complete ``<ModelStructure>`` (Outputs with
   optional dependencies + InitialUnknowns), so that ``fmpy.validate_fmu`` is clean.

An adapter is a ``fmus/<name>/*.py`` defining a class derived directly from ``Fmi2Slave``
(one FMU each; a folder may hold several). The other files of its folder -- helper
modules imported by module name, README, data -- are shipped in its ``resources/``.

CLI: ``python -m dualcrane.fmubuild [-o OUT] [ADAPTER.py ...]`` (no adapter: build all);
``dualcrane build-fmus --out DIR`` calls :func:`build_all`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable, Sequence
from xml.etree import ElementTree as ET

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGE_NAME = PACKAGE_DIR.name  # "dualcrane"
PROJECT_ROOT = PACKAGE_DIR.parents[1]  # <repo> in the src layout
FMUS_DIR = PROJECT_ROOT / "fmus"
VERSION_FILE = "dualcrane_version.txt"
_VERSION_RE = re.compile(r"""^__version__\s*=\s*['"]([^'"]+)['"]""", re.M)
_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", "*.egg-info", ".*")

__all__ = [
    "build_fmu",
    "build_all",
    "discover_adapters",
    "package_version",
    "postprocess_model_description",
    "unit_definitions_element",
    "read_fmu_version",
    "read_fmu_stamp",
    "check_versions",
    "find_libpython",
    "find_patchelf",
    "add_libpython_needed",
]


# --------------------------------------------------------------------------------------
# Versions
# --------------------------------------------------------------------------------------
def package_version(package_dir: Path = PACKAGE_DIR) -> str:
    """``__version__`` parsed from ``<package_dir>/__init__.py`` (not imported)."""
    text = (Path(package_dir) / "__init__.py").read_text(encoding="utf-8")
    m = _VERSION_RE.search(text)
    if not m:
        raise ValueError(f"no __version__ in {package_dir}/__init__.py")
    return m.group(1)


def _tree_files(root: Path) -> list[Path]:
    out = []
    for p in sorted(Path(root).rglob("*")):
        rel = p.relative_to(root)
        if p.is_file() and not any(part == "__pycache__" or part.startswith(".") or part.endswith(".egg-info")
                                   for part in rel.parts) and p.suffix not in (".pyc", ".pyo"):
            out.append(p)
    return out


def _tree_sha256(root: Path) -> str:
    h = hashlib.sha256()
    for p in _tree_files(root):
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()


def read_fmu_stamp(fmu_path: Path) -> dict:
    """Version stamp of a built FMU: ``version`` (resources/dualcrane_version.txt),
    ``sha256`` of the vendored package, and the modelDescription ``version`` and
    ``generationTool`` attributes. Raises ValueError if the two version records disagree."""
    with zipfile.ZipFile(fmu_path) as zf:
        lines = zf.read(f"resources/{VERSION_FILE}").decode().split()
        root = ET.fromstring(zf.read("modelDescription.xml"))
    stamp = {
        "version": lines[0],
        "sha256": next((ln.split(":", 1)[1] for ln in lines[1:] if ln.startswith("sha256:")), None),
        "xml_version": root.get("version"),
        "generationTool": root.get("generationTool"),
    }
    if stamp["xml_version"] != stamp["version"]:
        raise ValueError(f"{fmu_path}: version.txt {stamp['version']!r} != modelDescription "
                         f"version {stamp['xml_version']!r}")
    return stamp


def read_fmu_version(fmu_path: Path) -> str:
    """The dualcrane version an FMU was built from (a master refuses a mix)."""
    return read_fmu_stamp(fmu_path)["version"]


def check_versions(fmu_paths: Iterable[Path]) -> str:
    """Return the common version of the FMUs or raise ValueError naming the mix."""
    versions = {str(p): read_fmu_version(p) for p in fmu_paths}
    if len(set(versions.values())) > 1:
        raise ValueError(f"FMUs built from different dualcrane versions: {versions}")
    return next(iter(versions.values()))


# --------------------------------------------------------------------------------------
# Units and modelDescription post-processing (stdlib only)
# --------------------------------------------------------------------------------------
def _units_table() -> dict:
    from dualcrane.fmuvars import UNITS  # same package; no pythonfmu import at module level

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
    from dualcrane.fmuvars import default_initial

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


def _rewrite_zip(fmu_path: Path, replace: dict[str, bytes]) -> None:
    tmp = fmu_path.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(fmu_path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        for name in names:
            data = replace.get(name)
            zout.writestr(name, data if data is not None else zin.read(name))
        for name, data in replace.items():
            if name not in names:
                zout.writestr(name, data)
    os.replace(tmp, fmu_path)


# --------------------------------------------------------------------------------------
# Build
# --------------------------------------------------------------------------------------
_RESERVED = {"dualcrane", "pythonfmu", "numpy", "scipy", "fmpy", "matplotlib", "slavemodule"}


def _check_adapter_name(adapter: Path) -> None:
    import importlib.util

    stem = adapter.stem
    if not stem.isidentifier():
        raise ValueError(f"adapter file name {stem!r}.py is not a Python identifier")
    clash = stem in _RESERVED or stem in sys.stdlib_module_names
    if not clash and stem not in sys.modules:
        try:
            spec = importlib.util.find_spec(stem)
        except (ImportError, ValueError):
            spec = None
        clash = spec is not None and Path(spec.origin or "").resolve() != adapter.resolve()
    if clash:
        raise ValueError(
            f"adapter module name {stem!r} would shadow/clash with an installed module: all FMUs "
            "share one interpreter and pythonfmu imports the adapter by module name")


def build_fmu(
    adapter_script: Path,
    out_dir: Path,
    *,
    project_files: Iterable[Path] = (),
    version: str | None = None,
    package_dir: Path = PACKAGE_DIR,
    isolated: bool = True,
    python: str | None = None,
) -> Path:
    """Build one FMU from ``adapter_script`` into ``out_dir`` and return its path.

    Args:
        adapter_script: the pythonfmu adapter (one ``Fmi2Slave`` subclass using fmuvars).
        out_dir: destination folder (created); the FMU is ``<ClassName>.fmu``.
        project_files: extra files/folders copied into ``resources/``.
        version: version stamp; default ``__version__`` of the vendored package.
        package_dir: the ``dualcrane`` package directory to vendor (default: this one).
        isolated: run the build in a fresh ``python`` subprocess (default True) with
            ``package_dir``'s parent first on PYTHONPATH.
        python: interpreter for the subprocess (default ``sys.executable``).
    """
    adapter_script = Path(adapter_script).resolve()
    out_dir = Path(out_dir).resolve()
    package_dir = Path(package_dir).resolve()
    _check_adapter_name(adapter_script)
    project_files = [str(Path(p).resolve()) for p in project_files]
    if not isolated:
        return _build_in_process(adapter_script, out_dir, project_files, version, package_dir)

    args = {"adapter": str(adapter_script), "out": str(out_dir), "project_files": project_files,
            "version": version, "package_dir": str(package_dir)}
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(package_dir.parent)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("PYTHONHOME", None)
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # keep __pycache__ out of fmus/ and src/
    code = ("import json, sys; from dualcrane.fmubuild import _build_in_process as b; "
            "a = json.loads(sys.argv[1]); "
            "p = b(a['adapter'], a['out'], a['project_files'], a['version'], a['package_dir']); "
            "print('FMUBUILD-RESULT ' + str(p))")
    proc = subprocess.run([python or sys.executable, "-c", code, json.dumps(args)],
                          cwd=str(adapter_script.parent), env=env, capture_output=True, text=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("FMUBUILD-RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"building {adapter_script} failed (rc={proc.returncode}):\n"
                           f"{proc.stdout}\n{proc.stderr}")
    return Path(lines[-1].split(" ", 1)[1])


def _build_in_process(adapter_script, out_dir, project_files, version, package_dir) -> Path:
    import pythonfmu
    from pythonfmu.builder import FmuBuilder, get_model_class

    from dualcrane import fmuvars

    adapter_script, out_dir, package_dir = Path(adapter_script), Path(out_dir), Path(package_dir)
    pkg_version = package_version(package_dir)
    version = version or pkg_version
    out_dir.mkdir(parents=True, exist_ok=True)

    with tempfile.TemporaryDirectory(prefix="fmubuild_") as tmp:
        stage = Path(tmp)
        vendored = stage / PACKAGE_NAME
        shutil.copytree(package_dir, vendored, ignore=_IGNORE)
        (stage / VERSION_FILE).write_text(f"{version}\nsha256:{_tree_sha256(vendored)}\n")

        if str(adapter_script.parent) not in sys.path:
            sys.path.insert(0, str(adapter_script.parent))
        cls = get_model_class(adapter_script)
        instance = cls(instance_name="fmubuild", resources=str(adapter_script.parent))
        meta = fmuvars.metadata(instance)
        options = {}
        if meta["state"]:
            options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}

        fmu = FmuBuilder.build_FMU(
            adapter_script, dest=out_dir,
            project_files=[vendored, stage / VERSION_FILE, *map(Path, project_files)],
            **options)

    fmu = Path(fmu).resolve()
    tool = f"PythonFMU {pythonfmu.__version__} + dualcrane.fmubuild (dualcrane {version})"
    with zipfile.ZipFile(fmu) as zf:
        xml = zf.read("modelDescription.xml")
    new_xml = postprocess_model_description(xml, meta, version=version, generation_tool=tool)
    _rewrite_zip(fmu, {"modelDescription.xml": new_xml})
    return fmu


def _defines_fmi2slave_class(source: str) -> bool:
    """True if the module source defines, at top level, a class with ``Fmi2Slave`` (or
    ``<module>.Fmi2Slave``) among its *direct* bases. A mention in a docstring or comment,
    or a mixin meant to be combined with Fmi2Slave in an adapter, does not count."""
    import ast

    try:
        tree = ast.parse(source)
    except SyntaxError:
        return "Fmi2Slave" in source  # let the build report the syntax error
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            for base in node.bases:
                name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", None)
                if name == "Fmi2Slave":
                    return True
    return False


def _is_adapter(path: Path) -> bool:
    """An adapter is a ``*.py`` (not ``_*``) defining a class derived directly from Fmi2Slave.
    Other ``*.py`` files in an FMU folder are helper modules shipped in ``resources/``."""
    return (path.suffix == ".py" and not path.name.startswith("_")
            and _defines_fmi2slave_class(path.read_text(encoding="utf-8")))


def _helper_files(adapter: Path) -> list[Path]:
    """Files next to ``adapter`` that go into its ``resources/``: everything in the folder
    except adapters, ``_*``, ``.*`` and ``__pycache__`` (helpers, README, data)."""
    return sorted(p for p in adapter.parent.iterdir()
                  if p != adapter and not p.name.startswith(("_", ".")) and p.name != "__pycache__"
                  and not (p.is_file() and _is_adapter(p)))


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
    stems: dict[str, Path] = {}
    for a in adapters:
        if a.stem in stems:
            raise ValueError(f"duplicate adapter module name {a.stem!r}: {stems[a.stem]} and {a} "
                             "(pythonfmu imports adapters by module name into one interpreter)")
        stems[a.stem] = a
    helpers: dict[str, Path] = {}
    for a in adapters:
        for h in _helper_files(a):
            if h.suffix != ".py":
                continue
            other = stems.get(h.stem) or helpers.get(h.stem)
            if other is not None and other.resolve() != h.resolve():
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
) -> list[Path]:
    """Build every adapter found by :func:`discover_adapters` into ``out_dir``; returns
    the paths of the built ``.fmu`` files (in discovery order).

    Other files in an adapter's folder (helper modules, README, data; not ``_*``,
    ``.*``, ``__pycache__`` or other adapters) are added to that FMU's ``resources/``;
    ``project_files`` are added to every FMU. The other arguments are those of
    :func:`build_fmu`. ``dualcrane build-fmus --out DIR`` calls ``build_all(DIR)``."""
    common = [Path(p) for p in project_files]
    out = []
    for adapter in discover_adapters(fmus_dir):
        extras = _helper_files(adapter) + common
        for h in extras:
            if h.suffix == ".py":
                _check_adapter_name(h)
        out.append(build_fmu(adapter, out_dir, project_files=extras, version=version,
                             package_dir=package_dir, isolated=isolated, python=python))
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise ValueError(f"two adapters produced the same FMU (model class) name: {names}")
    return out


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
    if out_path != fmu_path:
        shutil.copyfile(fmu_path, out_path)
    replace = {}
    with zipfile.ZipFile(out_path) as zf, tempfile.TemporaryDirectory() as tmp:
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
                subprocess.run([patchelf, "--add-rpath", str(libpython.parent), str(so)], check=True)
            replace[name] = so.read_bytes()
    if not replace:
        raise FileNotFoundError(f"{fmu_path} has no binaries/linux64/*.so")
    _rewrite_zip(out_path, replace)
    return out_path


# --------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dualcrane.fmubuild", description=__doc__.splitlines()[0])
    ap.add_argument("adapters", nargs="*", type=Path, help="adapter scripts (default: all under fmus/)")
    ap.add_argument("-o", "--out", type=Path, default=PROJECT_ROOT / "build" / "fmus")
    ap.add_argument("--fmus-dir", type=Path, default=FMUS_DIR)
    ap.add_argument("--version", default=None, help="override the version stamp")
    a = ap.parse_args(argv)
    if a.adapters:
        paths = [build_fmu(p, a.out, version=a.version) for p in a.adapters]
    else:
        paths = build_all(a.out, fmus_dir=a.fmus_dir, version=a.version)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
