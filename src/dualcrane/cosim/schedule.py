"""Time-tabled parameter changes during a run (issue 15: reweighting on line).

FMI 2.0 lets a master set a *tunable* parameter between two ``fmi2DoStep`` calls, with no
restart and no re-initialization.  A schedule says which parameter changes when; the master
(`dualcrane.cosim.master.Master`) sets the values at the communication points, and the
reference engine gets the same staircase (`dualcrane.experiments.runner` maps the IK's W
entries to ``Scenario.W_changes``).

Where a schedule comes from
---------------------------
* A parameter file of the run (an .ssv whose values the run uses, e.g. a run folder's
  ``ik.ssv``) may carry::

      <ssv:Annotations>
        <ssc:Annotation type="dualcrane.schedule">
          <dc:Schedule xmlns:dc="urn:dualcrane:ssp:1">
            <dc:Change time="31.0" ramp="1.0" steps="20" law="log-linear" variable="W_11" factor="1000000.0"/>
          </dc:Schedule>
        </ssc:Annotation>
      </ssv:Annotations>

  ``variable`` is a plain FMU variable name of the component(s) the file is bound to (a
  file replaced by a run folder's file of the same name brings its schedule with it, or
  none).  Give exactly one of ``value`` (the new value, in the variable's unit) and
  ``factor`` (the new value = factor x the value before the change).
* The command line: ``dualcrane run --at T[:RAMP[:STEPS[:LAW]]]:instance.variable=VALUE``
  (``VALUE`` or ``*FACTOR``), `parse_at`.

The ramp
--------
``ramp`` = R s, ``steps`` = N (default 20 with a ramp, 1 without), ``law`` "log-linear"
(default; geometric steps, for a weight raised by orders of magnitude: both values must
have the same sign, not 0) or "linear".  Step i = 1..N is set at t_i = time + (i - 1) R/N
to v0 + (v1 - v0) i/N (linear) or v0 (v1/v0)^(i/N) (log-linear): the first step at
``time``, the target value from time + R (N - 1)/N on.  A ramp is needed for a large
change of the IK's W: a single x10^6 step of a stuck channel's weight makes the commands
jump and lets a cable go slack within 0.01 s (H5's measurement on the Default rig).

A step at time t_i is applied at the first communication point t_k >= t_i - TIME_TOL, before
the connections are propagated there, so the outputs at t_k already follow the new value
(the reference engine snaps the times to its output grid the same way, `grid_times`).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from dualcrane.cosim.ssp import NS, SystemFileError

__all__ = ["ANNOTATION", "LAWS", "TIME_TOL", "Change", "ScheduleError", "Step", "check_variables", "from_files",
           "grid_time", "host_steps", "parse_at", "read_ssv", "render_annotation", "resolve_steps", "staircase"]

ANNOTATION = "dualcrane.schedule"
DC = NS["dc"]
SSC = NS["ssc"]
LAWS = ("log-linear", "linear")
#: steps of a ramp when none are given
DEFAULT_STEPS = 20
#: a change time within 1 ns of a communication point is applied there (the actuators'
#: fault_time uses the same -1 ns)
TIME_TOL = 1e-9


class ScheduleError(SystemFileError):
    """A schedule that cannot be applied: the message names its origin, instance, variable and time."""


@dataclass(frozen=True)
class Change:
    """One scheduled change: from ``time`` (s) on, instance.variable goes to ``value`` (or to
    ``factor`` x its value before), over ``ramp`` s in ``steps`` steps of ``law``."""

    time: float
    instance: str
    variable: str
    value: float | None = None
    factor: float | None = None
    ramp: float = 0.0
    steps: int = 1
    law: str = "log-linear"
    origin: str = ""

    @property
    def name(self):
        return f"{self.instance}.{self.variable}"

    def where(self):
        return f"{self.origin}: " if self.origin else ""

    def check(self):
        w = f"{self.where()}change of {self.name} at t = {self.time!r} s"
        if not (isinstance(self.time, float) and math.isfinite(self.time)):
            raise ScheduleError(f"{w}: the time must be a finite number of seconds")
        if (self.value is None) == (self.factor is None):
            raise ScheduleError(f"{w}: give exactly one of value and factor")
        x = self.value if self.value is not None else self.factor
        if not math.isfinite(x):
            raise ScheduleError(f"{w}: {'value' if self.value is not None else 'factor'} {x!r} is not finite")
        if not (math.isfinite(self.ramp) and self.ramp >= 0.0):
            raise ScheduleError(f"{w}: ramp {self.ramp!r} s must be >= 0")
        if self.steps < 1 or (self.ramp == 0.0 and self.steps != 1):
            raise ScheduleError(f"{w}: steps {self.steps!r} must be >= 1 (and 1 without a ramp)")
        if self.law not in LAWS:
            raise ScheduleError(f"{w}: law {self.law!r} is not one of {', '.join(LAWS)}")
        return self


@dataclass(frozen=True)
class Step:
    """One value the master sets: instance.variable = value at time (s)."""

    time: float
    instance: str
    variable: str
    value: float
    origin: str = ""


def _float(text, what, origin):
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ScheduleError(f"{origin}: {what} {text!r} is not a number") from None


def read_ssv(path, instances) -> list:
    """The `Change`s of an .ssv's dualcrane.schedule annotation, for each of ``instances``
    (the components the file is bound to); [] without one."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return []  # the parameter reader has read this file; not our business here
    out = []
    # ElementTree keeps no line numbers: the n-th dc:Change element is on the n-th line that opens one
    text = path.read_text(encoding="utf-8", errors="replace").splitlines()
    lines = iter([i + 1 for i, ln in enumerate(text) if re.search(r"<(\w+:)?Change\b", ln)])
    for ann in root.iter(f"{{{SSC}}}Annotation"):
        if ann.get("type") != ANNOTATION:
            continue
        for el in ann.iter(f"{{{DC}}}Change"):
            line = next(lines, None)
            origin = f"{path}" + (f":{line}" if line else "")
            attrs = dict(el.attrib)
            var = attrs.pop("variable", None)
            if not var:
                raise ScheduleError(f"{origin}: dc:Change without a variable")
            t = _float(attrs.pop("time", None), "time", origin)
            ramp = _float(attrs.pop("ramp", "0"), "ramp", origin)
            steps_text = attrs.pop("steps", None)
            try:
                steps = int(steps_text) if steps_text is not None else (DEFAULT_STEPS if ramp > 0 else 1)
            except ValueError:
                raise ScheduleError(f"{origin}: steps {steps_text!r} is not an integer") from None
            law = attrs.pop("law", LAWS[0])
            value = _float(attrs.pop("value"), "value", origin) if "value" in attrs else None
            factor = _float(attrs.pop("factor"), "factor", origin) if "factor" in attrs else None
            if attrs:
                raise ScheduleError(f"{origin}: dc:Change has unknown attributes {', '.join(sorted(attrs))} "
                                    "(time, ramp, steps, law, variable, value, factor)")
            for inst in instances:
                out.append(Change(t, inst, var, value, factor, ramp, steps, law, origin).check())
    return out


_ORIGIN_FILE = re.compile(r"^(.*?\.ssv)(?::\d+)?")


def from_files(resolution) -> list:
    """The changes of every .ssv file that gives the run a value (the files the one
    parameter reader used: a file replaced by a run folder's is not among them), for the
    instances it gave values to."""
    files = {}
    for inst, values in resolution.values.items():
        for v in values.values():
            m = _ORIGIN_FILE.match(str(v.origin))
            if m and Path(m.group(1)).is_file():
                files.setdefault(m.group(1), [])
                if inst not in files[m.group(1)]:
                    files[m.group(1)].append(inst)
    out = []
    for f, insts in files.items():
        out += read_ssv(f, insts)
    return out


def parse_at(text: str) -> Change:
    """``T[:RAMP[:STEPS[:LAW]]]:instance.variable=VALUE`` (VALUE a number, or ``*FACTOR``)
    -> a `Change` (origin ``--at TEXT``)."""
    origin = f"--at {text}"
    usage = "give --at T[:RAMP[:STEPS[:LAW]]]:instance.variable=VALUE (VALUE a number or *FACTOR)"
    if "=" not in text:
        raise ScheduleError(f"{origin}: no '=': {usage}")
    left, right = text.split("=", 1)
    parts = left.split(":")
    if not 2 <= len(parts) <= 5 or "." not in parts[-1]:
        raise ScheduleError(f"{origin}: {usage}")
    inst, var = parts[-1].strip().split(".", 1)
    nums = parts[:-1]
    t = _float(nums[0], "time", origin)
    ramp = _float(nums[1], "ramp", origin) if len(nums) > 1 else 0.0
    try:
        steps = int(nums[2]) if len(nums) > 2 else (DEFAULT_STEPS if ramp > 0 else 1)
    except ValueError:
        raise ScheduleError(f"{origin}: steps {nums[2]!r} is not an integer") from None
    law = nums[3].strip() if len(nums) > 3 else LAWS[0]
    right = right.strip()
    if right.startswith("*"):
        value, factor = None, _float(right[1:], "factor", origin)
    else:
        value, factor = _float(right, "value", origin), None
    return Change(t, inst.strip(), var.strip(), value, factor, ramp, steps, law, origin).check()


def check_variables(changes, variables, fmu_names=None) -> None:
    """Refuse a change of an unknown component or variable, of a variable that is not a
    tunable parameter, or of a non-Real one, naming origin, variable and time.  variables:
    {instance: {name: object with causality, variability, type}} (the FMUs' tables: an
    fmpy ScalarVariable or a `dualcrane.cosim.parameters.Variable`)."""
    fmu_names = fmu_names or {}
    for c in changes:
        at = f"{c.where()}change of {c.name} at t = {c.time:g} s"
        vs = variables.get(c.instance)
        if vs is None:
            raise ScheduleError(f"{at}: the system has no component {c.instance!r} (it has {', '.join(variables)})")
        v = vs.get(c.variable)
        if v is None:
            fmu = fmu_names.get(c.instance) or getattr(next(iter(vs.values()), None), "fmu", None) or "its FMU"
            raise ScheduleError(f"{at}: the FMU {fmu} of {c.instance!r} has no variable {c.variable!r}")
        if v.causality != "parameter" or v.variability != "tunable":
            raise ScheduleError(f"{at}: {c.name} is a {v.variability} {v.causality}, not a tunable parameter "
                                "(FMI 2.0 lets a master change only tunable parameters between steps)")
        if v.type != "Real":
            raise ScheduleError(f"{at}: {c.name} is {v.type}; a schedule changes Real parameters only")


def staircase(changes, initial) -> list:
    """The `Step`s of ``changes`` in time order; ``initial(instance, variable)`` is the value
    before the first change (the resolved parameter value).  A change's start value is the
    previous change's target; ramps of one variable that overlap are refused."""
    steps = []
    by_var = {}
    for c in sorted(changes, key=lambda c: c.time):
        by_var.setdefault((c.instance, c.variable), []).append(c)
    for (inst, var), cs in by_var.items():
        v0 = float(initial(inst, var))
        busy_until = -math.inf
        for c in cs:
            if c.time < busy_until - TIME_TOL:
                raise ScheduleError(f"{c.where()}change of {c.name} at t = {c.time:g} s starts before the ramp of "
                                    f"the previous change ends (t = {busy_until:g} s)")
            v1 = c.value if c.value is not None else c.factor * v0
            if c.law == "log-linear" and c.steps > 1 and not (v0 * v1 > 0.0):
                raise ScheduleError(f"{c.where()}change of {c.name} at t = {c.time:g} s: a log-linear ramp from "
                                    f"{v0!r} to {v1!r} needs two values of the same sign, not 0 (give law linear)")
            for i in range(1, c.steps + 1):
                s = i / c.steps
                if i == c.steps:
                    v = v1
                elif c.law == "linear":
                    v = v0 + (v1 - v0) * s
                else:
                    v = math.copysign(math.exp(math.log(abs(v0)) + (math.log(abs(v1)) - math.log(abs(v0))) * s), v0)
                steps.append(Step(c.time + (i - 1) * c.ramp / c.steps, inst, var, v, c.origin))
            busy_until = c.time + c.ramp
            v0 = v1
    steps.sort(key=lambda s: s.time)
    return steps


def grid_time(t: float, t0: float, h: float) -> float:
    """The first communication point t0 + k h at or after t (within TIME_TOL): where the
    master applies a step of time t."""
    k = math.ceil((t - t0 - TIME_TOL) / h)
    return t0 + max(k, 0) * h


def render_annotation(changes, indent="    ") -> str:
    """The ``<ssc:Annotation type="dualcrane.schedule">`` element of ``changes`` (plain
    variable names: the file's own components), for an .ssv's ssv:Annotations."""
    lines = [f'{indent}<ssc:Annotation type="{ANNOTATION}">',
             f'{indent}  <dc:Schedule xmlns:dc="{DC}">']
    for c in changes:
        attrs = [("time", repr(float(c.time)))]
        if c.ramp:
            attrs += [("ramp", repr(float(c.ramp))), ("steps", str(int(c.steps))), ("law", c.law)]
        attrs.append(("variable", c.variable))
        attrs.append(("value", repr(float(c.value))) if c.value is not None else ("factor", repr(float(c.factor))))
        lines.append(f'{indent}    <dc:Change ' + " ".join(f'{k}="{v}"' for k, v in attrs) + "/>")
    lines += [f"{indent}  </dc:Schedule>", f"{indent}</ssc:Annotation>"]
    return "\n".join(lines)


def resolve_steps(location, parameter_sets=(), overrides=(), extra=(), fmu_dirs=None) -> list:
    """The `Step`s our master would set for a system folder run with these parameter sets
    and overrides (its files' schedules, then ``extra``), checked as the master checks them:
    for the C++ hosts, which get a flattened archive without the annotations."""
    from dualcrane.cosim import parameters, ssp
    from dualcrane.cosim.master import locate_fmus
    system = ssp.load_system(location)
    try:
        variables = {n: parameters.variables_of(p) for n, p in locate_fmus(system, fmu_dirs).items()}
        res = parameters.resolve(system, variables, list(parameter_sets), list(overrides))
    finally:
        ssp.release(system)
    changes = from_files(res) + list(extra)
    check_variables(changes, variables)
    return staircase(changes, res.value)


def host_steps(steps, step: float, start: float = 0.0) -> list:
    """[(j, instance, variable, value)]: each `Step` at the communication point j of the grid
    start + j step where our master applies it (`grid_time`).  A host that applies a value
    at the start of its next step (libcosim's override manipulator, Ecos' set_real) sets it
    before step j - 1 (from t_(j-1) to t_j), so that, as in our master, the outputs at t_j
    are the first to follow it (measured: the Jacobi master and both hosts then agree to
    1e-13 m on the reweighted fault run)."""
    out = []
    for s in steps:
        j = int(round((grid_time(s.time, start, step) - start) / step))
        if j < 1:
            raise ScheduleError(f"{s.origin}: change of {s.instance}.{s.variable} at t = {s.time:g} s is not after "
                                f"the run's start t = {start:g} s")
        out.append((j, s.instance, s.variable, float(s.value)))
    return out
