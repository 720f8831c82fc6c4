"""Package a system folder (``systems/<name>/``) as a self-contained, *flattened* SSP 1.0
archive for other hosts (``dualcrane ssp``).

Our folders are the factored source form: a shared rig.ssv bound first to every component
that has the rig, other shared files, per-run files and a pose from which our reader
computes the initial positions (systems/README.md).  libcosim's ssp_loader applies only
the first ParameterBinding of each component in its default set, and Ecos one named set;
neither reads system-level connectors or our pose annotation.  So the archive has
``SystemStructure.ssd`` at its root with exactly one binding per component,
``parameters/<run>/<component>.ssv`` holding every value the component resolves to
(`dualcrane.cosim.parameters.resolve`, ``res.flat``), all ParameterSets named after the
run, the FMUs under ``resources/`` and the run's data files beside its .ssv files.  The
same inputs give the same bytes.

Standard library only besides dualcrane's own reader (zipfile, xml.etree).
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET

from dualcrane.cosim.ssp import NS

__all__ = ["package_ssp", "parameter_set_info", "render_ssv", "pose_parameters", "NAMESPACES"]

#: The SSP namespace table (one, in `dualcrane.cosim.ssp`).
NAMESPACES = NS
SSD_NAME = "SystemStructure.ssd"
#: a fixed timestamp: the same inputs give a byte-identical archive
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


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
    """The parameters of a ``pose.ssv`` [(name, type, value, unit)] in the reader's SI units
    (`dualcrane.cosim.parameters.POSE`): rho_I2 left out means the static equilibrium (Eq.
    IV.1) on whatever rig the run resolves, x8 left out 0."""
    from dualcrane.cosim.parameters import POSE
    given = {"height": height, "theta_p": theta_p, "rho_I1": rho_I1, "rho_I2": rho_I2, "x8": x8}
    return [(n, "Real", float(given[n]), POSE[n][0]) for n in POSE if given[n] is not None]


def _q(prefix: str, tag: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{tag}"


def _relative(uri: str, what: str) -> PurePosixPath:
    """A relative URI without scheme, authority or '..' (what SSP requires inside an .ssp)."""
    parsed = urlparse(uri)
    path = PurePosixPath(unquote(parsed.path))
    if parsed.scheme or parsed.netloc or path.is_absolute() or ".." in path.parts or not path.parts:
        raise ValueError(f"{what}: {uri!r} is not a relative path inside the package (no scheme, no '..')")
    return PurePosixPath(*[p for p in path.parts if p != "."])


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


def _parameter_folders(system_dir: Path, parameters) -> list:
    """The parameter-set folders (and qualified files) ``parameters`` names: None -> none (the
    SSD's own bindings and pose); a set name of this system; a path; or a list of these, in
    order (e.g. [ik_compensation/parameters, ik_compensation/parameters/Run24J] for the
    open-loop twin of Run24J)."""
    if parameters is None:
        return []
    items = list(parameters) if isinstance(parameters, (list, tuple)) else [parameters]
    out = []
    for item in items:
        if isinstance(item, str) and (system_dir / "parameters" / item).is_dir():
            out.append(system_dir / "parameters" / item)
            continue
        path = Path(item)
        if not path.exists():
            pdir = system_dir / "parameters"
            known = sorted(d.name for d in pdir.iterdir() if d.is_dir()) if pdir.is_dir() else []
            raise FileNotFoundError(f"parameter set {str(item)!r}: neither {pdir / str(item)} nor a folder or file; "
                                    f"sets of this system: {', '.join(known) or 'none'}")
        out.append(path)
    return out


def _run_info(folders, system) -> dict:
    """The run's name and experiment: from the last folder's dualcrane.scenario annotations
    (any of its files), else the default run's pose file, else the SSD."""
    for d in reversed([f for f in folders if Path(f).is_dir()]):
        for f in sorted(Path(d).glob("*.ssv")):
            info = parameter_set_info(f)
            if "stopTime" in info:  # the run is the folder: its name wins over the files' set name
                return {**info, "name": Path(d).name}
        return {"name": Path(d).name}
    pose = getattr(system, "pose", None)
    if pose is not None:
        return {"name": pose.parent.name, **{k: v for k, v in parameter_set_info(pose).items() if k != "name"}}
    return {"name": system.name}


def package_ssp(system_dir, fmu_dir, out_path, parameters=None, overrides=()) -> Path:
    """Write ``out_path`` (.ssp zip), the *flattened* form of a system for other hosts; return
    its path.

    Our system folders are the factored source form (shared rig.ssv, plant.ssv, drives.ssv,
    per-run files, a pose; systems/README.md).  libcosim applies only the first binding of
    each component and Ecos one named parameter set, and neither reads system-level
    connectors, so the archive holds what every component resolves to
    (`dualcrane.cosim.parameters.resolve`: bindings, ``parameters``, ``overrides``, Jp
    following mp, the pose's initial positions and payload pose) as exactly **one**
    ParameterBinding per component, ``parameters/<run>/<component>.ssv``, every
    ParameterSet named after the run, and no pose annotation.

    system_dir: folder with ``SystemStructure.ssd`` (component sources ``resources/<Model>.fmu``).
    fmu_dir: folder with the built FMUs (``dualcrane build-fmus``). Each component's FMU is
        found as `dualcrane run` finds it (`dualcrane.cosim.master.find_fmu`): its source
        beside the .ssd, else ``fmu_dir/<file name of its source>``.
    parameters: None -- the system's default run; a set name -- ``system_dir/parameters/<name>``;
        a folder or qualified .ssv file; or a list of them, applied in order (a closed-loop
        system's ``parameters/`` then a run folder: its control-off twin on ``open_loop``;
        files of components the system does not have are then skipped).  The DefaultExperiment
        takes the run's stop time and step (its files' ``dualcrane.scenario`` annotation).
    overrides: ``--set`` texts (``inst.var=value``, ``rig.NAME=value``, ``pose.NAME=value``).

    Raises ValueError (a source that is absolute or leaves the package), FileNotFoundError
    (an FMU or parameter set that is not there) or `dualcrane.cosim.parameters.ParameterError`
    (a value the reader refuses), naming it.
    """
    from dualcrane.cosim import parameters as prm
    from dualcrane.cosim import ssp

    system_dir = Path(system_dir)
    ssd_path = system_dir / SSD_NAME
    if not ssd_path.is_file():
        raise FileNotFoundError(f"{ssd_path} not found")
    _register_namespaces()
    tree = ET.ElementTree(ET.fromstring(ssd_path.read_bytes()))
    root = tree.getroot()
    system_el = root.find(_q("ssd", "System"))
    if system_el is None:
        raise ValueError(f"{ssd_path}: no ssd:System")
    components = system_el.findall(f"{_q('ssd', 'Elements')}/{_q('ssd', 'Component')}")

    from dualcrane.cosim.master import find_fmu
    system = ssp.load_system(system_dir)
    entries: dict[str, object] = {}  # zip entry -> file on disk, or bytes
    fmus = {}
    for comp in components:
        name, src = comp.get("name"), comp.get("source", "")
        rel = _relative(src, f"component {name!r} source")
        # as `dualcrane run` finds it: beside the system first (a user's controller in a
        # copy's resources/), then the build folder
        dirs = [Path(fmu_dir)] if fmu_dir is not None else []
        fmu = find_fmu(system.components[name], dirs)
        if fmu is None:
            looked = [str(system_dir.joinpath(*rel.parts))] + [str(d / rel.name) for d in dirs]
            raise FileNotFoundError(f"component {name!r}: FMU {' or '.join(looked)} not found (build the FMUs "
                                    "with `dualcrane build-fmus`)")
        entries[rel.as_posix()] = fmu
        fmus[name] = fmu

    folders = _parameter_folders(system_dir, parameters)
    variables = {name: prm.variables_of(fmus[name]) for name in system.components}
    res = prm.resolve(system, variables, folders, list(overrides), skip_unknown_components=bool(folders))
    info = _run_info(folders, system)
    set_name = info["name"]
    if info.get("control") == "ik" and "ik" not in system.components:
        # a closed-loop run on a system without the controller: its control-off twin
        set_name, info["control"] = f"{set_name}_off", "off"
    _relative(f"parameters/{set_name}", f"parameter set {set_name!r}")
    scenario = {k: info[k] for k in ("startTime", "stopTime", "stepSize") if k in info}

    for comp in components:
        name = comp.get("name")
        rel = PurePosixPath("parameters", set_name, f"{name}.ssv")
        params = []
        for pname, typ, value, unit in res.flat(name):
            if typ == "String" and pname.endswith(ssp.FILE_SUFFIX) and value and Path(str(value)).is_file():
                # a data file travels with the .ssv and is named relative to it (systems/README.md rule 10)
                f = Path(str(value))
                entries[(rel.parent / f.name).as_posix()] = f
                value = f.name
            params.append((pname, typ, value, unit))
        desc = (f"{name} of {set_name}: every value it resolves to in the factored source form "
                f"{system_dir.name}/ (flattened by dualcrane.cosim.ssp_package.package_ssp)")
        ann = dict(name=set_name, component=name, control=info.get("control", ""), **scenario) if scenario else None
        entries[rel.as_posix()] = render_ssv(set_name, params, desc, ann, "dualcrane ssp").encode("utf-8")
        bindings = comp.find(_q("ssd", "ParameterBindings"))
        if bindings is None:
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            # schema order: Connectors, ElementGeometry, ParameterBindings, Annotations
            ann_el = comp.find(_q("ssd", "Annotations"))
            if ann_el is not None:
                comp.remove(bindings)
                comp.insert(list(comp).index(ann_el), bindings)
            bindings.text = "\n          "
            bindings.tail = "\n      "
        tail = bindings[0].tail if len(bindings) else "\n        "
        for child in list(bindings):
            bindings.remove(child)
        binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"), source=rel.as_posix())
        binding.tail = tail
    # the system-level bindings are in the components' files now; the pose annotation is ours
    for pbs in system_el.findall(_q("ssd", "ParameterBindings")):
        system_el.remove(pbs)
    anns = system_el.find(_q("ssd", "Annotations"))
    if anns is not None:
        for a in list(anns):
            if a.get("type") == "dualcrane.pose":
                anns.remove(a)
        if not len(anns):
            system_el.remove(anns)
            if len(system_el):
                system_el[-1].tail = "\n  "
    experiment = root.find(_q("ssd", "DefaultExperiment"))
    if experiment is not None and "stopTime" in scenario:
        experiment.set("stopTime", repr(scenario["stopTime"]))
    if experiment is not None and "stepSize" in scenario:
        for alg in experiment.iter(_q("osp", "FixedStepAlgorithm")):
            alg.set("baseStepSize", repr(scenario["stepSize"]))

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".tmp")
    ssd_out = ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(_info(SSD_NAME), ssd_out)
        for entry in sorted(entries, key=lambda e: (not e.startswith("resources/"), e)):
            data = entries[entry]
            zf.writestr(_info(entry), data if isinstance(data, bytes) else Path(data).read_bytes())
    os.replace(tmp, out_path)
    return out_path


def _info(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    return info
