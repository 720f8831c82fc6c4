"""One run as a user asks for it: a shipped scenario or a system file with parameter sets,
on the FMU co-simulation (``engine="fmpy"``) or on the monolithic core
(``engine="reference"``), with metrics in SI units.

Shipped scenarios are the run folders ``systems/<system>/parameters/<name>/`` (ship.ssv,
ik.ssv, pose.ssv and whatever else the run changes; the rig and the other shared files sit in
``parameters/`` and the SSD binds them); the Table 4 runs in ``ik_compensation`` (control
on), their control-off twin is the ``open_loop`` system with the closed loop's shared folder,
then the run folder (`scenario_parameter_sets`).

Both engines read the values through the one reader, `dualcrane.cosim.parameters.resolve`,
with the variable tables of the system's FMUs (their modelDescription.xml, located as the
master locates them): what the FMU engine refuses, the reference engine refuses with the
same message.  The reference engine also refuses components and wiring it does not model
(`check_reference_system`).
"""

from __future__ import annotations

import dataclasses

import math
import os
from pathlib import Path

from dualcrane.cosim import ssp
from dualcrane.core.errors import DualCraneError, parse_boolean


#: shipped closed-loop systems whose control-off twin is ``open_loop`` with the same parameter folder
CLOSED_LOOP_SYSTEMS = ("ik_compensation", "lab_model")


class RunError(DualCraneError, ValueError):
    """The request cannot be run (unknown scenario, engine cannot represent it, ...)."""


def systems_dir() -> Path:
    """The shipped systems/ folder: $DUALCRANE_SYSTEMS, else next to the source checkout,
    else ./systems."""
    env = os.environ.get("DUALCRANE_SYSTEMS")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        if (parent / "systems").is_dir() and (parent / "pyproject.toml").exists():
            return parent / "systems"
    return Path.cwd() / "systems"


#: the FMU flavours (`dualcrane.fmu.build.FLAVORS`): native C binaries, the default of every
#: run of the shipped systems, and the pythonfmu adapters over the Python core
FLAVORS = ("native", "python")
DEFAULT_FLAVOR = "native"


def check_flavor(flavor: str) -> str:
    if flavor not in FLAVORS:
        raise RunError(f"FMU flavour {flavor!r} is not one of {', '.join(FLAVORS)}")
    return flavor


def fmu_dir(flavor: str = DEFAULT_FLAVOR) -> Path:
    """The build folder of dualcrane's FMUs of a flavour: python, `master.default_fmu_dir`
    ($DUALCRANE_FMU_DIR, else build/fmus of the checkout); native, $DUALCRANE_NATIVE_FMU_DIR,
    else that folder's sibling ``<name>-native`` (build/fmus-native: where `dualcrane
    build-fmus --flavor native|both` writes by default)."""
    from dualcrane.cosim.master import default_fmu_dir
    base = default_fmu_dir()
    if check_flavor(flavor) == "python":
        return base
    env = os.environ.get("DUALCRANE_NATIVE_FMU_DIR")
    return Path(env) if env else base.with_name(base.name + "-native")


class FmuBuilder:
    """The master's hook for a missing FMU (``build_missing``): builds dualcrane's FMUs of
    one flavour into the folder it is given (`dualcrane.fmu.build.build_flavor`: native for
    this machine's platform only, which keeps a first run's build short)."""

    def __init__(self, flavor: str = DEFAULT_FLAVOR):
        self.flavor = check_flavor(flavor)

    def __call__(self, fmu_dir) -> None:
        from dualcrane.fmu.build import build_flavor
        build_flavor(Path(fmu_dir), self.flavor)

    def __repr__(self):
        return f"FmuBuilder({self.flavor!r})"


def build_own_fmus(fmu_dir, flavor: str = "python") -> None:
    """Build dualcrane's FMUs of ``flavor`` (default python: the flavour of
    `master.default_fmu_dir`) into ``fmu_dir`` (the master's hook for a missing FMU)."""
    FmuBuilder(flavor)(fmu_dir)


def user_fmu_dir(flavor: str = DEFAULT_FLAVOR) -> bool:
    """Whether the build folder of ``flavor`` is one the user named ($DUALCRANE_FMU_DIR;
    for native also $DUALCRANE_NATIVE_FMU_DIR): its FMUs are never rebuilt."""
    return bool(os.environ.get("DUALCRANE_FMU_DIR")
                or (check_flavor(flavor) == "native" and os.environ.get("DUALCRANE_NATIVE_FMU_DIR")))


def refresh_stale_fmus(flavor: str = DEFAULT_FLAVOR, log=None) -> list:
    """Rebuild dualcrane's FMUs of ``flavor`` in its default build folder (build/fmus,
    build/fmus-native) when one there was built from other sources than this checkout's
    (`dualcrane.fmu.build.stale_fmus`: after a `git pull`, an old IKController.fmu lacks the
    new variables), saying which and why; returns their names.  A folder the user named
    (`user_fmu_dir`, or ``fmu_dirs`` given to `run_one`) and anyone else's FMU are never
    rebuilt."""
    if user_fmu_dir(flavor):
        return []
    from dualcrane.cosim.master import OWN_FMUS
    from dualcrane.fmu.build import stale_fmus
    d = fmu_dir(flavor)
    stale = stale_fmus(d, flavor, sorted(OWN_FMUS))
    if stale:
        if log is not None:
            whys = list(dict.fromkeys(stale.values()))
            log(f"rebuilding stale {', '.join(stale)} in {d} ({'; '.join(whys)})")
        FmuBuilder(flavor)(d)
    return list(stale)


def ensure_fmus(flavor: str = DEFAULT_FLAVOR, log=None) -> Path:
    """`fmu_dir` of ``flavor``, with dualcrane's FMUs built into it if one is missing or
    stale (`refresh_stale_fmus`), before a many-run command hands the runs to workers, so
    that they do not all build them."""
    from dualcrane.cosim.master import OWN_FMUS
    d = fmu_dir(flavor)
    if refresh_stale_fmus(flavor, log):
        return d
    if not all((d / name).is_file() for name in OWN_FMUS):
        if log is not None:
            log(f"building dualcrane's {flavor} FMUs into {d}")
        FmuBuilder(flavor)(d)
    return d


def shipped_scenarios() -> dict:
    """{scenario name: (system folder, parameter folder)} of the shipped systems."""
    out = {}
    root = systems_dir()
    for ssd in sorted(root.glob("*/SystemStructure.ssd")):
        for d in sorted((ssd.parent / "parameters").glob("*/")):
            if d.is_dir():
                out.setdefault(d.name, (ssd.parent, d))
    return out


def resolve(name: str, control: str = "on"):
    """(system folder, parameter folder, components to take from it) for a shipped run;
    control 'off' maps a closed-loop run onto the open-loop system."""
    known = shipped_scenarios()
    if name not in known:
        raise RunError(f"unknown scenario {name!r}; shipped: {', '.join(sorted(known))} "
                       f"(systems folder {systems_dir()})")
    system, params = known[name]
    if control == "off" and system.name in CLOSED_LOOP_SYSTEMS:
        return system.parent / "open_loop", params
    if control == "on" and system.name == "open_loop" and not name.endswith("_off"):
        pass  # an open-loop run (Table 2): "on" has no meaning, run it as it is
    return system, params


def request_sets(case) -> tuple:
    """(system folder, parameter sets in order, the run's own sets) of a run request: a
    shipped scenario's run folder (`scenario_parameter_sets`) then the request's sets, or
    the request's system with its sets (the own sets then are those); the own sets are where
    the run's stop time, step and schedule are read from."""
    if case.scenario:
        system_dir, own_sets = scenario_parameter_sets(case.scenario, case.control)
        return system_dir, list(own_sets) + list(case.parameters), own_sets
    if not case.system:
        raise RunError("give a scenario name or a system")
    return Path(case.system), list(case.parameters), list(case.parameters)


def scenario_parameter_sets(name: str, control: str = "on"):
    """(system folder, parameter folders in order) of a shipped run: its run folder, after
    the shared folder of its own system when it runs on another one (a closed-loop run with
    control off on ``open_loop`` gets ik_compensation/parameters/ -- its rig.ssv, plant.ssv,
    drives.ssv -- first; RIG_SPEC rule 2)."""
    system, pdir = resolve(name, control)
    home = pdir.parent.parent
    sets = [pdir]
    if Path(system).resolve() != home.resolve() and any(pdir.parent.glob("*.ssv")):
        sets.insert(0, pdir.parent)
    return system, sets


def system_variables(system: ssp.System, fmu_dirs=None, build_missing=None, log=None) -> dict:
    """{instance: {name: parameters.Variable}} of a system's FMUs, located as the master
    locates them (beside the system, then the FMU folder; ``build_missing`` builds ours if
    absent); only their modelDescription.xml is read."""
    from dualcrane.cosim import parameters
    from dualcrane.cosim.master import locate_fmus
    paths = locate_fmus(system, fmu_dirs, build_missing, log)
    return {name: parameters.variables_of(p) for name, p in paths.items()}


_DEFAULT_BUILD = object()


def resolve_values(system: ssp.System, parameter_sets=(), overrides=(), *, variables=None,
                   skip_unknown_components=False, strict_inputs=None, build_missing=_DEFAULT_BUILD, log=None,
                   fmu_dirs=None):
    """The `dualcrane.cosim.parameters.Resolution` of a system's values: the one reader, with
    the variable tables of its FMUs (`system_variables`: found beside the system, then in
    ``fmu_dirs``) unless ``variables`` are given.  Default ``fmu_dirs``: both flavours'
    build folders, the default flavour's first (their modelDescriptions have the same
    variables: whichever holds the FMUs serves); default ``build_missing``: the default
    flavour's `FmuBuilder` (None: build nothing)."""
    from dualcrane.cosim import parameters
    if variables is None:
        if fmu_dirs is None:
            fmu_dirs = [fmu_dir(DEFAULT_FLAVOR), fmu_dir("python")]
        if build_missing is _DEFAULT_BUILD:
            build_missing = FmuBuilder(DEFAULT_FLAVOR)
        variables = system_variables(system, fmu_dirs, build_missing=build_missing, log=log)
    return parameters.resolve(system, variables, parameter_sets, overrides, skip_unknown_components,
                              strict_inputs=strict_inputs)


def values_of(res) -> dict:
    """{component: {variable: value}} that the FMUs run with: every parameter's start value,
    then the resolved values (inputs only where a source gives them)."""
    out = {}
    for name, vs in res.variables.items():
        d = {n: v.start for n, v in vs.items() if v.causality == "parameter" and v.start is not None}
        d.update({n: v.value for n, v in res.values.get(name, {}).items()})
        out[name] = d
    return out


def collect_values(system: ssp.System, parameter_sets=(), overrides=(), *, variables=None,
                   skip_unknown_components=True) -> dict:
    """{component: {variable: value}} as the master applies them (SI; FMU start values for
    what no source gives), resolved by the reader both engines share
    (`dualcrane.cosim.parameters.resolve`, the FMUs' modelDescriptions as variable tables).
    A folder's files for components the system lacks are skipped by default, as this helper
    always did (a closed-loop run's folder read for the open loop's geometry)."""
    return values_of(resolve_values(system, parameter_sets, overrides, variables=variables,
                                    skip_unknown_components=skip_unknown_components))


#: the components the reference engine models and the FMU each must be
REFERENCE_COMPONENTS = {"ship": "ShipMotion.fmu", "luff1": "LuffActuator.fmu", "luff2": "LuffActuator.fmu",
                        "hoist1": "HoistActuator.fmu", "hoist2": "HoistActuator.fmu", "plant": "DualCranePlant.fmu",
                        "ik": "IKController.fmu"}
_SHIP = ("x", "x_dot", "x_ddot", "z", "z_dot", "z_ddot", "theta", "theta_dot", "theta_ddot")


def _ship_input(out: str) -> str:
    base, _, rest = out.partition("_")
    return f"{base}_s_{rest}" if rest else f"{base}_s"


def reference_topology(closed_loop: bool) -> list:
    """[(start element, start connector, end element, end connector)] of the system the
    reference engine models: the open loop (ship -> plant, actuators -> plant) or, closed,
    the ik_compensation wiring (ship, actuators, plant -> ik -> actuators)."""
    conns = [("ship", o, "plant", _ship_input(o)) for o in _SHIP]
    for i in (1, 2):
        conns += [(f"luff{i}", a, "plant", f"beta{i}{d}") for a, d in (("position", ""), ("rate", "_dot"),
                                                                       ("acceleration", "_ddot"))]
    for i in (1, 2):
        conns += [(f"hoist{i}", a, "plant", f"Lh{i}{d}") for a, d in (("position", ""), ("rate", "_dot"),
                                                                      ("acceleration", "_ddot"))]
    if closed_loop:
        conns += [("ship", o, "ik", _ship_input(o)) for o in _SHIP]
        for act, q in (("luff", "beta"), ("hoist", "Lh")):
            for i in (1, 2):
                conns += [(f"{act}{i}", "position", "ik", f"{q}{i}"), (f"{act}{i}", "rate", "ik", f"{q}{i}_dot")]
        conns += [("plant", v, "ik", v) for v in ("payload_x", "payload_x_dot", "payload_z", "payload_z_dot",
                                                  "payload_theta", "payload_theta_dot")]
        for act, q in (("luff", "beta"), ("hoist", "Lh")):
            for i in (1, 2):
                conns += [("ik", f"{q}{i}_dot_cmd", f"{act}{i}", "rate_command"),
                          ("ik", f"{q}{i}_ddot_cmd", f"{act}{i}", "rate_command_dot")]
    return conns


def check_reference_system(system: ssp.System) -> bool:
    """Refuse a system the reference engine does not model: other components or FMUs than
    `REFERENCE_COMPONENTS`, or connections that differ from `reference_topology` (the first
    differing or missing one is named with its file:line).  Returns True for the closed loop."""
    comps = system.components
    closed = "ik" in comps
    for name, comp in comps.items():
        want = REFERENCE_COMPONENTS.get(name)
        if want is None:
            raise RunError(f"{comp.origin}: component {name!r}: the reference engine models the components "
                           f"{', '.join(REFERENCE_COMPONENTS)} only; run this system with --engine fmpy")
        if Path(comp.source or "").name != want:
            raise RunError(f"{comp.origin}: component {name!r} is {Path(comp.source or '').name}, but the reference "
                           f"engine models {name} as dualcrane's {want}; run this system with --engine fmpy")
    for name in REFERENCE_COMPONENTS:
        if name not in comps and name != "ik":
            raise RunError(f"{system.path}: the system has no component {name!r}, which the reference engine models")
    expected = reference_topology(closed)
    want = set(expected)
    seen = set()
    for c in system.connections:
        a, b = (c.start_element, c.start_connector), (c.end_element, c.end_connector)
        key = a + b
        if key not in want and getattr(c, "unordered", False) and (b + a) in want:
            key = b + a
        if key not in want:
            raise RunError(f"{c.origin}: connection {a[0]}.{a[1]} -> {b[0]}.{b[1]} is not part of the "
                           f"{'closed' if closed else 'open'}-loop system the reference engine models "
                           "(run it with --engine fmpy)")
        if c.transformed or c.factor != 1.0 or c.offset != 0.0:
            raise RunError(f"{c.origin}: connection {a[0]}.{a[1]} -> {b[0]}.{b[1]} has an "
                           "ssc:LinearTransformation, which the reference engine does not model")
        ca, cb = comps[a[0]].connectors.get(a[1]), comps[b[0]].connectors.get(b[1])
        if ca is not None and cb is not None and ca.unit and cb.unit and ca.unit != cb.unit:
            raise RunError(f"{c.origin}: connection {a[0]}.{a[1]} ({ca.unit}) -> {b[0]}.{b[1]} ({cb.unit}) converts "
                           "units, which the reference engine does not model")
        seen.add(key)
    for key in expected:
        if key not in seen:
            raise RunError(f"{comps[key[2]].origin}: the system lacks the connection {key[0]}.{key[1]} -> "
                           f"{key[2]}.{key[3]} of the {'closed' if closed else 'open'}-loop system the reference "
                           "engine models (component of its end)")
    return closed


#: the rig is asymmetric when these differ between the cranes
ASYMMETRY = (("ds1", "ds2"), ("Lb1", "Lb2"), ("dp1", "dp2"))
LISTING_WARNING = ("the listing's row 3 of the IK is wrong for an asymmetric rig (docs/errata.md#e13); "
                   "use row3=derived")


def listing_warning(values: dict) -> str | None:
    """The warning for ik.row3 = listing on an asymmetric rig (ds1 != ds2, Lb1 != Lb2 or
    dp1 != dp2), or None."""
    ik = values.get("ik")
    if not ik or str(ik.get("row3", "")) != "listing":
        return None
    if any(a in ik and b in ik and float(ik[a]) != float(ik[b]) for a, b in ASYMMETRY):
        return LISTING_WARNING
    return None


#: the IK's W entries a schedule may change in the reference engine ('W_11' -> (0, 0))
W_ENTRIES = {f"W_{i + 1}{j + 1}": (i, j) for i in range(4) for j in range(4)}


def w_changes(W0, changes, step: float, start: float = 0.0) -> tuple:
    """``Scenario.W_changes`` ((t, 4x4 W), ...) of a schedule's changes of the ik's W_ij
    (`dualcrane.cosim.schedule.Change`s) from the weighting W0 before them: the staircase
    the FMU master sets (`schedule.staircase`), each time moved to the communication point
    where the master applies it (`schedule.grid_time`, the output grid t0 + k step), so both
    engines change W at the same instants.  A change of anything else is a RunError: the
    reference engine models only the IK's W as tunable."""
    import numpy as np

    from dualcrane.cosim import schedule
    W = np.array(W0, dtype=float)
    for c in changes:
        if c.instance != "ik" or c.variable not in W_ENTRIES:
            raise RunError(f"{c.where()}change of {c.name} at t = {c.time:g} s: the reference engine changes only the "
                           f"IK's W_11..W_44 during a run (run it with --engine fmpy)")
    steps = schedule.staircase(changes, lambda inst, var: W[W_ENTRIES[var]])
    out = []
    for s in steps:
        t = schedule.grid_time(s.time, start, step)
        W = W.copy()
        W[W_ENTRIES[s.variable]] = s.value
        if out and abs(out[-1][0] - t) <= schedule.TIME_TOL:
            out[-1] = (out[-1][0], W)
        else:
            out.append((t, W))
    return tuple(out)


def scenario_from_values(values: dict, stop_time: float, name: str = "custom", schedule=(), step: float = 0.01):
    """The Scenario the monolithic core runs for a system's parameter values; ``schedule``:
    the run's `dualcrane.cosim.schedule.Change`s (the ik's W_ij: ``W_changes`` on the grid of
    ``step``)."""
    import numpy as np

    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.plant import PlantParams
    from dualcrane.fmu.interface import motion_from_parameters
    from dualcrane.engine.scenario import Scenario
    plant = values.get("plant", {})
    gkeys = ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g")
    geom = CraneGeometry(**{k: float(plant[k]) for k in gkeys if k in plant})
    extra = {k: float(plant[k]) for k in ("c_x", "c_z", "c_theta", "Ib1", "Ib2", "cable_restitution") if k in plant}
    if "cable_model" in plant:
        extra["cable_model"] = str(plant["cable_model"])
    try:
        params = PlantParams(geom, **extra, ship_translation_frame=ship_translation_frame(values))
    except DualCraneError as exc:
        raise RunError(f"plant: {exc}") from exc
    try:
        motion = motion_from_parameters(values.get("ship", {}), n_slots=None)
    except DualCraneError as exc:
        raise RunError(f"ship: {exc}") from exc
    acts = [values.get(n, {}) for n in ("luff1", "luff2", "hoist1", "hoist2")]
    if "ik" not in values:
        for n, a in zip(("luff1", "luff2", "hoist1", "hoist2"), acts):
            for cmd in ("rate_command", "rate_command_dot"):
                if float(a.get(cmd, 0.0) or 0.0) != 0.0:
                    raise RunError(f"{n}.{cmd} = {a[cmd]!r}: the reference engine holds the actuators of the open "
                                   "loop (rate commands 0); run a moving actuator with --engine fmpy")
    if any("position0" not in a for a in acts):
        raise RunError("the reference engine needs position0 of luff1, luff2, hoist1 and hoist2")
    from dualcrane.fmu.interface import drives_from_values
    try:
        drives = drives_from_values(values)  # each channel's drive: bandwidth, damping, limits, fault
    except DualCraneError as exc:
        raise RunError(str(exc)) from exc
    kw = dict(name=name, plant=params, ship=motion, drives=drives, actuator_bandwidth=drives[0].bandwidth,
              actuator_damping=drives[0].damping, initial_crane=tuple(float(a["position0"]) for a in acts),
              duration=float(stop_time), control="off")
    if "ik" in values:
        ik = values["ik"]
        scheme = str(ik.get("W_scheme", "custom"))
        if scheme == "custom":
            W = np.array([[float(ik.get(f"W_{i}{j}", 1.0 if i == j else 0.0)) for j in range(1, 5)] for i in range(1, 5)])
        else:
            W = scheme
        kw.update(control="ik", W=W, payload_sensing=str(ik.get("payload_sensing", "measured")),
                  ik_row3=str(ik.get("row3", "derived")), x8_dot=float(ik.get("x8_dot_cmd", 0.0)),
                  z8_dot=float(ik.get("z8_dot_cmd", 0.0)))
        limits = ("rate_limit_beta1", "rate_limit_beta2", "rate_limit_Lh1", "rate_limit_Lh2")
        if any(n in ik for n in limits):  # a controller that knows its drives' rate limits (#15)
            kw["ik_rate_limits"] = tuple(float(ik.get(n, 0.0)) for n in limits)
    if schedule:
        if "ik" not in values or isinstance(kw["W"], str):
            c = schedule[0]
            raise RunError(f"{c.where()}change of {c.name} at t = {c.time:g} s: the reference engine reweights only an "
                           "IK with W_scheme = custom")
        kw["W_changes"] = w_changes(kw["W"], schedule, step)
    return Scenario(**kw)


def _annotation(case, parameter_sets, key):
    """A shipped run's dualcrane.scenario annotation: from its run folder (the last folder of
    the scenario's own; shared folders carry none)."""
    if case.scenario and parameter_sets:
        from dualcrane.cosim.ssp_package import parameter_set_info
        for folder in reversed([Path(p) for p in parameter_sets if Path(p).is_dir()]):
            for f in sorted(folder.glob("*.ssv")):
                value = parameter_set_info(f).get(key)
                if value is not None:
                    return value
    return None


def step_size(case, system: ssp.System, parameter_sets) -> float:
    """The communication / output step: --step, else the shipped run's own (its parameter
    set's annotation: 0.01 s for the full-scale runs, 0.01 sqrt(1/32) s for the lab model),
    else the system's (DefaultExperiment, osp:FixedStepAlgorithm baseStepSize), else 0.01 s."""
    if case.step is not None:
        return float(case.step)
    step = _annotation(case, parameter_sets, "stepSize")
    if step is None:
        step = system.step
    return float(step) if step is not None else 0.01


def flag(name: str, value) -> bool:
    """A Boolean parameter as the master gives it to the FMU (`errors.parse_boolean`; --set
    gives strings); anything else is an error naming the parameter."""
    try:
        return parse_boolean(value)
    except ValueError:
        raise RunError(f"parameter '{name}' = {value!r} is invalid: must be true or false") from None


def stop_time(case, system: ssp.System, parameter_sets) -> float:
    """The run's duration: --stop-time, else the shipped run's own (its parameter set's
    dualcrane.engine.scenario annotation: 1000 s for Table 2, 100 s for Table 4), else the
    system's DefaultExperiment, else 100 s."""
    if case.stop_time is not None:
        return float(case.stop_time)
    stop = _annotation(case, parameter_sets, "stopTime")
    if stop is not None:
        return float(stop)
    return float(system.stop_time or 100.0)


def motion_base(ship_values: dict):
    """(MotionBase, limit mode) of the ship component's parameters, or None with hexapod
    off; a bad parameter is a RunError naming it (as the FMU refuses it at initialization)."""
    from dualcrane.core import hexapod
    if not flag("hexapod", ship_values.get("hexapod", False)):
        return None
    try:
        return hexapod.from_parameters(ship_values)
    except DualCraneError as exc:
        raise RunError(f"ship: invalid motion-base parameters: {exc}") from exc


def _until_record_end(sc):
    """A recorded motion that ends before the run: run up to the last communication point
    inside the record and return the error the FMU raises at the next one (the FMU engine
    keeps the rows up to there; the adaptive reference would otherwise probe past the end
    and stop before its first row)."""
    from dualcrane.core.motion.recorded import RecordEndError
    full = getattr(sc.ship, "full_scale", None)
    end = getattr(full, "end", None)
    if end is None:
        return sc, None
    lam = getattr(sc.ship, "lam", 1.0)
    end_model = end * math.sqrt(lam)
    n = int(math.floor(end_model / sc.output_step + 1e-9))
    if n * sc.output_step >= sc.duration - 1e-12:
        return sc, None
    t_next = (n + 1) * sc.output_step
    return sc.with_(duration=n * sc.output_step), RecordEndError(full.source, t_next / math.sqrt(lam), end,
                                                                 model_time=t_next)


def ship_extras(res, motion, base) -> None:
    """Add the ShipMotion FMU's other outputs to a reference result, computed from the same
    motion: ``ship.elevation``, the legs' strokes, rates and accelerations and
    ``ship.hexapod_limit_exceeded`` (zeros with ``base`` None: hexapod off, as the FMU).  In
    limit mode 'error' a violation cuts the rows at its time (as the FMU stops the
    co-simulation there) and becomes ``res.error``, unless the run already stopped earlier."""
    import numpy as np

    from dualcrane.core import hexapod
    t = np.asarray(res.columns["time"], dtype=float)
    res.columns["ship.elevation"] = np.array([motion.elevation(x) for x in t]) if hasattr(motion, "elevation") \
        else np.zeros_like(t)
    if base is None or t.size == 0:
        for q in ("stroke", "rate", "acceleration"):
            for i in range(6):
                res.columns[f"ship.leg_{q}_{i + 1}"] = np.zeros_like(t)
        res.columns["ship.hexapod_limit_exceeded"] = np.zeros_like(t)
        return
    base, mode = base
    traj = hexapod.trajectory(motion, t, base.geometry)
    for q, arr in (("stroke", traj.legs.stroke), ("rate", traj.legs.rate), ("acceleration", traj.legs.acceleration)):
        for i in range(6):
            res.columns[f"ship.leg_{q}_{i + 1}"] = arr[:, i]
    if mode == "off":
        res.columns["ship.hexapod_limit_exceeded"] = np.zeros_like(t)
        return
    report = hexapod.check_limits(traj, base.limits, raise_error=False)
    flags = np.zeros(t.size, dtype=bool)
    for f in list(report.legs.values()) + list(report.pose.values()):
        flags |= f if f.ndim == 1 else np.any(f, axis=1)
    res.columns["ship.hexapod_limit_exceeded"] = flags.astype(float)
    if mode == "error" and report.violations:
        first = report.violations[0]
        if res.error is None or first.time < getattr(res.error, "time", math.inf):
            keep = t < first.time
            res.columns = {k: np.asarray(v)[keep] for k, v in res.columns.items()}
            res.error = first


def ship_translation_frame(values: dict) -> str:
    """The plant's protocol option ship_translation_frame as the parameters give it
    ("inertial" when not set; `dualcrane.core.plant.PlantParams`); an unknown value is a
    RunError naming the parameter, as the FMU refuses it at initialization."""
    from dualcrane.core.plant import SHIP_TRANSLATION_FRAMES
    value = values.get("plant", {}).get("ship_translation_frame", SHIP_TRANSLATION_FRAMES[0])
    if value not in SHIP_TRANSLATION_FRAMES:
        raise RunError(f"parameter 'plant.ship_translation_frame' = {value!r} is invalid: must be "
                       + " or ".join(repr(f) for f in SHIP_TRANSLATION_FRAMES))
    return value


def _geometry_for_metrics(values):
    from dualcrane.core.geometry import CraneGeometry
    plant = values.get("plant", {})
    g = CraneGeometry(**{k: float(plant[k]) for k in ("Lb1", "Lb2", "dp1", "dp2") if k in plant})
    return g.Lb1, g.Lb2, g.payload_length


def run_one(case, progress=None, log=None, schedule=None, **master_options):
    """Run a `dualcrane.experiments.request.RunRequest`; returns (result, metrics).  result.columns use the
    'instance.variable' headers of `dualcrane.core.results` for both engines.  master_options go to
    `dualcrane.cosim.master.simulate_system` (fmpy engine: output, keep, max_steps, end).  schedule:
    `dualcrane.cosim.schedule.Change`s (``--at``; default the request's ``schedule``) on top of
    those the parameter files give; both engines apply them (the reference: the IK's W only).
    The request's ``flavor`` picks the build folder of dualcrane's FMUs (`fmu_dir`; built if
    one is missing: `FmuBuilder`) unless ``fmu_dirs`` are given; a system's own FMUs beside
    it are used whatever the flavour.  ``result.info`` says ``flavor`` and ``fmu_dirs``."""
    extra = tuple(schedule if schedule is not None else (getattr(case, "schedule", None) or ()))
    flavor = check_flavor(getattr(case, "flavor", DEFAULT_FLAVOR))
    given = master_options.pop("fmu_dirs", None)
    if not given:
        refresh_stale_fmus(flavor, log)  # the default build folder only
    fmu_dirs = [Path(d) for d in (given or [fmu_dir(flavor)])]
    builder = FmuBuilder(flavor)
    from dualcrane.core.results import FROM_CSV, TO_CSV
    from dualcrane.core.metrics import MetricSums, all_metrics
    overrides = list(case.overrides)
    sums = None  # MetricSums of a run that keeps no series
    system_dir, parameter_sets, own_sets = request_sets(case)
    system = ssp.load_system(system_dir)
    stop = stop_time(case, system, own_sets)
    step = step_size(case, system, own_sets)
    if log is not None:
        log(f"to t = {stop:g} s, step {step:.6g} s")
    # the one reader, for both engines: what the FMU engine refuses, the reference refuses too
    resolution = resolve_values(system, parameter_sets, overrides, skip_unknown_components=bool(case.scenario),
                                build_missing=builder, log=log, fmu_dirs=fmu_dirs)
    values = values_of(resolution)
    notes = list(resolution.notes)
    warning = listing_warning(values)
    if warning:
        notes.append(warning)
    if log is not None:
        for note in notes:
            log(note)
    frame = ship_translation_frame(values)
    if log is not None and frame != "inertial":
        log(f"plant.ship_translation_frame = {frame}: the dissertation's convention (docs/errata.md#e24), not the "
            "physically consistent one; J_L+theta of the dissertation's payload position")
    Lb1, Lb2, Lp = _geometry_for_metrics(values)
    from dualcrane.cosim import schedule as _schedule
    # the schedule (issue 15): the parameter files' dualcrane.schedule annotations, then --at;
    # checked against the FMUs' variables for both engines (the master checks again)
    changes = _schedule.from_files(resolution) + list(extra)
    _schedule.check_variables(changes, resolution.variables)
    if case.engine == "reference":
        from dualcrane.engine.reference import simulate
        check_reference_system(system)
        sc = scenario_from_values(values, stop, case.scenario or system.name, schedule=changes,
                                  step=step).with_(output_step=step)
        base = motion_base(values.get("ship", {}))  # bad motion-base parameters: refused before the run
        sc, record_end = _until_record_end(sc)
        res = simulate(sc, progress=(lambda t, T: progress(t, T)) if progress else None)
        res.columns = {TO_CSV.get(k, k): v for k, v in res.columns.items()}
        if record_end is not None and res.error is None:
            res.error = record_end
        ship_extras(res, sc.ship, base)
    elif case.engine == "fmpy":
        from dualcrane.cosim.master import simulate_system
        # the metrics summed on line as the rows are written: a run that keeps only some
        # columns in memory (keep=(): none, #12) still has them, bit for bit
        if getattr(case, "max_steps", None) is not None:  # refused before the first step
            master_options.setdefault("max_steps", case.max_steps)
        if master_options.get("keep") is not None and "observe" not in master_options:
            sums = MetricSums(Lb1, Lb2, Lp, frame)
            master_options["observe"] = sums.observer(FROM_CSV)
        res = simulate_system(system_dir, parameter_sets=parameter_sets, overrides=overrides,
                              stop_time=stop, step=step, algorithm=case.algorithm, progress=progress, log=log,
                              record=getattr(case, "record", None),
                              skip_unknown_components=bool(case.scenario), build_missing=builder,
                              schedule=extra, fmu_dirs=fmu_dirs, **master_options)
    else:
        raise RunError(f"engine {case.engine!r} is not 'fmpy' or 'reference'")
    res.info["ship_translation_frame"] = frame  # recorded with the result, both engines
    if case.engine != "reference":
        res.info.update(flavor=flavor, fmu_dirs=[str(d) for d in fmu_dirs])
    rig = dict(resolution.rig) or {k: float(v) for k, v in values.get("plant", {}).items()
                                   if k in ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g")}
    res.info.update(stop_time=float(stop), step=float(step), system=str(system_dir),
                    parameter_sets=[str(p) for p in parameter_sets], rig=rig, parameter_notes=notes)
    # for the run record (#15 plots: the drives' limit bands, fault instants and W changes): the
    # values the FMUs ran with and the changes applied (files' schedules, then --at); not
    # info["schedule"], which the master fills with the steps it set
    res.info["values"] = values
    res.info["schedule_changes"] = [dataclasses.asdict(c) for c in changes]
    if resolution.pose is not None:
        res.info["pose"] = dict(resolution.pose)
    core = {FROM_CSV.get(k, k): v for k, v in res.columns.items()}
    try:
        if sums is not None:
            metrics = sums.result()
        else:
            metrics = (all_metrics(core, Lb1, Lb2, Lp, ship_translation_frame=frame)
                       if len(core.get("time", [])) > 1 else {})
    except KeyError:  # a --record selection without the signals the metrics need
        metrics = {}
    return res, metrics
