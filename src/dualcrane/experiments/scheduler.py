"""Where many independent runs execute: local worker processes, a Dask LocalCluster, or an
existing Dask cluster, behind one interface (``--scheduler`` of every many-run command).

    processes        local worker processes (``--jobs`` of them; "spawn", nothing inherited)
    processes:N      the same with N workers
    local:N          a dask.distributed LocalCluster of N single-threaded worker processes
    tcp://host:port  an existing Dask scheduler (workers need the dualcrane package, of the
                     same version and FMU flavour; whatever files a task needs travel with it)

Every run is single-threaded and deterministic, so the results do not depend on the
scheduler, bit for bit; only the order in which tasks finish does.  `Scheduler.run`
hands each result to a callback as soon as it is in, so a study that dies keeps what was
done before.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from dataclasses import dataclass
from typing import Callable, Iterable


class SchedulerError(ValueError):
    """A --scheduler that cannot be understood or reached."""


@dataclass(frozen=True)
class Scheduler:
    """kind: 'processes', 'local' or 'address'; workers: the worker count (None for an
    existing cluster: its own); address: the scheduler's tcp:// address."""

    kind: str
    workers: int | None = None
    address: str | None = None

    def __str__(self) -> str:
        if self.kind == "address":
            return self.address or ""
        return f"{self.kind}:{self.workers}"

    def run(self, fn: Callable, tasks: Iterable, on_result: Callable | None = None,
            on_progress: Callable | None = None) -> list:
        """``[fn(t) for t in tasks]`` in task order, computed on this scheduler.
        ``on_result(index, task, result)`` as each result arrives (completion order);
        ``on_progress(done, running, total)`` whenever that changes.  An exception raised by
        ``fn`` propagates (the tasks of a study catch their own errors)."""
        tasks = list(tasks)
        out = [None] * len(tasks)
        if not tasks:
            return out

        def arrived(i, result, done):
            out[i] = result
            if on_result:
                on_result(i, tasks[i], result)
            if on_progress:
                on_progress(done, min(self._slots(), len(tasks) - done), len(tasks))

        if on_progress:
            on_progress(0, min(self._slots(), len(tasks)), len(tasks))
        if self.kind == "processes" and (self.workers or 1) <= 1:
            for i, t in enumerate(tasks):
                arrived(i, fn(t), i + 1)
        elif self.kind == "processes":
            with cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn")) as ex:
                futures = {ex.submit(fn, t): i for i, t in enumerate(tasks)}
                try:
                    for n, fut in enumerate(cf.as_completed(futures)):
                        arrived(futures[fut], fut.result(), n + 1)
                except BaseException:
                    for fut in futures:
                        fut.cancel()
                    raise
        else:
            with self._client() as client:
                from distributed import as_completed
                futures = client.map(fn, tasks, pure=False)
                index = {f.key: i for i, f in enumerate(futures)}
                try:
                    for n, fut in enumerate(as_completed(futures)):
                        arrived(index[fut.key], fut.result(), n + 1)
                except BaseException:
                    client.cancel(futures)
                    raise
        return out

    def _slots(self) -> int:
        return self.workers or 1

    def _client(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a dependency of the package
            raise SchedulerError(f"--scheduler {self}: dask.distributed is not installed ({exc})") from None
        if self.kind == "local":
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
            return _OwningClient(Client(cluster), cluster)
        try:
            client = Client(self.address, timeout=10)
        except OSError as exc:
            raise SchedulerError(f"--scheduler {self.address}: cannot reach the Dask scheduler ({exc})") from None
        n = len(client.scheduler_info().get("workers", {}))
        object.__setattr__(self, "workers", max(1, n))
        return _OwningClient(client, None)


class _OwningClient:
    """A Dask client that also closes the cluster it started."""

    def __init__(self, client, cluster):
        self.client, self.cluster = client, cluster

    def __enter__(self):
        return self.client

    def __exit__(self, *exc):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def parse_scheduler(text: str | None, jobs: int = 2) -> Scheduler:
    """The --scheduler value (see the module docstring); None or '' = processes with ``jobs``."""
    text = (text or "processes").strip()
    if text.startswith("tcp://") or text.startswith("tls://"):
        return Scheduler("address", None, text)
    kind, _, n = text.partition(":")
    if kind not in ("processes", "local"):
        raise SchedulerError(f"--scheduler {text!r}: expected processes, processes:N, local:N or tcp://host:port")
    if not n:
        workers = jobs
    else:
        try:
            workers = int(n)
        except ValueError:
            workers = 0
        if workers < 1 or str(workers) != n.strip():
            raise SchedulerError(f"--scheduler {text!r}: the worker count must be a whole number >= 1")
    return Scheduler(kind, workers)
