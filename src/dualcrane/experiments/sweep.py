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
    """Run one case; never raises: errors land in the row."""
    from dualcrane.experiments.record import completion, limits
    from dualcrane.experiments.request import run as run_one
    row = {"label": case.label, "completed": False, "status": "failed", "stopped_at": "", "reason": "", "error": "",
           "notes": ""}
    try:
        options = {"output": case.output} if case.output and case.engine != "reference" else {}
        res, metrics = run_one(case, **options)
        if case.output:
            from dualcrane.experiments.record import build_record, write_record
            if not res.info.get("csv"):
                res.to_csv(case.output)
            write_record(case.output, build_record(case, res, csv=case.output))
            row["csv"] = case.output
        row["notes_list"] = list(res.info.get("parameter_notes", []))
        row["notes"] = "; ".join(row["notes_list"])
        done = completion(res, *limits(case, res))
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
    except Exception as exc:  # noqa: BLE001 - one bad case must not stop the sweep
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        row["status"] = "failed: " + (row["error"] if len(row["error"]) <= 80 else row["error"][:77] + "...")
    return row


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
    returns the rows in case order."""
    with open(out_csv, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=SWEEP_KEYS)
        w.writeheader()
        f.flush()

        def arrived(i, case, row):
            w.writerow({k: row.get(k, "") for k in SWEEP_KEYS})
            f.flush()

        return map_tasks(run_case, cases, jobs, progress, scheduler=scheduler, on_result=arrived)
