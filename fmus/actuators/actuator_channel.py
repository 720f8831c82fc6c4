"""Shared body of the two actuator FMUs (``luff_actuator.py``, ``hoist_actuator.py``).

A mixin, not an FMU: each adapter combines it with ``fmuvars.FmuStateMixin`` and
pythonfmu's slave base class and only sets the units. It is shipped in both FMUs'
``resources/`` (``fmubuild.build_all`` ships every non-adapter file of the folder) and
imported by module name, so its name must stay unique across all FMUs.

Thin adapter over ``dualcrane.core.actuators.Actuator`` (Eq. IV.12): one channel, input the
rate command u (and optionally its rate u_dot for a first-order hold), outputs the
state x = (position, rate, acceleration) after ``Actuator.step(u, h, t, u_dot)``; the
optional drive limits and fault (``dualcrane.core.actuators.Drive``, read from the
parameters by ``dualcrane.fmu.interface.drive_from_parameters``, the reader the reference
engine uses too) and the outputs limit_active, time_in_limits, fault_active.
"""

import math

from dualcrane.fmu import runtime as fmuvars
from dualcrane.fmu import interface
from dualcrane.core.actuators import (DEFAULT_BANDWIDTH, DEFAULT_DAMPING, DEFAULT_FAULT_FACTOR,
                                      DEFAULT_POSITION_LIMIT_TIME, Actuator)
from dualcrane.core.errors import DualCraneError, NonFiniteInputError
from dualcrane.fmu.controller import BatchedReals  # fmi2Get/SetReal without pythonfmu's type checks


class ActuatorChannel(BatchedReals):
    """Mixin with the variables and callbacks of one actuator channel.

    Subclasses set ``QUANTITY`` (what the position is) and the three SI units."""

    QUANTITY = "position"
    UNIT = RATE_UNIT = ACC_UNIT = None
    #: start values of position_min, position_max (used only with position_limits on)
    POSITION_RANGE = (0.0, 0.0)
    STATE_ATTRS = ("_act", "_t")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._act = None  # dualcrane.core.actuators.Actuator, built at exitInitializationMode
        self._t = 0.0
        q, u, ur, ua = self.QUANTITY, self.UNIT, self.RATE_UNIT, self.ACC_UNIT
        fmuvars.register(self, "position0", "parameter", "fixed", u, f"initial {q}", 0.0)
        fmuvars.register(self, "bandwidth", "parameter", "fixed", "rad/s",
                         "natural frequency wn of the rate loop (Eq. IV.12: 500 rad/s)", DEFAULT_BANDWIDTH,
                         display_unit="")
        fmuvars.register(self, "damping", "parameter", "fixed", "1",
                         "damping ratio zeta of the rate loop (Eq. IV.12: 1, a double pole at -wn)",
                         DEFAULT_DAMPING)
        fmuvars.register(self, "rate_command", "input", "continuous", ur,
                         f"commanded rate of the {q} (held over the step, or ramped by rate_command_dot)", 0.0)
        fmuvars.register(self, "rate_command_dot", "input", "continuous", ua,
                         "rate of change of rate_command across the step (first-order hold); 0 = zero-order hold",
                         0.0)
        fmuvars.register(self, "position", "output", "continuous", u, f"{q} (actuator state x1)",
                         getter=lambda: self._x(0), depends_on=())
        fmuvars.register(self, "rate", "output", "continuous", ur, f"rate of the {q} (actuator state x2)",
                         getter=lambda: self._x(1), depends_on=())
        fmuvars.register(self, "acceleration", "output", "continuous", ua,
                         f"acceleration of the {q} (actuator state x3)", getter=lambda: self._x(2), depends_on=())
        # drive limits and faults (issue 15), after the variables above: their value references are unchanged
        fmuvars.register(self, "rate_limit", "parameter", "fixed", ur,
                         f"rate limit R: the rate command is limited to [-R, R], so the rate never exceeds R "
                         f"(damping >= 1); 0 = no limit", 0.0)
        fmuvars.register(self, "acceleration_limit", "parameter", "fixed", ua,
                         "acceleration limit A: the rate command is kept within rate +- 2 damping A / bandwidth, so "
                         "the acceleration stays within [-A, A]; 0 = no limit", 0.0)
        fmuvars.register(self, "position_limits", "parameter", "fixed", None,
                         f"limit the {q} to [position_min, position_max] (the drive slows down towards a limit and "
                         "stops there); false = no position limits", False, kind="Boolean")
        fmuvars.register(self, "position_min", "parameter", "fixed", u,
                         f"lower limit of the {q} (with position_limits)", self.POSITION_RANGE[0])
        fmuvars.register(self, "position_max", "parameter", "fixed", u,
                         f"upper limit of the {q} (with position_limits; > position_min)", self.POSITION_RANGE[1])
        fmuvars.register(self, "position_limit_time", "parameter", "fixed", "s",
                         "time constant of the approach to a position limit: the rate command is at most the "
                         "distance from the drive's stopping point to the limit divided by it (at least the step)",
                         DEFAULT_POSITION_LIMIT_TIME)
        fmuvars.register(self, "fault_mode", "parameter", "fixed", None,
                         "fault injected from fault_time: 'none', 'stuck' (holds its position), 'slow' (the rate "
                         "command times fault_factor) or 'bandwidth' (the bandwidth times fault_factor)", "none",
                         kind="String")
        fmuvars.register(self, "fault_time", "parameter", "fixed", "s",
                         "time from which the fault acts (from the first step starting at or after it)", 0.0)
        fmuvars.register(self, "fault_factor", "parameter", "fixed", "1",
                         "fault_mode 'slow': factor on the rate command; 'bandwidth': factor on the bandwidth (> 0)",
                         DEFAULT_FAULT_FACTOR)
        fmuvars.register(self, "limit_active", "output", "discrete", "1",
                         "1 if a drive limit changed the rate command in the last step, else 0",
                         getter=lambda: self._act.limit_active if self._act is not None else 0.0, depends_on=())
        fmuvars.register(self, "time_in_limits", "output", "discrete", "s",
                         "cumulative time of the steps in which a drive limit changed the rate command",
                         getter=lambda: self._act.time_in_limits if self._act is not None else 0.0, depends_on=())
        fmuvars.register(self, "fault_active", "output", "discrete", "1",
                         "1 from the first step at or after fault_time when fault_mode is not 'none', else 0",
                         getter=lambda: self._act.fault_active if self._act is not None else 0.0, depends_on=())

    def _x(self, i):
        if self._act is None:  # initialization mode: at rest at position0
            return self.position0 if i == 0 else 0.0
        return float(self._act.x[i])

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        t = self._t
        fmuvars.check_parameter(self, "position0", fmuvars.is_finite, "finite", time=t)
        fmuvars.check_parameter(self, "bandwidth", fmuvars.is_positive_finite, "finite and > 0", time=t)
        fmuvars.check_parameter(self, "damping", fmuvars.is_positive_finite, "finite and > 0", time=t)
        try:
            drive = interface.drive_from_parameters({n: getattr(self, n) for n in interface.DRIVE_PARAMETERS})
            self._act = Actuator(self.position0, name=self.instance_name, drive=drive)
            self._act._t = t
        except DualCraneError as exc:
            fmuvars.fail(self, str(exc), time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        # a NaN/inf input is an error of the importer: fmi2Error naming the input and the time
        if not (math.isfinite(self.rate_command) and math.isfinite(self.rate_command_dot)):
            # the check names them (it costs a dict of every variable: only when one is bad)
            fmuvars.check_finite_inputs(self, ("rate_command", "rate_command_dot"), time=current_time)
        try:
            self._act.step(self.rate_command, step_size, t=current_time, u_dot=self.rate_command_dot)
        except NonFiniteInputError as exc:  # e.g. a non-finite step size
            fmuvars.fail(self, f"{exc}; step not taken", time=current_time)
        self._t = current_time + step_size
        if not all(math.isfinite(v) for v in self._act.x):  # cannot happen for finite inputs
            return fmuvars.discard(self, "actuator state became non-finite", time=current_time)
        return True
