"""Shared body of the two actuator FMUs (``luff_actuator.py``, ``hoist_actuator.py``).

A mixin, not an FMU: each adapter combines it with ``fmuvars.FmuStateMixin`` and
pythonfmu's slave base class and only sets the units. It is shipped in both FMUs'
``resources/`` (``fmubuild.build_all`` ships every non-adapter file of the folder) and
imported by module name, so its name must stay unique across all FMUs.

Thin adapter over ``dualcrane.core.actuators.Actuator`` (Eq. IV.12): one channel, input the
rate command u (and optionally its rate u_dot for a first-order hold), outputs the
state x = (position, rate, acceleration) after ``Actuator.step(u, h, t, u_dot)``.
"""

import math

from dualcrane.fmu import runtime as fmuvars
from dualcrane.core.actuators import DEFAULT_BANDWIDTH, DEFAULT_DAMPING, Actuator
from dualcrane.core.errors import DualCraneError, NonFiniteInputError


class ActuatorChannel:
    """Mixin with the variables and callbacks of one actuator channel.

    Subclasses set ``QUANTITY`` (what the position is) and the three SI units."""

    QUANTITY = "position"
    UNIT = RATE_UNIT = ACC_UNIT = None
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
            self._act = Actuator(self.position0, self.bandwidth, self.damping, name=self.instance_name)
        except DualCraneError as exc:
            fmuvars.fail(self, str(exc), time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        # a NaN/inf input is an error of the importer: fmi2Error naming the input and the time
        fmuvars.check_finite_inputs(self, ("rate_command", "rate_command_dot"), time=current_time)
        try:
            self._act.step(self.rate_command, step_size, t=current_time, u_dot=self.rate_command_dot)
        except NonFiniteInputError as exc:  # e.g. a non-finite step size
            fmuvars.fail(self, f"{exc}; step not taken", time=current_time)
        self._t = current_time + step_size
        if not all(math.isfinite(v) for v in self._act.x):  # cannot happen for finite inputs
            return fmuvars.discard(self, "actuator state became non-finite", time=current_time)
        return True
