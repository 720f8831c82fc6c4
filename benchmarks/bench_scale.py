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
  and the ratio to ``processes:1``; and the CPU seconds per case of this process and its
  workers (start-up included), which a busy machine does not change.  On 2 idle cores the
  ideal wall-time ratio of 2 workers is 2.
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


def _cpu() -> float:
    """CPU seconds of this process and of its children that have ended (the local worker
    processes and a LocalCluster's workers are reaped when their run ends)."""
    import resource
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def throughput(args, fmu_dir, schedulers=SCHEDULERS) -> tuple:
    """({scheduler: (median wall seconds, median CPU seconds) of one study of args.cases
    cases}, whether every scheduler gave the same summary cells)."""
    from dualcrane.experiments import operability as op
    from dualcrane.experiments.scheduler import parse_scheduler
    st = study(args.cases, args.duration)
    walls = {s: [] for s in schedulers}
    cpus = {s: [] for s in schedulers}
    summaries = {}
    for rep in range(args.repeat):
        for s in schedulers:  # interleaved
            with tempfile.TemporaryDirectory(prefix="bench-scale-") as out:
                t0, c0 = time.perf_counter(), _cpu()
                summ = op.run_study(st, out, scheduler=parse_scheduler(s), fmu_dir=fmu_dir, write_case_csv=False)
                walls[s].append(time.perf_counter() - t0)
                cpus[s].append(_cpu() - c0)
                summaries[s] = summ["cells"]
            print(f"  throughput {s}: {walls[s][-1]:.1f} s", file=sys.stderr)
    same = all(json.dumps(summaries[s]) == json.dumps(summaries[schedulers[0]]) for s in schedulers)  # NaN == NaN
    failed = sum(c["failed_cases"] for c in summaries[schedulers[0]])
    if failed:  # e.g. FMUs older than the systems: the figures would be those of failing runs
        sys.exit(f"bench_scale: {failed} of {args.cases} cases failed ({summaries[schedulers[0]][0]['stopped']}); "
                 "rebuild the FMUs (dualcrane build-fmus) or leave out --fmus")
    return {s: (statistics.median(walls[s]), statistics.median(cpus[s])) for s in schedulers}, same


def _trivial_wall(scheduler, n, archives, per_task: bool) -> float:
    tasks = [{"label": f"c{i}", "sha256": sha} for i in range(n) for sha in [list(archives)[i % len(archives)]]]
    if per_task:
        for t in tasks:
            t["archive"] = archives[t["sha256"]]
    t0, c0 = time.perf_counter(), _cpu()
    scheduler.run(trivial_case, tasks, shared=None if per_task else archives)
    return time.perf_counter() - t0, _cpu() - c0


def overhead(args, fmu_dir) -> dict:
    """{(scheduler, 'shared' | 'per task'): (wall, CPU) seconds per case} (slopes between n
    and 2n cases)."""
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
            slopes, cpu = [], []
            for rep in range(args.repeat):
                w1, c1 = _trivial_wall(sched, n, archives, how == "per task")
                w2, c2 = _trivial_wall(sched, 2 * n, archives, how == "per task")
                slopes.append(max(w2 - w1, 0.0) / n)
                cpu.append(max(c2 - c1, 0.0) / n)
            out[(s, how)] = (statistics.median(slopes), statistics.median(cpu))
            print(f"  overhead {s} {how}: {1e3 * out[(s, how)][0]:.2f} ms/case wall, "
                  f"{1e3 * out[(s, how)][1]:.2f} ms CPU", file=sys.stderr)
    return out, sizes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sections", nargs="*", choices=["throughput", "overhead", []], help="default: both")
    ap.add_argument("--cases", type=int, default=8, help="throughput: cases per study (default 8)")
    ap.add_argument("--duration", type=float, default=60.0, help="throughput: simulated seconds per case (default 60)")
    ap.add_argument("--trivial", type=int, default=200, help="overhead: trivial cases, n and 2n (default 200)")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions (median; default 1)")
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
        got, same = throughput(args, fmu_dir)
        walls = {s: w for s, (w, _) in got.items()}
        cpus = {s: c for s, (_, c) in got.items()}
        base = walls[SCHEDULERS[0]]
        case_s = base / args.cases
        print(f"\nthroughput: {args.cases} cases x {args.duration:g} s simulated (IK on, Python FMUs), wall time with "
              f"start-up; summaries identical on every scheduler: {same}")
        print(f"  load average {os.getloadavg()[0]:.1f} now: on a busy machine the wall-time ratios are the share "
              "of it, the CPU per case is what the scheduler adds")
        print(f"  {'scheduler':12s} {'wall s':>8s} {'cases/min':>10s} {'ratio':>6s} {'CPU s/case':>11s} {'CPU ratio':>10s}")
        for s in SCHEDULERS:
            print(f"  {s:12s} {walls[s]:8.1f} {60 * args.cases / walls[s]:10.1f} {base / walls[s]:6.2f} "
                  f"{cpus[s] / args.cases:11.2f} {cpus[s] / cpus[SCHEDULERS[0]]:10.2f}")
    if "overhead" in sections:
        ov, sizes = overhead(args, fmu_dir)
        if case_s is None:
            w, _ = throughput(argparse.Namespace(cases=1, duration=args.duration, repeat=1), fmu_dir, SCHEDULERS[:1])
            case_s = w[SCHEDULERS[0]][0]
        print(f"\noverhead per case (trivial cases, slope between {args.trivial} and {2 * args.trivial}); archives "
              f"{', '.join(f'{b / 1e6:.2f}' for b in sizes)} MB; one real case ({args.duration:g} s simulated) "
              f"takes {case_s:.2f} s in this process")
        print(f"  {'':12s} {'wall ms per case':>29s} {'CPU ms per case':>29s}")
        print(f"  {'scheduler':12s} {'shared':>9s} {'per task':>9s} {'ratio':>9s} {'shared':>9s} {'per task':>9s} "
              f"{'ratio':>9s} {'shared/real case':>17s}")

        def ratio(b, a):  # both below the noise (in this process): no ratio
            return f"{b / a:9.1f}" if a > 1e-5 else f"{'-':>9s}"
        for s in SCHEDULERS:
            (a, ac), (b, bc) = ov[(s, "shared")], ov[(s, "per task")]
            print(f"  {s:12s} {1e3 * a:9.2f} {1e3 * b:9.2f} {ratio(b, a)} {1e3 * ac:9.2f} {1e3 * bc:9.2f} "
                  f"{ratio(bc, ac)} {a / case_s:17.4f}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
