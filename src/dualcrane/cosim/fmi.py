"""FMI 2.0 co-simulation FMUs as the master uses them: checked files, instances, and raw
calls.

:func:`read_fmu` checks an FMU file before anything runs and names the file and the fault:
empty, not a zip archive, truncated, no ``modelDescription.xml``, a model description
that is not FMI 2.0 co-simulation, no binary for this platform.

:class:`Instance` wraps one fmpy ``FMU2Slave`` but calls the FMI functions through the
ctypes function objects fmpy has already set up (``FMU2Slave._functions``): the master's
per-step calls pass preallocated arrays and check the returned status themselves, with
none of fmpy's per-call conversions.  Every status above fmi2Warning becomes a
:class:`MasterError` naming the instance, the FMI function, the time and what the FMU
logged.  Each instance has its own logger callback (fmpy's logger proxy keeps one per
process).
"""

from __future__ import annotations

import ctypes
import platform
import sys
from pathlib import Path

from dualcrane.core.errors import DualCraneError

STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}


class MasterError(DualCraneError, RuntimeError):
    """The co-simulation failed; ``instance`` and ``time`` say where and when.  Exit code 1:
    the run had started and stopped early (the rows computed are kept)."""

    exit_code = 1

    def __init__(self, message, instance=None, time=None):
        super().__init__(message)
        self.instance = instance
        self.time = time


class InitializationError(MasterError):
    """An FMU refused its parameters or inputs during initialization: nothing was simulated
    (exit code 2, like any other bad input)."""

    exit_code = 2


def platform_folder() -> str:
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = platform.system()
    return {"Linux": "linux", "Windows": "win", "Darwin": "darwin"}.get(system, system.lower()) + bits


def read_fmu(path: Path, what: str):
    """fmpy's ModelDescription of an FMU file, checked for what this master runs; ``what``
    names it in errors (e.g. "component 'plant' (file.ssd:12)")."""
    from dualcrane.cosim import ssp
    path = Path(path)
    root = ssp.read_fmu_model_description(path, "FMU")  # empty / not a zip / no modelDescription.xml
    version = root.get("fmiVersion")
    if root.tag != "fmiModelDescription":
        raise ssp.SystemFileError(f"{what}: {path}: modelDescription.xml is not an FMI model description "
                                  f"(root element {root.tag!r})")
    if version != "2.0":
        raise ssp.SystemFileError(f"{what}: {path} is an FMI {version} FMU; this master runs FMI 2.0 co-simulation "
                                  "FMUs")
    cs = root.find("CoSimulation")
    if cs is None:
        raise ssp.SystemFileError(f"{what}: {path} has no CoSimulation interface (model exchange only); this master "
                                  "runs co-simulation FMUs")
    from fmpy import read_model_description
    try:
        md = read_model_description(str(path), validate=True)
    except Exception as exc:  # noqa: BLE001 - fmpy raises ValidationError, ValueError, KeyError, ...
        text = str(exc).strip().replace("\n", "\n  ")
        raise ssp.SystemFileError(f"{what}: {path}: invalid modelDescription.xml: {text}") from None
    ident = md.coSimulation.modelIdentifier
    import zipfile
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    folder = platform_folder()
    ext = {"linux": ".so", "win": ".dll", "darwin": ".dylib"}.get(folder[:-2], ".so")
    binary = f"binaries/{folder}/{ident}{ext}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise ssp.SystemFileError(f"{what}: {path} has no binary for this platform ({binary}; the FMU has "
                                  f"{', '.join(have) or 'no binaries'})")
    return md


class Instance:
    """One instance of an FMU, with raw FMI calls (see the module docstring)."""

    def __init__(self, name: str, fmu_path: Path, unzip_dir: str, md, origin: str = ""):
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        self.name = name
        self.fmu_path = Path(fmu_path)
        self.md = md
        self.origin = origin
        self.vars = {v.name: v for v in md.modelVariables}
        self.outputs = [v for v in md.modelVariables if v.causality == "output"]
        self.inputs = [v for v in md.modelVariables if v.causality == "input"]
        self.logs = []
        self.state = "loaded"
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=md.coSimulation.modelIdentifier,
                                 instanceName=name)
        except Exception as exc:  # noqa: BLE001 - OSError from dlopen, AttributeError for a missing function
            from dualcrane.cosim import ssp
            raise ssp.SystemFileError(f"{origin or name}: the binary of {self.fmu_path} cannot be loaded: "
                                      f"{type(exc).__name__}: {exc}") from None
        self.f = self.fmu._functions
        n = len(self.logs)
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        except Exception as exc:  # noqa: BLE001 - fmpy raises Exception("Failed to instantiate model")
            msgs = self.messages(n)
            raise InitializationError(f"{name}: fmi2Instantiate failed ({exc})"
                                      + (": " + " | ".join(msgs) if msgs else " (the FMU logged no message)"),
                                      name, None) from None
        self.c = self.fmu.component
        self.state = "instantiated"
        self.error_class = InitializationError

    # --- logging and status ------------------------------------------------------------
    def _log(self, env, name, status, category, message):
        text = message.decode(errors="replace").replace("%%", "%") if message else ""
        self.logs.append((status, (category or b"").decode(errors="replace"), text))

    def messages(self, since=0):
        return [m for _, _, m in self.logs[since:]]

    def fail(self, function: str, status: int, t, since: int = 0):
        msgs = self.messages(since)
        at = "" if t is None else f" at t={t:.6g} s"
        raise self.error_class(f"{self.name}: {function} returned {STATUS.get(status, status)}{at}"
                               + (": " + " | ".join(msgs) if msgs else " (the FMU logged no message)"),
                               self.name, t)

    def call(self, function: str, t, *args):
        """A raw FMI call with this instance's component as first argument."""
        n = len(self.logs)
        st = self.f[function](self.c, *args)
        if st > 1:
            self.fail(function, st, t, n)
        return st

    # --- the state machine -------------------------------------------------------------
    def setup_experiment(self, start: float, stop: float | None, tolerance: float | None = None):
        self.call("fmi2SetupExperiment", start, tolerance is not None, tolerance or 0.0, start, stop is not None,
                  stop if stop is not None else 0.0)

    def enter_initialization(self, t):
        self.call("fmi2EnterInitializationMode", t)
        self.state = "initialization"

    def exit_initialization(self, t):
        self.call("fmi2ExitInitializationMode", t)
        self.state = "step"
        self.error_class = MasterError

    def do_step(self, t: float, h: float):
        self.call("fmi2DoStep", t, t, h, 1)

    def terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated): after fmi2Discard from fmi2DoStep, whether
        the FMU asks to end the simulation (FMI 2.0, 4.2.3)."""
        value = ctypes.c_int(0)
        try:
            st = self.f["fmi2GetBooleanStatus"](self.c, 3, ctypes.byref(value))
        except Exception:  # noqa: BLE001
            return False
        return st <= 1 and bool(value.value)

    def close(self):
        """Terminate (if stepping without error) and free; never raises."""
        if self.state in ("loaded", "freed"):
            return
        try:
            if self.state == "step":
                self.f["fmi2Terminate"](self.c)
        except Exception:  # noqa: BLE001 - best effort after an error
            pass
        try:
            self.f["fmi2FreeInstance"](self.c)
        except Exception:  # noqa: BLE001
            pass
        self.state = "freed"

    # --- values (the slow, general path: initialization, parameters) -------------------
    def set_values(self, variables, values, t=None):
        """Set variables of any types (grouped by type, in order)."""
        groups = {}
        for v, x in zip(variables, values):
            groups.setdefault(wire_type(v.type), []).append((v.valueReference, x))
        for typ, items in groups.items():
            n = len(items)
            vr = (ctypes.c_uint * n)(*[i[0] for i in items])
            if typ == "Real":
                self.call("fmi2SetReal", t, vr, n, (ctypes.c_double * n)(*[float(i[1]) for i in items]))
            elif typ == "Integer":
                self.call("fmi2SetInteger", t, vr, n, (ctypes.c_int * n)(*[int(i[1]) for i in items]))
            elif typ == "Boolean":
                self.call("fmi2SetBoolean", t, vr, n, (ctypes.c_int * n)(*[1 if i[1] else 0 for i in items]))
            else:
                data = [to_bytes(i[1]) for i in items]
                self.call("fmi2SetString", t, vr, n, (ctypes.c_char_p * n)(*data))

    def get_values(self, variables, t=None) -> list:
        """Values of variables of any types, in order (Real float, Integer int, Boolean
        bool, String str)."""
        out = [None] * len(variables)
        groups = {}
        for i, v in enumerate(variables):
            groups.setdefault(wire_type(v.type), []).append((i, v.valueReference))
        for typ, items in groups.items():
            n = len(items)
            vr = (ctypes.c_uint * n)(*[x[1] for x in items])
            if typ == "Real":
                buf = (ctypes.c_double * n)()
                self.call("fmi2GetReal", t, vr, n, buf)
                vals = list(buf)
            elif typ == "Integer":
                buf = (ctypes.c_int * n)()
                self.call("fmi2GetInteger", t, vr, n, buf)
                vals = list(buf)
            elif typ == "Boolean":
                buf = (ctypes.c_int * n)()
                self.call("fmi2GetBoolean", t, vr, n, buf)
                vals = [bool(x) for x in buf]
            else:
                buf = (ctypes.c_char_p * n)()
                self.call("fmi2GetString", t, vr, n, buf)
                vals = [from_bytes(x) for x in buf]
            for (i, _), x in zip(items, vals):
                out[i] = x
        return out


def wire_type(fmi_type: str) -> str:
    """The FMI 2.0 access type of a variable type (Enumeration goes through Integer)."""
    return "Integer" if fmi_type == "Enumeration" else fmi_type


def to_bytes(value) -> bytes:
    if isinstance(value, bytes):
        return value
    return str(value).encode("utf-8")


def from_bytes(value) -> str:
    """fmi2GetString gives bytes (fmpy) or None for a NULL pointer."""
    if value is None:
        return ""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return str(value)
