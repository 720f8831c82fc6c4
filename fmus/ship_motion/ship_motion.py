"""FMU adapter: prescribed ship motion (``dualcrane.ship.ShipMotion``) as an FMI 2.0
co-simulation slave without inputs.

Thin adapter: the parameters build a ``ShipMotion`` (up to 3 sinusoids per degree of
freedom, amplitude 0 = component unused, times the quintic ramp-in); the outputs are
``ShipMotion.evaluate(t)`` at the current communication point: t = startTime after
initialization, t = t_k + h after ``doStep(t_k, h)``. See README.md.
"""

import math

from pythonfmu import Fmi2Slave

from dualcrane import fmuvars

fmuvars.bootstrap(__file__)

from dualcrane import ship as core_ship  # noqa: E402  (after the vendored-copy check)
from dualcrane.errors import DualCraneError  # noqa: E402

N_COMPONENTS = 3
#: (dof, FMI prefix, amplitude unit, what it is)
DOFS = (("surge", "m", "surge x_s (m)"), ("heave", "m", "heave z_s (m, positive down)"),
        ("pitch", "rad", "pitch theta_s (rad, positive bow up)"))
#: output name, unit, description
OUTPUTS = (
    ("x", "m", "surge: inertial x of the ship-frame origin (point 1)"),
    ("x_dot", "m/s", "surge velocity"),
    ("x_ddot", "m/s2", "surge acceleration"),
    ("z", "m", "heave: inertial z of the ship-frame origin, positive DOWN"),
    ("z_dot", "m/s", "heave velocity (positive down)"),
    ("z_ddot", "m/s2", "heave acceleration (positive down)"),
    ("theta", "rad", "pitch angle of the ship frame about +y (positive bow up)"),
    ("theta_dot", "rad/s", "pitch rate"),
    ("theta_ddot", "rad/s2", "pitch acceleration"),
)


class ShipMotion(fmuvars.FmuStateMixin, Fmi2Slave):
    """Ship motion: sums of sinusoids in surge, heave and pitch with a smooth ramp-in."""

    description = ("dualcrane ship motion: surge/heave/pitch sums of sinusoids with a quintic ramp-in "
                   "(inertial pose of the ship-frame origin, z down)")
    author = "dualcrane"
    STATE_ATTRS = ("_t", "_motion", "_state")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._motion = None  # built at exitInitializationMode
        self._state = None   # ShipState at self._t once initialized
        for dof, unit, what in DOFS:
            for k in range(1, N_COMPONENTS + 1):
                fmuvars.register(self, f"{dof}_amplitude_{k}", "parameter", "fixed", unit,
                                 f"amplitude A of sinusoid {k} of {what}; 0 = component unused", 0.0)
                fmuvars.register(self, f"{dof}_period_{k}", "parameter", "fixed", "s",
                                 f"period T of sinusoid {k} of the {dof} (> 0 when the amplitude is not 0)",
                                 10.0)
                fmuvars.register(self, f"{dof}_phase_{k}", "parameter", "fixed", "rad",
                                 f"phase of sinusoid {k} of the {dof}: A sin(2 pi t / T + phase)", 0.0)
        fmuvars.register(self, "ramp_time", "parameter", "fixed", "s",
                         "duration of the C2 quintic ramp-in of all components (0 = no ramp)", 5.0)
        for name, unit, desc in OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda n=name: self._output(n), depends_on=())

    # ---------------------------------------------------------------------------------
    def _components(self):
        comps = []
        for dof, _, _ in DOFS:
            for k in range(1, N_COMPONENTS + 1):
                a = getattr(self, f"{dof}_amplitude_{k}")
                if a == 0.0:
                    continue
                comps.append(core_ship.Sinusoid(dof, a, getattr(self, f"{dof}_period_{k}"),
                                                getattr(self, f"{dof}_phase_{k}")))
        return tuple(comps)

    def _output(self, name):
        state = self._state
        if state is None:  # initialization mode: the values at startTime for the current parameters
            try:
                state = core_ship.ShipMotion(self._components(), self.ramp_time).evaluate(self._t)
            except (DualCraneError, ValueError, TypeError):
                return math.nan  # reported by exitInitializationMode
        return getattr(state, name)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        t = self._t
        for dof, _, _ in DOFS:
            for k in range(1, N_COMPONENTS + 1):
                fmuvars.check_parameter(self, f"{dof}_amplitude_{k}", fmuvars.is_finite, "finite", time=t)
                if getattr(self, f"{dof}_amplitude_{k}") != 0.0:
                    fmuvars.check_parameter(self, f"{dof}_period_{k}", fmuvars.is_positive_finite,
                                            f"finite and > 0 (since {dof}_amplitude_{k} is not 0)", time=t)
                    fmuvars.check_parameter(self, f"{dof}_phase_{k}", fmuvars.is_finite, "finite", time=t)
        fmuvars.check_parameter(self, "ramp_time", lambda v: math.isfinite(v) and v >= 0.0, "finite and >= 0",
                                time=t)
        try:
            self._motion = core_ship.ShipMotion(self._components(), self.ramp_time)
            self._state = self._motion.evaluate(t)
        except DualCraneError as exc:
            fmuvars.fail(self, f"invalid ship motion parameters: {exc}", time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self._state = self._motion.evaluate(t)
        self._t = t
        return True
