"""Independent runs in worker processes (the machines have 2 cores; every run is
single-threaded), shared by `paper`, `labmodel`, `accuracy` and `sweep`."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp


def map_tasks(fn, tasks, jobs: int = 2, progress=None) -> list:
    """``[fn(t) for t in tasks]`` in task order, computed in ``jobs`` worker processes
    ("spawn": no state inherited from the caller; ``fn`` and the tasks must be picklable),
    or in this process if ``jobs <= 1``.  ``progress(done, total, task)`` after each task,
    in completion order."""
    tasks = list(tasks)
    out = [None] * len(tasks)
    if jobs <= 1:
        for i, t in enumerate(tasks):
            out[i] = fn(t)
            if progress:
                progress(i + 1, len(tasks), t)
        return out
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as ex:
        futures = {ex.submit(fn, t): i for i, t in enumerate(tasks)}
        for n, fut in enumerate(cf.as_completed(futures)):
            i = futures[fut]
            out[i] = fut.result()
            if progress:
                progress(n + 1, len(tasks), tasks[i])
    return out
