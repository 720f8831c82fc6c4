"""Toy adapter used only by tests/fmu: exact (zero-order-hold) first-order lag of an angle.

    x[k+1] = u + (x[k] - u) * exp(-h / tau),   y = x,   w = (u - x) / tau

The lag state lives in a numpy array and a nested dict (not in registered variables),
so pythonfmu's default FMU-state handling would not restore it; FmuStateMixin does.
A NaN/inf input ends doStep with fmi2Error; a step longer than 10 tau is refused with
fmi2Discard (so that the tests exercise both paths of the wrapper).
The folder starts with "_", so build_all() skips it.
"""

import math

import numpy as np
from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)


class ToyLag(fmuvars.FmuStateMixin, Fmi2Slave):
    """First-order lag y' = (u - y) / tau of an angle (toy FMU for infrastructure tests)."""

    description = "Toy first-order lag of an angle (dualcrane FMU infrastructure test)"
    author = "dualcrane"
    STATE_ATTRS = ("_x", "_book", "_t")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._x = np.zeros(1)
        self._book = {"n": 0, "last": {"t": np.zeros(1), "u": np.zeros(1)}}
        self._t = 0.0
        fmuvars.register(self, "tau", "parameter", "fixed", "s", "Time constant of the lag", 1.0)
        fmuvars.register(self, "y0", "parameter", "fixed", "rad", "Initial value of the lagged angle", 0.0)
        fmuvars.register(self, "u", "input", "continuous", "rad", "Commanded angle (held over a step)", 0.0)
        fmuvars.register(self, "y", "output", "continuous", "rad", "Lagged angle",
                         getter=lambda: float(self._x[0]), depends_on=())
        fmuvars.register(self, "w", "output", "continuous", "rad/s", "Angular rate (u - y)/tau",
                         getter=lambda: (self.u - float(self._x[0])) / self.tau, depends_on=("u",))
        fmuvars.register(self, "steps", "output", "discrete", None, "Number of completed steps",
                         kind="Integer", getter=lambda: self._book["n"], depends_on=())

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        fmuvars.check_parameter(self, "tau", fmuvars.is_positive_finite, "finite and > 0", time=self._t)
        fmuvars.check_parameter(self, "y0", fmuvars.is_finite, "finite", time=self._t)
        self._x[0] = self.y0

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        fmuvars.check_finite_inputs(self, ("u",), time=current_time)  # NaN/inf: fmi2Error
        if step_size > 10.0 * self.tau:  # (toy rule) a step this long is refused: fmi2Discard
            return fmuvars.discard(self, f"step size {step_size!r} > 10 tau: retry with a smaller step",
                                   time=current_time)
        a = math.exp(-step_size / self.tau)
        self._x *= a
        self._x += (1.0 - a) * self.u
        self._book["n"] += 1
        self._book["last"]["t"][0] = current_time + step_size
        self._book["last"]["u"][0] = self.u
        self._t = current_time + step_size
        return True
