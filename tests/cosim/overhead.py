"""Per-step cost of the master loop itself: the shipped ``ik_compensation`` system (seven
instances, 52 connections, every output recorded) with **zero-cost twins** of our FMUs:
C FMUs with the same variables, value references, causalities and declared
dependencies, whose calculations and steps do nothing.  What remains is the master.

    python tests/cosim/overhead.py [--steps N] [--fmus BUILT_FMU_DIR]

prints CPU microseconds per step for both algorithms, recording in memory and streaming
the CSV (every output recorded: 74 columns).  (A measurement, not a test: the default test
run times nothing.)  Measured on the project's 2-core machine (shared, so CPU time):

| master | ordered, in memory | jacobi, in memory | ordered, CSV streamed | jacobi, CSV streamed |
| --- | --- | --- | --- | --- |
| before issue #12 (fmpy's wrappers, one getReal per connection group, rows in lists) | 198 | 186 | - | - |
| now (batched raw calls, preallocated arrays) | 26 | 25 | 35 | 34 |

(The issue's figures for comparison: 178 us before, libcosim 83 us, 35 us as the target.)
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

from cfmu import Model, Var, build  # noqa: E402


def null_twin(fmu_path: Path) -> Model:
    """A zero-cost C model with the interface of ``fmu_path`` (same value references)."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    deps = {u.variable.name: u.dependencies for u in md.outputs}
    by_type = {}
    for v in md.modelVariables:
        by_type.setdefault("Integer" if v.type == "Enumeration" else v.type, []).append(v)
    variables = []
    # the kit numbers value references per type in declaration order: keep the FMU's by
    # declaring each type's variables sorted by value reference, with fillers for gaps
    for typ, vs in by_type.items():
        vs = sorted(vs, key=lambda v: v.valueReference)
        expect = 0
        for v in vs:
            while expect < v.valueReference:
                variables.append(Var(f"gap_{typ}_{expect}", typ, "local", start=None if typ != "String" else ""))
                expect += 1
            start = v.start
            if typ == "Real" and start is not None:
                start = float(start)
            elif typ == "Boolean" and start is not None:
                start = str(start).lower() in ("true", "1")
            elif typ == "Integer" and start is not None:
                start = int(start)
            dep = deps.get(v.name)
            variables.append(Var(v.name, typ, v.causality if v.causality != "calculatedParameter" else "local",
                                 v.variability if v.causality != "output" else None,
                                 start=start if v.causality != "output" else None,
                                 initial=None,
                                 depends=None if dep is None else [d.name for d in dep]))
            expect += 1
    return Model(md.coSimulation.modelIdentifier, variables, hooks={})


def null_system(fmu_dir: Path, dest: Path) -> Path:
    """systems/ik_compensation copied to dest with the zero-cost twins under resources/."""
    shutil.copytree(ROOT / "systems" / "ik_compensation", dest, ignore=shutil.ignore_patterns("README.md"))
    for p in sorted(Path(fmu_dir).glob("*.fmu")):
        build(null_twin(p), dest / "resources", cache_dir=dest.parent / "cache")
    return dest


def _cpu(system: Path, steps: int, algorithm: str, csv: Path | None, kw) -> float:
    from dualcrane.cosim import master
    params = system / "parameters" / "Run37"
    extra = {"output": csv} if csv is not None else {}
    t0 = time.process_time()
    res = master.simulate_system(system, parameter_sets=[params], stop_time=steps * 0.01, step=0.01,
                                 algorithm=algorithm, **extra, **kw)
    cpu = time.process_time() - t0
    assert res.error is None, res.error
    return cpu


def measure(system: Path, steps: int, algorithm: str, csv: Path | None = None, **kw) -> float:
    """CPU microseconds per step: (cost of 2N steps - cost of N steps) / N, so that loading
    and initialization cancel (CPU time, not wall time: the machines' cores are shared)."""
    _cpu(system, 10, algorithm, csv, kw)  # warm-up
    a = min(_cpu(system, steps, algorithm, csv, kw) for _ in range(2))
    b = min(_cpu(system, 2 * steps, algorithm, csv, kw) for _ in range(2))
    return 1e6 * (b - a) / steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--fmus", help="built FMUs of this checkout (default: build them)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dc-overhead-") as tmp:
        tmp = Path(tmp)
        fmu_dir = Path(args.fmus) if args.fmus else None
        if fmu_dir is None:
            from dualcrane.fmu.build import build_all
            fmu_dir = tmp / "fmus"
            build_all(fmu_dir)
        system = null_system(fmu_dir, tmp / "null")
        for algorithm in ("ordered", "jacobi"):
            try:
                us = measure(system, args.steps, algorithm)
            except Exception:  # noqa: BLE001 - the old master knows "gauss-seidel" only
                algorithm = "gauss-seidel" if algorithm == "ordered" else algorithm
                us = measure(system, args.steps, algorithm)
            print(f"{algorithm:12s} in memory: {us:7.1f} us/step")
            try:
                us = measure(system, args.steps, algorithm, csv=tmp / "out.csv")
                print(f"{algorithm:12s} to CSV:    {us:7.1f} us/step")
            except TypeError:
                pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
