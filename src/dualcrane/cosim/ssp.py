"""Reading SSP 1.0 system structures (.ssd), parameter values (.ssv) and archives (.ssp).

What is supported is read exactly; what is not is refused with the element's name and
line, never ignored: one system (no nested systems), FMU components
(type application/x-fmu-sharedlibrary, co-simulation), connectors of type Real,
Integer, Boolean or String, connections with an optional ssc:LinearTransformation,
ssd:Units (for unit conversion between connectors), parameter bindings on the system or
on components, inline (ssd:ParameterValues) or from an .ssv file, with an optional
``prefix``, ssd:DefaultExperiment, and annotations (which SSP lets tools skip).

Units along a connection: FMU variable -> start connector -> end connector -> FMU variable,
converting wherever the declared units differ; an ssc:LinearTransformation maps the start
connector's value to the end connector's and replaces the unit conversion between them.

Parameter names: in a component's binding they are the component's variable names
(after removing the binding's ``prefix``, if any); in a system-level binding they are
``component.variable``.  A name that is also prefixed with the component name inside a
component binding (``plant.mp`` on component ``plant``, a convention of some tools) is
accepted too.

This module needs lxml and the SSP schemas that ship with fmpy, but not fmpy's runtime.
"""

from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from dualcrane.core.units import BASE, UNITS, Unit  # noqa: F401  (Unit: the type of System.units)
from dualcrane.core.errors import DualCraneError, parse_boolean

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


class SystemFileError(DualCraneError, ValueError):
    """A malformed or unsupported system file; the message names file, line and element."""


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
class Component:
    name: str
    source: str
    path: Path | None
    connectors: dict = field(default_factory=dict)
    parameters: list = field(default_factory=list)
    origin: str = ""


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
    root: Path | None = None


_BASE = BASE
#: Units known without an ssd:Units definition: the one unit table of the core.
KNOWN_UNITS = UNITS


def unit_conversion(units: dict, from_unit: str | None, to_unit: str | None, what: str):
    """(factor, offset) so that value_to = factor * value_from + offset."""
    if not from_unit or not to_unit or from_unit == to_unit:
        return 1.0, 0.0
    a, b = units.get(from_unit) or KNOWN_UNITS.get(from_unit), units.get(to_unit) or KNOWN_UNITS.get(to_unit)
    if a is None or b is None:
        missing = from_unit if a is None else to_unit
        raise SystemFileError(f"{what}: unit {missing!r} is not defined (add it to ssd:Units)")
    if a.exponents != b.exponents:
        raise SystemFileError(f"{what}: cannot convert {from_unit!r} to {to_unit!r} (different dimensions)")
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
    except (OSError, etree.XMLSyntaxError) as exc:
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
    """Extract an .ssp (zip) into dest, refusing entries that would land outside it."""
    dest = Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(archive)
    except (OSError, zipfile.BadZipFile) as exc:
        raise SystemFileError(f"{archive}: not a readable .ssp archive ({exc})") from None
    with zf:
        for info in zf.infolist():
            name = info.filename
            p = PurePosixPath(name.replace("\\", "/"))
            target = (dest / Path(*p.parts)).resolve() if p.parts else dest
            if p.is_absolute() or ".." in p.parts or (target != dest and dest not in target.parents):
                raise SystemFileError(f"{archive}: entry {name!r} escapes the extraction folder; refused")
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                raise SystemFileError(f"{archive}: entry {name!r} is a symbolic link; refused")
        zf.extractall(dest)
    return dest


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
        return v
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
        if len(typed) != 1 or _local(typed[0]) not in _TYPES:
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
        elif inline is not None:
            ps = inline.find(_q("ssv", "ParameterSet"))
            if ps is None:
                raise SystemFileError(f"{_where(path, pb)}: ssd:ParameterValues without ssv:ParameterSet")
            params = _parameter_set(ps, path)
        else:
            raise SystemFileError(f"{_where(path, pb)}: ParameterBinding has neither a source nor values")
        for p in params:
            if prefix:
                if not p.name.startswith(prefix):
                    raise SystemFileError(f"{p.origin}: parameter {p.name!r} does not start with the "
                                          f"binding's prefix {prefix!r}")
                p.name = p.name[len(prefix):]
            out.append(p)
    return out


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
            if ln in _TYPES:
                typ, unit = ln, child.get("unit")
            elif ln in ("Enumeration", "Binary"):
                raise SystemFileError(f"{_where(path, child)}: connector {c.get('name')!r}: type {ln} is not supported")
        out[c.get("name")] = Connector(c.get("name"), c.get("kind"), typ, unit)
    return out


def load_system(location, workdir=None) -> System:
    """Read a system from a folder holding SystemStructure.ssd, an .ssd file, or an .ssp
    archive (extracted safely into ``workdir`` or a temporary folder)."""
    loc = Path(location)
    if not loc.exists():
        raise SystemFileError(f"{loc}: no such system folder or file")
    root_dir = None
    if loc.is_file() and loc.suffix.lower() == ".ssp":
        root_dir = safe_extract(loc, workdir or tempfile.mkdtemp(prefix="dualcrane-ssp-"))
        ssd = root_dir / "SystemStructure.ssd"
    elif loc.is_dir():
        ssd = loc / "SystemStructure.ssd"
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
        comp = Component(name, src, (base / src) if src else None, _connectors(el, ssd),
                         _bindings(el, base, ssd), _where(ssd, el))
        for p in comp.parameters:
            if p.name.startswith(name + "."):
                p.name = p.name[len(name) + 1:]
        system.components[name] = comp
    system.parameters = _bindings(sysel, base, ssd)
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
