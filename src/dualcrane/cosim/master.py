"""Co-simulation master: runs an SSP system of FMI 2.0 co-simulation FMUs with fmpy.

Fixed communication step h, communication points t_k = t0 + k h (no accumulated drift).

Algorithms (``algorithm=``):

* ``"gauss-seidel"`` (default): at every communication point the inputs are set
  component by component in an order derived from the connection graph and the FMUs'
  declared output dependencies, so that a component with direct feedthrough (the IK
  controller) has its inputs at t_k before anyone reads its outputs; outputs are recorded
  at t_k; then every component steps from t_k to t_k + h.  Every input used over a step
  is therefore the value at the step's start, which is what our FMUs extrapolate from
  (the plant by second-order Taylor, the actuators by a first-order hold when
  ``rate_command_dot`` is connected).
* ``"jacobi"``: what libcosim and Ecos do: outputs are read right after the previous
  step, all inputs are set from them, then every component steps.  A feedthrough
  component's outputs then lag by one step.

What the master does not support in a system file it rejects with the element's name
(see `dualcrane.cosim.ssp`).  On an FMU error the run stops, every row computed so far is kept,
and the error names the instance, the FMI call, the time and the FMU's log messages.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dualcrane.cosim import ssp
from dualcrane.core.errors import DualCraneError, parse_boolean

ALGORITHMS = ("gauss-seidel", "jacobi")
#: Tolerance for comparing the step grid with a stop time, relative to the step.
_GRID_EPS = 1e-9


class MasterError(DualCraneError, RuntimeError):
    """The co-simulation failed; ``instance`` and ``time`` say where and when."""

    def __init__(self, message, instance=None, time=None):
        super().__init__(message)
        self.instance = instance
        self.time = time


@dataclass
class CoSimResult:
    columns: dict = field(default_factory=dict)
    error: Exception | None = None
    info: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.error is None

    def __getitem__(self, key):
        return self.columns[key]

    def to_csv(self, path) -> None:
        from dualcrane.core.results import write_csv
        write_csv(path, self.columns)


class _Instance:
    """One FMU2Slave with its variables and a capturing logger."""

    def __init__(self, name, fmu_path: Path, unzip_dir: str):
        from fmpy import read_model_description
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        self.name = name
        self.fmu_path = fmu_path
        self.md = read_model_description(str(fmu_path))
        if self.md.fmiVersion != "2.0" or self.md.coSimulation is None:
            raise MasterError(f"{name}: {fmu_path.name} is not an FMI 2.0 co-simulation FMU", name)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.logs = []
        # a logger per instance, called directly (fmpy's addLoggerProxy keeps one per process)
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.call("instantiate", None, callbacks=self.callbacks, loggingOn=True)
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.feedthrough = self._feedthrough()

    def _log(self, env, name, status, category, message):
        text = message.decode(errors="replace").replace("%%", "%") if message else ""
        self.logs.append((status, (category or b"").decode(errors="replace"), text))

    def _feedthrough(self) -> set:
        """Names of outputs that depend directly on some input (unknown = yes)."""
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        if not inputs:
            return set()
        out = set()
        declared = {u.variable.name: u for u in self.md.outputs}
        for v in self.outputs:
            u = declared.get(v.name)
            if u is None or u.dependencies is None or any(d.name in inputs for d in u.dependencies):
                out.add(v.name)
        return out

    def messages(self, since=0):
        return [m for _, _, m in self.logs[since:]]

    def call(self, what, t, *args, **kwargs):
        from fmpy.fmi1 import FMICallException
        n = len(self.logs)
        try:
            return getattr(self.fmu, what)(*args, **kwargs)
        except FMICallException as exc:
            status = {1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal"}.get(exc.status, exc.status)
            msgs = self.messages(n)
            at = "" if t is None else f" at t={t:.6g} s"
            raise MasterError(f"{self.name}: {exc.function} returned {status}{at}"
                              + (": " + " | ".join(msgs) if msgs else " (the FMU logged no message)"),
                              self.name, t) from None
        except Exception as exc:  # noqa: BLE001 - e.g. "Failed to instantiate model"
            msgs = self.messages(n)
            raise MasterError(f"{self.name}: {what} failed: {exc}" + (": " + " | ".join(msgs) if msgs else ""),
                              self.name, t) from None

    def set_value(self, var, value, t=None):
        vr = [var.valueReference]
        if var.type == "Real":
            self.call("setReal", t, vr, [float(value)])
        elif var.type in ("Integer", "Enumeration"):
            self.call("setInteger", t, vr, [int(value)])
        elif var.type == "Boolean":
            self.call("setBoolean", t, vr, [bool(value)])
        else:
            self.call("setString", t, vr, [str(value)])


def _coerce(var, p: ssp.Parameter, what: str, units=None):
    """Check an ssv value against the variable's type and convert its unit."""
    vt = "Integer" if var.type == "Enumeration" else var.type
    ok = {"Real": ("Real", "Integer"), "Integer": ("Integer",), "Boolean": ("Boolean",), "String": ("String",)}
    if p.type not in ok.get(vt, ()):
        raise ssp.SystemFileError(f"{p.origin}: {what}: the file gives a {p.type} but the variable is {var.type}")
    value = p.value
    if vt == "Real":
        f, o = ssp.unit_conversion(units or {}, p.unit, getattr(var, "unit", None) or (var.declaredType.unit if var.declaredType else None), f"{p.origin}: {what}")
        value = f * float(value) + o
    return value


def find_fmu(component: ssp.Component, fmu_dirs) -> Path | None:
    if component.path is not None and component.path.exists():
        return component.path
    name = Path(component.source or "").name
    for d in fmu_dirs:
        p = Path(d) / name
        if p.exists():
            return p
    return None


def default_fmu_dir() -> Path:
    """$DUALCRANE_FMU_DIR, else build/fmus of the source checkout this package runs from,
    else of the working directory."""
    import os
    if os.environ.get("DUALCRANE_FMU_DIR"):
        return Path(os.environ["DUALCRANE_FMU_DIR"])
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").exists() and (parent / "fmus").is_dir():
            return parent / "build" / "fmus"
    return Path.cwd() / "build" / "fmus"


def parse_override(text: str):
    """'instance.variable=value' -> (instance, variable, value string)."""
    lhs, sep, rhs = text.partition("=")
    inst, dot, var = lhs.strip().partition(".")
    if not sep or not dot or not inst or not var:
        raise ssp.SystemFileError(f"--set {text!r}: expected instance.variable=value")
    return inst, var, rhs.strip()


class Master:
    """Instantiate a system's FMUs, apply parameters and connections, and step them."""

    def __init__(self, system: ssp.System, *, parameter_sets=(), overrides=(), fmu_dirs=None,
                 build_missing=None, algorithm: str = "gauss-seidel", log=None,
                 skip_unknown_components: bool = False):
        """parameter_sets: .ssv files with 'component.variable' names (applied on top of the
        system's bindings), or folders holding one '<component>.ssv' per component with plain
        names (a run's parameter set: it replaces those components' bindings).
        skip_unknown_components: ignore files of such a folder for components the system does
        not have (a closed-loop run's folder applied to the open-loop system); otherwise they
        are an error.
        build_missing: ``f(fmu_dir)`` called once when a component's FMU is found nowhere,
        to build dualcrane's own FMUs into ``fmu_dir`` (the master itself never builds)."""
        self._skip_unknown = skip_unknown_components
        if algorithm not in ALGORITHMS:
            raise MasterError(f"algorithm {algorithm!r} is not one of {ALGORITHMS}")
        self.system = system
        self.algorithm = algorithm
        self.log = log or (lambda msg: None)
        self._tmp = Path(tempfile.mkdtemp(prefix="dualcrane-fmus-"))
        self.instances: dict[str, _Instance] = {}
        fmu_dirs = list(fmu_dirs or [default_fmu_dir()])
        paths = {}
        for name, comp in system.components.items():
            p = find_fmu(comp, fmu_dirs)
            if p is None and build_missing is not None:
                self.log(f"building the FMUs into {fmu_dirs[0]} (missing {comp.source})")
                build_missing(Path(fmu_dirs[0]))
                build_missing = None  # once
                p = find_fmu(comp, fmu_dirs)
            if p is None:
                raise MasterError(f"{comp.origin}: component {name!r}: FMU {comp.source!r} not found next to the "
                                  f"system file nor in {', '.join(map(str, fmu_dirs))} (run `dualcrane build-fmus`)", name)
            paths[name] = p
        self._check_versions(set(paths.values()))
        unzipped = {}
        from fmpy import extract
        try:
            for name, p in paths.items():
                if p not in unzipped:
                    unzipped[p] = extract(str(p), unzipdir=str(self._tmp / f"{len(unzipped)}_{p.stem}"))
                self.instances[name] = _Instance(name, p, unzipped[p])
            self._check_connectors()
            self._connections = self._resolve_connections()
            self.order = self._order()
            self._parameters = self._collect_parameters(parameter_sets, overrides)
        except Exception:
            self.close()
            raise
        self.initialized = False

    # --- set-up ------------------------------------------------------------------------
    def _check_versions(self, paths):
        """Refuse FMUs built from different dualcrane versions (third-party FMUs carry no
        stamp and are not checked)."""
        from dualcrane.fmu.stamp import read_fmu_stamp
        stamps = {}
        for p in paths:
            try:
                stamps[p] = read_fmu_stamp(p)
            except (KeyError, OSError, ValueError):
                continue
        if len({(s["version"], s["sha256"]) for s in stamps.values()}) > 1:
            listing = ", ".join(f"{p.name}: {s['version']} ({(s['sha256'] or '')[:10]})" for p, s in stamps.items())
            raise MasterError(f"the FMUs were built from different dualcrane sources ({listing}); rebuild them "
                              "together with `dualcrane build-fmus`")

    def _check_connectors(self):
        for name, comp in self.system.components.items():
            inst = self.instances[name]
            for c in comp.connectors.values():
                v = inst.vars.get(c.name)
                if v is None:
                    raise ssp.SystemFileError(f"{comp.origin}: connector {name}.{c.name}: the FMU "
                                              f"{inst.fmu_path.name} has no variable {c.name!r}")
                want = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                        "calculatedParameter": ("calculatedParameter",)}.get(c.kind, (c.kind,))
                if v.causality not in want:
                    raise ssp.SystemFileError(f"{comp.origin}: connector {name}.{c.name} is declared {c.kind} but the "
                                              f"FMU variable is {v.causality}")

    def _var_unit(self, var):
        return getattr(var, "unit", None) or (var.declaredType.unit if getattr(var, "declaredType", None) else None)

    def _resolve_connections(self):
        out = []
        seen = {}
        for c in self.system.connections:
            src, dst = self.instances[c.start_element], self.instances[c.end_element]
            sv, dv = src.vars[c.start_connector], dst.vars[c.end_connector]
            if sv.causality != "output":
                raise ssp.SystemFileError(f"{c.origin}: connection start {c.start_element}.{c.start_connector} is "
                                          f"not an output ({sv.causality})")
            if dv.causality != "input":
                raise ssp.SystemFileError(f"{c.origin}: connection end {c.end_element}.{c.end_connector} is not an "
                                          f"input ({dv.causality})")
            if sv.type != dv.type:
                raise ssp.SystemFileError(f"{c.origin}: connection {c.start_element}.{c.start_connector} ({sv.type}) -> "
                                          f"{c.end_element}.{c.end_connector} ({dv.type}): types differ")
            key = (c.end_element, c.end_connector)
            if key in seen:
                raise ssp.SystemFileError(f"{c.origin}: input {c.end_element}.{c.end_connector} is already connected "
                                          f"({seen[key]})")
            seen[key] = c.origin
            # FMU variable -> start connector -> (LinearTransformation, or unit conversion
            # between the connectors) -> end connector -> FMU variable
            units = self.system.units
            vs_u, ve_u = self._var_unit(sv), self._var_unit(dv)
            cs_u = self.system.components[c.start_element].connectors[c.start_connector].unit or vs_u
            ce_u = self.system.components[c.end_element].connectors[c.end_connector].unit or ve_u
            f1, o1 = ssp.unit_conversion(units, vs_u, cs_u, f"{c.origin}: {c.start_element}.{c.start_connector}")
            if c.transformed:
                f2, o2 = c.factor, c.offset
            else:
                f2, o2 = ssp.unit_conversion(units, cs_u, ce_u, c.origin)
            f3, o3 = ssp.unit_conversion(units, ce_u, ve_u, f"{c.origin}: {c.end_element}.{c.end_connector}")
            f = f3 * f2 * f1
            o = f3 * (f2 * o1 + o2) + o3
            out.append((c, src, sv, dst, dv, f, o))
        return out

    def _order(self):
        """Components in an order where each feedthrough output is up to date before it is
        read; raises on an algebraic loop."""
        names = list(self.instances)
        deps = {n: set() for n in names}
        for c, src, sv, dst, dv, _, _ in self._connections:
            if sv.name in src.feedthrough and src.name != dst.name:
                deps[dst.name].add(src.name)
        order, state = [], {}

        def visit(n, stack):
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                raise MasterError("algebraic loop through direct-feedthrough outputs: " + " -> ".join(stack + [n]))
            state[n] = 1
            for d in sorted(deps[n]):
                visit(d, stack + [n])
            state[n] = 2
            order.append(n)

        for n in names:
            visit(n, [])
        return order

    def _collect_parameters(self, parameter_sets, overrides):
        """[(instance, variable, value, origin)] from the system's bindings, the given
        parameter sets (qualified names) and --set overrides, in that order."""
        out = []
        comps = self.system.components

        def add(inst_name, p: ssp.Parameter):
            inst = self.instances[inst_name]
            var = inst.vars.get(p.name)
            what = f"parameter {inst_name}.{p.name}"
            if var is None:
                raise ssp.SystemFileError(f"{p.origin}: {what}: the FMU {inst.fmu_path.name} has no variable "
                                          f"{p.name!r}")
            if var.causality not in ("parameter", "input") or var.variability == "constant":
                raise ssp.SystemFileError(f"{p.origin}: {what} is a {var.causality} ({var.variability}); only "
                                          "parameters and inputs can be set")
            out.append((inst_name, var, _coerce(var, p, what, {**self.system.units, **p.units}), p.origin))

        replaced, extra = {}, []
        for ps in parameter_sets:
            ps = Path(ps)
            if ps.is_dir():
                for f in sorted(ps.glob("*.ssv")):
                    if f.stem not in comps:
                        if self._skip_unknown:
                            continue
                        raise ssp.SystemFileError(f"{f}: parameter set for component {f.stem!r}, which the system "
                                                  f"{self.system.name!r} does not have ({', '.join(comps)})")
                    replaced[f.stem] = ssp.read_ssv(f)
                if not any(ps.glob("*.ssv")):
                    raise ssp.SystemFileError(f"{ps}: no <component>.ssv files in this parameter folder")
            elif ps.exists():
                for p in ssp.read_ssv(ps):
                    inst, var = ssp.split_qualified(p.name, comps)
                    extra.append((inst, ssp.Parameter(var, p.type, p.value, p.unit, p.origin, p.units)))
            else:
                raise ssp.SystemFileError(f"{ps}: no such parameter file or folder")
        for name, comp in comps.items():
            for p in replaced.get(name, comp.parameters):
                add(name, p)
        for p in self.system.parameters:
            inst, var = ssp.split_qualified(p.name, comps)
            add(inst, ssp.Parameter(var, p.type, p.value, p.unit, p.origin, p.units))
        for inst, p in extra:
            add(inst, p)
        for text in overrides:
            inst, var, raw = parse_override(text)
            if inst not in self.instances:
                raise ssp.SystemFileError(f"--set {text!r}: no instance {inst!r} (instances: {', '.join(self.instances)})")
            v = self.instances[inst].vars.get(var)
            if v is None:
                raise ssp.SystemFileError(f"--set {text!r}: instance {inst!r} has no variable {var!r}")
            typ = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}.get(v.type, "String")
            try:
                val = {"Real": float, "Integer": int, "Boolean": parse_boolean, "String": str}[typ](raw)
            except ValueError:
                raise ssp.SystemFileError(f"--set {text!r}: {raw!r} is not a valid {v.type}") from None
            add(inst, ssp.Parameter(var, typ, val, None, f"--set {text}"))
        return out

    # --- running -----------------------------------------------------------------------
    def _plan(self):
        """Per consumer: [(producer, [src vr], [dst vr], factor array, offset array)] (Real)."""
        plan = {}
        for name in self.order:
            groups = {}
            for c, src, sv, dst, dv, f, o in self._connections:
                if dst.name == name:
                    groups.setdefault(src.name, []).append((sv, dv, f, o))
            entries = []
            for src_name, items in groups.items():
                real = [it for it in items if it[0].type == "Real"]
                other = [it for it in items if it[0].type != "Real"]
                entries.append((self.instances[src_name], [it[0].valueReference for it in real],
                                [it[1].valueReference for it in real], np.array([it[2] for it in real]),
                                np.array([it[3] for it in real]), other))
            plan[name] = entries
        return plan

    def _transfer_group(self, t, src_name, dst_name, items):
        src, dst = self.instances[src_name], self.instances[dst_name]
        for sv, dv, f, o in items:
            if sv.type == "Real":
                val = src.call("getReal", t, [sv.valueReference])[0]
                dst.call("setReal", t, [dv.valueReference], [f * val + o])
            elif sv.type in ("Integer", "Enumeration"):
                dst.call("setInteger", t, [dv.valueReference], src.call("getInteger", t, [sv.valueReference]))
            elif sv.type == "Boolean":
                dst.call("setBoolean", t, [dv.valueReference], src.call("getBoolean", t, [sv.valueReference]))
            else:
                dst.call("setString", t, [dv.valueReference], src.call("getString", t, [sv.valueReference]))

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None):
        for inst in self.instances.values():
            inst.call("setupExperiment", start_time, startTime=start_time, stopTime=stop_time)
        for inst in self.instances.values():
            inst.call("enterInitializationMode", start_time)
        for inst_name, var, value, origin in self._parameters:
            try:
                self.instances[inst_name].set_value(var, value, start_time)
            except MasterError as exc:
                raise MasterError(f"{origin}: setting {inst_name}.{var.name} = {value!r}: {exc}", inst_name,
                                  start_time) from None
        # inputs before anyone leaves initialization (the plant finds its equilibrium from
        # the crane inputs), then leave it in dependency order, re-propagating each time
        plan = self._plan()
        for name in self.order:
            self._set_inputs(start_time, plan, name)
        for name in self.order:
            self._set_inputs(start_time, plan, name)
            self.instances[name].call("exitInitializationMode", start_time)
        for name in self.order:
            self._set_inputs(start_time, plan, name)
        self.initialized = True

    def run(self, stop_time: float, step: float, *, start_time: float = 0.0, record=None,
            progress=None) -> CoSimResult:
        """Run from start_time to stop_time with communication step ``step`` (s).

        record: list of 'instance.variable' (default: every Real output).  The result has
        a ``time`` column and one per recorded variable; on an error it holds every row
        computed before it and ``error`` says what happened."""
        if not (step > 0 and math.isfinite(step)):
            raise MasterError(f"step {step!r} must be a positive number of seconds")
        n_steps = int(math.floor((stop_time - start_time) / step + _GRID_EPS))
        rec = self._recorders(record)
        names = ["time"] + [f"{i.name}.{v.name}" for i, vrs, vs in rec for v in vs]
        rows = []
        error = None
        wall0 = _time.perf_counter()
        plan = None
        try:
            if not self.initialized:
                self.initialize(start_time, stop_time)
            plan = self._plan()
            for k in range(n_steps + 1):
                t = start_time + k * step
                if self.algorithm == "gauss-seidel":
                    self._propagate(t, plan)
                    rows.append(self._read(t, rec))
                else:
                    rows.append(self._read(t, rec))
                    self._propagate(t, plan, snapshot=True)
                if k == n_steps:
                    break
                for name in self.order:
                    self.instances[name].call("doStep", t, currentCommunicationPoint=t, communicationStepSize=step)
                if progress is not None:
                    progress(k + 1, n_steps)
        except (MasterError, ssp.SystemFileError) as exc:
            error = exc
        except KeyboardInterrupt:
            error = MasterError("interrupted by the user")
        data = np.array(rows, dtype=float) if rows else np.zeros((0, len(names)))
        cols = {n: data[:, i] for i, n in enumerate(names)}
        return CoSimResult(cols, error, {"wall_time_s": _time.perf_counter() - wall0, "steps": len(rows) - 1,
                                         "algorithm": self.algorithm, "step": step})

    def _propagate(self, t, plan, snapshot=False):
        """Set every input from its producer.  snapshot=True (Jacobi) reads all producers'
        outputs first, then sets; otherwise consumers are visited in dependency order."""
        if snapshot:
            reads = []
            for name in self.order:
                for src, svr, dvr, f, o, other in plan[name]:
                    reads.append((name, dvr, f * np.asarray(src.call("getReal", t, svr)) + o if svr else None, src, other))
            for name, dvr, vals, src, other in reads:
                if dvr:
                    self.instances[name].call("setReal", t, dvr, list(vals))
                if other:
                    self._transfer_group(t, src.name, name, other)
            return
        for name in self.order:
            self._set_inputs(t, plan, name)

    def _set_inputs(self, t, plan, name):
        """Set the inputs of one component from its producers' current outputs."""
        dst = self.instances[name]
        for src, svr, dvr, f, o, other in plan[name]:
            if svr:
                dst.call("setReal", t, dvr, list(f * np.asarray(src.call("getReal", t, svr)) + o))
            if other:
                self._transfer_group(t, src.name, name, other)

    def _recorders(self, record):
        out = []
        if record is None:
            for name in self.order:
                inst = self.instances[name]
                vs = [v for v in inst.outputs if v.type == "Real"]
                out.append((inst, [v.valueReference for v in vs], vs))
            return out
        by_inst = {}
        for spec in record:
            inst_name, _, var = spec.partition(".")
            inst = self.instances.get(inst_name)
            if inst is None or var not in inst.vars:
                raise MasterError(f"cannot record {spec!r}: no such instance.variable")
            by_inst.setdefault(inst_name, []).append(inst.vars[var])
        for inst_name, vs in by_inst.items():
            inst = self.instances[inst_name]
            out.append((inst, [v.valueReference for v in vs], vs))
        return out

    def _read(self, t, rec):
        row = [t]
        for inst, vrs, vs in rec:
            row.extend(inst.call("getReal", t, vrs))
        return row

    def close(self):
        for inst in getattr(self, "instances", {}).values():
            try:
                inst.fmu.terminate()
            except Exception:  # noqa: BLE001 - best effort after an error
                pass
            try:
                inst.fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        self.instances = {}
        shutil.rmtree(getattr(self, "_tmp", ""), ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def simulate_system(location, *, parameter_sets=(), overrides=(), stop_time=None, step=0.01,
                    algorithm="gauss-seidel", record=None, progress=None, fmu_dirs=None, log=None,
                    skip_unknown_components=False, build_missing=None) -> CoSimResult:
    """Load a system (folder, .ssd or .ssp), run it, close it; returns the result."""
    system = ssp.load_system(location)
    stop = stop_time if stop_time is not None else (system.stop_time if system.stop_time is not None else 10.0)
    start = system.start_time or 0.0
    with Master(system, parameter_sets=parameter_sets, overrides=overrides, fmu_dirs=fmu_dirs,
                algorithm=algorithm, log=log, skip_unknown_components=skip_unknown_components,
                build_missing=build_missing) as m:
        res = m.run(stop, step, start_time=start, record=record, progress=progress)
    if system.root is not None:
        shutil.rmtree(system.root, ignore_errors=True)
    return res
