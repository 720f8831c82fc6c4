"""Stopping a run between two steps on SIGINT or SIGTERM.

Python's default SIGINT handler raises KeyboardInterrupt wherever the interpreter happens
to be, and with Python FMUs that is often inside an FMU's own code, which then returns
fmi2Error: the interruption looks like that FMU's failure, and SIGTERM simply kills the
process with nothing written.  Inside :func:`stop_on_signals` both signals only set a
flag; the master (`dualcrane.cosim.master.Master.run`) looks at it once per step and stops
between two steps, keeping every row computed, with an :class:`Interrupted` error whose
``exit_code`` is the shell's 128 + signal number (130 for SIGINT, 143 for SIGTERM).

    with interrupt.stop_on_signals():
        result = master.run(...)          # result.error is Interrupted after Ctrl-C

Worker processes of a study (`dualcrane.experiments.scheduler`) get :func:`worker_init`:
there a signal only sets the flag while the worker waits or runs a task inside
``stop_on_signals`` (a task that keeps what it computed: the master's runs of a sweep
case), and raises KeyboardInterrupt in any other task, so that one stops at once
instead of running to its end.  Blocks nest: an inner ``stop_on_signals`` (a sweep case
in the CLI's block, or in a worker) keeps the handlers and the flag as they are.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

from dualcrane.core.errors import DualCraneError

#: [signal number or 0]: read by the master once per step
STATE = [0]
#: [signals received since the flag was cleared]: a second one means "stop now"
COUNT = [0]
#: [depth of stop_on_signals blocks, task running] in a worker process (`worker_init`)
_WORKER = {"depth": 0, "in_task": False}
_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}


class Interrupted(DualCraneError, RuntimeError):
    """The run was stopped by a signal between two steps; ``time`` is the last
    communication point whose row was kept (None: before the first one)."""

    def __init__(self, signum: int, time: float | None = None, instance=None):
        self.signum = int(signum)
        self.time = time
        self.instance = instance
        at = "before the first step" if time is None else f"at t = {time:.6g} s"
        super().__init__(f"interrupted {at} ({_NAMES.get(self.signum, f'signal {self.signum}')})")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def requested() -> int:
    """The signal number that asked to stop, or 0."""
    return STATE[0]


def request(signum: int = signal.SIGINT) -> None:
    """Ask a run to stop at its next step (what the signal handler does)."""
    STATE[0] = int(signum)


def count() -> int:
    """How many SIGINT/SIGTERM arrived since the flag was cleared (2: the user insists)."""
    return COUNT[0]


def clear() -> None:
    STATE[0] = 0
    COUNT[0] = 0


def _handler(signum, frame):  # noqa: ARG001 - signal handler signature
    if STATE[0] == 0:
        STATE[0] = signum
    COUNT[0] += 1


def _worker_handler(signum, frame):  # noqa: ARG001 - signal handler signature
    _handler(signum, frame)
    if _WORKER["in_task"] and _WORKER["depth"] == 0:
        raise KeyboardInterrupt  # a task that does not look at the flag: stop it here


def active() -> bool:
    """Whether this process's SIGINT handler is ours (the flag is being kept)."""
    try:
        return signal.getsignal(signal.SIGINT) in (_handler, _worker_handler)
    except ValueError:  # pragma: no cover - not the main thread
        return False


def worker_init() -> None:
    """The initializer of a study's worker processes: SIGINT/SIGTERM set the flag (and stop
    a task outside ``stop_on_signals`` with KeyboardInterrupt) instead of killing the
    worker, which would take every other running task's result with it."""
    clear()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _worker_handler)


def in_worker_task(fn, task):
    """``fn(task)`` in a worker (see `worker_init`): (True, result), or (False, why) when
    the flag was already set ('not started') or a KeyboardInterrupt stopped it ('stopped')."""
    if STATE[0]:
        return False, "not started"
    _WORKER["in_task"] = True
    try:
        return True, fn(task)
    except KeyboardInterrupt:
        return False, "stopped"
    finally:
        _WORKER["in_task"] = False


@contextmanager
def stop_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, SIGINT/SIGTERM set the stop flag instead of raising or killing;
    the previous handlers come back afterwards.  Outside the main thread (where Python
    cannot install handlers) the block runs unchanged.  Inside another block (or in a
    worker, `worker_init`) nothing changes: the flag keeps a signal that came before.  The
    outermost block clears the flag when it ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    current = signal.getsignal(signal.SIGINT)
    if current is _worker_handler:
        _WORKER["depth"] += 1
        try:
            yield
        finally:
            _WORKER["depth"] -= 1
        return
    if current is _handler:
        yield
        return
    clear()
    old = {s: signal.signal(s, _handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        # the flag belongs to this block: what it stopped has said so (Interrupted,
        # TasksInterrupted); left set, it would stop the next run of this process at once
        clear()
