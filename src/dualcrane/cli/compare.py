"""`dualcrane compare` and `dualcrane swap-controller` (#17): controller variants side by side.

``swap-controller SYSTEM --fmu X.fmu --out DIR`` writes a runnable copy of a system with
another controller: the controller component's (``ik``) ``source`` attribute is the one
edit (systems/README.md, "Swapping the controller"); the FMU is copied beside the copy
(``DIR/resources/``); every ``<instance>.ssv`` of the copy's parameter sets gets the new
FMU's own parameters that nothing binds yet, with their start values (so a user sees
and tunes them there), and loses the names the new FMU does not have (the reader is
strict).  An FMU without an input or output the system connects is refused by name.

``compare --controllers ik,hold,X.fmu`` runs one scenario with each controller (each in
such a copy, under ``OUT/systems/<label>``), writes each run's CSV with its run record
(``OUT/<label>.csv``, ``.run.json``), a metrics table (``OUT/compare.csv``, with the
parameters of every run) and overlay plots, and prints the table ranked by J_L+theta; a
run that did not reach its stop time is marked "stopped at t = ... s (reason)" and ranked
last, whatever its metrics (#17: a controller that crashes early must not look best).

FMUs are found as by every other command: beside the system (the component's source),
then the build folder of the ``--flavor`` (native by default:
`dualcrane.experiments.runner.fmu_dir`; `dualcrane.cosim.master.find_fmu`).
"""

from __future__ import annotations

import csv
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from dualcrane.core.errors import DualCraneError

#: the shipped controllers by their short names
SHIPPED = {"ik": "IKController.fmu", "hold": "HoldController.fmu"}
#: the controller component of the shipped closed-loop systems
INSTANCE = "ik"
#: the metrics of the table, in its order (SI; `dualcrane.core.metrics`)
TABLE_KEYS = ("J_l_theta", "J_l", "J_theta", "X_max", "Z_max", "theta_max", "J_rate", "J_power", "power_max")
PER_CRANE_KEYS = ("tension_max", "luff_rate_max", "hoist_rate_max")


class SwapError(DualCraneError, ValueError):
    """A controller that cannot take the place of the system's (exit code 2)."""

    exit_code = 2


@dataclass
class Controller:
    """label: its name in the table; fmu_name: the file name the SSD's source names;
    fmu_path: a user's FMU file (copied beside the system), None for a shipped one
    (found in the build folder as the master finds it)."""

    label: str
    fmu_name: str
    fmu_path: Path | None = None


def parse_controllers(text: str) -> list[Controller]:
    """'ik,hold,path/X.fmu' -> Controllers; an unknown name or a missing file is a
    SwapError naming it."""
    out, labels = [], set()
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        if item in SHIPPED:
            c = Controller(item, SHIPPED[item])
        elif item.lower().endswith(".fmu"):
            p = Path(item)
            if not p.is_file():
                raise SwapError(f"--controllers: {item}: no such FMU file")
            c = Controller(p.stem, p.name, p.resolve())
        else:
            raise SwapError(f"--controllers: {item!r} is not {' or '.join(SHIPPED)} or an .fmu file")
        if c.label in labels:
            raise SwapError(f"--controllers: {c.label!r} is given twice")
        labels.add(c.label)
        out.append(c)
    if not out:
        raise SwapError("--controllers: give at least one controller (ik, hold or X.fmu)")
    return out


# --------------------------------------------------------------------------------------
# swap
# --------------------------------------------------------------------------------------
def _fmu_variables(path: Path) -> dict:
    """{name: (causality, variability, type, start text, unit, description)} of an FMU."""
    from dualcrane.cosim import ssp
    root = ssp.read_fmu_model_description(path)
    out = {}
    for sv in root.iter("ScalarVariable"):
        tv = next((c for c in sv if isinstance(c.tag, str) and c.tag in ("Real", "Integer", "Boolean", "String",
                                                                         "Enumeration")), None)
        typ = tv.tag if tv is not None else "Real"
        out[sv.get("name")] = (sv.get("causality", "local"), sv.get("variability", "continuous"), typ,
                               tv.get("start") if tv is not None else None,
                               (tv.get("unit") if tv is not None else None) or None, sv.get("description") or "")
    return out


def _locate(controller: Controller, fmu_dirs, flavor: str = "native") -> Path:
    """The FMU file of a controller as the master finds it (building dualcrane's own FMUs
    of ``flavor`` into the build folder if they are missing there, as `dualcrane run` does;
    ``fmu_dirs`` default: that flavour's build folder)."""
    from dualcrane.cosim.master import OWN_FMUS
    from dualcrane.experiments.runner import FmuBuilder, fmu_dir
    if controller.fmu_path is not None:
        return controller.fmu_path
    dirs = [Path(d) for d in (fmu_dirs or [fmu_dir(flavor)])]
    for d in dirs:
        if (d / controller.fmu_name).is_file():
            return d / controller.fmu_name
    if controller.fmu_name not in OWN_FMUS:
        raise SwapError(f"{controller.fmu_name} not found in {', '.join(map(str, dirs))}")
    FmuBuilder(flavor)(dirs[0])
    if not (dirs[0] / controller.fmu_name).is_file():
        raise SwapError(f"{controller.fmu_name} not found in {', '.join(map(str, dirs))}")
    return dirs[0] / controller.fmu_name


def _typed_start(typ: str, start):
    if start is None:
        return None
    if typ == "Real":
        return float(start)
    if typ in ("Integer", "Enumeration"):
        return int(start)
    if typ == "Boolean":
        return start.strip().lower() in ("true", "1")
    return start


def _edit_ssd(text: str, instance: str, source: str, drop_connectors=()) -> str:
    """The SSD's text with the component ``instance``'s source attribute set to ``source``
    and the named connectors of that component removed (everything else byte for byte)."""
    m = re.search(rf'<((?:[\w.-]+:)?)Component\b[^>]*?\bname="{re.escape(instance)}"[^>]*>', text)
    if m is None:
        raise SwapError(f"no component {instance!r} in the SSD")
    prefix = m.group(1)
    tag, n = re.subn(r'\bsource="[^"]*"', f'source="{source}"', m.group(0), count=1)
    if not n:
        raise SwapError(f"the component {instance!r} has no source attribute")
    end = text.find(f"</{prefix}Component>", m.end())
    body = text[m.end():end if end >= 0 else len(text)]
    for name in drop_connectors:
        body = re.sub(rf'\s*<{re.escape(prefix)}Connector\b[^>]*\bname="{re.escape(name)}"[^>]*?'
                      rf'(?:/>|>.*?</{re.escape(prefix)}Connector>)', "", body, count=1, flags=re.S)
    return text[:m.start()] + tag + body + text[end if end >= 0 else len(text):]


def swap_controller(system_dir, out_dir, controller: Controller, *, instance: str = INSTANCE, fmu_dirs=None,
                    replace: bool = False, flavor: str = "native") -> list[str]:
    """Write a copy of ``system_dir`` into ``out_dir`` with ``controller`` as the
    component ``instance``; returns notes (what was exposed, dropped, copied).  A shipped
    controller (ik, hold) is the build of ``flavor`` (`_locate`)."""
    from lxml import etree

    from dualcrane.core.units import UNITS
    from dualcrane.cosim import ssp
    from dualcrane.cosim.ssp_package import parameter_set_info, render_ssv
    system_dir, out_dir = Path(system_dir), Path(out_dir)
    ssd_path = system_dir / "SystemStructure.ssd"
    if not ssd_path.is_file():
        raise SwapError(f"{system_dir}: not a system folder (no SystemStructure.ssd)")
    if out_dir.exists():
        if not replace and any(out_dir.iterdir()):
            raise SwapError(f"--out {out_dir}: exists and is not empty")
        shutil.rmtree(out_dir)
    fmu = _locate(controller, fmu_dirs, flavor)
    fvars = _fmu_variables(fmu)
    tree = etree.parse(str(ssd_path))
    from dualcrane.cosim.ssp import NS as ns
    comp = tree.find(f".//ssd:Elements/ssd:Component[@name='{instance}']", ns)
    if comp is None:
        names = [c.get("name") for c in tree.iterfind(".//ssd:Elements/ssd:Component", ns)]
        raise SwapError(f"{ssd_path}: no component {instance!r} to swap (components: {', '.join(names)})")
    notes = []
    # the connected inputs and outputs must exist in the new FMU, with the same causality
    for c in tree.iterfind(".//ssd:Connections/ssd:Connection", ns):
        for elem, conn in (("startElement", "startConnector"), ("endElement", "endConnector")):
            if c.get(elem) != instance:
                continue
            name = c.get(conn)
            v = fvars.get(name)
            if v is None:
                raise SwapError(f"{fmu.name} cannot replace {instance}: it has no variable {name!r}, which the system "
                                f"connects ({c.get('startElement')}.{c.get('startConnector')} -> "
                                f"{c.get('endElement')}.{c.get('endConnector')})")
            want = "output" if elem == "startElement" else "input"
            if v[0] != want:
                raise SwapError(f"{fmu.name} cannot replace {instance}: {name!r} is a {v[0]}, the system connects it "
                                f"as an {want}")
    # connectors of parameters the new FMU lacks: dropped (the master checks every connector)
    dropped_connectors = []
    for conns in comp.iterfind("ssd:Connectors", ns):
        for cn in conns:
            if not isinstance(cn.tag, str) or cn.get("name") in fvars:
                continue
            if cn.get("kind") in ("input", "output"):
                raise SwapError(f"{fmu.name} cannot replace {instance}: it has no {cn.get('kind')} {cn.get('name')!r} "
                                "(a connector of the system)")
            dropped_connectors.append(cn.get("name"))
    if dropped_connectors:
        notes.append(f"dropped the connectors {', '.join(dropped_connectors)} ({fmu.name} has no such parameters)")
    old_source = comp.get("source")
    new_source = f"resources/{controller.fmu_name}"
    # the variant's own parameters: those the replaced FMU does not have (without it, every
    # parameter nothing binds)
    try:
        old = system_dir / old_source if old_source and (system_dir / old_source).is_file() else \
            _locate(Controller("replaced", Path(old_source or "").name), fmu_dirs, flavor)
        old_vars = _fmu_variables(old)
    except (DualCraneError, OSError):
        old_vars = {}
    # the copy: everything of the system (parameter sets, data files) and the SSD edited as
    # text, so that nothing but the source attribute (and dropped connectors) changes
    text = _edit_ssd(ssd_path.read_text(encoding="utf-8"), instance, new_source, dropped_connectors)
    shutil.copytree(system_dir, out_dir, ignore=shutil.ignore_patterns("*.fmu", "__pycache__"))
    (out_dir / "SystemStructure.ssd").write_text(text, encoding="utf-8")
    notes.append(f"{instance}: source {old_source} -> {new_source}" if old_source != new_source else
                 f"{instance}: source {old_source} (unchanged)")
    if controller.fmu_path is not None:
        (out_dir / "resources").mkdir(exist_ok=True)
        shutil.copy2(controller.fmu_path, out_dir / "resources" / controller.fmu_name)
        notes.append(f"copied {controller.fmu_path} to {out_dir / 'resources' / controller.fmu_name}")
    # what the instance's shared bindings set (not its own <instance>.ssv files)
    shared = set()
    for b in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", ns):
        src = b.get("source")
        if src and Path(src).stem != instance and (system_dir / src).is_file():
            shared |= {p.name for p in ssp.read_ssv(system_dir / src)}
    params = {n: v for n, v in fvars.items() if v[0] == "parameter" and v[1] != "constant"}
    # what a parameter file may set: parameters and inputs (the operator commands x8_dot_cmd, ...)
    settable = {n for n, v in fvars.items() if v[0] in ("parameter", "input") and v[1] != "constant"}
    exposed, dropped, files = [], set(), 0
    ssvs = sorted((out_dir / "parameters").rglob(f"{instance}.ssv")) if (out_dir / "parameters").is_dir() else []
    for ssv in ssvs:
        have = ssp.read_ssv(ssv)
        keep = [p for p in have if p.name in settable]
        dropped |= {p.name for p in have if p.name not in settable}
        rows = [(p.name, p.type, p.value, p.unit) for p in keep]
        names = {p.name for p in keep}
        add = []
        for n, (_, _, typ, start, unit, desc) in params.items():
            if n in names or n in shared or n in old_vars:
                continue
            value = _typed_start(typ, start)
            if value is None:
                continue
            typ = "Integer" if typ == "Enumeration" else typ
            add.append((n, typ, value, unit if unit in UNITS else None))
            if ssv == ssvs[0]:
                exposed.append(f"{n} = {value!r}{' ' + unit if unit else ''}")
        if not add and len(keep) == len(have):
            continue
        info = parameter_set_info(ssv)
        root = etree.parse(str(ssv)).getroot()
        scenario = None
        if info.get("scenario") is not None:
            scenario = {"name": info["scenario"], "component": info.get("component"), "control": info.get("control")}
            scenario.update({k: info[k] for k in ("startTime", "stopTime", "stepSize") if k in info})
            scenario = {k: v for k, v in scenario.items() if v is not None}
        ssv.write_text(render_ssv(info.get("name") or ssv.parent.name, rows + add,
                                  description=root.get("description") or "", scenario=scenario,
                                  generation_tool="dualcrane swap-controller"), encoding="utf-8")
        files += 1
    if exposed:
        notes.append(f"exposed {len(exposed)} parameters of {fmu.name} in {files} {instance}.ssv files (start values; "
                     "edit them there or --set " + instance + ".NAME=VALUE): " + "; ".join(exposed))
    if dropped:
        notes.append(f"removed {', '.join(sorted(dropped))} from the {instance}.ssv files ({fmu.name} has no such "
                     "parameters or inputs)")
    return notes


# --------------------------------------------------------------------------------------
# compare
# --------------------------------------------------------------------------------------
def _copied(path: Path, system_dir: Path, copy: Path) -> Path:
    """A parameter folder of the original system, in the copy (others unchanged)."""
    try:
        return copy / Path(path).resolve().relative_to(system_dir.resolve())
    except ValueError:
        return Path(path)


def _rank(rows: list[dict]) -> list[dict]:
    """Completed runs by J_L+theta (ascending), then every run that did not finish."""
    def key(r):
        j = r.get("J_l_theta")
        return (0 if r["completed"] else 1, j if isinstance(j, float) and math.isfinite(j) else math.inf)
    out = sorted(rows, key=key)
    for i, r in enumerate(out, 1):
        r["rank"] = i
    return out


def _controller_parameters(system_dir: Path, psets, overrides) -> str:
    """'name=value; ...' of the controller instance's resolved parameters (the table's
    record of what each controller ran with)."""
    from dualcrane.cosim import ssp
    from dualcrane.experiments.record import resolved_values
    try:
        system = ssp.load_system(system_dir)
        try:
            values = resolved_values(system, psets, overrides).get(INSTANCE, {})
        finally:
            ssp.release(system)
    except DualCraneError:
        return ""
    return "; ".join(f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())


def _overrides_for(controller: Controller, overrides: list, flavor: str = "native") -> list:
    """The --set values of one controller's run: a controller parameter (``ik.NAME``) that
    this controller's FMU does not have is left out for it, with a note (a variant's gain
    applies to the variant only); everything else applies to every run."""
    out = []
    names = None
    for text in overrides:
        lhs = text.partition("=")[0].strip()
        inst, _, var = lhs.partition(".")
        if inst == INSTANCE and var:
            if names is None:
                names = set(_fmu_variables(_locate(controller, None, flavor)))
            if var not in names:
                print(f"  {controller.label}: --set {text} left out ({controller.fmu_name} has no {var!r})")
                continue
        out.append(text)
    return out


def run_compare(args) -> int:
    from dualcrane.cli.main import Progress, UsageError, _read_numeric_columns
    from dualcrane.cli.plots import plot_runs
    from dualcrane.core.results import FROM_CSV
    from dualcrane.cosim.output import check_output_folder
    from dualcrane.experiments import runner
    from dualcrane.experiments.record import Completion, build_record, scenario_sets, write_record
    from dualcrane.experiments.request import RunRequest
    from dualcrane.experiments.request import run as run_request
    controllers = parse_controllers(args.controllers)
    runner.ensure_fmus(args.flavor, log=print)  # ours built (or rebuilt if stale) before any is copied
    scenario = args.scenario
    system_dir, sets = scenario_sets(scenario, "on")
    probe = RunRequest(scenario, scenario=scenario, stop_time=args.stop_time, step=args.step)
    from dualcrane.cosim import ssp
    system = ssp.load_system(system_dir)
    try:
        if INSTANCE not in system.components:
            raise UsageError(f"--scenario {scenario}: its system {system_dir.name} has no controller component "
                             f"{INSTANCE!r} (a closed-loop scenario is needed, e.g. Run37)")
        stop = runner.stop_time(probe, system, sets)
        step = runner.step_size(probe, system, sets)
    finally:
        ssp.release(system)
    out = Path(args.out)
    check_output_folder(out, "--out folder")
    keep = ()  # every row streams to the CSV; the metrics are summed on line (memory flat, #12)
    rows, runs, meta = [], {}, {}
    print(f"compare: {scenario} ({stop:g} s, step {step:g} s) with {', '.join(c.label for c in controllers)} on the "
          f"{args.engine} engine, {args.flavor} FMUs")
    for c in controllers:
        copy = out / "systems" / c.label
        for note in swap_controller(system_dir, copy, c, replace=True, flavor=args.flavor):
            print(f"  {c.label}: {note}")
        psets = [_copied(p, system_dir, copy) for p in sets] + list(args.parameters or [])
        overrides = _overrides_for(c, list(args.set or []), args.flavor)
        case = RunRequest(c.label, system=str(copy), parameters=psets, overrides=overrides,
                          engine=args.engine, stop_time=stop, step=step, algorithm=args.algorithm,
                          flavor=args.flavor)
        csv_path = out / f"{c.label}.csv"
        prog = Progress(c.label, enabled=not args.quiet)
        options = dict(output=csv_path, keep=keep, end="partial") if args.engine == "fmpy" else dict(output=csv_path)
        res, m = run_request(case, progress=prog, log=lambda msg: None, **options)
        prog.close()
        if args.engine != "fmpy" and not res.info.get("csv"):
            res.to_csv(csv_path)
        rec = build_record(case, res, csv=csv_path, extra={"compare": {"scenario": scenario, "controller": c.label}})
        write_record(csv_path, rec)
        done = Completion.from_record(rec)
        fmu = rec["fmus"].get(INSTANCE, {})
        row = {"controller": c.label, "completed": done.completed,
               "status": "completed" if done.completed else done.describe(),
               "stopped_at": "" if done.completed else done.end, "reason": done.reason, "error": done.error,
               "scenario": scenario, "engine": args.engine, "step": step, "stop_time": stop,
               "fmu": fmu.get("file", ""), "fmu_core_sha256": fmu.get("core_sha256") or "",
               "overrides": " ".join(overrides),
               "parameters": _controller_parameters(copy, psets, overrides)}
        for k in TABLE_KEYS:
            row[k] = m.get(k, math.nan)
        for k in PER_CRANE_KEYS:
            v = m.get(k) or [math.nan, math.nan]
            row[f"{k}_1"], row[f"{k}_2"] = v
        rows.append(row)
        print(f"  {c.label}: {done.describe()}" + (f": {done.error}" if done.error else ""), flush=True)
        if res.info.get("rows", len(res.columns.get("time", []))) > 1:
            runs[c.label] = _read_numeric_columns(csv_path, res.info) if args.engine == "fmpy" else \
                {FROM_CSV.get(k, k): v for k, v in res.columns.items()}
            r = rec["rig"]
            meta[c.label] = {"rig": (r["Lb1"], r["Lb2"], r["dp1"] + r["dp2"]), "frame": rec["ship_translation_frame"],
                             "stopped": None if done.completed else done.describe()}
    ranked = _rank(rows)
    fields = ["rank", "controller", "status", *TABLE_KEYS] + [f"{k}_{i}" for k in PER_CRANE_KEYS for i in (1, 2)] + [
        "completed", "stopped_at", "reason", "scenario", "engine", "step", "stop_time", "fmu", "fmu_core_sha256",
        "overrides", "parameters", "error"]
    table = out / "compare.csv"
    with open(table, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in ranked:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    _print_table(ranked)
    if runs and args.plots != "none":
        plots = Path(args.plots) if args.plots else out / "plots"
        paths = plot_runs(runs, plots, title=f"{scenario}: {', '.join(runs)}", meta=meta)
        print(f"wrote {table}, {len(rows)} runs (CSV and .run.json each) in {out} and {len(paths)} plots in {plots}")
    else:
        print(f"wrote {table} and {len(rows)} runs (CSV and .run.json each) in {out}")
    return 0 if all(r["completed"] for r in rows) else 1


def _print_table(rows) -> None:
    print(f"{'rank':>4s} {'controller':16s} {'J_L+theta':>10s} {'J_rate':>9s} {'J_power':>9s} {'X_max':>8s} "
          f"{'Z_max':>8s} {'theta_max':>9s}  status")
    print(f"{'':4s} {'':16s} {'m':>10s} {'m/s':>9s} {'kW':>9s} {'m':>8s} {'m':>8s} {'deg':>9s}")
    for r in rows:
        def f(k, scale=1.0, fmt=".4f"):
            v = r.get(k)
            return format(v * scale, fmt) if isinstance(v, float) and math.isfinite(v) else "-"
        print(f"{r['rank']:4d} {r['controller']:16s} {f('J_l_theta'):>10s} {f('J_rate'):>9s} "
              f"{f('J_power', 1e-3):>9s} {f('X_max'):>8s} {f('Z_max'):>8s} {f('theta_max', 180 / math.pi):>9s}  "
              f"{r['status']}")


def run_swap(args) -> int:
    c = parse_controllers(args.fmu)
    if len(c) != 1:
        raise SwapError(f"--fmu {args.fmu}: give one FMU file (or ik / hold)")
    system = Path(args.system)
    if not (system / "SystemStructure.ssd").is_file():
        raise SwapError(f"{system}: not a system folder with a SystemStructure.ssd (a shipped one: "
                        "systems/ik_compensation)")
    notes = swap_controller(system, Path(args.out), c[0], instance=args.instance, flavor=args.flavor)
    for n in notes:
        print(f"  {n}")
    print(f"wrote {args.out}: run it with `dualcrane run {args.out}` (or --parameters {args.out}/parameters/<set>)")
    return 0


def add_parser(sub) -> None:
    from dualcrane.cli.main import DEFAULT_RUN, _algorithm_option, _quiet_option, _seconds, flavor_option
    p = sub.add_parser("compare", help="run one scenario with several controllers: metrics table and overlay plots",
                       description="Run the same shipped closed-loop scenario with each controller (the ik component's "
                                   "FMU swapped, as `dualcrane swap-controller` does) and write each run's CSV and run "
                                   "record, a metrics table (compare.csv, with each run's parameters) and overlay plots "
                                   "(payload motion, crane motion and rates, tensions, torques, power). The table is "
                                   "ranked by J_L+theta; a run that did not reach its stop time is marked 'stopped at "
                                   "t = ... s (reason)' and ranked last. Exit 1 if any run stopped.")
    p.add_argument("--controllers", required=True, metavar="ik,hold,X.fmu",
                   help="comma-separated: ik (IKController.fmu), hold (HoldController.fmu) or an FMU file")
    p.add_argument("--scenario", default=DEFAULT_RUN, help=f"a shipped closed-loop run (default {DEFAULT_RUN})")
    p.add_argument("--parameters", nargs="+", metavar="SSV", help="more parameter sets for every run")
    p.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE", help="override for every run (repeatable)")
    p.add_argument("--stop-time", type=_seconds, help="simulated time, s (default: the scenario's own)")
    p.add_argument("--step", type=_seconds, help="communication step, s (default: the scenario's own)")
    p.add_argument("--engine", default="fmpy", choices=("fmpy", "libcosim", "ecos"),
                   help="fmpy: our master (default); libcosim, ecos: the C++ hosts, each run from a flattened .ssp")
    _algorithm_option(p)
    flavor_option(p)
    p.add_argument("--out", default="results/compare", help="output folder (default results/compare)")
    p.add_argument("--plots", help="folder for the overlay plots (default OUT/plots; 'none' to skip)")
    _quiet_option(p)
    p.set_defaults(func=run_compare)

    s = sub.add_parser("swap-controller", help="write a runnable copy of a system with another controller FMU",
                       description="Copy SYSTEM to DIR with the controller component's FMU replaced (its source "
                                   "attribute; the FMU copied to DIR/resources/), the new FMU's own parameters added "
                                   "with their start values to the copy's <instance>.ssv parameter files and the names "
                                   "it lacks removed. An FMU without an input or output the system connects is "
                                   "refused by name.")
    s.add_argument("system", help="system folder, e.g. systems/ik_compensation")
    s.add_argument("--fmu", required=True, help="the controller FMU")
    s.add_argument("--out", required=True, help="folder of the copy (must not exist or be empty)")
    s.add_argument("--instance", default=INSTANCE, help=f"the controller component (default {INSTANCE})")
    s.add_argument("--flavor", choices=("native", "python"), default="native",
                   help="the build of a shipped controller (--fmu ik or hold): native (default) or python")
    s.set_defaults(func=run_swap)

