"""Co-simulation error against the monolithic reference, as a function of the step h.

For each run, the FMU co-simulation (shipped system and parameter set, our master) is
run at several communication steps and its J_L+theta, J_rate and J_power are compared
with the monolithic reference (`dualcrane.engine.reference`: the closed loop of these runs
on its `CLOSED_LOOP_INTEGRATOR`, Radau IIA at rtol `CLOSED_LOOP_RTOL` = 1e-11; the report
names what was used).
"""

from __future__ import annotations

import json
from pathlib import Path

from dualcrane.experiments.parallel import map_tasks
from dualcrane.experiments.scheduler import Scheduler, parse_scheduler

RUNS = ("Run07", "Run21J", "Run24J")
STEPS = (0.02, 0.01, 0.005, 0.001)
KEYS = ("J_l_theta", "J_rate", "J_power")
#: The master issue's criterion at h = 0.01 s.
TOLERANCE = 0.05


#: The reference is sampled this finely and compared on each co-simulation's own grid, so
#: that the Euler sums of both sides use the same samples and only the co-simulation error
#: remains.
REFERENCE_SAMPLE = 0.001
_NEEDED = ("time", "payload_x", "payload_z", "payload_theta", "beta1_dot", "beta2_dot", "Lh1_dot", "Lh2_dot",
           "power", "F1", "F2", "tau1", "tau2")


def _request(task):
    """The run of a task: the shipped system and parameter set of the run's name."""
    from dualcrane.experiments.request import RunRequest
    run, engine, h, algorithm = task
    return RunRequest(run, scenario=run, engine=engine, step=h, algorithm=algorithm)


def _task(task, request=None):
    """``request``: the task's run as it travelled to a Dask worker, or the text of why it
    could not be packaged (`dualcrane.experiments.parallel.map_travelling`)."""
    from dualcrane.core.results import FROM_CSV
    from dualcrane.experiments.runner import run_one
    run, engine, h, algorithm = task
    if isinstance(request, str):
        return task, ({"error": request}, None)
    res, m = run_one(request or _request(task))
    if res.error is not None:
        return task, ({"error": str(res.error)}, None)
    if engine == "reference":
        core = {FROM_CSV.get(k, k): v for k, v in res.columns.items()}
        return task, ({k: core[k] for k in _NEEDED}, res.info.get("wall_time_s"))
    return task, ({**{k: m[k] for k in KEYS}, "flavor": res.info.get("flavor")}, res.info.get("wall_time_s"))


def _reference_metrics(cols, h):
    """Metrics of the finely sampled reference on the grid k h."""
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.metrics import all_metrics
    stride = int(round(h / REFERENCE_SAMPLE))
    g = CraneGeometry()
    m = all_metrics({k: v[::stride] for k, v in cols.items()}, g.Lb1, g.Lb2, g.payload_length)
    return {k: m[k] for k in KEYS}


#: what the master's algorithms do, for the report's text (`dualcrane.cosim.master`)
ALGORITHM_TEXT = {
    "ordered": "ordered: at each t_k the inputs are set in the order of the FMUs' declared dependencies, so the "
               "IK's direct-feedthrough commands are up to date at t_k; then every FMU steps from the t_k values "
               "(not sequential Gauss-Seidel: no FMU sees another's t_k + h outputs)",
    "jacobi": "jacobi: every FMU steps from the outputs read after the previous steps (libcosim's algorithm; "
              "a direct-feedthrough output reaches its consumers one step late)",
}


def reference_integrator() -> str:
    """The reference engine's integrator for the closed loop of the accuracy runs."""
    from dualcrane.engine import reference
    name = reference.CLOSED_LOOP_INTEGRATOR.__name__
    name = {"Radau": "Radau IIA (order 5, implicit)", "DOP853": "DOP853 (order 8, explicit)"}.get(name, name)
    return f"{name}, rtol {reference.CLOSED_LOOP_RTOL:g}"


def measure(runs=RUNS, steps=STEPS, jobs: int = 2, algorithm: str = "ordered", progress=None,
            scheduler=None) -> dict:
    from dualcrane.cosim.master import ALIASES
    algorithm = ALIASES.get(algorithm, algorithm)  # the report names the algorithm, not an old name
    for h in steps:
        if abs(h / REFERENCE_SAMPLE - round(h / REFERENCE_SAMPLE)) > 1e-9:
            raise ValueError(f"step {h} is not a multiple of the reference sampling {REFERENCE_SAMPLE} s")
    tasks = ([(r, "reference", REFERENCE_SAMPLE, algorithm) for r in runs]
             + [(r, "fmpy", h, algorithm) for r in runs for h in steps])
    sched = scheduler if isinstance(scheduler, Scheduler) else parse_scheduler(scheduler, jobs)
    if sched.kind == "processes":
        out = dict(map_tasks(_task, tasks, jobs, progress, scheduler=sched))
    else:  # the runs (reference ones too: they read the shipped sets) travel with their files (#14)
        from dualcrane.experiments.parallel import map_travelling
        out = dict(map_travelling(_task, tasks, [_request(t) for t in tasks], sched, progress))
    flavors = sorted({str(cs.get("flavor")) for (r, engine, h, a), (cs, _) in out.items()
                      if engine == "fmpy" and cs.get("flavor")})
    report = {"algorithm": algorithm, "reference": reference_integrator(), "flavor": ", ".join(flavors) or None,
              "runs": {}}
    for r in runs:
        ref_cols = out[(r, "reference", REFERENCE_SAMPLE, algorithm)][0]
        rows = {}
        for h in steps:
            cs, wall = out[(r, "fmpy", h, algorithm)]
            if "error" in cs or "error" in ref_cols:
                rows[str(h)] = {"error": cs.get("error") or ref_cols.get("error")}
                continue
            ref = _reference_metrics(ref_cols, h)
            rows[str(h)] = {k: {"cosim": cs[k], "reference": ref[k], "rel_error": abs(cs[k] / ref[k] - 1.0)}
                            for k in KEYS}
            rows[str(h)]["wall_time_s"] = wall
        report["runs"][r] = rows
    return report


def write(report: dict, out_dir) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "cosim_accuracy.json").write_text(json.dumps(report, indent=1) + "\n")
    algorithm = report["algorithm"]
    L = ["# Co-simulation error against the monolithic reference", "",
         "Generated by `dualcrane accuracy`. The FMU co-simulation (systems/ik_compensation with the run's "
         f"parameter set, dualcrane's {report.get('flavor') or 'Python'} FMUs on our fmpy master, algorithm {ALGORITHM_TEXT.get(algorithm, algorithm)}) at communication "
         "step h against the monolithic reference (`dualcrane.engine.reference`, the closed loop integrated by "
         f"{report.get('reference', 'DOP853, rtol 1e-10')}, sampled every {REFERENCE_SAMPLE:g} s and compared on "
         "the grid k h, so that both Euler sums use the same instants). Relative error of each metric; the "
         f"criterion of the master issue is {100 * TOLERANCE:.0f} % at h = 0.01 s. The IK controller outputs the "
         "rate commands and their time derivatives, and the actuators hold the commands as a first-order (ramp) "
         "hold; the plant extrapolates its inputs inside a step by their own rates and accelerations. Wall time: of "
         "one co-simulation run, with whatever else ran on the machine (a guide; speed is measured in "
         "benchmarks/).", "",
         "| run | h (s) | J_L+theta | J_rate | J_power | wall time (s) |", "|---|---|---|---|---|---|"]
    for r, rows in report["runs"].items():
        for h, row in rows.items():
            if "error" in row:
                L.append(f"| {r} | {h} | error: {row['error']} | | | |")
                continue
            cells = [f"{100 * row[k]['rel_error']:.4f} %" for k in KEYS]
            L.append(f"| {r} | {h} | " + " | ".join(cells) + f" | {row.get('wall_time_s', 0):.1f} |")
    L.append("")
    path = out / "cosim_accuracy.md"
    path.write_text("\n".join(L) + "\n")
    return path
