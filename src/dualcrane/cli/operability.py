"""`dualcrane operability`: a study over a wave scatter diagram (see
`dualcrane.experiments.operability`), its progress line, its report and heat maps."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

DEFAULT_SCENARIO = "Sea_JONSWAP_Hs2_Tp10"

def _epilog() -> str:
    from dualcrane.experiments.operability import CRITERIA
    return """\
examples:
  dualcrane operability --hs 1,2,3 --tp 8,10,12 --seeds 3 --duration 600 \\
      --criterion excursion_max<=0.05 --criterion tension_min>=1e4 --out study
  dualcrane operability --scatter site.csv --statistic quantile:0.9 --scheduler local:2 --out study
  dualcrane operability ... --out study --resume          # go on where a study stopped

criteria (SI units; a maximum is met when <= the limit, a minimum when >=):
""" + "\n".join(f"  {name:14s} {c.unit:4s} {c.sense}: {c.description}" for name, c in CRITERIA.items()) + """

A run that stops early (a slack cable, a motion-base limit, an FMU error) makes its cell not
workable and is listed; the study goes on and exits 0.  Exit 2: bad input (nothing ran);
130/143: interrupted (the running cases are kept as interrupted; --resume runs them again)."""


def add_parser(sub, common_scheduler) -> None:
    import argparse
    p = sub.add_parser(
        "operability", help="operability over a grid of sea states (Hs x Tp), per controller, with seeds",
        description="Run seeded irregular seas over a grid of sea states for each controller, judge each cell "
                    "against the limiting criteria and write a summary table, heat maps and (with a scatter "
                    "diagram) the workable probability.",
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"the base case: a shipped sea-state scenario (default {DEFAULT_SCENARIO}: the Run37 rig, "
                        "JONSWAP through the box-barge RAOs)")
    p.add_argument("--controllers", default="on,off",
                   help="comma list: 'on' (the scenario's controller), 'off' (cranes held still), or system folders "
                        "(a controller variant, e.g. from `dualcrane swap-controller`: its own parameters/<scenario> "
                        "if it has one, else the scenario's set); default on,off")
    p.add_argument("--hs", help="significant wave heights, m: 'a,b,c' or 'start:stop:step' (default: the scatter's)")
    p.add_argument("--tp", help="peak periods, s: 'a,b,c' or 'start:stop:step' (default: the scatter's)")
    p.add_argument("--spectrum", choices=("jonswap", "pierson-moskowitz"), default="jonswap",
                   help="wave spectrum of every sea state (default jonswap)")
    p.add_argument("--gamma", type=float, default=3.3, help="JONSWAP peak enhancement (default 3.3)")
    p.add_argument("--heading", type=float, default=None,
                   help="wave heading, deg (180 = head seas), for an RAO table with several (a heading_deg "
                        "column); a heading the table lacks is refused. The shipped box barge has head seas only")
    p.add_argument("--rao", default=None, metavar="CSV",
                   help="RAO table of every run (default: the base case's ship.rao_file, else the shipped box barge); "
                        "it travels with the runs")
    p.add_argument("--set", action="append", default=[], metavar="INST.VAR=VALUE", dest="overrides",
                   help="a parameter of every run (repeatable), e.g. ship.hexapod=true or rig.mp=2000; not the ones "
                        "the study sets (ship.Hs, Tp, seed, spectrum, gamma, rao_file)")
    p.add_argument("--seeds", type=int, default=3, help="seeds per cell: 1..N (default 3)")
    p.add_argument("--duration", type=float, default=600.0, help="length of each run, s (default 600)")
    p.add_argument("--criterion", action="append", default=[], metavar="NAME<=LIMIT",
                   help="a limiting criterion (repeatable; see the list below); default excursion_max<=0.1")
    p.add_argument("--statistic", default="mean", help="per cell over the seeds: 'mean' (default) or 'quantile:Q'")
    p.add_argument("--scatter", help="scatter diagram CSV: Hs, Tp, probability (or occurrence)")
    p.add_argument("--engine", choices=("fmpy", "reference"), default="fmpy",
                   help="fmpy: the FMUs on our master (default); reference: the monolithic core")
    from dualcrane.cli.main import flavor_option
    flavor_option(p)
    p.add_argument("--step", type=float, default=None, help="communication step, s (default: the scenario's)")
    p.add_argument("--force", action="store_true", help="run cases of more than 1e+07 steps (each is refused "
                                                        "before it steps otherwise, as dualcrane run does)")
    p.add_argument("--out", default="results/operability", help="output folder (default results/operability)")
    p.add_argument("--no-case-csv", action="store_true", help="do not write each case's time series")
    p.add_argument("--resume", action="store_true", help="skip the cases already in OUT/cases.csv")
    common_scheduler(p)
    p.set_defaults(func=cmd_operability)


def _values(text: str, what: str) -> list[float]:
    text = text.strip()
    try:
        if ":" in text:
            a, b, s = (float(v) for v in text.split(":"))
            if s <= 0 or b < a:
                raise ValueError
            n = int(math.floor((b - a) / s + 1e-9)) + 1
            vals = [round(a + k * s, 12) for k in range(n)]
        else:
            vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        _usage(f"{what} {text!r}: expected 'a,b,c' or 'start:stop:step' (numbers, stop >= start, step > 0)")
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        _usage(f"{what} {text!r}: every value must be finite and > 0")
    return vals


def _usage(msg):
    """Refuse the command line: one message, exit code 2 (bad input, nothing simulated)."""
    from dualcrane.cli.main import UsageError
    raise UsageError(str(msg))


class StudyProgress:
    """cases done / running / failed of the total and an ETA, on one stderr line."""

    def __init__(self, total_label: str):
        self.label = total_label
        self.t0 = time.perf_counter()
        self.failed = 0
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def case(self, row):
        if not row["completed"]:
            self.failed += 1
            sys.stderr.write(f"\n  {row['label']}: {row['error']}\n" if self.tty else f"  {row['label']}: {row['error']}\n")

    def __call__(self, done, running, total):
        now = time.perf_counter()
        if done < total and now - self.last < (0.5 if self.tty else 30.0):
            return
        self.last = now
        el = now - self.t0
        eta = f"{el * (total - done) / done:.0f} s" if done else "?"
        line = (f"{self.label}: {done}/{total} done, {running} running, {self.failed} failed, "
                f"{el:.0f} s elapsed, eta {eta}")
        sys.stderr.write(("\r" + line) if self.tty else line + "\n")
        sys.stderr.flush()

    def close(self):
        if self.tty and self.last >= 0:
            sys.stderr.write("\n")
        self.last = -1.0  # once


def cmd_operability(args) -> int:
    from dualcrane.experiments import operability as op
    from dualcrane.experiments.runner import RunError, ensure_fmus, resolve
    from dualcrane.experiments.scheduler import SchedulerError, parse_scheduler

    fail = _usage

    if args.heading is not None and not math.isfinite(args.heading):
        fail(f"--heading {args.heading}: must be a finite angle in deg")
    if args.seeds < 1:
        fail(f"--seeds {args.seeds}: at least 1")
    if not (math.isfinite(args.duration) and args.duration > 0):
        fail(f"--duration {args.duration}: must be finite and > 0 s")
    if args.step is not None and not (math.isfinite(args.step) and args.step > 0):
        fail(f"--step {args.step}: must be finite and > 0 s")
    try:
        criteria = [op.parse_criterion(c) for c in (args.criterion or ["excursion_max<=0.1"])]
        statistic = op.parse_statistic(args.statistic)
        scheduler = parse_scheduler(args.scheduler, args.jobs)
        scatter = op.read_scatter(args.scatter) if args.scatter else None
    except (ValueError, SchedulerError, OSError) as exc:
        fail(exc)
    if scatter is None and (args.hs is None or args.tp is None):
        fail("give --hs and --tp, or a --scatter diagram whose cells make the grid")
    hs = _values(args.hs, "--hs") if args.hs else sorted({k[0] for k, v in scatter.items() if v > 0})
    tp = _values(args.tp, "--tp") if args.tp else sorted({k[1] for k, v in scatter.items() if v > 0})
    if scatter is not None:
        outside = [k for k, v in scatter.items() if v > 0 and (k[0] not in hs or k[1] not in tp)]
        if outside:
            fail(f"{args.scatter}: {len(outside)} cells with a probability are outside the grid, e.g. "
                 f"Hs {outside[0][0]:g} m, Tp {outside[0][1]:g} s (widen --hs/--tp or leave them out)")
    controllers = {}
    try:
        for c in [c.strip() for c in args.controllers.split(",") if c.strip()]:
            if c in ("on", "off"):
                system, params = resolve(args.scenario, c)
                controllers[c] = (system, params)
            else:
                path = Path(c).resolve()
                if not (path / "SystemStructure.ssd").is_file():
                    fail(f"--controllers {c!r}: not 'on', 'off' or a system folder with SystemStructure.ssd")
                _, params = resolve(args.scenario, "on")
                own = path / "parameters" / Path(params).name  # a copy's own set (swap-controller adapts its ik.ssv)
                controllers[path.name] = (path, own if own.is_dir() else params)
    except RunError as exc:
        fail(exc)
    study = op.Study(hs=hs, tp=tp, seeds=list(range(1, args.seeds + 1)), duration=args.duration,
                     controllers=controllers, criteria=criteria, statistic=statistic, spectrum=args.spectrum,
                     gamma=args.gamma, engine=args.engine, step=args.step, scatter=scatter, heading=args.heading,
                     rao_file=str(Path(args.rao).resolve()) if args.rao else None, overrides=list(args.overrides),
                     max_steps=None if args.force else 10**7)
    if args.step is not None and study.max_steps is not None and args.duration / args.step > study.max_steps:
        fail(f"--duration {args.duration:g} s at --step {args.step:g} s is {args.duration / args.step:.3g} steps per "
             f"case, more than {study.max_steps:.0e}: give --force to run them")
    try:
        raos = op.check_study(study)  # e.g. a heading the table lacks: refused before anything runs
    except (ValueError, OSError) as exc:
        fail(exc)
    out = Path(args.out)
    done = 0
    if args.resume and (out / "cases.csv").is_file():
        try:
            before = json.loads((out / "study.json").read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            fail(f"--resume: cannot read {out / 'study.json'} ({exc}); without it the cases in {out / 'cases.csv'} "
                 "cannot be told to belong to this study")
        conflicts = op.resume_conflicts(before, study)
        if before.get("flavor", args.flavor) != args.flavor:  # the flavours agree to ~1e-12, not bit for bit
            conflicts.append(f"flavor: {before['flavor']!r} before, {args.flavor!r} now")
        if conflicts:
            fail(f"--resume: the cases in {out / 'cases.csv'} were run with other settings ({'; '.join(conflicts)}); "
                 "give the same ones, or another --out")
        labels = {c["label"] for c in study.cases()}
        done = sum(1 for k, r in op.read_cases(out / "cases.csv").items() if k in labels and not op.is_interrupted(r))
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "study.json").write_text(json.dumps({**op.study_parameters(study), "flavor": args.flavor}, indent=1,
                                                   default=str) + "\n")
    except OSError as exc:
        fail(f"cannot write to {out}: {exc}")
    # the FMUs of the flavour travel with each task, in its controller's .ssp archive
    fmu_dir = ensure_fmus(args.flavor, log=print)
    n = len(study.cases())
    print(f"operability: {len(hs)} Hs x {len(tp)} Tp x {args.seeds} seeds x {len(controllers)} controllers = {n} runs "
          f"of {args.duration:g} s on {scheduler} ({args.engine} engine, {args.flavor} FMUs) -> {out}"
          + (f" ({done} already done: --resume)" if done else ""))
    for path, heading in sorted({(p, r.heading) for p, r in raos.values()}):
        print(f"  waves: {args.spectrum}{f' gamma {args.gamma:g}' if args.spectrum == 'jonswap' else ''}, "
              f"heading {heading:g} deg of the RAO table {path}")
    prog = StudyProgress("operability")
    from dualcrane.cosim import interrupt
    from dualcrane.experiments.scheduler import TasksInterrupted
    try:
        # SIGINT/SIGTERM: the running cases stop at their next step and are written (not done:
        # --resume runs them again), the others are not started (experiments.scheduler)
        with interrupt.stop_on_signals():
            summary = op.run_study(study, out, scheduler=scheduler, fmu_dir=fmu_dir, resume=args.resume,
                                   write_case_csv=not args.no_case_csv, on_progress=prog, on_case=prog.case)
    except TasksInterrupted as exc:
        prog.close()
        from dualcrane.experiments.sweep import interrupted_text
        print(f"dualcrane operability: {interrupted_text(exc, out / 'cases.csv')}; go on with --resume",
              file=sys.stderr)
        return exc.exit_code
    finally:
        prog.close()
    pngs = plot_heatmaps(summary, out)
    _report(summary)
    print(f"wrote {out / 'summary.csv'}, {out / 'summary.json'}, {out / 'cases.csv'} and {len(pngs)} heat maps")
    return 0


def _report(summary: dict) -> None:
    for name, est in summary["estimators"].items():
        print(f"  {name}: {est}")
    ctrls = list(summary["controllers"])
    for ctrl in ctrls:
        cells = [c for c in summary["cells"] if c["controller"] == ctrl]
        ok = sum(1 for c in cells if c["workable"])
        line = f"  {ctrl}: {ok} of {len(cells)} cells workable"
        if "operability" in summary:
            line += f", operability {100 * summary['operability'][ctrl]:.1f} % of the scatter diagram"
            if ctrl in summary.get("operability_gain", {}):
                line += f" ({100 * summary['operability_gain'][ctrl]:+.1f} points over off)"
        print(line)
    if summary["failed_cases"]:
        n = len(summary["failed_cases"])
        print(f"  {n} run{'s' if n != 1 else ''} stopped early (their cells are not workable):")
        from dualcrane.experiments.operability import stopped_text
        for f in summary["failed_cases"][:20]:
            print(f"    {stopped_text(f)}: {f['error']}")
        if n > 20:
            print(f"    ... and {n - 20} more (all in summary.json, failed_cases, and cases.csv)")


def plot_heatmaps(summary: dict, out_dir) -> list[Path]:
    """One PNG per controller and criterion: the statistic over Tp (x) and Hs (y) on one
    colour scale for all controllers, the limit contour, and each cell's value with 'ok' or
    'no' for that criterion (a run that stopped early makes its cell 'no')."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from dualcrane.experiments.operability import CRITERIA, parse_criterion

    hs, tp = summary["grid"]["Hs_m"], summary["grid"]["Tp_s"]
    paths = []
    for text in summary["criteria"]:
        name, limit = text.split()[0], float(text.split()[2])
        crit = parse_criterion(f"{name}{'<=' if CRITERIA[name].sense == 'max' else '>='}{limit!r}")
        values = [[c[name] for c in summary["cells"] if c["controller"] == ctrl] for ctrl in summary["controllers"]]
        finite = [v for vs in values for v in vs if math.isfinite(v)]
        vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
        for ctrl, vals in zip(summary["controllers"], values):
            cells = [c for c in summary["cells"] if c["controller"] == ctrl]
            Z = np.full((len(hs), len(tp)), np.nan)
            bad = np.zeros_like(Z, dtype=bool)
            for c in cells:
                i, j = hs.index(c["Hs"]), tp.index(c["Tp"])
                Z[i, j] = c[name]
                bad[i, j] = not c[f"{name}_ok"]
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            im = ax.pcolormesh(_edges(tp), _edges(hs), Z, cmap="viridis", vmin=vmin, vmax=vmax, shading="flat")
            fig.colorbar(im, ax=ax, label=f"{name} ({CRITERIA[name].unit})")
            if len(hs) > 1 and len(tp) > 1 and np.isfinite(Z).any() and np.nanmin(Z) < limit < np.nanmax(Z):
                cs = ax.contour(tp, hs, Z, levels=[limit], colors="white", linewidths=2)
                ax.clabel(cs, fmt=f"limit {limit:g}")
            for i in range(len(hs)):
                for j in range(len(tp)):
                    ax.text(tp[j], hs[i], f"{Z[i, j]:.3g}\n{'no' if bad[i, j] else 'ok'}", ha="center", va="center",
                            color="red" if bad[i, j] else "white", fontsize=9, fontweight="bold")
            ax.set_xlabel("Tp (s)")
            ax.set_ylabel("Hs (m)")
            ax.set_title(f"{ctrl}: {summary['estimators'][name]}\n{crit}", fontsize=9)
            path = Path(out_dir) / f"heatmap_{ctrl}_{name}.png"
            fig.tight_layout()
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
    return paths


def _edges(v):
    import numpy as np
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] * 0.9, v[0] * 1.1])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
