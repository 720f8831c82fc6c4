"""OSP files for the dualcrane FMUs and systems (Open Simulation Platform, libcosim).

Two file kinds, one function each:

* :func:`model_description` -- ``<Model>_OspModelDescription.xml`` for an FMU (OSP
  Interface Specification, ``OspModelDescription-1.0.1.xsd``): the FMU's inputs and
  outputs grouped by physical quantity (LinearDisplacement, AngularDisplacement,
  LinearVelocity, AngularVelocity, LinearAcceleration, AngularAcceleration, Force,
  Torque), one causality per group; the x/z components of one vector (``x_s``/``z_s``,
  ``payload_x_dot``/``payload_z_dot``, ``x8_dot_cmd``/``z8_dot_cmd``) form one group with
  ``axis="x"``/``"z"``, angles, angular rates and torques about +y carry ``axis="y"``
  (z down, angles about +y: the project's convention), scalar quantities (cable lengths
  and tensions) have no axis.  Variables of other units (power, condition number,
  residuals) are not grouped.  libcosim reads the file from next to the FMU.
* :func:`system_structure` -- ``OspSystemStructure.xml`` (``OspSystemStructure.xsd``,
  version 0.1) of an SSP system: the components as ``Simulator``s (same ``source`` as in
  the .ssd, relative to the file), the parameter values of the system's bound (default)
  set as ``InitialValues``, the connections as ``VariableConnection``s (output first),
  ``StartTime``/``EndTime`` from the DefaultExperiment and ``BaseStepSize`` (0.01 s).

:func:`validate` checks either kind against the OSP schemas of :func:`schema_dir`
(``$OSP_SCHEMA_DIR``, else ``shared/schemas/osp`` beside the checkout; the schemas are not
part of this repository; the model-description schema includes ``fmi2Unit.xsd``, taken
from fmpy).
:func:`write_osp_folder` makes a folder libcosim can load with
``CosimExecution.from_osp_config_file``: the system's FMUs under ``resources/`` with
their model descriptions, and ``OspSystemStructure.xml``.

    dualcrane osp SYSTEM FMU_DIR OUT_DIR
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from lxml import etree

from dualcrane.cosim import ssp
OSPMD_NS = "https://open-simulation-platform.com/OspModelDescription/1.0.1"
OSPSS_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
#: last resort of schema_dir(): where the development machine keeps the OSP schemas
DEFAULT_SCHEMA_DIR = Path("/work/shared/schemas/osp")
BASE_STEP = 0.01

#: FMU unit -> OSP-IS variable group type
GROUP_TYPES = {"m": "LinearDisplacement", "rad": "AngularDisplacement", "m/s": "LinearVelocity",
               "rad/s": "AngularVelocity", "m/s2": "LinearAcceleration", "rad/s2": "AngularAcceleration",
               "N": "Force", "N.m": "Torque"}
#: element order of VariableGroupsType (an xs:sequence) for the types used here
_ORDER = ("Generic", "Force", "Torque", "Voltage", "Pressure", "LinearVelocity", "AngularVelocity", "Current",
          "VolumeFlowRate", "LinearDisplacement", "AngularDisplacement", "Charge", "Volume", "LinearAcceleration",
          "AngularAcceleration")
_ANGULAR_Y = ("theta", "beta1", "beta2", "rho", "tau")


def schema_dir() -> Path:
    """$OSP_SCHEMA_DIR, else shared/schemas/osp beside the source checkout (where the
    project's shared folder is laid), else DEFAULT_SCHEMA_DIR."""
    if os.environ.get("OSP_SCHEMA_DIR"):
        return Path(os.environ["OSP_SCHEMA_DIR"])
    for parent in Path(__file__).resolve().parents:
        cand = parent / "shared" / "schemas" / "osp"
        if cand.is_dir():
            return cand
    return DEFAULT_SCHEMA_DIR


# --------------------------------------------------------------------------------------
# OspModelDescription
# --------------------------------------------------------------------------------------
def _fmu_variables(fmu_path):
    """[(name, causality, type, unit)] from the FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu_path) as zf:
        root = etree.fromstring(zf.read("modelDescription.xml"))
    out = []
    for sv in root.iter("ScalarVariable"):
        typ = next((c for c in sv if isinstance(c.tag, str)), None)
        out.append((sv.get("name"), sv.get("causality", "local"), typ.tag if typ is not None else None,
                    typ.get("unit") if typ is not None else None))
    return root.get("modelName"), out


def _axis_key(name):
    """(group key, axis) of a variable name: the x/z component token of a vector
    becomes 'xz' with axis x/z; angles/rates/torques about +y get axis y."""
    tokens = name.split("_")
    for i, tok in enumerate(tokens):
        if tok in ("x", "z") or (len(tok) > 1 and tok[0] in "xz" and tok[1:].isdigit()):
            key = tokens[:i] + ["xz" + tok[1:]] + tokens[i + 1:]
            return "_".join(key), tok[0]
    if any(tokens[0].startswith(p) for p in _ANGULAR_Y) or "theta" in tokens:
        return name, "y"
    return name, None


def variable_groups(variables):
    """{group type: [(group name, causality, [(variable, unit, axis)])]} of the inputs and
    outputs whose unit maps to an OSP-IS group type."""
    groups = {}
    for name, causality, typ, unit in variables:
        if causality not in ("input", "output") or typ != "Real" or unit not in GROUP_TYPES \
                or name.startswith("residual"):  # constraint residuals are no physical quantity
            continue
        key, axis = _axis_key(name)
        gtype = GROUP_TYPES[unit]
        gname = key if causality == "output" else key + "_in" if not key.endswith("_in") else key
        groups.setdefault((gtype, gname, causality), []).append((name, unit, axis))
    out = {}
    for (gtype, gname, causality), members in groups.items():
        out.setdefault(gtype, []).append((gname, causality, sorted(members, key=lambda m: "xyz".find(m[2] or "x"))))
    return out


def model_description(fmu_path) -> bytes:
    """The OspModelDescription.xml text of an FMU (bytes, UTF-8)."""
    model, variables = _fmu_variables(fmu_path)
    E = lambda tag, **a: etree.Element(f"{{{OSPMD_NS}}}{tag}", {k: v for k, v in a.items() if v is not None},
                                       nsmap={None: OSPMD_NS})
    root = E("OspModelDescription", version="1.0")
    root.append(etree.Comment(f" variable groups of {model}.fmu (dualcrane.cosim.osp); z axis down, angles about +y "))
    vg = etree.SubElement(root, f"{{{OSPMD_NS}}}VariableGroups")
    groups = variable_groups(variables)
    for gtype in _ORDER:
        for gname, _causality, members in groups.get(gtype, ()):
            g = etree.SubElement(vg, f"{{{OSPMD_NS}}}{gtype}", name=gname)
            for name, unit, axis in members:
                attrs = {"ref": name, "unit": unit}
                if axis:
                    attrs["axis"] = axis
                etree.SubElement(g, f"{{{OSPMD_NS}}}Variable", attrs)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_model_description(fmu_path, out_dir=None) -> Path:
    """Write ``<stem>_OspModelDescription.xml`` next to the FMU (or into out_dir)."""
    fmu_path = Path(fmu_path)
    out = Path(out_dir or fmu_path.parent) / f"{fmu_path.stem}_OspModelDescription.xml"
    out.write_bytes(model_description(fmu_path))
    return out


# --------------------------------------------------------------------------------------
# OspSystemStructure
# --------------------------------------------------------------------------------------
def _num(x: float) -> str:
    return repr(float(x))


def system_structure(system_location, *, base_step: float = BASE_STEP, end_time: float | None = None) -> bytes:
    """OspSystemStructure.xml (bytes) of an SSP system folder / .ssd: simulators with the
    bound parameter values as initial values, connections output -> input."""
    system = ssp.load_system(system_location)
    try:
        E = lambda parent, tag, text=None, **a: _sub(parent, tag, text, a)
        root = etree.Element(f"{{{OSPSS_NS}}}OspSystemStructure", version="0.1", nsmap={None: OSPSS_NS})
        root.append(etree.Comment(f" {system.name}: written by dualcrane.cosim.osp from {Path(system_location).name} "))
        E(root, "StartTime", _num(system.start_time or 0.0))
        stop = end_time if end_time is not None else system.stop_time
        if stop is not None:
            E(root, "EndTime", _num(stop))
        E(root, "BaseStepSize", _num(base_step))
        E(root, "Algorithm", "fixedStep")
        sims = E(root, "Simulators")
        for name, comp in system.components.items():
            sim = E(sims, "Simulator", name=name, source=comp.source)
            if comp.parameters:
                ivs = E(sim, "InitialValues")
                for p in comp.parameters:
                    iv = E(ivs, "InitialValue", variable=p.name)
                    E(iv, p.type, value=_value(p))
        conns = E(root, "Connections")
        for c in system.connections:
            vc = E(conns, "VariableConnection")
            E(vc, "Variable", simulator=c.start_element, name=c.start_connector)
            E(vc, "Variable", simulator=c.end_element, name=c.end_connector)
        return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    finally:
        if system.root is not None:
            shutil.rmtree(system.root, ignore_errors=True)


def _sub(parent, tag, text, attrs):
    el = etree.SubElement(parent, f"{{{OSPSS_NS}}}{tag}", {k: str(v) for k, v in attrs.items()})
    if text is not None:
        el.text = text
    return el


def _value(p: ssp.Parameter) -> str:
    if p.type == "Boolean":
        return "true" if p.value in (True, "true", "1", 1) else "false"
    if p.type == "Real":
        if p.unit not in (None, "", "m", "rad", "s", "kg", "1") and p.unit in ssp.KNOWN_UNITS:
            u = ssp.KNOWN_UNITS[p.unit]
            if u.factor != 1.0 or u.offset != 0.0:
                raise ValueError(f"{p.origin}: {p.name} in {p.unit}: OspSystemStructure has no units, "
                                 "convert to SI first")
        return _num(p.value)
    return str(p.value)


def write_system_structure(system_location, out_path, **kwargs) -> Path:
    out_path = Path(out_path)
    out_path.write_bytes(system_structure(system_location, **kwargs))
    return out_path


def write_osp_folder(system_location, fmu_dir, out_dir, **kwargs) -> Path:
    """out_dir/OspSystemStructure.xml plus resources/<Model>.fmu and
    resources/<Model>_OspModelDescription.xml for every component; returns the xml path."""
    out_dir = Path(out_dir)
    (out_dir / "resources").mkdir(parents=True, exist_ok=True)
    system = ssp.load_system(system_location)
    for comp in system.components.values():
        src = Path(fmu_dir) / Path(comp.source).name
        if not src.exists():
            raise FileNotFoundError(f"{comp.name}: {src} not found (dualcrane build-fmus --out {fmu_dir})")
        dst = out_dir / comp.source
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
        write_model_description(dst)
    return write_system_structure(system_location, out_dir / "OspSystemStructure.xml", **kwargs)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
_SCHEMAS = {}


def _schema(kind: str) -> etree.XMLSchema:
    if kind not in _SCHEMAS:
        d = schema_dir()
        if kind == "model":
            tmp = Path(tempfile.mkdtemp(prefix="dualcrane-osp-xsd-"))
            shutil.copy2(d / "OspModelDescription-1.0.1.xsd", tmp)
            import fmpy
            shutil.copy2(Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2Unit.xsd", tmp)
            _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(tmp / "OspModelDescription-1.0.1.xsd")))
            shutil.rmtree(tmp, ignore_errors=True)
        elif kind == "system":
            _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(d / "OspSystemStructure.xsd")))
        elif kind == "annotations":
            _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(d / "OSPAnnotations.xsd")))
        else:
            raise ValueError(f"unknown OSP file kind {kind!r}")
    return _SCHEMAS[kind]


def validate(path_or_bytes, kind: str) -> list[str]:
    """Schema errors of an OSP file ('model' | 'system' | 'annotations'); [] if valid."""
    if isinstance(path_or_bytes, (bytes, bytearray)):
        doc = etree.fromstring(bytes(path_or_bytes)).getroottree()
    else:
        doc = etree.parse(str(path_or_bytes))
    schema = _schema(kind)
    if schema.validate(doc):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


# --- reading: OSP functions (OspSystemStructure.xml <Functions>) ------------------------------

def function_connections(path, functions_el, signal_connections, system) -> list:
    """The `ssp.Connection`s that an OspSystemStructure's LinearTransformation functions make.

    libcosim computes a LinearTransformation as out = offset + factor * in
    (cosim/function/linear_transformation.cpp) in the same transfer as the variable
    connections, after every step (fixed_step_algorithm calculate_and_transfer), so a
    function fed by one variable (``<Signal function="f" name="in"/>``) and feeding another
    (``name="out"``) is a Real connection from the one to the other with the function's
    factor and offset: ``transformed`` (instead of a unit conversion; our master gives
    x * factor + offset, the same float).  libcosim connects exactly one variable to each
    signal (osp_config_parser.cpp connect_linear_transformation_functions: the first
    SignalConnection found; a missing one is its error), so a function whose in or out has
    no or several connections is refused rather than run otherwise than libcosim runs it;
    so are other functions (Sum, VectorSum), signal names other than in/out and unknown
    function names, each with its line."""
    functions = {}
    for el in (functions_el if functions_el is not None else []):
        if not isinstance(el.tag, str):
            continue
        where = ssp._where(path, el)
        name = el.get("name")
        if ssp._local(el) != "LinearTransformation":
            raise ssp.SystemFileError(f"{where}: OSP function {ssp._local(el)} {name!r} is not supported "
                                      "(LinearTransformation is)")
        if not name:
            raise ssp.SystemFileError(f"{where}: a LinearTransformation needs a name")
        if name in functions:
            raise ssp.SystemFileError(f"{where}: function name {name!r} is used twice")
        try:
            factor, offset = float(el.get("factor", "1")), float(el.get("offset", "0"))
        except ValueError:
            raise ssp.SystemFileError(f"{where}: LinearTransformation {name!r}: factor {el.get('factor')!r} / "
                                      f"offset {el.get('offset')!r} is not a number") from None
        functions[name] = {"factor": factor, "offset": offset, "where": where, "in": [], "out": []}
    for c in signal_connections:
        where = ssp._where(path, c)
        ends = [e for e in c if isinstance(e.tag, str)]
        var = [e for e in ends if ssp._local(e) == "Variable"]
        sig = [e for e in ends if ssp._local(e) == "Signal"]
        if len(var) != 1 or len(sig) != 1 or len(ends) != 2:
            raise ssp.SystemFileError(f"{where}: a SignalConnection needs one Variable and one Signal")
        v, s = var[0], sig[0]
        if v.get("simulator") not in system.components:
            raise ssp.SystemFileError(f"{ssp._where(path, v)}: simulator {v.get('simulator')!r} is not in Simulators")
        fn = functions.get(s.get("function"))
        if fn is None:
            raise ssp.SystemFileError(f"{ssp._where(path, s)}: function {s.get('function')!r} is not in Functions")
        if s.get("name") not in ("in", "out"):
            raise ssp.SystemFileError(f"{ssp._where(path, s)}: LinearTransformation {s.get('function')!r} has no "
                                      f"signal {s.get('name')!r} (it has in and out)")
        fn[s.get("name")].append((v.get("simulator"), v.get("name"), where))
    out = []
    for name, fn in functions.items():
        for sig, what in (("in", "input"), ("out", "output")):
            if len(fn[sig]) != 1:
                lines = ", ".join(w for *_, w in fn[sig]) or "none"
                raise ssp.SystemFileError(f"{fn['where']}: LinearTransformation {name!r} needs one {what} connection "
                                          f"(signal {sig!r}), it has {len(fn[sig])} ({lines}); libcosim connects "
                                          "one (use one function per destination)")
        src_sim, src_var, _ = fn["in"][0]
        for dst_sim, dst_var, where in fn["out"]:
            out.append(ssp.Connection(src_sim, src_var, dst_sim, dst_var, factor=fn["factor"], offset=fn["offset"],
                                      origin=f"{where} (LinearTransformation {name!r})", transformed=True))
    return out
