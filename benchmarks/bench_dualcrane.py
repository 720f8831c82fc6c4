#!/usr/bin/env python3
"""Speed of dualcrane, measured side by side in one run (these machines are noisy: only
the ratios printed at the end of each section are meant to be compared between runs).

    python benchmarks/bench_dualcrane.py            # all sections, about 3 minutes on 2 cores
    python benchmarks/bench_dualcrane.py engines    # one section: engines | ship | wrapper

Each section runs its variants interleaved (A B C A B C ...) ``--repeat`` times and
reports the median wall time of each and its ratio to the section's first variant.

* engines: Run37 (IK control on, 20 s simulated) on the monolithic reference engine and
  through the seven FMUs with our master (Gauss-Seidel and Jacobi, h = 0.01 s);
* ship: 2000 doStep + getReal of ShipMotion.fmu alone per motion source: sinusoids, a
  200-component JONSWAP sea, a recorded record (quintic spline), sinusoids at 1/32 with the
  hexapod legs;
* wrapper: the same ShipMotion steps through our FMI wrapper (fmus/_wrapper/pyfmi2.c) and
  through pythonfmu 0.7.0's binary.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def measure(variants: dict, repeat: int) -> dict:
    """{label: callable} -> {label: [wall times]} measured interleaved."""
    times = {k: [] for k in variants}
    for _ in range(repeat):
        for label, fn in variants.items():
            t0 = time.perf_counter()
            fn()
            times[label].append(time.perf_counter() - t0)
    return times


def report(title: str, times: dict, unit: str = "s") -> None:
    print(f"\n## {title}")
    base = None
    for label, ts in times.items():
        med = statistics.median(ts)
        base = base or med
        print(f"  {label:48s} median {med:8.3f} {unit}  ratio {med / base:6.2f}  (runs: "
              + ", ".join(f"{t:.3f}" for t in ts) + ")")


def engines(fmu_dir: Path, repeat: int) -> None:
    from dualcrane.experiments import runner
    from dualcrane.experiments.sweep import Case

    def run(engine, algorithm="gauss-seidel"):
        return lambda: runner.run_one(Case("Run37", scenario="Run37", engine=engine, stop_time=20.0,
                                           algorithm=algorithm))
    report("engines: Run37, control on, 20 s simulated (2000 steps of 0.01 s)",
           measure({"reference engine (monolithic, DOP853 rtol 1e-10)": run("reference"),
                    "FMUs, our master, Gauss-Seidel": run("fmpy"),
                    "FMUs, our master, Jacobi": run("fmpy", "jacobi")}, repeat))


def _ship_steps(fmu: Path, params: dict, n: int = 2000, h: float = 0.01):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    vr = {v.name: v for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]

    def go():
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for name, value in params.items():
            v = vr[name]
            {"Real": lambda: s.setReal([v.valueReference], [float(value)]),
             "Integer": lambda: s.setInteger([v.valueReference], [int(value)]),
             "Boolean": lambda: s.setBoolean([v.valueReference], [bool(value)]),
             "String": lambda: s.setString([v.valueReference], [str(value)])}[v.type]()
        s.exitInitializationMode()
        for k in range(n):
            s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            s.getReal(outs)
        s.terminate()
        s.freeInstance()
    return go


def ship(fmu_dir: Path, repeat: int) -> None:
    import numpy as np
    tmp = Path(tempfile.mkdtemp(prefix="dualcrane_bench_"))
    t = np.arange(0.0, 40.0 + 1e-9, 0.05)
    rec = tmp / "record.csv"
    rec.write_text("time [s],surge [m],heave [m],pitch [rad]\n" + "".join(
        f"{float(x)!r},{math.sin(0.7 * x)!r},{math.sin(0.5 * x)!r},{0.05 * math.sin(0.9 * x)!r}\n" for x in t))
    fmu = fmu_dir / "ShipMotion.fmu"
    sin = {"surge_amplitude_1": 1.0, "surge_period_1": 8.75, "heave_amplitude_1": 1.0, "heave_period_1": 10.0,
           "pitch_amplitude_1": 0.0873, "pitch_period_1": 7.0}
    report("ship: ShipMotion.fmu alone, 2000 x (doStep + getReal of every output)", measure({
        "sinusoids (3 components)": _ship_steps(fmu, sin),
        "seaway, JONSWAP, 200 components, box-barge RAO": _ship_steps(fmu, {"motion_source": "seaway", "Hs": 3.0,
                                                                              "Tp": 9.0}),
        "recorded, quintic spline, 801 samples": _ship_steps(fmu, {"motion_source": "recorded",
                                                                    "record_file": str(rec)}),
        "sinusoids at 1/32 with the hexapod legs": _ship_steps(fmu, dict(sin, froude_scale=1 / 32, hexapod=True,
                                                                         hexapod_limits="flag")),
    }, repeat))


def wrapper(fmu_dir: Path, repeat: int) -> None:
    from dualcrane.fmu import build as fmubuild
    other = Path(tempfile.mkdtemp(prefix="dualcrane_bench_pythonfmu_"))
    fmu = fmubuild.build_fmu(ROOT / "fmus" / "ship_motion" / "ship_motion.py", other, wrapper="pythonfmu")
    params = {"surge_amplitude_1": 1.0, "surge_period_1": 8.75}
    report("wrapper: ShipMotion.fmu, 2000 x (doStep + getReal), the FMI binary only differs", measure({
        "our wrapper (fmus/_wrapper/pyfmi2.c)": _ship_steps(fmu_dir / "ShipMotion.fmu", params),
        "pythonfmu 0.7.0's binary": _ship_steps(fmu, params),
    }, repeat))


SECTIONS = {"engines": engines, "ship": ship, "wrapper": wrapper}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sections", nargs="*", choices=list(SECTIONS) + [[]], help="default: all")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repetitions (default 3)")
    ap.add_argument("--fmus", help="folder of built FMUs (default: build them into a temporary folder)")
    args = ap.parse_args(argv)
    import os

    from dualcrane.fmu import build as fmubuild
    fmu_dir = Path(args.fmus) if args.fmus else Path(tempfile.mkdtemp(prefix="dualcrane_bench_fmus_"))
    if not (fmu_dir / "ShipMotion.fmu").exists():
        fmubuild.build_all(fmu_dir)
    os.environ["DUALCRANE_FMU_DIR"] = str(fmu_dir)
    print(f"dualcrane benchmarks, {args.repeat} interleaved repetitions, FMUs from {fmu_dir}")
    for name in args.sections or list(SECTIONS):
        SECTIONS[name](fmu_dir, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
