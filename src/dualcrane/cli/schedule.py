"""``dualcrane run --at T[:RAMP[:STEPS[:LAW]]]:instance.variable=VALUE``: parameter changes
during a run (issue 15), on top of those the run's parameter files schedule.

The format and the ramp are `dualcrane.cosim.schedule`'s (`schedule.parse_at`): VALUE is
the new value in the variable's unit, ``*FACTOR`` multiplies the value before the change;
a ramp of RAMP s goes in STEPS steps (default 20) of LAW (``log-linear``, the default, or
``linear``).  Example: luff1 stuck at 30 s, its weight raised x10^6 over 1 s from 31 s::

    dualcrane run --scenario Fault_luff1_stuck --at '31:1:ik.W_11=*1e6'

The master refuses a change of an unknown variable or of a parameter that is not tunable,
naming it and its time; both engines apply the changes (the reference engine: the IK's W).
"""

from __future__ import annotations

from dualcrane.cosim import schedule as _schedule

__all__ = ["HELP", "add_arguments", "changes"]

HELP = ("change a tunable parameter during the run: T[:RAMP[:STEPS[:LAW]]]:instance.variable=VALUE "
        "(VALUE or *FACTOR; RAMP s in STEPS steps, default 20, LAW log-linear (default) or linear); repeatable, "
        "e.g. --at '31:1:ik.W_11=*1e6'")


def add_arguments(parser) -> None:
    """Add ``--at`` (repeatable) to an argparse parser of a command that runs."""
    parser.add_argument("--at", action="append", default=[], metavar="T[:RAMP]:INST.VAR=VALUE", help=HELP)


def changes(args) -> tuple:
    """The `dualcrane.cosim.schedule.Change`s of the parsed ``--at`` options (in order); a
    malformed one is a `schedule.ScheduleError` (exit code 2, one line naming it)."""
    return tuple(_schedule.parse_at(text) for text in (getattr(args, "at", None) or ()))
