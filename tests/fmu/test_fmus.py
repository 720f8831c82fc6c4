"""Tests of the subsystem FMUs (fmus/ship_motion, fmus/actuators, fmus/dualcrane_plant,
fmus/ik_controller) built by ``dualcrane.fmu.build.build_all``.

Each FMU is driven alone through fmpy's low-level FMU2Slave with fixed communication
steps and compared with a direct call of the core on the same inputs and steps.

Tolerances:

* ``SAME_CORE = 1e-12`` (relative, floor 1 in the unit of the value): the adapters call
  the same core functions with the same IEEE doubles (fmi2SetReal/fmi2GetReal pass them
  unchanged), so the results must be bit-identical; 1e-12 is the brief's threshold --
  four orders above double rounding (2.2e-16), far below anything physical.
* ``state restore`` tests compare with ``==``: bit-identical by requirement.

Statuses (the FMUs run on our own wrapper, fmus/_wrapper/pyfmi2.c): bad parameters at
initialization and NaN inputs / a slack cable in doStep are fmi2Error with a message
naming the variable and the time; a step the IK controller cannot take for a tunable
W that is not SPD is fmi2Discard (the master may repair W and retry). With pythonfmu
0.7.0's binary the fmi2Error cases were fmi2Fatal. The failed-initialization loop
still runs in a subprocess (a regression guard: pythonfmu's binary DECREF'd the model
objects twice on that path).
"""

import json
import math
import re
import zipfile

import numpy as np
import pytest
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

import dualcrane  # import the host copy before any FMU is loaded (see fmuvars.bootstrap)
from dualcrane.core import actuators as core_act
from dualcrane.core import ik as core_ik
from dualcrane.core import plant as core_plant
from dualcrane.core.motion import sinusoids as core_ship
from dualcrane.fmu.build import read_fmu_stamp
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.configurator import configure
from dualcrane.core.statics import equilibrium_pose

from fmu_helpers import DISCARD, ERROR, OK, ROOT, Instance, run_py

SAME_CORE = 1e-12
FMU_NAMES = ("ShipMotion", "LuffActuator", "HoistActuator", "DualCranePlant", "IKController", "HoldController")
FOLDERS = {"ShipMotion": "ship_motion", "LuffActuator": "actuators", "HoistActuator": "actuators",
           "DualCranePlant": "dualcrane_plant", "IKController": "ik_controller",
           "HoldController": "hold_controller"}


def close(a, b, rtol=SAME_CORE):
    return abs(a - b) <= rtol * max(1.0, abs(b))


def assert_close_all(got, want, what=""):
    assert len(got) == len(want)
    for i, (a, b) in enumerate(zip(got, want)):
        assert close(a, b), f"{what}[{i}]: FMU {a!r} != core {b!r}"


# --------------------------------------------------------------------------------------
# build, validation, units, contract
# --------------------------------------------------------------------------------------
def test_build_all_builds_the_six_fmus_with_one_version(fmus):
    assert sorted(fmus) == sorted(FMU_NAMES)
    stamps = {n: read_fmu_stamp(p) for n, p in fmus.items()}
    # the package version plus the source's git commit (fmu.build.source_version)
    assert {s["version"].split("+")[0] for s in stamps.values()} == {dualcrane.__version__}
    assert len({s["sha256"] for s in stamps.values()}) == 1  # the same vendored core in all
    with zipfile.ZipFile(fmus["LuffActuator"]) as zf:
        names = set(zf.namelist())
    # the shared helper module and the README travel in resources/, the other adapter does not
    assert {"resources/luff_actuator.py", "resources/actuator_channel.py", "resources/README.md"} <= names
    assert "resources/hoist_actuator.py" not in names


def test_validate_fmu_reports_no_problem(fmus):
    from fmpy.validation import validate_fmu

    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name


EXPECTED_BASE = {  # independent dimensional analysis of every unit the FMUs may use
    "N.s": {"kg": 1, "m": 1, "s": -1},  # the plant's snap impulse (peak_snap_impulse, #15)
    "1": {}, "m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "kg": {"kg": 1},
    "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3}, "kg.m2": {"kg": 1, "m": 2},
    # damping coefficients of the plant: force per velocity, torque per angular velocity
    "N.s/m": {"kg": 1, "s": -1}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}
DEG = 180.0 / math.pi
ANGLE_DISPLAY = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}
BASE_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def test_units_are_si_with_correct_exponents_and_every_variable_is_described(fmus):
    from fmpy import read_model_description

    for name, path in fmus.items():
        md = read_model_description(str(path))
        units = {u.name: u for u in md.unitDefinitions}
        for uname, u in units.items():
            assert uname in EXPECTED_BASE, (name, uname)
            got = {k: getattr(u.baseUnit, k) for k in BASE_NAMES if getattr(u.baseUnit, k)}
            assert got == EXPECTED_BASE[uname], (name, uname, got)
            assert u.baseUnit.factor == 1.0 and u.baseUnit.offset == 0.0
            displays = [(d.name, d.factor, d.offset) for d in u.displayUnits]
            if uname in ANGLE_DISPLAY:
                assert displays == [(ANGLE_DISPLAY[uname], DEG, 0.0)], (name, uname)
            else:
                assert displays == [], (name, uname)
        for v in md.modelVariables:
            assert v.description and v.description.strip(), (name, v.name)
            if v.type == "Real":
                assert v.unit in units, (name, v.name, v.unit)
                if v.unit == "rad":  # every angle is shown in degrees by default
                    assert v.displayUnit == "deg", (name, v.name)
            else:  # FMI 2.0: Integer/Boolean/String have no unit
                assert v.unit is None, (name, v.name)


SHIP_OUT = ("x", "x_dot", "x_ddot", "z", "z_dot", "z_ddot", "theta", "theta_dot", "theta_ddot")
SHIP_IN = tuple(f"{a}_s{d}" for a in ("x", "z", "theta") for d in ("", "_dot", "_ddot"))
CRANE_IN = tuple(f"{a}{d}" for a in ("beta1", "beta2", "Lh1", "Lh2") for d in ("", "_dot", "_ddot"))
PLANT_OUT = ("payload_x", "payload_z", "payload_theta", "payload_x_dot", "payload_z_dot", "payload_theta_dot",
             "F1", "F2", "rho_I1", "rho_I2", "tau1", "tau2", "power", "residual1", "residual2")
PLANT_PARAMS = ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g", "c_x", "c_z", "c_theta", "Ib1",
                "Ib2", "payload_x0", "payload_z0", "payload_theta0", "start_in_equilibrium", "extrapolation")
IK_IN = ("x_s", "z_s", "x_s_dot", "z_s_dot", "theta_s", "theta_s_dot", "beta1", "beta2", "Lh1", "Lh2",
         "payload_x", "payload_z", "payload_theta", "x8_dot_cmd", "z8_dot_cmd")
IK_CMD = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd")
IK_OUT = IK_CMD + ("rho_I1", "rho_I2", "cond")
W_NAMES = tuple(f"W_{i}{j}" for i in range(1, 5) for j in range(1, 5))


def test_variable_names_causality_and_dependencies_follow_the_contract(fmus):
    from fmpy import read_model_description

    def table(name):
        md = read_model_description(str(fmus[name]))
        v = {x.name: x for x in md.modelVariables}
        deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
        return v, deps

    v, deps = table("ShipMotion")
    assert all(v[n].causality == "output" for n in SHIP_OUT) and not any(x.causality == "input" for x in v.values())
    assert all(f"{d}_{p}_{k}" in v for d in ("surge", "heave", "pitch") for p in ("amplitude", "period", "phase")
               for k in (1, 2, 3)) and v["ramp_time"].causality == "parameter"
    assert v["pitch_amplitude_1"].unit == "rad" and v["heave_amplitude_3"].unit == "m"
    assert all(deps[n] == [] for n in SHIP_OUT)

    for name, units in (("LuffActuator", ("rad", "rad/s", "rad/s2")), ("HoistActuator", ("m", "m/s", "m/s2"))):
        v, deps = table(name)
        assert [v[n].unit for n in ("position", "rate", "acceleration")] == list(units)
        assert (v["rate_command"].causality, v["rate_command"].unit) == ("input", units[1])
        assert (v["rate_command_dot"].causality, v["rate_command_dot"].start) == ("input", "0.0")
        assert float(v["bandwidth"].start) == 500.0 and float(v["damping"].start) == 1.0
        assert v["position0"].unit == units[0]
        # no direct feedthrough; the drive-limit and fault flags (#15) are states of the step taken
        assert deps == {"position": [], "rate": [], "acceleration": [], "limit_active": [], "time_in_limits": [],
                        "fault_active": []}
        assert (v["time_in_limits"].unit, v["limit_active"].unit, v["fault_active"].unit) == ("s", "1", "1")

    v, deps = table("DualCranePlant")
    assert all(v[n].causality == "input" for n in SHIP_IN + CRANE_IN)
    assert all(v[n].causality == "output" for n in PLANT_OUT)
    assert all(v[n].causality == "parameter" for n in PLANT_PARAMS)
    assert v["start_in_equilibrium"].type == "Boolean" and v["start_in_equilibrium"].start == "true"
    assert v["extrapolation"].type == "String" and v["extrapolation"].start == "taylor"
    assert all(deps[n] == [] for n in PLANT_OUT[:6])  # the payload state: no feedthrough
    assert deps["F1"] == sorted(SHIP_IN + CRANE_IN)  # tensions: the 5x5 solve uses every input
    assert deps["residual1"] == sorted(("x_s", "z_s", "theta_s", "beta1", "Lh1"))

    v, deps = table("IKController")
    assert all(v[n].causality == "input" for n in IK_IN)
    assert all(v[n].causality == "output" for n in IK_OUT)
    assert all((v[n].causality, v[n].variability) == ("parameter", "tunable") for n in W_NAMES)
    assert v["payload_sensing"].type == "String" and v["W_scheme"].type == "String"
    assert all(deps[n] == sorted(IK_IN) for n in IK_CMD)  # a static map: direct feedthrough
    assert "theta_s_dot" not in deps["cond"] and "Lh1" in deps["cond"]


def test_readme_examples_run(fmus, tmp_path, monkeypatch):
    """The fmpy snippets of the four READMEs run against the built FMUs."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "fmus").symlink_to(next(iter(fmus.values())).parent)
    for folder in sorted(set(FOLDERS.values())):
        readme = (ROOT / "fmus" / folder / "README.md").read_text(encoding="utf-8")
        snippets = re.findall(r"```python\n(.*?)```", readme, re.S)
        assert snippets, folder
        for code in snippets:
            exec(compile(code, f"{folder}/README.md", "exec"), {})


def test_each_readme_documents_every_variable(fmus):
    from fmpy import read_model_description

    for name, path in fmus.items():
        readme = (ROOT / "fmus" / FOLDERS[name] / "README.md").read_text(encoding="utf-8")
        assert "z down" in readme.lower() or "z axis down" in readme.lower() or "positive down" in readme.lower()
        assert "Eq. " in readme
        for v in read_model_description(str(path)).modelVariables:
            # a table row per variable, or one row for a family: `surge_amplitude_k`, `W_ij`
            family = "W_ij" if v.name.startswith("W_") else re.sub(r"_\d$", "_k", v.name)
            assert f"| `{v.name}` |" in readme or f"| `{family}` |" in readme, (name, v.name)


# --------------------------------------------------------------------------------------
# each FMU alone reproduces the core
# --------------------------------------------------------------------------------------
SHIP_PARAMS = {"surge_amplitude_1": 1.0, "surge_period_1": 8.75, "surge_phase_1": 0.3,
               "surge_amplitude_3": 0.2, "surge_period_3": 3.1,
               "heave_amplitude_2": 0.5, "heave_period_2": 10.0, "heave_phase_2": -1.0,
               "pitch_amplitude_1": math.radians(5.0), "pitch_period_1": 7.0, "ramp_time": 1.5}


def core_ship_motion(p):
    comps = []
    for dof in ("surge", "heave", "pitch"):
        for k in (1, 2, 3):
            a = p.get(f"{dof}_amplitude_{k}", 0.0)
            if a:
                comps.append(core_ship.Sinusoid(dof, a, p.get(f"{dof}_period_{k}", 10.0), p.get(f"{dof}_phase_{k}", 0.0)))
    return core_ship.ShipMotion(tuple(comps), p.get("ramp_time", 5.0))


def test_ship_motion_equals_ShipMotion_evaluate_at_the_communication_points(fmus):
    motion = core_ship_motion(SHIP_PARAMS)
    t0, h = 0.4, 0.05  # start inside the ramp: ramp and sinusoids both matter
    s = Instance(fmus["ShipMotion"]).init(start_time=t0, **SHIP_PARAMS)
    try:
        def check(t):
            st = motion.evaluate(t)
            assert_close_all(s.get_many(SHIP_OUT), [getattr(st, n) for n in SHIP_OUT], f"ship t={t}")

        check(t0)  # after initialization: the values at startTime
        peak = {"x": 0.0, "z": 0.0, "theta": 0.0}
        for k in range(60):  # 3 s: through the end of the ramp
            t = t0 + k * h
            s.step(t, h)
            check(t + h)  # after doStep(t, h): the values at t + h
            for n in peak:
                peak[n] = max(peak[n], abs(s.get(n)))
        assert peak["x"] > 0.5 and peak["z"] > 0.1 and peak["theta"] > 0.05  # a real motion was compared
    finally:
        s.free()


def test_fmpy_simulate_fmu_runs_the_ship_motion(fmus):
    """The README example: fmpy's own master samples the outputs on its grid."""
    from fmpy import simulate_fmu

    res = simulate_fmu(str(fmus["ShipMotion"]), start_values={"heave_amplitude_1": 1.0, "heave_period_1": 10.0},
                       stop_time=2.0, step_size=0.1, output_interval=0.1, output=["z", "z_ddot"])
    motion = core_ship_motion({"heave_amplitude_1": 1.0, "heave_period_1": 10.0})
    assert len(res) == 21
    for t, z, zdd in zip(res["time"], res["z"], res["z_ddot"]):
        st = motion.evaluate(t)
        assert close(z, st.z) and close(zdd, st.z_ddot)


def command(k):
    """A rate command and its rate for step k (smooth, both signs)."""
    return 0.3 * math.sin(0.7 * k) + 0.1, 0.5 * math.cos(0.3 * k)


@pytest.mark.parametrize("name", ["LuffActuator", "HoistActuator"])
def test_actuator_equals_Actuator_step(fmus, name):
    p0, wn, zeta, h, t0 = 0.6, 40.0, 0.7, 0.01, 1.0
    a = Instance(fmus[name]).init(start_time=t0, position0=p0, bandwidth=wn, damping=zeta)
    core = core_act.Actuator(p0, wn, zeta)
    try:
        assert a.get_many(["position", "rate", "acceleration"]) == [p0, 0.0, 0.0]
        for k in range(80):
            u, udot = command(k)
            a.set_many({"rate_command": u, "rate_command_dot": udot if k >= 40 else 0.0})  # ZOH, then FOH
            a.step(t0 + k * h, h)
            x = core.step(u, h, u_dot=udot if k >= 40 else 0.0)
            assert_close_all(a.get_many(["position", "rate", "acceleration"]), list(x), f"{name} k={k}")
        assert abs(a.get("rate")) > 0.05
    finally:
        a.free()


def test_two_actuator_instances_side_by_side_do_not_interfere(fmus):
    """Same FMU, same unzip dir, different bandwidths, stepped interleaved."""
    fast = Instance(fmus["LuffActuator"], name="fast").init(bandwidth=500.0, position0=0.1)
    slow = Instance(fmus["LuffActuator"], unzip_dir=fast.unzip, name="slow").init(bandwidth=20.0, position0=0.1)
    hoist = Instance(fmus["HoistActuator"], name="hoist").init(bandwidth=20.0, position0=19.0)
    cores = {"fast": core_act.Actuator(0.1, 500.0), "slow": core_act.Actuator(0.1, 20.0),
             "hoist": core_act.Actuator(19.0, 20.0)}
    h = 0.01
    try:
        for k in range(30):
            u, _ = command(k)
            for key, inst in (("fast", fast), ("slow", slow), ("hoist", hoist)):
                inst.set("rate_command", u)
                inst.step(k * h, h)
                x = cores[key].step(u, h)
                assert_close_all(inst.get_many(["position", "rate", "acceleration"]), list(x), key)
        # the two luff instances really differ (a 25x slower rate loop lags behind)
        assert abs(fast.get("rate") - slow.get("rate")) > 0.01
    finally:
        for inst in (fast, slow, hoist):
            inst.free()


# --- plant -----------------------------------------------------------------------------
PLANT_SHIP = {"surge_amplitude_1": 0.5, "surge_period_1": 8.75, "heave_amplitude_1": 0.5,
              "heave_period_1": 10.0, "pitch_amplitude_1": 0.02, "pitch_period_1": 7.0, "ramp_time": 1.0}
C0 = configure(CraneGeometry(), 5.0, 0.0, math.radians(10.0))  # "+5 m", rho_I = 10 deg (Table 4)


def crane_at(t):
    """Prescribed crane states (value, rate, acceleration) x 4 in the core's order."""
    out = []
    for base, a, w in ((C0.beta1, 0.01, 0.7), (C0.beta2, -0.008, 0.5), (C0.Lh1, 0.2, 0.9), (C0.Lh2, 0.1, 0.6)):
        out += [base + a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)]
    return tuple(out)


def ship_at(t):
    return core_ship_motion(PLANT_SHIP).evaluate(t)


def plant_inputs(t):
    st, cr = ship_at(t), crane_at(t)
    vals = [getattr(st, f) for f in SHIP_OUT] + list(cr)
    return dict(zip(SHIP_IN + CRANE_IN, vals))


PLANT_FT = ("F1", "F2", "rho_I1", "rho_I2", "tau1", "tau2", "power", "residual1", "residual2",
            "payload_x_ddot", "payload_z_ddot", "payload_theta_ddot")


def core_initial_state(geom, t0, guess=(0.0, -5.0, 0.0)):
    sh, cr = ship_at(t0), crane_at(t0)
    pose = equilibrium_pose(geom, sh.pose, cr[0], cr[3], cr[6], cr[9], guess=guess)
    return core_plant.project(geom, tuple(pose) + (0.0, 0.0, 0.0), sh, cr)


def test_plant_equals_PlantSimulator_step_with_the_same_sampled_inputs(fmus):
    t0, h, n = 2.0, 0.05, 12
    params = core_plant.PlantParams(CraneGeometry(), c_z=50.0)
    p = Instance(fmus["DualCranePlant"]).setup(start_time=t0, c_z=50.0, **plant_inputs(t0))
    try:
        # initialization mode: the equilibrium for the inputs set so far is readable already
        y0 = core_initial_state(params.geom, t0)
        assert_close_all(p.get_many(PLANT_OUT[:6]), y0, "init-mode state")
        p.fmu.exitInitializationMode()
        assert_close_all(p.get_many(PLANT_OUT[:6]), y0, "initial state")
        o0 = core_plant.outputs(params, y0, ship_at(t0), crane_at(t0))
        assert_close_all(p.get_many(PLANT_FT), [o0[k] for k in PLANT_FT], "initial outputs")

        sim = core_plant.PlantSimulator(params, y0)
        for k in range(n):
            t = t0 + k * h
            p.set_many(plant_inputs(t))  # inputs at t, then doStep(t, h)
            p.step(t, h)
            y = sim.step(t, h, ship_at(t), crane_at(t))
            assert_close_all(p.get_many(PLANT_OUT[:6]), y, f"state t={t + h}")
            # Jacobi master: outputs read before new inputs are set = outputs of the state and
            # the inputs extrapolated to t + h (Taylor, second order), as the plant integrated them
            sh0, cr0 = ship_at(t), crane_at(t)
            sx = core_plant.taylor(sh0.x, sh0.x_dot, sh0.x_ddot, h)
            sz = core_plant.taylor(sh0.z, sh0.z_dot, sh0.z_ddot, h)
            st = core_plant.taylor(sh0.theta, sh0.theta_dot, sh0.theta_ddot, h)
            cr = sum((core_plant.taylor(*cr0[3 * j:3 * j + 3], h) for j in range(4)), ())
            o = core_plant.outputs(params, y, core_ship.ShipState(*sx, *sz, *st), cr)
            assert_close_all(p.get_many(PLANT_FT), [o[key] for key in PLANT_FT], f"Jacobi outputs t={t + h}")
            # projected onto the extrapolated constraints (core tolerance 1e-13 m; 1e-9 m leaves room
            # for rounding in |P4/6| ~ 20 m and is far below the coupling error, ~1e-6 m)
            assert abs(o["residual1"]) < 1e-9
            # an ordered master: after the inputs at t + h are set, the outputs follow them
            p.set_many(plant_inputs(t + h))
            o = core_plant.outputs(params, y, ship_at(t + h), crane_at(t + h))
            assert_close_all(p.get_many(PLANT_FT), [o[key] for key in PLANT_FT], f"GS outputs t={t + h}")
        assert abs(p.get("payload_x") - y0[0]) > 1e-4  # the payload really moved
        assert p.get("F1") > 5e3 and p.get("F2") > 5e3
    finally:
        p.free()


def test_plant_given_initial_pose_and_hold_extrapolation(fmus):
    """start_in_equilibrium = false starts at payload_x0/z0/theta0 (projected); 'hold'."""
    geom = CraneGeometry()
    c = configure(geom, 5.0, 0.0, 0.0)
    inputs = dict(zip(CRANE_IN, (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.3, 0.0, c.Lh2, 0.0, 0.0)))
    p = Instance(fmus["DualCranePlant"]).init(start_in_equilibrium=False, extrapolation="hold",
                                               payload_x0=c.x8, payload_z0=c.z8, payload_theta0=c.theta_p, **inputs)
    try:
        crane = tuple(inputs[n] for n in CRANE_IN)
        y0 = core_plant.project(geom, (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0), core_ship.ShipState(), crane)
        assert_close_all(p.get_many(PLANT_OUT[:6]), y0)
        assert y0[4] != 0.0  # the projection gave the payload the velocity of the paying-out cable
        sim = core_plant.PlantSimulator(core_plant.PlantParams(geom), y0, extrapolation="hold")
        for k in range(3):
            p.step(k * 0.05, 0.05)
            assert_close_all(p.get_many(PLANT_OUT[:6]), sim.step(k * 0.05, 0.05, core_ship.ShipState(), crane))
    finally:
        p.free()


# --- IK controller -----------------------------------------------------------------------
def spd_matrix():
    rng = np.random.default_rng(7)
    m = rng.normal(size=(4, 4))
    return m @ m.T + np.diag([3.0, 2.0, 1.0, 0.5])


def ik_inputs(t):
    st, cr = ship_at(t), crane_at(t)
    geom = CraneGeometry()
    pose = equilibrium_pose(geom, st.pose, cr[0], cr[3], cr[6], cr[9])
    return {"x_s": st.x, "z_s": st.z, "theta_s": st.theta, "x_s_dot": st.x_dot, "z_s_dot": st.z_dot,
            "theta_s_dot": st.theta_dot, "beta1": cr[0], "beta2": cr[3], "Lh1": cr[6], "Lh2": cr[9],
            "payload_x": pose[0] + 0.01 * math.sin(t), "payload_z": pose[1], "payload_theta": pose[2] + 1e-3,
            "x8_dot_cmd": 0.05 * math.cos(t), "z8_dot_cmd": -0.02}


def core_ik_rates(ctrl, t, u, pose=None):
    ship = core_ship.ShipState(x=u["x_s"], x_dot=u["x_s_dot"], z=u["z_s"], z_dot=u["z_s_dot"],
                               theta=u["theta_s"], theta_dot=u["theta_s_dot"])
    pose = pose or (u["payload_x"], u["payload_z"], u["payload_theta"])
    x, r1, r2, cond = ctrl.rates(t, ship, (u["beta1"], u["beta2"], u["Lh1"], u["Lh2"]), pose,
                                 u["x8_dot_cmd"], u["z8_dot_cmd"])
    return list(x) + [r1, r2, cond]


def W_values(W):
    return dict(zip(W_NAMES, np.asarray(W, dtype=float).ravel()))


def test_ik_equals_IKController_rates_for_the_current_inputs(fmus):
    geom, W, t0, h = CraneGeometry(), spd_matrix(), 2.0, 0.05
    ctrl = core_ik.IKController(geom, W)
    ik = Instance(fmus["IKController"]).setup(start_time=t0, **W_values(W), **ik_inputs(t0))
    try:
        assert_close_all(ik.get_many(IK_OUT), core_ik_rates(ctrl, t0, ik_inputs(t0)), "init mode")
        ik.fmu.exitInitializationMode()
        for k in range(10):
            t = t0 + k * h
            u = ik_inputs(t)
            ik.set_many(u)
            # read WITHOUT stepping (an ordered master): the map of the inputs just set
            want = core_ik_rates(ctrl, t, u)
            assert_close_all(ik.get_many(IK_OUT), want, f"t={t}")
            ik.step(t, h)
            assert_close_all(ik.get_many(IK_OUT), want, f"after doStep t={t}")  # still the same inputs
        assert abs(ik.get("Lh1_dot_cmd")) > 1e-3 and ik.get("cond") > 1.0
    finally:
        ik.free()


def test_ik_W_scheme_prefills_W_and_reference_sensing_moves_with_the_commands(fmus):
    geom, t0, h = CraneGeometry(), 0.0, 0.1
    u0 = ik_inputs(t0)
    ik = Instance(fmus["IKController"]).init(start_time=t0, W_scheme="constant_power", payload_sensing="reference",
                                              W_11=5.0, **u0)  # W_11 is overwritten by the scheme
    try:
        W = core_ik.weighting_matrix("constant_power", geom)
        assert ik.get_many(W_NAMES) == list(W.ravel())
        ctrl = core_ik.IKController(geom, W, payload_sensing="reference")
        ref = list(equilibrium_pose(geom, (u0["x_s"], u0["z_s"], u0["theta_s"]),
                                    u0["beta1"], u0["beta2"], u0["Lh1"], u0["Lh2"]))
        for k in range(8):
            t = t0 + k * h
            u = dict(ik_inputs(t), payload_x=99.0)  # the measured pose is ignored
            ik.set_many(u)
            assert_close_all(ik.get_many(IK_OUT), core_ik_rates(ctrl, t, u, tuple(ref)), f"t={t}")
            assert_close_all(ik.get_many(["payload_x_ctrl", "payload_z_ctrl", "payload_theta_ctrl"]), ref)
            ik.step(t, h)
            ref[0] += u["x8_dot_cmd"] * h
            ref[1] += u["z8_dot_cmd"] * h
        # the reference z moved by the constant command -0.02 m/s for 0.8 s
        assert abs(ik.get("payload_z_ctrl") - (equilibrium_pose(geom, (u0["x_s"], u0["z_s"], u0["theta_s"]), u0["beta1"],
                                                                u0["beta2"], u0["Lh1"], u0["Lh2"])[1] - 0.016)) < 1e-12
    finally:
        ik.free()


def test_tunable_W_change_during_a_run_changes_the_output_as_the_core_predicts(fmus):
    """Fault tolerance (Chapter V, Eq. V.8): shut luff 1 off by W_11 = 1e6 mid-run."""
    geom, t0, h = CraneGeometry(), 2.0, 0.05
    ik = Instance(fmus["IKController"]).init(start_time=t0, **ik_inputs(t0))
    try:
        for k in range(3):
            ik.set_many(ik_inputs(t0 + k * h))
            ik.step(t0 + k * h, h)
        t = t0 + 3 * h
        u = ik_inputs(t)
        ik.set_many(u)
        before = ik.get_many(IK_OUT)
        assert_close_all(before, core_ik_rates(core_ik.IKController(geom, np.eye(4)), t, u))
        ik.set("W_11", 1e6)
        after = ik.get_many(IK_OUT)
        W = core_ik.weighting_matrix("luff1_off")
        assert_close_all(after, core_ik_rates(core_ik.IKController(geom, W), t, u), "W = diag(1e6, 1, 1, 1)")
        assert abs(after[0]) < 1e-2 * abs(before[0])  # luff 1 practically stopped (measured: 1.2e-3) ...
        assert after[1:4] != before[1:4]  # ... the others took over
        ik.step(t, h)
        # an off-diagonal pair set within one step keeps W symmetric: accepted
        ik.set_many({"W_12": 0.5, "W_21": 0.5})
        W2 = W.copy()
        W2[0, 1] = W2[1, 0] = 0.5
        assert_close_all(ik.get_many(IK_OUT), core_ik_rates(core_ik.IKController(geom, W2), t + h, u))
        # a W that is not positive definite: NaN outputs, doStep refuses with the reason and the time
        ik.set("W_22", -1.0)
        assert all(math.isnan(v) for v in ik.get_many(IK_CMD))
        assert ik.try_step(t + h, h) == DISCARD
        msg = ik.messages(DISCARD)[-1]
        assert "W_11..W_44" in msg and "positive definite" in msg and f"t={t + h!r}" in msg
        ik.set("W_22", 1.0)  # repaired: the controller works again
        assert ik.try_step(t + h, h) == OK
        assert_close_all(ik.get_many(IK_OUT), core_ik_rates(core_ik.IKController(geom, W2), t + 2 * h, u))
    finally:
        ik.free()


# --------------------------------------------------------------------------------------
# FMU state: save, step, restore, step again -> bit-identical
# --------------------------------------------------------------------------------------
def replay(inst, steps, out_names):
    """steps: list of (t, h, inputs dict); returns the outputs after each step."""
    rows = []
    for t, h, u in steps:
        inst.set_many(u)
        inst.step(t, h)
        rows.append(inst.get_many(out_names))
    return rows


def check_restore(inst, steps, out_names, other=None):
    state = inst.fmu.getFMUstate()
    first = replay(inst, steps, out_names)
    inst.fmu.setFMUstate(state)
    second = replay(inst, steps, out_names)
    inst.fmu.setFMUstate(state)  # the same state twice
    third = replay(inst, steps, out_names)
    assert first == second == third
    if other is not None:  # serialized into another instance of the same FMU
        blob = inst.fmu.serializeFMUstate(state)
        s2 = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(s2)
        assert replay(other, steps, out_names) == first
        other.fmu.freeFMUstate(s2)
    inst.fmu.freeFMUstate(state)
    return first


def test_state_restore_plant(fmus):
    t0, h = 2.0, 0.05
    p = Instance(fmus["DualCranePlant"]).init(start_time=t0, **plant_inputs(t0))
    q = Instance(fmus["DualCranePlant"], unzip_dir=p.unzip, name="other").init(start_time=t0, **plant_inputs(t0))
    try:
        replay(p, [(t0 + k * h, h, plant_inputs(t0 + k * h)) for k in range(2)], PLANT_OUT)
        steps = [(t0 + k * h, h, plant_inputs(t0 + k * h)) for k in range(2, 5)]
        rows = check_restore(p, steps, PLANT_OUT, other=q)
        assert rows[0] != rows[-1]
    finally:
        p.free()
        q.free()


def test_state_restore_ik_controller_and_actuators(fmus):
    ik = Instance(fmus["IKController"]).init(payload_sensing="reference", **ik_inputs(0.0))
    steps = [(k * 0.1, 0.1, ik_inputs(k * 0.1)) for k in range(4)]
    try:
        rows = check_restore(ik, steps, IK_OUT + ("payload_x_ctrl", "payload_z_ctrl"))
        assert rows[0][-1] != rows[-1][-1]  # the reference pose moved
    finally:
        ik.free()
    for name in ("LuffActuator", "HoistActuator"):
        a = Instance(fmus[name]).init(bandwidth=50.0)
        try:
            replay(a, [(k * 0.01, 0.01, {"rate_command": command(k)[0]}) for k in range(3)], ["position"])
            steps = [(k * 0.01, 0.01, {"rate_command": command(k)[0], "rate_command_dot": 0.2}) for k in range(3, 9)]
            check_restore(a, steps, ["position", "rate", "acceleration"])
        finally:
            a.free()


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
INIT_FAILURES = [  # (FMU, values set in initialization mode, strings the error message must contain)
    ("IKController", {"W_11": -1.0}, ["W_11..W_44", "not positive definite"]),
    ("IKController", {"W_12": 0.5}, ["W_11..W_44", "not symmetric", "W[0,1] is W_12"]),
    ("IKController", {"W_scheme": "dynamic_power"}, ["'W_scheme' = 'dynamic_power'"]),
    ("IKController", {"payload_sensing": "sensor"}, ["'payload_sensing' = 'sensor'"]),
    ("IKController", {"Lb2": -1.0}, ["'Lb2' = -1.0"]),
    ("IKController", {"payload_sensing": "reference", "ds1": 200.0}, ["no static equilibrium", "ds1=200.0"]),
    ("IKController", {"beta1": float("nan")}, ["beta1=nan"]),
    ("DualCranePlant", {"Lb1": 1e-3, "start_in_equilibrium": False},
     ["Lb1=0.001", "payload_x0, payload_z0, payload_theta0", "does not hang from the cables"]),
    ("DualCranePlant", {"ds1": 200.0}, ["no static equilibrium", "ds1=200.0"]),
    ("DualCranePlant", {"dp1": -12.0}, ["'dp1' = -12.0"]),
    ("DualCranePlant", {"mp": float("nan")}, ["'mp' = nan"]),
    ("DualCranePlant", {"c_theta": -1.0}, ["'c_theta' = -1.0"]),
    ("DualCranePlant", {"extrapolation": "linear"}, ["'extrapolation' = 'linear'"]),
    ("DualCranePlant", {"z_s_ddot": 20.0}, ["cable 1 is slack in the initial state"]),
    ("LuffActuator", {"bandwidth": -1.0}, ["'bandwidth' = -1.0"]),
    ("HoistActuator", {"position0": float("nan")}, ["'position0' = nan"]),
    ("ShipMotion", {"surge_amplitude_2": 1.0, "surge_period_2": 0.0}, ["'surge_period_2' = 0.0"]),
    ("ShipMotion", {"ramp_time": -1.0}, ["'ramp_time' = -1.0"]),
    ("ShipMotion", {"motion_source": "waves"}, ["'motion_source' = 'waves'", "sinusoids, seaway, recorded"]),
    ("ShipMotion", {"motion_source": "seaway", "Hs": -1.0}, ["'Hs' = -1.0"]),
    ("ShipMotion", {"motion_source": "seaway", "rao_file": "no_such_rao.csv"}, ["no_such_rao.csv"]),
    ("ShipMotion", {"motion_source": "recorded"}, ["'record_file' is empty"]),
    ("ShipMotion", {"froude_scale": 0.0}, ["'froude_scale' = 0.0"]),
    ("ShipMotion", {"hexapod": True, "hexapod_limits": "maybe"}, ["'hexapod_limits' = 'maybe'"]),
    ("ShipMotion", {"hexapod": True, "hexapod_base_radius": -0.1}, ["base_radius"]),
]


def test_bad_parameters_end_initialization_with_an_error_naming_the_parameter(fmus):
    cases = [[str(fmus[name]), values] for name, values, _ in INIT_FAILURES]
    results = run_py("""
        import gc
        out = []
        for path, values in json.loads(sys.argv[1]):
            inst = H.Instance(path, name="bad")
            inst.setup(0.25, **values)
            try:
                inst.fmu.exitInitializationMode()
                status = 0
            except H.FMICallException as e:
                status = e.status
            inst.fmu.freeInstance()
            gc.collect()
            out.append([status, inst.logs])
        print(json.dumps(out))
    """, json.dumps(cases))
    for (name, values, needles), (status, logs) in zip(INIT_FAILURES, results):
        # project requirement: fmi2Error, the log names the parameter (pythonfmu 0.7.0's
        # binary made every Python exception fmi2Fatal)
        assert status == ERROR, (name, values, status)
        errors = [m for s, _, m in logs if s == ERROR]
        assert errors, (name, values, logs)
        for needle in needles:
            assert needle in errors[0], (name, values, needle, errors[0])
        assert "at t=0.25" in errors[0]  # the startTime of setupExperiment


def test_nan_input_during_a_step_is_refused_with_the_time(fmus):
    t0, h = 2.0, 0.05
    p = Instance(fmus["DualCranePlant"]).init(start_time=t0, **plant_inputs(t0))
    a = Instance(fmus["HoistActuator"]).init()
    ik = Instance(fmus["IKController"]).init()
    try:
        p.step(t0, h)
        before = p.get_many(PLANT_OUT[:6])
        saved = p.fmu.getFMUstate()
        p.set_many(dict(plant_inputs(t0 + h), x_s_dot=float("nan")))
        assert p.try_step(t0 + h, h) == ERROR  # project requirement: fmi2Error with the time
        msg = p.messages(ERROR)[-1]
        assert f"at t={t0 + h!r}" in msg and "x_s_dot=nan" in msg
        assert p.get_many(PLANT_OUT[:6]) == before  # the state is that of the step's start
        assert p.fmu.getRealStatus(fmi2LastSuccessfulTime) == t0 + h
        assert not p.fmu.getBooleanStatus(fmi2Terminated)  # the slave does not ask to terminate
        p.fmu.setFMUstate(saved)  # FMI 2.0 recovery from fmi2Error: restore a saved state
        p.fmu.freeFMUstate(saved)
        p.set_many(plant_inputs(t0 + h))
        assert p.try_step(t0 + h, h) == OK

        a.step(0.0, 0.01)
        a.set("rate_command", float("inf"))
        assert a.try_step(0.01, 0.01) == ERROR
        assert "at t=0.01" in a.messages(ERROR)[-1] and "rate_command=inf" in a.messages(ERROR)[-1]

        ik.set("theta_s_dot", float("nan"))
        assert math.isnan(ik.get("beta1_dot_cmd"))
        assert ik.try_step(0.0, 0.1) == ERROR
        assert "at t=0.0" in ik.messages(ERROR)[-1] and "theta_s_dot=nan" in ik.messages(ERROR)[-1]
    finally:
        for inst in (p, a, ik):
            inst.free()


def test_slack_cable_ends_the_step_naming_the_cable_and_the_time(fmus):
    """Hoist 2 paying out with an acceleration of 20 m/s^2 (> g): cable 2 cannot hold its
    payload end (F2 < 0) while cable 1 stays taut (measured with the core: F1 = 3.3 kN,
    F2 = -3.4 kN at the start of the step)."""
    t0, h = 2.0, 0.05
    p = Instance(fmus["DualCranePlant"]).init(start_time=t0, **plant_inputs(t0))
    try:
        for k in range(3):
            p.set_many(plant_inputs(t0 + k * h))
            p.step(t0 + k * h, h)
        t = t0 + 3 * h
        before = p.get_many(PLANT_OUT[:6])
        p.set_many(dict(plant_inputs(t), Lh2_ddot=20.0))
        assert p.try_step(t, h) == ERROR  # the model is not valid past a slack cable
        msg = p.messages(ERROR)[-1]
        assert f"at t={t!r}" in msg and "cable 2 went slack" in msg and f"t={t + h:.6f} s" in msg
        assert p.get_many(PLANT_OUT[:6]) == before
        # the core agrees: the same step raises SlackCableError for cable 2
        sim = core_plant.PlantSimulator(core_plant.PlantParams(), before)
        crane = list(crane_at(t))
        crane[11] = 20.0
        with pytest.raises(dualcrane.core.errors.SlackCableError) as exc:
            sim.step(t, h, ship_at(t), tuple(crane))
        assert exc.value.cable == 2
    finally:
        p.free()


def test_many_instantiations_in_one_process(fmus):
    """Regression: pythonfmu 0.7.0 DECREFs the adapter module's globals at every
    instantiation; the actuator adapters (a class without methods) crashed on the 2nd."""
    out = run_py("""
        import gc
        paths = json.loads(sys.argv[1])
        n = 0
        for rnd in range(4):
            for path in paths:
                inst = H.Instance(path, name=f"i{n}").init()
                inst.step(0.0, 0.01)
                inst.free()
                gc.collect()
                n += 1
        print(json.dumps(n))
    """, json.dumps([str(fmus[n]) for n in FMU_NAMES]))
    assert out == 4 * len(FMU_NAMES)


# --------------------------------------------------------------------------------------
# the seven instances together (contract check across the FMUs)
# --------------------------------------------------------------------------------------
def gauss_seidel(fmus, sc, h):
    """Minimal ordered (sequential) master: ship, 2 luff + 2 hoist actuators, plant, IK; at each
    t_k the IK reads the outputs at t_k, its commands are held over [t_k, t_k + h]."""
    c = sc.configuration()
    comps = {(q.dof, 1): q for q in sc.ship.components}
    ship_params = {"ramp_time": sc.ship.ramp_time}
    for (dof, k), q in comps.items():
        ship_params.update({f"{dof}_amplitude_{k}": q.amplitude, f"{dof}_period_{k}": q.period})
    ship = Instance(fmus["ShipMotion"], name="ship").init(**ship_params)
    acts = {n: Instance(fmus[f"{kind}Actuator"], name=n).init(position0=p0) for n, kind, p0 in
            (("beta1", "Luff", c.beta1), ("beta2", "Luff", c.beta2), ("Lh1", "Hoist", c.Lh1), ("Lh2", "Hoist", c.Lh2))}

    def ship_out():
        return dict(zip(SHIP_IN, ship.get_many(SHIP_OUT)))

    def crane_out():
        vals = {}
        for n, a in acts.items():
            vals.update(zip((n, f"{n}_dot", f"{n}_ddot"), a.get_many(["position", "rate", "acceleration"])))
        return vals

    plant = Instance(fmus["DualCranePlant"], name="plant").init(payload_x0=c.x8, payload_z0=c.z8,
                                                                  payload_theta0=c.theta_p, **ship_out(), **crane_out())
    pose = ("payload_x", "payload_z", "payload_theta")

    def ik_in():
        s, cr = ship_out(), crane_out()
        return {**{n: s[n] for n in IK_IN[:6]}, **{n: cr[n] for n in ("beta1", "beta2", "Lh1", "Lh2")},
                **dict(zip(pose, plant.get_many(pose)))}

    ik = Instance(fmus["IKController"], name="ik").init(**ik_in()) if sc.control == "ik" else None
    rows = [plant.get_many(pose)]
    try:
        for k in range(int(round(sc.duration / h))):
            t = k * h
            if ik is not None:
                ik.set_many(ik_in())
                for n, u in zip(("beta1", "beta2", "Lh1", "Lh2"), ik.get_many(IK_CMD)):
                    acts[n].set("rate_command", u)
                ik.step(t, h)
            plant.set_many({**ship_out(), **crane_out()})
            for inst in (plant, *acts.values(), ship):
                inst.step(t, h)
            rows.append(plant.get_many(pose))
    finally:
        for inst in (ship, plant, *acts.values(), *([ik] if ik else [])):
            inst.free()
    return np.array(rows)


@pytest.mark.parametrize("control, order, bound", [
    ("off", 4.0, 1e-4),  # cranes held: only the plant's Taylor extrapolation of the ship inputs, O(h^2)
    ("ik", 2.0, 2e-2),   # commands held over the step (ZOH): O(h)
])
def test_seven_instances_cosimulate_like_the_monolithic_reference(fmus, control, order, bound):
    """Combined surge 1 m / 8.75 s, heave 1 m / 10 s, pitch 5 deg / 7 s (Table 4 style,
    ramp 1 s), rho_I = 10 deg, 3 s. Against ``dualcrane.engine.reference`` (one ODE, rtol 1e-10)
    the co-simulation error must converge with the order of its coupling: halving h
    divides it by ~4 (open loop; measured 4.0) or ~2 (closed loop; measured 2.0); the
    factor is checked with 25 % slack. Error = max over the run of |dx|, |dz|, L_p |dtheta|. ``bound`` is the error allowed at h = 0.01 s
    (measured 3.7e-5 m open loop against a 1.3 m payload swing; 1.6e-2 m closed loop, set
    by theta_p: 6.7e-4 rad times L_p = 24 m -- the ZOH coupling roughly doubles the residual
    payload motion of the reference at this step size).
    This checks names, units and sign conventions across the five FMUs."""
    from dualcrane.engine import reference
    from dualcrane.engine.scenario import Scenario

    motion = core_ship.ShipMotion((core_ship.Sinusoid("surge", 1.0, 8.75), core_ship.Sinusoid("heave", 1.0, 10.0),
                                   core_ship.Sinusoid("pitch", math.radians(5.0), 7.0)), 1.0)
    errors = []
    for h in (0.01, 0.005):
        sc = Scenario(height=5.0, rho_I=math.radians(10.0), ship=motion, control=control, W="identity",
                      duration=3.0, output_step=h)
        ref = reference.simulate(sc)
        assert ref.ok
        want = np.column_stack([ref["payload_x"], ref["payload_z"], ref["payload_theta"] * sc.geom.payload_length])
        got = gauss_seidel(fmus, sc, h)
        got[:, 2] *= sc.geom.payload_length  # theta as the equivalent end displacement (J_l+theta)
        errors.append(np.max(np.abs(got - want)))
    assert errors[0] < bound, errors
    assert errors[0] / errors[1] > 0.75 * order, errors
