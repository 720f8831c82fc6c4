#!/usr/bin/env python3
"""Speed of dualcrane, measured side by side in one run (these machines are noisy: only
the ratios printed at the end of each section are meant to be compared between runs).

    python benchmarks/bench_dualcrane.py            # all sections, about 4 minutes on 2 cores
    python benchmarks/bench_dualcrane.py engines    # one section: engines | ship | wrapper | run37
    python benchmarks/bench_dualcrane.py run37 --fmus build/fmus --native-fmus build/fmus-native

Each section runs its variants interleaved (A B C A B C ...) ``--repeat`` times and
reports the median wall time of each and its ratio to the section's first variant.

* engines: Run37 (IK control on, 20 s simulated) on the monolithic reference engine and
  through the seven FMUs with our master: the native flavour (ordered and Jacobi) and the
  Python flavour (ordered), h = 0.01 s, as `dualcrane run` runs them (runner.run_one);
* ship: 2000 doStep + getReal of ShipMotion.fmu alone per motion source: sinusoids, a
  200-component JONSWAP sea, a recorded record (quintic spline), sinusoids at 1/32 with the
  hexapod legs;
* wrapper: the same ShipMotion steps through our FMI wrapper (fmus/_wrapper/pyfmi2.c) and
  through pythonfmu 0.7.0's binary;
* run37: the speed figures of issue 11 -- Run37 (IK control on, 100 s at h = 0.01 s, 10000
  steps) as CPU seconds, times real time and ratios, each run in a fresh process pinned to
  core 0 (``taskset -c 0``), the variants interleaved:
    - the C floor (benchmarks/c_floor: one C program calling the native FMUs' C cores,
      J_L+theta equal to our master's to round-off; the median of 5 runs in its process);
    - our master (default algorithm, every output recorded, as ``dualcrane run`` does) on
      the native FMUs;
    - libcosim (libcosimpy, Jacobi) on the same native FMUs and the same system (an .ssp of
      systems/ik_compensation with the Run37 set, every Real output observed), pinned, and
      once more with its default threads, not pinned (for information);
    - our master and libcosim on zero-cost FMUs: native FMUs with the same
      modelDescriptions as ours, built from fmus/_native's glue and a generated C model that
      binds every variable to a struct field and does nothing in doStep: the per-step cost
      of the co-simulation loop itself (set-up excluded);
    - our master on the Python flavour (``--skip-python`` leaves it out: about 5 s a run;
      ``--python-before DIR`` adds the Python FMUs in DIR, e.g. of an older commit, side by side).
  CPU is the process's (all threads), set-up (loading the FMUs) included unless said.
  The issue's targets are printed next to the ratios for reference; nothing is asserted.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(HERE / "c_floor"))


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


def engines(env, repeat: int) -> None:
    python_dir, native_dir = env.python_fmus(), env.native_fmus()  # built before the clock
    from dualcrane.experiments import runner
    from dualcrane.experiments.request import RunRequest

    def run(engine, algorithm="ordered", flavor="native"):
        fmu_dir = native_dir if flavor == "native" else python_dir
        return lambda: runner.run_one(RunRequest("Run37", scenario="Run37", engine=engine, stop_time=20.0,
                                                 algorithm=algorithm, flavor=flavor), fmu_dirs=[fmu_dir])
    report("engines: Run37, control on, 20 s simulated (2000 steps of 0.01 s), in this process",
           measure({"reference engine (monolithic, Radau IIA)": run("reference"),
                    "native FMUs, our master, ordered": run("fmpy"),
                    "native FMUs, our master, Jacobi": run("fmpy", "jacobi"),
                    "Python FMUs, our master, ordered": run("fmpy", flavor="python")}, repeat))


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


def ship(env, repeat: int) -> None:
    import numpy as np
    fmu_dir = env.python_fmus()
    tmp = Path(tempfile.mkdtemp(prefix="ship_", dir=env.tmp))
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


def wrapper(env, repeat: int) -> None:
    from dualcrane.fmu import build as fmubuild
    fmu_dir = env.python_fmus()
    other = Path(tempfile.mkdtemp(prefix="pythonfmu_", dir=env.tmp))
    fmu = fmubuild.build_fmu(ROOT / "fmus" / "ship_motion" / "ship_motion.py", other, wrapper="pythonfmu")
    params = {"surge_amplitude_1": 1.0, "surge_period_1": 8.75}
    report("wrapper: ShipMotion.fmu, 2000 x (doStep + getReal), the FMI binary only differs", measure({
        "our wrapper (fmus/_wrapper/pyfmi2.c)": _ship_steps(fmu_dir / "ShipMotion.fmu", params),
        "pythonfmu 0.7.0's binary": _ship_steps(fmu, params),
    }, repeat))


# --------------------------------------------------------------------------------------
# run37: issue 11's speed figures (native FMUs, C floor, libcosim, zero-cost FMUs)
# --------------------------------------------------------------------------------------
SYSTEM = ROOT / "systems" / "ik_compensation"
RUN37 = SYSTEM / "parameters" / "Run37"
STOP, STEP = 100.0, 0.01
PAYLOAD = ("plant.payload_x", "plant.payload_z", "plant.payload_theta")
#: the components of systems/ik_compensation (zero-cost twins are built for these)
SYSTEM_FMUS = ("ShipMotion", "IKController", "LuffActuator", "HoistActuator", "DualCranePlant")
#: issue 11's targets, printed beside the ratios (for reference; nothing is asserted)
TARGETS = {"cpu": "<= 0.5 s", "rt": ">= 200x", "floor": "<= 6", "libcosim": "<= 1", "python": "<= 1/3 of 13.4 s"}


def _payload_J(cols: dict, lp: float = 24.0) -> float:
    """J_L+theta of a run's columns (lp = L_p = dp1 + dp2, 24 m in Run37)."""
    from dualcrane.core.metrics import displacement_metrics
    return displacement_metrics(cols["time"], cols[PAYLOAD[0]], cols[PAYLOAD[1]], cols[PAYLOAD[2]], lp)["J_l_theta"]


def _worker_master(spec: dict) -> dict:
    """Our master on spec['fmu_dir']: CPU/wall of loading (Master()) and of the run
    (initialization + steps + recording every output)."""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import Master, simulate_system
    for mod in ("dualcrane.core.metrics", "fmpy", "fmpy.fmi2", "fmpy.model_description"):
        importlib.import_module(mod)  # every import before the clock starts (the master imports fmpy lazily)
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        system = ssp.load_system(spec["system"])
        with Master(system, parameter_sets=[spec["parameters"]], fmu_dirs=[spec["fmu_dir"]]) as m:
            c1, w1 = time.process_time(), time.perf_counter()
            res = m.run(spec["stop"], spec["step"])
            c2, w2 = time.process_time(), time.perf_counter()
        split = True
    except TypeError:  # the Master API changed: the whole run through simulate_system
        res = simulate_system(spec["system"], parameter_sets=[spec["parameters"]], fmu_dirs=[spec["fmu_dir"]],
                              stop_time=spec["stop"], step=spec["step"])
        c1 = c2 = time.process_time()
        w1 = w2 = time.perf_counter()
        split = False
    c3, w3 = time.process_time(), time.perf_counter()
    if res.error is not None:
        return {"error": str(res.error)}
    out = {"cpu": c3 - c0, "wall": w3 - w0, "steps": int(res.info.get("steps", round(spec["stop"] / spec["step"])))}
    if split:
        out.update(run_cpu=c2 - c1, run_wall=w2 - w1)
    if spec.get("metrics", True) and all(k in res.columns for k in PAYLOAD):
        out["J"] = _payload_J(res.columns)
    return out


def _worker_libcosim(spec: dict) -> dict:
    """libcosim on spec['ssp'] with a time-series observer of every Real output: CPU/wall
    of loading and of simulate_until (initialization + steps + observing)."""
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import libcosimc, wrap_function
    log_output_level(CosimLogLevel.ERROR)
    ns = 1_000_000_000
    n = int(round(spec["stop"] / spec["step"]))
    c0, w0 = time.process_time(), time.perf_counter()
    ex = CosimExecution.from_ssp_file(spec["ssp"], step_size=int(round(spec["step"] * ns)))
    obs = CosimObserver.create_time_series(buffer_size=n + 1)
    if not ex or not ex.add_observer(obs):
        return {"error": f"libcosim could not load {spec['ssp']} or add an observer"}
    refs = {}
    for info in ex.slave_infos():
        for v in ex.slave_variables(info.index):
            if v.type == CosimVariableType.REAL.value and v.causality == CosimVariableCausality.OUTPUT.value:
                if not obs.start_time_series(info.index, v.reference, CosimVariableType.REAL):
                    return {"error": f"libcosim cannot observe {info.name.decode()}.{v.name.decode()}"}
                refs[f"{info.name.decode()}.{v.name.decode()}"] = (info.index, v.reference)
    c1, w1 = time.process_time(), time.perf_counter()
    ok = ex.simulate_until(int(round(spec["stop"] * ns)))
    c2, w2 = time.process_time(), time.perf_counter()
    if not ok:
        return {"error": f"libcosim stopped at t = {ex.status().current_time / ns} s"}
    out = {"cpu": c2 - c0, "wall": w2 - w0, "run_cpu": c2 - c1, "run_wall": w2 - w1, "steps": n}
    if spec.get("metrics", True) and all(k in refs for k in PAYLOAD):  # J_L+theta, outside the timing
        import numpy as np
        get = wrap_function(libcosimc(), "cosim_observer_slave_get_real_samples", c_int64,
                            [POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t, POINTER(c_double),
                             POINTER(c_int64), POINTER(c_int64)])
        cols = {}
        for key in PAYLOAD:
            vals, steps, tps = (c_double * (n + 1))(), (c_int64 * (n + 1))(), (c_int64 * (n + 1))()
            got = get(obs.ptr() if callable(obs.ptr) else obs.ptr, *refs[key], 0, n + 1, vals, steps, tps)
            cols[key] = np.array(vals[:got])
            cols["time"] = np.array(tps[:got], dtype=float) / ns
        out["J"] = _payload_J(cols)
    return out


WORKERS = {"master": _worker_master, "libcosim": _worker_libcosim}


def _worker_main(spec_json: str) -> int:
    spec = json.loads(spec_json)
    try:
        out = WORKERS[spec["kind"]](spec)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which prints it
        out = {"error": f"{type(exc).__name__}: {exc}"}
    print("BENCH-RESULT " + json.dumps(out), flush=True)
    return 0


def _in_worker(spec: dict, core: int | None = 0) -> dict:
    """Run a worker in a fresh process (pinned to ``core`` with taskset; None: not pinned)."""
    from c_floor import pin_prefix
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    cmd = [*pin_prefix(core), sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("BENCH-RESULT ")]
    if not line:
        raise RuntimeError(f"worker {spec['kind']} died ({res.returncode}):\n{res.stdout[-2000:]}{res.stderr[-2000:]}")
    out = json.loads(line[-1].split(" ", 1)[1])
    if "error" in out:
        raise RuntimeError(f"worker {spec['kind']} on {spec.get('fmu_dir') or spec.get('ssp')}: {out['error']}")
    return out


def _null_model_source(xml_text: str) -> str:
    """A C model for fmus/_native's glue binding every variable of the modelDescription to
    a struct field, with hooks that do nothing: a zero-cost FMU with our FMUs' interface."""
    from dualcrane.fmu.native import c_identifier, parse_variables
    info = parse_variables(xml_text)
    fields = {"Real": "r", "Integer": "i", "Boolean": "i", "String": "s"}
    count = {"r": 0, "i": 0, "s": 0}
    binds = []
    for v in info["variables"]:
        f = fields[v["type"]]
        binds.append(f"    BIND_{v['type'].upper()}({c_identifier(v['name'])}, {f}[{count[f]}]),")
        count[f] += 1
    return "\n".join([
        f"/* zero-cost twin of {info['model_identifier']} (generated by benchmarks/bench_dualcrane.py) */",
        '#include "model_api.h"', '#include "model_vars.h"', "",
        f"typedef struct {{ double r[{max(count['r'], 1)}]; int i[{max(count['i'], 1)}]; "
        f"char *s[{max(count['s'], 1)}]; }} Null;",
        "#define MODEL_STRUCT Null", "",
        "const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {", *binds, "};", "",
        "static fmi2Status exit_init(ModelInstance *inst, void *m) { (void)inst; (void)m; return fmi2OK; }",
        "static fmi2Status do_step(ModelInstance *inst, void *m, double t, double h) {",
        "    (void)inst; (void)m; (void)t; (void)h; return fmi2OK;", "}", "",
        "const ModelHooks MODEL_HOOKS = {.size = sizeof(Null), .exit_init = exit_init, .do_step = do_step};", ""])


def build_null_fmus(reference_dir: Path, out_dir: Path) -> Path:
    """Zero-cost twins of the system's FMUs (same modelDescription variables, value
    references and dependencies) into ``out_dir``, built with dualcrane.fmu.native for linux64."""
    from dualcrane.fmu import native
    out_dir.mkdir(parents=True, exist_ok=True)
    for mid in SYSTEM_FMUS:
        ref = reference_dir / f"{mid}.fmu"
        model_dir = out_dir / "src" / mid
        model_dir.mkdir(parents=True, exist_ok=True)
        (model_dir / "null_model.c").write_text(_null_model_source(native.read_model_description(ref)))
        native.build_native_fmu(model_dir, ref, out_dir / f"{mid}.fmu", ("linux64",),
                                native_dir=ROOT / "fmus" / "_native")
    return out_dir


def _package(fmu_dir: Path, out: Path) -> Path:
    from dualcrane.cosim.ssp_package import package_ssp
    return package_ssp(SYSTEM, fmu_dir, out, parameters="Run37")


def _stats(samples):
    med = statistics.median(samples)
    return med, min(samples), max(samples)


def run37(env, repeat: int) -> None:
    import c_floor
    from dualcrane.cosim import libcosim_host
    tmp = env.tmp / "run37"
    tmp.mkdir(parents=True, exist_ok=True)
    native_dir = env.native_fmus()
    exe = c_floor.build(tmp / "c_floor", env.cc)
    params = c_floor.write_parameters(tmp / "c_floor" / "params.txt", RUN37, STOP, STEP)
    master = {"kind": "master", "system": str(SYSTEM), "parameters": str(RUN37), "stop": STOP, "step": STEP}
    variants = {"C floor (one C program on the C cores)": lambda: _floor_sample(c_floor, exe, params),
                "our master, native FMUs": lambda: _in_worker(dict(master, fmu_dir=str(native_dir)))}
    why_not = {}
    if libcosim_host.available() is None:
        ssp_native = _package(native_dir, tmp / "run37_native.ssp")
        lc = {"kind": "libcosim", "stop": STOP, "step": STEP}
        variants["libcosim, native FMUs, pinned"] = lambda: _in_worker(dict(lc, ssp=str(ssp_native)))
        variants["libcosim, native FMUs, default threads, not pinned"] = \
            lambda: _in_worker(dict(lc, ssp=str(ssp_native)), core=None)
    else:
        why_not["libcosim"] = libcosim_host.available()
    try:
        null_dir = build_null_fmus(native_dir, tmp / "null_fmus")
    except Exception as exc:  # noqa: BLE001 - the section runs without this variant
        why_not["zero-cost FMUs"] = f"{type(exc).__name__}: {exc}"
        null_dir = None
    if null_dir is not None:
        variants["our master, zero-cost FMUs"] = lambda: _in_worker(dict(master, fmu_dir=str(null_dir),
                                                                          metrics=False))
        if "libcosim" not in why_not:
            ssp_null = _package(null_dir, tmp / "run37_null.ssp")
            variants["libcosim, zero-cost FMUs, pinned"] = lambda: _in_worker(dict(lc, ssp=str(ssp_null),
                                                                                  metrics=False))
    if not env.skip_python:
        variants["our master, Python FMUs"] = lambda: _in_worker(dict(master, fmu_dir=str(env.python_fmus())))
        if env.python_before is not None:  # e.g. FMUs built from an older commit: before/after in one run
            variants["our master, Python FMUs of --python-before"] = \
                lambda: _in_worker(dict(master, fmu_dir=str(env.python_before)))
    load0 = os.getloadavg()
    results = {k: [] for k in variants}
    for _ in range(repeat):
        for label, fn in variants.items():
            results[label].append(fn())
    load1 = os.getloadavg()

    def med(label, key):
        vals = [r[key] for r in results.get(label, []) if key in r]
        return statistics.median(vals) if vals else float("nan")

    floor_label = next(iter(variants))
    floor_cpu, floor_J = med(floor_label, "cpu"), med(floor_label, "J")
    print(f"\n## run37: Run37, IK control on, {STOP:g} s at h = {STEP:g} s ({int(round(STOP / STEP))} steps), "
          f"each run a fresh process pinned to core 0 unless said; {repeat} interleaved repetitions, medians")
    print(f"  machine: {os.cpu_count()} cores, load average {load0[0]:.2f} before, {load1[0]:.2f} after "
          "(CPU < wall: the process waited for its core)")
    print(f"  {'variant':52s} {'CPU s':>8s} {'(min-max)':>17s} {'wall s':>8s} {'x real':>8s} {'/floor':>7s}"
          f" {'run CPU/step':>13s}  J_L+theta (rel. to floor)")
    for label in variants:
        cpu_med, lo, hi = _stats([r["cpu"] for r in results[label]])
        wall = med(label, "wall")
        per_step = med(label, "run_cpu") / med(label, "steps") * 1e6 if "run_cpu" in results[label][0] else None
        J = med(label, "J")
        jtext = "" if J != J else f"{J:.10g} ({(J - floor_J) / floor_J:+.1e})"
        print(f"  {label:52s} {cpu_med:8.4f} {f'({lo:.4f}-{hi:.4f})':>17s} {wall:8.4f} {STOP / cpu_med:7.0f}x "
              f"{cpu_med / floor_cpu:7.2f} {'' if per_step is None else f'{per_step:10.1f} us':>13s}  {jtext}")
    print("  (J_L+theta: our master's equals the floor's to round-off -- the same computation; libcosim's "
          "differs by its\n   Jacobi coupling, every FMU seeing the others' outputs one step late; zero-cost FMUs "
          "compute nothing)")
    for what, why in why_not.items():
        print(f"  ({what} not measured: {why})")
    ours = med("our master, native FMUs", "cpu")
    print("  ratios (issue 11's targets in brackets, for reference):")
    print(f"    our master, native FMUs: {ours:.3f} s CPU [{TARGETS['cpu']}], {STOP / ours:.0f}x real time by CPU, "
          f"{STOP / med('our master, native FMUs', 'wall'):.0f}x by wall [{TARGETS['rt']}]")
    print(f"    our master, native FMUs / C floor: {ours / floor_cpu:.2f} [{TARGETS['floor']}]")
    if "libcosim, native FMUs, pinned" in results:
        lc_pin, lc_thr = "libcosim, native FMUs, pinned", "libcosim, native FMUs, default threads, not pinned"
        lcn = med(lc_pin, "cpu")
        print(f"    our master / libcosim, native FMUs, both pinned: {ours / lcn:.2f} [{TARGETS['libcosim']}]; "
              f"set-up excluded: {med('our master, native FMUs', 'run_cpu') / med(lc_pin, 'run_cpu'):.2f}")
        print(f"    libcosim default threads / pinned: {med(lc_thr, 'cpu') / lcn:.2f} CPU, "
              f"{med(lc_thr, 'wall') / med(lc_pin, 'wall'):.2f} wall")
    if "our master, zero-cost FMUs" in results:
        steps = med("our master, zero-cost FMUs", "steps")
        mo = med("our master, zero-cost FMUs", "run_cpu") / steps * 1e6
        text = f"    loop cost per step with zero-cost FMUs: our master {mo:.1f} us"
        if "libcosim, zero-cost FMUs, pinned" in results:
            lo_ = med("libcosim, zero-cost FMUs, pinned", "run_cpu") / steps * 1e6
            text += f", libcosim {lo_:.1f} us, ours / libcosim {mo / lo_:.2f}"
        print(text + f"; our loop's share of our native run: {mo * steps * 1e-6 / ours:.0%}")
    if "our master, Python FMUs" in results:
        py = med("our master, Python FMUs", "cpu")
        print(f"    Python flavour: {py:.2f} s CPU, {py / ours:.0f}x the native flavour; {py / 13.4:.2f} x the "
              f"issue's 13.4 s (measured then, not here) [{TARGETS['python']}]")
        if "our master, Python FMUs of --python-before" in results:
            old = med("our master, Python FMUs of --python-before", "cpu")
            print(f"    Python flavour / the --python-before FMUs ({env.python_before}): {py / old:.2f} "
                  f"({py:.2f} s against {old:.2f} s CPU)")


def _floor_sample(c_floor, exe, params) -> dict:
    r = c_floor.run(exe, params, repeat=5, core=0)
    return {"cpu": r["cpu_s"], "wall": r["wall_s"], "J": r["J_l_theta"], "steps": r["steps"],
            "run_cpu": r["cpu_s"]}


SECTIONS = {"engines": engines, "ship": ship, "wrapper": wrapper, "run37": run37}


class Env:
    """The FMU folders the sections need, built once on first use (Python flavour in-process
    with dualcrane.fmu.build, the native flavour with ``dualcrane build-fmus``, linux64)."""

    def __init__(self, args):
        self.tmp = Path(tempfile.mkdtemp(prefix="dualcrane_bench_"))
        self._python = Path(args.fmus) if args.fmus else None
        self._native = Path(args.native_fmus) if args.native_fmus else None
        if self._native is None and self._python is not None:
            sibling = self._python.with_name(self._python.name + "-native")
            self._native = sibling if (sibling / "DualCranePlant.fmu").exists() else None
        self.cc = args.cc
        self.skip_python = args.skip_python
        self.python_before = Path(args.python_before) if args.python_before else None

    def python_fmus(self) -> Path:
        if self._python is None:
            self._python = self.tmp / "fmus"
        if not (self._python / "ShipMotion.fmu").exists():
            from dualcrane.fmu import build as fmubuild
            print(f"(building the Python-flavour FMUs into {self._python})", flush=True)
            fmubuild.build_all(self._python)
        os.environ["DUALCRANE_FMU_DIR"] = str(self._python)
        return self._python

    def native_fmus(self) -> Path:
        if self._native is not None and (self._native / "DualCranePlant.fmu").exists():
            return self._native
        out = self.tmp / "build" / "fmus"
        self._native = out.with_name("fmus-native")
        flavor = "native" if self._python is not None else "both"
        print(f"(building the native FMUs into {self._native}: dualcrane build-fmus --flavor {flavor} "
              "--targets linux64)", flush=True)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
        res = subprocess.run([sys.executable, "-m", "dualcrane.cli", "build-fmus", "--flavor", flavor, "--out",
                              str(out), "--native-out", str(self._native), "--targets", "linux64"],
                             capture_output=True, text=True, env=env)
        if res.returncode != 0 or not (self._native / "DualCranePlant.fmu").exists():
            raise SystemExit(f"building the native FMUs failed:\n{res.stdout}{res.stderr}")
        if flavor == "both" and self._python is None:
            self._python = out
        return self._native

    def close(self):
        shutil.rmtree(self.tmp, ignore_errors=True)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--worker"]:
        return _worker_main(argv[1])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sections", nargs="*", choices=list(SECTIONS) + [[]], help="default: all")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repetitions (default 3)")
    ap.add_argument("--fmus", help="folder of built Python-flavour FMUs (default: build them into a temporary folder)")
    ap.add_argument("--native-fmus", help="folder of built native FMUs (default: FMUS-native if it exists, else build "
                                          "them into a temporary folder)")
    ap.add_argument("--cc", default="auto", choices=("auto", "cc", "zig"),
                    help="compiler of the C floor (default auto: zig's cc if installed, the FMUs' toolchain)")
    ap.add_argument("--skip-python", action="store_true", help="run37: leave out the Python flavour (about 5 s a run)")
    ap.add_argument("--python-before", metavar="DIR",
                    help="run37: also our master on the Python-flavour FMUs in DIR (e.g. built by `dualcrane "
                         "build-fmus` at an older commit), interleaved with this tree's: their ratio side by side")
    args = ap.parse_args(argv)
    env = Env(args)
    try:
        print(f"dualcrane benchmarks, {args.repeat} interleaved repetitions")
        for name in args.sections or list(SECTIONS):
            SECTIONS[name](env, args.repeat)
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
