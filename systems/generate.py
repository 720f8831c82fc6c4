#!/usr/bin/env python3
"""Generate the SSP 1.0 system files under ``systems/`` from the one table of scenario
definitions (``dualcrane.experiments.paper.run_scenario`` / ``table2_scenario`` /
``default_scenario`` / ``asym_scenario``, ``dualcrane.experiments.labmodel.lab_scenario``).

    python systems/generate.py           # (re)write every generated file
    python systems/generate.py --check   # exit 1 and list the files that differ
    python systems/generate.py --root D  # write into another folder (to compare)

What it writes, the factored source form of systems/README.md:

* ``<system>/SystemStructure.ssd``: one flat system, explicit connectors on every
  component (every input and output of its FMU, every parameter a file binds and the
  values the pose gives), connections output -> input, component-level bindings shared
  files first (``parameters/rig.ssv`` first wherever the FMU has the rig), then the
  default run's own file; a system-level ``dualcrane.pose`` annotation naming the default
  run's ``pose.ssv``; DefaultExperiment with stopTime and libcosim's
  ``osp:FixedStepAlgorithm`` step;
* ``<system>/parameters/<stem>.ssv``: the shared files (SHARED_FILES), the default run's
  values, ParameterSet named after the stem;
* ``<system>/parameters/<run>/<stem>.ssv``: each run's own files (RUN_FILES: ship, ik,
  pose) and its copy of a shared file where its values differ, named after the run, with
  a ``dualcrane.scenario`` annotation (stop time, step); plain variable names, ``unit=``
  on every Real, repr floats (exact round trip);
* ``<system>/README.md``: the FMU table, the connection list and the files.

The FMU interfaces (names, causalities, types, units) are read from the adapters under
``fmus/`` (instantiated in a subprocess, nothing is built), so the connectors always list
what the FMUs really have: regenerate after changing an FMU's variables.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SRC = ROOT / "src"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

import numpy as np  # noqa: E402

from dualcrane.experiments import labmodel

from dualcrane.fmu import interface as motion

from dualcrane.experiments import paper  # noqa: E402
from dualcrane.experiments import paper_data as pd  # noqa: E402
from dualcrane.cosim import schedule, ssp_package  # noqa: E402
from dualcrane.cosim.parameters import POSE, RIG  # noqa: E402
from dualcrane.cosim.ssp import NS  # noqa: E402
from dualcrane.fmu.runtime import UNITS  # noqa: E402

GENERATION_TOOL = "dualcrane systems/generate.py"
#: ssc:Annotation type of the run information in every generated .ssv
SCENARIO_ANNOTATION = "dualcrane.scenario"
#: ssc:Annotation type of the SSD's pointer to the default run's pose.ssv
POSE_ANNOTATION = "dualcrane.pose"
#: ShipMotion.fmu has three sinusoid slots per degree of freedom
SHIP_SLOTS = 3
BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

#: instance -> (model = FMU file stem, role)
COMPONENTS = {
    "ship": ("ShipMotion", "prescribed ship motion: surge, heave, pitch sinusoids with a quintic ramp-in"),
    "ik": ("IKController", "inverse-kinematic compensator: actuator rate commands and their time derivatives"),
    "luff1": ("LuffActuator", "luff drive of crane 1: jib angle beta1 follows its rate command"),
    "luff2": ("LuffActuator", "luff drive of crane 2: jib angle beta2"),
    "hoist1": ("HoistActuator", "hoist drive of crane 1: cable length Lh1 follows its rate command"),
    "hoist2": ("HoistActuator", "hoist drive of crane 2: cable length Lh2"),
    "plant": ("DualCranePlant", "payload on two inextensible cables from the two jib tips (inertial, z down)"),
}
ACTUATORS = (("luff1", "beta1"), ("luff2", "beta2"), ("hoist1", "Lh1"), ("hoist2", "Lh2"))
_SHIP_SIGNALS = [(f"{q}{d}", f"{p}_s{d}") for q, p in (("x", "x"), ("z", "z"), ("theta", "theta"))
                 for d in ("", "_dot", "_ddot")]

_PLANT_CONNECTIONS = (
    [("ship", o, "plant", i) for o, i in _SHIP_SIGNALS]
    + [(a, o, "plant", f"{q}{d}") for a, q in ACTUATORS
       for o, d in (("position", ""), ("rate", "_dot"), ("acceleration", "_ddot"))]
)
_IK_CONNECTIONS = (
    [("ship", o, "ik", i) for o, i in _SHIP_SIGNALS]
    + [(a, o, "ik", f"{q}{d}") for a, q in ACTUATORS for o, d in (("position", ""), ("rate", "_dot"))]
    + [("plant", f"payload_{p}{d}", "ik", f"payload_{p}{d}") for p in ("x", "z", "theta") for d in ("", "_dot")]
    + [("ik", f"{q}_{d}_cmd", a, c) for a, q in ACTUATORS
       for d, c in (("dot", "rate_command"), ("ddot", "rate_command_dot"))]
)

SYSTEMS = {
    "open_loop": {
        "components": ("ship", "luff1", "luff2", "hoist1", "hoist2", "plant"),
        "connections": _PLANT_CONNECTIONS,
        "title": "open loop: the cranes hold still while the ship moves",
        "description": "dualcrane open loop: ship motion, four actuators holding their initial state "
                       "(rate commands unconnected, 0), payload plant",
    },
    "ik_compensation": {
        "components": ("ship", "ik", "luff1", "luff2", "hoist1", "hoist2", "plant"),
        "connections": _PLANT_CONNECTIONS + _IK_CONNECTIONS,
        "title": "closed loop: inverse-kinematic motion compensation",
        "description": "dualcrane closed loop: ship motion, IK motion compensator, four actuators "
                       "(first-order hold of the commands), payload plant",
    },
    "lab_model": {
        "components": ("ship", "ik", "luff1", "luff2", "hoist1", "hoist2", "plant"),
        "connections": _PLANT_CONNECTIONS + _IK_CONNECTIONS,
        "title": "the 1/32 scale model of Chapter VII on its hexapod motion base",
        "description": "dualcrane 1/32 laboratory model (Chapter VII): full-scale ship motion Froude-scaled by the "
                       "ship component (froude_scale = 1/32), which also computes the hexapod leg strokes; IK "
                       "motion compensator, four actuators and payload plant at model scale",
    },
}
#: the shared files of a system (parameters/<stem>.ssv, run-independent) and the run's own
#: files (parameters/<run>/<stem>.ssv): stem -> the components it is bound to, in binding
#: order (shared first).  `pose` is bound to no FMU: the master configures from it.
SHARED_FILES = {
    "open_loop": {"rig": ("plant",), "plant": ("plant",), "drives": ("luff1", "luff2", "hoist1", "hoist2"),
                  "luff_commands": ("luff1", "luff2"), "hoist_commands": ("hoist1", "hoist2")},
    "ik_compensation": {"rig": ("ik", "plant"), "plant": ("plant",), "drives": ("luff1", "luff2", "hoist1", "hoist2")},
    "lab_model": {"rig": ("ik", "plant"), "plant": ("plant",), "drives": ("luff1", "luff2", "hoist1", "hoist2")},
}
#: a run's own file for one component, written only where the run has values for it: a
#: drive's limits and fault (issue 15: the fault runs' luff1.ssv, the limits runs' four
#: files; a rate limit has the channel's unit, so it cannot go into the shared drives.ssv)
#: go on top of the drive's bindings
RUN_COMPONENT_FILES = {"open_loop": {},
                       "ik_compensation": {"luff1": ("luff1",), "luff2": ("luff2",), "hoist1": ("hoist1",),
                                           "hoist2": ("hoist2",)},
                       "lab_model": {}}
RUN_FILES = {"open_loop": {"ship": ("ship",), "pose": ()},
             "ik_compensation": {"ship": ("ship",), "ik": ("ik",), "pose": ()},
             "lab_model": {"ship": ("ship",), "ik": ("ik",), "pose": ()}}
#: what the master derives from the pose (RIG_SPEC rule 6); connectors are declared for them,
#: since the flattened archives for other hosts bind them
DERIVED = {"luff1": ("position0",), "luff2": ("position0",), "hoist1": ("position0",), "hoist2": ("position0",),
           "plant": ("payload_x0", "payload_z0", "payload_theta0")}
#: the reasons written into the description of an ik.ssv that binds the listing's row 3
LISTING_REASON = ("row3 = listing (the Appendix D listing's J55/J56, docs/errata.md#e13) because this set "
                  "reproduces the dissertation's table; it is right only for a symmetric rig and pose -- "
                  "every other set binds the derived row, the default")


# --------------------------------------------------------------------------------------
# the parameter sets: Scenario -> {file stem: [(name, value)]}
# --------------------------------------------------------------------------------------
def parameter_sets() -> dict:
    """{system: {set name: Scenario}} in a fixed order; the first is the system's default."""
    off = paper.default_scenario(control="off")
    open_loop = {off.name: off}
    for row in pd.TABLE2:
        sc = paper.table2_scenario(row[0], row[1])
        open_loop[sc.name] = sc
    ik = {paper.DEFAULT_NAME: paper.default_scenario()}
    for name in pd.TABLE4:
        ik[name] = paper.run_scenario(name)
    for sc in sea_scenarios():
        ik[sc.name] = sc
    ik[paper.ASYM_NAME] = paper.asym_scenario()
    for reweight in (False, True):  # issue 15: a stuck luff drive, without and with reweighting on line
        sc = paper.fault_scenario(reweight)
        ik[sc.name] = sc
    for aware in (True, False):  # issue 15: rate limits told to the IK, and told only to the drives
        sc = paper.limits_scenario(aware)
        ik[sc.name] = sc
    lab = {case: labmodel.lab_scenario(case) for case in labmodel.CASES}
    return {"open_loop": open_loop, "ik_compensation": ik, "lab_model": lab}


def sea_scenarios() -> list:
    """Example irregular-sea sets: the default run's rig and controller (the derived row 3 of
    the Jacobian, since a sea is not symmetric) in a JONSWAP sea through the shipped box-barge
    RAOs; the uncontrolled twin is `dualcrane run --scenario <set> --control off`."""
    out = []
    for hs, tp in ((2.0, 10.0),):
        ship = motion.motion_from_parameters({"motion_source": "seaway", "spectrum": "jonswap", "Hs": hs, "Tp": tp,
                                              "gamma": 3.3, "seed": 1, "n_components": 200, "ramp_time": 5.0})
        out.append(paper.default_scenario().with_(
            name=f"Sea_JONSWAP_Hs{hs:g}_Tp{tp:g}", ship=ship,
            description=f"Run37 rig and W in a JONSWAP sea, Hs {hs:g} m, Tp {tp:g} s, gamma 3.3, seed 1, "
                        "box-barge example RAOs"))
    return out


def rig_parameters(sc):
    g = sc.geom
    return [(n, float(getattr(g, n))) for n in RIG]


def ship_parameters(sc):
    """The ship's sinusoid slots; a lab-model set gives the full-scale motion with its
    Froude scale (the FMU scales it, so one motion drives either scale) and turns on the
    motion-base legs."""
    if sc.name in labmodel.CASES:
        full = labmodel.full_scale_scenario(sc.name)
        return motion.parameters_of(full.ship, labmodel.LAMBDA, SHIP_SLOTS) + [("hexapod", True),
                                                                              ("hexapod_limits", "error")]
    if isinstance(sc.ship, motion.PrescribedMotion):
        return list(sc.ship.parameters)
    return motion.parameters_of(sc.ship, 1.0, SHIP_SLOTS)


def drives_parameters(sc):
    return [("bandwidth", float(sc.actuator_bandwidth)), ("damping", float(sc.actuator_damping))]


def commands_parameters(sc):
    """The open loop's actuator inputs, unconnected: explicit zeros (the cranes hold still)."""
    return [("rate_command", 0.0), ("rate_command_dot", 0.0)]


def plant_parameters(sc):
    p = sc.plant
    out = [(n, float(getattr(p, n))) for n in ("c_x", "c_z", "c_theta", "Ib1", "Ib2")] + \
        [("start_in_equilibrium", True)]
    # Bound only where it is not the FMU's default "inertial": the Table 4 sets whose run
    # has pitch together with surge or heave (paper.run_scenario), because the dissertation's
    # J_L+theta of those runs reproduces only under its own convention, "ship" (docs/errata.md,
    # issue #16).  Every other set -- Table 2, the single-axis runs, Default (the default
    # `dualcrane run`), the sea state, the lab model -- stays physically consistent.
    if p.ship_translation_frame != "inertial":
        out.append(("ship_translation_frame", p.ship_translation_frame))
    return out


def pose_parameters(sc):
    """height (m above the jib hinges), theta_p, rho_I1 (rad) and rho_I2 where the run fixes
    it (else the master takes the static equilibrium, Eq. IV.1, as the Scenario does)."""
    if sc.initial_crane is not None:
        raise ValueError(f"{sc.name}: a run with initial_crane has no pose")
    out = [("height", float(sc.height)), ("theta_p", float(sc.theta_p0)), ("rho_I1", float(sc.rho_I))]
    if sc.rho_I2 is not None:
        out.append(("rho_I2", float(sc.rho_I2)))
    return out


def ik_parameters(sc):
    if sc.control != "ik":
        raise ValueError(f"{sc.name}: control={sc.control!r}, the ik component needs an 'ik' scenario")
    if isinstance(sc.W, str) and sc.W == "dynamic_power":
        raise ValueError(f"{sc.name}: W = dynamic_power is not supported by IKController.fmu")
    W = np.asarray(sc.weighting(), dtype=float)
    out = []
    for i in range(4):
        for j in range(4):
            if i == j or W[i, j] != 0.0:
                out.append((f"W_{i + 1}{j + 1}", float(W[i, j])))
    out += [("W_scheme", "custom"), ("payload_sensing", sc.payload_sensing), ("row3", sc.ik_row3),
            ("predict_outputs", True),
            # operator commands: inputs left unconnected, so given explicitly (0: hold the payload still)
            ("x8_dot_cmd", float(sc.x8_dot)), ("z8_dot_cmd", float(sc.z8_dot))]
    if sc.ik_rate_limits is not None:  # the drives' rate limits the IK knows (issue 15; 0 = none)
        out += [(f"rate_limit_{q}", float(r)) for q, r in zip(("beta1", "beta2", "Lh1", "Lh2"), sc.ik_rate_limits)]
    return out


def drive_parameters(sc, index):
    """A drive's fault and limits (issue 15) where the run has any, as parameters of its
    actuator FMU: what differs from the FMU's defaults (`dualcrane.core.actuators.Drive`),
    position_min/max whenever position_limits is on; [] (no file) otherwise."""
    from dualcrane.core.actuators import Drive
    if sc.drives is None:
        return []
    d, d0 = sc.drives[index], Drive()
    out = []
    if d.fault_mode != "none":
        out += [("fault_mode", d.fault_mode), ("fault_time", float(d.fault_time))]
        if d.fault_mode != "stuck":
            out.append(("fault_factor", float(d.fault_factor)))
    for name in ("rate_limit", "acceleration_limit"):
        if getattr(d, name) != getattr(d0, name):
            out.append((name, float(getattr(d, name))))
    if d.position_limits:
        out += [("position_limits", True), ("position_min", float(d.position_min)),
                ("position_max", float(d.position_max))]
    if d.position_limit_time != d0.position_limit_time:
        out.append(("position_limit_time", float(d.position_limit_time)))
    # the shared drives.ssv (or the run's copy) gives bandwidth and damping
    if (d.bandwidth, d.damping) != (float(sc.actuator_bandwidth), float(sc.actuator_damping)):
        raise ValueError(f"{sc.name}: drive {index + 1} has its own bandwidth/damping; drives.ssv binds one for all")
    return out


FILE_PARAMETERS = {"luff1": lambda sc: drive_parameters(sc, 0), "luff2": lambda sc: drive_parameters(sc, 1),
                   "hoist1": lambda sc: drive_parameters(sc, 2), "hoist2": lambda sc: drive_parameters(sc, 3),
                   "rig": rig_parameters, "plant": plant_parameters, "drives": drives_parameters,
                   "luff_commands": commands_parameters, "hoist_commands": commands_parameters, "ship": ship_parameters, "ik": ik_parameters,
                   "pose": pose_parameters}


def file_parameters(sc, stem):
    return FILE_PARAMETERS[stem](sc)


def system_files(system, sets) -> dict:
    """{path below <system>/parameters/: (set name, stem, Scenario)}: the shared files (the
    default run's values) and each run's own files, plus the run's copy of a shared file
    where its values differ (Run08A's drives, the ship-frame runs' plant, another rig)."""
    default_sc = next(iter(sets.values()))
    out = {}
    for stem in SHARED_FILES[system]:
        out[f"{stem}.ssv"] = (stem, stem, default_sc)
    for name, sc in sets.items():
        for stem in RUN_FILES[system]:
            out[f"{name}/{stem}.ssv"] = (name, stem, sc)
        for stem in SHARED_FILES[system]:
            if file_parameters(sc, stem) != file_parameters(default_sc, stem):
                out[f"{name}/{stem}.ssv"] = (name, stem, sc)
        for stem in RUN_COMPONENT_FILES[system]:
            if file_parameters(sc, stem):
                out[f"{name}/{stem}.ssv"] = (name, stem, sc)
    return out


def bindings(system, sets) -> dict:
    """{component: [binding source]} of the SSD: shared files first (RIG_SPEC order), then
    the default run's own file."""
    default_name = next(iter(sets))
    out = {c: [] for c in SYSTEMS[system]["components"]}
    for stem, comps in SHARED_FILES[system].items():
        for c in comps:
            out[c].append(f"parameters/{stem}.ssv")
    for stem, comps in RUN_FILES[system].items():
        for c in comps:
            out[c].append(f"parameters/{default_name}/{stem}.ssv")
    return out


def component_parameters(sc, component, system="ik_compensation"):
    """[(name, value)] the files bind to one component for a run (shared, then its own),
    the later overriding the earlier; the pose-derived values are not among them."""
    values = {}
    for files in (SHARED_FILES[system], RUN_FILES[system], RUN_COMPONENT_FILES[system]):
        for stem, comps in files.items():
            if component in comps:
                values.update(file_parameters(sc, stem))
    return list(values.items())


# --------------------------------------------------------------------------------------
# FMU interfaces from the adapters (subprocess: the adapters' module names must not enter
# this process, which may load the built FMUs later)
# --------------------------------------------------------------------------------------
_INTERFACE_CODE = r"""
import json, sys
from pythonfmu.builder import get_model_class
from dualcrane.fmu import build as fmubuild
from dualcrane.fmu import runtime as fmuvars
out = {}
for a in fmubuild.discover_adapters():
    sys.path.insert(0, str(a.parent))
    cls = get_model_class(a)
    meta = fmuvars.metadata(cls(instance_name="generate", resources=str(a.parent)))
    out[cls.__name__] = [{k: m[k] for k in ("name", "kind", "causality", "variability", "unit")}
                         for m in meta["variables"]]
print("INTERFACES " + json.dumps(out))
"""


def fmu_interfaces() -> dict:
    """{model: [{name, kind, causality, variability, unit}, ...]} in registration order."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PYTHONPATH"] = str(SRC)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    proc = subprocess.run([sys.executable, "-c", _INTERFACE_CODE], capture_output=True, text=True, env=env,
                          cwd=str(ROOT))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("INTERFACES ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"reading the FMU interfaces failed (rc={proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return json.loads(lines[-1].split(" ", 1)[1])


# --------------------------------------------------------------------------------------
# XML
# --------------------------------------------------------------------------------------
def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"non-finite parameter value {v!r}")
        return repr(v)
    return str(v)


def _kind(v) -> str:
    return "Boolean" if isinstance(v, bool) else "Real" if isinstance(v, float) else \
        "Integer" if isinstance(v, int) else "String"


def _units_xml(units, indent, container) -> list:
    if not units:
        return []
    pad = " " * indent
    lines = [f"{pad}<{container}>"]
    for name in sorted(units):
        base, _, _ = UNITS[name]
        attrs = "".join(f" {k}=\"{base[k]}\"" for k in BASE_ORDER if base.get(k))
        lines.append(f"{pad}  <ssc:Unit name={quoteattr(name)}><ssc:BaseUnit{attrs}/></ssc:Unit>")
    lines.append(f"{pad}</{container}>")
    return lines


def _variables(interfaces, component):
    return {v["name"]: v for v in interfaces[COMPONENTS[component][0]]}


def _typed(system, stem, params, interfaces):
    """[(name, type, value, unit)] of a file's parameters, checked against every FMU the file
    is bound to (name, type) with the FMU's unit."""
    comps = (SHARED_FILES[system].get(stem) or RUN_FILES[system].get(stem)
             or RUN_COMPONENT_FILES[system].get(stem))
    out = []
    for name, value in params:
        kind = _kind(value)
        if stem == "pose":
            out.append((name, kind, value, POSE[name][0]))
            continue
        unit = None
        for c in comps:
            variables = _variables(interfaces, c)
            if name not in variables:
                raise ValueError(f"{system}/{stem}.ssv: {COMPONENTS[c][0]} ({c}) has no variable {name!r}")
            if kind != variables[name]["kind"]:
                raise ValueError(f"{c}.{name}: {kind} value for a {variables[name]['kind']} variable")
            u = variables[name]["unit"] if kind == "Real" else None
            if unit is not None and u != unit:
                raise ValueError(f"{system}/{stem}.ssv: {name} has unit {unit!r} in one component, {u!r} in {c}: "
                                 "a shared file needs one unit")
            unit = u
        out.append((name, kind, value, unit))
    return out


def _drive_what(component, sc):
    """What a run's file for one drive holds (issue 15): its fault and / or limits."""
    names = {n for n, _ in drive_parameters(sc, ("luff1", "luff2", "hoist1", "hoist2").index(component))}
    parts = []
    if "fault_mode" in names:
        parts.append("fault (fault_mode from fault_time on, issue 15)")
    limits = [n for n in ("rate_limit", "acceleration_limit", "position_limits") if n in names]
    if limits:
        parts.append(f"limits ({', '.join(limits)}; issue 15)")
    return f"the {component} drive's {' and '.join(parts) or 'fault and limits (issue 15)'}, over its drives.ssv"


def _description(system, set_name, stem, sc, shared):
    comps = SHARED_FILES[system].get(stem) or RUN_FILES[system].get(stem) or RUN_COMPONENT_FILES[system].get(stem)
    bound = f"bound to {', '.join(comps)}" if comps else "bound to no FMU: the master configures the crane from it"
    what = {"rig": "the rig: jib hinges ds1/ds2, jib lengths Lb1/Lb2, payload arms dp1/dp2, mass mp, inertia Jp, g",
            "plant": "the plant's other values: damping, jib inertias, start in static equilibrium",
            "drives": "the actuators' bandwidth and damping",
            "luff_commands": "the luff drives' rate commands, unconnected in open loop: 0 (the jibs hold still)",
            "hoist_commands": "the hoist drives' rate commands, unconnected in open loop: 0 (the hoists hold still)",
            "ship": "the ship motion", "ik": "the IK controller: weighting, payload sensing, row 3, predicted outputs, "
                                           "operator commands 0",
            **{c: _drive_what(c, sc) for c in ("luff1", "luff2", "hoist1", "hoist2")},
            "pose": "the payload pose: height above the jib hinges (m), theta_p, rho_I1 (rad)"
                    + ("" if sc.rho_I2 is not None else ", rho_I2 from static equilibrium (Eq. IV.1)")}[stem]
    if shared:
        text = f"{what}; shared by every run of {system} that has no {stem}.ssv of its own ({bound})"
    else:
        text = f"{what} of {sc.description} ({bound})"
    if stem == "ik" and sc.ik_row3 == "listing":
        text += "; " + LISTING_REASON
    return text


def render_ssv(system, set_name, stem, sc, interfaces, shared=False) -> str:
    params = _typed(system, stem, file_parameters(sc, stem), interfaces)
    scenario = None if shared else {"name": sc.name, "component": stem, "control": sc.control,
                                    "startTime": 0.0, "stopTime": float(sc.duration),
                                    "stepSize": float(sc.output_step)}
    text = ssp_package.render_ssv(set_name, params, _description(system, set_name, stem, sc, shared), scenario,
                                  GENERATION_TOOL)
    changes = paper.SCHEDULES.get(sc.name) if stem == "ik" and not shared else None
    if changes:  # the run's parameter changes during the run (dualcrane.cosim.schedule)
        end = "  </ssv:Annotations>\n"
        assert text.count(end) == 1
        text = text.replace(end, schedule.render_annotation(changes) + "\n" + end)
    return text


def connectors(system, component, interfaces, bound) -> list:
    """(name, kind, type, unit) of every input and output of the component's FMU and of
    every parameter in ``bound`` (the names any of the system's parameter sets bind)."""
    out = []
    for v in interfaces[COMPONENTS[component][0]]:
        if v["causality"] in ("input", "output") or (v["causality"] == "parameter" and v["name"] in bound):
            out.append((v["name"], v["causality"], v["kind"], v["unit"]))
    missing = set(bound) - {n for n, *_ in out}
    if missing:
        raise ValueError(f"{system}.{component}: bound names without a variable: {sorted(missing)}")
    return out


def render_ssd(system, sets, interfaces) -> str:
    spec = SYSTEMS[system]
    default_name, default_sc = next(iter(sets.items()))
    bound = {c: set() for c in spec["components"]}
    for sc in sets.values():
        for c in spec["components"]:
            bound[c] |= {n for n, _ in component_parameters(sc, c, system)}
    for c, names in DERIVED.items():
        if c in bound:
            bound[c] |= set(names)
    binds = bindings(system, sets)
    units = set()
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription xmlns:ssd="{NS["ssd"]}" xmlns:ssc="{NS["ssc"]}"',
             f'    xmlns:osp="{NS["osp"]}"',
             f'    version="1.0" name="dualcrane_{system}" generationTool="{GENERATION_TOOL}">',
             f'  <ssd:System name="{system}" description={quoteattr(spec["description"])}>',
             "    <ssd:Elements>"]
    for c in spec["components"]:
        model, role = COMPONENTS[c]
        lines.append(f'      <ssd:Component name="{c}" type="application/x-fmu-sharedlibrary" '
                     f'source="resources/{model}.fmu" implementation="CoSimulation"')
        lines.append(f"          description={quoteattr(role)}>")
        lines.append("        <ssd:Connectors>")
        for name, kind, typ, unit in connectors(system, c, interfaces, bound[c]):
            t = f'<ssc:{typ} unit={quoteattr(unit)}/>' if typ == "Real" else f"<ssc:{typ}/>"
            if typ == "Real":
                units.add(unit)
            lines.append(f'          <ssd:Connector name={quoteattr(name)} kind="{kind}">{t}</ssd:Connector>')
        lines.append("        </ssd:Connectors>")
        lines.append("        <ssd:ParameterBindings>")
        for src in binds[c]:
            lines.append(f'          <ssd:ParameterBinding source="{src}"/>')
        lines.append("        </ssd:ParameterBindings>")
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    lines.append("    <ssd:Connections>")
    for se, sc_, ee, ec in spec["connections"]:
        lines.append(f'      <ssd:Connection startElement="{se}" startConnector="{sc_}" endElement="{ee}" '
                     f'endConnector="{ec}"/>')
    lines.append("    </ssd:Connections>")
    # the default run's pose (RIG_SPEC): read by our master and the reference engine, ignored
    # by other hosts (they get a flattened copy from `dualcrane ssp`, without it)
    lines += ["    <ssd:Annotations>",
              f'      <ssc:Annotation type="{POSE_ANNOTATION}">',
              f'        <dc:Pose xmlns:dc="{NS["dc"]}" source="parameters/{default_name}/pose.ssv"/>',
              "      </ssc:Annotation>",
              "    </ssd:Annotations>"]
    lines.append("  </ssd:System>")
    lines += _units_xml(units, 2, "ssd:Units")
    lines += [f'  <ssd:DefaultExperiment startTime="0.0" stopTime={quoteattr(_value(float(default_sc.duration)))}>',
              "    <ssd:Annotations>",
              '      <ssc:Annotation type="com.opensimulationplatform">',
              f'        <osp:Algorithm><osp:FixedStepAlgorithm '
              f'baseStepSize={quoteattr(_value(float(default_sc.output_step)))}/></osp:Algorithm>',
              "      </ssc:Annotation>",
              "    </ssd:Annotations>",
              "  </ssd:DefaultExperiment>",
              "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


#: the ik_compensation README's section on the drive-limits runs (issue 15); the numbers are
#: measured (tests/system/test_limits_scenario.py checks them under slow)
LIMITS_README = """### The drive-limits runs (issue 15)

`{a}` is `Default` with rate limits on all four drives: {luff:g} rad/s ({luff_deg:.2f} deg/s) on the luffs, \
{hoist:g} m/s on the hoists, about 90 % of the largest peak of each kind that `Default` needs (luff 0.107 / \
0.134 rad/s, hoist 3.58 / 4.22 m/s, cranes 1 / 2), so crane 2's drives need more than the limit for a few \
seconds of the 100 s and crane 1's never do. The limits are in each drive's own file (`luff1.ssv` ... \
`hoist2.ssv`: `rate_limit`, over `drives.ssv`) and in `ik.ssv` (`rate_limit_beta1` ... `rate_limit_Lh2`), so \
the IK scales its whole command vector by one factor k as soon as one command would exceed its limit (the \
direction is kept) and outputs k as `compensation_factor`. `{u}` has the same drives with an IK that does not \
know the limits: each drive clips its own command. `dualcrane run --scenario {a} --control on` writes \
`drives.png` with the limit bands; `--engine reference` gives the same numbers.

Measured (100 s, h = 0.01 s; the FMUs and the reference engine agree to the digits shown):

| run | J_L+theta (m) | X_max (m) | Z_max (m) | theta_max (deg) | IK scaling (k < 1) | min k | drives clipping |
| --- | --- | --- | --- | --- | --- | --- | --- |
| `Default` | 0.0438 | 0.161 | 0.0077 | 0.104 | never | 1 | never |
| `{a}` | 0.3916 | 1.376 | 0.0505 | 1.894 | 11.2 s | 0.862 | 0.50 s (luff2 0.32 s, hoist2 0.18 s) |
| `{u}` | 0.1871 | 0.522 | 0.1677 | 0.680 | never | 1 | 12.6 s (luff2 6.96 s, hoist2 5.65 s) |

What it shows: limits that bind on one crane for a few seconds cost 4 to 9 times the J_L+theta of the free \
run, because the part of the ship motion left uncompensated excites the payload's pendulum, which builds up \
over the run (payload x within 0.21 m over 0-20 s, 1.35 m over 80-100 s in `{a}`). Scaling the whole vector \
(the IK that knows) keeps the compensation consistent across the channels -- the vertical motion stays \
smaller (Z_max 0.05 against 0.17 m) and the drives get commands within their limits, clipping only where \
the first-order hold crosses a kink of k within a step -- but every channel gives up the share 1 - k, not \
only the one at its limit, so the horizontal swing and J_L+theta are larger than with the drives clipping \
alone. Lower limits make it worse: at 60 % of the peaks (0.08 rad/s, 2.5 m/s) the payload swings by 11 m \
and cable 1 goes slack at t = 85 s in the run with the IK that knows; at 80 % it swings by 6 m."""


def render_readme(system, sets) -> str:
    spec = SYSTEMS[system]
    default_name = next(iter(sets))
    L = [f"# `{system}` — {spec['title']}", "",
         "Generated by `systems/generate.py` (do not edit; run `python systems/generate.py`). "
         "Conventions: [`../README.md`](../README.md).", "",
         f"{spec['description']}.", "",
         "## Components", "",
         "| instance | FMU | role |", "| --- | --- | --- |"]
    for c in spec["components"]:
        model, role = COMPONENTS[c]
        L.append(f"| `{c}` | `resources/{model}.fmu` | {role} |")
    L += ["", "FMUs are not committed: the master takes them from `resources/` next to the .ssd, else from "
          "`build/fmus/` (building them if needed); `dualcrane.cosim.ssp_package.package_ssp` puts them into a "
          "self-contained `.ssp`.", "",
          "## Connections (output → input)", "",
          "| from | to |", "| --- | --- |"]
    for se, sc_, ee, ec in spec["connections"]:
        L.append(f"| `{se}.{sc_}` | `{ee}.{ec}` |")
    unconnected = {"open_loop": "The actuators' `rate_command` and `rate_command_dot` are not connected: "
                                "`parameters/luff_commands.ssv` and `parameters/hoist_commands.ssv` give them 0, so "
                                "the cranes hold their initial state.",
                   "ik_compensation": "The IK's operator commands `x8_dot_cmd`, `z8_dot_cmd` are not connected: "
                                      "every `ik.ssv` gives them 0 (hold the payload still).",
                   "lab_model": "The IK's operator commands `x8_dot_cmd`, `z8_dot_cmd` are not connected: "
                                "every `ik.ssv` gives them 0 (hold the payload still). The ship's motion-base outputs (`leg_stroke_k`, "
                                "`leg_rate_k`, `leg_acceleration_k`, `hexapod_limit_exceeded`) are not connected: "
                                "the master records them with the payload motion."}[system]
    shared = SHARED_FILES[system]
    files = system_files(system, sets)
    L += ["", unconnected, "", "## Parameter files", "",
          "The factored source form (`../README.md`): what every run shares is written once in `parameters/`, "
          "each run's folder `parameters/<set>/` holds only what the run changes. The SSD binds, per component, "
          "the shared files first, then the default run's own file; a run folder given to the master replaces "
          "every binding of the same file name. Other hosts get a flattened copy (`dualcrane ssp`).", "",
          "| file | bound to | what |", "| --- | --- | --- |"]
    for stem, comps in shared.items():
        L.append(f"| `parameters/{stem}.ssv` | {', '.join(f'`{c}`' for c in comps)} | "
                 f"{_description(system, stem, stem, next(iter(sets.values())), True).split(';')[0]} |")
    for stem, comps in RUN_FILES[system].items():
        L.append(f"| `parameters/<set>/{stem}.ssv` | {', '.join(f'`{c}`' for c in comps) or 'no FMU'} | "
                 f"{_description(system, '', stem, next(iter(sets.values())), True).split(';')[0]} |")
    extra = {}
    for rel in files:
        if "/" in rel and rel.split("/")[1][:-4] in shared:
            extra.setdefault(rel.split("/")[1], []).append(rel.split("/")[0])
    if extra:
        L += ["", "Runs with their own copy of a shared file (it replaces the shared one for that run): "
              + "; ".join(f"`{f}`: {', '.join(f'`{n}`' for n in names)}" for f, names in sorted(extra.items()))
              + "."]
    L += ["", "## Parameter sets", "",
          f"All files of a set are named `<set>`. `SystemStructure.ssd` binds **`{default_name}`** (the default "
          "scenario) and names its `pose.ssv` in a `dualcrane.pose` annotation; "
          "`dualcrane run --scenario <set>` or `--parameters parameters/<set>` selects another.", "",
          "| set | stop time (s) | description |", "| --- | --- | --- |"]
    for name, sc in sets.items():
        L.append(f"| `{name}` | {sc.duration:g} | {sc.description} |")
    if system == "lab_model":
        L += ["", "Each set is one Table 6 scenario (Chapter VII). The ship component gets the **full-scale** "
              "motion (1 m at 15 s, 5 deg at 12 s) and `froude_scale` = 1/32, so it outputs 31.25 mm at 2.65 s "
              "and 5 deg at 2.12 s; plant, IK and actuators get the Froude-scaled crane "
              "(`dualcrane.experiments.labmodel`, which states the assumed model dimensions). `hexapod` = true: the ship "
              "component also outputs the six leg strokes, rates and accelerations of the motion base "
              "(`dualcrane.core.hexapod`, assumed joint geometry) and stops the run with an error naming leg, time "
              "and value if an Appendix F limit is exceeded (`hexapod_limits`). The uncontrolled twin of a set "
              "is the `open_loop` system with this set's folder (`dualcrane run --scenario <set> --control off`); "
              "`dualcrane lab` runs all ten cases and compares them with Table 6. Note: `dualcrane run` "
              "prints J_L+theta with the lever dp1 + dp2 of Chapter III; Table 6's values (and `dualcrane lab`) "
              "need half of it (`dualcrane.experiments.labmodel.metric_lever`, evidence in validation/report_lab.md)."]
    if system == "ik_compensation":
        L += ["", LIMITS_README.format(a=paper.LIMITS_NAME, u=paper.LIMITS_UNAWARE_NAME,
                                       luff=paper.LIMITS_RATES[0], hoist=paper.LIMITS_RATES[2],
                                       luff_deg=math.degrees(paper.LIMITS_RATES[0]))]
    if system == "open_loop":
        L += ["", "The control-off variant of a closed-loop set is this system with the closed-loop system's "
              "shared folder and then the set's folder (`../ik_compensation/parameters/`, then "
              "`../ik_compensation/parameters/<run>/`; likewise for `../lab_model/`): its `ik.ssv` is not used, "
              "everything else is the same as for the controlled run."]
    return "\n".join(L) + "\n"


def generate(interfaces=None) -> dict:
    """{path relative to systems/: text} of every generated file."""
    interfaces = interfaces or fmu_interfaces()
    files = {}
    for system, sets in parameter_sets().items():
        files[f"{system}/SystemStructure.ssd"] = render_ssd(system, sets, interfaces)
        files[f"{system}/README.md"] = render_readme(system, sets)
        for rel, (set_name, stem, sc) in system_files(system, sets).items():
            files[f"{system}/parameters/{rel}"] = render_ssv(system, set_name, stem, sc, interfaces,
                                                             shared="/" not in rel)
    return files


def generated_paths(root: Path = HERE) -> set:
    """The files under systems/ that generate() owns (for stale-file detection)."""
    out = set()
    for system in SYSTEMS:
        d = root / system
        if not d.is_dir():
            continue
        for p in d.rglob("*"):
            if p.is_file() and (p.suffix in (".ssd", ".ssv") or p.name == "README.md"):
                out.add(p.relative_to(root).as_posix())
    return out


def differences(files: dict, root: Path = HERE) -> list:
    """Paths whose content differs from ``files``, are missing, or are stale extras."""
    diff = [p for p, text in files.items()
            if not (root / p).is_file() or (root / p).read_text(encoding="utf-8") != text]
    diff += sorted(generated_paths(root) - set(files))
    return sorted(diff)


def write(files: dict, root: Path = HERE) -> None:
    for p in sorted(generated_paths(root) - set(files)):
        (root / p).unlink()
    for p, text in files.items():
        path = root / p
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    for system in SYSTEMS:  # remove parameter directories left empty
        pdir = root / system / "parameters"
        if pdir.is_dir():
            for d in sorted(pdir.iterdir()):
                if d.is_dir() and not any(d.iterdir()):
                    d.rmdir()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="do not write; exit 1 if a file differs")
    ap.add_argument("--root", type=Path, default=HERE, help="systems directory (default: this one)")
    a = ap.parse_args(argv)
    files = generate()
    if a.check:
        diff = differences(files, a.root)
        for p in diff:
            print(f"out of date: {p}")
        return 1 if diff else 0
    write(files, a.root)
    print(f"{len(files)} files under {a.root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
