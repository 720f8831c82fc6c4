"""The one parameter reader of dualcrane: what value every variable of a system gets, for
the FMU co-simulation (`dualcrane.cosim.master`) and for the monolithic reference engine
(`dualcrane.experiments.runner`) alike, from the same variable tables (the FMUs'
modelDescription.xml, read with `variables_of`, never instantiated).

Sources, in the order they apply (a later value overrides an earlier one, SSP 1.0 order):

1. the SSD's parameter bindings of each component, in order (shared files first: the rig,
   plant.ssv, drives.ssv; then the default run's own file), then the system-level
   bindings (qualified names).  A file bound to several components (a *shared file*) gives
   each of its names to every bound component whose FMU has it; a name that none of them
   has is refused.  A file bound to one component is strict: every name must exist.
2. parameter-set folders (``--parameters F``, a shipped scenario), in order: ``F/X.ssv``
   replaces the binding whose file stem is X (on every component it is bound to, so
   ``F/rig.ssv`` replaces the rig everywhere; where a component has several bindings with
   that stem, the default run's own file, else the last one).  A component-named X.ssv that
   replaces no run file of its component is applied on top of that component's bindings
   (nothing is dropped); ``F/pose.ssv`` replaces the pose.  Files named after nothing the
   system has are refused (skipped with ``skip_unknown_components``).
3. qualified .ssv files (``component.variable`` names), then ``--set inst.var=value``
   overrides, in that order.  Two virtual instances: ``rig.<name>`` sets a rig parameter
   on every component that takes the rig; ``pose.<name>`` sets the pose.

Then, in this order:

4. Jp follows mp: on a component that takes the rig, if a source later than the one that
   gave Jp changes mp, dp1 or dp2 (or no source gave Jp), Jp = mp/12 (3 + (dp1 + dp2)^2)
   (uniform bar, Eq. III.1, `dualcrane.core.geometry.CraneGeometry`), with a note.
5. the rig (`RIG`) must be the same on every component that takes it (dualcrane's plant,
   IK and hold controller, and whatever is bound to rig.ssv): a difference is refused
   naming both values and where they came from.
6. a pose (height, theta_p, rho_I1, optional rho_I2 and x8) sets luff1/luff2.position0 =
   beta1/beta2, hoist1/hoist2.position0 = Lh1/Lh2 and plant.payload_x0/z0/theta0 = x8, z8,
   theta_p of `dualcrane.core.configurator.configure` on the resolved rig (Eq.
   III.2-III.5; rho_I2 by default from static equilibrium, Eq. IV.1).  An explicit value
   that disagrees by more than `POSE_TOLERANCE` is refused; an unreachable pose is refused
   with the configurator's reason.
7. strict: unknown names, units of another dimension than the variable's (SI exponents
   compared), unknown units, wrong types, outputs, calculated parameters and constants are
   refused with file:line (or the --set text); in a system of dualcrane's own FMUs with a
   pose (or ``strict_inputs=True``), so is an input that is neither connected nor given a
   value.  Foreign FMUs keep FMI's start-value semantics.

Every refusal is a `ParameterError` (an `ssp.SystemFileError`: exit code 2, no traceback).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from dualcrane.core.errors import DualCraneError, parse_boolean
from dualcrane.cosim import ssp

__all__ = ["OWN_FMUS", "POSE", "POSE_TOLERANCE", "RIG", "ParameterError", "Resolution", "Value", "Variable",
           "parse_override", "resolve", "variables_of"]

#: the FMUs `dualcrane build-fmus` makes (the master builds only these when missing)
OWN_FMUS = frozenset({"ShipMotion.fmu", "LuffActuator.fmu", "HoistActuator.fmu", "DualCranePlant.fmu",
                      "IKController.fmu", "HoldController.fmu"})
#: the rig: crane and payload geometry, mass, inertia and gravity (`CraneGeometry`'s fields)
RIG = ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g")
#: what Jp follows (Eq. III.1)
JP_FOLLOWS = ("mp", "dp1", "dp2")
#: how far an explicit initial position may be from the pose's (m or rad): round-off of
#: the configurator, far below anything a user would mean
POSE_TOLERANCE = 1e-9
#: the pose's variables: name -> (unit, required)
POSE = {"height": ("m", True), "theta_p": ("rad", True), "rho_I1": ("rad", True), "rho_I2": ("rad", False),
        "x8": ("m", False)}
#: the virtual instances of --set and qualified files
VIRTUAL = ("rig", "pose")


class ParameterError(ssp.SystemFileError):
    """A parameter value that the reader refuses: the message names file and line (or the
    --set text), instance and variable."""


# --------------------------------------------------------------------------------------
# variables
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variable:
    """One FMU variable as its modelDescription declares it.  ``exponents``: the SI
    base-unit exponents of ``unit`` (in the order of `dualcrane.core.units.BASE`; from the
    FMU's UnitDefinitions, else the unit table; None if unknown), ``factor``/``offset`` to
    SI; ``items``: an Enumeration's ((name, value), ...); ``start``: the start value in the
    variable's type (None if none); ``fmu``: the FMU's file name."""

    name: str
    type: str
    causality: str = "local"
    variability: str = "continuous"
    unit: str | None = None
    exponents: tuple | None = None
    factor: float = 1.0
    offset: float = 0.0
    items: tuple = ()
    start: object = None
    description: str = ""
    fmu: str = ""

    @property
    def settable(self) -> bool:
        """What a binding may set (FMI 2.0): parameters (fixed or tunable) and inputs."""
        return self.causality in ("parameter", "input") and self.variability != "constant"


def _unit_definitions(root) -> dict:
    out = {}
    ud = root.find("UnitDefinitions")
    for u in (ud if ud is not None else []):
        if u.tag != "Unit":
            continue
        b = u.find("BaseUnit")
        exps = tuple(int(b.get(k, 0)) if b is not None else 0 for k in ssp.BASE)
        f = float(b.get("factor", 1.0)) if b is not None else 1.0
        o = float(b.get("offset", 0.0)) if b is not None else 0.0
        out[u.get("name")] = ssp.Unit(u.get("name"), exps, f, o)
    return out


def _start(typ, text, where):
    if text is None:
        return None
    try:
        if typ == "Real":
            return float(text)
        if typ in ("Integer", "Enumeration"):
            return int(text)
        if typ == "Boolean":
            return parse_boolean(text)
        return text
    except ValueError:
        raise ParameterError(f"{where}: start value {text!r} is not a valid {typ}") from None


_VARIABLES: dict = {}


def variables_of(fmu_path) -> dict:
    """{name: Variable} of one FMU, read from its modelDescription.xml (never instantiated;
    cached per file, size and modification time)."""
    p = Path(fmu_path)
    try:
        st = p.stat()
        key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    if key is not None and key in _VARIABLES:
        return _VARIABLES[key]
    root = ssp.read_fmu_model_description(p)
    units = _unit_definitions(root)
    types = {}
    td = root.find("TypeDefinitions")
    for t in (td if td is not None else []):
        if t.tag != "SimpleType" or not len(t):
            continue
        el = t[0]
        items = tuple((it.get("name"), int(it.get("value"))) for it in el.findall("Item"))
        types[t.get("name")] = (el.tag, el.get("unit"), items)
    out = {}
    mv = root.find("ModelVariables")
    for sv in (mv if mv is not None else []):
        if sv.tag != "ScalarVariable":
            continue
        el = next((c for c in sv if isinstance(c.tag, str) and c.tag in
                   ("Real", "Integer", "Boolean", "String", "Enumeration")), None)
        if el is None:
            continue
        typ = el.tag
        declared = types.get(el.get("declaredType"), (typ, None, ()))
        unit = el.get("unit") or declared[1]
        u = units.get(unit) or ssp.KNOWN_UNITS.get(unit) if unit else None
        name = sv.get("name")
        out[name] = Variable(
            name, typ, sv.get("causality", "local"), sv.get("variability", "continuous"), unit,
            u.exponents if u is not None else None, u.factor if u is not None else 1.0,
            u.offset if u is not None else 0.0, declared[2],
            _start(typ, el.get("start"), f"{p}!modelDescription.xml:{sv.sourceline}: {name}"),
            sv.get("description", ""), p.name)
    if key is not None:
        _VARIABLES[key] = out
    return out


# --------------------------------------------------------------------------------------
# values
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Value:
    """A resolved value: ``value`` in the variable's unit and type (the variable's unit is SI
    for every FMU of dualcrane, so this is the SI value there; an Enumeration is its integer),
    ``type``, ``unit`` (the variable's), ``origin`` (file:line, --set text, pose, ...)."""

    value: object
    type: str
    unit: str | None
    origin: str
    factor: float = 1.0  # the variable's unit to SI (its UnitDefinition)
    offset: float = 0.0

    @property
    def value_SI(self):
        """The value in SI units (``value`` itself unless the variable's unit is not SI)."""
        if self.type != "Real":
            return self.value
        return self.factor * self.value + self.offset


@dataclass
class Resolution:
    """What `resolve` found.  values: {instance: {name: Value}} of every variable a source
    gives (the FMU's start value stands for the others); pose: the resolved pose {height,
    theta_p, rho_I1, rho_I2, x8} or None; configuration: `configure`'s result for it; rig:
    {name: value} the components share; notes: what the reader decided for the user (Jp
    follows mp, ...); inputs: {instance: {input: origin}} of the connected inputs."""

    values: dict = field(default_factory=dict)
    pose: dict | None = None
    pose_origin: dict = field(default_factory=dict)
    configuration: object = None
    rig: dict = field(default_factory=dict)
    rig_origin: dict = field(default_factory=dict)
    rig_components: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    variables: dict = field(default_factory=dict)

    def flat(self, instance) -> list:
        """[(name, type, value, unit)] of one instance, for writing a flattened .ssv (one
        binding per component holding every resolved value); an Enumeration by item name."""
        out = []
        vars_ = self.variables.get(instance, {})
        for name, v in self.values.get(instance, {}).items():
            value = v.value
            if v.type == "Enumeration":
                items = dict((b, a) for a, b in getattr(vars_.get(name), "items", ()))
                value = items.get(value, value)
            out.append((name, v.type, value, v.unit))
        return out

    def value(self, instance, name, default=None):
        """The value an instance's variable gets: the resolved one, else the FMU's start value."""
        v = self.values.get(instance, {}).get(name)
        if v is not None:
            return v.value
        var = self.variables.get(instance, {}).get(name)
        return var.start if var is not None and var.start is not None else default


def parse_override(text: str, instances=None):
    """'instance.variable=value' -> (instance, variable, value string).  With ``instances``
    holding a single instance, 'variable=value' names that instance's variable."""
    lhs, sep, rhs = text.partition("=")
    lhs = lhs.strip()
    if not sep or not lhs:
        raise ParameterError(f"--set {text!r}: expected instance.variable=value")
    if instances is not None and len(instances) == 1:
        only = next(iter(instances))
        inst, dot, var = lhs.partition(".")
        if not (dot and inst == only):
            return only, lhs, rhs.strip()
    inst, dot, var = lhs.partition(".")
    if not dot or not inst or not var:
        raise ParameterError(f"--set {text!r}: expected instance.variable=value")
    return inst, var, rhs.strip()


def _hint(name, names) -> str:
    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.6)
    if not close:
        close = [n for n in names if n.lower() == name.lower()]
    return f" (did you mean {close[0]!r}?)" if close else ""


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.12g}"
    return repr(v)


def _unit_of(name, units: dict, system_units: dict):
    return units.get(name) or system_units.get(name) or ssp.KNOWN_UNITS.get(name)


def coerce(var: Variable, p: ssp.Parameter, what: str, system_units=None):
    """A binding's value checked against the variable (type, unit's dimension) and converted
    to the variable's unit; a ParameterError naming ``p.origin`` and ``what`` otherwise."""
    if not var.settable:
        raise ParameterError(f"{p.origin}: {what} is a {var.causality} ({var.variability}); only parameters and "
                             "inputs can be set")
    ok = {"Real": ("Real", "Integer"), "Integer": ("Integer",), "Enumeration": ("Enumeration", "Integer", "String"),
          "Boolean": ("Boolean",), "String": ("String",)}
    if p.type not in ok.get(var.type, ()):
        raise ParameterError(f"{p.origin}: {what}: the file gives a {p.type} but the variable is {var.type}")
    value = p.value
    if var.type == "Real":
        value = float(value)
        if p.unit and p.unit != var.unit:
            # one unit table (core/units via ssp.KNOWN_UNITS, the files' ssv:Units, ssd:Units) and one
            # conversion (ssp.unit_conversion, which compares the SI exponents); the variable's unit as
            # its FMU defines it
            units = {**(system_units or {}), **(p.units or {})}
            if var.unit is None:
                u = _unit_of(p.unit, units, {})
                if u is None or any(u.exponents):
                    raise ParameterError(f"{p.origin}: {what}: the value is in {p.unit!r} but the variable has no "
                                         "unit" if u is not None else f"{p.origin}: {what}: unit {p.unit!r} is not "
                                         "defined (add it to ssv:Units or ssd:Units)")
                value = u.factor * value + u.offset
            else:
                if var.exponents is not None:
                    units[var.unit] = ssp.Unit(var.unit, var.exponents, var.factor, var.offset)
                try:
                    f, o = ssp.unit_conversion(units, p.unit, var.unit, f"{p.origin}: {what}")
                except ssp.SystemFileError as exc:
                    raise ParameterError(str(exc)) from None
                value = f * value + o
        if not math.isfinite(value):
            raise ParameterError(f"{p.origin}: {what} = {value!r} is not finite")
    elif var.type == "Enumeration":
        value = _enum_value(var, value, f"{p.origin}: {what}")
    elif var.type == "Integer":
        value = int(value)
    return value


def _enum_value(var, value, what):
    """An Enumeration value from an item name or an integer."""
    if isinstance(value, bool):
        raise ParameterError(f"{what}: {value!r} is not an item of the enumeration")
    if isinstance(value, int):
        return value
    text = str(value).strip()
    for name, v in var.items:
        if name == text:
            return int(v)
    try:
        return int(text)
    except ValueError:
        names = ", ".join(n for n, _ in var.items)
        raise ParameterError(f"{what}: {text!r} is not an item of the enumeration ({names})") from None


def _typed(raw: str, typ: str, text: str):
    """A --set value string as a Parameter value of the variable's type."""
    try:
        if typ == "Real":
            return "Real", float(raw)
        if typ == "Integer":
            return "Integer", int(raw)
        if typ == "Enumeration":
            return "Enumeration", raw
        if typ == "Boolean":
            return "Boolean", parse_boolean(raw)
        return "String", raw
    except ValueError:
        raise ParameterError(f"--set {text!r}: {raw!r} is not a valid {typ}") from None


_POSE_VARIABLES = {n: Variable(n, "Real", "parameter", "fixed", u, ssp.KNOWN_UNITS[u].exponents)
                   for n, (u, _) in POSE.items()}


# --------------------------------------------------------------------------------------
# the reader
# --------------------------------------------------------------------------------------
class _Layer:
    """One source of values: a parameter file bound to some components, or a list of
    parameters with qualified names (system-level bindings, qualified files, --set)."""

    def __init__(self, params, components=(), path=None, stem=None, origin="", run=True):
        self.params = params
        self.components = list(components)
        self.path = path
        self.stem = stem
        self.origin = origin
        self.run = run  # a run's own file (what a folder's same-stem file replaces first)


class _Reader:
    def __init__(self, system, variables, skip_unknown):
        self.system = system
        self.variables = {name: dict(variables.get(name, {})) for name in system.components}
        self.skip_unknown = skip_unknown
        self.comps = list(system.components)
        self.state = {name: {} for name in self.comps}  # name -> var -> (Value, index)
        self.changed = {name: -1 for name in self.comps}  # last index that changed mp/dp1/dp2
        self.pose = {}  # name -> (value, origin)
        self.notes = []

    # --- who takes the rig -----------------------------------------------------------
    def own(self, name) -> bool:
        comp = self.system.components[name]
        return Path(comp.source or "").name in OWN_FMUS

    def rig_components(self, layers) -> list:
        bound = {c for ls in layers.values() for lay in ls if lay.stem == "rig" for c in lay.components}
        return [c for c in self.comps if (c in bound or self.own(c))
                and any(r in self.variables[c] for r in RIG)]

    # --- assigning -------------------------------------------------------------------
    def what(self, inst, name):
        return f"parameter {inst}.{name}"

    def effective(self, inst, name):
        got = self.state[inst].get(name)
        if got is not None:
            return got[0].value, got[0].origin
        var = self.variables[inst].get(name)
        return (var.start if var is not None else None), f"start value of {var.fmu if var else '?'}"

    def assign(self, inst, p: ssp.Parameter, index, label=None):
        var = self.variables[inst].get(p.name)
        what = f"parameter {label}" if label else self.what(inst, p.name)
        if var is None:
            fmu = Path(self.system.components[inst].source or "").name
            raise ParameterError(f"{p.origin}: {what}: the FMU {fmu} has no variable {p.name!r}"
                                 + _hint(p.name, self.variables[inst]))
        value = coerce(var, p, what, self.system.units)
        if p.name in JP_FOLLOWS:
            old = self.effective(inst, p.name)[0]
            if old is None or old != value:
                self.changed[inst] = max(self.changed[inst], index)
        self.state[inst][p.name] = (Value(value, var.type, var.unit, p.origin, var.factor, var.offset), index)

    def assign_pose(self, p: ssp.Parameter):
        var = _POSE_VARIABLES.get(p.name)
        if var is None:
            raise ParameterError(f"{p.origin}: pose has no variable {p.name!r} (it has {', '.join(POSE)})"
                                 + _hint(p.name, POSE))
        self.pose[p.name] = (coerce(var, p, f"pose.{p.name}", self.system.units), p.origin)

    def assign_rig(self, p: ssp.Parameter, index, rig_comps):
        if p.name not in RIG:
            raise ParameterError(f"{p.origin}: the rig has no parameter {p.name!r} (it has {', '.join(RIG)})"
                                 + _hint(p.name, RIG))
        targets = [c for c in rig_comps if p.name in self.variables[c]]
        if not targets:
            raise ParameterError(f"{p.origin}: rig.{p.name}: no component of the system takes the rig")
        for c in targets:
            self.assign(c, p, index, label=f"rig.{p.name}")

    def assign_layer(self, inst, layer, index):
        for p in layer.params:
            if len(layer.components) > 1:
                takers = [c for c in layer.components if p.name in self.variables[c]]
                if not takers:
                    where = ", ".join(layer.components)
                    raise ParameterError(f"{p.origin}: parameter {p.name!r} of the shared file {layer.path.name} "
                                         f"(bound to {where}): none of these components' FMUs has it")
                if inst not in takers:
                    continue
            self.assign(inst, p, index)

    def assign_qualified(self, p: ssp.Parameter, index, rig_comps):
        head, dot, tail = p.name.partition(".")
        if dot and head not in self.system.components and head in VIRTUAL:
            q = ssp.Parameter(tail, p.type, p.value, p.unit, p.origin, p.units)
            return self.assign_pose(q) if head == "pose" else self.assign_rig(q, index, rig_comps)
        if not dot or head not in self.system.components:
            raise ParameterError(f"{p.origin}: parameter {p.name!r}: expected 'component.variable' with a component "
                                 f"of the system ({', '.join(self.comps)}) or rig.NAME / pose.NAME")
        self.assign(head, ssp.Parameter(tail, p.type, p.value, p.unit, p.origin, p.units), index)

    def assign_override(self, text, index, rig_comps):
        inst, var, raw = parse_override(text, self.system.components)
        if inst in VIRTUAL and inst not in self.system.components:
            if inst == "pose":
                typ, val = _typed(raw, "Real", text)
                return self.assign_pose(ssp.Parameter(var, typ, val, None, f"--set {text}"))
            typ, val = _typed(raw, "Real", text)
            return self.assign_rig(ssp.Parameter(var, typ, val, None, f"--set {text}"), index, rig_comps)
        if inst not in self.system.components:
            raise ParameterError(f"--set {text!r}: no instance {inst!r} (instances: {', '.join(self.comps)}; "
                                 "or rig, pose)")
        v = self.variables[inst].get(var)
        if v is None:
            raise ParameterError(f"--set {text!r}: instance {inst!r} has no variable {var!r}"
                                 + _hint(var, self.variables[inst]))
        typ, val = _typed(raw, v.type, text)
        self.assign(inst, ssp.Parameter(var, typ, val, None, f"--set {text}"), index)


def _read_folder(reader, folder: Path, layers, pose_layer):
    """Apply a parameter-set folder to the per-component layers (rule 2)."""
    files = sorted(folder.glob("*.ssv"))
    if not files:
        raise ParameterError(f"{folder}: no .ssv files in this parameter folder")
    system = reader.system
    for f in files:
        stem = f.stem
        if stem == "pose":
            pose_layer[0] = _Layer(ssp.read_ssv(f), (), f, "pose", str(f))
            continue
        # the bindings this file replaces: per component, its run file of that stem, else
        # (not for a component's own name: that one goes on top) its last binding of that stem
        targets = {}
        for c in reader.comps:
            same = [lay for lay in layers[c] if lay.stem == stem]
            run = [lay for lay in same if lay.run]
            if run:
                targets[c] = run[-1]
            elif same and stem not in system.components:
                targets[c] = same[-1]
        if targets:
            params = ssp.read_ssv(f)
            new = {}
            for c, old in targets.items():
                lay = new.get(id(old))
                if lay is None:
                    lay = new[id(old)] = _Layer(params, [x for x in old.components if x in targets], f, stem, str(f),
                                                old.run)
                layers[c][layers[c].index(old)] = lay
        elif stem in system.components:
            layers[stem].append(_Layer(ssp.read_ssv(f), [stem], f, stem, str(f)))
        elif not reader.skip_unknown:
            raise ParameterError(f"{f}: parameter set for component {stem!r}, which the system {system.name!r} does "
                                 f"not have ({', '.join(reader.comps)}), and no binding of the system reads a "
                                 f"{stem}.ssv")


def resolve(system: ssp.System, variables: dict, parameter_sets=(), overrides=(), skip_unknown_components=False,
            *, strict_inputs: bool | None = None) -> Resolution:
    """Resolve every value a system's variables get (module docstring, rules 1-7).

    variables: {instance: {name: Variable}} (`variables_of` of each component's FMU).
    parameter_sets: folders (rule 2) or qualified .ssv files (rule 3), in order; overrides:
    ``--set`` texts.  strict_inputs: refuse inputs of dualcrane's own FMUs that nothing
    connects or sets (default: for a system with a ``dualcrane.pose`` annotation)."""
    reader = _Reader(system, variables, skip_unknown_components)
    pose_file = getattr(system, "pose", None)
    run_dir = pose_file.parent if pose_file is not None else None
    layers = {}
    for name, comp in system.components.items():
        bindings = getattr(comp, "bindings", None)
        if bindings is None:  # a System built by hand: its parameters are one binding
            bindings = [ssp.Binding(None, None, comp.origin, comp.parameters, [name])] if comp.parameters else []
        layers[name] = [_Layer(b.parameters, b.components or [name], b.path, b.stem, b.origin,
                               run=run_dir is None or b.path is None or b.path.parent == run_dir)
                        for b in bindings]
    pose_layer = [_Layer(ssp.read_ssv(pose_file), (), pose_file, "pose", str(pose_file)) if pose_file else None]
    qualified = []
    for ps in parameter_sets:
        ps = Path(ps)
        if ps.is_dir():
            _read_folder(reader, ps, layers, pose_layer)
        elif ps.exists():
            qualified.append(ssp.read_ssv(ps))
        else:
            raise ParameterError(f"{ps}: no such parameter file or folder")
    rig_comps = reader.rig_components(layers)
    # 1-2: the bindings (as replaced by the folders), component by component
    for name in reader.comps:
        for i, lay in enumerate(layers[name]):
            reader.assign_layer(name, lay, i)
    # 3: system-level bindings, qualified files, overrides: later than any binding
    base = 1 + max((len(v) for v in layers.values()), default=0)
    for p in system.parameters:
        reader.assign_qualified(p, base, rig_comps)
    for k, params in enumerate(qualified):
        for p in params:
            reader.assign_qualified(p, base + 1 + k, rig_comps)
    last = base + 1 + len(qualified)
    for text in overrides:
        reader.assign_override(text, last, rig_comps)
    if pose_layer[0] is not None:
        for p in pose_layer[0].params:
            if p.name not in reader.pose:  # pose.* of qualified files and --set come later than the pose file
                reader.assign_pose(p)
    res = Resolution(variables=reader.variables, notes=reader.notes, rig_components=rig_comps)
    _jp_follows(reader, rig_comps)
    res.rig, res.rig_origin = _check_rig(reader, rig_comps)
    _apply_pose(reader, res)
    if strict_inputs is None:
        strict_inputs = pose_file is not None
    _check_inputs(reader, strict_inputs)
    res.values = {name: {k: v for k, (v, _) in reader.state[name].items()} for name in reader.comps}
    return res


def _jp_follows(reader, rig_comps):
    """Rule 4: Jp = mp/12 (3 + (dp1 + dp2)^2) where mp, dp1 or dp2 changed after Jp was given."""
    done = {}
    for c in rig_comps:
        vs = reader.variables[c]
        if not all(n in vs for n in JP_FOLLOWS + ("Jp",)):
            continue
        jp = reader.state[c].get("Jp")
        jp_index = jp[1] if jp is not None else -1
        if reader.changed[c] <= jp_index:
            continue
        mp, dp1, dp2 = (float(reader.effective(c, n)[0]) for n in JP_FOLLOWS)
        value = mp / 12.0 * (3.0 + (dp1 + dp2) ** 2)
        origin = f"Jp follows mp: mp/12 (3 + (dp1 + dp2)^2) of mp = {_fmt(mp)} kg ({reader.effective(c, 'mp')[1]})"
        reader.state[c]["Jp"] = (Value(value, "Real", vs["Jp"].unit, origin), reader.changed[c])
        done.setdefault(value, []).append(c)
    for value, comps in done.items():
        reader.notes.append(f"Jp follows mp: Jp = {_fmt(value)} kg.m2 (uniform bar, Eq. III.1) on "
                            f"{', '.join(comps)}; give Jp to keep another value")


def _check_rig(reader, rig_comps):
    """Rule 5: the rig is the same on every component that takes it.  Returns ({name: value},
    {name: origin})."""
    rig, origin = {}, {}
    for name in RIG:
        have = [c for c in rig_comps if name in reader.variables[c]]
        if not have:
            continue
        first = have[0]
        v0, o0 = reader.effective(first, name)
        for c in have[1:]:
            v, o = reader.effective(c, name)
            if v != v0:
                unit = reader.variables[c][name].unit or ""
                raise ParameterError(
                    f"{first}.{name} = {_fmt(v0)} {unit} ({o0}) but {c}.{name} = {_fmt(v)} {unit} ({o}); the rig must "
                    f"be the same on {', '.join(have)}: set rig.{name} to change the rig for every component")
        if v0 is not None:
            rig[name] = float(v0)
            origin[name] = o0
    return rig, origin


#: pose -> the variables it sets: (component, variable, configuration attribute)
POSE_TARGETS = (("luff1", "position0", "beta1"), ("luff2", "position0", "beta2"), ("hoist1", "position0", "Lh1"),
                ("hoist2", "position0", "Lh2"), ("plant", "payload_x0", "x8"), ("plant", "payload_z0", "z8"),
                ("plant", "payload_theta0", "theta_p"))


def _apply_pose(reader, res):
    """Rule 6: the actuators' and the payload's initial positions from the pose."""
    if not reader.pose:
        return
    origins = {k: o for k, (_, o) in reader.pose.items()}
    missing = [n for n, (_, required) in POSE.items() if required and n not in reader.pose]
    if missing:
        raise ParameterError(f"the pose ({'; '.join(sorted(set(origins.values())))}) has no "
                             f"{', '.join(missing)}: a pose needs height, theta_p and rho_I1 "
                             "(rho_I2 and x8 are optional)")
    from dualcrane.core.configurator import configure
    from dualcrane.core.errors import ConfigurationError
    from dualcrane.core.geometry import CraneGeometry
    pose = {k: v for k, (v, _) in reader.pose.items()}
    where = "; ".join(f"{k} = {_fmt(v)} ({origins[k]})" for k, v in pose.items())
    try:
        geom = CraneGeometry(**{k: v for k, v in res.rig.items() if k in RIG})
        conf = configure(geom, pose["height"], pose["theta_p"], pose["rho_I1"], pose.get("rho_I2"),
                         pose.get("x8", 0.0))
    except ConfigurationError as exc:
        raise ParameterError(f"the pose cannot be reached: {exc} (pose: {where})") from None
    except DualCraneError as exc:  # a rig value the geometry refuses (mp = 0, ...): name where it came from
        bad = [f"{k} = {_fmt(v)} ({res.rig_origin.get(k, '?')})" for k, v in res.rig.items()
               if not (math.isfinite(v) and v > 0)]
        raise ParameterError(f"the rig: {exc}" + (f" ({'; '.join(bad)})" if bad else "")
                             + f"; the pose ({where}) needs a valid rig") from None
    res.pose = {"height": pose["height"], "theta_p": pose["theta_p"], "rho_I1": pose["rho_I1"],
                "rho_I2": conf.rho_I2, "x8": pose.get("x8", 0.0)}
    res.pose_origin = origins
    res.configuration = conf
    if "rho_I2" not in pose and abs(conf.rho_I2 - pose["rho_I1"]) > 1e-12:  # an asymmetric rig or theta_p
        reader.notes.append(f"rho_I2 = {_fmt(conf.rho_I2)} rad ({math.degrees(conf.rho_I2):.6g} deg) from static "
                            "equilibrium (Eq. IV.1)")
    label = "pose (" + "; ".join(sorted(set(origins.values()))) + ")"
    for comp, var, attr in POSE_TARGETS:
        if comp not in reader.system.components or var not in reader.variables[comp]:
            continue
        value = float(getattr(conf, attr))
        got = reader.state[comp].get(var)
        if got is not None and abs(float(got[0].value) - value) > POSE_TOLERANCE:
            v = reader.variables[comp][var]
            raise ParameterError(f"{comp}.{var} = {_fmt(got[0].value)} {v.unit or ''} ({got[0].origin}) but the "
                                 f"pose gives {_fmt(value)} {v.unit or ''} ({attr} of Eq. III.2-III.5, {where}); "
                                 f"remove {comp}.{var} or change the pose")
        v = reader.variables[comp][var]
        reader.state[comp][var] = (Value(value, "Real", v.unit, f"{label}: {attr}"), 10 ** 9)


def _check_inputs(reader, strict):
    """A value for a connected input is refused (the connection overwrites it before the
    first step); with ``strict``, so is an input of dualcrane's own FMUs that nothing
    connects or sets."""
    connected = {}
    for c in reader.system.connections:
        connected[(c.end_element, c.end_connector)] = c.origin
        if getattr(c, "unordered", False):
            connected.setdefault((c.start_element, c.start_connector), c.origin)
    for name in reader.comps:
        for var, (value, _) in reader.state[name].items():
            v = reader.variables[name].get(var)
            if v is not None and v.causality == "input" and (name, var) in connected:
                raise ParameterError(f"{value.origin}: input {name}.{var} is connected ({connected[(name, var)]}), "
                                     "so a value for it would be overwritten by the connection; remove it")
    if not strict:
        return
    for name in reader.comps:
        if not reader.own(name):
            continue
        comp = reader.system.components[name]
        for v in reader.variables[name].values():
            if v.causality == "input" and (name, v.name) not in connected and v.name not in reader.state[name]:
                raise ParameterError(f"{comp.origin}: component {name!r}: input {v.name!r} is neither connected nor "
                                     f"given a value; connect it or give {name}.{v.name} in a parameter file (0 "
                                     "to hold it)")
