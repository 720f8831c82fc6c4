"""One run as a user asks for it: a shipped scenario or a system file with parameter sets,
on the FMU co-simulation (``engine="fmpy"``) or on the monolithic core
(``engine="reference"``), with metrics in SI units.

Shipped scenarios live in ``systems/<system>/parameters/<name>/<component>.ssv``; the
Table 4 runs in ``ik_compensation`` (control on), their control-off twin is the
``open_loop`` system with the same ship, actuator and plant parameters.
"""

from __future__ import annotations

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


def build_own_fmus(fmu_dir) -> None:
    """Build dualcrane's FMUs into ``fmu_dir`` (the master's hook for a missing FMU)."""
    from dualcrane.fmu.build import build_all
    build_all(Path(fmu_dir))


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


def collect_values(system: ssp.System, parameter_sets=(), overrides=()) -> dict:
    """{component: {variable: value}} as the master would apply them (SI, no FMUs needed)."""
    from dualcrane.cosim.master import parse_override
    values = {name: {} for name in system.components}
    replaced = {}
    extra = []
    for ps in parameter_sets:
        ps = Path(ps)
        if ps.is_dir():
            for f in sorted(ps.glob("*.ssv")):
                if f.stem in system.components:
                    replaced[f.stem] = ssp.read_ssv(f)
        else:
            for p in ssp.read_ssv(ps):
                inst, var = ssp.split_qualified(p.name, system.components)
                extra.append((inst, var, p))
    for name, comp in system.components.items():
        for p in replaced.get(name, comp.parameters):
            values[name][p.name] = _si(p)
    for p in system.parameters:
        inst, var = ssp.split_qualified(p.name, system.components)
        values[inst][var] = _si(p)
    for inst, var, p in extra:
        values[inst][var] = _si(p)
    for text in overrides:
        inst, var, raw = parse_override(text)
        if inst not in values:
            raise RunError(f"--set {text!r}: no instance {inst!r}")
        try:
            values[inst][var] = float(raw)
        except ValueError:
            values[inst][var] = raw
    return values


def _si(p: ssp.Parameter):
    if p.type == "Real" and p.unit:
        u = p.units.get(p.unit) or ssp.KNOWN_UNITS.get(p.unit)
        if u is not None:
            return u.factor * float(p.value) + u.offset
    return p.value


def scenario_from_values(values: dict, stop_time: float, name: str = "custom"):
    """The Scenario the monolithic core runs for a system's parameter values."""
    import numpy as np

    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.plant import PlantParams
    from dualcrane.fmu.interface import motion_from_parameters
    from dualcrane.engine.scenario import Scenario
    plant = values.get("plant", {})
    gkeys = ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g")
    geom = CraneGeometry(**{k: float(plant[k]) for k in gkeys if k in plant})
    params = PlantParams(geom, **{k: float(plant[k]) for k in ("c_x", "c_z", "c_theta", "Ib1", "Ib2") if k in plant},
                         ship_translation_frame=ship_translation_frame(values))
    try:
        motion = motion_from_parameters(values.get("ship", {}), n_slots=None)
    except DualCraneError as exc:
        raise RunError(f"ship: {exc}") from exc
    acts = [values.get(n, {}) for n in ("luff1", "luff2", "hoist1", "hoist2")]
    if any("position0" not in a for a in acts):
        raise RunError("the reference engine needs position0 of luff1, luff2, hoist1 and hoist2")
    bw = {float(a.get("bandwidth", 500.0)) for a in acts}
    dz = {float(a.get("damping", 1.0)) for a in acts}
    if len(bw) > 1 or len(dz) > 1:
        raise RunError("the reference engine models one bandwidth and damping for all four actuators; "
                       f"the parameters give bandwidths {sorted(bw)} and dampings {sorted(dz)}")
    kw = dict(name=name, plant=params, ship=motion, actuator_bandwidth=bw.pop(), actuator_damping=dz.pop(),
              initial_crane=tuple(float(a["position0"]) for a in acts), duration=float(stop_time),
              control="off")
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
    return Scenario(**kw)


def _annotation(case, parameter_sets, key):
    if case.scenario and parameter_sets:
        from dualcrane.cosim.ssp_package import parameter_set_info
        files = sorted(Path(parameter_sets[0]).glob("*.ssv"))
        return parameter_set_info(files[0]).get(key) if files else None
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


def run_one(case, progress=None, log=None, **master_options):
    """Run a `dualcrane.experiments.request.RunRequest`; returns (result, metrics).  result.columns use the
    'instance.variable' headers of `dualcrane.core.results` for both engines.  master_options go to
    `dualcrane.cosim.master.simulate_system` (fmpy engine: output, keep, max_steps, end)."""
    from dualcrane.core.results import FROM_CSV, TO_CSV
    from dualcrane.core.metrics import all_metrics
    overrides = list(case.overrides)
    if case.scenario:
        system_dir, pdir = resolve(case.scenario, case.control)
        parameter_sets = [pdir] + list(case.parameters)
        system = ssp.load_system(system_dir)
    else:
        if not case.system:
            raise RunError("give a scenario name or a system")
        system_dir, parameter_sets = Path(case.system), list(case.parameters)
        system = ssp.load_system(system_dir)
    stop = stop_time(case, system, parameter_sets)
    step = step_size(case, system, parameter_sets)
    if log is not None:
        log(f"{stop:g} s simulated, step {step:.6g} s")
    values = collect_values(system, parameter_sets, overrides)
    frame = ship_translation_frame(values)
    if log is not None and frame != "inertial":
        log(f"plant.ship_translation_frame = {frame}: the dissertation's convention (ERRATA.md), not the "
            "physically consistent one; J_L+theta of the dissertation's payload position")
    Lb1, Lb2, Lp = _geometry_for_metrics(values)
    if case.engine == "reference":
        from dualcrane.engine.reference import simulate
        sc = scenario_from_values(values, stop, case.scenario or system.name).with_(output_step=step)
        base = motion_base(values.get("ship", {}))  # bad motion-base parameters: refused before the run
        sc, record_end = _until_record_end(sc)
        res = simulate(sc, progress=(lambda t, T: progress(t, T)) if progress else None)
        res.columns = {TO_CSV.get(k, k): v for k, v in res.columns.items()}
        if record_end is not None and res.error is None:
            res.error = record_end
        ship_extras(res, sc.ship, base)
    elif case.engine == "fmpy":
        from dualcrane.cosim.master import simulate_system
        res = simulate_system(system_dir, parameter_sets=parameter_sets, overrides=overrides,
                              stop_time=stop, step=step, algorithm=case.algorithm, progress=progress, log=log,
                              record=getattr(case, "record", None),
                              skip_unknown_components=bool(case.scenario), build_missing=build_own_fmus,
                              **master_options)
    else:
        raise RunError(f"engine {case.engine!r} is not 'fmpy' or 'reference'")
    res.info["ship_translation_frame"] = frame  # recorded with the result, both engines
    core = {FROM_CSV.get(k, k): v for k, v in res.columns.items()}
    try:
        metrics = (all_metrics(core, Lb1, Lb2, Lp, ship_translation_frame=frame)
                   if len(core.get("time", [])) > 1 else {})
    except KeyError:  # a --record selection without the signals the metrics need
        metrics = {}
    return res, metrics
