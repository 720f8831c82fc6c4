"""Co-simulation master: runs an SSP system of FMI 2.0 co-simulation FMUs (ours or anyone's)
with fmpy's FMU loading and raw FMI calls.

Initialization (the FMI 2.0 state machine, in the order libcosim uses)
----------------------------------------------------------------------
1. every FMU is checked (`dualcrane.cosim.fmi.read_fmu`), extracted and instantiated;
2. in the *Instantiated* state, every value the one parameter reader resolves
   (`dualcrane.cosim.parameters.resolve`: system .ssd/.ssv, parameter sets, ``--set``, the
   rig and the pose; the reference engine uses the same reader) whose variable FMI 2.0
   allows there is set: causality ``parameter`` with variability ``fixed`` or ``tunable``
   (many exported FMUs read their parameters only before initialization, so setting them
   later would be silently ignored);
3. ``fmi2SetupExperiment`` (start time, stop time) for all instances;
4. ``fmi2EnterInitializationMode`` for all instances;
5. the bindings of ``input`` variables (FMI 2.0 allows inputs in Initialization Mode);
6. the connections are propagated (every connected output read, then every input set)
   until the values read no longer change, at most ``INIT_ITERATIONS`` times; if they
   still change, the error names the variables and their last values;
7. ``fmi2ExitInitializationMode`` for all instances (those whose inputs are all finite
   first, so that an FMU that refuses its parameters is the one reported, not the FMU
   downstream that received its NaN outputs);
8. the outputs are propagated once more (the first propagation of the run, at t0): FMUs
   that compute their outputs only on leaving initialization hand them on now.

An error in these steps is an `InitializationError` (exit code 2) naming the instance, the
FMI function and what the FMU logged; when the FMU's message names a variable we set, the
binding it came from is added (``plant.mp = 0 (--set plant.mp=0)``).

Algorithms (``algorithm=``)
---------------------------
* ``"ordered"`` (default; ``"gauss-seidel"`` is its old name and still accepted): at every
  communication point t_k the inputs are set in the order of the variables' declared
  dependencies (ModelStructure/Outputs; an output without a declaration depends on every
  input, as FMI 2.0 says), so that a direct-feedthrough output (the IK controller's) is up
  to date with its inputs at t_k before anyone reads it; outputs are recorded at t_k; then
  every FMU steps from t_k to t_k + h.  Every input used over a step is the value at the
  step's start (no FMU sees another's t_k + h outputs: this is not sequential
  Gauss-Seidel).  A true algebraic loop -- a cycle of connections and direct dependencies,
  a connection from an output to an input of the same FMU that it depends on included --
  cannot be ordered and is refused before the run, naming the variables and the file and
  line of each connection.
* ``"jacobi"`` (what libcosim and Ecos do): outputs are read and recorded right after the
  steps, every input is set from them, then every FMU steps.  Any feedback loop runs; a
  direct-feedthrough output reaches its consumers one step late.

Variables of every FMI 2.0 type travel along connections, parameter bindings and
recordings: Real, Integer, Boolean, String, and Enumeration (as an Integer, which is what
FMI 2.0 uses to access it; an ssv:Enumeration value names an item of the FMU's type).  Unit
conversions and ssc:LinearTransformation apply to Real connections only.

Speed: per step, one batched ``fmi2GetReal`` per FMU (and per dependency level in the
ordered algorithm) for everything connected or recorded, one gather of every consumer's
inputs per level (``take`` into one preallocated buffer), one ``fmi2SetReal`` per
consumer, one ``fmi2DoStep`` per FMU, each FMI function called raw (`_raw`: no argtypes
conversion, the arguments made once as ctypes objects); a recorded row is one ``take``.
With zero-cost FMUs a step of Run37's seven costs 12-14 us, against 28-30 us in libcosim
(benchmarks/README.md): the FMI calls themselves, about 0.7 us each through ctypes.

Time grid, recording, stopping
------------------------------
Communication points are t_k = t0 + k h, k counted in integers.  ``end="refuse"`` refuses
a stop time that is not a multiple of h after t0, ``"floor"`` (the API's default, as
before) ends at the last full step, ``"partial"`` (what ``dualcrane run`` and ``sweep``
use) takes a last, shorter step to the stop time; both say so in ``result.info["note"]``.  A stop time before the
start time, NaN or infinite is refused, and ``max_steps`` bounds the number of steps.

Rows go to a preallocated block; with ``output=`` (a CSV path, opened and checked before
the first step) a block is written and flushed when it is full or a second has passed, so
memory does not grow with the run's length, and ``keep`` names the columns also kept in
memory for the caller (default: all).  Between two steps the master looks at the stop
flag of `dualcrane.cosim.interrupt` (SIGINT/SIGTERM inside ``stop_on_signals``) and stops
with an `Interrupted` error; on an FMU error the run stops too.  Either way every row
computed is kept and ``result.error`` says what happened (``exit_code`` 1 for an FMU error
while stepping, 130/143 for a signal).  An FMU whose ``fmi2DoStep`` returns fmi2Discard
with ``fmi2Terminated`` true ends the run normally (FMI 2.0: the slave asks to end the
simulation), which ``result.info["note"]`` says: when its fmi2LastSuccessfulTime is the
step's end t + h, the other FMUs take their step too and the row at t + h is the last (as
fmpy records it), else the last row is the step's start t (a row in the middle of a step
would mix times; fmpy, with one FMU, records it at the FMU's last successful time).

Parameter changes during a run (issue 15)
-----------------------------------------
A schedule (`dualcrane.cosim.schedule`: the dualcrane.schedule annotation of a parameter
file the run uses, and ``schedule=`` / ``dualcrane run --at``) sets tunable Real parameters
between steps, as FMI 2.0 allows: at the first communication point at or after each
change's time, before the propagation there; no restart, no re-initialization.  A change of
an unknown component or variable, of a parameter that is not tunable, or due at or before
the start is refused by name and time before the run.  ``result.info["schedule"]`` lists
what was set, when.

What the master does not support in a system file it rejects with the element's name
(see `dualcrane.cosim.ssp`); sources that are not files (``proxyfmu://`` ...) are refused
by name; a missing FMU is an error naming the component and every place looked at.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import signal
import time as _time
from pathlib import Path

import numpy as np

from dualcrane.cosim import interrupt, parameters, ssp, tempfiles
from dualcrane.cosim import schedule as _schedule
from dualcrane.cosim.fmi import InitializationError, Instance, MasterError, read_fmu, wire_type
from dualcrane.cosim.interrupt import Interrupted
from dualcrane.cosim.output import CsvSink, OutputError
from dualcrane.core.results import Result

__all__ = ["ALGORITHMS", "Result", "InitializationError", "Interrupted", "Master", "MasterError",
           "check_time_grid", "default_fmu_dir", "find_fmu", "locate_fmus", "parse_override", "simulate_system"]

ALGORITHMS = ("ordered", "jacobi")
#: old names still accepted
ALIASES = {"gauss-seidel": "ordered"}
#: bound of the initialization's fixed-point propagation
INIT_ITERATIONS = 100
#: the FMUs `dualcrane build-fmus` makes: only these are built when missing
OWN_FMUS = parameters.OWN_FMUS
#: rows per block written to a CSV (and at most a second between two writes)
BLOCK_ROWS = 1024
FLUSH_SECONDS = 1.0
END_MODES = ("refuse", "floor", "partial")


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------
def check_time_grid(start, stop, step, *, max_steps=None, end: str = "floor"):
    """(number of full steps n, last partial step or 0.0, note) for a run from ``start`` to
    ``stop`` with step ``step``; an `ssp.SystemFileError` (bad input) if they cannot make one."""
    for what, v in (("start time", start), ("stop time", stop), ("step", step)):
        try:
            ok = v is not None and math.isfinite(float(v))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ssp.SystemFileError(f"{what} {v!r} is not a finite number of seconds")
    start, stop, step = float(start), float(stop), float(step)
    if step <= 0:
        raise ssp.SystemFileError(f"step {step!r} s must be > 0")
    if stop < start:
        raise ssp.SystemFileError(f"stop time {stop:g} s is before the start time {start:g} s")
    if end not in END_MODES:
        raise ssp.SystemFileError(f"end={end!r} is not one of {END_MODES}")
    x = (stop - start) / step
    n = int(round(x))
    partial, note = 0.0, ""
    if abs(x - n) > 1e-6:
        n = int(math.floor(x))
        below, above = start + n * step, start + (n + 1) * step
        if end == "refuse":
            raise ssp.SystemFileError(f"stop time {stop!r} s is not a multiple of the step {step!r} s after the start "
                                      f"time {start:g} s ({x:.6g} steps): give {below:.12g} or {above:.12g}")
        if end == "partial":
            partial = stop - below
            note = f"the last step is {partial:.6g} s (a partial step to the stop time {stop:g} s)"
        else:
            note = f"stop time {stop:g} s is not a multiple of the step {step:g} s: the run ends at t = {below:.9g} s"
    if max_steps is not None and n > max_steps:
        raise ssp.SystemFileError(f"{n} steps ({stop - start:g} s at {step:g} s) are more than {max_steps:.3g}: "
                                  "give --force to run them")
    return n, partial, note


def find_fmu(component: ssp.Component, fmu_dirs) -> Path | None:
    """The FMU file of a component: its source (next to the system file), else a file of
    the same name in one of ``fmu_dirs``."""
    for p in _candidates(component, fmu_dirs):
        if p.is_file():
            return p
    return None


def _candidates(component, fmu_dirs) -> list[Path]:
    out = []
    if component.path is not None:
        out.append(Path(component.path))
    name = Path(component.source or "").name
    if name:
        out += [Path(d) / name for d in fmu_dirs]
    seen, uniq = set(), []
    for p in out:
        if str(p) not in seen:
            seen.add(str(p))
            uniq.append(p)
    return uniq


def default_fmu_dir() -> Path:
    """$DUALCRANE_FMU_DIR, else build/fmus of the source checkout this package runs from,
    else of the working directory."""
    if os.environ.get("DUALCRANE_FMU_DIR"):
        return Path(os.environ["DUALCRANE_FMU_DIR"])
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").exists() and (parent / "fmus").is_dir():
            return parent / "build" / "fmus"
    return Path.cwd() / "build" / "fmus"


def locate_fmus(system: ssp.System, fmu_dirs=None, build_missing=None, log=None) -> dict:
    """{component: FMU path} as the master finds them: the component's source (beside the
    system file), else a file of that name in one of ``fmu_dirs`` (default
    `default_fmu_dir`); when one of dualcrane's own FMUs is found nowhere, ``build_missing``
    (if given) builds them into ``fmu_dirs[0]`` once.  A source that is not a file, or an
    FMU found nowhere, is an `ssp.SystemFileError` naming the component and every place
    looked at."""
    fmu_dirs = list(fmu_dirs or [default_fmu_dir()])
    log = log or (lambda msg: None)
    ours = set(OWN_FMUS) | set(getattr(build_missing, "fmu_names", ()) or ())
    paths, missing = {}, []
    for name, comp in system.components.items():
        scheme = ssp.source_scheme(comp.source)
        if not comp.source:
            raise ssp.SystemFileError(f"{comp.origin}: component {name!r} has no source")
        if scheme not in (None, "file"):
            raise ssp.SystemFileError(
                f"{comp.origin}: component {name!r}: source {comp.source!r} is a {scheme}: URI; this master runs "
                "FMU files only (give the .fmu's path relative to the system file, or a file: URI)")
        p = find_fmu(comp, fmu_dirs)
        if p is None:
            missing.append(name)
        else:
            paths[name] = p
    built = False
    for name in missing:
        comp = system.components[name]
        own = Path(comp.source).name in ours
        if own and build_missing is not None and not built:
            log(f"building dualcrane's FMUs into {fmu_dirs[0]} (missing {comp.source} for {name!r})")
            build_missing(Path(fmu_dirs[0]))
            built = True
        p = find_fmu(comp, fmu_dirs) if built else None
        if p is None:
            looked = ", ".join(str(c) for c in _candidates(comp, fmu_dirs))
            hint = " (one of dualcrane's FMUs: `dualcrane build-fmus --out DIR`)" if own else ""
            raise ssp.SystemFileError(f"{comp.origin}: component {name!r}: FMU {comp.source!r} not found; looked "
                                      f"at {looked}{hint}")
        paths[name] = p
    return {name: paths[name] for name in system.components}


#: 'instance.variable=value' -> (instance, variable, value string): the reader's
parse_override = parameters.parse_override


def _declared_unit(var):
    return getattr(var, "unit", None) or (var.declaredType.unit if getattr(var, "declaredType", None) else None)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.17g}"
    return repr(v)


class _Conn:
    """A resolved connection: source (instance, variable) -> consumer (instance, variable),
    with the Real unit conversion/linear transformation as factor and offset."""

    __slots__ = ("ssp", "src", "sv", "dst", "dv", "factor", "offset", "type")

    def __init__(self, c, src, sv, dst, dv, factor, offset):
        self.ssp, self.src, self.sv, self.dst, self.dv = c, src, sv, dst, dv
        self.factor, self.offset = factor, offset
        self.type = wire_type(sv.type)

    @property
    def origin(self):
        return self.ssp.origin


# --------------------------------------------------------------------------------------
# the per-step plan: preallocated buffers and raw calls
# --------------------------------------------------------------------------------------
_CT = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
_GET = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Boolean": "fmi2GetBoolean", "String": "fmi2GetString"}
_SET = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger", "Boolean": "fmi2SetBoolean", "String": "fmi2SetString"}


class _Plan:
    """Slots for every value read per step (Real in ``R``, Integer/Boolean in ``I``, String
    in ``S``) and the batched get/set calls, by level (one level for Jacobi)."""

    def __init__(self):
        self.slots = {}  # (instance name, variable name) -> (type, index)
        self.counts = {"R": 0, "I": 0, "S": 0}
        self.levels = []  # [(reads, sets, other_sets)]
        self.R = self.I = None
        self.S = []

    def slot(self, inst, var):
        key = (inst.name, var.name)
        if key not in self.slots:
            t = wire_type(var.type)
            arr = {"Real": "R", "Integer": "I", "Boolean": "I", "String": "S"}[t]
            self.slots[key] = (arr, self.counts[arr])
            self.counts[arr] += 1
        return self.slots[key]


def _ptr(arr: np.ndarray, offset: int, ctype):
    return ctypes.cast(arr.ctypes.data + offset * arr.itemsize, ctypes.POINTER(ctype))


#: an FMI function called with ready-made ctypes arguments (c_void_p, arrays, c_size_t,
#: pointers, c_double): no argtypes, so no conversion or checking per call -- half the
#: cost of fmpy's prototyped function in the per-step loop
_RAW = ctypes.CFUNCTYPE(ctypes.c_int)


def _raw(fn):
    """(function, convert): the raw form of an FMI function of an instance (`_RAW`) and
    the conversion its arguments need; a Python callable in its place (a test's wrapper)
    is called as it is, with the same ctypes arguments."""
    if isinstance(fn, ctypes._CFuncPtr):
        return _RAW(ctypes.cast(fn, ctypes.c_void_p).value)
    return fn


class _Fast:
    """The per-step plan of a system without String connections or recordings, for
    `Master._propagate`: per level the batched reads, one gather of every consumer's
    values (``R.take``: one per level and array instead of one per consumer) and the
    batched sets, as raw calls (`_raw`) on ctypes arguments made once."""

    def __init__(self, plan: "_Plan"):
        self.levels = []
        for reads, sets in plan.levels:
            fr = [(_raw(fn), ctypes.c_void_p(c), vr, ctypes.c_size_t(n), ptr, inst, name)
                  for fn, c, vr, n, ptr, inst, name in reads]
            gathers, fs = [], []
            for kind, src in (("R", plan.R), ("I", plan.I)):
                mine = [s for s in sets if s[11] == kind]
                if not mine:
                    continue
                idx = np.concatenate([s[7] for s in mine]).astype(np.intp)
                buf = np.zeros(idx.size, dtype=src.dtype)
                ctype = ctypes.c_double if kind == "R" else ctypes.c_int
                scale, at = [], 0
                for fn, c, vr, n, _ptr_, inst, name, _idx, _buf, f, o, _k in mine:
                    view = buf[at:at + n]
                    if f is not None or o is not None:
                        scale.append((view, f, o))  # per consumer, as before (a sign of zero kept)
                    fs.append((_raw(fn), ctypes.c_void_p(c), vr, ctypes.c_size_t(n), _ptr(buf, at, ctype), inst, name))
                    at += n
                gathers.append((src.take, idx, buf, scale))
            self.levels.append((fr, gathers, fs))


class Master:
    """Instantiate a system's FMUs, apply parameters and connections, and step them."""

    def __init__(self, system: ssp.System, *, parameter_sets=(), overrides=(), fmu_dirs=None,
                 build_missing=None, algorithm: str = "ordered", log=None,
                 skip_unknown_components: bool = False, strict_inputs: bool | None = None, schedule=()):
        """parameter_sets: folders (a run's parameter set: each X.ssv replaces the bindings of
        file stem X, a component-named one that replaces none goes on top of that component's
        bindings, pose.ssv replaces the pose) or .ssv files with 'component.variable' (and
        rig.NAME, pose.NAME) names, applied in order on top of the system's bindings
        (RIG_SPEC rules 1-3, `dualcrane.cosim.parameters`).
        skip_unknown_components: ignore files of such a folder for components the system does
        not have (a closed-loop run's folder applied to the open-loop system); otherwise they
        are an error.  Parameter values are resolved by `dualcrane.cosim.parameters.resolve`
        (the reader the reference engine uses too; ``strict_inputs`` goes to it) and kept in
        ``self.resolution``.
        build_missing: ``f(fmu_dir)`` called once when one of dualcrane's own FMUs
        (`OWN_FMUS`, or the names in ``f.fmu_names``) is found nowhere, to build them into
        ``fmu_dir``; another tool's missing FMU is an error (the master itself never builds).
        schedule: `dualcrane.cosim.schedule.Change`s (``--at``) on top of those the parameter
        files' dualcrane.schedule annotations give; the master sets them between steps (a
        tunable Real parameter only: anything else is refused by name and time)."""
        self._skip_unknown = skip_unknown_components
        self._strict_inputs = strict_inputs
        self.resolution = None
        algorithm = ALIASES.get(algorithm, algorithm)
        if algorithm not in ALGORITHMS:
            raise ssp.SystemFileError(f"algorithm {algorithm!r} is not one of {ALGORITHMS} "
                                      f"(or the old name{'s' if len(ALIASES) > 1 else ''} {', '.join(ALIASES)})")
        self.system = system
        self.algorithm = algorithm
        self.log = log or (lambda msg: None)
        self.instances: dict[str, Instance] = {}
        self._tmp = None
        self.initialized = False
        self._run_plan = None
        self._rec_key = None
        try:
            paths = self._locate_all(list(fmu_dirs or [default_fmu_dir()]), build_missing)
            self._check_versions(set(paths.values()))
            self._paths = paths
            self._tmp = tempfiles.make("dualcrane-fmus-")
            unzipped, models = {}, {}
            for name, p in paths.items():
                comp = system.components[name]
                what = f"{comp.origin}: component {name!r}"
                if p not in models:
                    models[p] = read_fmu(p, what)
                    try:
                        unzipped[p] = str(tempfiles.extract(p, self._tmp / f"{len(unzipped)}_{p.stem}", what="FMU"))
                    except tempfiles.ArchiveError as exc:
                        raise ssp.SystemFileError(f"{what}: {exc}") from None
                self.instances[name] = Instance(name, p, unzipped[p], models[p], comp.origin)
            self.order = list(self.instances)
            self._check_connectors()
            self._connections = self._resolve_connections()
            self._parameters = self._collect_parameters(parameter_sets, overrides)
            self._steps = self._schedule_steps(schedule)
            self._deps = {name: self._dependencies(inst) for name, inst in self.instances.items()}
            if self.algorithm == "ordered":
                self._levels()  # refuses an algebraic loop now, before anything runs
        except BaseException:
            self.close()
            raise

    # --- set-up ------------------------------------------------------------------------
    def _locate_all(self, fmu_dirs, build_missing):
        return locate_fmus(self.system, fmu_dirs, build_missing, self.log)

    def _check_versions(self, paths):
        """Refuse dualcrane FMUs that run different cores (the sha256 of their vendored
        trees, `dualcrane.fmu.stamp.check_versions`); FMUs without a stamp (anyone else's)
        are not checked."""
        from dualcrane.fmu import stamp
        stamped = []
        for p in sorted(paths):
            try:
                stamp.read_fmu_stamp(p)
            except Exception:  # noqa: BLE001 - no stamp (or not even a zip: read_fmu names that)
                continue
            stamped.append(p)
        try:
            stamp.check_versions(stamped)
        except ValueError as exc:
            raise ssp.SystemFileError(str(exc)) from None

    def _check_connectors(self):
        for name, comp in self.system.components.items():
            inst = self.instances[name]
            for c in comp.connectors.values():
                v = inst.vars.get(c.name)
                if v is None:
                    raise ssp.SystemFileError(f"{comp.origin}: connector {name}.{c.name}: the FMU "
                                              f"{inst.fmu_path.name} has no variable {c.name!r}")
                if v.causality != c.kind:
                    raise ssp.SystemFileError(f"{comp.origin}: connector {name}.{c.name} is declared {c.kind} but the "
                                              f"FMU variable is {v.causality}")
                if c.type is not None and wire_type(c.type) != wire_type(v.type):
                    raise ssp.SystemFileError(f"{comp.origin}: connector {name}.{c.name} is declared {c.type} but the "
                                              f"FMU variable is {v.type}")

    def _resolve_connections(self):
        out = []
        seen = {}
        units = self.system.units
        for c in self.system.connections:
            src, dst = self.instances[c.start_element], self.instances[c.end_element]
            sv, dv = src.vars.get(c.start_connector), dst.vars.get(c.end_connector)
            for inst, v, cn in ((src, sv, c.start_connector), (dst, dv, c.end_connector)):
                if v is None:
                    raise ssp.SystemFileError(f"{c.origin}: {inst.name}.{cn}: the FMU {inst.fmu_path.name} has no "
                                              f"variable {cn!r}")
            if c.unordered and sv.causality == "input" and dv.causality == "output":
                src, dst, sv, dv = dst, src, dv, sv
            if sv.causality != "output":
                raise ssp.SystemFileError(f"{c.origin}: connection start {src.name}.{sv.name} is not an output "
                                          f"({sv.causality})")
            if dv.causality != "input":
                raise ssp.SystemFileError(f"{c.origin}: connection end {dst.name}.{dv.name} is not an input "
                                          f"({dv.causality})")
            if wire_type(sv.type) != wire_type(dv.type):
                raise ssp.SystemFileError(f"{c.origin}: connection {src.name}.{sv.name} ({sv.type}) -> "
                                          f"{dst.name}.{dv.name} ({dv.type}): types differ")
            key = (dst.name, dv.name)
            if key in seen:
                raise ssp.SystemFileError(f"{c.origin}: input {dst.name}.{dv.name} is already connected ({seen[key]})")
            seen[key] = c.origin
            f = o = None
            if sv.type == "Real":
                # FMU variable -> start connector -> (LinearTransformation, or unit conversion
                # between the connectors) -> end connector -> FMU variable
                vs_u, ve_u = _declared_unit(sv), _declared_unit(dv)
                sc = self.system.components[src.name].connectors.get(sv.name)
                ec = self.system.components[dst.name].connectors.get(dv.name)
                cs_u = (sc.unit if sc is not None else None) or vs_u
                ce_u = (ec.unit if ec is not None else None) or ve_u
                f1, o1 = ssp.unit_conversion(units, vs_u, cs_u, f"{c.origin}: {src.name}.{sv.name}")
                if c.transformed:
                    f2, o2 = c.factor, c.offset
                else:
                    f2, o2 = ssp.unit_conversion(units, cs_u, ce_u, c.origin)
                f3, o3 = ssp.unit_conversion(units, ce_u, ve_u, f"{c.origin}: {dst.name}.{dv.name}")
                f = f3 * f2 * f1
                o = f3 * (f2 * o1 + o2) + o3
            elif c.transformed:
                raise ssp.SystemFileError(f"{c.origin}: ssc:LinearTransformation on a {sv.type} connection "
                                          f"({src.name}.{sv.name} -> {dst.name}.{dv.name}): only Real connections "
                                          "can be transformed")
            out.append(_Conn(c, src, sv, dst, dv, f, o))
        return out

    def _collect_parameters(self, parameter_sets, overrides):
        """[(instance, variable, value, origin)] of every value the reader resolves
        (`dualcrane.cosim.parameters.resolve`: the system's bindings, parameter sets,
        qualified files, --set overrides, the rig and the pose), one per variable."""
        variables = {name: parameters.variables_of(self._paths[name]) for name in self.instances}
        res = parameters.resolve(self.system, variables, parameter_sets, overrides, self._skip_unknown,
                                 strict_inputs=self._strict_inputs)
        self.resolution = res  # its notes go to every result's info["parameter_notes"]
        out = []
        for inst_name, values in res.values.items():
            inst = self.instances[inst_name]
            for name, v in values.items():
                out.append((inst_name, inst.vars[name], v.value, v.origin))
        return out

    def _schedule_steps(self, extra) -> list:
        """The `schedule.Step`s of the run (issue 15): the parameter files' annotations, then
        ``extra``; each names a tunable Real parameter of an instance."""
        changes = _schedule.from_files(self.resolution) + list(extra)
        _schedule.check_variables(changes, {n: i.vars for n, i in self.instances.items()},
                                  {n: i.fmu_path.name for n, i in self.instances.items()})
        steps = _schedule.staircase(changes, lambda i, n: self.resolution.value(i, n))
        self._step_vars = {(s.instance, s.variable): self.instances[s.instance].vars[s.variable] for s in steps}
        self._steps_done = 0
        return steps

    def _apply_schedule(self, t):
        """Set every scheduled value due at communication point t (before the propagation
        there: the outputs at t follow the new value); returns the next due time."""
        steps, i = self._steps, self._steps_done
        while i < len(steps) and steps[i].time <= t + _schedule.TIME_TOL:
            s = steps[i]
            self.instances[s.instance].set_values([self._step_vars[(s.instance, s.variable)]], [s.value], t)
            self.applied_schedule.append((t, f"{s.instance}.{s.variable}", s.value, s.origin))
            i += 1
        self._steps_done = i
        return steps[i].time if i < len(steps) else math.inf

    def _dependencies(self, inst: Instance) -> dict:
        """{output name: names of the inputs it depends on directly} from ModelStructure;
        an output without a declaration depends on every input (FMI 2.0)."""
        inputs = {v.name for v in inst.inputs}
        declared = {u.variable.name: u for u in inst.md.outputs}
        out = {}
        for v in inst.outputs:
            u = declared.get(v.name)
            if u is None or u.dependencies is None:
                out[v.name] = set(inputs)
            else:
                out[v.name] = {d.name for d in u.dependencies if d.name in inputs}
        return out

    # --- dependency levels (ordered algorithm) -----------------------------------------
    def _levels(self) -> dict:
        """{(instance, output): level}: 0 for an output that depends on no connected input,
        else 1 + the highest level among the outputs feeding the inputs it depends on.  A
        cycle is an algebraic loop and is refused with its variables and connections."""
        feeding = {(c.dst.name, c.dv.name): c for c in self._connections}
        level, state = {}, {}

        def deps_of(inst_name, var_name):
            d = self._deps[inst_name].get(var_name)
            if d is None:  # not an output: a recorded input/local/parameter, read last
                d = {v.name for v in self.instances[inst_name].inputs}
            return [feeding[(inst_name, u)] for u in sorted(d) if (inst_name, u) in feeding]

        def visit(node, path):
            if state.get(node) == 2:
                return level[node]
            if state.get(node) == 1:
                raise self._loop_error(node, path)
            state[node] = 1
            lv = 0
            for c in deps_of(*node):
                lv = max(lv, 1 + visit((c.src.name, c.sv.name), path + [(node, c)]))
            state[node] = 2
            level[node] = lv
            return lv

        for c in self._connections:
            visit((c.src.name, c.sv.name), [])
        self._level_of = level
        self._visit_level = visit
        return level

    def _loop_error(self, node, path):
        i = next(k for k, (n, _) in enumerate(path) if n == node)
        cycle = path[i:]
        parts = []
        for (inst, out), c in cycle:
            parts.append(f"{inst}.{out} depends on {c.dst.name}.{c.dv.name}, which {c.src.name}.{c.sv.name} feeds "
                         f"({c.origin})")
        kind = "a self-loop" if len({c.src.name for _, c in cycle} | {c.dst.name for _, c in cycle}) == 1 else \
            "an algebraic loop"
        return ssp.SystemFileError(
            f"{kind} through direct-feedthrough outputs, which the ordered algorithm cannot resolve: "
            + "; ".join(parts) + ". Declared dependencies come from each FMU's ModelStructure (an output without "
            "a declaration depends on every input); --algorithm jacobi runs such loops with a one-step delay")

    def _level(self, inst: Instance, var) -> int:
        if self.algorithm != "ordered":
            return 0
        node = (inst.name, var.name)
        if node not in self._level_of:
            self._visit_level(node, [])
        return self._level_of[node]

    # --- plans ---------------------------------------------------------------------------
    def _build_plan(self, record) -> _Plan:
        """Batched reads and writes for the connections and the recorded variables."""
        plan = _Plan()
        jacobi = self.algorithm == "jacobi"
        # reads: (level, instance, type) -> [variables]
        reads = {}
        for c in self._connections:
            lv = self._level(c.src, c.sv)
            reads.setdefault((lv, c.src.name, c.type), [])
            if c.sv not in reads[(lv, c.src.name, c.type)]:
                reads[(lv, c.src.name, c.type)].append(c.sv)
        nlev = 1 + max((k[0] for k in reads), default=0)
        read_at = {(c.src.name, c.sv.name): self._level(c.src, c.sv) for c in self._connections}
        for inst, var in record:
            key = (inst.name, var.name)
            if key in read_at:
                continue
            lv = self._level(inst, var)
            if not jacobi:
                # the first level >= lv at which this instance is read anyway, else a last level
                have = sorted(k[0] for k in reads if k[1] == inst.name and k[0] >= lv)
                lv = have[0] if have else nlev
            typ = wire_type(var.type)
            reads.setdefault((lv, inst.name, typ), [])
            if var not in reads[(lv, inst.name, typ)]:
                reads[(lv, inst.name, typ)].append(var)
            read_at[key] = lv
        nlev = 1 + max((k[0] for k in reads), default=0)
        # assign slots group by group so that each batched read fills a contiguous range
        groups = []
        for key in sorted(reads, key=lambda k: (k[0], self.order.index(k[1]), k[2])):
            lv, name, typ = key
            inst = self.instances[name]
            first = None
            for v in reads[key]:
                arr, idx = plan.slot(inst, v)
                first = idx if first is None else first
            groups.append((lv, inst, typ, reads[key], first))
        # one more Real slot after the read ones: the time, so that a recorded row is one take
        plan.t_slot = plan.counts["R"]
        plan.R = np.zeros(plan.counts["R"] + 1)
        plan.I = np.zeros(max(plan.counts["I"], 1), dtype=np.int32)
        plan.S = [b""] * plan.counts["S"]
        level_reads = [[] for _ in range(nlev)]
        for lv, inst, typ, vs, first in groups:
            n = len(vs)
            vr = (ctypes.c_uint * n)(*[v.valueReference for v in vs])
            fn = inst.f[_GET[typ]]
            if typ == "Real":
                level_reads[lv].append((fn, inst.c, vr, n, _ptr(plan.R, first, ctypes.c_double), inst, _GET[typ]))
            elif typ in ("Integer", "Boolean"):
                level_reads[lv].append((fn, inst.c, vr, n, _ptr(plan.I, first, ctypes.c_int), inst, _GET[typ]))
            else:
                level_reads[lv].append((fn, inst.c, vr, n, ("S", first, (ctypes.c_char_p * n)()), inst, _GET[typ]))
        # writes: (level of the source, consumer, type) -> connections
        sets = {}
        for c in self._connections:
            sets.setdefault((read_at[(c.src.name, c.sv.name)], c.dst.name, c.type), []).append(c)
        level_sets = [[] for _ in range(nlev)]
        for (lv, name, typ), conns in sorted(sets.items(), key=lambda kv: (kv[0][0], self.order.index(kv[0][1]),
                                                                          kv[0][2])):
            inst = self.instances[name]
            n = len(conns)
            vr = (ctypes.c_uint * n)(*[c.dv.valueReference for c in conns])
            idx = np.array([plan.slots[(c.src.name, c.sv.name)][1] for c in conns], dtype=np.intp)
            fn = inst.f[_SET[typ]]
            if typ == "Real":
                buf = np.zeros(n)
                f = np.array([c.factor for c in conns])
                o = np.array([c.offset for c in conns])
                level_sets[lv].append((fn, inst.c, vr, n, _ptr(buf, 0, ctypes.c_double), inst, _SET[typ], idx, buf,
                                       None if np.all(f == 1.0) else f, None if np.all(o == 0.0) else o, "R"))
            elif typ in ("Integer", "Boolean"):
                buf = np.zeros(n, dtype=np.int32)
                level_sets[lv].append((fn, inst.c, vr, n, _ptr(buf, 0, ctypes.c_int), inst, _SET[typ], idx, buf,
                                       None, None, "I"))
            else:
                level_sets[lv].append((fn, inst.c, vr, n, None, inst, _SET[typ], idx, None, None, None, "S"))
        plan.levels = list(zip(level_reads, level_sets))
        plan.read_at = read_at
        plan.fast = None if plan.counts["S"] else _Fast(plan)
        return plan

    # --- executing plans -------------------------------------------------------------------
    @staticmethod
    def _do_reads(reads, plan, t):
        for fn, c, vr, n, ptr, inst, name in reads:
            if type(ptr) is tuple:  # strings: copied out of the FMU's buffer at once
                st = fn(c, vr, n, ptr[2])
                if st > 1:
                    inst.fail(name, st, t)
                first, buf = ptr[1], ptr[2]
                for j in range(n):
                    v = buf[j]
                    plan.S[first + j] = v if v is not None else b""
                continue
            st = fn(c, vr, n, ptr)
            if st > 1:
                inst.fail(name, st, t)

    @staticmethod
    def _do_sets(sets, plan, t):
        R, I = plan.R, plan.I
        for fn, c, vr, n, ptr, inst, name, idx, buf, f, o, kind in sets:
            if kind == "R":
                np.take(R, idx, out=buf)
                if f is not None:
                    buf *= f
                if o is not None:
                    buf += o
                st = fn(c, vr, n, ptr)
            elif kind == "I":
                np.take(I, idx, out=buf)
                st = fn(c, vr, n, ptr)
            else:
                arr = (ctypes.c_char_p * n)(*[plan.S[i] for i in idx])
                st = fn(c, vr, n, arr)
            if st > 1:
                inst.fail(name, st, t)

    def _propagate(self, t, plan, snapshot=False):  # noqa: ARG002 - snapshot: the plan knows its algorithm
        """Set every input from its producer at t (the algorithm's way) and read every
        recorded variable into the plan's buffers."""
        fast = plan.fast
        if fast is None:
            for reads, sets in plan.levels:
                self._do_reads(reads, plan, t)
                self._do_sets(sets, plan, t)
            return
        for reads, gathers, sets in fast.levels:
            for fn, c, vr, n, ptr, inst, name in reads:
                st = fn(c, vr, n, ptr)
                if st > 1:
                    inst.fail(name, st, t)
            for take, idx, buf, scale in gathers:
                take(idx, out=buf)
                for view, f, o in scale:
                    if f is not None:
                        view *= f
                    if o is not None:
                        view += o
            for fn, c, vr, n, ptr, inst, name in sets:
                st = fn(c, vr, n, ptr)
                if st > 1:
                    inst.fail(name, st, t)

    # --- initialization --------------------------------------------------------------------
    def _record_spec(self, record):
        """[(instance, variable)] to record: default every output of every instance."""
        if record is None:
            return [(inst, v) for inst in self.instances.values() for v in inst.outputs]
        out = []
        for spec in record:
            inst_name, dot, var = str(spec).partition(".")
            inst = self.instances.get(inst_name)
            if not dot or inst is None or var not in inst.vars:
                if len(self.instances) == 1 and str(spec) in next(iter(self.instances.values())).vars:
                    inst = next(iter(self.instances.values()))
                    out.append((inst, inst.vars[str(spec)]))
                    continue
                known = ", ".join(self.instances)
                raise ssp.SystemFileError(f"cannot record {spec!r}: no such instance.variable (instances: {known})")
            out.append((inst, inst.vars[var]))
        return out

    def _init_values_split(self):
        """Bindings by when FMI 2.0 lets them be set: (before initialization, in it)."""
        before, during = [], []
        for item in self._parameters:
            (during if item[1].causality == "input" else before).append(item)
        return before, during

    def _apply(self, items, t):
        for inst_name, var, value, origin in items:
            try:
                self.instances[inst_name].set_values([var], [value], t)
            except MasterError as exc:
                raise InitializationError(f"{origin}: setting {inst_name}.{var.name} = {value!r}: {exc}", inst_name,
                                          t) from None

    def _explain(self, exc: MasterError, t) -> InitializationError:
        """The error with the bindings its FMU names (and a note on non-finite inputs)."""
        text = str(exc)
        name = exc.instance
        notes = {}
        if name is not None:
            for inst_name, var, value, origin in self._parameters:  # the last binding of a variable is its value
                if inst_name == name and re.search(rf"(?<![\w.]){re.escape(var.name)}(?!\w)", text.split(":", 1)[-1]):
                    notes[var.name] = f"{name}.{var.name} = {_fmt(value)} ({origin})"
        notes = list(notes.values())
        msg = text + (f" [set by: {'; '.join(notes)}]" if notes else "")
        return InitializationError(msg, name, t)

    def _init_reads(self, t):
        """{(instance, output): value} of every connected output."""
        by_inst = {}
        for c in self._connections:
            by_inst.setdefault(c.src.name, [])
            if c.sv not in by_inst[c.src.name]:
                by_inst[c.src.name].append(c.sv)
        values = {}
        for name, vs in by_inst.items():
            for v, x in zip(vs, self.instances[name].get_values(vs, t)):
                values[(name, v.name)] = x
        return values

    def _mark_nonfinite(self, values, k, involved):
        for c in self._connections:
            x = values[(c.src.name, c.sv.name)]
            if c.type == "Real" and not math.isfinite(x):
                involved.setdefault(c.src.name, float(k))
                involved.setdefault(c.dst.name, k + 0.5)

    def _init_sets(self, values, t):
        by_dst = {}
        for c in self._connections:
            x = values[(c.src.name, c.sv.name)]
            if c.type == "Real":
                x = c.factor * x + c.offset
            by_dst.setdefault(c.dst.name, ([], []))
            by_dst[c.dst.name][0].append(c.dv)
            by_dst[c.dst.name][1].append(x)
        for name, (vs, xs) in by_dst.items():
            self.instances[name].set_values(vs, xs, t)
        return by_dst

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None, record=None):
        """Steps 1-8 of the module docstring; ``record``: the 'instance.variable' names the
        run will record (default every output; their first values are read in step 8)."""
        self._initialize(float(start_time), stop_time, self._record_spec(record))

    def _initialize(self, t, stop_time, rec):
        try:
            before, during = self._init_values_split()
            self._apply(before, t)
            for inst in self.instances.values():
                inst.setup_experiment(t, stop_time)
            for inst in self.instances.values():
                inst.enter_initialization(t)
            self._apply(during, t)
            values = self._init_reads(t)
            involved = {}  # instance -> when NaN/inf first reached it (its outputs: k, its inputs: k + 0.5)
            self._mark_nonfinite(values, 0, involved)
            for it in range(INIT_ITERATIONS):
                self._init_sets(values, t)
                new = self._init_reads(t)
                self._mark_nonfinite(new, it + 1, involved)
                changed = [k for k in values if not (new[k] == values[k] or (new[k] != new[k] and values[k] != values[k]))]
                values_old, values = values, new
                if not changed:
                    break
            else:
                listing = ", ".join(f"{a}.{b} ({_fmt(values_old[(a, b)])} -> {_fmt(values[(a, b)])})"
                                    for a, b in changed[:8])
                raise InitializationError(
                    f"initialization: the connections did not settle after {INIT_ITERATIONS} rounds of setting every "
                    f"input from its output; still changing: {listing}" + (f" and {len(changed) - 8} more"
                                                                           if len(changed) > 8 else "")
                    + " (an algebraic loop without a fixed point?)", None, t)
            # the instances untouched by NaN/inf first, then the one where it started, then
            # those it reached: the FMU that caused it reports the error, not its consumers
            for name in sorted(self.order, key=lambda n: involved.get(n, -1.0)):
                self.instances[name].exit_initialization(t)
        except MasterError as exc:
            raise self._explain(exc, t) from None
        self.initialized = True
        self._replan(t, rec)

    def _replan(self, t, rec):
        """The per-step plan for ``rec``, and the propagation at t (step 8)."""
        self._run_plan = self._build_plan(rec)
        self._propagate(t, self._run_plan, self.algorithm == "jacobi")
        self._t_propagated = t

    # --- running -------------------------------------------------------------------------
    def run(self, stop_time: float, step: float, *, start_time: float = 0.0, record=None, progress=None,
            output=None, keep=None, max_steps=None, end: str = "floor", observe=None) -> Result:
        """Run from start_time to stop_time with communication step ``step`` (s).

        record: 'instance.variable' names (default: every output of every FMU).  output: a
        CSV file the rows stream to (checked and opened before the first step); keep: the
        column names kept in memory (default all; ``()`` keeps none, so memory does not grow
        with the run, with or without ``output``; ``time`` is kept only with others).
        observe: called as ``observe(names, rows)`` with each block of rows (a 2-D float
        array, a view valid during the call; String columns are 0) as it is written, e.g.
        metrics summed on line (`dualcrane.core.metrics.MetricSums`).
        end: what a stop time that is not a multiple of the step means (module docstring);
        max_steps: refuse more steps than this.  The result has a ``time`` column and one
        per recorded variable (every row computed, also when ``error`` says the run
        stopped early)."""
        n, partial, note = check_time_grid(start_time, stop_time, step, max_steps=max_steps, end=end)
        step = float(step)
        if partial and not all(i.md.coSimulation.canHandleVariableCommunicationStepSize
                               for i in self.instances.values()):
            fixed = [i.name for i in self.instances.values()
                     if not i.md.coSimulation.canHandleVariableCommunicationStepSize]
            raise ssp.SystemFileError(f"a last partial step needs FMUs that can change their step; {', '.join(fixed)} "
                                      "cannot (canHandleVariableCommunicationStepSize)")
        if note:
            self.log(note)
        rec = self._record_spec(record)
        # the schedule (issue 15): a change due at or before the start cannot be applied
        late = [s for s in self._steps[self._steps_done:] if s.time <= float(start_time) + _schedule.TIME_TOL]
        if late:
            s = late[0]
            raise _schedule.ScheduleError(f"{s.origin}: change of {s.instance}.{s.variable} at t = {s.time:g} s is "
                                          f"not after the run's start t = {float(start_time):g} s")
        names = ["time"] + [f"{i.name}.{v.name}" for i, v in rec]
        kinds = ["Real"] + [wire_type(v.type) for _, v in rec]
        rows = n + 1 + (1 if partial else 0)
        recorder = _Recorder(names, kinds, rows, output, keep, observe)
        error = None
        wall0 = loop0 = _time.perf_counter()
        t0 = float(start_time)
        ended = None  # an FMU that asked to end the simulation (fmi2Terminated)
        try:
            if interrupt.requested():
                raise Interrupted(interrupt.requested(), None)
            if not self.initialized:
                self._initialize(t0, float(stop_time), rec)
            elif (self._run_plan is None or getattr(self, "_t_propagated", None) != t0
                  or not all((i.name, v.name) in self._run_plan.read_at for i, v in rec)):
                self._replan(t0, rec)
            plan = self._run_plan
            recorder.bind(plan, [plan.slots[(i.name, v.name)] for i, v in rec])
            recorder.open()  # the CSV: before the first step
            if interrupt.requested():
                raise Interrupted(interrupt.requested(), None)
            # raw calls (`_raw`): the arguments as ctypes objects, the times made once per step
            steppers = [(_raw(i.f["fmi2DoStep"]), ctypes.c_void_p(i.c), i) for i in self.instances.values()]
            h_c, true_c = ctypes.c_double(step), ctypes.c_int(1)
            self.applied_schedule = getattr(self, "applied_schedule", [])
            due = self._steps[self._steps_done].time if self._steps_done < len(self._steps) else math.inf
            tol = _schedule.TIME_TOL
            add, propagate, state = recorder.add, self._propagate, interrupt.STATE
            jacobi = self.algorithm == "jacobi"
            loop0 = _time.perf_counter()
            t = t0
            for k in range(n + 1):
                t = t0 + k * step
                if t >= due - tol:  # tunable parameters set between steps
                    due = self._apply_schedule(t)
                if k:
                    propagate(t, plan, jacobi)
                add(t)
                if state[0]:
                    raise Interrupted(state[0], t)
                if k == n:
                    break
                t_c = ctypes.c_double(t)
                done = None  # FMUs that ended the simulation (fmi2Terminated) and reached t + h
                for fn, c, inst in steppers:
                    st = fn(c, t_c, h_c, true_c)
                    if st > 1:
                        if st == 2 and inst.terminated():
                            if _reached(inst, t0 + (k + 1) * step):
                                done = (done or []) + [inst]  # the others still step to t + h
                                continue
                            ended = f"{inst.name} ended the simulation at t = {t:.9g} s (fmi2Discard, fmi2Terminated)"
                            break
                        inst.fail("fmi2DoStep", st, t)
                if done and not ended:
                    # FMI 2.0 4.2.3: an FMU that reports fmi2LastSuccessfulTime = t + h has computed
                    # the step; its row is kept, as fmpy keeps it (Reference-FMUs Stair: 46 rows)
                    t = t0 + (k + 1) * step
                    self._last_row(t, plan, done)
                    add(t)
                    ended = f"{done[0].name} ended the simulation at t = {t:.9g} s (fmi2Discard, fmi2Terminated)"
                if ended:
                    partial = 0.0
                    break
                if progress is not None:
                    progress(k + 1, n)
            if partial:
                t_c, p_c = ctypes.c_double(t), ctypes.c_double(partial)
                for fn, c, inst in steppers:
                    st = fn(c, t_c, p_c, true_c)
                    if st > 1:
                        inst.fail("fmi2DoStep", st, t)
                t = float(stop_time)
                if t >= due - _schedule.TIME_TOL:
                    due = self._apply_schedule(t)
                propagate(t, plan, jacobi)
                add(t)
            # the connections now hold the values at t: a next run() from t needs no new
            # propagation, a run from any other time does (it used to keep the start time)
            self._t_propagated = t
        except (MasterError, ssp.SystemFileError, OutputError, Interrupted) as exc:
            error = exc
            ended = None
            self._t_propagated = None
        except KeyboardInterrupt:
            error = Interrupted(signal.SIGINT, recorder.last_time)
            self._t_propagated = None
        finally:
            try:
                recorder.flush(recorder.last_time)
            except OutputError as exc:
                error = error or exc
            recorder.close()
        if isinstance(error, Interrupted):
            error = Interrupted(error.signum, recorder.last_time)
        loop = _time.perf_counter() - loop0
        cols = recorder.columns()
        info = {"wall_time_s": _time.perf_counter() - wall0, "loop_s": loop, "steps": max(recorder.count - 1, 0),
                "rows": recorder.count, "end_time": recorder.last_time, "algorithm": self.algorithm, "step": step}
        if ended:
            note = f"{note}; {ended}" if note else ended
            self.log(ended)
        if note:
            info["note"] = note
        if recorder.sink is not None:
            info["csv"] = str(output)
        info["columns"], info["kinds"] = names, kinds
        if self.resolution is not None:
            info["parameter_notes"] = list(self.resolution.notes)
        if getattr(self, "applied_schedule", None):
            info["schedule"] = list(self.applied_schedule)  # (t applied, instance.variable, value, origin)
        return Result(cols, error, info)

    def _last_row(self, t, plan, ended):
        """The connections at t after ``ended`` FMUs asked to end the simulation there: every
        variable read, no input set into those (FMI 2.0 allows only getters after fmi2Discard),
        no scheduled change; the others get their inputs at t as at every step."""
        skip = {inst.name for inst in ended}
        for reads, sets in plan.levels:
            self._do_reads(reads, plan, t)
            self._do_sets([s for s in sets if s[5].name not in skip], plan, t)

    # --- compatibility helpers (host-emulating test subclasses use them) ----------------
    def _recorders(self, record):
        """[(instance, [value references], [variables])] of the Real outputs (or of
        ``record``), grouped per instance."""
        by = {}
        for inst, v in self._record_spec(record):
            if record is None and v.type != "Real":
                continue
            by.setdefault(inst.name, (inst, [], []))
            by[inst.name][1].append(v.valueReference)
            by[inst.name][2].append(v)
        return list(by.values())

    def _read(self, t, rec):
        row = [t]
        for inst, vrs, vs in rec:
            row.extend(inst.get_values(vs, t))
        return row

    def close(self):
        for inst in getattr(self, "instances", {}).values():
            inst.close()
        self.instances = {}
        tempfiles.remove(getattr(self, "_tmp", None))
        self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _reached(inst, t_next: float) -> bool:
    """Whether an FMU that ended the simulation in a step reached its end t_next:
    fmi2GetRealStatus(fmi2LastSuccessfulTime) (FMI 2.0 co-simulation) within 1e-9 relative."""
    value = ctypes.c_double(math.nan)
    try:
        st = inst.f["fmi2GetRealStatus"](inst.c, 2, ctypes.byref(value))  # 2: fmi2LastSuccessfulTime
    except Exception:  # noqa: BLE001 - an FMU without it: not reached
        return False
    return st <= 1 and abs(value.value - t_next) <= 1e-9 * max(1.0, abs(t_next))


class _Recorder:
    """Rows of a run: a preallocated block per ``BLOCK_ROWS`` (streamed to a CSV) and/or
    the kept columns for the whole run, all preallocated (no lists of rows)."""

    def __init__(self, names, kinds, rows, output, keep, observe=None):
        self.names, self.kinds = names, kinds
        self.observe = observe
        # blocks (not the whole run in one array) when rows stream to a CSV or only some
        # columns are kept in memory
        self.streaming = output is not None or keep is not None
        self.count = 0
        self.last_time = None
        self.output = output
        self.sink = None
        ncol = len(names)
        if keep is None:
            keep_idx = list(range(ncol))
        else:
            wanted = set(keep)
            keep_idx = [j for j, nm in enumerate(names) if nm in wanted]
            if keep_idx == [0] and "time" in wanted and len(wanted) > 1:
                keep_idx = []  # time alone is not worth keeping
        self.string_cols = [j for j, k in enumerate(kinds) if k == "String"]
        self.keep_idx = keep_idx
        if not self.streaming:
            self.block = np.empty((rows, ncol))  # the block is the whole run
            self.kept = None
            self.brows = rows
        else:
            self.brows = max(1, min(BLOCK_ROWS, rows))
            self.block = np.empty((self.brows, ncol))
            self.kept = np.empty((rows, len(keep_idx))) if keep_idx else None
        self.kidx = np.array(keep_idx, dtype=np.intp)
        self.kept_strings = {j: np.empty(rows, dtype=object) for j in self.string_cols if j in keep_idx}
        self.block_strings = [None] * self.brows
        self.i = 0
        self.last_flush = _time.perf_counter()

    def open(self):
        if self.output is not None and self.sink is None:
            self.sink = CsvSink(self.output, self.names, self.kinds)

    def bind(self, plan, slots):
        self.plan = plan
        self.simple = all(s[0] == "R" for s in slots)
        # a row of Reals: the time (plan.t_slot) and the recorded slots, one take of plan.R
        self.ridx = np.array([plan.t_slot] + [s[1] for s in slots], dtype=np.intp)
        self._take, self._t_slot = plan.R.take, plan.t_slot
        self.cols = [(j + 1, s[0], s[1]) for j, s in enumerate(slots)]
        self.kind_of = self.kinds

    def add(self, t):
        i = self.i
        plan = self.plan
        if self.simple:
            plan.R[self._t_slot] = t
            self._take(self.ridx, out=self.block[i])
        else:
            row = self.block[i]
            row[0] = t
            strings = []
            for j, arr, idx in self.cols:
                if arr == "R":
                    row[j] = plan.R[idx]
                elif arr == "I":
                    row[j] = plan.I[idx]
                else:
                    row[j] = 0.0
                    s = plan.S[idx].decode("utf-8", errors="replace")
                    strings.append(s)
                    if j in self.kept_strings:
                        self.kept_strings[j][self.count] = s
            self.block_strings[i] = strings
        self.count += 1
        self.last_time = t
        self.i = i + 1
        if self.streaming:
            if self.i == self.brows or _time.perf_counter() - self.last_flush > FLUSH_SECONDS:
                self.flush(t)

    def _keep(self):
        """The kept columns of the block's rows (a block at a time, not a row at a time)."""
        n = self.i
        if self.kept is not None and n:
            first = self.count - n
            np.take(self.block[:n], self.kidx, axis=1, out=self.kept[first:first + n])

    def flush(self, t=None):
        if self.i == 0:
            return
        self._keep()
        if self.observe is not None:
            self.observe(self.names, self.block[:self.i])
        if self.sink is None:  # the CSV was not opened (refused): the kept rows only
            self.i = 0
            return
        n, self.i = self.i, 0
        self.last_flush = _time.perf_counter()
        self.sink.write(self.block[:n], self.block_strings[:n] if self.string_cols else None, t)

    def close(self):
        if self.sink is not None:
            self.sink.close()

    def columns(self) -> dict:
        n = self.count
        if not self.streaming:
            data, idx = self.block[:n], list(range(len(self.names)))
        elif self.kept is not None:
            data, idx = self.kept[:n], self.keep_idx
        else:
            return {}
        out = {}
        for pos, j in enumerate(idx):
            name, kind = self.names[j], self.kinds[j]
            if kind == "String":
                col = self.kept_strings.get(j)
                if col is None:  # no sink: strings live in the block rows' lists
                    col = np.array([r[self.string_cols.index(j)] for r in self.block_strings[:n]], dtype=object)
                out[name] = col[:n]
            elif kind == "Integer":
                out[name] = data[:, pos].astype(np.int64)
            elif kind == "Boolean":
                out[name] = data[:, pos].astype(bool)
            else:
                out[name] = data[:, pos]
        return out


def simulate_system(location, *, parameter_sets=(), overrides=(), stop_time=None, step=None,
                    algorithm="ordered", record=None, progress=None, fmu_dirs=None, log=None,
                    skip_unknown_components=False, build_missing=None, output=None, keep=None,
                    max_steps=None, end="floor", ssd=None, strict_inputs=None, schedule=(), observe=None) -> Result:
    """Load a system (folder, .ssd, .ssp, .fmu, OspSystemStructure.xml, or a loaded
    `ssp.System`), run it, close it; returns the result.  stop_time/step default to the
    system's DefaultExperiment (else 10 s and 0.01 s).  Bad input (files, parameters, the
    time grid) raises `ssp.SystemFileError`; an FMU refusing its parameters at
    initialization, an FMU error while stepping or an interruption is ``result.error``
    (with the rows computed before)."""
    owned = not isinstance(location, ssp.System)
    system = ssp.load_system(location, ssd=ssd) if owned else location
    try:
        return _simulate(system, parameter_sets, overrides, stop_time, step, algorithm, record, progress, fmu_dirs,
                         log, skip_unknown_components, build_missing, output, keep, max_steps, end, strict_inputs,
                         schedule, observe)
    finally:
        if owned:
            ssp.release(system)  # an extracted .ssp: removed now (it was extracted once for this run)


def _simulate(system, parameter_sets, overrides, stop_time, step, algorithm, record, progress, fmu_dirs, log,
              skip_unknown_components, build_missing, output, keep, max_steps, end, strict_inputs=None, schedule=(),
              observe=None):
    stop = stop_time if stop_time is not None else (system.stop_time if system.stop_time is not None else 10.0)
    h = step if step is not None else (system.step if system.step is not None else 0.01)
    start = system.start_time or 0.0
    check_time_grid(start, stop, h, max_steps=max_steps, end=end)  # before any FMU is loaded
    with Master(system, parameter_sets=parameter_sets, overrides=overrides, fmu_dirs=fmu_dirs,
                algorithm=algorithm, log=log, skip_unknown_components=skip_unknown_components,
                build_missing=build_missing, strict_inputs=strict_inputs, schedule=schedule) as m:
        return m.run(stop, h, start_time=start, record=record, progress=progress, output=output, keep=keep,
                     max_steps=max_steps, end=end, observe=observe)
