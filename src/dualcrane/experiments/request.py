"""One run's request: what `dualcrane run` is given, as one value that a sweep, a study or
a worker process can carry (`dualcrane.experiments.runner.run_one` runs it)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RunRequest:
    """label: the run's name in summaries; scenario: a shipped run (Run03 ... Run38,
    Table2_..., Lab_..., Sea_...) or system: a system folder / .ssp, with parameter sets
    ``parameters`` and ``overrides`` ('instance.variable=value'); engine: 'fmpy' or
    'reference'; control: 'on' or 'off' (a shipped run's open-loop twin); stop_time and
    step (s): None = the run's own; algorithm of the master; record: 'instance.variable'
    names to record (fmpy engine; default all); output: a CSV file a sweep's case writes
    with its run record beside it (None: the summary row only); flavor: which build of
    dualcrane's FMUs runs, 'native' (C binaries, the default) or 'python' (pythonfmu), in
    our master and in the C++ hosts (`dualcrane.experiments.runner.fmu_dir`); max_steps:
    a run of more steps is refused before its first step (`dualcrane.cosim.master.
    check_time_grid`: "... give --force to run them"; `dualcrane sweep` sets 10^7 unless
    --force; None: no bound)."""

    label: str
    scenario: str | None = None
    system: str | None = None
    parameters: list = field(default_factory=list)
    overrides: list = field(default_factory=list)
    engine: str = "fmpy"
    control: str = "on"
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "ordered"
    record: list | None = None
    output: str | None = None
    #: timed changes of tunable parameters (`dualcrane.cosim.schedule.Change`, from --at), on
    #: top of the run's own dualcrane.schedule annotations
    schedule: tuple = ()
    flavor: str = "native"
    max_steps: int | None = None


#: engines that run a request in another co-simulation host (a flattened .ssp of the same
#: parameters: `dualcrane.cosim.libcosim_host.flattened_archive`)
HOSTS = ("libcosim", "ecos")
ENGINES = ("fmpy", "reference") + HOSTS


def run(case: RunRequest, progress=None, log=None, **options):
    """Run a request on its engine; returns (result, metrics) as
    `dualcrane.experiments.runner.run_one` does, for the C++ hosts too (options: ``output``
    the CSV; the fmpy engine takes every option of `dualcrane.cosim.master.simulate_system`)."""
    from dualcrane.experiments import runner
    if case.engine not in HOSTS:
        return runner.run_one(case, progress=progress, log=log, **options)
    return _run_on_host(case, log=log, output=options.get("output"))


def _run_on_host(case: RunRequest, log=None, output=None):
    """run_one's steps for a C++ host: the same resolution (the one reader, its notes and
    the run's info), the host's run of the flattened archive, the same metrics."""
    from dualcrane.core.metrics import all_metrics
    from dualcrane.core.results import FROM_CSV
    from dualcrane.cosim import ecos_host, libcosim_host, ssp
    from dualcrane.experiments import runner
    from dualcrane.experiments.record import rig_of_values
    host = libcosim_host if case.engine == "libcosim" else ecos_host
    why = host.available()
    if why is not None:
        raise runner.RunError(f"--engine {case.engine}: {why}")
    system_dir, parameter_sets, own_sets = runner.request_sets(case)
    system = ssp.load_system(system_dir)
    try:
        stop = runner.stop_time(case, system, own_sets)
        step = runner.step_size(case, system, own_sets)
        if getattr(case, "max_steps", None) is not None:  # before the host loads anything
            from dualcrane.cosim.master import check_time_grid
            check_time_grid(system.start_time or 0.0, stop, step, max_steps=case.max_steps, end="partial")
        if log is not None:
            log(f"to t = {stop:g} s, step {step:.6g} s")
        flavor = runner.check_flavor(case.flavor)
        runner.refresh_stale_fmus(flavor, log)
        fmu_dirs = [runner.fmu_dir(flavor)]
        resolution = runner.resolve_values(system, parameter_sets, list(case.overrides),
                                           skip_unknown_components=bool(case.scenario), log=log,
                                           build_missing=runner.FmuBuilder(flavor), fmu_dirs=fmu_dirs)
    finally:
        ssp.release(system)
    values = runner.values_of(resolution)
    notes = list(resolution.notes)
    warning = runner.listing_warning(values)
    if warning:
        notes.append(warning)
    if log is not None:
        for note in notes:
            log(note)
    frame = runner.ship_translation_frame(values)
    res = host.simulate_system(system_dir, parameter_sets=parameter_sets, overrides=list(case.overrides),
                               stop_time=stop, step=step, record=case.record, output=output, log=log,
                               schedule=tuple(case.schedule), fmu_dirs=fmu_dirs)
    rig = dict(resolution.rig) or rig_of_values(values)
    res.info.update(stop_time=float(stop), step=float(step), system=str(system_dir), ship_translation_frame=frame,
                    parameter_sets=[str(p) for p in parameter_sets], rig=rig, parameter_notes=notes,
                    flavor=flavor, fmu_dirs=[str(d) for d in fmu_dirs])
    if resolution.pose is not None:
        res.info["pose"] = dict(resolution.pose)
    # for the run record, as run_one gives it (#15 plots: limit bands, faults, W changes): the
    # resolved values and the changes the host applied (the files' schedules, then --at)
    import dataclasses

    from dualcrane.cosim import schedule as _schedule
    res.info["values"] = values
    res.info["schedule_changes"] = [dataclasses.asdict(c)
                                    for c in _schedule.from_files(resolution) + list(case.schedule)]
    core = {FROM_CSV.get(k, k): v for k, v in res.columns.items()}
    try:
        metrics = (all_metrics(core, rig["Lb1"], rig["Lb2"], rig["dp1"] + rig["dp2"], ship_translation_frame=frame)
                   if len(core.get("time", [])) > 1 else {})
    except KeyError:
        metrics = {}
    return res, metrics
