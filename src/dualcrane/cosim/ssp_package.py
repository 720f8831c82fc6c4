"""Package a system folder (``systems/<name>/``) as a self-contained SSP 1.0 archive.

The archive has ``SystemStructure.ssd`` at its root, the FMUs its components reference
under ``resources/`` and the parameter sets they bind under ``parameters/<set>/`` -- the
layout the folder itself has, so the SSD's relative ``source`` URIs stay valid and
libcosim (``ssp_loader().load("x.ssp")``), Ecos and our own master read it unchanged.

``package_ssp(system_dir, fmu_dir, out_path, parameters="Run24J")`` re-binds every
component to ``parameters/Run24J/<component>.ssv`` instead of the SSD's default set and
takes the default experiment (stop time, step) from the set's ``dualcrane.scenario``
annotation, so that the archive runs that scenario by default.

Standard library only (zipfile, xml.etree).
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET

from dualcrane.cosim.ssp import NS

__all__ = ["package_ssp", "parameter_set_info", "render_ssv", "pose_parameters", "NAMESPACES", "POSE_UNITS"]

#: The SSP namespace table (one, in `dualcrane.cosim.ssp`).
NAMESPACES = NS
SSD_NAME = "SystemStructure.ssd"
#: a fixed timestamp: the same inputs give a byte-identical archive
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


#: the pose a `pose.ssv` gives (RIG_SPEC): name -> SI unit; rho_I2 and x8 are optional
POSE_UNITS = {"height": "m", "theta_p": "rad", "rho_I1": "rad", "rho_I2": "rad", "x8": "m"}
#: SI base units in the order of an ssc:BaseUnit's attributes
_BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _xml_value(v) -> str:
    import math
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"non-finite parameter value {v!r}")
        return repr(v)  # float(text) gives back the double exactly
    return str(v)


def render_ssv(set_name: str, params, description: str = "", scenario: dict | None = None,
               generation_tool: str = "dualcrane") -> str:
    """The text of an SSP 1.0 .ssv: one ParameterSet ``set_name`` with ``params``
    [(name, type, value, unit)] in the given order (Real values as ``repr``, unit always
    given and defined in ssv:Units), and, with ``scenario`` (name, component, control,
    startTime, stopTime, stepSize), the ``dualcrane.scenario`` annotation.  Literal
    prefixes ssv:/ssc:/dc: and no comments (libcosim and Ecos match element names as
    strings and iterate all children)."""
    from xml.sax.saxutils import quoteattr

    from dualcrane.core.units import UNITS
    units = set()
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{NAMESPACES["ssv"]}" xmlns:ssc="{NAMESPACES["ssc"]}" version="1.0" '
             f'name={quoteattr(set_name)}',
             f'    description={quoteattr(description)} generationTool={quoteattr(generation_tool)}>',
             "  <ssv:Parameters>"]
    for name, typ, value, unit in params:
        attrs = f"value={quoteattr(_xml_value(value))}"
        if typ == "Real" and unit:
            units.add(unit)
            attrs += f" unit={quoteattr(unit)}"
        lines.append(f"    <ssv:Parameter name={quoteattr(name)}><ssv:{typ} {attrs}/></ssv:Parameter>")
    lines.append("  </ssv:Parameters>")
    if units:
        lines.append("  <ssv:Units>")
        for u in sorted(units):
            base = UNITS[u].base
            attrs = "".join(f' {k}="{base[k]}"' for k in _BASE_ORDER if base.get(k))
            factor = "" if UNITS[u].factor == 1.0 else f' factor="{UNITS[u].factor!r}"'
            lines.append(f"    <ssc:Unit name={quoteattr(u)}><ssc:BaseUnit{attrs}{factor}/></ssc:Unit>")
        lines.append("  </ssv:Units>")
    if scenario:
        attrs = " ".join(f"{k}={quoteattr(_xml_value(v))}" for k, v in scenario.items())
        lines += ["  <ssv:Annotations>",
                  '    <ssc:Annotation type="dualcrane.scenario">',
                  f'      <dc:Scenario xmlns:dc="{NAMESPACES["dc"]}" {attrs}/>',
                  "    </ssc:Annotation>",
                  "  </ssv:Annotations>"]
    lines += ["</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def pose_parameters(height: float, theta_p: float, rho_I1: float, rho_I2: float | None = None,
                    x8: float | None = None) -> list:
    """The parameters of a ``pose.ssv`` [(name, type, value, unit)] (SI): rho_I2 left out
    means the static equilibrium (Eq. IV.1) on whatever rig the run resolves, x8 left out 0."""
    out = [("height", "Real", float(height), "m"), ("theta_p", "Real", float(theta_p), "rad"),
           ("rho_I1", "Real", float(rho_I1), "rad")]
    if rho_I2 is not None:
        out.append(("rho_I2", "Real", float(rho_I2), "rad"))
    if x8 is not None:
        out.append(("x8", "Real", float(x8), "m"))
    return out


def _q(prefix: str, tag: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{tag}"


def _relative(uri: str, what: str) -> PurePosixPath:
    """A relative URI without scheme, authority or '..' (what SSP requires inside an .ssp)."""
    parsed = urlparse(uri)
    path = PurePosixPath(unquote(parsed.path))
    if parsed.scheme or parsed.netloc or path.is_absolute() or ".." in path.parts or not path.parts:
        raise ValueError(f"{what}: {uri!r} is not a relative path inside the package (no scheme, no '..')")
    return PurePosixPath(*[p for p in path.parts if p != "."])


def data_files(ssv_path, rel_dir: PurePosixPath) -> dict:
    """{archive entry: file} of the data files an .ssv names relative to itself (String
    parameters ``*_file``, e.g. ShipMotion's ``record_file``), so that they travel with it."""
    from dualcrane.cosim.ssp import local_data_file
    out = {}
    for p in ET.parse(ssv_path).getroot().iter(_q("ssv", "Parameter")):
        s = p.find(_q("ssv", "String"))
        if s is None:
            continue
        f = local_data_file(p.get("name", ""), s.get("value", ""), Path(ssv_path).parent)
        if f is not None:
            rel = _relative(s.get("value"), f"{ssv_path}: parameter {p.get('name')!r}")
            out[(rel_dir / rel).as_posix()] = f
    return out


def parameter_set_info(ssv_path) -> dict:
    """``name`` of an .ssv's ParameterSet and, if it has a ``dualcrane.scenario``
    annotation, its ``scenario``, ``component``, ``control``, ``startTime``, ``stopTime``,
    ``stepSize`` (floats for the times)."""
    root = ET.parse(ssv_path).getroot()
    if root.tag != _q("ssv", "ParameterSet"):
        raise ValueError(f"{ssv_path}: root element is {root.tag}, not ssv:ParameterSet")
    info = {"name": root.get("name")}
    for ann in root.iter(_q("ssc", "Annotation")):
        if ann.get("type") != "dualcrane.scenario":
            continue
        sc = ann.find(_q("dc", "Scenario"))
        if sc is not None:
            info.update(scenario=sc.get("name"), component=sc.get("component"), control=sc.get("control"))
            for key in ("startTime", "stopTime", "stepSize"):
                if sc.get(key) is not None:
                    info[key] = float(sc.get(key))
    return info


def _register_namespaces() -> None:
    for prefix, uri in NAMESPACES.items():
        ET.register_namespace(prefix, uri)


def _resolve_parameters(system_dir: Path, parameters) -> Path:
    if isinstance(parameters, str) and (system_dir / "parameters" / parameters).is_dir():
        return system_dir / "parameters" / parameters
    path = Path(parameters)
    if not path.is_dir():
        known = sorted(p.name for p in (system_dir / "parameters").iterdir() if p.is_dir()) \
            if (system_dir / "parameters").is_dir() else []
        raise FileNotFoundError(f"parameter set {str(parameters)!r}: neither {system_dir / 'parameters' / str(parameters)} "
                                f"nor a directory; sets of this system: {', '.join(known) or 'none'}")
    return path


def package_ssp(system_dir, fmu_dir, out_path, parameters=None) -> Path:
    """Write ``out_path`` (.ssp zip) for the system in ``system_dir``; return its path.

    system_dir: folder with ``SystemStructure.ssd`` (component sources ``resources/<Model>.fmu``,
        parameter bindings ``parameters/<set>/<component>.ssv``).
    fmu_dir: folder with the built FMUs (``dualcrane build-fmus``); each component's FMU is
        ``fmu_dir/<file name of its source>``. None: the sources next to the .ssd.
    parameters: None -- the parameter files the SSD binds; a set name -- the directory
        ``system_dir/parameters/<name>``; or a path to any directory of ``<component>.ssv``
        files (e.g. ``systems/ik_compensation/parameters/Run24J`` for the open-loop system:
        the control-off variant of that run; files of components the system does not
        have are left out). Every component is then bound to its file in that set and
        the DefaultExperiment takes the set's stop time and step.

    Raises ValueError (a source or binding that is absolute or leaves the package, a set
    that lacks a component or disagrees on its stop time) or FileNotFoundError (an FMU or
    .ssv file that is not there), naming it.
    """
    system_dir = Path(system_dir)
    ssd_path = system_dir / SSD_NAME
    if not ssd_path.is_file():
        raise FileNotFoundError(f"{ssd_path} not found")
    _register_namespaces()
    ssd_bytes = ssd_path.read_bytes()
    tree = ET.ElementTree(ET.fromstring(ssd_bytes))
    root = tree.getroot()
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise ValueError(f"{ssd_path}: no ssd:System")
    components = system.findall(f"{_q('ssd', 'Elements')}/{_q('ssd', 'Component')}")

    entries: dict[str, Path] = {}  # zip entry -> file on disk
    for comp in components:
        name, src = comp.get("name"), comp.get("source", "")
        rel = _relative(src, f"component {name!r} source")
        fmu = (Path(fmu_dir) / rel.name) if fmu_dir is not None else system_dir.joinpath(*rel.parts)
        if not fmu.is_file():
            raise FileNotFoundError(f"component {name!r}: FMU {fmu} not found (build the FMUs with "
                                    "`dualcrane build-fmus`)")
        entries[rel.as_posix()] = fmu

    rewritten = False
    if parameters is None:
        for comp in components:
            for b in comp.iter(_q("ssd", "ParameterBinding")):
                if b.get("source") is None:
                    continue
                rel = _relative(b.get("source"), f"component {comp.get('name')!r} parameter binding")
                path = system_dir.joinpath(*rel.parts)
                if not path.is_file():
                    raise FileNotFoundError(f"component {comp.get('name')!r}: parameter file {path} not found")
                entries[rel.as_posix()] = path
                entries.update(data_files(path, rel.parent))
    else:
        set_dir = _resolve_parameters(system_dir, parameters)
        stop_times, steps = set(), set()
        for comp in components:
            name = comp.get("name")
            ssv = set_dir / f"{name}.ssv"
            if not ssv.is_file():
                raise FileNotFoundError(f"parameter set {set_dir}: no {name}.ssv for component {name!r}")
            info = parameter_set_info(ssv)
            if "stopTime" in info:
                stop_times.add(info["stopTime"])
            if "stepSize" in info:
                steps.add(info["stepSize"])
            rel = PurePosixPath("parameters", set_dir.name, f"{name}.ssv")
            _relative(rel.as_posix(), f"parameter set {set_dir.name!r}")
            entries[rel.as_posix()] = ssv
            entries.update(data_files(ssv, rel.parent))
            bindings = comp.find(_q("ssd", "ParameterBindings"))
            if bindings is None:
                bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
                # schema order: Connectors, ElementGeometry, ParameterBindings, Annotations
                ann = comp.find(_q("ssd", "Annotations"))
                if ann is not None:
                    comp.remove(bindings)
                    comp.insert(list(comp).index(ann), bindings)
            tail = bindings.tail
            for child in list(bindings):
                bindings.remove(child)
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"), source=rel.as_posix())
            binding.tail = tail
        if len(stop_times) > 1 or len(steps) > 1:
            raise ValueError(f"parameter set {set_dir}: the components disagree on the experiment "
                             f"(stop times {sorted(stop_times)}, steps {sorted(steps)})")
        experiment = root.find(_q("ssd", "DefaultExperiment"))
        if experiment is not None and stop_times:
            experiment.set("stopTime", repr(stop_times.pop()))
        if experiment is not None and steps:
            for alg in experiment.iter(_q("osp", "FixedStepAlgorithm")):
                alg.set("baseStepSize", repr(next(iter(steps))))
        rewritten = True

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".tmp")
    ssd_out = (('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n")
               .encode("utf-8") if rewritten else ssd_bytes)
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(_info(SSD_NAME), ssd_out)
        for entry in sorted(entries, key=lambda e: (not e.startswith("resources/"), e)):
            zf.writestr(_info(entry), entries[entry].read_bytes())
    os.replace(tmp, out_path)
    return out_path


def _info(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    return info
