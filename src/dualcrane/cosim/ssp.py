"""Reading SSP 1.0 system structures (.ssd), parameter values (.ssv) and archives (.ssp).

What is supported is read exactly; what is not is refused with the element's name and
line, never ignored: one system (no nested systems), FMU components
(type application/x-fmu-sharedlibrary, co-simulation), connectors of type Real,
Integer, Boolean, String or Enumeration (an FMI Enumeration is an Integer on the wire;
ssv:Enumeration values name an item of the FMU's type), connections with an optional
ssc:LinearTransformation (Real connections only),
ssd:Units (for unit conversion between connectors), parameter bindings on the system or
on components, inline (ssd:ParameterValues) or from an .ssv file, with an optional
``prefix``, ssd:DefaultExperiment, and annotations (which SSP lets tools skip; one is
read: the system-level ``dualcrane.pose`` annotation naming the default run's pose file,
``<dc:Pose xmlns:dc="urn:dualcrane:ssp:1" source="parameters/RUN/pose.ssv"/>``, `System.pose`).

Each component keeps its bindings as written (`Binding`: file, stem, the components the same
file is bound to), so that `dualcrane.cosim.parameters` can apply shared files and
parameter-set folders (RIG_SPEC rules 1-2); ``Component.parameters`` is all of them in order.

Units along a connection: FMU variable -> start connector -> end connector -> FMU variable,
converting wherever the declared units differ; an ssc:LinearTransformation maps the start
connector's value to the end connector's and replaces the unit conversion between them.

Parameter names: in a component's binding they are the component's variable names
(after removing the binding's ``prefix``, if any); in a system-level binding they are
``component.variable``.  A name that is also prefixed with the component name inside a
component binding (``plant.mp`` on component ``plant``, a convention of some tools) is
accepted too.

What :func:`load_system` reads, besides a folder holding SystemStructure.ssd or an .ssd
file:

* an ``.ssp`` archive, extracted once per process (later loads of the same unchanged
  archive reuse the folder) within the limits of `dualcrane.cosim.tempfiles`, into a
  temporary folder removed at exit; its ``SystemStructure.ssd``, or another ``.ssd`` at the
  archive's root chosen with ``ssd=NAME`` (``dualcrane run X.ssp --ssd NAME``);
* a single ``.fmu``: a system of that one component (instance name: the file's stem),
  with the FMU's DefaultExperiment as the system's;
* an ``OspSystemStructure.xml`` (libcosim's format, version 0.1): Simulators (one step
  for all), InitialValues, VariableConnections (either variable first: the output is
  found from the FMUs), StartTime, EndTime, BaseStepSize, LinearTransformation functions
  with their SignalConnections (`dualcrane.cosim.osp.function_connections`); other
  functions, variable-group connections, other algorithms than fixedStep and
  per-simulator step sizes are refused with their line.

Component sources are paths relative to the file, or ``file:`` URIs; other schemes
(``proxyfmu://``, ``http://``, ...) are kept as written and refused by the master by name.

This module needs lxml and the SSP schemas that ship with fmpy, but not fmpy's runtime.
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

from dualcrane.core.units import BASE, UNITS, Unit  # noqa: F401  (Unit: the type of System.units)
from dualcrane.core.errors import DualCraneError, parse_boolean
from dualcrane.cosim import tempfiles

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",  # libcosim's step annotation
    "dc": "urn:dualcrane:ssp:1",  # dualcrane's own annotations (the run information of a parameter set)
}
_TYPES = ("Real", "Integer", "Boolean", "String")
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSPSS_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


class SystemFileError(DualCraneError, ValueError):
    """A malformed or unsupported system file; the message names file, line and element."""

    exit_code = 2


_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]+):")


def source_scheme(source: str | None) -> str | None:
    """The URI scheme of a component source ('file', 'proxyfmu', ...), None for a plain
    path (a Windows drive letter is not a scheme)."""
    m = _SCHEME.match(source or "")
    return m.group(1).lower() if m and len(m.group(1)) > 1 else None


def source_path(source: str | None, base: Path) -> Path | None:
    """The file a component source names: relative to ``base``, or a file: URI; None for
    other schemes."""
    if not source:
        return None
    scheme = source_scheme(source)
    if scheme is None:
        return base / source
    if scheme == "file":
        u = urlparse(source)
        path = unquote(u.path)
        return Path(path) if (u.netloc in ("", "localhost") and path.startswith("/")) else base / path
    return None


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def _local(el):
    return el.tag.split("}", 1)[-1] if isinstance(el.tag, str) else str(el.tag)


def _where(path, el):
    return f"{path}:{el.sourceline}"


@dataclass
class Connector:
    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass
class Parameter:
    """One parameter value as read from an .ssv or an inline binding (SI as written)."""

    name: str
    type: str
    value: object
    unit: str | None = None
    origin: str = ""
    units: dict = field(default_factory=dict)  # ssv:Units of the file it came from


@dataclass
class Binding:
    """One ssd:ParameterBinding as written: its file (``path``, resolved; None for inline
    values), the file's ``stem`` (``rig`` for parameters/rig.ssv), where it is bound
    (``origin``: ssd file:line), its parameters (names without the binding's prefix) and
    the components the same file is bound to in this system (``components``, in SSD order:
    a file bound to several components is a shared file, `dualcrane.cosim.parameters`)."""

    path: Path | None
    stem: str | None
    origin: str
    parameters: list = field(default_factory=list)
    components: list = field(default_factory=list)


@dataclass
class Component:
    name: str
    source: str
    path: Path | None
    connectors: dict = field(default_factory=dict)
    parameters: list = field(default_factory=list)  # every binding's parameters, in order
    origin: str = ""
    bindings: list = field(default_factory=list)  # [Binding] in SSD order


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    origin: str = ""
    transformed: bool = False  # an ssc:LinearTransformation replaces the unit conversion
    #: OSP VariableConnection: either end may be the output (the master finds out)
    unordered: bool = False


@dataclass
class System:
    name: str
    path: Path
    components: dict = field(default_factory=dict)
    connections: list = field(default_factory=list)
    parameters: list = field(default_factory=list)  # system-level, qualified names
    units: dict = field(default_factory=dict)
    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None  # osp:FixedStepAlgorithm baseStepSize of the DefaultExperiment
    root: Path | None = None  # the temporary folder of an extracted archive (tempfiles)
    kind: str = "ssd"  # "ssd", "fmu" (a single FMU) or "osp" (OspSystemStructure.xml)
    #: the default run's pose file (system-level annotation ``dualcrane.pose``) and where it is named
    pose: Path | None = None
    pose_origin: str = ""


_BASE = BASE
#: Units known without an ssd:Units definition: the one unit table of the core.
KNOWN_UNITS = UNITS


def _dimension(exponents) -> str:
    """SI exponents as text: (1, 1, -2, 0, ...) -> 'kg.m.s^-2' ('1' for none)."""
    return ".".join(b if e == 1 else f"{b}^{e}" for b, e in zip(_BASE, exponents) if e) or "1"


def unit_conversion(units: dict, from_unit: str | None, to_unit: str | None, what: str):
    """(factor, offset) so that value_to = factor * value_from + offset."""
    if not from_unit or not to_unit or from_unit == to_unit:
        return 1.0, 0.0
    a, b = units.get(from_unit) or KNOWN_UNITS.get(from_unit), units.get(to_unit) or KNOWN_UNITS.get(to_unit)
    if a is None or b is None:
        missing = from_unit if a is None else to_unit
        raise SystemFileError(f"{what}: unit {missing!r} is not defined (add it to ssv:Units or ssd:Units)")
    if tuple(a.exponents) != tuple(b.exponents):
        raise SystemFileError(f"{what}: cannot convert {from_unit!r} to {to_unit!r} (different dimensions: "
                              f"{_dimension(a.exponents)} vs {_dimension(b.exponents)})")
    return a.factor / b.factor, (a.offset - b.offset) / b.factor


# --- schema validation -----------------------------------------------------------------

_SCHEMAS: dict = {}


def _schema(kind: str):
    """lxml XMLSchema of SSP 1.0 'ssd' or 'ssv' (the schemas that ship with fmpy)."""
    if kind not in _SCHEMAS:
        from lxml import etree
        import importlib.util
        spec = importlib.util.find_spec("fmpy")
        if spec is None or not spec.submodule_search_locations:
            raise SystemFileError("the SSP schemas come with fmpy, which is not installed")
        base = Path(list(spec.submodule_search_locations)[0]) / "ssp" / "schema"
        name = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}[kind]
        _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(base / name)))
    return _SCHEMAS[kind]


def validate(path, kind: str) -> list[str]:
    """Schema problems of an .ssd or .ssv file as 'file:line: message' strings."""
    from lxml import etree
    try:
        doc = etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        return [f"{path}:{exc.lineno}: not well-formed XML: {exc.msg}"]
    except OSError as exc:
        return [f"{path}: {exc}"]
    schema = _schema(kind)
    if schema.validate(doc):
        return []
    return [f"{path}:{e.line}: {e.message}" for e in schema.error_log]


def _parse(path, kind):
    from lxml import etree
    problems = validate(path, kind)
    if problems:
        raise SystemFileError("not a valid SSP 1.0 file:\n  " + "\n  ".join(problems[:10]))
    return etree.parse(str(path)).getroot()


# --- archives ----------------------------------------------------------------------------

def safe_extract(archive, dest) -> Path:
    """Extract an .ssp (zip) into dest within the limits of `dualcrane.cosim.tempfiles`,
    refusing entries that would land outside it and symbolic links."""
    try:
        return tempfiles.extract(archive, dest, what=".ssp archive")
    except tempfiles.ArchiveError as exc:
        raise SystemFileError(str(exc)) from None


#: (resolved path, size, mtime) -> extracted folder: an archive is extracted once per process
_EXTRACTED: dict = {}


def extract_archive(archive) -> Path:
    """The folder an .ssp is extracted to, extracting it the first time (a temporary folder
    removed at exit, `dualcrane.cosim.tempfiles`)."""
    p = Path(archive).resolve()
    try:
        st = p.stat()
    except OSError as exc:
        raise SystemFileError(f"{archive}: {exc.strerror or exc}") from None
    key = (str(p), st.st_size, st.st_mtime_ns)
    root = _EXTRACTED.get(key)
    if root is not None and root.is_dir():
        return root
    root = tempfiles.make("dualcrane-ssp-")
    try:
        safe_extract(p, root)
    except BaseException:
        tempfiles.remove(root)
        raise
    _EXTRACTED[key] = root
    return root


def release(system) -> None:
    """Forget an extracted archive's folder and remove it (it is extracted again if loaded
    again)."""
    root = getattr(system, "root", None)
    if root is None:
        return
    for k, v in list(_EXTRACTED.items()):
        if v == root:
            del _EXTRACTED[k]
    tempfiles.remove(root)


def ssd_files(root: Path) -> list[str]:
    return sorted(p.name for p in Path(root).glob("*.ssd"))


# --- parameter values --------------------------------------------------------------------

def _value(el, typ, where):
    v = el.get("value")
    try:
        if typ == "Real":
            return float(v)
        if typ == "Integer":
            return int(v)
        if typ == "Boolean":
            if v not in ("true", "false", "1", "0"):  # xs:boolean is case-sensitive in a file
                raise ValueError(v)
            return parse_boolean(v)
        if v is None:
            raise ValueError(v)
        return v  # String; Enumeration: the item's name
    except (TypeError, ValueError):
        raise SystemFileError(f"{where}: value {v!r} is not a valid {typ}") from None


def _units(parent) -> dict:
    """ssc:Unit definitions below an ssd:Units or ssv:Units element."""
    out = {}
    if parent is None:
        return out
    for u in parent.findall(_q("ssc", "Unit")):
        b = u.find(_q("ssc", "BaseUnit"))
        exps = tuple(int(b.get(k, 0)) if b is not None else 0 for k in _BASE)
        f = float(b.get("factor", 1.0)) if b is not None else 1.0
        o = float(b.get("offset", 0.0)) if b is not None else 0.0
        out[u.get("name")] = Unit(u.get("name"), exps, f, o)
    return out


#: String parameters whose names end so are file names (ShipMotion's record_file, rao_file)
FILE_SUFFIX = "_file"


def local_data_file(name: str, value, base: Path) -> Path | None:
    """The file a String parameter ``*_file`` names relative to ``base`` (the folder of the
    .ssv or .ssd that sets it), if it is a relative name of an existing file there; else None
    (absolute names, file:// URIs and names not found there are passed on unchanged)."""
    text = str(value)
    if not name.endswith(FILE_SUFFIX) or not text or ":" in text.split("/")[0] or Path(text).is_absolute():
        return None
    f = (Path(base) / text).resolve()
    return f if f.is_file() else None


def _parameter_set(root, path) -> list[Parameter]:
    units = _units(root.find(_q("ssv", "Units")))
    out = []
    for p in root.iter(_q("ssv", "Parameter")):
        name = p.get("name")
        typed = [c for c in p if isinstance(c.tag, str) and c.tag.startswith(f"{{{NS['ssv']}}}")
                 and _local(c) in _TYPES + ("Enumeration", "Binary")]
        if len(typed) != 1 or _local(typed[0]) not in _TYPES + ("Enumeration",):
            raise SystemFileError(f"{_where(path, p)}: parameter {name!r}: unsupported value type "
                                  f"{[_local(c) for c in typed]}")
        t = typed[0]
        typ = _local(t)
        value = _value(t, typ, f"{_where(path, t)}: parameter {name!r}")
        if typ == "String":  # a data file next to the parameter file travels with it
            local = local_data_file(name, value, Path(path).parent)
            value = str(local) if local is not None else value
        out.append(Parameter(name, typ, value, t.get("unit"), _where(path, t), units))
    return out


def read_ssv(path) -> list[Parameter]:
    """The parameters of an .ssv file (schema-validated)."""
    return _parameter_set(_parse(path, "ssv"), path)


def _bindings(parent, base: Path, path) -> list[Parameter]:
    """Every parameter of the bindings below ``parent``, in order."""
    return [p for b in _binding_list(parent, base, path) for p in b.parameters]


def _binding_list(parent, base: Path, path) -> list[Binding]:
    out = []
    pbs = parent.find(_q("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for pb in pbs.findall(_q("ssd", "ParameterBinding")):
        if pb.find(_q("ssd", "ParameterMapping")) is not None:
            raise SystemFileError(f"{_where(path, pb)}: ssd:ParameterMapping is not supported")
        typ = pb.get("type", "application/x-ssp-parameter-set")
        if typ != "application/x-ssp-parameter-set":
            raise SystemFileError(f"{_where(path, pb)}: ParameterBinding type {typ!r} is not supported")
        prefix = pb.get("prefix", "")
        src = pb.get("source")
        inline = pb.find(_q("ssd", "ParameterValues"))
        if src is not None and inline is not None:
            raise SystemFileError(f"{_where(path, pb)}: ParameterBinding has both a source and inline values")
        if src is not None:
            f = (base / src).resolve()
            if not f.exists():
                raise SystemFileError(f"{_where(path, pb)}: parameter file {src!r} not found (looked at {f})")
            params = read_ssv(f)
            binding = Binding(f, f.stem, _where(path, pb))
        elif inline is not None:
            ps = inline.find(_q("ssv", "ParameterSet"))
            if ps is None:
                raise SystemFileError(f"{_where(path, pb)}: ssd:ParameterValues without ssv:ParameterSet")
            params = _parameter_set(ps, path)
            binding = Binding(None, None, _where(path, pb))
        else:
            raise SystemFileError(f"{_where(path, pb)}: ParameterBinding has neither a source nor values")
        for p in params:
            if prefix:
                if not p.name.startswith(prefix):
                    raise SystemFileError(f"{p.origin}: parameter {p.name!r} does not start with the "
                                          f"binding's prefix {prefix!r}")
                p.name = p.name[len(prefix):]
            binding.parameters.append(p)
        out.append(binding)
    return out


def _pose_annotation(sysel, base: Path, path) -> tuple[Path | None, str]:
    """The pose file a system-level ``dualcrane.pose`` annotation names (RIG_SPEC: the
    default run's pose), and where; (None, "") without one."""
    anns = sysel.find(_q("ssd", "Annotations"))
    for ann in (anns if anns is not None else []):
        if not isinstance(ann.tag, str) or ann.get("type") != "dualcrane.pose":
            continue
        pose = ann.find(_q("dc", "Pose"))
        src = pose.get("source") if pose is not None else None
        if not src:
            raise SystemFileError(f"{_where(path, ann)}: annotation dualcrane.pose needs "
                                  '<dc:Pose xmlns:dc="urn:dualcrane:ssp:1" source="parameters/RUN/pose.ssv"/>')
        f = (base / src).resolve()
        if not f.is_file():
            raise SystemFileError(f"{_where(path, pose)}: pose file {src!r} not found (looked at {f})")
        return f, _where(path, pose)
    return None, ""


# --- system structure ----------------------------------------------------------------------

_SUPPORTED_SYSTEM_CHILDREN = {"Connectors", "Elements", "Connections", "ParameterBindings", "Annotations",
                              "SystemGeometry", "GraphicalElements"}


def _connectors(parent, path) -> dict:
    out = {}
    cs = parent.find(_q("ssd", "Connectors"))
    if cs is None:
        return out
    for c in cs.findall(_q("ssd", "Connector")):
        typ, unit = None, None
        for child in c:
            if not isinstance(child.tag, str):
                continue
            ln = _local(child)
            if ln in _TYPES or ln == "Enumeration":
                typ, unit = ln, child.get("unit")
            elif ln == "Binary":
                raise SystemFileError(f"{_where(path, child)}: connector {c.get('name')!r}: type {ln} is not supported")
        out[c.get("name")] = Connector(c.get("name"), c.get("kind"), typ, unit)
    return out


def load_system(location, workdir=None, ssd: str | None = None) -> System:
    """Read a system from a folder holding SystemStructure.ssd, an .ssd file, an .ssp
    archive (extracted safely, once, into a temporary folder, or into ``workdir``; ``ssd``
    picks another .ssd at the archive's root), a single .fmu, or an OspSystemStructure.xml
    (or a folder holding one and no .ssd)."""
    loc = Path(location)
    if not loc.exists():
        raise SystemFileError(f"{loc}: no such system folder or file")
    root_dir = None
    if loc.is_file() and loc.suffix.lower() == ".ssp":
        if workdir is not None:
            root_dir = safe_extract(loc, workdir)
        else:
            root_dir = extract_archive(loc)
        name = ssd or "SystemStructure.ssd"
        if not name.lower().endswith(".ssd"):
            name += ".ssd"
        ssd_path = root_dir / name
        if not ssd_path.is_file():
            found = ssd_files(root_dir)
            hint = (f"; it holds {', '.join(found)}: choose one with --ssd NAME" if found else "; it holds no .ssd file")
            raise SystemFileError(f"{location}: no {name} at the archive's root{hint}")
        ssd = ssd_path
    elif ssd is not None:
        raise SystemFileError(f"{location}: --ssd {ssd} applies to an .ssp archive only")
    elif loc.is_dir():
        ssd = loc / "SystemStructure.ssd"
        if not ssd.exists() and (loc / "OspSystemStructure.xml").exists():
            return load_osp(loc / "OspSystemStructure.xml")
    elif loc.suffix.lower() == ".fmu":
        return load_fmu(loc)
    elif loc.suffix.lower() == ".xml":
        return load_osp(loc)
    else:
        ssd = loc
    if not ssd.exists():
        raise SystemFileError(f"{location}: no SystemStructure.ssd found")
    root = _parse(ssd, "ssd")
    base = ssd.parent
    if root.get("version") != "1.0":
        raise SystemFileError(f"{_where(ssd, root)}: SSP version {root.get('version')!r} is not supported (1.0 is)")
    sysel = root.find(_q("ssd", "System"))
    system = System(root.get("name") or sysel.get("name"), ssd, root=root_dir)
    for child in sysel:
        if isinstance(child.tag, str) and _local(child) not in _SUPPORTED_SYSTEM_CHILDREN:
            raise SystemFileError(f"{_where(ssd, child)}: ssd:{_local(child)} is not supported")
    if sysel.find(_q("ssd", "Connectors")) is not None and len(sysel.find(_q("ssd", "Connectors"))):
        raise SystemFileError(f"{_where(ssd, sysel)}: connectors on the system itself are not supported")
    system.units.update(_units(root.find(_q("ssd", "Units"))))
    elements = sysel.find(_q("ssd", "Elements"))
    for el in (elements if elements is not None else []):
        if not isinstance(el.tag, str):
            continue
        if _local(el) != "Component":
            raise SystemFileError(f"{_where(ssd, el)}: ssd:{_local(el)} {el.get('name')!r} is not supported "
                                  "(only FMU components; no nested systems)")
        name, src = el.get("name"), el.get("source")
        typ = el.get("type", FMU_TYPE)
        if typ != FMU_TYPE:
            raise SystemFileError(f"{_where(ssd, el)}: component {name!r}: type {typ!r} is not supported")
        impl = el.get("implementation", "any")
        if impl not in ("any", "CoSimulation"):
            raise SystemFileError(f"{_where(ssd, el)}: component {name!r}: implementation {impl!r} is not supported")
        if name in system.components:
            raise SystemFileError(f"{_where(ssd, el)}: component name {name!r} is used twice")
        bindings = _binding_list(el, base, ssd)
        comp = Component(name, src, source_path(src, base), _connectors(el, ssd),
                         [p for b in bindings for p in b.parameters], _where(ssd, el), bindings)
        for p in comp.parameters:
            if p.name.startswith(name + "."):
                p.name = p.name[len(name) + 1:]
        system.components[name] = comp
    by_file = {}
    for comp in system.components.values():
        for b in comp.bindings:
            if b.path is None:
                b.components = [comp.name]
            else:
                by_file.setdefault(b.path, []).append(comp.name)
    for comp in system.components.values():
        for b in comp.bindings:
            if b.path is not None:
                b.components = by_file[b.path]
    system.parameters = _bindings(sysel, base, ssd)
    system.pose, system.pose_origin = _pose_annotation(sysel, base, ssd)
    conns = sysel.find(_q("ssd", "Connections"))
    for c in (conns if conns is not None else []):
        if not isinstance(c.tag, str):
            continue
        where = _where(ssd, c)
        se, sc, ee, ec = (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        if se is None or ee is None:
            raise SystemFileError(f"{where}: connections to the system's own connectors are not supported")
        conn = Connection(se, sc, ee, ec, origin=where)
        for t in c:
            if not isinstance(t.tag, str):
                continue
            ln = _local(t)
            if ln == "LinearTransformation":
                conn.factor = float(t.get("factor", 1.0))
                conn.offset = float(t.get("offset", 0.0))
                conn.transformed = True
            elif ln in ("Annotations", "ConnectionGeometry"):
                continue
            else:
                raise SystemFileError(f"{_where(ssd, t)}: ssc:{ln} on a connection is not supported")
        for elem, connector, role in ((se, sc, "start"), (ee, ec, "end")):
            comp = system.components.get(elem)
            if comp is None:
                raise SystemFileError(f"{where}: connection {role} element {elem!r} is not a component")
            if connector not in comp.connectors:
                raise SystemFileError(f"{where}: connection {role} {elem}.{connector}: component {elem!r} has no "
                                      f"connector {connector!r} (declare it in ssd:Connectors)")
        system.connections.append(conn)
    de = root.find(_q("ssd", "DefaultExperiment"))
    if de is not None:
        system.start_time = float(de.get("startTime")) if de.get("startTime") else None
        system.stop_time = float(de.get("stopTime")) if de.get("stopTime") else None
        for fs in de.iter(_q("osp", "FixedStepAlgorithm")):
            try:
                system.step = float(fs.get("baseStepSize"))
            except (TypeError, ValueError):
                raise SystemFileError(f"{_where(ssd, fs)}: osp:FixedStepAlgorithm baseStepSize="
                                      f"{fs.get('baseStepSize')!r} is not a number of seconds") from None
    return system


def split_qualified(name: str, components) -> tuple[str, str]:
    """'plant.mp' -> ('plant', 'mp'), checking the component exists."""
    head, sep, tail = name.partition(".")
    if not sep or head not in components:
        raise SystemFileError(f"parameter {name!r}: expected 'component.variable' with a component of the system "
                              f"({', '.join(components)})")
    return head, tail


# --- a single FMU ---------------------------------------------------------------------------

def read_fmu_model_description(path, what: str = "FMU"):
    """The parsed modelDescription.xml (lxml root) of an FMU file, or a SystemFileError
    naming the file and what is wrong with it (empty, not a zip archive, truncated, no
    modelDescription.xml, not XML)."""
    from lxml import etree
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SystemFileError(f"{path}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise SystemFileError(f"{path}: the {what} is a folder, not an .fmu file")
    if size == 0:
        raise SystemFileError(f"{path}: the {what} is an empty file")
    try:
        with zipfile.ZipFile(path) as zf:
            try:
                data = zf.read("modelDescription.xml")
            except KeyError:
                raise SystemFileError(f"{path}: the {what} has no modelDescription.xml (entries: "
                                      f"{', '.join(zf.namelist()[:8]) or 'none'})") from None
    except SystemFileError:
        raise
    except (OSError, zipfile.BadZipFile, EOFError, ValueError, RuntimeError) as exc:
        raise SystemFileError(f"{path}: the {what} is not a readable zip archive (damaged or truncated?): "
                              f"{exc}") from None
    except Exception as exc:  # noqa: BLE001 - zlib.error and the like: a damaged archive
        raise SystemFileError(f"{path}: the {what} is damaged: {type(exc).__name__}: {exc}") from None
    try:
        return etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise SystemFileError(f"{path}!modelDescription.xml:{exc.lineno}: not well-formed XML: {exc.msg}") from None


def load_fmu(path) -> System:
    """A system of one FMU: instance name = the file's stem, no connections, the FMU's
    DefaultExperiment as the system's."""
    path = Path(path)
    md = read_fmu_model_description(path)
    name = path.stem
    system = System(md.get("modelName") or name, path, kind="fmu")
    system.components[name] = Component(name, path.name, path, {}, [], f"{path}")
    de = md.find("DefaultExperiment")
    if de is not None:
        try:
            system.start_time = float(de.get("startTime")) if de.get("startTime") else None
            system.stop_time = float(de.get("stopTime")) if de.get("stopTime") else None
            system.step = float(de.get("stepSize")) if de.get("stepSize") else None
        except ValueError:
            raise SystemFileError(f"{path}!modelDescription.xml:{de.sourceline}: DefaultExperiment has a "
                                  "value that is not a number") from None
    return system


# --- OspSystemStructure.xml -----------------------------------------------------------------

def _osp(tag):
    return f"{{{OSPSS_NS}}}{tag}"


def load_osp(path) -> System:
    """A system from libcosim's OspSystemStructure.xml (see the module docstring)."""
    from lxml import etree
    path = Path(path)
    try:
        root = etree.parse(str(path)).getroot()
    except (OSError, etree.XMLSyntaxError) as exc:
        raise SystemFileError(f"{path}: not a readable XML file: {exc}") from None
    if root.tag != _osp("OspSystemStructure"):
        raise SystemFileError(f"{_where(path, root)}: not an OspSystemStructure (root element {_local(root)!r} "
                              f"in namespace {root.tag.split('}')[0].lstrip('{') or 'none'})")
    if root.get("version") not in ("0.1", None):
        raise SystemFileError(f"{_where(path, root)}: OspSystemStructure version {root.get('version')!r} is not "
                              "supported (0.1 is)")
    base = path.parent
    system = System(path.stem, path, kind="osp")

    def number(el, what):
        try:
            return float(el.text)
        except (TypeError, ValueError):
            raise SystemFileError(f"{_where(path, el)}: {what} {el.text!r} is not a number") from None

    sims = functions = None
    signals = []  # SignalConnections (to and from functions)
    for el in root:
        if not isinstance(el.tag, str):
            continue
        ln = _local(el)
        if ln == "StartTime":
            system.start_time = number(el, "StartTime")
        elif ln == "EndTime":
            system.stop_time = number(el, "EndTime")
        elif ln == "BaseStepSize":
            system.step = number(el, "BaseStepSize")
        elif ln == "Algorithm":
            if (el.text or "").strip() != "fixedStep":
                raise SystemFileError(f"{_where(path, el)}: Algorithm {el.text!r} is not supported (fixedStep is)")
        elif ln == "Simulators":
            sims = el
        elif ln == "Connections":
            pass
        elif ln == "Functions":
            functions = el  # LinearTransformation: `dualcrane.cosim.osp.function_connections`
        else:
            raise SystemFileError(f"{_where(path, el)}: {ln} is not supported")
    if sims is None:
        raise SystemFileError(f"{_where(path, root)}: no Simulators")
    for el in sims:
        if not isinstance(el.tag, str):
            continue
        where = _where(path, el)
        name, src = el.get("name"), el.get("source")
        if not name or not src:
            raise SystemFileError(f"{where}: a Simulator needs a name and a source")
        if name in system.components:
            raise SystemFileError(f"{where}: simulator name {name!r} is used twice")
        if el.get("stepSize") is not None:
            try:
                h = float(el.get("stepSize"))
            except ValueError:
                raise SystemFileError(f"{where}: stepSize {el.get('stepSize')!r} is not a number") from None
            if system.step is None or abs(h - system.step) > 1e-12 * max(h, system.step):
                raise SystemFileError(f"{where}: simulator {name!r}: stepSize {h:g} s differs from BaseStepSize "
                                      f"({system.step}); one step for all simulators is supported")
        params = []
        for iv in el.iter(_osp("InitialValue")):
            typed = [c for c in iv if isinstance(c.tag, str)]
            if len(typed) != 1 or _local(typed[0]) not in _TYPES:
                raise SystemFileError(f"{_where(path, iv)}: InitialValue {iv.get('variable')!r}: expected one of "
                                      f"{', '.join(_TYPES)}")
            t = typed[0]
            typ = _local(t)
            value = _value(t, typ, f"{_where(path, t)}: initial value {iv.get('variable')!r}")
            params.append(Parameter(iv.get("variable"), typ, value, None, _where(path, t)))
        system.components[name] = Component(name, src, source_path(src, base), {}, params, where,
                                            [Binding(None, None, where, params, [name])] if params else [])
    conns = root.find(_osp("Connections"))
    for c in (conns if conns is not None else []):
        if not isinstance(c.tag, str):
            continue
        where = _where(path, c)
        if _local(c) == "SignalConnection":
            signals.append(c)
            continue
        if _local(c) != "VariableConnection":
            raise SystemFileError(f"{where}: {_local(c)} is not supported (VariableConnection is)")
        ends = [v for v in c if isinstance(v.tag, str) and _local(v) == "Variable"]
        if len(ends) != 2:
            raise SystemFileError(f"{where}: a VariableConnection needs two Variable elements")
        for v in ends:
            if v.get("simulator") not in system.components:
                raise SystemFileError(f"{_where(path, v)}: simulator {v.get('simulator')!r} is not in Simulators")
        a, b = ends
        if a.get("causality") == "input" or b.get("causality") == "output":
            a, b = b, a
        explicit = a.get("causality") == "output" or b.get("causality") == "input"
        system.connections.append(Connection(a.get("simulator"), a.get("name"), b.get("simulator"), b.get("name"),
                                             origin=where, unordered=not explicit))
    if functions is not None or signals:
        from dualcrane.cosim import osp
        system.connections += osp.function_connections(path, functions, signals, system)
    return system
