"""Tests of our own FMI 2.0 co-simulation wrapper (fmus/_wrapper/pyfmi2.c, built by
``dualcrane.fmu.build.compile_wrapper`` and put into every FMU by ``build_fmu``).

* the binary: one for all FMUs, NEEDED libpython + RUNPATH, exactly the 34 fmi2 functions
  exported, prototypes identical to the standard's headers (compiled against fmpy's copy);
* status mapping in a Python host (fmpy, in-process: the wrapper has no refcount bug on
  the error path): Python exception -> fmi2Error with the exception text, do_step False
  -> fmi2Discard, bad parameters / NaN inputs of the real FMUs -> fmi2Error naming the
  variable and the time, unsupported functions -> fmi2Error, unavailable status kinds ->
  fmi2Discard;
* logging: errors always reach the logger, the rest honours loggingOn and
  fmi2SetDebugLogging categories; messages are printf-safe;
* FMU state: bit-exact restore, in-place fmi2GetFMUstate, serialization with a header that
  refuses another FMU's state; fmi2Reset;
* a plain C host (tests/fmu/c_host/host.c: dlopen RTLD_LOCAL, no LD_PRELOAD, no
  PYTHONPATH, no PYTHONHOME, a minimal PATH) runs every FMU and gets the same numbers as
  fmpy (compared to 1e-12 relative, floor 1; they are in fact bit-identical), also after
  dlclose/dlopen cycles; errors reach its logger with the same texts;
* many instantiate/free cycles in one fmpy process, including failing ones;
* an FMU runs the core it ships: changing the host's dualcrane in this process changes
  no FMU output; adapter or helper modules of the same name and other contents are refused;
* the fallback to pythonfmu's binary.
"""

import ctypes
import gc
import hashlib
import math
import os
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2FMUstate, fmi2LastSuccessfulTime, fmi2Terminated

import dualcrane  # noqa: F401  (the host's own copy is loaded: the FMUs must not use it)
from dualcrane.fmu import build as fmubuild

from fmu_helpers import DISCARD, ERROR, FATAL, OK, ROOT, Instance, run_py
from test_fmus import IK_OUT, PLANT_OUT, SHIP_OUT, SHIP_PARAMS, command, ik_inputs, plant_inputs

SAME = 1e-12
HERE = Path(__file__).resolve().parent
FMI2_FUNCTIONS = sorted("""
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance fmi2SetupExperiment
fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger
fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate
fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep
fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split())

pytestmark = pytest.mark.skipif(fmubuild.wrapper_problem() is not None,
                                reason=f"own wrapper not buildable here: {fmubuild.wrapper_problem()}")

RAISER_SRC = '''
"""Test adapter: raises in the callback named by the parameter fail_in."""
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status
from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)


class ToyRaiser(fmuvars.FmuStateMixin, Fmi2Slave):
    """Raises on demand (wrapper tests)."""

    STATE_ATTRS = ("_n",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._n = 0
        fmuvars.register(self, "fail_in", "parameter", "tunable", None, "callback that raises", "", kind="String")
        fmuvars.register(self, "warn", "parameter", "tunable", None, "log a warning in doStep", False,
                         kind="Boolean")
        fmuvars.register(self, "k", "parameter", "tunable", None, "an integer parameter", 7, kind="Integer")
        fmuvars.register(self, "u", "input", "continuous", "1", "input", 0.0, setter=self._set_u)
        fmuvars.register(self, "y", "output", "continuous", "1", "u * steps", getter=self._y, depends_on=("u",))
        fmuvars.register(self, "n", "output", "discrete", None, "completed steps", kind="Integer",
                         getter=lambda: self._n, depends_on=())

    def _maybe(self, where):
        if self.fail_in == where:
            raise RuntimeError(f"boom in {where} (100% on purpose, %s)")

    def _set_u(self, v):
        self._maybe("set")
        self.u = v

    def _y(self):
        self._maybe("get")
        return self.u * self._n

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._maybe("setup_experiment")

    def enter_initialization_mode(self):
        self._maybe("enter_initialization_mode")

    def exit_initialization_mode(self):
        self._maybe("exit_initialization_mode")

    def do_step(self, current_time, step_size):
        self._maybe("do_step")
        if self.warn:
            self.log("50% done, %s", Fmi2Status.warning)  # not printf-escaped on purpose
            fmuvars.report(self, "a 100% fmuvars warning", time=current_time)
        if self.fail_in == "discard":
            return False
        self._n += 1
        return True

    def terminate(self):
        self._maybe("terminate")
'''


@pytest.fixture(scope="session")
def raiser_fmu(fmu_out):
    src = fmu_out / "raiser_src" / "toy_raiser.py"
    src.parent.mkdir()
    src.write_text(RAISER_SRC)
    return fmubuild.build_fmu(src, fmu_out / "raiser")


@pytest.fixture(scope="session")
def chost(tmp_path_factory):
    cc = fmubuild.find_c_compiler()
    exe = tmp_path_factory.mktemp("chost") / "host"
    subprocess.run([cc, "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(HERE / "c_host" / "host.c"),
                    "-ldl"], check=True, capture_output=True, text=True)
    return exe


def status_of(fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
        return OK
    except FMICallException as e:
        return e.status


def close(a, b):
    return abs(a - b) <= SAME * max(1.0, abs(b))


# --------------------------------------------------------------------------------------
# the binary
# --------------------------------------------------------------------------------------
def _binary(fmu):
    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as zf:
        return ident, zf.read(f"binaries/linux64/{ident}.so"), zf.read("resources/python_env.txt").decode()


def test_every_fmu_carries_the_same_wrapper_linked_against_libpython(fmus, tmp_path):
    libpython = fmubuild.find_libpython()
    info = fmubuild.python_build_info()
    digests = set()
    for name, fmu in fmus.items():
        ident, data, env = _binary(fmu)
        assert ident == name
        digests.add(hashlib.sha256(data).hexdigest())
        assert f"site={info['site'][0]}" in env and f"wrapper={fmubuild.wrapper_id()}" in env
        assert fmubuild.wrapper_id() in read_model_description(str(fmu)).generationTool
    assert len(digests) == 1  # one binary for all: the module comes from slavemodule.txt
    so = tmp_path / "w.so"
    so.write_bytes(data)
    dyn = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    assert f"Shared library: [{libpython.name}]" in dyn
    assert f"Library runpath: [{libpython.parent}]" in dyn
    syms = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                          check=True).stdout.splitlines()
    assert sorted(ln.split()[-1] for ln in syms if ln.strip()) == FMI2_FUNCTIONS  # nothing else (hidden)
    ldd = subprocess.run(["ldd", str(so)], capture_output=True, text=True).stdout
    assert f"{libpython.name} => {libpython}" in ldd  # the RUNPATH wins over the system's libpython


def test_wrapper_prototypes_match_the_standard_headers():
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file():
        pytest.skip("fmpy ships no fmi2Functions.h")
    so = fmubuild.compile_wrapper(official_headers=headers, extra_flags=("-Werror",))
    assert so.is_file()


# --------------------------------------------------------------------------------------
# status mapping and logging (Python host, in-process)
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("where, function", [
    ("setup_experiment", "fmi2SetupExperiment"),
    ("enter_initialization_mode", "fmi2EnterInitializationMode"),
    ("exit_initialization_mode", "fmi2ExitInitializationMode"),
    ("do_step", "fmi2DoStep"),
    ("terminate", "fmi2Terminate"),
    ("get", "fmi2GetReal"),
    ("set", "fmi2SetReal"),
])
def test_a_python_exception_is_fmi2Error_with_its_text(raiser_fmu, where, function):
    inst = Instance(raiser_fmu, name="r")
    try:
        inst.set("fail_in", where)
        calls = [lambda: inst.fmu.setupExperiment(startTime=0.5), inst.fmu.enterInitializationMode,
                 inst.fmu.exitInitializationMode, lambda: inst.step(0.5, 0.1), inst.fmu.terminate]
        if where == "get":
            calls = [lambda: inst.get("y")]
        elif where == "set":
            calls = [lambda: inst.set("u", 2.0)]
        statuses = [status_of(c) for c in calls]
        assert ERROR in statuses and all(s in (OK, ERROR) for s in statuses), statuses
        errors = inst.messages(ERROR)
        assert len(errors) == 1, inst.logs
        assert errors[0].startswith(f"{function}: RuntimeError: boom in {where} (100% on purpose, %s) [toy_raiser.py:")
        assert inst.raw_logs[-1][2].count("%%") == 2  # '%' doubled: the logger's printf cannot misread it
        inst.set("fail_in", "")  # the instance stays usable (here: the wrapper does not lock it)
        assert inst.get("n") == (0 if where in ("do_step", "get", "set") else 1)
    finally:
        inst.fmu.freeInstance()


def test_do_step_false_is_fmi2Discard_and_statuses(raiser_fmu):
    inst = Instance(raiser_fmu).init(start_time=1.0)
    try:
        assert inst.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.0
        inst.step(1.0, 0.5)
        assert inst.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.5
        inst.set("fail_in", "discard")
        assert inst.try_step(1.5, 0.5) == DISCARD
        assert inst.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.5
        assert inst.fmu.getBooleanStatus(fmi2Terminated) == 0
        # status kinds the slave cannot provide: fmi2Discard (FMI 2.0, 4.2.3)
        for fn, kind in ((inst.fmu.getStatus, 0), (inst.fmu.getIntegerStatus, 0), (inst.fmu.getStringStatus, 1),
                         (inst.fmu.getRealStatus, 0), (inst.fmu.getBooleanStatus, 0)):
            assert status_of(fn, kind) == DISCARD
        # not supported: fmi2Error with a message
        f = inst.fmu
        vr = (ctypes.c_uint * 1)(0)
        val = (ctypes.c_double * 1)(0.0)
        order = (ctypes.c_int * 1)(1)
        lib = f.dll
        assert lib.fmi2GetDirectionalDerivative(f.component, vr, 1, vr, 1, val, val) == ERROR
        assert lib.fmi2SetRealInputDerivatives(f.component, vr, 1, order, val) == ERROR
        assert lib.fmi2GetRealOutputDerivatives(f.component, vr, 1, order, val) == ERROR
        assert lib.fmi2CancelStep(f.component) == ERROR
        assert "fmi2CancelStep is not supported" in inst.messages(ERROR)[-1]
        lib.fmi2GetTypesPlatform.restype = lib.fmi2GetVersion.restype = ctypes.c_char_p
        assert lib.fmi2GetTypesPlatform() == b"default" and lib.fmi2GetVersion() == b"2.0"
    finally:
        inst.free()


def test_typed_get_set_and_value_errors(raiser_fmu):
    inst = Instance(raiser_fmu).init()
    try:
        assert (inst.get("k"), inst.get("warn"), inst.get("fail_in")) == (7, False, "")
        inst.set_many({"k": -3, "warn": True, "fail_in": "nothing"})
        assert (inst.get("k"), inst.get("warn"), inst.get("fail_in")) == (-3, True, "nothing")
        inst.set("fail_in", "ünïcødé ✓")
        assert inst.get("fail_in") == "ünïcødé ✓"
        f = inst.fmu
        # wrong type for a value reference, unknown value reference, output without setter
        assert status_of(f.setReal, [inst.vars["k"].valueReference], [1.0]) == ERROR
        assert "is not of type Real" in inst.messages(ERROR)[-1]
        assert status_of(f.getReal, [999], ) == ERROR
        assert inst.messages(ERROR)[-1].startswith("fmi2GetReal: KeyError: 999")
        assert status_of(f.setReal, [inst.vars["y"].valueReference], [1.0]) == ERROR
        assert status_of(f.setInteger, [inst.vars["k"].valueReference], [5]) == OK
        assert inst.get("k") == 5  # still usable
        assert f.getReal([]) == [] and f.getString([]) == []
    finally:
        inst.free()


def test_logging_honours_loggingOn_and_categories_but_errors_always_pass(raiser_fmu):
    inst = Instance(raiser_fmu, logging_on=False).init(warn=True)
    try:
        inst.step(0.0, 0.1)
        assert inst.logs == []  # warnings: logging is off
        inst.set("fail_in", "do_step")
        assert inst.try_step(0.1, 0.1) == ERROR
        assert [s for s, _, _ in inst.logs] == [ERROR]  # errors always reach the importer
        inst.set("fail_in", "")
        inst.fmu.setDebugLogging(True, ["logStatusWarning"])
        n = len(inst.logs)
        inst.step(0.1, 0.1)
        raw = inst.raw_logs[n:]
        assert [(s, c) for s, c, _ in raw] == [(1, "logStatusWarning")] * 2
        assert raw[0][2] == "50%% done, %%s"  # an unescaped '%' from self.log() is doubled ...
        assert raw[1][2].endswith("a 100%% fmuvars warning")  # ... fmuvars' own '%%' is passed as is
        assert status_of(inst.fmu.setDebugLogging, True, ["noSuchCategory"]) == ERROR
        assert "unknown log category 'noSuchCategory'" in inst.messages(ERROR)[-1]
        inst.fmu.setDebugLogging(False, ["logStatusWarning"])
        n = len(inst.logs)
        inst.step(0.2, 0.1)
        assert inst.logs[n:] == []
        inst.fmu.setDebugLogging(True, [])  # nCategories = 0: all categories
        inst.step(0.3, 0.1)
        assert len(inst.logs) == n + 2
    finally:
        inst.free()


def test_instantiate_failures_return_NULL_with_a_message(raiser_fmu):
    from fmpy.fmi2 import FMU2Slave

    unzip = extract(str(raiser_fmu))
    md = read_model_description(str(raiser_fmu))
    inst = Instance(raiser_fmu, unzip_dir=unzip)  # ok: the reference (and its logger)
    inst.fmu.freeInstance()
    bad = FMU2Slave(guid="{not-the-guid}", unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="bad")
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(callbacks=inst.callbacks, loggingOn=True)
    assert any(s == FATAL and "does not match the guid" in m for s, _, m in inst.logs), inst.logs
    uri = (Path(unzip) / "resources").as_uri().encode()
    comp = bad.fmi2Instantiate(b"me", 0, md.guid.encode(), uri, ctypes.byref(inst.callbacks), 0, 0)
    assert not comp and "supports co-simulation only" in inst.logs[-1][2]  # fmi2ModelExchange
    comp = bad.fmi2Instantiate(b"nores", 1, md.guid.encode(), b"file:///nonexistent/resources",
                               ctypes.byref(inst.callbacks), 0, 0)
    assert not comp and "does not exist" in inst.logs[-1][2]
    bad.freeLibrary()


def test_bad_parameters_and_nan_inputs_of_the_subsystem_fmus_are_fmi2Error(fmus):
    """The project requirement, in-process: a bad parameter ends initialization with
    fmi2Error and a message naming it; a NaN input ends doStep with fmi2Error and the time."""
    cases = [
        ("IKController", {"W_11": -1.0}, ["W_11..W_44", "not positive definite"]),
        ("IKController", {"W_13": 0.3}, ["not symmetric"]),
        ("DualCranePlant", {"Lb2": float("nan")}, ["'Lb2' = nan"]),
        ("DualCranePlant", {"dp2": -1.0}, ["'dp2' = -1.0"]),
        ("DualCranePlant", {"ds1": -3.0}, ["'ds1' = -3.0"]),
        ("LuffActuator", {"damping": 0.0}, ["'damping' = 0.0"]),
        ("ShipMotion", {"ramp_time": float("nan")}, ["'ramp_time' = nan"]),
    ]
    for rnd in range(3):  # repeated in one process: no refcount trouble on the error path
        for name, values, needles in cases:
            inst = Instance(fmus[name], name=f"bad{rnd}").setup(0.75, **values)
            assert status_of(inst.fmu.exitInitializationMode) == ERROR, (name, values)
            errors = inst.messages(ERROR)
            assert len(errors) == 1, inst.logs
            assert "at t=0.75" in errors[0] and all(n in errors[0] for n in needles), errors[0]
            inst.fmu.freeInstance()
            gc.collect()
    t0, h = 2.0, 0.05
    for name, values, nan_input in (("DualCranePlant", plant_inputs(t0), "Lh1_dot"),
                                    ("IKController", ik_inputs(t0), "payload_z"),
                                    ("HoistActuator", {}, "rate_command_dot")):
        inst = Instance(fmus[name]).init(t0, **values)
        try:
            assert inst.try_step(t0, h) == OK
            inst.set(nan_input, float("nan"))
            assert inst.try_step(t0 + h, h) == ERROR
            msg = inst.messages(ERROR)[-1]
            assert f"at t={t0 + h!r}:" in msg and f"{nan_input}=nan" in msg, msg
        finally:
            inst.free()


def test_two_fmus_with_the_same_adapter_module_name_are_refused_clearly(tmp_path):
    """pythonfmu silently used the first FMU's module (issue #228); the wrapper refuses."""
    src = RAISER_SRC.replace("class ToyRaiser(", "class {cls}(")
    built = []
    for cls in ("SameA", "SameB"):
        d = tmp_path / cls
        d.mkdir()
        (d / "same_name.py").write_text(src.replace("{cls}", cls))
        built.append(fmubuild.build_fmu(d / "same_name.py", tmp_path / "out"))
    out = run_py("""
        a = H.Instance(sys.argv[1], name="a").init()
        logs, err = [], None
        try:
            H.Instance(sys.argv[2], name="b", logs=logs)
        except Exception as e:
            err = str(e)
        a.step(0.0, 0.1)
        print(json.dumps([err, logs, a.get("n")]))
        a.free()
    """, *built)
    err, logs, n = out
    assert err == "Failed to instantiate model" and n == 1
    assert any(s == FATAL and "a different module 'same_name' is already loaded" in m for s, _, m in logs), logs


HELPER_ADAPTER = '''
from pythonfmu import Fmi2Slave
from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from shared_helper import FACTOR  # noqa: E402  (shipped in resources/)


class {cls}(Fmi2Slave):
    """y = FACTOR (from its helper module)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmuvars.register(self, "y", "output", "continuous", "1", "the helper's factor", getter=lambda: FACTOR,
                         depends_on=())

    def do_step(self, current_time, step_size):
        return True
'''


def test_a_helper_module_of_another_fmu_with_the_same_name_is_refused(tmp_path):
    """Two FMUs (different adapters) whose helper modules share a name but not their code:
    the second would import the first one's helper, so its instantiation is refused."""
    built = []
    for cls, factor in (("HelperA", 1.0), ("HelperB", 2.0)):
        d = tmp_path / cls
        d.mkdir()
        (d / f"{cls.lower()}.py").write_text(HELPER_ADAPTER.format(cls=cls))
        (d / "shared_helper.py").write_text(f"FACTOR = {factor!r}\n")
        built.append(fmubuild.build_fmu(d / f"{cls.lower()}.py", tmp_path / "out",
                                        project_files=[d / "shared_helper.py"]))
    out = run_py("""
        a = H.Instance(sys.argv[1], name="a").init()
        logs, err = [], None
        try:
            H.Instance(sys.argv[2], name="b", logs=logs)
        except Exception as e:
            err = str(e)
        print(json.dumps([err, logs, a.get("y")]))
        a.free()
    """, *built)
    err, logs, y = out
    assert err == "Failed to instantiate model" and y == 1.0
    assert any(s == FATAL and "a different module 'shared_helper' is already loaded" in m
               and "built from the same sources" in m for s, _, m in logs), logs


def _garbage_actuator_step(self, u, h, t=None, u_dot=0.0):
    self.x = [1.0e6, -1.0e6, 42.0]
    return self.x


def _garbage_plant_step(self, t, h, ship0, crane0):
    self.y = tuple(float(v) + 1.0 for v in self.y)
    return self.y


def test_fmus_run_their_own_core_when_the_host_core_is_changed(fmus, monkeypatch):
    """The host (this test process) has dualcrane imported; its core is made to return
    garbage in place. The FMUs run the copy they ship, so their outputs stay equal, to the
    last bit, to those of an undisturbed run."""
    import sys

    import dualcrane.core.actuators as host_actuators
    import dualcrane.core.plant as host_plant

    cases = {n: C_HOST_CASES()[n] for n in ("LuffActuator", "DualCranePlant")}
    before = {n: run_fmpy(fmus[n], *case) for n, case in cases.items()}
    monkeypatch.setattr(host_actuators.Actuator, "step", _garbage_actuator_step)
    monkeypatch.setattr(host_plant.PlantSimulator, "step", _garbage_plant_step)
    act = host_actuators.Actuator(0.5)
    act.step(0.1, 0.01)
    assert list(act.x) == [1.0e6, -1.0e6, 42.0]  # the host's core is broken now
    after = {n: run_fmpy(fmus[n], *case) for n, case in cases.items()}
    assert after == before
    assert all(len(rows) > 2 and rows[-1] != rows[0] for rows in before.values())  # something moved
    # the adapters' core is the FMU's vendored package, not the host's
    stamp = fmubuild.read_fmu_stamp(fmus["LuffActuator"])
    assert sys.modules["actuator_channel"].Actuator.__module__ == f"{stamp['package']}.core.actuators"
    assert sys.modules["dualcrane_plant"].core_plant.__name__ == f"{stamp['package']}.core.plant"


# --------------------------------------------------------------------------------------
# FMU state and reset
# --------------------------------------------------------------------------------------
def test_state_in_place_update_serialization_header_and_reset(fmus, raiser_fmu):
    t0, h = 2.0, 0.05
    p = Instance(fmus["DualCranePlant"]).init(t0, **plant_inputs(t0))
    r = Instance(raiser_fmu).init()
    try:
        lib, comp = p.fmu.dll, p.fmu.component
        state = fmi2FMUstate()
        assert lib.fmi2GetFMUstate(comp, ctypes.byref(state)) == OK
        first_ptr = state.value
        rows = []
        for k in range(3):
            p.set_many(plant_inputs(t0 + k * h))
            p.step(t0 + k * h, h)
            rows.append(p.get_many(PLANT_OUT))
        # FMI 2.0: a non-NULL *FMUstate is updated in place (same pointer, new content)
        assert lib.fmi2GetFMUstate(comp, ctypes.byref(state)) == OK and state.value == first_ptr
        p.set_many(plant_inputs(t0 + 3 * h))
        p.step(t0 + 3 * h, h)
        after = p.get_many(PLANT_OUT)
        p.fmu.setFMUstate(state)
        p.set_many(plant_inputs(t0 + 3 * h))
        p.step(t0 + 3 * h, h)
        assert p.get_many(PLANT_OUT) == after  # bit-identical
        blob = p.fmu.serializeFMUstate(state)
        assert bytes(blob).startswith(b"pyfmi2-state\nDualCranePlant\n")
        size = ctypes.c_size_t()
        assert lib.fmi2SerializedFMUstateSize(comp, state, ctypes.byref(size)) == OK and size.value == len(blob)
        small = (ctypes.c_char * 4)()
        assert lib.fmi2SerializeFMUstate(comp, state, small, 4) == ERROR
        assert "too small" in p.messages(ERROR)[-1]
        # another FMU's state is refused with a clear message
        assert status_of(r.fmu.deSerializeFMUstate, blob) == ERROR
        assert "belongs to 'DualCranePlant', this is 'ToyRaiser'" in r.messages(ERROR)[-1]
        s2 = p.fmu.deSerializeFMUstate(blob)
        p.fmu.setFMUstate(s2)
        p.set_many(plant_inputs(t0 + 3 * h))
        p.step(t0 + 3 * h, h)
        assert p.get_many(PLANT_OUT) == after
        p.fmu.freeFMUstate(s2)
        p.fmu.freeFMUstate(state)
        # fmi2Reset: a fresh slave; the same run gives the same numbers as the first time
        p.fmu.reset()
        p.init(t0, **plant_inputs(t0))
        again = []
        for k in range(3):
            p.set_many(plant_inputs(t0 + k * h))
            p.step(t0 + k * h, h)
            again.append(p.get_many(PLANT_OUT))
        assert again == rows
    finally:
        p.free()
        r.free()


def test_many_instantiate_free_cycles_in_one_fmpy_process(fmus, raiser_fmu):
    """30 rounds x (every subsystem FMU stepped + a failing initialization + a failing step),
    in one fresh fmpy process with gc.collect(); rc 0 and the numbers do not drift."""
    paths = {n: str(p) for n, p in fmus.items()}
    paths["ToyRaiser"] = str(raiser_fmu)
    out = run_py("""
        import gc
        paths = json.loads(sys.argv[1])
        unzips = {n: H.extract(p) for n, p in paths.items()}
        seen = {}
        n = 0
        for rnd in range(30):
            for name, path in paths.items():
                inst = H.Instance(path, unzip_dir=unzips[name], name=f"i{n}").init()
                inst.step(0.0, 0.01)
                v = [o.valueReference for o in inst.md.modelVariables if o.causality == "output"][:3]
                seen.setdefault(name, inst.fmu.getReal(v) if name != "ToyRaiser" else None)
                assert (inst.fmu.getReal(v) if name != "ToyRaiser" else None) == seen[name]
                inst.free()
                n += 1
            bad = H.Instance(paths["ToyRaiser"], unzip_dir=unzips["ToyRaiser"], name="bad").setup(
                fail_in="exit_initialization_mode")
            try:
                bad.fmu.exitInitializationMode()
            except H.FMICallException as e:
                assert e.status == H.ERROR
            bad.set("fail_in", "do_step")
            assert bad.try_step(0.0, 0.1) == H.ERROR
            bad.fmu.freeInstance()
            gc.collect()
        print(json.dumps(n))
    """, __import__("json").dumps(paths))
    assert out == 30 * len(paths)  # the subsystem FMUs (incl. HoldController) + ToyRaiser


# --------------------------------------------------------------------------------------
# a plain C host
# --------------------------------------------------------------------------------------
def _host_env():
    """No LD_PRELOAD, no PYTHONPATH/PYTHONHOME, no venv on PATH."""
    return {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8"}


def _host_args(md, params, inputs, outputs):
    v = {x.name: x for x in md.modelVariables}
    args = []
    for name, value in params.items():
        x = v[name]
        flag = {"Real": "-p", "Boolean": "-b", "String": "-s"}[x.type]
        text = str(int(bool(value))) if x.type == "Boolean" else (repr(float(value)) if x.type == "Real" else value)
        args += [flag, f"{x.valueReference}={text}"]
    for name, value in inputs.items():
        args += ["-u", f"{v[name].valueReference}={float(value)!r}"]
    for name in outputs:
        args += ["-o", str(v[name].valueReference)]
    return args


def run_c_host(chost, fmu, tmp_path, t0, h, n, params=(), inputs=(), outputs=(), extra=(), cycles=1):
    params, inputs = dict(params), dict(inputs)
    unzip = tmp_path / f"{Path(fmu).stem}_c"
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
    md = read_model_description(str(fmu))
    so = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    cmd = [str(chost), str(so), (unzip / "resources").as_uri(), md.guid, repr(t0), repr(h), str(n),
           "-c", str(cycles), *extra, *_host_args(md, params, inputs, outputs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_host_env(), cwd=str(tmp_path), timeout=300)
    assert proc.returncode == 0, f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    assert proc.stdout.rstrip().endswith("done"), proc.stdout
    return proc.stdout.splitlines()


def numbers(lines):
    """[[init outputs], [t, outputs after step 0], ...] of the first cycle."""
    out = []
    for ln in lines:
        if ln == "cycle 1":
            break
        parts = ln.split()
        if parts[0] == "init":
            out.append([float(x) for x in parts[1:]])
        elif parts[0] == "step":
            out.append([float(x) for x in parts[3:]])
    return out


def run_fmpy(fmu, t0, h, n, params, inputs, outputs):
    inst = Instance(fmu, name="py").setup(t0, **params)
    try:
        inst.fmu.exitInitializationMode()
        rows = [inst.get_many(outputs)]
        for k in range(n):
            inst.set_many(inputs)
            inst.step(t0 + k * h, h)
            rows.append(inst.get_many(outputs))
        return rows
    finally:
        inst.free()


def C_HOST_CASES():
    t0 = 2.0
    u, udot = command(3)
    return {
        "LuffActuator": (t0, 0.01, 40, {"position0": 0.6, "bandwidth": 40.0, "damping": 0.7},
                         {"rate_command": u, "rate_command_dot": udot}, ("position", "rate", "acceleration")),
        "HoistActuator": (0.0, 0.02, 30, {"position0": 19.0, "bandwidth": 20.0},
                          {"rate_command": -0.4}, ("position", "rate", "acceleration")),
        "DualCranePlant": (t0, 0.05, 10, {**plant_inputs(t0), "c_z": 50.0, "extrapolation": "taylor",
                                          "start_in_equilibrium": True},
                           plant_inputs(t0), PLANT_OUT),
        "ShipMotion": (0.4, 0.05, 20, SHIP_PARAMS, {}, SHIP_OUT),
        "IKController": (t0, 0.05, 5, {**ik_inputs(t0), "payload_sensing": "reference"}, ik_inputs(t0),
                         IK_OUT + ("payload_x_ctrl",)),
    }


@pytest.mark.parametrize("name", ["LuffActuator", "HoistActuator", "DualCranePlant", "ShipMotion", "IKController"])
def test_c_host_without_preload_or_pythonpath_matches_fmpy(fmus, chost, tmp_path, name):
    t0, h, n, params, inputs, outputs = C_HOST_CASES()[name]
    got = numbers(run_c_host(chost, fmus[name], tmp_path, t0, h, n, params, inputs, outputs))
    want = run_fmpy(fmus[name], t0, h, n, params, inputs, outputs)
    assert len(got) == len(want) == n + 1
    for k, (a, b) in enumerate(zip(got, want)):
        assert len(a) == len(b) == len(outputs)
        for j, (x, y) in enumerate(zip(a, b)):
            assert (math.isnan(x) and math.isnan(y)) or close(x, y), (name, k, outputs[j], x, y)
    assert any(row != want[0] for row in want[1:])  # something moved


def test_c_host_gets_the_errors_and_survives_dlclose_cycles(fmus, chost, tmp_path):
    plant = fmus["DualCranePlant"]
    t0 = 2.0
    # a bad parameter: fmi2Error, message naming it (loggingOn false: errors pass anyway)
    lines = run_c_host(chost, plant, tmp_path, t0, 0.05, 3, {**plant_inputs(t0), "mp": float("nan")})
    assert "status fmi2ExitInitializationMode 3" in lines
    assert any(ln.startswith("log 3 logStatusError ") and "parameter 'mp' = nan" in ln and "at t=2.0" in ln
               for ln in lines), lines
    # a NaN input in doStep: fmi2Error with the time
    lines = run_c_host(chost, plant, tmp_path, t0, 0.05, 3, plant_inputs(t0),
                       {**plant_inputs(t0), "x_s_dot": float("nan")}, ("payload_x",), extra=("-l",))
    bad = [ln for ln in lines if ln.startswith("log 3 ")]
    assert "status fmi2DoStep 3" in lines and len(bad) == 1
    assert "x_s_dot=nan" in bad[0] and "at t=2.0:" in bad[0]
    # the slack cable
    lines = run_c_host(chost, plant, tmp_path, t0, 0.05, 3, plant_inputs(t0),
                       {**plant_inputs(t0), "Lh2_ddot": 20.0}, ("payload_x",))
    assert "status fmi2DoStep 3" in lines
    assert any("cable 2 went slack" in ln and "at t=2.0:" in ln for ln in lines if ln.startswith("log 3 ")), lines
    # dlopen .. dlclose five times in one process (numpy/scipy stay loaded, Python stays up)
    t0, h, n, params, inputs, outputs = C_HOST_CASES()["DualCranePlant"]
    lines = run_c_host(chost, plant, tmp_path, t0, h, 3, params, inputs, outputs, cycles=5)
    assert sum(ln.startswith("cycle ") for ln in lines) == 5
    cycles, current = [], None
    for ln in lines:
        if ln.startswith("cycle "):
            current = []
            cycles.append(current)
        elif ln != "done":
            current.append(ln)
    assert len(cycles) == 5 and len(cycles[0]) == 4 and all(c == cycles[0] for c in cycles)  # same numbers


def test_c_host_reports_missing_recorded_site_packages(fmus, chost, tmp_path):
    """An FMU moved to a machine without the recorded site-packages says why it fails."""
    fmu = fmus["LuffActuator"]
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "resources/python_env.txt":
                data = b"python_version=3.11.0\nsite=/nonexistent/site-packages\n"
            zout.writestr(item, data)
    lines = run_c_host(chost, broken, tmp_path, 0.0, 0.01, 1, {}, {}, ("position",), extra=("-l",))
    text = "\n".join(lines)
    # numpy may still be found through the base installation's site-packages; either way the
    # missing directory is reported
    assert "recorded site-packages directory '/nonexistent/site-packages' does not exist" in text


# --------------------------------------------------------------------------------------
# fallback
# --------------------------------------------------------------------------------------
def test_fallback_to_pythonfmus_binary(tmp_path, monkeypatch):
    import pythonfmu

    toy = ROOT / "fmus" / "_toy" / "toy.py"
    shipped = (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
               / "libpythonfmu-export.so").read_bytes()
    explicit = fmubuild.build_fmu(toy, tmp_path / "explicit", wrapper="pythonfmu")
    with zipfile.ZipFile(explicit) as zf:
        assert zf.read("binaries/linux64/ToyLag.so") == shipped
        assert "resources/python_env.txt" not in zf.namelist()
    assert "pyfmi2" not in read_model_description(str(explicit)).generationTool
    monkeypatch.setattr(fmubuild, "find_c_compiler", lambda info=None: None)
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        auto = fmubuild.build_fmu(toy, tmp_path / "auto")
    with zipfile.ZipFile(auto) as zf:
        assert zf.read("binaries/linux64/ToyLag.so") == shipped
    with pytest.raises(RuntimeError, match="wrapper='own' requested"):
        fmubuild.build_fmu(toy, tmp_path / "own", wrapper="own")
    with pytest.raises(ValueError, match="wrapper must be"):
        fmubuild.build_fmu(toy, tmp_path / "x", wrapper="cpp")
    # the pythonfmu-binary FMU still runs (in a subprocess: its error path is unsafe)
    proc = run_py("""
        inst = H.Instance(sys.argv[1]).init(tau=0.5, u=1.0); inst.step(0.0, 0.5)
        print(json.dumps(inst.get("y"))); inst.free()
    """, explicit)
    assert abs(proc - (1.0 - math.exp(-1.0))) < 1e-12
