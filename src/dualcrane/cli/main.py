"""The `dualcrane` command line."""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

from dualcrane.core.errors import DualCraneError as DualCraneErrorBase

DEFAULT_RUN = "Default"


class Progress:
    """A one-line progress indicator on stderr for runs longer than a few seconds."""

    def __init__(self, label: str, enabled: bool = True):
        self.label = label
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.last = -1.0
        self.next_quarter = 0.25

    def __call__(self, done, total, *_):
        if not self.enabled:
            return
        now = time.perf_counter()
        frac = done / total if total else 1.0
        if now - self.t0 < 2.0:
            return
        if not self.tty:  # a log file: one line per quarter
            if frac + 1e-12 >= self.next_quarter:
                self.next_quarter = (int(frac * 4) + 1) / 4
                sys.stderr.write(f"{self.label}: {100 * frac:3.0f} % after {now - self.t0:.0f} s\n")
                self.last = now
            return
        if now - self.last < 0.5 and done < total:
            return
        self.last = now
        bar = "#" * int(30 * frac)
        eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else float("nan")
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f} %  eta {eta:5.0f} s")
        sys.stderr.flush()

    def close(self):
        if self.enabled and self.tty and self.last >= 0:
            sys.stderr.write("\n")


class UsageError(DualCraneErrorBase, ValueError):
    """A command line that cannot be run as given (exit code 2)."""

    exit_code = 2


#: more steps than this need --force
MAX_STEPS = 10**7


def _seconds(text: str) -> float:
    """An argparse type: a finite number of seconds (nan, inf and words are refused)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number of seconds")
    return v


#: --pose NAME=VALUE: the names and their units on the command line (an engineer's: m and
#: deg), each to the SI value of pose.NAME (RIG_SPEC: height m, theta_p/rho_I1/rho_I2 rad, x8 m)
POSE_NAMES = {"height": ("m", 1.0), "theta_p": ("deg", math.pi / 180.0), "rho_I1": ("deg", math.pi / 180.0),
              "rho_I2": ("deg", math.pi / 180.0), "x8": ("m", 1.0)}


def pose_overrides(text: str | None) -> list[str]:
    """`--pose height=5,theta_p=0,rho_I1=10` -> ['pose.height=5.0', 'pose.theta_p=0.0',
    'pose.rho_I1=0.174...'] (SI; the parameter reader computes the actuators' initial
    positions from the pose, Eq. III.2-III.5, rho_I2 by default from equilibrium, Eq. IV.1)."""
    if not text:
        return []
    out, seen = [], set()
    for item in text.split(","):
        name, sep, raw = item.strip().partition("=")
        name = name.strip()
        if not sep or name not in POSE_NAMES:
            raise UsageError(f"--pose {text!r}: {item.strip()!r} is not NAME=VALUE with NAME one of "
                             f"{', '.join(f'{n} ({u})' for n, (u, _) in POSE_NAMES.items())}")
        if name in seen:
            raise UsageError(f"--pose {text!r}: {name} is given twice")
        seen.add(name)
        try:
            v = float(raw)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise UsageError(f"--pose {text!r}: {name} = {raw.strip()!r} is not a finite number of "
                             f"{POSE_NAMES[name][0]}")
        out.append(f"pose.{name}={v * POSE_NAMES[name][1]!r}")
    return out


def _cases(args):
    """The runs a `dualcrane run` invocation asks for, as sweep Cases."""
    from dualcrane.experiments.request import RunRequest
    overrides = pose_overrides(getattr(args, "pose", None)) + list(args.set or [])
    from dualcrane.cli import schedule as cli_schedule
    common = dict(parameters=list(args.parameters or []), overrides=overrides, engine=args.engine,
                  stop_time=args.stop_time, step=args.step, algorithm=args.algorithm, record=args.record,
                  schedule=cli_schedule.changes(args), flavor=args.flavor)
    if args.system is not None:
        if args.scenario:
            raise UsageError("give either a SYSTEM or --scenario, not both")
        system = _system_location(args)
        if Path(args.system).suffix.lower() == ".fmu":
            common["overrides"] = _single_fmu_overrides(Path(args.system).stem, common["overrides"])
        label = Path(args.ssd).stem if getattr(args, "ssd", None) else (Path(args.system).stem or "system")
        return [RunRequest(label, system=str(system), **common)]
    if getattr(args, "ssd", None):
        raise UsageError("--ssd chooses the .ssd inside an .ssp SYSTEM")
    name = args.scenario or DEFAULT_RUN
    control = args.control or ("both" if args.scenario is None else "on")
    controls = ("on", "off") if control == "both" else (control,)
    return [RunRequest(name if c == "on" else f"{name}_off", scenario=name, control=c, **common) for c in controls]


def _system_location(args):
    """SYSTEM as the runner loads it: with --ssd, the chosen .ssd inside the (once)
    extracted .ssp."""
    from dualcrane.cosim import ssp
    loc = Path(args.system)
    if not getattr(args, "ssd", None):
        return loc
    if loc.suffix.lower() != ".ssp" or not loc.is_file():
        raise UsageError(f"--ssd {args.ssd}: {loc} is not an .ssp archive")
    root = ssp.extract_archive(loc)
    name = args.ssd if args.ssd.lower().endswith(".ssd") else args.ssd + ".ssd"
    path = root / name
    if not path.is_file():
        found = ssp.ssd_files(root)
        raise UsageError(f"--ssd {args.ssd}: {loc} has no {name} at its root (it has {', '.join(found) or 'no .ssd'})")
    return path


def _single_fmu_overrides(instance: str, overrides):
    """`dualcrane run X.fmu --set k=2`: the variable of the one instance (named X)."""
    out = []
    for text in overrides:
        lhs = text.partition("=")[0].strip()
        out.append(text if lhs.startswith(instance + ".") else f"{instance}.{text.strip()}")
    return out


def _stop_on(reference_progress):
    """A progress callback that also stops the reference engine (which has no step loop of
    ours) when a signal asked to stop."""
    from dualcrane.cosim import interrupt

    def progress(*a):
        if interrupt.requested():
            raise interrupt.Interrupted(interrupt.requested(), None)
        reference_progress(*a)
    return progress


def _read_numeric_columns(csv_path, info) -> dict:
    """The numeric columns of a result CSV (core names), for the plots after a streamed run."""
    from dualcrane.core.results import read_csv
    names, kinds = info.get("columns") or (), info.get("kinds") or ()
    return read_csv(csv_path, skip=[n for n, k in zip(names, kinds) if k == "String"])


_PRE_RUN = re.compile(r"^(\S+) s simulated, step ")


def _run_log(msg: str) -> None:
    """The runner's messages, indented.  Before a run the runner says what it will do;
    "100 s simulated" is said after it, only of a run that got there (#17)."""
    msg = _PRE_RUN.sub(r"to t = \1 s, step ", msg)
    print(f"  {msg}", flush=True)


def cmd_run(args) -> int:
    from dualcrane.cosim import interrupt, tempfiles
    before = tempfiles.registered()
    try:
        with interrupt.stop_on_signals():
            return _run(args)
    finally:
        tempfiles.remove_since(before)  # every temporary folder of the run, on every way out


def _run(args) -> int:
    from dualcrane.cli.plots import plot_runs
    from dualcrane.core.results import FROM_CSV
    from dualcrane.cosim import interrupt
    from dualcrane.cosim.output import check_output_folder, check_output_path
    from dualcrane.experiments.record import Completion, build_record, record_path, write_record
    from dualcrane.experiments.request import HOSTS
    from dualcrane.experiments.request import run as run_one
    cases = _cases(args)
    # every output path is checked before anything is loaded or run
    out_dir = Path(args.out)
    single = bool(args.output) and len(cases) == 1
    csvs = {c.label: (Path(args.output) if single else out_dir / f"{c.label}.csv") for c in cases}
    if args.output and not single:
        print(f"  --output applies to a single run; {len(cases)} runs write {out_dir}/<run>.csv")
    if not single or args.plots is None:
        check_output_folder(out_dir, "--out folder")
    for c in cases:
        check_output_path(csvs[c.label], "--output" if single else "result file")
    plots_dir = None
    if args.plots != "none":
        plots_dir = Path(args.plots) if args.plots else out_dir / "plots"
        check_output_folder(plots_dir, "--plots folder", create=False)
    keep = ()  # every row streams to the CSV; the metrics are summed on line (memory flat, #12)
    status = 0
    results, metrics, stopped, meta = {}, {}, {}, {}
    for case in cases:
        if interrupt.requested():
            break
        what = case.scenario or case.system
        print(f"{case.label}: {what} [{'control ' + case.control if case.scenario else 'system'}] on the "
              f"{case.engine} engine" + (f", {case.algorithm}" if case.engine == "fmpy" else "")
              + (f", {case.flavor} FMUs" if case.engine != "reference" else ""), flush=True)
        csv = csvs[case.label]
        prog = Progress(case.label, enabled=not args.quiet)
        options = {}
        if case.engine == "fmpy":
            options = dict(output=csv, keep=keep, max_steps=None if args.force else MAX_STEPS, end="partial")
        elif case.engine in HOSTS:
            options = dict(output=csv)
            case.max_steps = None if args.force else MAX_STEPS  # checked before the host loads anything
        try:
            res, m = run_one(case, progress=prog if case.engine == "fmpy" else _stop_on(prog),
                             log=_run_log, **options)
        except interrupt.Interrupted as exc:
            prog.close()
            print(f"dualcrane run: {case.label}: interrupted at t = 0 s (the reference engine keeps no partial "
                  "rows); nothing written", file=sys.stderr)
            return exc.exit_code
        prog.close()
        if case.engine == "reference":
            try:
                res.to_csv(csv)
            except OSError as exc:
                raise UsageError(f"cannot write {csv}: {exc.strerror or exc}") from None
        n = res.info.get("rows", len(res.columns.get("time", [])))
        done = None
        if case.engine != "fmpy" or res.info.get("csv"):
            rec = build_record(case, res, csv=csv)
            write_record(csv, rec)
            done = Completion.from_record(rec)
            print(f"  {done.describe()}; wrote {csv} ({n} rows) and {record_path(csv).name}")
        if res.error is not None:
            code = getattr(res.error, "exit_code", 1)
            if isinstance(res.error, interrupt.Interrupted):
                t = res.error.time
                print(f"dualcrane run: {case.label} interrupted at t = {t if t is not None else 0:.6g} s "
                      f"({'SIGINT' if res.error.signum == 2 else 'SIGTERM' if res.error.signum == 15 else res.error.signum}); "
                      f"the {n} rows computed are in {csv}", file=sys.stderr)
                return code
            if n == 0:
                print(f"dualcrane run: {case.label}: {res.error}", file=sys.stderr)
            else:
                print(f"dualcrane run: {case.label} stopped: {res.error}\n  the {n} rows computed before are in "
                      f"{csv}", file=sys.stderr)
            status = max(status, code)
        if m:
            key = case.control if case.scenario else case.label
            metrics[key] = m
            if done is not None and not done.completed:
                stopped[key] = done
            if plots_dir is not None:
                results[key] = (_read_numeric_columns(csv, res.info) if case.engine == "fmpy" else
                                {FROM_CSV.get(k, k): v for k, v in res.columns.items()})
                if done is not None:
                    r = rec["rig"]
                    meta[key] = {"rig": (r["Lb1"], r["Lb2"], r["dp1"] + r["dp2"]),
                                 "frame": rec["ship_translation_frame"],
                                 "stopped": None if done.completed else done.describe(), "record": rec}
    for k, m in metrics.items():
        extra = f", J_rate {m['J_rate']:.4f} m/s, J_power {m['J_power'] / 1e3:.4f} kW" if "J_rate" in m else ""
        name = ('control ' + k) if k in ('on', 'off') else k
        if k in stopped:  # the metrics of a cut-off run are not the run's: say so on the same line
            name += f" [{stopped[k].describe()}, metrics up to there]"
        print(f"  {name:11s}: J_L+theta {m['J_l_theta']:.4f} m, X_max {m['X_max']:.4f} m, "
              f"Z_max {m['Z_max']:.4f} m, theta_max {math.degrees(m['theta_max']):.4f} deg{extra}")
    if stopped and "on" in metrics and "off" in metrics:
        print("motion reduction: not computed, " + "; ".join(f"control {k} {d.describe()}" for k, d in stopped.items()))
    elif "on" in metrics and "off" in metrics:
        on, off = metrics["on"]["J_l_theta"], metrics["off"]["J_l_theta"]
        print(f"motion reduction: J_L+theta {off:.4f} m -> {on:.4f} m, {100 * (1 - on / off):.1f} % less payload motion")
    if plots_dir is not None and results and not interrupt.requested():
        check_output_folder(plots_dir, "--plots folder")
        labels = {k: (f"control {k}" if k in ("on", "off") else k) for k in results}
        paths = plot_runs({labels[k]: v for k, v in results.items()}, plots_dir,
                          title=cases[0].scenario or cases[0].label, meta={labels[k]: v for k, v in meta.items()})
        print(f"  wrote {len(paths)} plots to {paths[0].parent}")
    if interrupt.requested():
        print("dualcrane run: interrupted between runs; the next run was not started", file=sys.stderr)
        return 128 + interrupt.requested()
    return status


def cmd_paper(args) -> int:
    from dualcrane.experiments import paper
    from dualcrane.experiments.paper_data import TABLE2, TABLE4
    runs = args.runs.split(",") if args.runs else list(TABLE4)
    rows = [r[:2] for r in TABLE2]
    if args.table2 == "none":
        rows = []
    prog = Progress("paper", enabled=not args.quiet)
    t0 = time.perf_counter()
    report = paper.run_paper(jobs=args.jobs, runs=runs, table2_rows=rows, progress=prog, engine=args.engine,
                             scheduler=_scheduler(args))
    prog.close()
    md, js = paper.write_report(report, args.out)
    cmp = paper.compare_report(report)
    print(f"wrote {md} and {js} in {time.perf_counter() - t0:.0f} s")
    med = cmp["summary"]["table2_median"]
    if rows:
        print("Table 2 median relative error: " + ", ".join(f"{k} {100 * v:.2f} %" for k, v in med.items() if v is not None))
    return 0


def _lab_fmpy_run(results_dir, flavor: str = "native"):
    """labmodel.table6's runner for the FMUs of ``flavor``: the shipped systems/lab_model set
    (control off: open_loop with the same set), each run's columns written to results_dir if
    given."""
    from types import SimpleNamespace

    from dualcrane.core.results import FROM_CSV
    from dualcrane.experiments.runner import run_one
    from dualcrane.experiments.request import RunRequest

    def run(sc):
        control = "on" if sc.control == "ik" else "off"
        label = sc.name if control == "on" else f"{sc.name}_off"
        case = RunRequest(label, scenario=sc.name, control=control, engine="fmpy", flavor=flavor)
        res, _ = run_one(case)
        if results_dir is not None:
            from dualcrane.experiments.record import build_record, write_record
            path = Path(results_dir) / f"{label}.csv"
            res.to_csv(path)
            write_record(path, build_record(case, res, csv=path))
        return SimpleNamespace(columns={FROM_CSV.get(k, k): v for k, v in res.columns.items()}, error=res.error)
    return run


def cmd_lab(args) -> int:
    from dualcrane.experiments import labmodel
    out = Path(args.out)
    results = Path(args.results) if args.results else None
    if results is not None:
        results.mkdir(parents=True, exist_ok=True)
    prog = Progress("lab", enabled=not args.quiet)
    t0 = time.perf_counter()
    if args.engine == "fmpy":
        sched = _scheduler(args)
        if sched.kind != "processes":  # Dask: the runs travel with their files (#14)
            if results is not None:
                raise SystemExit("dualcrane lab: --results needs --scheduler processes (on a Dask scheduler the "
                                 "runs' CSVs are not sent back yet)")
            table = labmodel.table6(progress=prog, engine="fmpy", flavor=args.flavor, scheduler=sched)
        else:  # in this process, one run after the other (as before)
            table = labmodel.table6(run=_lab_fmpy_run(results, args.flavor), progress=prog, engine="fmpy")
        stem = "report_lab_fmu"
    else:
        if results is not None:
            raise SystemExit("dualcrane lab: --results needs --engine fmpy (use `dualcrane run --scenario <set> --engine "
                             "reference` for one reference run's CSV)")
        table = labmodel.table6(progress=prog, jobs=args.jobs, scheduler=_scheduler(args))
        stem = "report_lab"
    prog.close()
    md, js = labmodel.write_report(table, out / f"{stem}.md", out / f"{stem}.json")
    print(f"wrote {md} and {js} in {time.perf_counter() - t0:.0f} s ({args.engine} engine)")
    print(f"{'case':16s} {'control':12s} {'J_L+theta (mm)':>15s} {'Table 6 sim.':>13s} {'model':>7s}")
    status = 0
    for case, row in table["cases"].items():
        for key in ("uncontrolled", "controlled"):
            e = row[key]
            j = e["simulated_mm"]
            print(f"{case:16s} {key:12s} {j if j is not None else float('nan'):15.2f} "
                  f"{e['table_simulation_mm']:13.1f} {e['table_model_mm']:7.1f}" + (f"  ERROR {e['error']}"
                                                                                    if e.get("error") else ""))
            status = status or (1 if e.get("error") else 0)
    return status


def _rig_and_frame(args, csv_path, what: str):
    """(Lb1, Lb2, payload length, frame, record or None) of a result CSV: the run record
    beside it (`dualcrane.experiments.record`), else the dissertation's rig; the --Lb1 ...
    --frame flags override either."""
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.experiments.record import read_record
    rec = read_record(csv_path)
    rig = dict((rec or {}).get("rig") or {})
    for k in ("Lb1", "Lb2", "dp1", "dp2"):
        if getattr(args, k, None) is not None:
            rig[k] = getattr(args, k)
    g = CraneGeometry(**{k: float(rig[k]) for k in ("Lb1", "Lb2", "dp1", "dp2") if k in rig})
    frame = getattr(args, "frame", None) or (rec or {}).get("ship_translation_frame") or "inertial"
    if rec is None and not all(getattr(args, k, None) is not None for k in ("Lb1", "Lb2", "dp1", "dp2")):
        print(f"dualcrane {what}: {csv_path}: no run record beside it; the dissertation's rig (Lb {g.Lb1:.4f} m, "
              f"dp {g.dp1:g} m) and the inertial frame unless given by flags", file=sys.stderr)
    return g.Lb1, g.Lb2, g.payload_length, frame, rec


def cmd_metrics(args) -> int:
    from dualcrane.core.results import read_csv
    from dualcrane.core.metrics import all_metrics
    from dualcrane.experiments.record import ends_early
    try:
        cols = read_csv(args.csv)
    except (OSError, ValueError) as exc:
        raise SystemExit(f"dualcrane metrics: {exc}")
    Lb1, Lb2, Lp, frame, rec = _rig_and_frame(args, args.csv, "metrics")
    missing = [k for k in ("payload_x", "payload_z", "payload_theta") if k not in cols]
    if missing:
        raise SystemExit(f"dualcrane metrics: {args.csv} lacks the columns {missing} (plant.payload_*)")
    m = all_metrics(cols, Lb1, Lb2, Lp, ship_translation_frame=frame)
    short = ends_early(rec, cols["time"]) if rec is not None else None
    if short:
        print(f"dualcrane metrics: warning: {args.csv}: {short}; these metrics cover only the rows up to there",
              file=sys.stderr)
    status = 1 if short and args.strict else 0
    if args.json:
        print(json.dumps(m, indent=1))
        return status
    rows = [("J_l", "m"), ("J_theta", "m"), ("J_l_theta", "m"), ("X_max", "m"), ("Z_max", "m"), ("theta_max", "rad"),
            ("J_rate", "m/s"), ("J_power", "W"), ("tension_max", "N"), ("torque_max", "N m"),
            ("hoist_rate_max", "m/s"), ("luff_rate_max", "rad/s"), ("power_max", "W")]
    print(f"{'metric':16s} {'value':>28s}  unit")
    for k, u in rows:
        if k in m:
            v = m[k]
            s = "[" + ", ".join(f"{x:.6g}" for x in v) + "]" if isinstance(v, list) else f"{v:.6g}"
            print(f"{k:16s} {s:>28s}  {u}")
    if short:
        print(f"(not the whole run: {short})")
    return status


def cmd_plot(args) -> int:
    from dualcrane.core.results import read_csv
    from dualcrane.cli.fault_plots import record_marks
    from dualcrane.cli.plots import plot_runs
    from dualcrane.experiments.record import Completion, ends_early
    runs, meta = {}, {}
    for p in args.csv:
        try:
            cols = read_csv(p)
        except (OSError, ValueError) as exc:
            raise SystemExit(f"dualcrane plot: {exc}")
        Lb1, Lb2, Lp, frame, rec = _rig_and_frame(args, p, "plot")
        label = Path(p).stem
        runs[label] = cols
        stopped = None
        if rec is not None and ends_early(rec, cols.get("time", [])):
            stopped = Completion.from_record(rec).describe() if not rec.get("completed", True) else \
                f"CSV ends at t = {float(cols['time'][-1]):.6g} s"
        # the drives' limit bands, faults and scheduled changes of the run (issue 15), from its record
        marks = record_marks(rec)
        if marks.note:
            print(f"dualcrane plot: {p}: {marks.note}", file=sys.stderr)
        meta[label] = {"rig": (Lb1, Lb2, Lp), "frame": frame, "stopped": stopped, "marks": marks}
    paths = plot_runs(runs, args.out, title=", ".join(runs), meta=meta)
    for p in paths:
        print(p)
    return 0


def cmd_sweep(args) -> int:
    from dualcrane.experiments.runner import shipped_scenarios
    from dualcrane.experiments.request import RunRequest
    from dualcrane.experiments.sweep import grid, run_sweep
    common = dict(engine=args.engine, stop_time=args.stop_time, step=args.step, algorithm=args.algorithm,
                  flavor=args.flavor, max_steps=None if args.force else MAX_STEPS)
    combos = grid(args.vary or [])
    cases = []
    if args.system:
        for combo in combos:
            label = ";".join(combo) or Path(args.system).stem
            cases.append(RunRequest(label, system=args.system, parameters=list(args.parameters or []),
                              overrides=list(args.set or []) + combo, **common))
    else:
        known = shipped_scenarios()
        spec = args.scenarios or "table2"
        if spec == "table2":
            names = [n for n in known if n.startswith("Table2_")]
        elif spec == "table4":
            from dualcrane.experiments.paper_data import TABLE4
            names = list(TABLE4)
        else:
            names = [n.strip() for n in spec.split(",") if n.strip()]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise UsageError(f"unknown scenarios {unknown}; `dualcrane scenarios` lists them")
        for n in names:
            for combo in combos:
                cases.append(RunRequest(n + ("" if not combo else "[" + ";".join(combo) + "]"), scenario=n,
                                  control=args.control, overrides=list(args.set or []) + combo, **common))
    from dualcrane.cosim import interrupt, tempfiles
    from dualcrane.cosim.output import check_output_folder, check_output_path
    check_output_path(args.output, "--output")
    if args.results:
        from dualcrane.experiments.sweep import case_file_name
        results = check_output_folder(Path(args.results), "--results folder")
        names = [case_file_name(c.label) for c in cases]
        if len(set(names)) < len(names):
            raise UsageError("--results: two cases would write the same file name; give distinct --vary values")
        for c, n in zip(cases, names):
            c.output = str(Path(results).resolve() / n)
    sched = _scheduler(args)
    before = tempfiles.registered()
    _prebuild(args.system, args.flavor)
    where = (f"{sched.workers} local worker processes" if sched.kind == "processes" else
             f"a Dask LocalCluster of {sched.workers} workers" if sched.kind == "local" else
             f"the Dask cluster at {sched}")
    print(f"sweep: {len(cases)} cases on {where}, {args.engine} engine"
          + (f", {args.flavor} FMUs" if args.engine != "reference" else ""))
    prog = Progress("sweep", enabled=not args.quiet)
    from dualcrane.experiments.scheduler import TasksInterrupted
    from dualcrane.experiments.sweep import interrupted_text
    try:
        # SIGINT/SIGTERM: the running cases stop at their next step, their rows join the
        # finished ones in the summary, the others are not started (experiments.scheduler)
        with interrupt.stop_on_signals():
            rows = run_sweep(cases, args.output, jobs=args.jobs, progress=prog, scheduler=sched)
    except TasksInterrupted as exc:
        prog.close()
        print(f"dualcrane sweep: {interrupted_text(exc, args.output)}", file=sys.stderr)
        return exc.exit_code
    finally:
        tempfiles.remove_since(before)
    prog.close()
    notes = list(dict.fromkeys(n for r in rows for n in r.get("notes_list") or ()))
    if notes:  # what the reader did to the parameters, e.g. Jp following a varied mp (column notes)
        print(f"dualcrane sweep: {len(notes)} distinct parameter note(s) (column notes of {args.output}):",
              file=sys.stderr)
        for n in notes[:10]:
            print(f"  {n}", file=sys.stderr)
        if len(notes) > 10:
            print(f"  ... and {len(notes) - 10} more", file=sys.stderr)
    failed = [r for r in rows if not r.get("completed")]
    for r in failed:
        print(f"  {r['label']}: {r.get('status')}: {r['error']}", file=sys.stderr)
    n_stopped = sum(1 for r in failed if str(r.get("status", "")).startswith("stopped"))
    print(f"wrote {args.output}: {len(rows) - len(failed)} cases completed, {n_stopped} stopped before their stop time "
          f"(metrics up to there; column status), {len(failed) - n_stopped} failed")
    return 1 if failed else 0


def cmd_accuracy(args) -> int:
    from dualcrane.experiments import accuracy
    runs = tuple(args.runs.split(",")) if args.runs else accuracy.RUNS
    steps = tuple(float(h) for h in args.steps.split(",")) if args.steps else accuracy.STEPS
    prog = Progress("accuracy", enabled=not args.quiet)
    report = accuracy.measure(runs, steps, jobs=args.jobs, algorithm=args.algorithm, progress=prog,
                              scheduler=_scheduler(args))
    prog.close()
    path = accuracy.write(report, args.out)
    print(path.read_text())
    return 0


def _prebuild(system_loc, flavor: str) -> None:
    """Before a sweep hands its cases to workers: dualcrane's FMUs of ``flavor`` built once
    here if the cases need one that is missing (the shipped scenarios, or a SYSTEM using
    ours), rather than by every worker at once.  The reference engine needs them too: the
    parameter reader takes the variable tables from their modelDescriptions."""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import OWN_FMUS, find_fmu
    from dualcrane.experiments.runner import ensure_fmus, fmu_dir, refresh_stale_fmus
    refresh_stale_fmus(flavor, log=print)  # the default build folder's, once, not by every worker
    if system_loc:
        try:
            system = ssp.load_system(system_loc)
        except ssp.SystemFileError:
            return  # every case reports what is wrong with it
        try:
            d = fmu_dir(flavor)
            if not any(Path(c.source or "").name in OWN_FMUS and find_fmu(c, [d]) is None
                       for c in system.components.values()):
                return
        finally:
            ssp.release(system)
    ensure_fmus(flavor, log=print)


def _ensure_fmus(system_loc, fmu_dir: Path, what: str, flavor: str = "native") -> None:
    """Find every FMU of a system as the master does (beside the system, then ``fmu_dir``:
    `cosim.master.find_fmu`), building dualcrane's own of ``flavor`` into ``fmu_dir`` when one
    of them is missing (as `dualcrane run` does); another missing FMU is an error naming it."""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import OWN_FMUS, find_fmu
    try:
        system = ssp.load_system(system_loc)
    except ssp.SystemFileError:
        return  # package_ssp names what is wrong with the folder
    try:
        missing = {n: c for n, c in system.components.items() if find_fmu(c, [fmu_dir]) is None}
    finally:
        ssp.release(system)
    if any(Path(c.source or "").name in OWN_FMUS for c in missing.values()):
        from dualcrane.experiments.runner import build_own_fmus
        print(f"building dualcrane's {flavor} FMUs into {fmu_dir}")
        build_own_fmus(fmu_dir, flavor)
    other = [f"{n} ({c.source})" for n, c in missing.items() if Path(c.source or "").name not in OWN_FMUS]
    if other:
        raise UsageError(f"{system_loc}: FMUs not found beside the system nor in {fmu_dir}: {', '.join(other)}")


def cmd_ssp(args) -> int:
    from dualcrane.cosim.ssp_package import package_ssp
    from dualcrane.experiments.runner import fmu_dir as flavor_dir
    from dualcrane.experiments.runner import refresh_stale_fmus
    if not args.fmus:
        refresh_stale_fmus(args.flavor, log=print)  # as `dualcrane run` does: never pack a stale build
    fmu_dir = Path(args.fmus) if args.fmus else flavor_dir(args.flavor)
    _ensure_fmus(args.system, fmu_dir, "ssp", args.flavor)
    sets = list(args.parameters or [])
    tag = "_" + Path(sets[-1]).name if sets else ""
    out = Path(args.out or f"build/{Path(args.system).resolve().name}{tag}.ssp")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        path = package_ssp(Path(args.system), fmu_dir, out, parameters=(sets[0] if len(sets) == 1 else sets) or None,
                           overrides=list(args.set or []))
    except (OSError, ValueError) as exc:
        raise SystemExit(f"dualcrane ssp: {exc}")
    print(path)
    return 0


def cmd_seaway(args) -> int:
    import numpy as np

    from dualcrane.core.motion import seaway
    from dualcrane.core.errors import DualCraneError
    try:
        if args.spectrum == "jonswap":
            spec = seaway.Jonswap(args.hs, args.tp, gamma=args.gamma)
        else:
            if args.gamma != 3.3:
                raise SystemExit("dualcrane seaway: --gamma applies to --spectrum jonswap only")
            spec = seaway.PiersonMoskowitz(args.hs, args.tp)
        rao = (seaway.RAO.from_csv(args.rao, heading=args.heading) if args.rao
               else seaway.RAO.from_csv(seaway.example_rao_path(), heading=args.heading))
        sea = seaway.Seaway(spec, rao, n_components=args.components, seed=args.seed, ramp_time=args.ramp_time)
    except (DualCraneError, OSError, ValueError) as exc:
        raise SystemExit(f"dualcrane seaway: {exc}")
    t = np.arange(0.0, args.duration + 0.5 * args.step, args.step)
    eta = sea.elevation(t)
    mot = sea.motion(t)
    keys = ("x", "x_dot", "x_ddot", "z", "z_dot", "z_ddot", "theta", "theta_dot", "theta_ddot")
    with open(args.output, "w", encoding="utf-8") as f:
        f.write("time,elevation," + ",".join(f"ship.{k}" for k in keys) + "\n")
        for i in range(t.size):
            f.write(",".join(repr(float(v)) for v in (t[i], eta[i], *(mot[k][i] for k in keys))) + "\n")
    hs = 4.0 * float(np.std(eta[t >= args.ramp_time])) if t[-1] > args.ramp_time else float("nan")
    print(f"wrote {args.output}: {t.size} rows; Hs of the record 4 std(eta) = {hs:.3f} m (target {args.hs:g} m), "
          f"RAO {'from ' + args.rao if args.rao else 'box-barge example'}")
    return 0


def cmd_build_fmus(args) -> int:
    import tempfile

    from dualcrane.fmu import build as fmubuild
    from dualcrane.fmu import native
    out = Path(args.out)
    native_out = Path(args.native_out) if args.native_out else out.with_name(out.name + "-native")
    kw = {"fmus_dir": Path(args.fmus_dir)} if args.fmus_dir else {}

    from dualcrane.cli import controllers

    def python_fmus(where):
        if args.adapters:  # a user's variants: their helpers packed, the source folders said (#17)
            return controllers.build_user_fmus(args.adapters, where, version=args.version, wrapper=args.wrapper)
        controllers.announce_shipped(kw.get("fmus_dir"))
        return fmubuild.build_all(where, version=args.version, wrapper=args.wrapper, **kw)

    paths = []
    with tempfile.TemporaryDirectory(prefix="dualcrane-pyfmus-") as tmp:
        pydir = out if args.flavor in ("python", "both") else Path(tmp)
        py = python_fmus(pydir)
        if args.flavor in ("python", "both"):
            paths += py
        if args.flavor in ("native", "both"):
            targets = tuple(t for t in args.targets.split(",") if t)
            try:
                built, skipped = native.build_all(pydir, native_out, kw.get("fmus_dir"), targets=targets,
                                                  only=[Path(p).stem for p in py])
            except native.NativeBuildError as exc:
                raise SystemExit(f"dualcrane build-fmus: {exc}")
            paths += built
            for mid, why in skipped.items():
                print(f"not built natively: {mid}: {why}", file=sys.stderr)
    for p in paths:
        print(p)
    return 0


def cmd_osp(args) -> int:
    from dualcrane.cosim.osp import write_osp_folder
    print(write_osp_folder(args.system, args.fmu_dir, args.out_dir))
    return 0


def cmd_scenarios(args) -> int:
    from dualcrane.experiments.runner import shipped_scenarios
    for name, (system, params) in shipped_scenarios().items():
        desc = ""
        files = sorted(params.glob("*.ssv"))
        if files:
            from lxml import etree
            desc = etree.parse(str(files[0])).getroot().get("description", "")
            desc = desc.split(" of ", 1)[-1] if " of " in desc else desc
        print(f"{name:24s} {system.name:16s} {desc}")
    return 0


def _algorithm_option(p) -> None:
    p.add_argument("--algorithm", default="ordered", choices=("ordered", "jacobi", "gauss-seidel"),
                   help="co-simulation algorithm of the fmpy engine: ordered (default: inputs set at t_k in the order "
                        "of the FMUs' declared dependencies, so feedthrough outputs are current; refuses algebraic "
                        "loops), jacobi (what libcosim and Ecos do: every input from the outputs after the previous "
                        "step; runs any loop); gauss-seidel is the old name of ordered")


def flavor_option(p, note: str = "") -> None:
    """--flavor of the commands that run or pack dualcrane's FMUs (run, sweep, compare,
    operability, lab, ssp); ``note`` is appended to the help."""
    p.add_argument("--flavor", choices=("native", "python"), default="native",
                   help="which build of dualcrane's FMUs runs: native (default: C binaries, no Python at run time; "
                        "built for this machine into build/fmus-native if missing) or python (the pythonfmu adapters "
                        "over the Python core, build/fmus); $DUALCRANE_NATIVE_FMU_DIR and $DUALCRANE_FMU_DIR move "
                        "them; FMUs beside a system are used whatever the flavour" + note)


def _jobs_option(p, what: str = "") -> None:
    p.add_argument("--jobs", type=int, default=2, help=f"worker processes{what} (default 2: the machine's cores)")


def _scheduler_option(p) -> None:
    _jobs_option(p, " of the processes scheduler")
    p.add_argument("--scheduler", default="processes",
                   help="where the runs execute: processes (default, --jobs local workers), processes:N, "
                        "local:N (a Dask LocalCluster of N workers) or tcp://host:port (an existing Dask cluster)")


def _scheduler(args):
    """The --scheduler of a many-run command, checked (a bad one is a usage error)."""
    from dualcrane.experiments.scheduler import SchedulerError, parse_scheduler
    try:
        return parse_scheduler(args.scheduler, args.jobs)
    except SchedulerError as exc:
        raise SystemExit(f"dualcrane {args.command}: {exc}")


def _rig_options(p) -> None:
    """--Lb1 ... --frame of the commands that read a result CSV: the run record's values
    (<name>.run.json beside the CSV) unless given; without a record the dissertation's rig."""
    for name, default in (("Lb1", 24 * math.sqrt(2)), ("Lb2", 24 * math.sqrt(2)), ("dp1", 12.0), ("dp2", 12.0)):
        p.add_argument(f"--{name}", type=float, default=None,
                       help=f"{name} in m for J_rate / J_theta (default: the run record's, else {default:.4f})")
    p.add_argument("--frame", choices=("inertial", "ship"), default=None,
                   help="ship_translation_frame of the payload displacements (default: the run record's, else "
                        "inertial)")


def _quiet_option(p) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dualcrane", description=(
        "Coordinated control of two ship-mounted luffing-jib cranes lifting one payload "
        "(Leban 2008): simulations, the dissertation's tables, metrics and plots. SI units throughout "
        "(z axis down, angles in rad) unless a table's own units are stated."))
    from dualcrane import __version__
    p.add_argument("--version", action="version", version=f"dualcrane {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a system or a shipped scenario (default: Default, control on and off)",
                       description="Run a system (an SSP folder or .ssp) or a shipped scenario through the FMUs, or on "
                                   "the monolithic core, write the results as CSV and plots and print the metrics. With "
                                   "no arguments: the default scenario (Default: Run37's rig, pose and motion -- combined surge, heave "
                                   "and pitch, rho = 0, payload 5 m above the hinges -- with the derived IK row 3 and the "
                                   "inertial frame; Run37 itself is the dissertation's protocol) with the IK control on "
                                   "and off, and the motion reduction.")
    r.add_argument("system", nargs="?", help="system folder (with SystemStructure.ssd), .ssd file, .ssp archive, "
                                            "OspSystemStructure.xml, or a single .fmu (its variables set with --set "
                                            "VAR=VALUE)")
    r.add_argument("--ssd", metavar="NAME", help="the .ssd inside an .ssp archive that holds several (default "
                                                 "SystemStructure.ssd)")
    r.add_argument("--scenario", help="a shipped run by name: Run03 ... Run38 (Table 4), Table2_T8.05_rho10 ...; "
                                      "`dualcrane scenarios` lists them")
    r.add_argument("--parameters", nargs="+", metavar="SSV",
                   help="parameter sets: .ssv files with component.variable names, or folders with one "
                        "<component>.ssv per component (replacing the system's bindings)")
    r.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE", help="override one value (repeatable)")
    r.add_argument("--pose", metavar="height=M,theta_p=DEG,rho_I1=DEG[,rho_I2=DEG]",
                   help="the payload's initial pose: height of its centre above the jib hinges (m), its angle theta_p "
                        "and crane 1's fall angle rho_I1 (deg); rho_I2 by default from static equilibrium (Eq. IV.1). "
                        "The actuators' initial positions follow (Eq. III.2-III.5; `dualcrane configure` shows "
                        "them); the same as --set pose.NAME=SI value")
    from dualcrane.cli import schedule as cli_schedule
    cli_schedule.add_arguments(r)
    r.add_argument("--control", choices=("on", "off", "both"),
                   help="for a shipped closed-loop run: IK control on, off (cranes held) or both "
                        "(default: both for the default scenario, else on)")
    r.add_argument("--stop-time", type=_seconds, help="simulated time, s, a multiple of the step (default: a "
                                                      "shipped run's own, else the system's DefaultExperiment)")
    r.add_argument("--force", action="store_true", help=f"run more than {MAX_STEPS:.0e} steps")
    r.add_argument("--step", type=_seconds, help="communication / output step, s (default: a shipped run's own, "
                                              "0.01 s at full scale, 0.01/sqrt(32) s for the lab model; else the "
                                              "system's osp:FixedStepAlgorithm baseStepSize; else 0.01)")
    r.add_argument("--output", help="CSV file for a single run (default: OUT/<run>.csv)")
    r.add_argument("--record", nargs="+", action="extend", metavar="INSTANCE.VAR",
                   help="record only these outputs (default: every output of every FMU; repeatable, the lists "
                        "add up); the metrics need the plant's and actuators' outputs")
    r.add_argument("--out", default="results/default", help="output folder (default results/default)")
    r.add_argument("--plots", help="folder for PNG plots (default OUT/plots; 'none' to skip)")
    r.add_argument("--engine", default="fmpy", choices=("fmpy", "reference", "libcosim", "ecos"),
                   help="fmpy: the FMU co-simulation in our master (default); reference: the same scenario on the "
                        "monolithic core; libcosim, ecos: the FMUs in that C++ host (Jacobi), from a flattened .ssp "
                        "of the same parameters and --set values, the same CSV (t = 0 row included)")
    _algorithm_option(r)
    flavor_option(r)
    _quiet_option(r)
    r.set_defaults(func=cmd_run)

    pp = sub.add_parser("paper", help="reproduce Tables 2, 4 and 5 and write the validation report",
                        description="Run all of Table 2 (1000 s each) and every run of Table 4 (100 s each) on the "
                                    "reference model in worker processes and write report.md and report.json (with --engine "
                                    "fmpy: through the FMUs, report_fmu.md and report_fmu.json; ~90 s on 2 cores with "
                                    "the native FMUs).")
    pp.add_argument("--out", default="validation", help="output folder (default validation/)")
    _scheduler_option(pp)
    pp.add_argument("--runs", help="comma-separated subset of Table 4 runs (default all)")
    pp.add_argument("--table2", choices=("all", "none"), default="all", help="run Table 2 (default all)")
    pp.add_argument("--engine", default="reference", choices=("reference", "fmpy"),
                    help="reference: the monolithic core (default); fmpy: the same runs through the FMUs")
    _quiet_option(pp)
    pp.set_defaults(func=cmd_paper)

    lb = sub.add_parser("lab", help="Table 6: the 1/32 scale model of Chapter VII (ten runs) and its hexapod",
                        description="Run the five Chapter VII scenarios at 1/32 scale, uncontrolled and with the IK "
                                    "control (systems/lab_model; the assumed model dimensions are in "
                                    "dualcrane.experiments.labmodel), compare J_L+theta with Table 6 and report what each case "
                                    "asks of the hexapod motion base; writes report_lab.md/.json (reference engine) "
                                    "or report_lab_fmu.md/.json (FMUs).")
    lb.add_argument("--engine", default="reference", choices=("reference", "fmpy"),
                    help="reference: the monolithic core (default, ~1 min on 2 cores); fmpy: the FMUs (~6 min)")
    _scheduler_option(lb)
    lb.add_argument("--results", help="folder for each run's CSV (payload motion with the hexapod leg strokes; "
                                      "fmpy engine)")
    flavor_option(lb, " (with --engine fmpy)")
    lb.add_argument("--out", default="validation", help="report folder (default validation/)")
    _quiet_option(lb)
    lb.set_defaults(func=cmd_lab)

    m = sub.add_parser("metrics", help="metrics of a result CSV (J_l, J_theta, J_l+theta, J_rate, J_power, maxima)")
    m.add_argument("csv")
    m.add_argument("--json", action="store_true", help="one JSON object in SI units")
    _rig_options(m)
    m.add_argument("--strict", action="store_true",
                   help="exit 1 when the CSV does not hold the whole run (its run record says it stopped, or the CSV "
                        "ends before the stop time)")
    m.set_defaults(func=cmd_metrics)

    pl = sub.add_parser("plot", help="draw the dissertation's figure set for result CSVs as PNG files",
                        description="Draw the dissertation's figure set for result CSVs (several are overlaid) as PNG "
                                    "files. With a run record beside a CSV (<name>.run.json) the figures also mark the "
                                    "drives' fault instants and scheduled changes (the W change) and draw the drives' "
                                    "rate and position limit bands; drives.png shows them with each drive's position "
                                    "and rate, the cables' slack intervals and the peak snap tension.")
    pl.add_argument("csv", nargs="+")
    pl.add_argument("--out", default="plots", help="output folder (default plots/)")
    _rig_options(pl)
    pl.set_defaults(func=cmd_plot)

    sw = sub.add_parser("sweep", help="run many cases in parallel and write one summary CSV",
                        description="Run many independent cases (shipped scenarios, or one system over a grid of "
                                    "--vary values) in worker processes; a failing case is reported in its row and the "
                                    "others finish. Example: dualcrane sweep --scenarios table2 --engine reference")
    sw.add_argument("system", nargs="?", help="a system folder / .ssp to sweep (else shipped scenarios)")
    sw.add_argument("--scenarios", help="'table2' (default), 'table4' or a comma-separated list of shipped runs")
    sw.add_argument("--parameters", nargs="+", metavar="SSV", help="parameter sets for SYSTEM")
    sw.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE", help="override for every case")
    sw.add_argument("--vary", action="append", metavar="INSTANCE.VAR=V1,V2,...",
                    help="a sweep axis (repeat for a grid), e.g. --vary ik.W_11=1,1e3,1e6")
    sw.add_argument("--control", choices=("on", "off"), default="on",
                    help="for shipped closed-loop runs: IK control on (default) or off (cranes held)")
    sw.add_argument("--engine", default="fmpy", choices=("fmpy", "reference", "libcosim", "ecos"),
                    help="fmpy: the FMU co-simulation (default); reference: the monolithic core")
    _algorithm_option(sw)
    flavor_option(sw)
    sw.add_argument("--stop-time", type=_seconds, help="simulated time, s (default: each run's own)")
    sw.add_argument("--step", type=_seconds, help="communication / output step, s (default: each run's own, else 0.01)")
    sw.add_argument("--force", action="store_true", help=f"run cases of more than {MAX_STEPS:.0e} steps")
    _scheduler_option(sw)
    sw.add_argument("--output", default="sweep.csv", help="summary CSV (default sweep.csv)")
    sw.add_argument("--results", metavar="DIR",
                    help="also write each case's CSV with its run record (<case>.run.json) into DIR (column csv of "
                         "the summary)")
    _quiet_option(sw)
    sw.set_defaults(func=cmd_sweep)

    ac = sub.add_parser("accuracy", help="co-simulation error against the monolithic reference versus the step h",
                        description="Run the shipped closed-loop runs through the FMUs at several steps and compare "
                                    "J_L+theta, J_rate and J_power with the monolithic reference; writes "
                                    "cosim_accuracy.md/.json.")
    ac.add_argument("--runs", help="comma-separated runs (default Run07,Run21J,Run24J)")
    ac.add_argument("--steps", help="comma-separated steps in s (default 0.02,0.01,0.005,0.001)")
    _algorithm_option(ac)
    _scheduler_option(ac)
    ac.add_argument("--out", default="validation", help="output folder (default validation/)")
    _quiet_option(ac)
    ac.set_defaults(func=cmd_accuracy)

    sp = sub.add_parser("ssp", help="package a system as a self-contained .ssp archive (FMUs inside), flattened",
                        description="Write an SSP 1.0 archive with SystemStructure.ssd at its root and the FMUs under "
                                    "resources/: the flattened form for other hosts (libcosim, Ecos): one binding per "
                                    "component holding every resolved value (the system's bindings, the parameter "
                                    "sets, --set values, the pose's initial positions). FMUs are found as `dualcrane "
                                    "run` finds them: beside the system, then --fmus.")
    sp.add_argument("system", help="system folder, e.g. systems/ik_compensation")
    sp.add_argument("--parameters", action="append", metavar="SET",
                    help="a parameter set: a set name of the system (e.g. Run24J) or a folder; repeat to apply several "
                         "in order (default: the system's default run)")
    sp.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE",
                    help="override one value (repeatable; rig.NAME and pose.NAME too)")
    sp.add_argument("--fmus", help="folder with the built FMUs (default: the --flavor's build folder, build/fmus-native "
                                   "or build/fmus; dualcrane's own built if missing)")
    flavor_option(sp, "; the archive holds that flavour's FMUs (native: this machine's platform when built here, "
                      "`dualcrane build-fmus --flavor native` for all three)")
    sp.add_argument("--out", help="archive path (default build/<system>[_<set>].ssp)")
    sp.set_defaults(func=cmd_ssp)

    se = sub.add_parser("seaway", help="write a sea state's wave elevation and the ship motions it causes",
                        description="A seeded, reproducible irregular sea (sum of components of a Pierson-Moskowitz or "
                                    "JONSWAP spectrum) through response amplitude operators: columns time, elevation "
                                    "(m, positive up) and ship.x ... ship.theta_ddot (SI, z down), for inspection before "
                                    "a scenario runs on it.")
    se.add_argument("--spectrum", choices=("jonswap", "pierson-moskowitz"), default="jonswap")
    se.add_argument("--hs", type=float, required=True, help="significant wave height, m")
    se.add_argument("--tp", type=float, required=True, help="peak period, s")
    se.add_argument("--gamma", type=float, default=3.3, help="JONSWAP peak enhancement (default 3.3)")
    se.add_argument("--rao", help="RAO table CSV (default: the shipped box-barge example, src/dualcrane/data/)")
    se.add_argument("--heading", type=float, default=None,
                    help="wave heading, deg (180 = head seas), of an RAO table with several (a heading_deg column)")
    se.add_argument("--duration", type=float, required=True, help="record length, s")
    se.add_argument("--step", type=float, default=0.1, help="sample interval, s (default 0.1)")
    se.add_argument("--seed", type=int, required=True, help="random seed (same seed, same sea)")
    se.add_argument("--components", type=int, default=200, help="number of wave components (default 200)")
    se.add_argument("--ramp-time", type=float, default=0.0, help="ramp-in, s (default 0)")
    se.add_argument("--output", required=True, help="CSV file")
    se.set_defaults(func=cmd_seaway)

    b = sub.add_parser("build-fmus", help="build the six FMUs (core and FMU runtime vendored, version stamped)")
    b.add_argument("--out", default="build/fmus", help="output folder (default build/fmus)")
    b.add_argument("adapters", nargs="*", type=Path, metavar="PATH",
                   help="adapter files or folders to build (default: the shipped fmus/ of this dualcrane)")
    b.add_argument("--fmus-dir", default=None, help="folder of FMU adapter folders (default: the checkout's fmus/)")
    b.add_argument("--version", default=None, help="override the version stamp")
    b.add_argument("--flavor", choices=("python", "native", "both"), default="python",
                   help="python: pythonfmu adapters over the Python core (needs Python at run time); native: C "
                        "binaries for linux64, win64 and darwin64, no Python at run time; both. Default python, "
                        "although run/sweep/ssp default to native: build-fmus PATH builds a user's Python "
                        "controller variants, which have no C sources to build natively, and the rebuild hints "
                        "of the Python FMUs' stale stamps say plain `dualcrane build-fmus`; run builds the native "
                        "FMUs it needs by itself")
    b.add_argument("--native-out", default=None, help="folder of the native FMUs (default: OUT-native)")
    b.add_argument("--targets", default="linux64,win64,darwin64",
                   help="native platforms, comma separated (default linux64,win64,darwin64)")
    b.add_argument("--wrapper", choices=("own", "pythonfmu"), default=None,
                   help="FMU binary: our pyfmi2 wrapper or pythonfmu's (default: own if it can be compiled)")
    b.set_defaults(func=cmd_build_fmus)
    o = sub.add_parser("osp", help="write OSP model descriptions and an OspSystemStructure.xml for a system (libcosim)")
    o.add_argument("system", help="system folder with SystemStructure.ssd")
    o.add_argument("fmu_dir", help="folder with the built FMUs")
    o.add_argument("out_dir", help="output folder")
    o.set_defaults(func=cmd_osp)

    s = sub.add_parser("scenarios", help="list the shipped scenarios")
    s.set_defaults(func=cmd_scenarios)
    from dualcrane.cli import operability
    operability.add_parser(sub, _scheduler_option)
    from dualcrane.cli import configure
    configure.add_parser(sub)
    from dualcrane.cli import compare
    compare.add_parser(sub)
    from dualcrane.cli import controllers
    controllers.add_parser(sub)
    return p


def main(argv=None) -> int:
    """Exit codes: 0 done; 1 a simulation stopped early (the rows computed are kept); 2 bad
    input (a file, option or parameter refused before anything ran); 130/143 interrupted by
    SIGINT/SIGTERM (the rows computed are kept)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args) or 0
    except BrokenPipeError:  # e.g. `dualcrane scenarios | head`
        return 0
    except DualCraneErrorBase as exc:  # a user's mistake: one message, no traceback
        print(f"dualcrane {args.command}: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)
    except KeyboardInterrupt:
        print(f"dualcrane {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
