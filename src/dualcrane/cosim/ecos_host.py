"""Run an SSP system (folder with ``SystemStructure.ssd`` or ``.ssp``) in Ecos through
ecospy, and record its outputs.

Ecos (Ecos-platform/ecos) is a C++ host with a Jacobi master like libcosim.  As for
:mod:`dualcrane.cosim.libcosim_host` every run is a **child process**.  Things to know:

* ecospy's native library needs Intel TBB (Debian: ``apt-get install -y libtbb12``),
  without it ``import ecospy`` fails with ``libtbb.so.12: cannot open shared object``;
* Ecos applies **no** parameter set unless one is named in ``init(parameter_set=...)``;
  the name is the ``ssv:ParameterSet name`` (our files: the run's name, e.g. ``Run37``),
  which :func:`run_ecos` reads from the bound ``.ssv`` files;
* variables are addressed as ``instance::variable``; API errors come back as false
  results and ``ecos_last_error_msg()`` (``EcosLib.get_last_error``);
* **Ecos 0.7.2 ignores the FMUs' error statuses**: an fmi2Error in
  exitInitializationMode or doStep is only logged (at level *debug*), ``init`` still
  returns true and the run goes on with NaN outputs.  :func:`run_ecos` therefore runs
  Ecos at log level debug and raises :class:`EcosError` on the first ``fmi2Error`` /
  ``fmi2Fatal`` line of the log (and on non-finite recorded values);
* time is a double in seconds that Ecos accumulates (t += h), so its communication
  points differ from t0 + k h by round-off.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from dualcrane.cosim import ssp
from dualcrane.core.errors import DualCraneError


class EcosError(DualCraneError, RuntimeError):
    """Ecos refused the system or failed while running it; ``columns``: the samples up to
    the communication point before the failing step (None if there are none)."""

    def __init__(self, message, columns=None):
        super().__init__(message)
        self.columns = columns


def available() -> str | None:
    """None if ecospy imports (its native library loads), else the reason."""
    try:
        import ecospy  # noqa: F401
    except Exception as exc:  # noqa: BLE001
        return f"ecospy not usable: {type(exc).__name__}: {exc}"
    return None


def _fmu_path(name, comp, fmu_dirs):
    path = comp.path if comp.path is not None and comp.path.exists() else next(
        (Path(d) / Path(comp.source).name for d in fmu_dirs if (Path(d) / Path(comp.source).name).exists()), None)
    if path is None:
        raise EcosError(f"{name}: {comp.source} not found")
    return path


def _variables(system: ssp.System, fmu_dirs=()) -> dict:
    """{'instance.variable': (FMI type, causality)} of every FMU of the system."""
    out = {}
    for name, comp in system.components.items():
        root = ssp.read_fmu_model_description(_fmu_path(name, comp, fmu_dirs))
        for sv in root.iter("ScalarVariable"):
            typ = next((c.tag for c in sv if isinstance(c.tag, str)), "Real")
            out[f"{name}.{sv.get('name')}"] = ("Integer" if typ == "Enumeration" else typ, sv.get("causality", "local"))
    return out


def _real_outputs(system: ssp.System, fmu_dirs=()) -> list[str]:
    return [k for k, (typ, caus) in _variables(system, fmu_dirs).items() if caus == "output" and typ == "Real"]


def _parameter_set_name(system: ssp.System) -> str | None:
    from lxml import etree
    names = set()
    for comp in system.components.values():
        for p in comp.parameters:
            origin = p.origin.split(":")[0]
            if origin.endswith(".ssv") and Path(origin).exists():
                names.add(etree.parse(origin).getroot().get("name"))
    if len(names) > 1:
        raise EcosError(f"the bound .ssv files name different parameter sets {sorted(names)}: Ecos applies one by name")
    return names.pop() if names else None


def _child(spec: dict) -> dict:
    from ecospy import EcosSimulation
    from ecospy.lib import EcosLib

    EcosLib.set_log_level(spec.get("log_level", "warn"))

    def fail(what):
        raise EcosError(f"Ecos: {what}: {EcosLib.get_last_error() or '(no error message)'}")

    try:
        sim = EcosSimulation(step_size=spec["step"], ssp_path=spec["path"])
    except Exception as exc:  # noqa: BLE001 - ecospy raises bare Exception(last error)
        raise EcosError(f"Ecos: loading {spec['path']}: {exc}") from None
    if not sim.init(parameter_set=spec["parameter_set"]):
        fail(f"init(parameter_set={spec['parameter_set']!r})")
    ids = [c.replace(".", "::", 1) for c in spec["record"]]
    getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool, "String": sim.get_string}
    get = [getters[spec["types"][c]] for c in spec["record"]]

    def read():
        vals = []
        for g, i in zip(get, ids):
            try:
                v = g(i)
            except Exception as exc:  # noqa: BLE001
                raise EcosError(f"Ecos: reading {i}: {exc}") from None
            vals.append(v.decode(errors="replace") if isinstance(v, bytes) else v)
        return vals

    # the schedule (issue 15, `dualcrane.cosim.schedule.host_steps`): a value due at t_j is
    # set before the step from t_(j-1) to t_j, so the outputs at t_j follow it, as in our master
    due = {}
    for j, inst, var, value in spec.get("schedule") or ():
        due.setdefault(int(j) - 1, []).append((f"{inst}::{var}", float(value)))
    times, rows = [sim.get_time()], [read()]
    for k in range(spec["n_steps"]):
        for ident, value in due.get(k, ()):
            try:
                sim.set_real(ident, value)
            except Exception as exc:  # noqa: BLE001 - ecospy raises bare Exception(last error)
                raise EcosError(f"Ecos: setting {ident} = {value!r} before step {k}: {exc}") from None
        t = sim.step(1)
        times.append(t)
        rows.append(read())
    sim.terminate()
    sim.free()
    return {"time": times, "columns": dict(zip(spec["record"], map(list, zip(*rows))))}


def _child_main(spec_path, out_path):
    spec = json.loads(Path(spec_path).read_text())
    try:
        res = _child(spec)
    except EcosError as exc:
        res = {"error": str(exc)}
    Path(out_path).write_text(json.dumps(res))


def _excerpt(log: str, head: int = 25, tail: int = 10) -> str:
    lines = [ln for ln in log.splitlines() if ln.strip()]
    if len(lines) <= head + tail:
        return "\n".join(lines)
    return "\n".join(lines[:head] + [f"... ({len(lines) - head - tail} lines) ..."] + lines[-tail:])


def run_ecos(path, *, stop_time: float, step: float = 0.01, record=None, parameter_set=None, fmu_dirs=(),
             log_level: str = "debug", timeout: float = 600.0, schedule=()) -> dict:
    """Run ``path`` in Ecos from 0 to ``stop_time`` with step ``step`` (s).

    parameter_set: the name Ecos applies (default: the name of the bound .ssv files);
    record: 'instance.variable' list of any type (default: every Real output of the FMUs;
    each column read with its type's getter); schedule: [(j, instance, variable, value)] of
    `dualcrane.cosim.schedule.host_steps`, set between steps.  Returns
    ``{"time": array, name: array, ..., "_log": host output}``; raises :class:`EcosError`."""
    system = ssp.load_system(path)
    try:
        variables = _variables(system, fmu_dirs)
        record = list(record) if record is not None else [k for k, (t, c) in variables.items()
                                                           if c == "output" and t == "Real"]
        unknown = [c for c in record if c not in variables]
        if unknown:
            raise EcosError(f"cannot record {unknown}: no such instance.variable in the system's FMUs")
        pset = parameter_set if parameter_set is not None else _parameter_set_name(system)
    finally:
        ssp.release(system)
    p = Path(path)
    types = {c: variables[c][0] for c in record}
    spec = {"path": str(p), "step": float(step), "n_steps": int(round(stop_time / step)), "record": record,
            "types": types, "parameter_set": pset, "log_level": log_level,
            "schedule": [list(x) for x in schedule]}
    with tempfile.TemporaryDirectory(prefix="dualcrane_ecos_") as tmp:
        sp, op = Path(tmp) / "spec.json", Path(tmp) / "out.json"
        sp.write_text(json.dumps(spec))
        env = {k: v for k, v in os.environ.items() if k != "PYTHONHOME"}
        proc = subprocess.run([sys.executable, "-c", "import sys; from dualcrane.cosim.ecos_host import _child_main; "
                               "_child_main(sys.argv[1], sys.argv[2])", str(sp), str(op)],
                              capture_output=True, text=True, timeout=timeout, env=env)
        log = (proc.stdout + proc.stderr).strip()
        if not op.exists():
            what = [ln.split("what():", 1)[1].strip() for ln in log.splitlines() if "what():" in ln]
            head = f"Ecos: {what[-1]}" if what else "Ecos host process died"
            raise EcosError(f"{head} (host exit status {proc.returncode}, {path})\nhost log:\n{log}")
        res = json.loads(op.read_text())
    if "error" in res:
        raise EcosError(f"{res['error']}\nhost log:\n{log}")
    cols = {"time": np.asarray(res["time"], dtype=float)}
    dtypes = {"Real": float, "Integer": np.int64, "Boolean": bool, "String": object}
    cols.update({k: np.asarray(v, dtype=dtypes[types[k]]) for k, v in res["columns"].items()})
    fmu_errors = [ln.strip() for ln in log.splitlines() if "] fmi2Error " in ln or "] fmi2Fatal " in ln]
    if fmu_errors:
        first = fmu_errors[0].split("] fmi2", 1)[1]
        # the rows up to the communication point whose step failed (as our master keeps them),
        # when the FMU's message names its time ("... at t=1.65: ..."); else none
        m = re.search(r"\bat t ?= ?([-+0-9.eE]+)", first)
        keep = None
        if m:
            try:
                t_err = float(m.group(1))
                n = int(np.searchsorted(cols["time"], t_err + 1e-9 * max(1.0, abs(t_err)), side="right"))
                keep = {k: v[:n] for k, v in cols.items()}
            except ValueError:
                keep = None
        raise EcosError(f"Ecos: FMU error (Ecos ignored it and went on): fmi2{first}"
                        f"\n{len(fmu_errors)} FMU error message(s); host log:\n{_excerpt(log)}", columns=keep)
    bad = [(k, float(cols["time"][np.argmax(~np.isfinite(v))])) for k, v in cols.items()
           if v.dtype.kind == "f" and not np.all(np.isfinite(v))]
    if bad:
        k, t = min(bad, key=lambda b: b[1])
        n = int(np.argmax(cols["time"] >= t))
        raise EcosError(f"Ecos reported no error, but {k} is not finite from t = {t} s "
                        f"({len(bad)} signal(s) non-finite); host log:\n{_excerpt(log)}",
                        columns={c: v[:n] for c, v in cols.items()})
    cols["_log"] = log
    return cols


def simulate_system(location, **options):
    """`dualcrane.cosim.libcosim_host.run_flattened` in Ecos: the flattened archive's
    ParameterSets are all named after the run (the set Ecos applies); an FMU error Ecos went
    on after is ``result.error`` with the rows up to the step that failed."""
    from dualcrane.cosim.libcosim_host import HOST_OPTIONS, run_flattened
    return run_flattened(location, run_ecos, EcosError, "Ecos",
                         **{k: v for k, v in options.items() if k in HOST_OPTIONS})
