"""SIGINT/SIGTERM on a study's local worker processes (`experiments.scheduler`): a task
that keeps the stop flag (inside `interrupt.stop_on_signals`, as a sweep case runs) stops
with what it computed and its result arrives; any other running task stops at once;
tasks not started are never started; the study raises TasksInterrupted (exit 130/143)."""

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from dualcrane.cosim import interrupt
from dualcrane.experiments.scheduler import Scheduler, TasksInterrupted


def _task(arg):
    """('keeps', folder): counts until the flag is set and returns the count;
    ('ignores', folder): sleeps 60 s, and once more after its first KeyboardInterrupt (as
    the master turns one into an Interrupted result and a task may go on); both mark that
    they started."""
    kind, folder = arg
    Path(folder, f"{kind}.started").write_text(str(os.getpid()))
    if kind == "keeps":
        with interrupt.stop_on_signals():
            n = 0
            while not interrupt.requested():
                n += 1
                time.sleep(0.01)
            return ("stopped after", n, interrupt.requested())
    try:
        time.sleep(60)
    except KeyboardInterrupt:
        Path(folder, "ignores.caught").write_text("")
    time.sleep(60)
    return "ran to its end"


def test_workers_stop_and_the_keeping_task_returns_what_it_computed(tmp_path):
    # SIGTERM: what `kill PID` sends to this process only (SIGINT takes the same path;
    # tests/cosim/test_interrupt_sweep.py sends both through the command line)
    sig = signal.SIGTERM
    tasks = [("keeps", tmp_path), ("ignores", tmp_path), ("later", tmp_path), ("later", tmp_path)]
    arrived = []

    def send_when_started():
        t0 = time.monotonic()
        while not all((tmp_path / f"{k}.started").exists() for k in ("keeps", "ignores")):
            if time.monotonic() - t0 > 60:
                return
            time.sleep(0.02)
        os.kill(os.getpid(), sig)  # to this process only, as `kill PID` does: it must reach the workers

    threading.Thread(target=send_when_started, daemon=True).start()
    handler_before = signal.getsignal(signal.SIGINT)  # SIG_IGN under a non-interactive shell's `&`
    t0 = time.monotonic()
    with pytest.raises(TasksInterrupted) as info:
        Scheduler("processes", 2).run(_task, tasks, on_result=lambda i, t, r: arrived.append((i, r)))
    took = time.monotonic() - t0
    exc = info.value
    assert exc.exit_code == 128 + sig
    assert exc.stopped == [0] and exc.not_run == [1, 2, 3]
    assert [i for i, _ in arrived] == [0] and arrived[0][1][0] == "stopped after" and arrived[0][1][2] == sig
    assert exc.results[0] == arrived[0][1] and exc.results[1:] == [None, None, None]
    assert not (tmp_path / "later.started").exists()  # never started
    assert (tmp_path / "ignores.caught").exists()  # stopped by the signal sent again
    assert took < 30  # the 60 s task was stopped, not waited for
    assert signal.getsignal(signal.SIGINT) is handler_before  # the handlers came back
    assert interrupt.requested() == 0  # and the flag went with the block: the next run is not stopped
