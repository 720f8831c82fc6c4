"""Host-side helpers for tests/fmu/test_fmus.py: one FMU2Slave instance with a capturing
logger and typed get/set by variable name. Must not import dualcrane (the error tests
load it by path in a subprocess)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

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
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4


class Instance:
    """One co-simulation instance; loggingOn=True because pythonfmu forwards log messages
    (even errors) only then.

    The logger is called directly, without fmpy's ``addLoggerProxy``: that native proxy
    keeps ONE Python logger per process, so with several live instances every message
    would land in the last-created instance's list. The messages of these FMUs carry no
    printf arguments (fmuvars doubles '%'), so '%%' is undone here instead."""

    def __init__(self, fmu_path, unzip_dir=None, name="inst", logs=None, logging_on=True):
        self.md = read_model_description(str(fmu_path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzip = str(unzip_dir or extract(str(fmu_path)))
        self.logs = [] if logs is None else logs
        self.raw_logs = []  # (status, category, message exactly as passed to the logger)
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def _log(self, env, name, status, category, message):
        self.raw_logs.append((status, (category or b"").decode(), message.decode()))
        self.logs.append((status, (category or b"").decode(), message.decode().replace("%%", "%")))

    def messages(self, status=None):
        return [m for s, _, m in self.logs if status is None or s == status]

    def set(self, name, value):
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif v.type == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setString(vr, [str(value)])

    def set_many(self, values):
        for k, x in values.items():
            self.set(k, x)

    def get(self, name):
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            return self.fmu.getReal(vr)[0]
        if v.type == "Integer":
            return self.fmu.getInteger(vr)[0]
        if v.type == "Boolean":
            return self.fmu.getBoolean(vr)[0]
        return self.fmu.getString(vr)[0].decode()

    def get_many(self, names):
        return [self.get(n) for n in names]

    def setup(self, start_time=0.0, **values):
        """setupExperiment + enterInitializationMode + set values (no exit)."""
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set_many(values)
        return self

    def init(self, start_time=0.0, **values):
        self.setup(start_time, **values)
        self.fmu.exitInitializationMode()
        return self

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def try_step(self, t, h):
        """doStep; returns the FMI status (0 = OK)."""
        try:
            self.step(t, h)
            return OK
        except FMICallException as e:
            return e.status

    def free(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()


def run_py(code, *args, timeout=120):
    """Run code in a fresh interpreter with `H` = this module (for calls that end in
    fmi2Fatal: pythonfmu 0.7.0 has a reference-counting bug on that path)."""
    prelude = textwrap.dedent(f"""
        import importlib.util, json, sys
        import dualcrane
        _s = importlib.util.spec_from_file_location("fmu_helpers_sub", {str(HERE)!r})
        H = importlib.util.module_from_spec(_s); _s.loader.exec_module(H)
    """)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(ROOT / "src")
    proc = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)] + [str(a) for a in args],
                          capture_output=True, text=True, timeout=timeout, env=env, cwd=str(ROOT))
    assert proc.returncode == 0, f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])
