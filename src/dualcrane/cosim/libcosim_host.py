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

Times cross the API in integer nanoseconds (``round(t * 1e9)``).  Real and Integer samples
are read from a buffered time-series observer whose buffer holds every sample of the run
(libcosimc's default buffer keeps only the last 10,000), with
``cosim_observer_slave_get_real_samples`` / ``_integer_samples`` directly: libcosimpy's
``time_series_real_samples`` trims its result by counting zero step numbers, which drops
the last sample because step 0 is a legitimate step number.  Boolean and String variables
have no time-series observer in libcosimc: they are read from a file observer's CSV (one
row per step, t0 included; libcosim does not quote that file, so a String holding a comma
or a line break cannot be read back).  The number of samples comes from the step actually used: the
one given, else the file's own (SSP DefaultExperiment osp:FixedStepAlgorithm, OSP
BaseStepSize).  Only the variables asked for are recorded (default: every Real output),
each column with its type (Integer int64, Boolean bool, String object arrays).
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
    """libcosim refused the system or failed while running it; ``columns``: the samples
    recorded before it stopped (None if it stopped before the first)."""

    def __init__(self, message, columns=None):
        super().__init__(message)
        self.columns = columns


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
    step_used_ns = spec.get("step_used_ns") or step_ns
    n = int(spec["samples"])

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
    obs = CosimObserver.create_time_series(buffer_size=n + 3)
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
    kinds = {}
    for name, vname in columns:
        idx, vs = slaves[name]
        typ = vs[vname][1]
        kind = {CosimVariableType.REAL.value: "Real", CosimVariableType.INTEGER.value: "Integer",
                CosimVariableType.BOOLEAN.value: "Boolean", CosimVariableType.STRING.value: "String"}[typ]
        kinds[f"{name}.{vname}"] = kind
        if kind in ("Real", "Integer"):
            if not obs.start_time_series(idx, vs[vname][0], CosimVariableType(typ)):
                fail(f"observing {name}.{vname}")
    file_dir = fobs = None
    if any(k in ("Boolean", "String") for k in kinds.values()):
        import tempfile
        file_dir = tempfile.mkdtemp(prefix="dualcrane_libcosim_log_")
        fobs = CosimObserver.create_to_dir(file_dir)
        if not ex.add_observer(fobs):
            fail("adding the file observer")
    stopped = None
    # the schedule (issue 15, `dualcrane.cosim.schedule.host_steps`): a value due at t_j is
    # given to the override manipulator after simulate_until(t_(j-1)); libcosim sets it on
    # the slave before its next step, so the outputs at t_j follow it, as in our master
    due = {}
    for j, inst, var, value in spec.get("schedule") or ():
        idx, vs = slaves[inst]
        due.setdefault(int(j), []).append((idx, vs[var][0], float(value)))
    if due:
        from libcosimpy.CosimManipulator import CosimManipulator
        man = CosimManipulator.create_override()
        if not ex.add_manipulator(man):
            fail("adding the override manipulator")
        for j in sorted(due):
            if (j - 1) * step_used_ns >= stop_ns:
                break  # due after the last step: it changes no row (simulate_until beyond the stop would fail)
            if j - 1 > 0 and not ex.simulate_until((j - 1) * step_used_ns):
                break  # the error is read below, as for the run's end
            for idx, ref, value in due[j]:
                if not man.slave_real_values(idx, [ref], [value]):
                    fail(f"setting slave {idx} variable {ref} = {value!r} at step {j}")
    if not ex.simulate_until(stop_ns):
        # keep the samples of the steps done: the caller gets the rows up to the stop with the error
        st = ex.status()
        stopped = (f"libcosim: simulate_until({stop_ns} ns) stopped at t = {st.current_time / NS} s (error code "
                   f"{st.error_code}): {get_last_error_message() or '(no error message)'}")
    getters = {}
    for kind, fname, ctype in (("Real", "cosim_observer_slave_get_real_samples", c_double),
                               ("Integer", "cosim_observer_slave_get_integer_samples", c_int)):
        getters[kind] = (wrap_function(libcosimc(), fname, c_int64,
                                       [POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t, POINTER(ctype),
                                        POINTER(c_int64), POINTER(c_int64)]), ctype)
    obs_ptr = obs.ptr() if callable(obs.ptr) else obs.ptr
    out, times = {}, None
    for name, vname in columns:
        key = f"{name}.{vname}"
        if kinds[key] not in getters:
            continue
        idx, vs = slaves[name]
        get, ctype = getters[kinds[key]]
        vals, steps, tps = (ctype * (n + 1))(), (c_int64 * (n + 1))(), (c_int64 * (n + 1))()
        got = get(obs_ptr, idx, vs[vname][0], 0, n + 1, vals, steps, tps)
        if got < 0:
            fail(f"reading the samples of {key}")
        if times is None:
            times = [tps[i] for i in range(got)]
        out[key] = [vals[i] for i in range(got)]
    del obs, ex, fobs  # free (terminate the FMUs) and close the file observer's files
    if file_dir is not None:
        import gc
        gc.collect()
        file_cols = _read_file_observer(file_dir, [c for c in columns if kinds[f"{c[0]}.{c[1]}"] in ("Boolean", "String")])
        import shutil
        shutil.rmtree(file_dir, ignore_errors=True)
        if times is None:
            times = file_cols.pop("_time_ns")
        file_cols.pop("_time_ns", None)
        out.update(file_cols)
    res = {"time_ns": times or [], "columns": out, "kinds": kinds}
    if stopped:
        res["stopped"] = stopped
    return res


def _read_file_observer(folder, columns) -> dict:
    """Boolean/String columns from libcosim's file observer (<slave>_<date>.csv, header
    'Time,StepCount,<variables...>', one row per step)."""
    import csv
    out = {}
    by_slave = {}
    for name, vname in columns:
        by_slave.setdefault(name, []).append(vname)
    for name, vnames in by_slave.items():
        files = sorted(Path(folder).glob(f"{name}_*.csv"))
        if not files:
            raise LibcosimError(f"libcosim's file observer wrote no file for {name} in {folder}")
        with open(files[-1], newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        header = [h.strip() for h in rows[0]]
        data = rows[1:]
        if "_time_ns" not in out:
            out["_time_ns"] = [to_ns(float(r[0])) for r in data]
        for vname in vnames:
            j = header.index(vname)
            out[f"{name}.{vname}"] = [r[j] for r in data]
    return out


def _child_main(spec_path, out_path):
    spec = json.loads(Path(spec_path).read_text())
    try:
        res = _child(spec)
    except LibcosimError as exc:
        res = {"error": str(exc)}
    Path(out_path).write_text(json.dumps(res))
    import gc
    gc.collect()


def _file_step(path: Path, osp: bool) -> float | None:
    """The step a system file declares (SSP: osp:FixedStepAlgorithm; OSP: BaseStepSize)."""
    from dualcrane.cosim import ssp
    try:
        system = ssp.load_osp(path) if osp else ssp.load_system(path)
    except ssp.SystemFileError:
        return None
    ssp.release(system)
    return system.step


def run_libcosim(path, *, stop_time: float, step: float | None = 0.01, record=None, osp: bool = False,
                 log_level: str = "WARNING", timeout: float = 600.0, schedule=()) -> dict:
    """Run ``path`` (system folder, ``.ssd``, ``.ssp`` or, with ``osp=True``, an
    ``OspSystemStructure.xml`` or its folder) in libcosim from 0 to ``stop_time``.

    step: the fixed step (s) passed to libcosim, or None for the file's own
    (``osp:FixedStepAlgorithm baseStepSize`` / ``BaseStepSize``).  record: list of
    'instance.variable' of any type (default: every Real output).  Returns ``{"time": array,
    name: array, ..., "_log": host stderr}`` with every sample; raises
    :class:`LibcosimError` with libcosim's last error message and the log.  schedule:
    [(j, instance, variable, value)] of `dualcrane.cosim.schedule.host_steps`: tunable
    Real parameters set during the run (the value due at communication point j)."""
    path = Path(path)
    if not osp and path.is_dir():
        path = path / "SystemStructure.ssd" if (path / "SystemStructure.ssd").exists() else path
    if osp and path.is_dir():
        path = path / "OspSystemStructure.xml"
    used = step if step else (_file_step(path, osp) or 0.01)
    # the steps that end at or before the stop time (libcosim may take one more, which the
    # buffer makes room for and the reading leaves out, as our master ends there too)
    samples = int((to_ns(stop_time) + 1) // to_ns(used))
    spec = {"path": str(path), "kind": "osp" if osp else "ssp", "step_ns": to_ns(step) if step else None,
            "samples": samples, "stop_ns": to_ns(stop_time), "record": record, "log_level": log_level,
            "schedule": [list(x) for x in schedule], "step_used_ns": to_ns(used)}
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
    cols = _columns(res)
    cols["_log"] = log
    if res.get("stopped"):
        # libcosim's last error holds the FMU's own message (e.g. the plant's slack cable)
        raise LibcosimError(f"{res['stopped']}\nhost log:\n{log}", columns=cols)
    return cols


def _columns(res: dict) -> dict:
    cols = {"time": np.asarray(res["time_ns"], dtype=np.int64) / NS}
    for k, v in res["columns"].items():
        kind = res.get("kinds", {}).get(k, "Real")
        if kind == "Real":
            cols[k] = np.asarray(v, dtype=float)
        elif kind == "Integer":
            cols[k] = np.asarray([int(x) for x in v], dtype=np.int64)
        elif kind == "Boolean":
            cols[k] = np.asarray([str(x).strip() in ("1", "true", "True") for x in v], dtype=bool)
        else:
            cols[k] = np.asarray(v, dtype=object)
    return cols


# --------------------------------------------------------------------------------------
# `dualcrane run --engine libcosim | ecos`: the same parameters in, the same CSV out
# --------------------------------------------------------------------------------------
def flattened_archive(location, tmp, *, parameter_sets=(), overrides=(), fmu_dirs=None):
    """(archive, record, kinds) for running a system in a C++ host with exactly the values
    our master would give it: the flattened .ssp of `dualcrane.cosim.ssp_package.package_ssp`
    (one binding per component holding every resolved value: bindings, parameter sets,
    overrides, the pose's initial positions), its FMUs found as the master finds them
    (beside the system, then the build folder: `dualcrane.cosim.master.find_fmu`); record:
    every output of every FMU in the master's order (component order, then modelDescription
    order); kinds: {column: FMI type}."""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import default_fmu_dir, find_fmu
    from dualcrane.cosim.ssp_package import package_ssp
    tmp = Path(tmp)
    loc = Path(location)
    system_dir = ssp.extract_archive(loc) if loc.suffix.lower() == ".ssp" else (
        loc.parent if loc.suffix.lower() == ".ssd" else loc)
    dirs = [Path(d) for d in (fmu_dirs or [default_fmu_dir()])]
    system = ssp.load_system(system_dir)
    fmus = tmp / "fmus"
    fmus.mkdir(parents=True, exist_ok=True)
    record, kinds = [], {}
    try:
        for name, comp in system.components.items():
            p = find_fmu(comp, dirs)
            if p is None:
                raise LibcosimError(f"{comp.origin}: component {name!r}: FMU {comp.source!r} not found beside the "
                                    f"system nor in {', '.join(map(str, dirs))} (`dualcrane build-fmus`)")
            link = fmus / Path(comp.source).name
            if not link.exists():
                link.symlink_to(Path(p).resolve())
            root = ssp.read_fmu_model_description(p)
            for sv in root.iter("ScalarVariable"):
                if sv.get("causality") != "output":
                    continue
                typ = next((c.tag for c in sv if isinstance(c.tag, str)), "Real")
                key = f"{name}.{sv.get('name')}"
                record.append(key)
                kinds[key] = "Integer" if typ == "Enumeration" else typ
    finally:
        ssp.release(system)
    archive = package_ssp(system_dir, fmus, tmp / "run.ssp", parameters=list(parameter_sets) or None,
                          overrides=list(overrides))
    return archive, record, kinds


def host_result(cols: dict, error, record, kinds, *, step, output=None, host: str = "libcosim"):
    """A `dualcrane.core.results.Result` of a host's samples (``cols``: time and
    'instance.variable' arrays, possibly cut short with ``error``); with ``output`` the rows
    are written as our master writes them (`dualcrane.cosim.output.CsvSink`)."""
    from dualcrane.core.results import Result
    from dualcrane.cosim.output import CsvSink
    names = ["time"] + [k for k in record if k in cols]
    kinds_list = ["Real"] + [kinds.get(k, "Real") for k in names[1:]]
    columns = {k: cols[k] for k in names}
    n = len(columns["time"])
    info = {"rows": n, "steps": max(n - 1, 0), "step": float(step), "engine": host, "columns": names,
            "kinds": kinds_list}
    if cols.get("_log"):
        info["host_log"] = cols["_log"]
    if output is not None:
        sink = CsvSink(output, names, kinds_list)
        try:
            if n:
                num = [j for j, k in enumerate(kinds_list) if k != "String"]
                block = np.zeros((n, len(names)))
                for j in num:
                    block[:, j] = np.asarray(columns[names[j]], dtype=float)
                strings = None
                if len(num) < len(names):
                    strs = [j for j in range(len(names)) if j not in num]
                    strings = [[str(columns[names[j]][i]) for j in strs] for i in range(n)]
                sink.write(block, strings)
        finally:
            sink.close()
        info["csv"] = str(output)
    return Result(columns, error, info)


def run_flattened(location, run, error_cls, host: str, *, parameter_sets=(), overrides=(), stop_time=None,
                  step=None, record=None, fmu_dirs=None, output=None, log=None, schedule=()):
    """Run a system in a C++ host as `dualcrane.cosim.master.simulate_system` runs it in our
    master: the flattened archive of the same parameter sets and --set overrides
    (`flattened_archive`), ``run(archive, stop_time=, step=, record=)`` the host's runner
    (`run_libcosim`, `dualcrane.cosim.ecos_host.run_ecos`), and the same result
    (`host_result`: every output, t = 0 row included, the CSV with ``output``).  A run the
    host stops early (``error_cls`` with ``columns``) is ``result.error`` with the rows before.
    schedule: `dualcrane.cosim.schedule.Change`s on top of those the system's parameter files
    give (the flattened archive has no annotations: they are resolved here, checked as our
    master checks them, and set by the host between steps, `schedule.host_steps`)."""
    from dualcrane.cosim import schedule as _schedule
    from dualcrane.cosim import tempfiles
    tmp = tempfiles.make(f"dualcrane-{host}-run-")
    try:
        archive, rec, kinds = flattened_archive(location, tmp, parameter_sets=parameter_sets, overrides=overrides,
                                                fmu_dirs=fmu_dirs)
        rec = list(record) if record is not None else rec
        h = float(step if step is not None else 0.01)
        steps = _schedule.resolve_steps(location, parameter_sets, overrides, schedule, fmu_dirs)
        host_steps = _schedule.host_steps(steps, h)
        extra = {"schedule": host_steps} if host_steps else {}
        if log is not None:
            log(f"{host}: {archive.name} (flattened), step {h:g} s")
        error = None
        try:
            cols = run(archive, stop_time=float(stop_time if stop_time is not None else 10.0), step=h, record=rec,
                       **extra)
        except error_cls as exc:
            if exc.columns is None:
                raise
            # the message without the host log (the log stays in the exception a caller may print)
            cols, error = exc.columns, error_cls(str(exc).split("\nhost log:", 1)[0].split("\n", 1)[0])
        return host_result(cols, error, rec, kinds, step=h, output=output, host=host)
    finally:
        tempfiles.remove(tmp)


#: the options of `dualcrane.cosim.master.simulate_system` a C++ host run takes (the
#: others, such as keep, end and max_steps, concern our master's loop only)
HOST_OPTIONS = ("parameter_sets", "overrides", "stop_time", "step", "record", "fmu_dirs", "output", "log", "schedule")


def simulate_system(location, **options):
    """`run_flattened` in libcosim (`HOST_OPTIONS`)."""
    return run_flattened(location, run_libcosim, LibcosimError, "libcosim",
                         **{k: v for k, v in options.items() if k in HOST_OPTIONS})
