"""Run records: the parameters that made a result, beside it (#13), and whether the run
finished (#17).

Every result CSV a command writes (``dualcrane run``, the cases of ``sweep`` and
``compare``) gets ``<name>.run.json`` beside ``<name>.csv``: the system, parameter sets
and overrides, the engine, the FMU flavour asked for (native or python; None on the
reference engine) and each FMU's own (``fmus``), algorithm, step and stop time, the
versions (dualcrane's and the Python FMUs' core hash), the resolved rig (the plant's ds1 ... g), the ship translation
frame, the parameter reader's notes, and whether the run completed, else where and why it
stopped.  ``dualcrane metrics`` and ``dualcrane plot`` read the rig and the frame from it
(their flags only override), and warn when the CSV ends before the stop time.

A run is *completed* when no error stopped it and its last row is within one step of the
stop time (a stop time that is not a multiple of the step ends one partial step short in
the master's default ``end="floor"`` mode; an FMU ending the run early with
fmi2Terminated is not an error but is not a completed run either).

The record also holds the resolved parameter values (``values``: {instance: {variable: SI
value}}, the FMUs' start values for what no source gives) and the parameter changes the
run applied (``schedule``: its files' dualcrane.schedule annotations, then ``--at``, as
`dualcrane.cosim.schedule.Change` fields), from which `dualcrane plot` and ``run --plots``
draw the drives' limit bands, fault instants and W changes (#15); an older record has
neither (None).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from dualcrane.core.errors import DualCraneError

#: the sidecar's file name ending: Run37.csv -> Run37.run.json
SUFFIX = ".run.json"
#: the sidecar format; a reader refuses a newer one
FORMAT = 1
#: the rig parameters recorded (the plant's, SI): Eq. III.1 and Table 1
RIG_KEYS = ("ds1", "ds2", "Lb1", "Lb2", "dp1", "dp2", "mp", "Jp", "g")


class RecordError(DualCraneError, ValueError):
    """A run record that cannot be read (names the file)."""


def record_path(csv_path) -> Path:
    """The sidecar of a result CSV: ``<name>.run.json`` beside ``<name>.csv``."""
    p = Path(csv_path)
    stem = p.name[:-4] if p.name.lower().endswith(".csv") else p.name
    return p.with_name(stem + SUFFIX)


# --------------------------------------------------------------------------------------
# completion
# --------------------------------------------------------------------------------------
#: short reasons for the messages runs stop with: (pattern, reason with \1 ... groups)
_REASONS = (
    (re.compile(r"cable (\d) (?:went )?slack"), r"cable \1 slack"),
    (re.compile(r"past the end of the record"), "recorded motion ended"),
    (re.compile(r"hexapod|motion.base limit|leg (\d) (stroke|rate|acceleration)", re.I), "motion-base limit"),
    (re.compile(r"not finite|non-finite|\bnan\b", re.I), "non-finite value"),
    (re.compile(r"ended the simulation"), "an FMU ended the run, fmi2Terminated"),
    (re.compile(r"singular|condition number", re.I), "singular IK"),
)


def short_reason(error) -> str:
    """A few words for why a run stopped (the summaries' "stopped at t = ... s (reason)");
    the full message stays in the record."""
    from dualcrane.cosim.interrupt import Interrupted
    if error is None:
        return ""
    if isinstance(error, Interrupted):
        return {2: "interrupted, SIGINT", 15: "interrupted, SIGTERM"}.get(error.signum, f"signal {error.signum}")
    text = str(error)
    for pattern, reason in _REASONS:
        m = pattern.search(text)
        if m:
            return m.expand(reason)
    first = text.strip().splitlines()[0] if text.strip() else type(error).__name__
    return first if len(first) <= 80 else first[:77] + "..."


@dataclass
class Completion:
    """Whether a run reached its stop time: ``end`` (s) is its last row's time, ``reason``
    a few words and ``error`` the full message when it did not."""

    completed: bool
    end: float
    stop_time: float
    reason: str = ""
    error: str = ""

    def describe(self) -> str:
        """'100 s simulated' or 'stopped at t = 1.65 s (cable 1 slack)'."""
        if self.completed:
            return f"{self.end:g} s simulated"
        return f"stopped at t = {self.end:.6g} s ({self.reason or 'before its stop time'})"

    @classmethod
    def from_record(cls, rec: dict) -> "Completion":
        end = rec.get("end_time")
        return cls(bool(rec.get("completed")), float(end if end is not None else math.nan),
                   float(rec.get("stop_time") if rec.get("stop_time") is not None else math.nan),
                   rec.get("reason") or "", rec.get("error") or "")

    def as_dict(self) -> dict:
        return {"completed": self.completed, "end_time": self.end, "stopped_at": None if self.completed else self.end,
                "reason": self.reason or None, "error": self.error or None}


def _last_time(info: dict) -> float:
    """The last row's time of a run that kept no time column in memory (a streamed run
    whose kept signals it does not have): the CSV's last line, else 0."""
    path = info.get("csv")
    if not path or not info.get("rows"):
        return 0.0
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - 65536))
            last = f.read().splitlines()[-1].decode("utf-8", "replace")
        return float(last.split(",", 1)[0])
    except (OSError, ValueError, IndexError):
        return 0.0


def completion(res, stop_time: float, step: float | None = None) -> Completion:
    """The Completion of a result (a `dualcrane.core.results.Result` of the master or the reference engine: a
    ``time`` column, ``error`` and ``info``) run to ``stop_time`` with ``step``."""
    t = res.columns.get("time")
    error = getattr(res, "error", None)
    info = getattr(res, "info", {}) or {}
    end = float(t[-1]) if t is not None and len(t) else _last_time(info)
    h = float(step if step is not None else info.get("step") or 0.0)
    stop = float(stop_time)
    reached = stop - end < max(h * (1.0 - 1e-9), 1e-9 * max(1.0, abs(stop)))
    if error is not None:
        return Completion(False, end, stop, short_reason(error), " ".join(str(error).split()))
    if not reached:
        note = str(info.get("note", ""))
        reason = short_reason(note) if "ended the simulation" in note else "ended before the stop time"
        return Completion(False, end, stop, reason, note or f"the last row is at t = {end:g} s of {stop:g} s")
    return Completion(True, end, stop)


# --------------------------------------------------------------------------------------
# the record
# --------------------------------------------------------------------------------------
def _resolved(case):
    """(system location, parameter sets) of a RunRequest as the runner resolves them."""
    if case.scenario:
        system, sets = scenario_sets(case.scenario, case.control)
        return system, sets + [Path(p) for p in case.parameters]
    return Path(case.system), [Path(p) for p in case.parameters]


def scenario_sets(name: str, control: str = "on"):
    """(system folder, [parameter folders]) of a shipped run, as the runner runs it (with
    control off on open_loop: the closed-loop system's shared folder, then the run's)."""
    from dualcrane.experiments import runner
    system, sets = runner.scenario_parameter_sets(name, control)
    return Path(system), [Path(p) for p in sets]


def resolved_values(system, parameter_sets, overrides, skip_unknown_components=False) -> dict:
    """{instance: {variable: SI value}} by the one parameter reader (the runner's)."""
    from dualcrane.experiments import runner
    return runner.collect_values(system, list(parameter_sets), list(overrides),
                                 skip_unknown_components=skip_unknown_components)


def limits(case, res) -> tuple:
    """(stop time, step) in s a RunRequest ran to: the result's ``info`` (the runner
    records them), else resolved again as the runner does."""
    from dualcrane.cosim import ssp
    from dualcrane.experiments import runner
    info = getattr(res, "info", {}) or {}
    stop, step = info.get("stop_time"), info.get("step")
    if stop is None or step is None:
        loc, psets = _resolved(case)
        system = ssp.load_system(loc)
        try:
            stop = runner.stop_time(case, system, psets) if stop is None else stop
            step = runner.step_size(case, system, psets) if step is None else step
        finally:
            ssp.release(system)
    return float(stop), float(step)


def _values(case, system_loc, parameter_sets):
    """{instance: {variable: SI value}} of the run (the runner's reader), or None if the
    system cannot be read again (an FMU given alone, a foreign file)."""
    from dualcrane.cosim import ssp
    try:
        system = ssp.load_system(system_loc)
    except DualCraneError:
        return None, None
    try:
        return resolved_values(system, parameter_sets, case.overrides, bool(case.scenario)), system
    except DualCraneError:
        return None, system


def rig_of_values(values) -> dict:
    """The rig (RIG_KEYS, SI) of the plant's resolved values; the defaults of
    `dualcrane.core.geometry.CraneGeometry` for what the parameters leave out (the
    plant FMU's own start values are the same), Jp of Eq. III.1 when not given."""
    from dualcrane.core.geometry import CraneGeometry
    plant = (values or {}).get("plant", {})
    g = CraneGeometry(**{k: float(plant[k]) for k in RIG_KEYS if k in plant})
    return {k: float(getattr(g, k)) for k in RIG_KEYS}


#: modelDescription generationTool of dualcrane's native FMUs (`dualcrane.fmu.native.GENERATION_TOOL`)
NATIVE_GENERATION_TOOL = "dualcrane native"


def fmu_flavor(path) -> str | None:
    """'native' or 'python' for one of dualcrane's FMUs (its modelDescription's
    generationTool: 'dualcrane native', or pythonfmu with dualcrane.fmu.build), None for
    anyone else's."""
    import zipfile
    from xml.etree import ElementTree as ET
    try:
        with zipfile.ZipFile(path) as zf:
            tool = ET.fromstring(zf.read("modelDescription.xml")).get("generationTool") or ""
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, ET.ParseError):
        return None
    if tool == NATIVE_GENERATION_TOOL:
        return "native"
    return "python" if "dualcrane.fmu.build" in tool else None


def _md_version(path) -> str | None:
    import zipfile
    from xml.etree import ElementTree as ET
    try:
        with zipfile.ZipFile(path) as zf:
            return ET.fromstring(zf.read("modelDescription.xml")).get("version")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, ET.ParseError):
        return None


def _fmus(system, fmu_dirs) -> dict:
    """{instance: {file, flavor, version, core_sha256}} of the FMUs the master would use (the
    same lookup: beside the system, then the build folder).  A native FMU vendors no Python
    core: its version is its modelDescription's (its Python twin's stamp), core_sha256 None."""
    from dualcrane.cosim.master import default_fmu_dir, find_fmu
    from dualcrane.fmu.stamp import read_fmu_stamp
    out = {}
    if system is None:
        return out
    dirs = list(fmu_dirs or [default_fmu_dir()])
    for name, comp in system.components.items():
        try:
            p = find_fmu(comp, dirs)
        except (OSError, ValueError):
            p = None
        if p is None:
            continue
        entry = {"file": str(Path(p).resolve()), "flavor": fmu_flavor(p), "version": None, "core_sha256": None}
        try:
            s = read_fmu_stamp(p)
            entry.update(version=s.get("version"), core_sha256=s.get("sha256"))
        except Exception:  # noqa: BLE001 - a third-party or native FMU carries no stamp file
            if entry["flavor"] == "native":
                entry["version"] = _md_version(p)
        out[name] = entry
    return out


def _source_version() -> str | None:
    try:
        from dualcrane.fmu.build import source_version
        return source_version()
    except Exception:  # noqa: BLE001 - an installed package without git: no commit to name
        return None


def build_record(case, res, *, stop_time=None, step=None, csv=None, fmu_dirs=None, extra=None) -> dict:
    """The record of one run: ``case`` a `RunRequest`, ``res`` its result (``info`` as
    `dualcrane.experiments.runner.run_one` leaves it)."""
    from dualcrane import __version__
    from dualcrane.cosim import ssp
    info = getattr(res, "info", {}) or {}
    system_loc, psets = _resolved(case)
    values, system = (None, None)
    if "rig" not in info or not info.get("rig"):
        values, system = _values(case, system_loc, psets)
    else:
        try:
            system = ssp.load_system(system_loc)
        except DualCraneError:
            system = None
    flavor = None
    if case.engine != "reference":
        flavor = info.get("flavor") or getattr(case, "flavor", None)
        if fmu_dirs is None and info.get("fmu_dirs"):
            fmu_dirs = [Path(d) for d in info["fmu_dirs"]]
        elif fmu_dirs is None and flavor:
            from dualcrane.experiments import runner
            fmu_dirs = [runner.fmu_dir(flavor)]
    try:
        fmus = _fmus(system, fmu_dirs) if case.engine != "reference" else {}
        if stop_time is None and "stop_time" not in info and system is not None:
            from dualcrane.experiments import runner
            stop_time = runner.stop_time(case, system, psets)
        if step is None and "step" not in info and system is not None:
            from dualcrane.experiments import runner
            step = runner.step_size(case, system, psets)
    finally:
        if system is not None:
            ssp.release(system)
    stop = float(info.get("stop_time", stop_time if stop_time is not None else math.nan))
    h = info.get("step", step)
    done = completion(res, stop, h)
    hashes = sorted({f["core_sha256"] for f in fmus.values() if f.get("core_sha256")})
    rec = {
        "format": FORMAT,
        "label": case.label,
        "csv": str(Path(csv).name) if csv is not None else None,
        "system": str(info.get("system") or system_loc),
        "scenario": case.scenario,
        "control": case.control if case.scenario else None,
        "parameter_sets": [str(p) for p in info.get("parameter_sets", psets)],
        "overrides": list(case.overrides),
        "engine": case.engine,
        "flavor": flavor,
        "algorithm": info.get("algorithm", case.algorithm) if case.engine == "fmpy" else None,
        "step": float(h) if h is not None else None,
        "stop_time": stop,
        "version": {"dualcrane": __version__, "source": _source_version(),
                    "fmu_core_sha256": hashes[0] if len(hashes) == 1 else (hashes or None)},
        "fmus": fmus,
        "rig": dict(info["rig"]) if info.get("rig") else rig_of_values(values),
        "ship_translation_frame": info.get("ship_translation_frame", "inertial"),
        "pose": info.get("pose"),
        "parameter_notes": list(info.get("parameter_notes", [])),
        "rows": int(info.get("rows", len(res.columns.get("time", [])))),
        **done.as_dict(),
        # what the run's plots mark (#15, `dualcrane.cli.fault_plots.record_marks`): the resolved
        # values {instance: {variable: SI value}} and the parameter changes it applied
        "values": info.get("values", values),
        "schedule": info.get("schedule_changes"),
    }
    if extra:
        rec.update(extra)
    return rec


def write_record(csv_path, record: dict) -> Path:
    """Write ``record`` beside ``csv_path``; returns the sidecar's path."""
    path = record_path(csv_path)
    path.write_text(json.dumps(record, indent=1, default=str) + "\n", encoding="utf-8")
    return path


def read_record(csv_path) -> dict | None:
    """The record beside a result CSV, or None if there is none; a broken one is a
    RecordError naming the file."""
    path = record_path(csv_path)
    if not path.is_file():
        return None
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{path}: cannot read the run record: {exc}") from None
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path}:{exc.lineno}: not a run record (invalid JSON: {exc.msg})") from None
    if not isinstance(rec, dict) or "format" not in rec:
        raise RecordError(f"{path}: not a run record (no 'format' key)")
    if int(rec["format"]) > FORMAT:
        raise RecordError(f"{path}: run record format {rec['format']} is newer than this dualcrane reads ({FORMAT})")
    rig = rec.get("rig") or {}
    bad = [k for k in ("Lb1", "Lb2", "dp1", "dp2") if not isinstance(rig.get(k), (int, float))]
    if bad:
        raise RecordError(f"{path}: the rig lacks {', '.join(bad)}")
    return rec


def ends_early(record: dict, time_column) -> str | None:
    """Why a CSV does not hold the whole run its record describes, or None: the record
    says it stopped, or the CSV's last row is more than a step before the stop time (a
    CSV cut off after the run)."""
    end = float(time_column[-1]) if len(time_column) else 0.0
    stop = record.get("stop_time")
    if not record.get("completed", True):
        return (f"the run stopped at t = {record.get('stopped_at', end):.6g} s of {stop:g} s "
                f"({record.get('reason') or 'no reason recorded'})")
    if stop is not None and math.isfinite(float(stop)):
        h = float(record.get("step") or 0.0)
        if float(stop) - end >= max(h * (1.0 - 1e-9), 1e-9 * max(1.0, abs(float(stop)))):
            return f"the CSV ends at t = {end:.6g} s, before the run's stop time {float(stop):g} s"
    return None
