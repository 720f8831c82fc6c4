"""Independent runs on a scheduler (`dualcrane.experiments.scheduler`: local worker
processes by default, or Dask), shared by `paper`, `labmodel`, `accuracy` and `sweep`;
`map_travelling` for runs whose files travel to Dask workers with them."""

from __future__ import annotations

from dualcrane.experiments.scheduler import Scheduler, parse_scheduler


def map_tasks(fn, tasks, jobs: int = 2, progress=None, scheduler: str | Scheduler | None = None,
              on_result=None) -> list:
    """``[fn(t) for t in tasks]`` in task order, computed on ``scheduler`` (a --scheduler
    text or a `Scheduler`; None: ``jobs`` local worker processes, "spawn": nothing inherited
    from the caller, so ``fn`` and the tasks must be picklable; in this process if
    ``jobs <= 1``).  ``progress(done, total, task)`` and ``on_result(index, task, result)``
    after each task, in completion order."""
    sched = scheduler if isinstance(scheduler, Scheduler) else parse_scheduler(scheduler, jobs)
    count = [0]

    def arrived(i, task, result):
        count[0] += 1
        if on_result:
            on_result(i, task, result)
        if progress:
            progress(count[0], len(tasks), task)

    tasks = list(tasks)
    return sched.run(fn, tasks, on_result=arrived)


def _travelled(item, archives):
    """On a Dask worker: ``fn(task, request)`` with the request run from its archive
    (`dualcrane.experiments.sweep.run_travelled_case`), or with the text of why it could not
    be packaged."""
    import functools

    from dualcrane.experiments.sweep import run_travelled_case
    fn, task, travelling = item
    if "row" in travelling:
        return fn(task, travelling["row"]["error"])
    return run_travelled_case({**travelling, "run": functools.partial(fn, task)}, archives)


def map_travelling(fn, tasks, requests, scheduler, progress=None) -> list:
    """``[fn(task, request) for task, request in zip(tasks, requests)]`` on a Dask scheduler
    (local:N, tcp://) whose workers need only the package (#14): each request travels as
    `sweep`'s cases do (`dualcrane.experiments.sweep.travelling_tasks`: its system, sets and
    overrides packaged here as one self-contained .ssp, an archive several tasks share sent
    to every worker once) and ``fn`` gets it with its ``system`` the worker's copy of the
    archive; a request that could not be packaged gives ``fn`` the text of why instead.
    ``progress(done, total, task)`` after each task."""
    import os
    import tempfile
    from pathlib import Path

    from dualcrane.experiments import sweep
    from dualcrane.experiments.operability import CACHE_PREFIX
    tasks = list(tasks)
    travelling, archives, _ = sweep.travelling_tasks(list(requests))
    token = os.urandom(4).hex()  # names these archives' files on the workers (cached_archive)
    items = [(fn, task, {**t, "token": token}) for task, t in zip(tasks, travelling)]
    count = [0]

    def arrived(i, item, result):
        count[0] += 1
        if progress:
            progress(count[0], len(tasks), tasks[i])
    try:
        return scheduler.run(_travelled, items, on_result=arrived, shared=archives)
    finally:  # this machine's copies of the archives (a LocalCluster's workers)
        for p in Path(tempfile.gettempdir()).glob(f"{CACHE_PREFIX}{token}-*.ssp"):
            try:
                p.unlink()
            except OSError:
                pass
