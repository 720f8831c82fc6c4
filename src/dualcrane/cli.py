"""The `dualcrane` command line."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

DEFAULT_RUN = "Run37"


class Progress:
    """A one-line progress indicator on stderr for runs longer than a few seconds."""

    def __init__(self, label: str, enabled: bool = True):
        self.label = label
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = -1.0

    def __call__(self, done, total, *_):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.t0 < 2.0 or (now - self.last < 0.5 and done < total):
            return
        self.last = now
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac)
        eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else float("nan")
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f} %  eta {eta:5.0f} s")
        sys.stderr.flush()

    def close(self):
        if self.enabled and self.last >= 0:
            sys.stderr.write("\n")


def _scenario(name: str, control: str):
    from . import paper
    from .paper_data import TABLE4
    if name in TABLE4:
        return paper.run_scenario(name, control=control)
    raise SystemExit(f"dualcrane: unknown scenario {name!r}; known: {', '.join(TABLE4)}")


def _simulate(sc, quiet):
    from .reference import simulate
    prog = Progress(sc.name, enabled=not quiet)
    res = simulate(sc, progress=lambda t, T: prog(t, T))
    prog.close()
    return res


def cmd_run(args) -> int:
    from .columns import TO_CSV
    from .plots import plot_runs
    if args.system is not None:
        raise SystemExit("dualcrane run: running a SYSTEM file needs the FMU co-simulation master, which is not "
                         "part of this version yet; run a shipped scenario with --scenario NAME")
    if args.engine != "reference":
        raise SystemExit(f"dualcrane run: --engine {args.engine} is not available yet; use --engine reference")
    name = args.scenario or DEFAULT_RUN
    controls = ("ik", "off") if args.control == "both" else (("ik",) if args.control == "on" else ("off",))
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    status = 0
    for control in controls:
        sc = _scenario(name, control)
        if args.stop_time is not None:
            sc = sc.with_(duration=args.stop_time)
        if args.step is not None:
            sc = sc.with_(output_step=args.step)
        label = "control on" if control == "ik" else "control off"
        print(f"{sc.name}: {sc.description} [{label}], {sc.duration:g} s on the reference engine")
        res = _simulate(sc, args.quiet)
        csv = Path(args.output) if (args.output and len(controls) == 1) else out_dir / f"{sc.name}.csv"
        res.to_csv(csv, TO_CSV)
        print(f"  wrote {csv} ({len(res['time'])} rows)")
        if res.error is not None:
            print(f"dualcrane: {sc.name} stopped: {res.error}; the rows computed before are in {csv}", file=sys.stderr)
            status = 1
        results[label] = res
    ok = {k: r for k, r in results.items() if len(r["time"]) > 1}
    metrics = {k: r.metrics() for k, r in ok.items()}
    for k, m in metrics.items():
        extra = f", J_rate {m['J_rate']:.4f} m/s, J_power {m['J_power'] / 1e3:.4f} kW" if "J_rate" in m else ""
        print(f"  {k:11s}: J_L+theta {m['J_l_theta']:.4f} m, X_max {m['X_max']:.4f} m, "
              f"Z_max {m['Z_max']:.4f} m, theta_max {math.degrees(m['theta_max']):.4f} deg{extra}")
    if "control on" in metrics and "control off" in metrics:
        on, off = metrics["control on"]["J_l_theta"], metrics["control off"]["J_l_theta"]
        print(f"motion reduction: J_L+theta {off:.4f} m -> {on:.4f} m, {100 * (1 - on / off):.1f} % less payload motion")
    if args.plots != "none" and ok:
        paths = plot_runs({k: r.columns for k, r in ok.items()}, Path(args.plots or out_dir / "plots"), title=name)
        print(f"  wrote {len(paths)} plots to {paths[0].parent}")
    return status


def cmd_paper(args) -> int:
    from . import paper
    from .paper_data import TABLE2, TABLE4
    runs = args.runs.split(",") if args.runs else list(TABLE4)
    rows = [r[:2] for r in TABLE2]
    if args.table2 == "none":
        rows = []
    prog = Progress("paper", enabled=not args.quiet)
    t0 = time.perf_counter()
    report = paper.run_paper(jobs=args.jobs, runs=runs, table2_rows=rows, progress=prog)
    prog.close()
    md, js = paper.write_report(report, args.out)
    cmp = paper.compare_report(report)
    print(f"wrote {md} and {js} in {time.perf_counter() - t0:.0f} s")
    med = cmp["summary"]["table2_median"]
    if rows:
        print("Table 2 median relative error: " + ", ".join(f"{k} {100 * v:.2f} %" for k, v in med.items() if v is not None))
    return 0


def cmd_metrics(args) -> int:
    from .columns import read_csv
    from .geometry import CraneGeometry
    from .metrics import all_metrics
    try:
        cols = read_csv(args.csv)
    except (OSError, ValueError) as exc:
        raise SystemExit(f"dualcrane metrics: {exc}")
    g = CraneGeometry(Lb1=args.Lb1, Lb2=args.Lb2, dp1=args.dp1, dp2=args.dp2)
    missing = [k for k in ("payload_x", "payload_z", "payload_theta") if k not in cols]
    if missing:
        raise SystemExit(f"dualcrane metrics: {args.csv} lacks the columns {missing} (plant.payload_*)")
    m = all_metrics(cols, g.Lb1, g.Lb2, g.payload_length)
    if args.json:
        print(json.dumps(m, indent=1))
        return 0
    rows = [("J_l", "m"), ("J_theta", "m"), ("J_l_theta", "m"), ("X_max", "m"), ("Z_max", "m"), ("theta_max", "rad"),
            ("J_rate", "m/s"), ("J_power", "W"), ("tension_max", "N"), ("torque_max", "N m"),
            ("hoist_rate_max", "m/s"), ("luff_rate_max", "rad/s"), ("power_max", "W")]
    print(f"{'metric':16s} {'value':>28s}  unit")
    for k, u in rows:
        if k in m:
            v = m[k]
            s = "[" + ", ".join(f"{x:.6g}" for x in v) + "]" if isinstance(v, list) else f"{v:.6g}"
            print(f"{k:16s} {s:>28s}  {u}")
    return 0


def cmd_plot(args) -> int:
    from .columns import read_csv
    from .plots import plot_runs
    runs = {}
    for p in args.csv:
        try:
            runs[Path(p).stem] = read_csv(p)
        except (OSError, ValueError) as exc:
            raise SystemExit(f"dualcrane plot: {exc}")
    paths = plot_runs(runs, args.out, title=", ".join(runs))
    for p in paths:
        print(p)
    return 0


def cmd_build_fmus(args) -> int:
    from . import fmubuild
    paths = fmubuild.build_all(Path(args.out))
    for p in paths:
        print(p)
    return 0


def cmd_scenarios(args) -> int:
    from . import paper
    from .paper_data import TABLE4
    for name in TABLE4:
        print(f"{name:7s} {paper.run_scenario(name).description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dualcrane", description=(
        "Coordinated control of two ship-mounted luffing-jib cranes lifting one payload "
        "(Leban 2008): simulations, the dissertation's tables, metrics and plots. SI units throughout "
        "(z axis down, angles in rad) unless a table's own units are stated."))
    from . import __version__
    p.add_argument("--version", action="version", version=f"dualcrane {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario (default: Run37 conditions, control on and off)",
                       description="Run a scenario and print its metrics; with no arguments runs the shipped "
                                   "default scenario (Run37: combined surge, heave and pitch, rho = 0, payload 5 m "
                                   "above the hinges) with the IK control on and off and prints the motion reduction.")
    r.add_argument("system", nargs="?", help="system folder or .ssp (needs the FMU master; not in this version)")
    r.add_argument("--scenario", help="a run of Table 4 by name (Run03 ... Run38); `dualcrane scenarios` lists them")
    r.add_argument("--control", choices=("on", "off", "both"), default="both", help="IK control on, off or both (default both)")
    r.add_argument("--stop-time", type=float, help="simulated time, s (default: the scenario's, 100 s)")
    r.add_argument("--step", type=float, help="output sample interval, s (default 0.01)")
    r.add_argument("--output", help="CSV file for a single run (default: OUT/<run>.csv)")
    r.add_argument("--out", default="results/default", help="output folder (default results/default)")
    r.add_argument("--plots", help="folder for PNG plots (default OUT/plots; 'none' to skip)")
    r.add_argument("--engine", default="reference", choices=("reference", "fmpy"),
                   help="reference: the monolithic core (fmpy: the FMU co-simulation, not in this version)")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.set_defaults(func=cmd_run)

    pp = sub.add_parser("paper", help="reproduce Tables 2, 4 and 5 and write the validation report",
                        description="Run all of Table 2 (1000 s each) and every run of Table 4 (100 s each) on the "
                                    "reference model in worker processes and write report.md and report.json.")
    pp.add_argument("--out", default="validation", help="output folder (default validation/)")
    pp.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    pp.add_argument("--runs", help="comma-separated subset of Table 4 runs (default all)")
    pp.add_argument("--table2", choices=("all", "none"), default="all", help="run Table 2 (default all)")
    pp.add_argument("--quiet", action="store_true")
    pp.set_defaults(func=cmd_paper)

    m = sub.add_parser("metrics", help="metrics of a result CSV (J_l, J_theta, J_l+theta, J_rate, J_power, maxima)")
    m.add_argument("csv")
    m.add_argument("--json", action="store_true", help="one JSON object in SI units")
    for name, default in (("Lb1", 24 * math.sqrt(2)), ("Lb2", 24 * math.sqrt(2)), ("dp1", 12.0), ("dp2", 12.0)):
        m.add_argument(f"--{name}", type=float, default=default, help=f"{name} in m for J_rate / J_theta (default {default:.4f})")
    m.set_defaults(func=cmd_metrics)

    pl = sub.add_parser("plot", help="draw the dissertation's figure set for result CSVs as PNG files")
    pl.add_argument("csv", nargs="+")
    pl.add_argument("--out", default="plots", help="output folder (default plots/)")
    pl.set_defaults(func=cmd_plot)

    b = sub.add_parser("build-fmus", help="build the four FMUs (core vendored, version stamped)")
    b.add_argument("--out", default="build/fmus", help="output folder (default build/fmus)")
    b.set_defaults(func=cmd_build_fmus)

    s = sub.add_parser("scenarios", help="list the shipped scenarios")
    s.set_defaults(func=cmd_scenarios)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args) or 0


if __name__ == "__main__":
    sys.exit(main())
