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
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

from dualcrane.core.errors import DualCraneError

#: [signal number or 0]: read by the master once per step
STATE = [0]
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


def clear() -> None:
    STATE[0] = 0


def _handler(signum, frame):  # noqa: ARG001 - signal handler signature
    if STATE[0] == 0:
        STATE[0] = signum


@contextmanager
def stop_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, SIGINT/SIGTERM set the stop flag instead of raising or killing;
    the previous handlers come back afterwards.  Outside the main thread (where Python
    cannot install handlers) the block runs unchanged."""
    clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
