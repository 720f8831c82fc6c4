#!/usr/bin/env python3
"""Build and run the C floor (``c_floor.c``): the ik_compensation closed loop as one C
program on the native FMUs' C cores, the speed floor the master is compared with.

    python benchmarks/c_floor/c_floor.py                        # Run37: build, run, print
    python benchmarks/c_floor/c_floor.py --repeat 5 --cc zig     # zig's cc (the FMUs' toolchain)
    python benchmarks/c_floor/c_floor.py --check DIR-native      # and compare with our master

``--check`` runs our master (``dualcrane.cosim.master.simulate_system``, default algorithm)
on the native FMUs in DIR-native over the same parameter set and prints both J_L+theta
and their relative difference: they agree to round-off, which shows that the floor
computes the same thing as the co-simulation.

Compilers: ``cc`` (the system's C compiler, ``$CC`` or ``cc``) or ``zig``
(``python -m ziglang cc -target x86_64-linux-gnu.2.17``: the compiler, target and flags
of the native FMUs' linux64 binaries, so that the floor's code is compiled as theirs
is); ``auto`` takes zig when the ``ziglang`` package is installed, else cc.  Flags: those
of the FMUs (``-O2 -std=c99 -ffp-contract=off -fno-fast-math``).

Standard library only (the check imports dualcrane).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FMUS = ROOT / "fmus"
RUN37 = ROOT / "systems" / "ik_compensation" / "parameters" / "Run37"
COMPONENTS = ("ship", "ik", "luff1", "luff2", "hoist1", "hoist2", "plant")

CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", "-Wno-unused-parameter",
          "-Wno-missing-field-initializers"]
ZIG_TARGET = "x86_64-linux-gnu.2.17"


class CFloorError(RuntimeError):
    pass


def sources() -> tuple[list[Path], list[Path]]:
    """(C sources, include folders): c_floor.c and the pure C cores it calls."""
    ship = FMUS / "ship_motion" / "native"
    srcs = [HERE / "c_floor.c",
            FMUS / "_native" / "crane_geometry.c",
            FMUS / "dualcrane_plant" / "native" / "plant_core.c",
            FMUS / "ik_controller" / "native" / "ik_core.c",
            FMUS / "actuators" / "native" / "expm.c",
            *sorted(p for p in ship.glob("*.c") if p.name != "model.c")]  # model.c: the FMI binding
    incs = [FMUS / "_native", FMUS / "dualcrane_plant" / "native", FMUS / "ik_controller" / "native",
            FMUS / "actuators" / "native", ship]
    return srcs, incs


def compiler(kind: str = "auto") -> tuple[list[str], str]:
    """(command prefix, description) of the C compiler."""
    have_zig = importlib.util.find_spec("ziglang") is not None
    if kind == "auto":
        kind = "zig" if have_zig else "cc"
    if kind == "zig":
        if not have_zig:
            raise CFloorError("the 'ziglang' package is not installed (pip install ziglang), use --cc cc")
        return [sys.executable, "-m", "ziglang", "cc", "-target", ZIG_TARGET], f"zig cc -target {ZIG_TARGET}"
    if kind == "cc":
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
        if not cc:
            raise CFloorError("no system C compiler (cc, gcc, clang) on PATH; install ziglang and use --cc zig")
        return [cc], cc
    raise CFloorError(f"unknown compiler {kind!r} (auto, cc, zig)")


def build(out_dir, cc: str = "auto") -> Path:
    """Compile the floor into ``out_dir``; returns the executable (rebuilt only when a
    source or the compiler changed)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    srcs, incs = sources()
    cmd_prefix, _ = compiler(cc)
    digest = hashlib.sha256(" ".join(cmd_prefix + CFLAGS).encode())
    for s in srcs + sorted(p for d in incs for p in d.glob("*.h")):
        digest.update(s.name.encode() + b"\0" + s.read_bytes())
    exe = out_dir / f"c_floor-{digest.hexdigest()[:12]}"
    if exe.exists():
        return exe
    cmd = [*cmd_prefix, *CFLAGS, *[a for d in incs for a in ("-I", str(d))], *map(str, srcs), "-o",
           str(exe) + ".part", "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise CFloorError(f"compiling the C floor failed:\n{' '.join(cmd)}\n{res.stdout}{res.stderr}")
    os.replace(str(exe) + ".part", exe)
    return exe


# --------------------------------------------------------------------------------------
# parameters: a run's resolved values (the one reader) -> "component.var value"
# --------------------------------------------------------------------------------------
def parameter_lines(parameter_dir=RUN37, stop_time=None, step=None, fmu_dir=None) -> list[str]:
    """The floor's parameter file for a run folder of systems/ik_compensation: every value
    the FMUs would be given, as the one parameter reader resolves it for both engines
    (`dualcrane.cosim.parameters.resolve`: the shared rig and drives, the run's files, the
    pose's initial positions), and the experiment (start, stop, step) of the run's
    ``dualcrane.scenario`` annotation (``stop_time``/``step`` override it).  The variable
    tables come from the FMUs in ``fmu_dir`` (default: the build folder; ours are built if
    missing).  Inputs given a value (the IK's operator commands, 0) are left out: the
    floor's inputs start at 0, and another value is refused."""
    sys.path.insert(0, str(ROOT / "src"))
    from dualcrane.cosim import ssp
    from dualcrane.cosim.ssp_package import parameter_set_info
    from dualcrane.experiments import runner
    parameter_dir = Path(parameter_dir)
    system = ssp.load_system(ROOT / "systems" / "ik_compensation")
    variables = runner.system_variables(system, fmu_dirs=[fmu_dir] if fmu_dir else None,
                                        build_missing=runner.build_own_fmus)
    res = runner.resolve_values(system, [parameter_dir], variables=variables)
    lines = [f"# from {parameter_dir} (resolved by dualcrane.cosim.parameters)"]
    for comp in COMPONENTS:
        for name, v in sorted(res.values.get(comp, {}).items()):
            var = variables[comp][name]
            value = v.value
            if var.causality == "input":
                if float(value) != 0.0:
                    raise CFloorError(f"{comp}.{name} = {value!r}: the floor's inputs start at 0 ({v.origin})")
                continue
            if isinstance(value, bool):
                text = "true" if value else "false"
            elif isinstance(value, float):
                text = repr(value)
            else:
                text = str(value)
            if any(ch.isspace() for ch in text) or not text and var.type != "String":
                raise CFloorError(f"{comp}.{name} = {text!r} ({v.origin}): not representable in the floor's file")
            lines.append(f"{comp}.{name} {text}")
    experiment = {}
    files = sorted(parameter_dir.glob("*.ssv"))
    info = parameter_set_info(files[0]) if files else {}
    for key, attr in (("start_time", "startTime"), ("stop_time", "stopTime"), ("step", "stepSize")):
        if info.get(attr) is not None:
            experiment[key] = float(info[attr])
    if stop_time is not None:
        experiment["stop_time"] = float(stop_time)
    if step is not None:
        experiment["step"] = float(step)
    lines += [f"experiment.{k} {v!r}" for k, v in experiment.items()]
    return lines


def write_parameters(path, parameter_dir=RUN37, stop_time=None, step=None, fmu_dir=None) -> Path:
    path = Path(path)
    path.write_text("\n".join(parameter_lines(parameter_dir, stop_time, step, fmu_dir)) + "\n", encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------
def pin_prefix(core: int | None = 0) -> list[str]:
    """``taskset -c CORE`` if taskset exists (and core is not None), else nothing."""
    if core is None:
        return []
    ts = shutil.which("taskset")
    return [ts, "-c", str(core)] if ts else []


def run(exe, params, repeat: int = 1, core: int | None = 0) -> dict:
    """Run the floor (pinned to ``core`` with taskset); returns its key=value output
    (cpu_s, wall_s: medians over ``repeat`` runs in the process; cpu_runs; J_l_theta ...)."""
    cmd = [*pin_prefix(core), str(exe), str(params), "--repeat", str(int(repeat))]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise CFloorError(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stdout}{res.stderr}")
    out = {}
    for line in res.stdout.splitlines():
        key, _, val = line.partition("=")
        out[key] = val
    for key in ("cpu_s", "wall_s", "J_l_theta"):
        out[key] = float(out[key])
    out["steps"] = int(out["steps"])
    out["cpu_runs"] = [float(x) for x in out["cpu_runs"].split(",")]
    out["payload_final"] = [float(x) for x in out["payload_final"].split(",")]
    return out


def master_J(fmu_dir, parameter_dir=RUN37, stop_time=100.0, step=0.01) -> float:
    """J_L+theta of our master (default algorithm) on the FMUs in ``fmu_dir``."""
    sys.path.insert(0, str(ROOT / "src"))
    from dualcrane.core.metrics import displacement_metrics
    from dualcrane.cosim.master import simulate_system
    plant = {ln.split()[0].split(".", 1)[1]: ln.split()[1] for ln in parameter_lines(parameter_dir, fmu_dir=fmu_dir)
             if ln.startswith("plant.")}
    lp = float(plant.get("dp1", 12.0)) + float(plant.get("dp2", 12.0))
    res = simulate_system(ROOT / "systems" / "ik_compensation", parameter_sets=[parameter_dir],
                          fmu_dirs=[fmu_dir], stop_time=stop_time, step=step,
                          record=["plant.payload_x", "plant.payload_z", "plant.payload_theta"])
    if res.error is not None:
        raise CFloorError(f"our master stopped: {res.error}")
    c = res.columns
    return displacement_metrics(c["time"], c["plant.payload_x"], c["plant.payload_z"], c["plant.payload_theta"],
                                lp)["J_l_theta"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parameters", default=str(RUN37), help="parameter set folder (default: Run37)")
    ap.add_argument("--stop-time", type=float, help="override the set's stop time (s)")
    ap.add_argument("--step", type=float, help="override the set's step (s)")
    ap.add_argument("--cc", default="auto", choices=("auto", "cc", "zig"))
    ap.add_argument("--out", help="build folder (default: a temporary folder)")
    ap.add_argument("--repeat", type=int, default=5, help="runs in the process; the median is printed (default 5)")
    ap.add_argument("--no-pin", action="store_true", help="do not pin to core 0 with taskset")
    ap.add_argument("--check", metavar="NATIVE_FMU_DIR", help="also run our master on these FMUs and compare")
    args = ap.parse_args(argv)
    try:
        with tempfile.TemporaryDirectory(prefix="dualcrane_c_floor_") as tmp:
            out = Path(args.out) if args.out else Path(tmp)
            exe = build(out, args.cc)
            params = write_parameters(out / "params.txt", args.parameters, args.stop_time, args.step)
            r = run(exe, params, args.repeat, None if args.no_pin else 0)
            _, cc_text = compiler(args.cc)
            print(f"C floor ({cc_text}), {r['steps']} steps, {'unpinned' if args.no_pin else 'pinned to core 0'}")
            print(f"  CPU {r['cpu_s']:.4f} s (median of {len(r['cpu_runs'])}: "
                  + ", ".join(f"{c:.4f}" for c in r["cpu_runs"]) + f"), wall {r['wall_s']:.4f} s")
            print(f"  J_L+theta {r['J_l_theta']!r} m")
            if args.check:
                lines = dict(ln.split(" ", 1) for ln in parameter_lines(args.parameters, args.stop_time, args.step)
                             if not ln.startswith("#"))
                stop = float(lines.get("experiment.stop_time", 100.0))
                step = float(lines.get("experiment.step", 0.01))
                jm = master_J(args.check, args.parameters, stop, step)
                rel = abs(r["J_l_theta"] - jm) / abs(jm)
                print(f"  our master on {args.check}: J_L+theta {jm!r} m, relative difference {rel:.3g}")
                if not rel <= 1e-9:
                    print("  (NOT the same computation: more than 1e-9 apart)")
                    return 1
    except CFloorError as exc:
        print(f"c_floor: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
