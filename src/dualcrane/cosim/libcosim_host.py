"""Run an SSP system (folder with ``SystemStructure.ssd``, ``.ssp`` archive or an
``OspSystemStructure.xml``) in libcosim through libcosimpy, and record its outputs.

libcosim is a C++ host with its own FMI importer and a Jacobi master (all slaves
``doStep`` in parallel, then all transfers); our FMUs run in it because their wrapper
links libpython (``fmus/README.md``).  Every run goes to a **child process**
(:func:`run_libcosim`): libcosim's worker threads and the FMUs' embedded interpreter
then never meet the caller's fmpy instances, and a crash of the host cannot take the
caller down.

libcosimpy hides libcosim's errors (constructors return None or assert, stepping
returns a bool, and an FMU error during initialization even ends the process through
``std::terminate``); here every failure is turned into a :class:`LibcosimError` with
``cosim_last_error_message()`` (``libcosimpy._internal.get_last_error_message``), the
execution status' error code, and the host log (libcosim logs FMU messages to stderr at
the level set by ``cosim_log_set_output_level``, WARNING here).

Times cross the API in integer nanoseconds (``round(t * 1e9)``).  Samples are read with
``cosim_observer_slave_get_real_samples`` directly: libcosimpy's
``time_series_real_samples`` trims its result by counting zero step numbers, which drops
the last sample because step 0 is a legitimate step number.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from dualcrane.core.errors import DualCraneError

NS = 1_000_000_000


class LibcosimError(DualCraneError, RuntimeError):
    """libcosim refused the system or failed while running it."""


def available() -> str | None:
    """None if libcosimpy imports (and its libcosimc loads), else the reason."""
    try:
        from libcosimpy._internal import libcosimc
        libcosimc()
    except Exception as exc:  # noqa: BLE001 - any import/load problem is a reason
        return f"libcosimpy not usable: {type(exc).__name__}: {exc}"
    return None


def to_ns(t: float) -> int:
    return int(round(float(t) * NS))


# --------------------------------------------------------------------------------------
# the child process
# --------------------------------------------------------------------------------------
def _child(spec: dict) -> dict:
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message, libcosimc, wrap_function

    log_output_level(getattr(CosimLogLevel, spec.get("log_level", "WARNING")))
    path, step_ns, stop_ns = spec["path"], spec["step_ns"], spec["stop_ns"]

    def fail(what):
        raise LibcosimError(f"libcosim: {what}: {get_last_error_message() or '(no error message)'}")

    try:
        if spec["kind"] == "osp":
            ex = CosimExecution.from_osp_config_file(path)
        else:
            ex = CosimExecution.from_ssp_file(path, step_size=step_ns) if step_ns else \
                CosimExecution.from_ssp_file(path)
    except AssertionError:
        fail(f"loading {path}")
    if not ex:
        fail(f"loading {path}")
    obs = CosimObserver.create_time_series()
    if not ex.add_observer(obs):
        fail("adding the time series observer")
    record = spec.get("record")
    slaves = {}
    for info in ex.slave_infos():
        name = info.name.decode()
        slaves[name] = (info.index, {v.name.decode(): (v.reference, v.type, v.causality)
                                     for v in ex.slave_variables(info.index)})
    columns = []
    if record is None:
        for name, (idx, vs) in slaves.items():
            for vname, (ref, typ, caus) in vs.items():
                if typ == CosimVariableType.REAL.value and caus == CosimVariableCausality.OUTPUT.value:
                    columns.append((name, vname))
    else:
        for col in record:
            name, _, vname = col.partition(".")
            if name not in slaves or vname not in slaves[name][1]:
                raise LibcosimError(f"cannot record {col!r}: no such instance.variable in libcosim's model")
            columns.append((name, vname))
    for name, vname in columns:
        idx, vs = slaves[name]
        if not obs.start_time_series(idx, vs[vname][0], CosimVariableType.REAL):
            fail(f"observing {name}.{vname}")
    if not ex.simulate_until(stop_ns):
        st = ex.status()
        fail(f"simulate_until({stop_ns} ns) stopped at t = {st.current_time / NS} s (error code {st.error_code})")
    n = int(round(stop_ns / (spec["step_ns"] or spec["default_step_ns"]))) + 1
    get = wrap_function(libcosimc(), "cosim_observer_slave_get_real_samples", c_int64,
                        [POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t, POINTER(c_double),
                         POINTER(c_int64), POINTER(c_int64)])
    obs_ptr = obs.ptr() if callable(obs.ptr) else obs.ptr
    out, times = {}, None
    for name, vname in columns:
        idx, vs = slaves[name]
        vals, steps, tps = (c_double * n)(), (c_int64 * n)(), (c_int64 * n)()
        got = get(obs_ptr, idx, vs[vname][0], 0, n, vals, steps, tps)
        if got < 0:
            fail(f"reading the samples of {name}.{vname}")
        if times is None:
            times = [tps[i] for i in range(got)]
        out[f"{name}.{vname}"] = [vals[i] for i in range(got)]
    del obs, ex  # free (terminate the FMUs) while the interpreter is fully alive
    return {"time_ns": times or [], "columns": out}


def _child_main(spec_path, out_path):
    spec = json.loads(Path(spec_path).read_text())
    try:
        res = _child(spec)
    except LibcosimError as exc:
        res = {"error": str(exc)}
    Path(out_path).write_text(json.dumps(res))
    import gc
    gc.collect()


def run_libcosim(path, *, stop_time: float, step: float | None = 0.01, record=None, osp: bool = False,
                 log_level: str = "WARNING", timeout: float = 600.0) -> dict:
    """Run ``path`` (system folder, ``.ssd``, ``.ssp`` or, with ``osp=True``, an
    ``OspSystemStructure.xml`` or its folder) in libcosim from 0 to ``stop_time``.

    step: the fixed step (s) passed to libcosim, or None for the file's own
    (``osp:FixedStepAlgorithm baseStepSize`` / ``BaseStepSize``).  record: list of
    'instance.variable' (default: every Real output).  Returns ``{"time": array, name:
    array, ..., "_log": host stderr}``; raises :class:`LibcosimError` with libcosim's last
    error message and the log."""
    path = Path(path)
    if not osp and path.is_dir():
        path = path / "SystemStructure.ssd" if (path / "SystemStructure.ssd").exists() else path
    spec = {"path": str(path), "kind": "osp" if osp else "ssp", "step_ns": to_ns(step) if step else None,
            "default_step_ns": to_ns(0.01), "stop_ns": to_ns(stop_time), "record": record, "log_level": log_level}
    with tempfile.TemporaryDirectory(prefix="dualcrane_libcosim_") as tmp:
        sp, op = Path(tmp) / "spec.json", Path(tmp) / "out.json"
        sp.write_text(json.dumps(spec))
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME",)}
        proc = subprocess.run([sys.executable, "-c",
                               "import sys; from dualcrane.cosim.libcosim_host import _child_main; "
                               "_child_main(sys.argv[1], sys.argv[2])", str(sp), str(op)],
                              capture_output=True, text=True, timeout=timeout, env=env)
        log = (proc.stdout + proc.stderr).strip()
        if not op.exists():
            # libcosimc lets a cosim::error thrown while initializing/stepping escape
            # (std::terminate, exit -6); its text is the last "what():" line of the log
            what = [ln.split("what():", 1)[1].strip() for ln in log.splitlines() if "what():" in ln]
            head = f"libcosim: {what[-1]}" if what else "libcosim host process died"
            raise LibcosimError(f"{head} (host exit status {proc.returncode}, {path})\nhost log:\n{log}")
        res = json.loads(op.read_text())
    if "error" in res:
        raise LibcosimError(f"{res['error']}\nhost log:\n{log}")
    cols = {"time": np.asarray(res["time_ns"], dtype=np.int64) / NS}
    cols.update({k: np.asarray(v, dtype=float) for k, v in res["columns"].items()})
    cols["_log"] = log
    return cols
