"""Parameter sweeps: many independent cases in worker processes, one summary CSV.

A case is a label plus what `dualcrane run` would be given (system, parameter set,
overrides, engine).  Cases run in parallel; a case that fails is reported in its row
(``error``) and the others finish.  Metrics are in SI units (see `dualcrane.core.metrics`).
"""

from __future__ import annotations

import csv
import itertools

from dualcrane.experiments.parallel import map_tasks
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


def run_case(case: RunRequest) -> dict:
    """Run one case; never raises: errors land in the row.  SIGINT/SIGTERM (in a worker or
    in this process) stop it at its next step: the rows up to there stay in its CSV, its
    run record and row say "stopped at t = ... s (interrupted, SIGTERM)"."""
    from dualcrane.cosim import interrupt
    from dualcrane.experiments.request import HOSTS
    if case.engine in HOSTS:  # a C++ host does not look at the flag: in a worker a signal stops it at once
        return _run_case(case)
    with interrupt.stop_on_signals():  # the whole case, record included: a signal only sets the flag
        return _run_case(case)


def _stop_on_flag(t, t_end):  # noqa: ARG001 - the reference engine's progress(t, t_end)
    """The reference engine has no step loop of ours: its progress callback stops it (it
    keeps the rows up to there, the error is the run's)."""
    from dualcrane.cosim import interrupt
    if interrupt.requested():
        raise interrupt.Interrupted(interrupt.requested(), t)


def _run_case(case: RunRequest) -> dict:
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
            write_record(case.output, build_record(case, res, csv=case.output))
            row["csv"] = case.output
        row["notes_list"] = list(res.info.get("parameter_notes", [])) + (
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

        return map_tasks(run_case, cases, jobs, progress, scheduler=scheduler, on_result=arrived)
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
