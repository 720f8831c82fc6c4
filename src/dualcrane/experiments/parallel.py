"""Independent runs on a scheduler (`dualcrane.experiments.scheduler`: local worker
processes by default, or Dask), shared by `paper`, `labmodel`, `accuracy` and `sweep`."""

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
