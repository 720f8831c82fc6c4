"""Tests of the generic FMU infrastructure (dualcrane.fmu.build / dualcrane.fmu.runtime) on toy FMUs.

The FMUs are built with the default binary, our own wrapper fmus/_wrapper/pyfmi2.c
(tests/fmu/test_wrapper.py tests the wrapper itself): a Python exception in an FMI call
is fmi2Error. Tests that need a pristine interpreter (vendoring, several FMUs sharing
sys.modules) run in a subprocess, and so do the failure loops (a regression guard: with
pythonfmu 0.7.0's binary that path had a double DECREF). This module must not import
dualcrane at top level: subprocesses import it by path as a host helper.
"""

import ctypes
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]
TOY = ROOT / "fmus" / "_toy" / "toy.py"
FATAL, ERROR, DISCARD = 4, 3, 2


# --------------------------------------------------------------------------------------
# host helper (also used by the subprocesses)
# --------------------------------------------------------------------------------------
class Instance:
    """One FMU2Slave instance with a capturing logger (loggingOn=True: pythonfmu forwards
    log messages -- even errors -- only when logging is on)."""

    def __init__(self, fmu_path, unzip_dir=None, name="inst", logging_on=True, logs=None):
        from fmpy.logging import addLoggerProxy

        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzip = str(unzip_dir or extract(str(fmu_path)))
        self.logs = [] if logs is None else logs  # pass a list to keep logs of a failed instantiate
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self.callbacks))  # formats printf-style like a C host
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def _log(self, env, name, status, category, message):
        self.logs.append((status, (category or b"").decode(), message.decode()))

    def init(self, start_time=0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            self.set(k, v)
        self.fmu.exitInitializationMode()
        return self

    def set(self, name, value):
        self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def get_int(self, name):
        return self.fmu.getInteger([self.vr[name]])[0]

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def lag_exact(y0, u, tau, t):
    return u + (y0 - u) * math.exp(-t / tau)


def run_py(code, *args, isolated=False, timeout=120):
    """Run python code in a fresh interpreter; the code gets `H` = this module."""
    prelude = textwrap.dedent(f"""
        import importlib.util, json, sys
        _s = importlib.util.spec_from_file_location("fmuhost", {str(HERE)!r})
        H = importlib.util.module_from_spec(_s); _s.loader.exec_module(H)
    """)
    cmd = [sys.executable] + (["-I"] if isolated else []) + ["-c", prelude + textwrap.dedent(code)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if not isolated:
        env["PYTHONPATH"] = str(ROOT / "src")
    proc = subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=str(ROOT))
    return proc


def last_json(proc):
    assert proc.returncode == 0, f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


GAIN_SRC = '''
from pythonfmu import Fmi2Slave
from dualcrane.fmu import runtime as fmuvars
fmuvars.bootstrap(__file__)


class {cls}(Fmi2Slave):
    """Static gain y = k*u (second toy FMU)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmuvars.register(self, "k", "parameter", "fixed", "1", "Gain", 1.0 / 3.0)
        fmuvars.register(self, "u", "input", "continuous", "N", "Input force", 0.0)
        fmuvars.register(self, "y", "output", "continuous", "N", "Output force", depends_on=("u",))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        return True
'''


@pytest.fixture(scope="session")
def gain_fmu(fmu_out):
    from dualcrane.fmu.build import build_fmu

    src = fmu_out / "gain_src" / "toy_gain.py"
    src.parent.mkdir()
    src.write_text(GAIN_SRC.format(cls="ToyGain"))
    return build_fmu(src, fmu_out / "gain")


@pytest.fixture(scope="session")
def gain_fmu_other_version(fmu_out):
    """Same kind of FMU, but vendoring a dualcrane copy whose __version__ is 9.9.9."""
    from dualcrane.fmu.build import PACKAGE_DIR, build_fmu

    pkg = fmu_out / "pkg999" / "dualcrane"
    shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    init = pkg / "__init__.py"
    text = init.read_text()
    import re

    init.write_text(re.sub(r"""__version__\s*=\s*['"][^'"]+['"]""", '__version__ = "9.9.9"', text))
    src = fmu_out / "gain999_src" / "toy_gain_nine.py"
    src.parent.mkdir()
    src.write_text(GAIN_SRC.format(cls="ToyGainNine"))
    return build_fmu(src, fmu_out / "gain999", package_dir=pkg)


# --------------------------------------------------------------------------------------
# build, stamp, vendoring, validation
# --------------------------------------------------------------------------------------
def test_tooling_imports_without_pythonfmu_and_fmpy():
    proc = run_py("""
        sys.modules["pythonfmu"] = None; sys.modules["fmpy"] = None   # make them unimportable
        for m in list(sys.modules):
            if m.startswith(("pythonfmu.", "fmpy.")): del sys.modules[m]
        import dualcrane.fmu.build as fb, dualcrane.fmu.runtime as fv
        print(json.dumps([fb.package_version(), len(fv.UNITS)]))
    """)
    version, n_units = last_json(proc)
    assert version and n_units >= 13


def test_validate_fmu_reports_no_problems(toy_fmu, gain_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(toy_fmu)) == []
    assert validate_fmu(str(gain_fmu)) == []


def test_plain_pythonfmu_output_fails_validation_on_initial_unknowns(tmp_path):
    """Documents why the post-processing exists (pythonfmu 0.7.0 emits no InitialUnknowns)."""
    from fmpy.validation import validate_fmu

    src = tmp_path / "plainlag.py"
    src.write_text(textwrap.dedent("""
        from pythonfmu import Fmi2Slave, Fmi2Causality, Real
        class PlainLag(Fmi2Slave):
            def __init__(self, **kw):
                super().__init__(**kw)
                self.y = 0.0
                self.register_variable(Real("y", causality=Fmi2Causality.output))
            def do_step(self, t, h):
                return True
    """))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(tmp_path)],
                   check=True, capture_output=True, cwd=tmp_path)
    assert validate_fmu(str(tmp_path / "PlainLag.fmu")) == [
        "ModelStructure/InitialUnknowns does not contain the expected set of variables. "
        "Expected {y} but was {}."]


def test_version_stamp(toy_fmu):
    import dualcrane
    from dualcrane.fmu.build import read_fmu_stamp, read_fmu_version

    assert read_fmu_version(toy_fmu) == dualcrane.__version__
    stamp = read_fmu_stamp(toy_fmu)
    assert stamp["xml_version"] == dualcrane.__version__
    assert f"dualcrane {dualcrane.__version__}" in stamp["generationTool"]
    assert len(stamp["sha256"]) == 64


def test_vendored_package_is_an_exact_copy(toy_fmu):
    from dualcrane.fmu.build import PACKAGE_DIR, _tree_files, _tree_sha256, read_fmu_stamp

    with zipfile.ZipFile(toy_fmu) as zf:
        names = set(zf.namelist())
        vendored = {n[len("resources/dualcrane/"):]: zf.read(n) for n in names
                    if n.startswith("resources/dualcrane/")}
    source = {p.relative_to(PACKAGE_DIR).as_posix(): p.read_bytes() for p in _tree_files(PACKAGE_DIR)}
    assert vendored == source
    # the core and the FMU runtime, and nothing the FMU does not run
    assert {"__init__.py", "core/plant.py", "fmu/runtime.py", "fmu/interface.py"} <= set(vendored)
    assert not any(n.startswith(("cli/", "cosim/", "engine/", "experiments/")) or n == "fmu/build.py"
                   for n in vendored)
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert {"resources/toy.py", "resources/slavemodule.txt", "resources/dualcrane_version.txt",
            "binaries/linux64/ToyLag.so", "modelDescription.xml"} <= names
    assert read_fmu_stamp(toy_fmu)["sha256"] == _tree_sha256(PACKAGE_DIR)


def test_check_versions_refuses_a_mix(toy_fmu, gain_fmu, gain_fmu_other_version):
    from dualcrane.fmu.build import check_versions, read_fmu_version

    assert check_versions([toy_fmu, gain_fmu]) == read_fmu_version(toy_fmu)
    assert read_fmu_version(gain_fmu_other_version) == "9.9.9"
    with pytest.raises(ValueError, match="different dualcrane versions"):
        check_versions([toy_fmu, gain_fmu_other_version])


def test_start_values_round_trip_exactly(gain_fmu):
    md = read_model_description(str(gain_fmu))
    k = next(v for v in md.modelVariables if v.name == "k")
    assert float(k.start) == 1.0 / 3.0  # pythonfmu alone writes 16 digits: 0.3333333333333333 != 1/3


# --------------------------------------------------------------------------------------
# units
# --------------------------------------------------------------------------------------
EXPECTED_BASE = {  # independent dimensional analysis
    "m": {"m": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2}, "s": {"s": 1}, "1": {},
}
DEG = 57.29577951308232
EXPECTED_DISPLAY = {"rad": ("deg", DEG), "rad/s": ("deg/s", DEG), "rad/s2": ("deg/s2", DEG)}


def test_unit_definitions_have_correct_base_unit_exponents():
    from dualcrane.fmu.build import unit_definitions_element

    el = ET.fromstring(ET.tostring(unit_definitions_element(EXPECTED_BASE)))
    parsed = {}
    for u in el.findall("Unit"):
        base = u.find("BaseUnit")
        parsed[u.get("name")] = ({k: int(v) for k, v in base.attrib.items()},
                                 [(d.get("name"), float(d.get("factor")), float(d.get("offset", 0)))
                                  for d in u.findall("DisplayUnit")])
    assert {k: v[0] for k, v in parsed.items()} == EXPECTED_BASE
    for unit, (dname, factor) in EXPECTED_DISPLAY.items():
        assert parsed[unit][1] == [(dname, factor, 0.0)]
    assert DEG == 180.0 / math.pi
    assert all(not parsed[u][1] for u in EXPECTED_BASE if u not in EXPECTED_DISPLAY)


def test_toy_fmu_units_and_descriptions(toy_fmu):
    md = read_model_description(str(toy_fmu))
    units = {u.name: u for u in md.unitDefinitions}
    assert set(units) == {"s", "rad", "rad/s"}
    assert units["rad"].baseUnit.rad == 1 and units["rad"].baseUnit.s == 0
    assert units["rad/s"].baseUnit.rad == 1 and units["rad/s"].baseUnit.s == -1
    assert units["s"].baseUnit.s == 1 and units["s"].baseUnit.rad == 0
    assert [(d.name, d.factor, d.offset) for d in units["rad"].displayUnits] == [("deg", DEG, 0.0)]
    assert [(d.name, d.factor) for d in units["rad/s"].displayUnits] == [("deg/s", DEG)]
    got = {v.name: (v.unit, v.displayUnit) for v in md.modelVariables}
    assert got == {"tau": ("s", None), "y0": ("rad", "deg"), "u": ("rad", "deg"), "y": ("rad", "deg"),
                   "w": ("rad/s", "deg/s"), "steps": (None, None)}
    assert all(v.description for v in md.modelVariables)
    deps = {u.variable.name: u.dependencies for u in md.outputs}
    assert deps["y"] == [] and [d.name for d in deps["w"]] == ["u"] and deps["steps"] == []
    assert [u.variable.name for u in md.initialUnknowns] == ["y", "w", "steps"]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


# --------------------------------------------------------------------------------------
# numerics, instances, state
# --------------------------------------------------------------------------------------
def test_toy_output_equals_analytic_lag(toy_fmu):
    tau, y0, u, h = 0.5, 0.2, 1.3, 0.05
    inst = Instance(toy_fmu).init(tau=tau, y0=y0, u=u)
    try:
        assert inst.get("y") == y0 and inst.get_int("steps") == 0
        for k in range(1, 41):
            inst.step((k - 1) * h, h)
            y = inst.get("y")
            assert abs(y - lag_exact(y0, u, tau, k * h)) <= 1e-12
            assert abs(inst.get("w") - (u - y) / tau) <= 1e-12
            assert inst.get_int("steps") == k
        assert abs(inst.get("y") - (1.3 - 1.1 * math.exp(-4.0))) <= 1e-12
    finally:
        inst.free()


def test_two_instances_side_by_side(toy_fmu):
    """Same unzip dir (a, b) and a separately extracted dir (c), stepped interleaved."""
    a = Instance(toy_fmu, name="a")
    b = Instance(toy_fmu, unzip_dir=a.unzip, name="b")
    c = Instance(toy_fmu, name="c")
    assert c.unzip != a.unzip
    try:
        a.init(tau=0.5, u=1.0)
        b.init(tau=2.0, u=1.0)
        c.init(tau=0.5, u=1.0)
        h = 0.1
        for k in range(1, 21):
            for inst in (a, b, c):
                inst.step((k - 1) * h, h)
            ya, yb, yc = a.get("y"), b.get("y"), c.get("y")
            assert abs(ya - lag_exact(0.0, 1.0, 0.5, k * h)) <= 1e-12
            assert abs(yb - lag_exact(0.0, 1.0, 2.0, k * h)) <= 1e-12
            assert ya == yc and ya != yb
        assert a.get_int("steps") == b.get_int("steps") == c.get_int("steps") == 20
    finally:
        for inst in (a, b, c):
            inst.free()


def test_fmu_state_restore_is_bit_identical(toy_fmu):
    inst = Instance(toy_fmu).init(tau=0.7, y0=-0.3, u=0.9)
    other = Instance(toy_fmu, unzip_dir=inst.unzip, name="other").init(tau=0.7, y0=5.0, u=0.0)
    h = 0.05

    def run(i, k0, n, u_of_k):
        out = []
        for k in range(k0, k0 + n):
            i.set("u", u_of_k(k))
            i.step(k * h, h)
            out.append((i.get("y"), i.get("w"), i.get_int("steps")))
        return out

    def u_of_k(k):
        return 0.9 + 0.4 * math.sin(0.3 * k)

    try:
        run(inst, 0, 5, u_of_k)
        state = inst.fmu.getFMUstate()
        first = run(inst, 5, 7, u_of_k)
        inst.fmu.setFMUstate(state)
        second = run(inst, 5, 7, u_of_k)
        inst.fmu.setFMUstate(state)  # restoring the same state twice must work (deep copy)
        third = run(inst, 5, 7, u_of_k)
        assert first == second == third  # bit for bit
        assert first[0][2] == 6 and first[-1][2] == 12

        blob = inst.fmu.serializeFMUstate(state)
        state2 = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(state2)  # another instance takes over the saved state
        assert run(other, 5, 7, u_of_k) == first
        other.fmu.freeFMUstate(state2)
        inst.fmu.freeFMUstate(state)
    finally:
        inst.free()
        other.free()


def test_fmpy_simulate_fmu(toy_fmu):
    from fmpy import simulate_fmu

    res = simulate_fmu(str(toy_fmu), start_values={"tau": 0.25, "u": 2.0}, stop_time=1.0,
                       step_size=0.01, output_interval=0.01, output=["y"])
    assert len(res) == 101
    assert max(abs(y - lag_exact(0.0, 2.0, 0.25, t)) for t, y in zip(res["time"], res["y"])) <= 1e-12


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
def test_bad_parameter_fails_initialization_naming_tau_and_time(toy_fmu):
    """Every bad value in one process (5 rounds; pythonfmu's binary segfaulted by the third
    failed instance without fmuvars.fail's keep-alive): fmi2Error and ONE error message
    (the wrapper does not repeat the exception that fmuvars.fail has logged)."""
    proc = run_py("""
        import gc
        fmu = sys.argv[1]
        unzip = H.extract(fmu)
        out = []
        for rnd in range(5):
            for name, value in (("tau", -1.0), ("tau", 0.0), ("tau", float("nan")), ("y0", float("inf"))):
                inst = H.Instance(fmu, unzip_dir=unzip, name=f"bad{rnd}")
                inst.fmu.setupExperiment(startTime=1.5)
                inst.fmu.enterInitializationMode()
                inst.set(name, value)
                try:
                    inst.fmu.exitInitializationMode()
                    status = 0
                except H.FMICallException as e:
                    status = e.status
                inst.fmu.freeInstance()
                gc.collect()
                out.append([name, repr(value), status, inst.logs])
        print(json.dumps(out))
    """, toy_fmu)
    results = last_json(proc)
    assert len(results) == 20
    for name, value, status, logs in results:
        assert status == ERROR  # own wrapper: Python exception -> fmi2Error (pythonfmu 0.7.0: fmi2Fatal)
        errors = [m for s, c, m in logs if s == ERROR]
        assert len(errors) == 1, logs
        assert f"parameter '{name}' = {value}" in errors[0]
        assert "at t=1.5" in errors[0]
        assert [c for s, c, m in logs if s == ERROR] == ["logStatusError"]


def test_nonfinite_input_fails_the_step_and_instance_recovers(toy_fmu):
    """NaN input -> fmi2Error naming the input and the time; a step the toy refuses
    (h > 10 tau) -> fmi2Discard; after both, restoring a saved state continues exactly."""
    inst = Instance(toy_fmu).init(tau=1.0, u=1.0)
    try:
        inst.step(0.0, 0.1)
        state = inst.fmu.getFMUstate()
        inst.set("u", float("nan"))
        with pytest.raises(FMICallException) as exc:
            inst.step(0.1, 0.1)
        assert exc.value.status == ERROR
        msgs = [m for s, c, m in inst.logs if s == ERROR]
        assert len(msgs) == 1 and "input(s) not finite: u=nan" in msgs[0] and "at t=0.1:" in msgs[0]
        inst.fmu.setFMUstate(state)
        with pytest.raises(FMICallException) as exc:
            inst.step(0.1, 100.0)
        assert exc.value.status == DISCARD
        assert "retry with a smaller step" in [m for s, c, m in inst.logs if s == DISCARD][-1]
        inst.step(0.1, 0.1)
        assert abs(inst.get("y") - lag_exact(0.0, 1.0, 1.0, 0.2)) <= 1e-12
        inst.fmu.freeFMUstate(state)
    finally:
        inst.free()


# --------------------------------------------------------------------------------------
# vendoring and several FMUs in one process
# --------------------------------------------------------------------------------------
def test_fmu_runs_on_its_vendored_dualcrane(toy_fmu):
    """Fresh isolated interpreter (-I: no PYTHONPATH, no cwd) -- dualcrane must come from
    the FMU's resources/, whether or not some dualcrane is installed."""
    proc = run_py("""
        import importlib.util
        assert "dualcrane" not in sys.modules
        inst = H.Instance(sys.argv[1]).init(tau=0.5, u=1.0)
        inst.step(0.0, 0.5)
        import dualcrane
        print(json.dumps([inst.unzip, dualcrane.__file__, inst.get("y"), sys.modules["toy"].__file__]))
        inst.free()
    """, toy_fmu, isolated=True)
    unzip, dc_file, y, toy_file = last_json(proc)
    res = Path(unzip).resolve() / "resources"
    assert Path(dc_file).resolve() == res / "dualcrane" / "__init__.py"
    assert Path(toy_file).resolve() == res / "toy.py"
    assert abs(y - lag_exact(0.0, 1.0, 0.5, 0.5)) <= 1e-12


def test_two_different_fmus_each_vendoring_dualcrane(toy_fmu, gain_fmu):
    proc = run_py("""
        import shutil
        lag = H.Instance(sys.argv[1], name="lag").init(tau=0.5, u=1.0)
        gain = H.Instance(sys.argv[2], name="gain").init(u=3.0)
        import dualcrane
        paths = list(dualcrane.__path__)
        for k in range(4):
            lag.step(0.1 * k, 0.1); gain.step(0.1 * k, 0.1)
        y_lag, y_gain = lag.get("y"), gain.get("y")
        # the copy that was imported first goes away (fmpy.simulate_fmu deletes its unzip dir)
        lag.free(); shutil.rmtree(lag.unzip)
        import dualcrane.fmu.interface as late   # a submodule of a loaded sub-package nobody imported yet
        gain.set("u", 6.0); gain.step(0.4, 0.1)
        print(json.dumps([lag.unzip, gain.unzip, dualcrane.__file__, paths, late.__file__,
                          y_lag, y_gain, gain.get("y")]))
        gain.free()
    """, toy_fmu, gain_fmu, isolated=True)
    lag_dir, gain_dir, dc_file, paths, late_file, y_lag, y_gain, y_gain2 = last_json(proc)
    lag_pkg = str(Path(lag_dir).resolve() / "resources" / "dualcrane")
    gain_pkg = str(Path(gain_dir).resolve() / "resources" / "dualcrane")
    assert str(Path(dc_file).resolve().parent) == lag_pkg  # first FMU's copy is shared
    # the latest instance's copy first (fmuvars.use_vendored): lazy imports and package data
    # resolve in a directory that exists as long as that instance lives
    assert [str(Path(p).resolve()) for p in paths] == [gain_pkg, lag_pkg]
    assert str(Path(late_file).resolve().parent.parent) == gain_pkg
    assert abs(y_lag - lag_exact(0.0, 1.0, 0.5, 0.4)) <= 1e-12
    assert y_gain == 3.0 * (1.0 / 3.0) and y_gain2 == 6.0 * (1.0 / 3.0)


def test_fmu_with_other_dualcrane_version_is_refused_in_same_process(toy_fmu, gain_fmu_other_version):
    proc = run_py("""
        lag = H.Instance(sys.argv[1], name="lag").init(tau=0.5, u=1.0)
        logs, err = [], None
        try:
            H.Instance(sys.argv[2], name="nine", logs=logs)
        except Exception as e:
            err = str(e)
        lag.step(0.0, 0.5)   # the first FMU is unaffected
        print(json.dumps([err, logs, lag.get("y")]))
        lag.free()
    """, toy_fmu, gain_fmu_other_version, isolated=True)
    err, logs, y = last_json(proc)
    assert err == "Failed to instantiate model"
    from dualcrane.fmu.build import read_fmu_version

    here = f"dualcrane {read_fmu_version(toy_fmu)} is already loaded"
    assert any(s == FATAL and "vendors dualcrane 9.9.9" in m and here in m for s, c, m in logs), logs
    assert abs(y - lag_exact(0.0, 1.0, 0.5, 0.5)) <= 1e-12


# --------------------------------------------------------------------------------------
# build_all and adapter discovery
# --------------------------------------------------------------------------------------
def test_build_all_skips_underscore_folders_and_adds_helper_files(tmp_path):
    from dualcrane.fmu.build import build_all, discover_adapters

    fmus = tmp_path / "fmus"
    (fmus / "_hidden").mkdir(parents=True)
    (fmus / "_hidden" / "hidden_gain.py").write_text(GAIN_SRC.format(cls="HiddenGain"))
    (fmus / "gain").mkdir()
    (fmus / "gain" / "ba_gain.py").write_text(GAIN_SRC.format(cls="BaGain"))
    (fmus / "gain" / "table.csv").write_text("t,y\n0,1\n")
    assert discover_adapters(fmus) == [fmus / "gain" / "ba_gain.py"]
    built = build_all(tmp_path / "out", fmus_dir=fmus)
    assert [p.name for p in built] == ["BaGain.fmu"]
    with zipfile.ZipFile(built[0]) as zf:
        assert zf.read("resources/table.csv") == b"t,y\n0,1\n"


def test_adapter_module_names_must_be_unique_and_not_shadow_modules(tmp_path):
    from dualcrane.fmu.build import build_fmu, discover_adapters

    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "adapter.py").write_text(GAIN_SRC.format(cls=f"Gain{sub.upper()}"))
    with pytest.raises(ValueError, match="duplicate adapter module name 'adapter'"):
        discover_adapters(tmp_path)
    (tmp_path / "json.py").write_text(GAIN_SRC.format(cls="JsonGain"))
    with pytest.raises(ValueError, match="clash"):
        build_fmu(tmp_path / "json.py", tmp_path / "out")


def test_register_rejects_missing_unit_or_description():
    pythonfmu = pytest.importorskip("pythonfmu")
    from dualcrane.fmu import runtime as fmuvars

    class M(pythonfmu.Fmi2Slave):
        def do_step(self, t, h):
            return True

    m = M(instance_name="m")
    with pytest.raises(ValueError, match="unit 'furlong'"):
        fmuvars.register(m, "x", "output", "continuous", "furlong", "length")
    with pytest.raises(ValueError, match="description"):
        fmuvars.register(m, "x", "output", "continuous", "m", "")
    with pytest.raises(ValueError, match="illegal causality/variability"):
        fmuvars.register(m, "p", "parameter", "continuous", "m", "a parameter")
    fmuvars.register(m, "a", "output", "continuous", "rad", "angle")
    assert fmuvars.metadata(m)["variables"][0]["display_unit"] == "deg"


# --------------------------------------------------------------------------------------
# non-Python hosts (prototype)
# --------------------------------------------------------------------------------------
def test_add_libpython_needed(tmp_path):
    """The patchelf prototype for pythonfmu's binary (wrapper="pythonfmu"; our own wrapper
    is linked against libpython already)."""
    from dualcrane.fmu.build import add_libpython_needed, build_fmu, find_libpython, find_patchelf

    patchelf = find_patchelf()
    if not patchelf:
        pytest.skip("patchelf not installed (pip install patchelf)")
    try:
        libpython = find_libpython()
    except (RuntimeError, FileNotFoundError) as e:
        pytest.skip(str(e))
    toy_fmu = build_fmu(TOY, tmp_path / "pythonfmu", wrapper="pythonfmu")
    with zipfile.ZipFile(toy_fmu) as zf:
        assert "resources/python_env.txt" not in zf.namelist()
        so = tmp_path / "orig.so"
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    assert libpython.name not in subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True,
                                                text=True, check=True).stdout.split()
    patched = add_libpython_needed(toy_fmu, out_path=tmp_path / "ToyLag.fmu")
    with zipfile.ZipFile(patched) as zf:
        so = tmp_path / "ToyLag.so"
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    needed = subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True, text=True,
                            check=True).stdout.split()
    rpath = subprocess.run([patchelf, "--print-rpath", str(so)], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert libpython.name in needed and rpath == str(libpython.parent)
    add_libpython_needed(patched)  # idempotent
    with zipfile.ZipFile(patched) as zf:
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    needed2 = subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True, text=True,
                             check=True).stdout.split()
    assert needed2.count(libpython.name) == 1
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(patched)) == []
    proc = run_py("""
        inst = H.Instance(sys.argv[1]).init(tau=0.5, u=1.0); inst.step(0.0, 0.5)
        print(json.dumps(inst.get("y"))); inst.free()
    """, patched, isolated=True)
    assert abs(last_json(proc) - lag_exact(0.0, 1.0, 0.5, 0.5)) <= 1e-12


def test_log_messages_are_printf_safe():
    from dualcrane.fmu import runtime as fmuvars

    class Fake:
        instance_name = "fake"
        log_queue = []

        def log(self, msg, status, category):
            self.log_queue.append((msg, int(status), category))

    f = Fake()
    assert fmuvars.discard(f, "u = 50% of %s", time=0.25) is False
    assert f.log_queue == [("fake (Fake) at t=0.25: u = 50%% of %%s", DISCARD, "logStatusDiscard")]
    with pytest.raises(fmuvars.FmuError, match="at initialization: bad"):
        fmuvars.fail(f, "bad")
    assert f.log_queue[-1][1:] == (ERROR, "logStatusError")
