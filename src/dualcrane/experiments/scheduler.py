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

SIGINT and SIGTERM (local processes): the signal goes on to the workers, tasks not yet
started are dropped, and the running ones stop -- at their next step with what they
computed when they run inside `dualcrane.cosim.interrupt.stop_on_signals` (a sweep case:
its rows, its run record, its summary row), at once otherwise -- and their results arrive
as usual (the signal is sent again every `RESIGNAL_S` to a task that caught it); then `run`
raises `TasksInterrupted` (exit code 130/143).  A second signal kills the workers without
waiting.  In this process (one worker) the running task stops as it
does in ``dualcrane run`` and the next one is not started (when the caller keeps the stop
flag, `interrupt.active`).  On a Dask cluster the flag is set in every worker process
(a sweep case there stops at its next step); a task that does not stop within
`DASK_GRACE_S` is cancelled and its result lost.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import multiprocessing as mp
import os
import signal
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from dualcrane.cosim import interrupt
from dualcrane.cosim.interrupt import Interrupted

#: seconds between two looks at the stop flag while the workers run
POLL_S = 0.1
#: seconds after which the signal goes to the workers again while tasks still run
RESIGNAL_S = 1.0
#: seconds a Dask cluster's running tasks get to stop after a signal, then they are cancelled
DASK_GRACE_S = 10.0


class SchedulerError(ValueError):
    """A --scheduler that cannot be understood or reached."""


_SIGNAL_NAMES = {2: "SIGINT", 15: "SIGTERM"}


class TasksInterrupted(Interrupted):
    """A study stopped by SIGINT/SIGTERM.  ``results``: per task in task order, its result
    or None (not started, or stopped without one); ``stopped``: the indices of the tasks that
    were running when the signal came and returned a result (what they computed up to it);
    ``not_run``: the indices of the tasks that did not start or returned nothing."""

    def __init__(self, signum: int, results: list, stopped=(), not_run=()):
        self.signum, self.time, self.instance = int(signum), None, None
        self.results, self.stopped, self.not_run = list(results), sorted(stopped), sorted(not_run)
        finished = sum(r is not None for r in self.results) - len(self.stopped)
        Exception.__init__(self, f"interrupted ({_SIGNAL_NAMES.get(self.signum, f'signal {self.signum}')}): "
                                 f"{finished} of {len(self.results)} tasks finished, {len(self.stopped)} stopped "
                                 f"with what they computed, {len(self.not_run)} not run")


#: what `Scheduler.run`'s ``shared`` is in this worker process (set once by its initializer)
_SHARED = {}


def _worker_init(shared) -> None:
    """The initializer of the local worker processes: `interrupt.worker_init`, then keep
    ``shared`` (pickled once per worker process, not once per task)."""
    interrupt.worker_init()
    _SHARED["value"] = shared


def _call_shared(fn, task):
    """``fn(task, shared)`` in a local worker process (the value its initializer kept)."""
    return fn(task, _SHARED["value"])


_NOT_SHARED = object()


def _dask_task(fn, task, shared=_NOT_SHARED):
    """(True, ``fn(task)`` or ``fn(task, shared)``) on a Dask worker, or (False, 'not
    started') once the study's stop flag is set there (`Scheduler._run_dask`)."""
    if interrupt.requested():
        return False, "not started"
    return True, (fn(task) if shared is _NOT_SHARED else fn(task, shared))


def _worker_pids(ex) -> list:
    procs = getattr(ex, "_processes", None)  # the executor's own workers (CPython 3.8+)
    if procs is None:  # pragma: no cover - another executor implementation
        return [p.pid for p in mp.active_children()]
    return [p.pid for p in list(procs.values()) if p.pid]


def _signal_workers(ex, signum: int) -> None:
    for pid in _worker_pids(ex):
        try:
            os.kill(pid, signum)
        except OSError:  # already gone
            pass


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
            on_progress: Callable | None = None, shared=None) -> list:
        """``[fn(t) for t in tasks]`` in task order, computed on this scheduler.
        ``on_result(index, task, result)`` as each result arrives (completion order);
        ``on_progress(done, running, total)`` whenever that changes.  An exception raised by
        ``fn`` propagates (the tasks of a study catch their own errors).

        ``shared``: one picklable value every task needs (a study's FMU archives); then
        ``fn(t, shared)`` is called, and ``shared`` travels to each worker once -- as the
        initializer's argument of each local worker process, scattered to every worker of a
        Dask cluster (``client.scatter(broadcast=True)``) -- instead of once per task."""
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
            keep = interrupt.active()  # the caller keeps the flag: the running task stops by itself
            for i, t in enumerate(tasks):
                if keep and interrupt.requested():
                    raise TasksInterrupted(interrupt.requested(), out, not_run=range(i, len(tasks)))
                result = fn(t) if shared is None else fn(t, shared)
                _arrive_keeping_flag(arrived, i, result, i + 1)
                if keep and interrupt.requested():
                    raise TasksInterrupted(interrupt.requested(), out, stopped=[i], not_run=range(i + 1, len(tasks)))
        elif self.kind == "processes":
            with interrupt.stop_on_signals():
                self._run_processes(fn, tasks, out, arrived, shared)
        else:
            with interrupt.stop_on_signals(), self._client() as client:
                self._run_dask(client, fn, tasks, out, arrived, shared)
        return out

    def _run_processes(self, fn, tasks, out, arrived, shared=None) -> None:
        """The local worker processes (`run`), stopping on the flag of `interrupt`."""
        ex = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                    initializer=_worker_init, initargs=(shared,))
        if shared is not None:
            fn = functools.partial(_call_shared, fn)
        futures = {}
        running_at_signal = None  # the indices of the tasks that had not ended when the signal came
        stopped, not_run = [], []
        try:
            futures = {ex.submit(interrupt.in_worker_task, fn, t): i for i, t in enumerate(tasks)}
            pending, n = set(futures), 0
            while pending:
                done, pending = cf.wait(pending, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
                for fut in sorted(done, key=futures.get):
                    i = futures[fut]
                    if fut.cancelled():
                        not_run.append(i)
                        continue
                    try:
                        ran, result = fut.result()
                    except BaseException:
                        if running_at_signal is None:
                            raise
                        ran, result = False, "lost"  # a worker killed by the second signal
                    if not ran:
                        not_run.append(i)
                        continue
                    n += 1
                    if running_at_signal is not None and i in running_at_signal:
                        stopped.append(i)
                    _arrive_keeping_flag(arrived, i, result, n)
                sig = interrupt.requested()
                if sig and running_at_signal is None:
                    for fut in pending:
                        fut.cancel()  # not yet handed to a worker: never started
                    running_at_signal = {futures[f] for f in pending}
                    _signal_workers(ex, sig)  # the workers stop their tasks (a Ctrl-C reached them already)
                    forwarded = time.monotonic()
                elif running_at_signal is not None and time.monotonic() - forwarded > RESIGNAL_S:
                    # again: a task outside stop_on_signals may have caught its KeyboardInterrupt
                    # (the master turns one into an Interrupted result and the task goes on)
                    _signal_workers(ex, sig)
                    forwarded = time.monotonic()
                if running_at_signal is not None and interrupt.count() > 1:
                    for pid in _worker_pids(ex):  # the user insists: do not wait
                        try:
                            os.kill(pid, 9)
                        except OSError:
                            pass
                    not_run.extend(futures[f] for f in pending)
                    pending = set()
        except BaseException:
            if running_at_signal is None:  # a task or a callback failed: do not run the others to their end
                for fut in futures:
                    fut.cancel()
                _signal_workers(ex, signal.SIGTERM)
            raise
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        if running_at_signal is not None:
            raise TasksInterrupted(interrupt.requested(), out, stopped, not_run)

    def _run_dask(self, client, fn, tasks, out, arrived, shared=None) -> None:
        """A Dask cluster (`run`).  On the stop flag the tasks not yet started are cancelled
        and the stop flag is set in every worker process (`interrupt.request` there): a task
        running the master (a sweep case) stops at its next step and its result arrives; a
        task that does not stop within `DASK_GRACE_S` (or on a second signal) is cancelled
        and its result lost.  The workers' flags are cleared afterwards."""
        from distributed import wait
        if shared is None:
            futures = client.map(functools.partial(_dask_task, fn), tasks, pure=False)
        else:
            [data] = client.scatter([shared], broadcast=True, hash=False)
            futures = client.map(functools.partial(_dask_task, fn), tasks, shared=data, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        pending, n = set(futures), 0
        stop_at, running, stopped, not_run = None, set(), [], []
        try:
            while pending:
                try:
                    done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                for fut in sorted(done, key=lambda f: index[f.key]):
                    i = index[fut.key]
                    if fut.status == "cancelled":
                        not_run.append(i)
                        continue
                    ran, result = fut.result()
                    if not ran:
                        not_run.append(i)
                        continue
                    n += 1
                    if i in running:
                        stopped.append(i)
                    _arrive_keeping_flag(arrived, i, result, n)
                sig = interrupt.requested()
                if sig and stop_at is None:
                    stop_at = time.monotonic()
                    busy = set().union(*client.processing().values()) if pending else set()
                    queued = [f for f in pending if f.key not in busy]
                    client.cancel(queued)  # never started
                    not_run.extend(index[f.key] for f in queued)
                    pending = pending - set(queued)
                    running = {index[f.key] for f in pending}
                    client.run(interrupt.request, sig)  # the running tasks stop at their next step
                if stop_at is not None and pending and (interrupt.count() > 1
                                                        or time.monotonic() - stop_at > DASK_GRACE_S):
                    not_run.extend(index[f.key] for f in pending)
                    client.cancel(list(pending))
                    pending = set()
        except BaseException:
            client.cancel(list(pending))
            raise
        finally:
            if stop_at is not None:
                try:
                    client.run(interrupt.clear)  # a cluster that lives on must not stop the next study
                except Exception:  # noqa: BLE001 - the cluster may be going away
                    pass
        if stop_at is not None:
            raise TasksInterrupted(interrupt.requested(), out, stopped, not_run)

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


def _arrive_keeping_flag(arrived, i, result, n) -> None:
    """``arrived(...)``; a callback that raises Interrupted because the flag is set (a
    caller's progress that stops the study) only confirms what `run` does anyway."""
    try:
        arrived(i, result, n)
    except Interrupted:
        if not interrupt.requested():
            raise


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
