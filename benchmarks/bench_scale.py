#!/usr/bin/env python3
"""How operability studies scale over schedulers (issue #14), measured side by side in one
run (the machines are noisy: compare the ratios, not the seconds, between runs).

    python benchmarks/bench_scale.py                       # both sections, about 4 minutes on 2 idle cores
    python benchmarks/bench_scale.py throughput --cases 8 --duration 20
    python benchmarks/bench_scale.py overhead --fmus build/fmus

* throughput: one study of ``--cases`` seeded irregular-sea runs (the sea-state example's
  rig, IK control on, ``--duration`` s each, FMUs of the Python flavour) per scheduler:
  ``processes:1`` (in this process), ``processes:2`` (two local worker processes),
  ``local:1`` and ``local:2`` (a Dask LocalCluster of one and two workers).  Wall time of
  `run_study` including the scheduler's start-up and the archives, as cases per minute
  and the ratio to ``processes:1``.  On 2 cores the ideal ratio of 2 workers is 2.
* overhead: the scheduler's own cost per case, with a trivial case (it returns at once):
  the slope of the wall time between ``--trivial`` and twice as many cases (so start-up
  is left out), per scheduler, with the study's two controller archives (about 1 MB each)
  shipped the way `run_study` does (once per worker: `Scheduler.run`'s ``shared``) and, for
  comparison, inside every case's task (as before #14's fix); also as a fraction of one
  real case's time (from ``throughput``, or a run of one case if that section is skipped).

Nothing is asserted; the figures are printed as a table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))
# worker processes (spawned, or a Dask cluster's) import dualcrane from the same tree
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] + [p for p in os.environ.get("PYTHONPATH", "").split(
    os.pathsep) if p])

SCENARIO = "Sea_JONSWAP_Hs2_Tp10"
SCHEDULERS = ("processes:1", "processes:2", "local:1", "local:2")


def trivial_case(task, shared=None):
    """A case that does nothing: what is left of its wall time is the scheduler's."""
    return {"label": task["label"], "completed": True, "n": len(shared) if shared else len(task.get("archive", b""))}


def study(cases: int, duration: float, controllers=("on",)):
    from dualcrane.experiments import operability as op
    from dualcrane.experiments.runner import resolve
    hs = [1.0 + 0.5 * i for i in range(cases)]
    return op.Study(hs=hs, tp=[10.0], seeds=[1], duration=duration,
                    controllers={c: resolve(SCENARIO, c) for c in controllers},
                    criteria=[op.parse_criterion("excursion_max<=0.1")])


def throughput(args, fmu_dir, schedulers=SCHEDULERS) -> tuple:
    """({scheduler: median wall seconds of one study of args.cases cases}, whether every
    scheduler gave the same summary cells)."""
    from dualcrane.experiments import operability as op
    from dualcrane.experiments.scheduler import parse_scheduler
    st = study(args.cases, args.duration)
    walls = {s: [] for s in schedulers}
    summaries = {}
    for rep in range(args.repeat):
        for s in schedulers:  # interleaved
            with tempfile.TemporaryDirectory(prefix="bench-scale-") as out:
                t0 = time.perf_counter()
                summ = op.run_study(st, out, scheduler=parse_scheduler(s), fmu_dir=fmu_dir, write_case_csv=False)
                walls[s].append(time.perf_counter() - t0)
                summaries[s] = summ["cells"]
            print(f"  throughput {s}: {walls[s][-1]:.1f} s", file=sys.stderr)
    same = all(json.dumps(summaries[s]) == json.dumps(summaries[schedulers[0]]) for s in schedulers)  # NaN == NaN
    failed = sum(c["failed_cases"] for c in summaries[schedulers[0]])
    if failed:  # e.g. FMUs older than the systems: the figures would be those of failing runs
        sys.exit(f"bench_scale: {failed} of {args.cases} cases failed ({summaries[schedulers[0]][0]['stopped']}); "
                 "rebuild the FMUs (dualcrane build-fmus) or leave out --fmus")
    return {s: statistics.median(w) for s, w in walls.items()}, same


def _trivial_wall(scheduler, n, archives, per_task: bool) -> float:
    tasks = [{"label": f"c{i}", "sha256": sha} for i in range(n) for sha in [list(archives)[i % len(archives)]]]
    if per_task:
        for t in tasks:
            t["archive"] = archives[t["sha256"]]
    t0 = time.perf_counter()
    scheduler.run(trivial_case, tasks, shared=None if per_task else archives)
    return time.perf_counter() - t0


def overhead(args, fmu_dir) -> dict:
    """{(scheduler, 'shared' | 'per task'): seconds per case} (slope between n and 2n cases)."""
    from dualcrane.experiments import operability as op
    from dualcrane.experiments.scheduler import parse_scheduler
    st = study(1, 1.0, controllers=("on", "off"))
    archives = {sha: data for data, sha in op._archive_task_data(st, fmu_dir).values()}
    sizes = sorted(len(v) for v in archives.values())
    n = args.trivial
    out = {}
    for s in SCHEDULERS:
        sched = parse_scheduler(s)
        for how in ("shared", "per task"):
            slopes = []
            for rep in range(args.repeat):
                w1 = _trivial_wall(sched, n, archives, how == "per task")
                w2 = _trivial_wall(sched, 2 * n, archives, how == "per task")
                slopes.append(max(w2 - w1, 0.0) / n)
            out[(s, how)] = statistics.median(slopes)
            print(f"  overhead {s} {how}: {1e3 * out[(s, how)]:.2f} ms/case", file=sys.stderr)
    return out, sizes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sections", nargs="*", choices=["throughput", "overhead", []], help="default: both")
    ap.add_argument("--cases", type=int, default=8, help="throughput: cases per study (default 8)")
    ap.add_argument("--duration", type=float, default=60.0, help="throughput: simulated seconds per case (default 60)")
    ap.add_argument("--trivial", type=int, default=200, help="overhead: trivial cases, n and 2n (default 200)")
    ap.add_argument("--repeat", type=int, default=1, help="interleaved repetitions (median; default 1)")
    ap.add_argument("--fmus", help="folder of built Python-flavour FMUs (default: build them into a temporary folder)")
    args = ap.parse_args(argv)
    sections = args.sections or ["throughput", "overhead"]

    from dualcrane.experiments.runner import build_own_fmus
    tmp = None
    if args.fmus:
        fmu_dir = Path(args.fmus)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="bench-scale-fmus-")
        fmu_dir = Path(tmp.name)
        print(f"building the FMUs into {fmu_dir}", file=sys.stderr)
        build_own_fmus(fmu_dir)
    os.environ["DUALCRANE_FMU_DIR"] = str(fmu_dir)
    print(f"bench_scale: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start")

    case_s = None
    if "throughput" in sections:
        walls, same = throughput(args, fmu_dir)
        base = walls[SCHEDULERS[0]]
        case_s = base / args.cases
        print(f"\nthroughput: {args.cases} cases x {args.duration:g} s simulated (IK on, Python FMUs), wall time with "
              f"start-up; summaries identical on every scheduler: {same}")
        print(f"  {'scheduler':12s} {'wall s':>8s} {'cases/min':>10s} {'ratio':>6s}")
        for s in SCHEDULERS:
            print(f"  {s:12s} {walls[s]:8.1f} {60 * args.cases / walls[s]:10.1f} {base / walls[s]:6.2f}")
    if "overhead" in sections:
        ov, sizes = overhead(args, fmu_dir)
        if case_s is None:
            w, _ = throughput(argparse.Namespace(cases=1, duration=args.duration, repeat=1), fmu_dir, SCHEDULERS[:1])
            case_s = w[SCHEDULERS[0]]
        print(f"\noverhead per case (trivial cases, slope between {args.trivial} and {2 * args.trivial}); archives "
              f"{', '.join(f'{b / 1e6:.2f}' for b in sizes)} MB; one real case ({args.duration:g} s simulated) "
              f"takes {case_s:.2f} s in this process")
        print(f"  {'scheduler':12s} {'shared ms':>10s} {'per task ms':>12s} {'per task/shared':>16s} "
              f"{'shared/real case':>17s}")
        for s in SCHEDULERS:
            a, b = ov[(s, "shared")], ov[(s, "per task")]
            ratio = f"{b / a:16.1f}" if a > 1e-5 else f"{'-':>16s}"  # both below the noise: in this process
            print(f"  {s:12s} {1e3 * a:10.2f} {1e3 * b:12.2f} {ratio} {a / case_s:17.4f}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
