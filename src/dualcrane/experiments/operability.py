"""Operability over a wave scatter diagram: in which sea states (Hs x Tp) a lift stays
within its limits, per controller, and how sure we are given random seas.

A study is a grid of cells (Hs, Tp), N seeds per cell and a set of controllers.  Every
(cell, seed, controller) is one seeded irregular-sea run of a base case (a shipped
scenario, by default the sea-state example's rig, or a system with its parameter set)
with ``ship.Hs``, ``ship.Tp``, ``ship.seed``, ``ship.spectrum`` and ``ship.gamma`` set.
Each run gives one value per criterion (`CRITERIA`: a maximum or a minimum over the run,
or a metric); over a cell's N seeds these values give the cell's statistic, the mean or
a quantile (`Statistic`), and the cell is workable for a criterion when the statistic
meets the criterion's limit, for the controller when it meets every criterion.  A run
that stops early (a slack cable, a motion-base limit, ...) makes its cell non-workable
and is listed.  With a scatter diagram (probability of occurrence per cell), the
operability of a controller is the summed probability of its workable cells.

Everything a run needs travels with the study: one self-contained .ssp archive per
controller (for the FMU engine and the reference engine alike), sent to each worker once
(`Scheduler.run`'s ``shared``) while each case's task names it by its sha256, so the study
runs on any `scheduler` unchanged and the workers need only the package; every finished case is appended to ``cases.csv`` at once (its time series to
``cases/<label>.csv`` with its run record ``<label>.run.json``), and ``resume`` skips the
cases already there.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from dualcrane.core.datafile import DataFileError, read_table

# --------------------------------------------------------------------------------------
# Criteria: one value per run from its columns ('instance.variable' headers) and metrics
# --------------------------------------------------------------------------------------


def _payload_excursion(cols, Lp):
    x = cols["plant.payload_x"] - cols["plant.payload_x"][0]
    z = cols["plant.payload_z"] - cols["plant.payload_z"][0]
    th = Lp * (cols["plant.payload_theta"] - cols["plant.payload_theta"][0])
    return float(np.max(np.sqrt(x * x + z * z + th * th)))


def _rate_max(cols, Lb1, Lb2):
    return float(max(np.max(np.abs(Lb1 * cols["luff1.rate"])), np.max(np.abs(Lb2 * cols["luff2.rate"])),
                     np.max(np.abs(cols["hoist1.rate"])), np.max(np.abs(cols["hoist2.rate"]))))


def _stroke_max(cols):
    legs = [k for k in cols if k.startswith("ship.leg_stroke_")]
    if not legs:
        raise KeyError("ship.leg_stroke_* (set ship.hexapod=true)")
    return float(max(np.max(np.abs(cols[k])) for k in legs))


@dataclass(frozen=True)
class CriterionKind:
    name: str
    unit: str
    sense: str  # "max": workable when value <= limit; "min": when value >= limit
    description: str


#: name -> what it measures over one run
CRITERIA = {c.name: c for c in (
    CriterionKind("excursion_max", "m", "max",
                  "largest inertial payload excursion sqrt(x~^2 + z~^2 + (L_p theta~)^2) over the run (the J_L+theta integrand)"),
    CriterionKind("J_l_theta", "m", "max", "J_L+theta of the run (Chapter III)"),
    CriterionKind("tension_min", "N", "min", "smallest cable tension min(F1, F2) over the run (no slack, with a margin)"),
    CriterionKind("rate_max", "m/s", "max",
                  "largest actuator rate over the run: |Lb beta'| of either jib tip or |L_h'| of either hoist"),
    CriterionKind("power_max", "W", "max", "peak |power| of the two jib drives (Eq. V.3)"),
    CriterionKind("stroke_max", "m", "max", "largest motion-base leg stroke (needs ship.hexapod = true)"),
)}


def criterion_values(cols: dict, metrics: dict, geometry: tuple) -> dict:
    """{criterion name: value} of one run; a criterion whose signals the run lacks is NaN."""
    Lb1, Lb2, Lp = geometry
    fns = {
        "excursion_max": lambda: _payload_excursion(cols, Lp),
        "J_l_theta": lambda: float(metrics["J_l_theta"]),
        "tension_min": lambda: float(min(np.min(cols["plant.F1"]), np.min(cols["plant.F2"]))),
        "rate_max": lambda: _rate_max(cols, Lb1, Lb2),
        "power_max": lambda: float(metrics["power_max"]),
        "stroke_max": lambda: _stroke_max(cols),
    }
    out = {}
    for name, fn in fns.items():
        try:
            out[name] = fn()
        except (KeyError, ValueError):
            out[name] = math.nan
    return out


@dataclass(frozen=True)
class Criterion:
    """A limit on one criterion: ``name`` (a key of `CRITERIA`) and ``limit`` (SI)."""

    name: str
    limit: float

    @property
    def kind(self) -> CriterionKind:
        return CRITERIA[self.name]

    def met(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        return value <= self.limit if self.kind.sense == "max" else value >= self.limit

    def __str__(self) -> str:
        return f"{self.name} {'<=' if self.kind.sense == 'max' else '>='} {self.limit:g} {self.kind.unit}"


def parse_criterion(text: str) -> Criterion:
    """'excursion_max<=0.5', 'tension_min>=2e4', or 'NAME=LIMIT' (the criterion's own sense)."""
    for op in ("<=", ">=", "="):
        name, sep, value = text.partition(op)
        if sep:
            break
    else:
        raise ValueError(f"--criterion {text!r}: expected NAME<=LIMIT or NAME>=LIMIT "
                         f"(names: {', '.join(CRITERIA)})")
    name = name.strip()
    if name not in CRITERIA:
        raise ValueError(f"--criterion {text!r}: unknown criterion {name!r} (known: {', '.join(CRITERIA)})")
    sense = CRITERIA[name].sense
    if (op == "<=" and sense == "min") or (op == ">=" and sense == "max"):
        raise ValueError(f"--criterion {text!r}: {name} is a {sense}imum; use "
                         f"{name}{'<=' if sense == 'max' else '>='}LIMIT")
    try:
        limit = float(value)
    except ValueError:
        limit = math.nan
    if not math.isfinite(limit):
        raise ValueError(f"--criterion {text!r}: the limit {value.strip()!r} is not a finite number (SI units)")
    return Criterion(name, limit)


@dataclass(frozen=True)
class Statistic:
    """How a cell's N per-seed values become one number: ``mean`` or the ``quantile`` q
    (linear interpolation between order statistics).  For a minimum criterion the
    conservative side is the low one, so ``quantile`` q uses the (1 - q) quantile there."""

    kind: str = "mean"
    q: float | None = None

    def of(self, values, sense: str) -> float:
        v = np.asarray(values, dtype=float)
        if v.size == 0 or not np.all(np.isfinite(v)):
            return math.nan
        if self.kind == "mean":
            return float(np.mean(v))
        return float(np.quantile(v, self.q if sense == "max" else 1.0 - self.q))

    def describe(self, sense: str, n: int) -> str:
        what = "maxima" if sense == "max" else "minima"
        if self.kind == "mean":
            return f"mean of the {n} seeds' {what}"
        q = self.q if sense == "max" else 1.0 - self.q
        return f"{q:g}-quantile (linear) of the {n} seeds' {what}"

    def __str__(self) -> str:
        return "mean" if self.kind == "mean" else f"quantile:{self.q:g}"


def parse_statistic(text: str | None) -> Statistic:
    text = (text or "mean").strip()
    if text == "mean":
        return Statistic()
    kind, _, q = text.partition(":")
    try:
        qv = float(q)
    except ValueError:
        qv = math.nan
    if kind != "quantile" or not 0.0 < qv < 1.0:
        raise ValueError(f"--statistic {text!r}: expected 'mean' or 'quantile:Q' with 0 < Q < 1")
    return Statistic("quantile", qv)


# --------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------
@dataclass
class Study:
    """hs, tp: the grid (m, s); seeds: the seeds of every cell; duration (s) of each run;
    spectrum ('jonswap' | 'pierson-moskowitz') and gamma; controllers: {label: (system
    folder, parameter set folder)}; criteria and statistic; engine ('fmpy' | 'reference');
    step (s, None: the set's own); scatter: {(Hs, Tp): probability} or None; heading:
    the wave heading (deg, 180 = head seas) to read from an RAO table of several (None: the
    table's only one); rao_file: the RAO table of every controller's runs (None: each base
    case's own ``ship.rao_file``, else the shipped box barge); overrides: ``--set`` texts
    applied to every run (``inst.var=value``, ``rig.NAME=value``), not the ones the study
    sets itself (`STUDY_VARIABLES`)."""

    hs: list
    tp: list
    seeds: list
    duration: float
    controllers: dict
    criteria: list
    statistic: Statistic = field(default_factory=Statistic)
    spectrum: str = "jonswap"
    gamma: float = 3.3
    engine: str = "fmpy"
    step: float | None = None
    scatter: dict | None = None
    heading: float | None = None
    rao_file: str | None = None
    overrides: list = field(default_factory=list)
    #: a case of more steps is refused before it steps (`dualcrane run`'s bound); None: no bound (--force)
    max_steps: int | None = 10**7

    def cases(self) -> list[dict]:
        out = []
        for ctrl in self.controllers:
            for hs in self.hs:
                for tp in self.tp:
                    for seed in self.seeds:
                        out.append({"label": case_label(ctrl, hs, tp, seed), "controller": ctrl,
                                    "Hs": float(hs), "Tp": float(tp), "seed": int(seed)})
        return out


def case_label(ctrl: str, hs: float, tp: float, seed: int) -> str:
    return f"{ctrl}_Hs{hs:g}_Tp{tp:g}_s{seed}"


CASE_FIELDS = ["label", "controller", "Hs", "Tp", "seed", "completed", "stopped_at", "reason", "error", *CRITERIA]


#: the ship's parameters a study sets in each run (a --set of one of them is refused)
STUDY_VARIABLES = ("ship.Hs", "ship.Tp", "ship.seed", "ship.spectrum", "ship.gamma", "ship.rao_file")


def _base_values(system, params, overrides=()) -> dict:
    """{component: {variable: value}} of a controller's base case (`runner.collect_values`)."""
    from dualcrane.cosim import ssp
    from dualcrane.experiments.runner import collect_values
    return collect_values(ssp.load_system(system), [params] if params else [], list(overrides))


def check_study(study: Study) -> dict:
    """Refuse a study that cannot mean what it says, before anything runs: a ``--set`` of a
    variable the study sets itself, a base case whose ship is not driven by the sea
    (``ship.motion_source`` other than 'seaway': Hs and Tp would change nothing), a
    ``stroke_max`` criterion without the motion base (``ship.hexapod``), an RAO table
    without the heading asked for (`study_raos`).  Returns `study_raos`."""
    from dualcrane.core.errors import ParameterError
    for text in study.overrides:
        name = text.partition("=")[0].strip()
        if name in STUDY_VARIABLES:
            raise ParameterError(f"--set {text}: {name} is set by the study itself in each run "
                                 f"({', '.join(STUDY_VARIABLES)}: --hs, --tp, the seeds, --spectrum, --gamma, --rao)")
    for label, (system, params) in study.controllers.items():
        ship = _base_values(system, params, study.overrides).get("ship", {})
        source = str(ship.get("motion_source", "")).strip().lower()
        if source != "seaway":
            raise ParameterError(f"controller {label!r} ({system}, parameters {params}): ship.motion_source is "
                                 f"{ship.get('motion_source')!r}, so Hs, Tp and the seed would change nothing; use a "
                                 "sea-state scenario (`dualcrane scenarios`: Sea_*) or --set ship.motion_source=seaway")
        if any(c.name == "stroke_max" for c in study.criteria) and not ship.get("hexapod"):
            raise ParameterError(f"controller {label!r}: the criterion stroke_max needs the motion base's legs; "
                                 "--set ship.hexapod=true (and its limits, fmus/ship_motion/README.md)")
    return study_raos(study)


def study_raos(study: Study) -> dict:
    """{controller: (RAO table path, the RAO its runs use)}: ``study.rao_file`` or the base
    case's ``ship.rao_file`` (else the shipped box barge) at ``study.heading``.  Raises
    `DataFileError` naming the file and the headings it has when the heading is not in it,
    or when no heading is given for a table of several: before anything runs."""
    from dualcrane.core.motion import seaway
    from dualcrane.fmu.interface import resolve_path
    out = {}
    for label, (system, params) in study.controllers.items():
        path = study.rao_file or str(_base_values(system, params, study.overrides).get("ship", {}).get("rao_file")
                                     or "")
        path = resolve_path(path) if path else seaway.example_rao_path()
        out[label] = (path, seaway.RAO.from_csv(path, heading=study.heading))
    return out


def _rao_overrides(study: Study, tmp) -> dict:
    """{controller: ``--set`` texts}: with a heading or an RAO table of the study's own, each
    controller's runs read a one-heading table (written to ``tmp`` with 17 digits: the same
    floats) that travels in its archive as ``ship.rao_file``; else nothing is changed."""
    if study.heading is None and not study.rao_file:
        return {label: [] for label in study.controllers}
    out = {}
    for label, (path, rao) in study_raos(study).items():
        f = Path(tmp) / f"rao_heading{rao.heading:g}_{hashlib.sha256(path.encode()).hexdigest()[:8]}.csv"
        rao.to_csv(f, f"wave heading {rao.heading:g} deg of {path} (dualcrane operability)", digits=17)
        out[label] = [f"ship.rao_file={f}"]
    return out


def check_fmus(study: Study, fmu_dir) -> None:
    """Refuse FMUs that lack a variable a controller's system connects (a build older or
    newer than the systems, e.g. after a pull): otherwise every case of the study would fail
    alike, on the workers.  Reads the modelDescriptions only."""
    from dualcrane.cosim import parameters as prm
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import find_fmu
    for label, (system, _) in study.controllers.items():
        for name, comp in ssp.load_system(system).components.items():
            fmu = find_fmu(comp, [Path(fmu_dir)] if fmu_dir is not None else [])
            if fmu is None:
                continue  # package_ssp names what is missing
            have = prm.variables_of(fmu)
            missing = [c.name for c in comp.connectors.values() if c.name not in have]
            if missing:
                raise ssp.SystemFileError(
                    f"{comp.origin}: controller {label!r}: the FMU {fmu} of {name!r} has no variable "
                    f"{missing[0]!r} that the system connects ({len(missing)} missing): it was built from other "
                    f"sources; rebuild the FMUs (dualcrane build-fmus --out {fmu.parent})")


def _archive_task_data(study: Study, fmu_dir) -> dict:
    """{controller: (archive bytes, sha256)}: one self-contained .ssp per controller."""
    from dualcrane.cosim.ssp_package import package_ssp
    out = {}
    with tempfile.TemporaryDirectory(prefix="dualcrane-study-") as tmp:
        rao_sets = _rao_overrides(study, tmp)
        for label, (system, params) in study.controllers.items():
            path = package_ssp(Path(system), fmu_dir, Path(tmp) / f"{label}.ssp",
                               parameters=str(params) if params else None,
                               overrides=list(study.overrides) + rao_sets[label])
            data = path.read_bytes()
            out[label] = (data, hashlib.sha256(data).hexdigest())
    return out


#: how many controller archives a worker machine keeps in its temp folder (about 1 MB each);
#: older ones are removed when a new one is written (a new build of the FMUs is a new one)
CACHE_KEEP = 16
#: an archive used this recently is never removed (a case may be about to open it)
CACHE_GRACE_S = 600.0
CACHE_PREFIX = "dualcrane-case-"


def cached_archive(sha256: str, data, study: str = "") -> Path:
    """The temp-folder file of the archive ``sha256`` of the study ``study`` (a token of
    `run_study`; shared by the worker processes of a machine), written from ``data()`` if
    it is not there yet; using it marks it as recent.  `run_study` removes its study's
    files from its machine's temp folder when it ends; for other machines' workers (and a
    study that was killed), writing one removes the oldest beyond `CACHE_KEEP` (never one
    used in the last `CACHE_GRACE_S`)."""
    import time
    folder = Path(tempfile.gettempdir())
    path = folder / f"{CACHE_PREFIX}{study + '-' if study else ''}{sha256[:16]}.ssp"
    if path.is_file():
        try:
            os.utime(path)
        except OSError:  # another process removed it just now: write it again
            pass
        else:
            return path
    part = path.with_suffix(f".{os.getpid()}.part")
    part.write_bytes(data())
    os.replace(part, path)
    now = time.time()
    try:
        old = sorted(((f.stat().st_mtime, f) for f in folder.glob(f"{CACHE_PREFIX}*.ssp") if f != path),
                     reverse=True)
    except OSError:
        return path
    for mtime, f in old[CACHE_KEEP - 1:]:
        if now - mtime > CACHE_GRACE_S:
            try:
                f.unlink()
            except OSError:
                pass
    return path


def run_case_task(task: dict, archives: dict | None = None) -> dict:
    """Run one study case (on any worker; never raises).  Its controller's archive is
    ``archives[task['sha256']]`` (`Scheduler.run`'s ``shared``: sent to each worker once per
    study, not with every case) or ``task['archive']``, and is written once per worker
    machine to its temp folder under its sha256 (content-addressed: a later case, or study,
    of the same controller finds it there)."""
    from dualcrane.cosim import interrupt
    from dualcrane.experiments.request import RunRequest
    from dualcrane.experiments.runner import run_one
    row = {k: task[k] for k in ("label", "controller", "Hs", "Tp", "seed")}
    row.update(completed=False, stopped_at="", reason="", error="")
    from dualcrane.cosim import tempfiles
    before = tempfiles.registered()
    try:
        archive = cached_archive(task["sha256"], lambda: archives[task["sha256"]] if archives is not None
                                 else task["archive"], task.get("study", ""))
        req = RunRequest(task["label"], system=str(archive), engine=task["engine"], stop_time=task["duration"],
                         step=task["step"], overrides=list(task["overrides"]), max_steps=task.get("max_steps"))
        # SIGINT/SIGTERM stop the run at its next step with its rows (reason "interrupted, ..."):
        # they are written like any case's, and `run_study(resume=True)` runs the case again
        with interrupt.stop_on_signals():
            res, metrics = run_one(req)
        cols = res.columns
        t = cols.get("time")
        end = float(t[-1]) if t is not None and len(t) else 0.0
        from dualcrane.experiments.record import completion
        done = completion(res, task["duration"], res.info.get("step") or task["step"])
        row["completed"] = done.completed
        if not done.completed:
            row["stopped_at"] = end
            row["reason"] = done.reason
            row["error"] = done.error or f"stopped at t = {end:g} s"
        geom = (task["Lb1"], task["Lb2"], task["Lp"])
        values = criterion_values(cols, metrics, geom) if t is not None and len(t) > 1 else {}
        row.update({k: values.get(k, math.nan) for k in CRITERIA})
        row["columns"] = cols
    except Exception as exc:  # noqa: BLE001 - one failing case must not stop the study
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        row.update({k: math.nan for k in CRITERIA})
    finally:
        # the run's extracted archive and FMUs: a worker process ends with os._exit (no atexit)
        tempfiles.remove_since(before)
    return row


def _geometry(system, params, overrides=()) -> tuple:
    """((Lb1, Lb2, payload length), rig, ship translation frame) of a controller's base case."""
    from dualcrane.experiments.record import rig_of_values
    from dualcrane.experiments.runner import _geometry_for_metrics, ship_translation_frame
    values = _base_values(system, params, overrides)
    return _geometry_for_metrics(values), rig_of_values(values), ship_translation_frame(values)


def case_record(study: Study, task: dict, row: dict, cols: dict, rig: dict, frame: str, csv_name: str) -> dict:
    """The run record (`dualcrane.experiments.record`) of one case's time series, so that
    `dualcrane metrics cases/<label>.csv` takes its rig and frame and knows if it stopped."""
    from dualcrane import __version__
    from dualcrane.experiments.record import FORMAT
    system, params = study.controllers[task["controller"]]
    t = cols.get("time", [])
    step = study.step if study.step is not None else (float(t[1] - t[0]) if len(t) > 1 else None)
    stopped = not row["completed"]
    return {"format": FORMAT, "label": row["label"], "csv": csv_name, "system": str(system), "scenario": None,
            "parameter_sets": [str(params)] if params else [],
            "overrides": list(study.overrides) + list(task["overrides"]),
            "engine": study.engine, "step": step, "stop_time": float(study.duration),
            "version": {"dualcrane": __version__, "fmu_core_sha256": None}, "rig": dict(rig),
            "ship_translation_frame": frame, "rows": len(t), "completed": bool(row["completed"]),
            "end_time": float(t[-1]) if len(t) else 0.0, "stopped_at": row["stopped_at"] if stopped else None,
            "reason": row.get("reason") or None, "error": row.get("error") or None,
            "study": {**{k: task[k] for k in ("controller", "Hs", "Tp", "seed")}, "heading_deg": study.heading,
                      "rao_file": study.rao_file}}


def read_cases(path) -> dict:
    """{label: row} of a study's cases.csv (numbers as floats, completed as bool)."""
    out = {}
    path = Path(path)
    if not path.is_file():
        return out
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            r = dict(row)
            for k in ("Hs", "Tp", *CRITERIA):
                r[k] = float(r[k]) if r.get(k) not in (None, "") else math.nan
            r["seed"] = int(r["seed"])
            r["completed"] = r.get("completed") == "True"
            out[r["label"]] = r
    return out


def run_study(study: Study, out_dir, *, scheduler, fmu_dir=None, resume: bool = False,
              write_case_csv: bool = True, on_progress=None, on_case=None) -> dict:
    """Run every case not yet in ``out_dir/cases.csv`` (all of them unless ``resume``),
    appending each to it as it finishes (and its time series to ``out_dir/cases/<label>.csv``),
    then write the summary (`summarize`).  Returns the summary dict."""
    from dualcrane.core.results import write_csv
    out_dir = Path(out_dir)
    (out_dir / "cases").mkdir(parents=True, exist_ok=True)
    cases_csv = out_dir / "cases.csv"
    if not resume and cases_csv.exists():
        cases_csv.unlink()
    # a case a signal stopped is not done: a resumed study runs it again (its new row, later
    # in cases.csv, is the one `read_cases` keeps)
    done = {k: r for k, r in read_cases(cases_csv).items() if not is_interrupted(r)}
    todo = [c for c in study.cases() if c["label"] not in done]
    if todo:
        check_fmus(study, fmu_dir)
    archives = _archive_task_data(study, fmu_dir) if todo else {}
    geoms = {label: _geometry(system, params, study.overrides) for label, (system, params) in study.controllers.items()}
    tasks = []
    token = os.urandom(4).hex()  # names this study's archive files on the workers (cached_archive)
    for c in todo:
        sha = archives[c["controller"]][1]
        overrides = [f"ship.Hs={c['Hs']!r}", f"ship.Tp={c['Tp']!r}", f"ship.seed={c['seed']}",
                     f"ship.spectrum={study.spectrum}", f"ship.gamma={study.gamma!r}"]
        Lb1, Lb2, Lp = geoms[c["controller"]][0]
        tasks.append({**c, "sha256": sha, "study": token, "engine": study.engine, "duration": float(study.duration),
                      "step": study.step, "overrides": overrides, "Lb1": Lb1, "Lb2": Lb2, "Lp": Lp,
                      "max_steps": study.max_steps})
    new = not cases_csv.exists()
    fields = CASE_FIELDS
    if not new:  # resuming: append in the columns the file has (an older study may lack some)
        with open(cases_csv, newline="", encoding="utf-8") as f:
            fields = next(csv.reader(f), None) or CASE_FIELDS
    with open(cases_csv, "a", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if new:
            writer.writeheader()
            f.flush()

        def arrived(i, task, row):
            cols = row.pop("columns", None)
            if write_case_csv and cols:
                from dualcrane.experiments.record import write_record
                path = out_dir / "cases" / f"{row['label']}.csv"
                write_csv(path, cols)
                _, rig, frame = geoms[task["controller"]]
                write_record(path, case_record(study, task, row, cols, rig, frame, path.name))
            writer.writerow(row)
            f.flush()
            if on_case:
                on_case(row)

        # the archives go to each worker once (`Scheduler.run`'s shared), the tasks name theirs by sha256
        shared = {sha: data for data, sha in archives.values()}
        try:
            scheduler.run(run_case_task, tasks, on_result=arrived, on_progress=on_progress, shared=shared)
        finally:  # this machine's copies of the study's archives (local workers, or this process)
            for f in Path(tempfile.gettempdir()).glob(f"{CACHE_PREFIX}{token}-*.ssp"):
                try:
                    f.unlink()
                except OSError:
                    pass
    return summarize(study, read_cases(cases_csv), out_dir)


def is_interrupted(row) -> bool:
    """The case row of a run that SIGINT/SIGTERM stopped (reason "interrupted, ...")."""
    return str(row.get("reason") or "").startswith("interrupted")


def stopped_text(row) -> str:
    """'<label> stopped at t = 3.2 s (cable 1 slack)' of a case row that did not complete."""
    at = row.get("stopped_at")
    try:
        at = f"{float(at):.6g}"
    except (TypeError, ValueError):
        return f"{row['label']} failed ({row.get('reason') or row.get('error') or 'no result'})"
    return f"{row['label']} stopped at t = {at} s ({row.get('reason') or 'before its stop time'})"


def summarize(study: Study, rows: dict, out_dir) -> dict:
    """The summary of a study from its case rows: per controller and cell, every
    criterion's statistic and whether it is met, the cell's workability, the failed cases,
    and with a scatter diagram the workable probability; written as ``summary.csv`` and
    ``summary.json`` in ``out_dir``."""
    out_dir = Path(out_dir)
    n = len(study.seeds)
    cells = []
    failed = []
    for ctrl in study.controllers:
        for hs in study.hs:
            for tp in study.tp:
                labels = [case_label(ctrl, hs, tp, s) for s in study.seeds]
                got = [rows[lb] for lb in labels if lb in rows]
                missing = len(got) < len(labels)
                stopped = [r for r in got if not r["completed"]]
                failed += [{"label": r["label"], "stopped_at": r["stopped_at"], "reason": r.get("reason", ""),
                            "error": r["error"]} for r in stopped]
                cell = {"controller": ctrl, "Hs": float(hs), "Tp": float(tp), "seeds": len(got),
                        "completed": len(got) - len(stopped),
                        "failed_cases": len(stopped) + (len(labels) - len(got)),
                        "stopped": "; ".join(stopped_text(r) for r in stopped)}
                workable = not missing and not stopped
                for c in study.criteria:
                    stat = study.statistic.of([r[c.name] for r in got], c.kind.sense) if got else math.nan
                    ok = (not missing) and (not stopped) and c.met(stat)
                    cell[c.name] = stat
                    cell[f"{c.name}_ok"] = ok
                    workable = workable and ok
                cell["workable"] = workable
                if study.scatter is not None:
                    cell["probability"] = study.scatter.get((float(hs), float(tp)), 0.0)
                cells.append(cell)
    summary = {
        "estimators": {c.name: study.statistic.describe(c.kind.sense, n) for c in study.criteria},
        "criteria": [str(c) for c in study.criteria],
        "statistic": str(study.statistic),
        "grid": {"Hs_m": list(map(float, study.hs)), "Tp_s": list(map(float, study.tp)),
                 "seeds": list(map(int, study.seeds))},
        "duration_s": float(study.duration), "spectrum": study.spectrum, "gamma": float(study.gamma),
        "heading_deg": study.heading, "rao_file": study.rao_file, "overrides": list(study.overrides),
        "engine": study.engine,
        "controllers": {k: [str(v[0]), str(v[1]) if v[1] else None] for k, v in study.controllers.items()},
        "cells": cells,
        "failed_cases": failed,
    }
    if study.scatter is not None:
        total = math.fsum(study.scatter.values())
        summary["operability"] = {
            ctrl: math.fsum(c["probability"] for c in cells if c["controller"] == ctrl and c["workable"]) / total
            for ctrl in study.controllers}
        if "off" in study.controllers:  # the gain of each controller over the cranes held still
            summary["operability_gain"] = {ctrl: v - summary["operability"]["off"]
                                           for ctrl, v in summary["operability"].items() if ctrl != "off"}
    keys = ["controller", "Hs", "Tp", "seeds", "completed", "failed_cases", "stopped"]
    for c in study.criteria:
        keys += [c.name, f"{c.name}_ok"]
    keys += ["workable"] + (["probability"] if study.scatter is not None else [])
    with open(out_dir / "summary.csv", "w", newline="", encoding="utf-8") as f:
        f.write(f"# statistic: {'; '.join(f'{k}: {v}' for k, v in summary['estimators'].items())}\n")
        f.write(f"# criteria: {'; '.join(summary['criteria'])}\n")
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for cell in cells:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in cell.items()})
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n", encoding="utf-8")
    return summary


def read_scatter(path) -> dict:
    """A scatter diagram CSV with columns Hs (m), Tp (s) and probability (or occurrence:
    counts, normalized by their sum): {(Hs, Tp): probability}.  Errors name file and line."""
    table = read_table(path, "scatter diagram")
    cols = {c.lower(): c for c in table.columns}
    weight = cols.get("probability") or cols.get("occurrence")
    if "hs" not in cols or "tp" not in cols or weight is None:
        raise DataFileError(path, f"needs the columns Hs, Tp and probability (or occurrence); found {table.columns}",
                            table.header_line)
    out = {}
    for i in range(table.data.shape[0]):
        hs, tp, p = (float(table.data[i, table.columns.index(c)]) for c in (cols["hs"], cols["tp"], weight))
        if p < 0.0:
            raise DataFileError(path, f"{weight} {p!r} is negative", table.line_of(i), weight)
        if (hs, tp) in out:
            raise DataFileError(path, f"the cell Hs {hs:g} m, Tp {tp:g} s appears twice", table.line_of(i))
        out[(hs, tp)] = p
    total = math.fsum(out.values())  # correctly rounded: 0.4 + 0.3 + 0.2 + 0.1 is 1.0, so p / total is p
    if total <= 0.0:
        raise DataFileError(path, f"the {weight} column sums to {total!r}; nothing to weigh")
    return {k: v / total for k, v in out.items()}


#: what a case's result depends on besides its cell and seed: a resumed study must agree on
#: these (the grid, the seeds, the criteria and the statistic may change: the cases are
#: looked up by label and the summary is made again from their values)
RUN_KEYS = ("duration", "controllers", "spectrum", "gamma", "engine", "step", "heading", "rao_file", "overrides")


def resume_conflicts(before: dict, study: Study) -> list[str]:
    """The `RUN_KEYS` on which a study's ``study.json`` (``before``) and ``study`` differ, as
    'duration: 20.0 before, 10.0 now' texts (empty: the cases already done can be kept)."""
    now = json.loads(json.dumps(study_parameters(study), default=str))
    return [f"{k}: {before.get(k)!r} before, {now.get(k)!r} now" for k in RUN_KEYS if before.get(k) != now.get(k)]


def study_parameters(study: Study) -> dict:
    """What made a study's results, for the record beside them."""
    d = asdict(study)
    d["statistic"] = str(study.statistic)
    d["criteria"] = [str(c) for c in study.criteria]
    d["controllers"] = {k: [str(v[0]), str(v[1]) if v[1] else None] for k, v in study.controllers.items()}
    if study.scatter is not None:
        d["scatter"] = [[k[0], k[1], v] for k, v in study.scatter.items()]
    return d
