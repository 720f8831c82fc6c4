"""Parameter sweeps: many independent cases in worker processes, one summary CSV.

A case is a label plus what `dualcrane run` would be given (system, parameter set,
overrides, engine).  Cases run in parallel; a case that fails is reported in its row
(``error``) and the others finish.  Metrics are in SI units (see `dualcrane.core.metrics`).
On local processes the cases name their systems and files by path; on a Dask scheduler
(local:N, tcp://) each travels as a self-contained .ssp archive (`travelling_tasks`), so
the workers need only the package, and the CSVs of ``--results`` come back to be written
here.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import os
import tempfile
from pathlib import Path

from dualcrane.experiments.parallel import map_tasks
from dualcrane.experiments.scheduler import Scheduler, parse_scheduler
from dualcrane.experiments.request import RunRequest

SUMMARY_KEYS = ("J_l", "J_theta", "J_l_theta", "X_max", "Z_max", "theta_max", "J_rate", "J_power", "power_max")
PER_CRANE_KEYS = ("tension_max", "torque_max", "hoist_rate_max", "luff_rate_max")


def grid(overrides: list[str]) -> list[list[str]]:
    """['plant.mp=1000,2000', 'ik.W_11=1,1e6'] -> the cartesian product as --set lists."""
    axes = []
    for text in overrides:
        lhs, sep, rhs = text.partition("=")
        if not sep:
            raise ValueError(f"--vary {text!r}: expected instance.variable=v1,v2,...")
        axes.append([f"{lhs}={v.strip()}" for v in rhs.split(",") if v.strip()])
    return [list(p) for p in itertools.product(*axes)] if axes else [[]]


def run_case(case: RunRequest, travelled: dict | None = None) -> dict:
    """Run one case; never raises: errors land in the row.  SIGINT/SIGTERM (in a worker or
    in this process) stop it at its next step: the rows up to there stay in its CSV, its
    run record and row say "stopped at t = ... s (interrupted, SIGTERM)"."""
    from dualcrane.cosim import interrupt
    from dualcrane.experiments.request import HOSTS
    if case.engine in HOSTS:  # a C++ host does not look at the flag: in a worker a signal stops it at once
        return _run_case(case, travelled)
    with interrupt.stop_on_signals():  # the whole case, record included: a signal only sets the flag
        return _run_case(case, travelled)


def _stop_on_flag(t, t_end):  # noqa: ARG001 - the reference engine's progress(t, t_end)
    """The reference engine has no step loop of ours: its progress callback stops it (it
    keeps the rows up to there, the error is the run's)."""
    from dualcrane.cosim import interrupt
    if interrupt.requested():
        raise interrupt.Interrupted(interrupt.requested(), t)


def _run_case(case: RunRequest, travelled: dict | None = None) -> dict:
    """One case's row (`run_case`).  ``travelled``: a case run from its archive on a Dask
    worker (`run_travelled_case`): its CSV is written to ``case.output`` (a temp file
    there) but its record is not: its result's ``info`` and ``error`` go into
    ``travelled`` for the client, which names the original system in it."""
    import signal

    from dualcrane.cosim import interrupt
    from dualcrane.cosim.interrupt import Interrupted
    from dualcrane.experiments.record import completion, limits, short_reason
    from dualcrane.experiments.request import run as run_one
    row = {"label": case.label, "completed": False, "status": "failed", "stopped_at": "", "reason": "", "error": "",
           "notes": ""}
    try:
        options = {"output": case.output} if case.output and case.engine != "reference" else {}
        if case.engine == "fmpy":  # a stop time that is not a multiple of h: a last partial step, said in notes
            options["end"] = "partial"
            # no column in memory (rows stream to the case's CSV, if any): the metrics are
            # summed on line, so a case's memory does not grow with its length (#12)
            options["keep"] = ()
        if case.engine == "reference":
            options["progress"] = _stop_on_flag
        res, metrics = run_one(case, **options)
        t = res.columns.get("time")
        if isinstance(res.error, Interrupted) and t is not None and len(t):  # the reference: its last row's time
            res.error = Interrupted(res.error.signum, float(t[-1]))         # (the solver was a little beyond)
        if case.output:
            from dualcrane.experiments.record import build_record, write_record
            if not res.info.get("csv"):
                res.to_csv(case.output)
            if travelled is None:
                write_record(case.output, build_record(case, res, csv=case.output))
                row["csv"] = case.output
            else:  # the client writes the CSV and the record (`_finish_travelled`)
                keep = ("stop_time", "step", "rig", "values", "schedule_changes", "ship_translation_frame",
                        "flavor", "algorithm")
                travelled.update(record=build_record(case, res, csv=case.output),
                                 info={k: res.info[k] for k in keep if k in res.info})
        own = travelled["notes"] if travelled is not None else res.info.get("parameter_notes", [])
        row["notes_list"] = list(own) + (
            [res.info["note"]] if res.info.get("note") else [])  # the master's: a partial last step, ...
        row["notes"] = "; ".join(row["notes_list"])
        done = completion(_with_end_time(res), *limits(case, res))
        row["completed"] = done.completed
        row["status"] = "completed" if done.completed else done.describe()
        if not done.completed:
            row["stopped_at"] = done.end
            row["reason"] = done.reason
            row["error"] = done.error
        for k in SUMMARY_KEYS:
            row[k] = metrics.get(k, "")
        for k in PER_CRANE_KEYS:
            v = metrics.get(k, ["", ""])
            row[f"{k}_1"], row[f"{k}_2"] = v if isinstance(v, list) else ("", "")
    except (Interrupted, KeyboardInterrupt) as exc:  # stopped before its first row (or a host's run)
        sig = getattr(exc, "signum", 0) or interrupt.requested() or signal.SIGINT
        row["reason"] = short_reason(Interrupted(sig))
        row["error"] = str(Interrupted(sig, getattr(exc, "time", None)))
        row["status"] = f"stopped before its first row ({row['reason']})"
    except Exception as exc:  # noqa: BLE001 - one bad case must not stop the sweep
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        row["status"] = "failed: " + (row["error"] if len(row["error"]) <= 80 else row["error"][:77] + "...")
    return row


def _with_end_time(res):
    """The result for `completion`: a master's run that kept no columns says its last row's
    time in ``info["end_time"]`` (the summary row needs no CSV for it)."""
    if "time" in res.columns or res.info.get("end_time") is None:
        return res
    import types
    return types.SimpleNamespace(columns={"time": [res.info["end_time"]]}, error=res.error, info=res.info)


#: completed: True only for a run that reached its stop time; status: "completed",
#: "stopped at t = ... s (reason)" (its metrics cover the rows up to there) or "failed: ..."
#: (no rows: the case could not start); notes: the parameter reader's notes of the case
#: ("Jp follows mp: Jp = ... kg.m2 (uniform bar, Eq. III.1)", ...), joined by "; "
SWEEP_KEYS = ["label", "completed", "status", "stopped_at", "reason", "error", *SUMMARY_KEYS] + [
    f"{k}_{i}" for k in PER_CRANE_KEYS for i in (1, 2)] + ["notes", "csv"]


def case_file_name(label: str) -> str:
    """A case's CSV file name from its label ('Run21J[ship.heave_amplitude_1=0.5]' ->
    'Run21J_ship.heave_amplitude_1=0.5_.csv'): letters, digits and ._=+- kept."""
    import re
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", label) + ".csv"


# --------------------------------------------------------------------------------------
# On a Dask cluster (local:N, tcp://) the cases travel with their files (#14)
# --------------------------------------------------------------------------------------
def travelling_tasks(cases: list[RunRequest]) -> tuple[list[dict], dict, list[dict]]:
    """(tasks, {sha256: archive bytes} of the archives several cases share (the others are
    in their task's ``archive``), per case what its record names) for a Dask
    scheduler: each case's system with its parameter sets *and* overrides is packaged here
    as one self-contained .ssp (`dualcrane.cosim.ssp_package.package_ssp`, FMUs of its
    flavour included; the same archive once for the cases that share one), so a worker
    needs only the package.  The overrides go into the archive rather than onto it: a
    flattened archive holds derived values (Jp of mp, the pose's initial positions) as
    values, so plant.mp set on it would not move Jp.  What the archive cannot hold is
    resolved here and travels in the request: the stop time and step (the run's own, from
    its parameter files' annotations), the files' dualcrane.schedule changes (as --at
    changes, after them the case's own) and the reader's notes.  A case that cannot be
    packaged gets its failed row here (as `run_case` would say it)."""
    import dataclasses
    import tempfile
    from pathlib import Path

    from dualcrane.cosim import schedule as _schedule
    from dualcrane.cosim import ssp
    from dualcrane.cosim.ssp_package import package_ssp
    from dualcrane.experiments import runner
    tasks, archives, names, packed = [], {}, [], {}
    with tempfile.TemporaryDirectory(prefix="dualcrane-sweep-") as tmp:
        for i, case in enumerate(cases):
            names.append({})
            try:
                system_dir, psets, own = runner.request_sets(case)
                flavor = runner.check_flavor(case.flavor)
                fdir = runner.fmu_dir(flavor)
                system = ssp.load_system(system_dir)
                try:
                    stop = runner.stop_time(case, system, own)
                    step = runner.step_size(case, system, own)
                    resolution = runner.resolve_values(system, psets, list(case.overrides),
                                                       skip_unknown_components=bool(case.scenario),
                                                       build_missing=runner.FmuBuilder(flavor), fmu_dirs=[fdir])
                finally:
                    ssp.release(system)
                notes = list(resolution.notes)
                warning = runner.listing_warning(runner.values_of(resolution))
                if warning:
                    notes.append(warning)
                changes = _schedule.from_files(resolution) + list(case.schedule)
                key = (str(system_dir), tuple(str(p) for p in psets), tuple(case.overrides), str(fdir))
                if key not in packed:
                    path = package_ssp(system_dir, fdir, Path(tmp) / f"{i}.ssp", parameters=psets or None,
                                       overrides=list(case.overrides))
                    data = path.read_bytes()
                    path.unlink()
                    packed[key] = hashlib.sha256(data).hexdigest()
                    archives[packed[key]] = data
                names[i] = {"system": str(system_dir), "parameter_sets": [str(p) for p in psets], "notes": notes,
                            "pose": dict(resolution.pose) if resolution.pose is not None else None,
                            "fmu_dirs": [str(fdir)]}
                req = dataclasses.replace(case, scenario=None, system=None, parameters=[], overrides=[],
                                          stop_time=stop, step=step, schedule=tuple(changes), output=None)
                tasks.append({"case": req, "sha256": packed[key], "notes": notes, "output": bool(case.output)})
            except Exception as exc:  # noqa: BLE001 - as run_case: one bad case must not stop the sweep
                error = f"{type(exc).__name__}: {exc}".replace("\n", " ")
                tasks.append({"row": {"label": case.label, "completed": False, "error": error, "stopped_at": "",
                                      "reason": "", "notes": "", "status": "failed: " + (
                                          error if len(error) <= 80 else error[:77] + "...")}})
    # an archive of one case only (a --vary grid: every case its own) goes with its task, to
    # the one worker that runs it; one that several cases share, to every worker once
    uses = {}
    for t in tasks:
        if "sha256" in t:
            uses[t["sha256"]] = uses.get(t["sha256"], 0) + 1
    for t in tasks:
        if uses.get(t.get("sha256")) == 1:
            t["archive"] = archives.pop(t["sha256"])
    return tasks, archives, names


def run_travelled_case(task: dict, archives: dict) -> dict:
    """`run_case` on a Dask worker: the case's archive is ``task['archive']`` or
    ``archives[task['sha256']]`` (`Scheduler.run`'s ``shared``), written once per worker machine to its temp folder
    (`dualcrane.experiments.operability.cached_archive`); a case with a CSV writes it to a
    temp file whose bytes, with its record, go back in the row (``travelled``) for the
    client to write (`_finish_travelled`).  ``task['run']``, if given: what is run instead
    of `run_case`, on the case whose ``system`` is the archive; its answer is returned."""
    import dataclasses
    import os
    import shutil
    import tempfile

    from dualcrane.cosim import tempfiles
    from dualcrane.experiments.operability import cached_archive
    if "row" in task:
        return dict(task["row"])
    before = tempfiles.registered()
    tmp = tempfile.mkdtemp(prefix="dualcrane-sweep-case-") if task["output"] else None
    try:
        archive = cached_archive(task["sha256"], lambda: task["archive"] if "archive" in task
                                 else archives[task["sha256"]], task.get("token", ""))
        if "run" in task:  # another study's function of the request (paper, accuracy, lab: `parallel.map_travelling`)
            return task["run"](dataclasses.replace(task["case"], system=str(archive)))
        case = dataclasses.replace(task["case"], system=str(archive),
                                   output=os.path.join(tmp, "case.csv") if tmp else None)
        travelled = {"notes": task["notes"]}
        row = run_case(case, travelled)
        row.pop("csv", None)
        if tmp and os.path.isfile(case.output):
            with open(case.output, "rb") as f:
                travelled["csv_bytes"] = f.read()
        row["travelled"] = travelled
        return row
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        tempfiles.remove_since(before)  # the run's extracted archive and FMUs


def _finish_travelled(case: RunRequest, names: dict, row: dict) -> None:
    """On the client: a travelled case's CSV written to ``case.output`` and its record
    beside it, naming the original system, parameter sets, overrides and this machine's
    FMUs (as `run_case` writes them on local processes); the run's own fields (its end,
    rows, values) are the worker's."""
    import types

    from dualcrane.experiments.record import build_record, write_record
    travelled = row.pop("travelled", None) or {}
    if not case.output or "csv_bytes" not in travelled:
        return
    with open(case.output, "wb") as f:
        f.write(travelled["csv_bytes"])
    info = {**travelled.get("info", {}), "system": names["system"], "parameter_sets": names["parameter_sets"],
            "parameter_notes": names["notes"], "fmu_dirs": names["fmu_dirs"]}
    if names.get("pose") is not None:
        info["pose"] = names["pose"]
    worker = travelled.get("record") or {}
    rec = build_record(case, types.SimpleNamespace(columns={}, error=None, info=info), csv=case.output)
    rec.update({k: worker[k] for k in ("completed", "end_time", "stopped_at", "reason", "error", "rows") if k in worker})
    write_record(case.output, rec)
    row["csv"] = case.output


def run_sweep(cases: list[RunRequest], out_csv, jobs: int = 2, progress=None, scheduler=None) -> list[dict]:
    """Run ``cases`` on ``scheduler`` (default: ``jobs`` local processes), appending each
    finished case's row to ``out_csv`` as it ends (so a sweep that dies keeps what it did);
    returns the rows in case order.  On SIGINT/SIGTERM the running cases stop at their next
    step and their rows ("stopped at t = ... s (interrupted, ...)") join the finished ones in
    ``out_csv``; then `dualcrane.experiments.scheduler.TasksInterrupted` is raised (its
    ``results``: the rows, None for the cases not run; `interrupted_text` says it)."""
    from dualcrane.cosim.output import OutputError
    written = [0]

    def failed(exc):
        return OutputError(f"cannot write the sweep summary {out_csv}: {exc.strerror or exc} "
                           f"({written[0]} of {len(cases)} case rows written)", out_csv)
    try:
        f = open(out_csv, "w", newline="", encoding="utf-8")
    except OSError as exc:
        raise failed(exc) from None
    try:
        w = csv.DictWriter(f, fieldnames=SWEEP_KEYS)
        try:
            w.writeheader()
            f.flush()
        except OSError as exc:
            raise failed(exc) from None

        def arrived(i, case, row):
            try:
                w.writerow({k: row.get(k, "") for k in SWEEP_KEYS})
                f.flush()
            except OSError as exc:  # a full disk: the sweep stops (its cases' own CSVs keep their rows)
                raise failed(exc) from None
            written[0] += 1

        sched = scheduler if isinstance(scheduler, Scheduler) else parse_scheduler(scheduler, jobs)
        if sched.kind == "processes":  # the workers see this machine's files: the cases name them
            return map_tasks(run_case, cases, jobs, progress, scheduler=sched, on_result=arrived)
        tasks, archives, names = travelling_tasks(cases)
        token = os.urandom(4).hex()  # names this sweep's archive files on the workers (cached_archive)
        for t in tasks:
            t["token"] = token
        count = [0]

        def travelled_arrived(i, task, row):
            _finish_travelled(cases[i], names[i], row)
            arrived(i, cases[i], row)
            count[0] += 1
            if progress:
                progress(count[0], len(cases), cases[i])
        try:
            return sched.run(run_travelled_case, tasks, on_result=travelled_arrived, shared=archives)
        finally:  # this machine's copies of the sweep's archives (a LocalCluster's workers)
            from dualcrane.experiments.operability import CACHE_PREFIX
            for p in Path(tempfile.gettempdir()).glob(f"{CACHE_PREFIX}{token}-*.ssp"):
                try:
                    p.unlink()
                except OSError:
                    pass
    finally:
        try:
            f.close()
        except OSError:
            pass

def interrupted_cases(rows) -> list[dict]:
    """The rows of the cases a signal stopped (reason "interrupted, ...")."""
    return [r for r in rows if r is not None and str(r.get("reason", "")).startswith("interrupted")]


def interrupted_text(exc, out_csv) -> str:
    """What a sweep that a signal stopped says (`TasksInterrupted` ``exc``): 'interrupted at
    t = 1.2 s (case A), t = 0.8 s (case B) (SIGTERM): 3 of 5 cases finished, ...'."""
    from dualcrane.experiments.scheduler import _SIGNAL_NAMES
    rows = exc.results
    stopped = interrupted_cases(rows)
    finished = sum(1 for r in rows if r is not None) - len(stopped)
    sig = _SIGNAL_NAMES.get(exc.signum, f"signal {exc.signum}")
    where = ", ".join(f"t = {float(r['stopped_at'] or 0):.6g} s ({r['label']})" for r in stopped[:5])
    if len(stopped) > 5:
        where += f" and {len(stopped) - 5} more"
    at = f"interrupted at {where}" if stopped else "interrupted between cases"
    text = f"{at} ({sig}): {finished} of {len(rows)} cases finished"
    if stopped:
        text += f", {len(stopped)} stopped with their rows up to there"
    text += f" (all in {out_csv})"
    n_not = sum(1 for r in rows if r is None)
    if n_not:
        text += f"; {n_not} not run"
    return text
