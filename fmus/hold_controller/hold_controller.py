"""FMU adapter: a passive "hold" controller with the interface of IKController.fmu.

Drop-in replacement for ``fmus/ik_controller`` in the ``ik_compensation`` system: it has
exactly the IK controller's variables (names, causalities, variabilities, types, units),
so a system switches controller by changing one component ``source``
(``resources/IKController.fmu`` -> ``resources/HoldController.fmu``; see
systems/README.md, "Swapping the controller").  Every rate command and every command
derivative is 0: the cranes hold still, which is the ``open_loop`` system.  The inputs and
the IK parameters are accepted and ignored; the diagnostic outputs are the measured
payload pose (``payload_*_ctrl``), the inertial hoist-fall angles of that pose
(``rho_I1/2``, as the IK reports them) and ``cond = 1`` (no matrix is inverted).
"""

import math

from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.core.configurator import configure  # noqa: E402
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles  # noqa: E402

_GEOM = CraneGeometry()
_C0 = configure(_GEOM, 5.0, 0.0, 0.0)  # the IK controller's default inputs

_IGNORED = " (accepted for the IKController interface, not used: the hold controller commands 0)"
GEOMETRY = fmuvars.geometry_parameters({n: _IGNORED for n in ("mp", "Jp", "g")})
INPUTS = (  # name, unit, description, start: the IKController's inputs, same order
    ("x_s", "m", "ship surge: inertial x of the ship-frame origin (point 1)", 0.0),
    ("z_s", "m", "ship heave: inertial z of the ship-frame origin, positive DOWN", 0.0),
    ("theta_s", "rad", "ship pitch angle about +y (positive bow up)", 0.0),
    ("x_s_dot", "m/s", "ship surge velocity" + _IGNORED, 0.0),
    ("z_s_dot", "m/s", "ship heave velocity (positive down)" + _IGNORED, 0.0),
    ("theta_s_dot", "rad/s", "ship pitch rate" + _IGNORED, 0.0),
    ("beta1", "rad", "luff angle of jib 1 above the deck (actuator position)", _C0.beta1),
    ("beta2", "rad", "luff angle of jib 2 above the deck", _C0.beta2),
    ("Lh1", "m", "hoist cable 1 length" + _IGNORED, _C0.Lh1),
    ("Lh2", "m", "hoist cable 2 length" + _IGNORED, _C0.Lh2),
    ("payload_x", "m", "measured payload x8, inertial (reported as payload_x_ctrl)", _C0.x8),
    ("payload_z", "m", "measured payload z8, inertial, positive down (reported as payload_z_ctrl)", float(_C0.z8)),
    ("payload_theta", "rad", "measured payload angle theta_p (reported as payload_theta_ctrl)", _C0.theta_p),
    ("x8_dot_cmd", "m/s", "operator-commanded inertial payload rate x8'" + _IGNORED, 0.0),
    ("z8_dot_cmd", "m/s", "operator-commanded inertial payload rate z8' (positive down)" + _IGNORED, 0.0),
)
RATE_INPUTS = (
    ("x_s_ddot", "m/s2", "ship surge acceleration" + _IGNORED, 0.0),
    ("z_s_ddot", "m/s2", "ship heave acceleration, positive down" + _IGNORED, 0.0),
    ("theta_s_ddot", "rad/s2", "ship pitch acceleration" + _IGNORED, 0.0),
    ("beta1_dot", "rad/s", "luff rate of jib 1" + _IGNORED, 0.0),
    ("beta2_dot", "rad/s", "luff rate of jib 2" + _IGNORED, 0.0),
    ("Lh1_dot", "m/s", "hoist cable 1 rate" + _IGNORED, 0.0),
    ("Lh2_dot", "m/s", "hoist cable 2 rate" + _IGNORED, 0.0),
    ("payload_x_dot", "m/s", "measured payload velocity x8'" + _IGNORED, 0.0),
    ("payload_z_dot", "m/s", "measured payload velocity z8', positive down" + _IGNORED, 0.0),
    ("payload_theta_dot", "rad/s", "measured payload rotation rate theta_p'" + _IGNORED, 0.0),
)
_POSE = ("x_s", "z_s", "theta_s", "payload_x", "payload_z", "payload_theta")
COMMANDS = (
    ("beta1_dot_cmd", "rad/s", "luff rate command of jib 1: always 0 (hold)"),
    ("beta2_dot_cmd", "rad/s", "luff rate command of jib 2: always 0 (hold)"),
    ("Lh1_dot_cmd", "m/s", "hoist rate command of cable 1: always 0 (hold)"),
    ("Lh2_dot_cmd", "m/s", "hoist rate command of cable 2: always 0 (hold)"),
)
DIAGNOSTICS = (  # name, unit, description, dependencies
    ("rho_I1", "rad", "inertial hoist-fall angle of cable 1 from the measured payload pose", _POSE + ("beta1",)),
    ("rho_I2", "rad", "inertial hoist-fall angle of cable 2 from the measured payload pose", _POSE + ("beta2",)),
    ("cond", "1", "condition number: always 1 (the hold controller inverts no matrix)", ()),
    ("payload_x_ctrl", "m", "payload x8 the controller saw: the measured input", ("payload_x",)),
    ("payload_z_ctrl", "m", "payload z8 the controller saw (positive down)", ("payload_z",)),
    ("payload_theta_ctrl", "rad", "payload angle theta_p the controller saw", ("payload_theta",)),
)
DERIVATIVE_OUTPUTS = (
    ("beta1_ddot_cmd", "rad/s2", "time derivative of beta1_dot_cmd: always 0 (to the luff actuator's rate_command_dot)"),
    ("beta2_ddot_cmd", "rad/s2", "time derivative of beta2_dot_cmd: always 0"),
    ("Lh1_ddot_cmd", "m/s2", "time derivative of Lh1_dot_cmd: always 0 (to the hoist actuator's rate_command_dot)"),
    ("Lh2_ddot_cmd", "m/s2", "time derivative of Lh2_dot_cmd: always 0"),
)


class HoldController(fmuvars.FmuStateMixin, Fmi2Slave):
    """Passive controller: zero actuator rate commands (the cranes hold still)."""

    description = ("dualcrane hold controller: the IKController interface with zero rate commands and zero "
                   "command derivatives (cranes hold still; inputs and IK parameters accepted and ignored)")
    author = "dualcrane"
    STATE_ATTRS = ("_t",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        for name, unit, desc, start in GEOMETRY:
            fmuvars.register(self, name, "parameter", "fixed", unit, desc, start)
        for i in range(1, 5):
            for j in range(1, 5):
                fmuvars.register(self, f"W_{i}{j}", "parameter", "tunable", "1",
                                 f"weighting matrix entry W[{i},{j}]" + _IGNORED, 1.0 if i == j else 0.0)
        for name, start in (("W_scheme", "custom"), ("payload_sensing", "measured"), ("row3", "derived")):
            fmuvars.register(self, name, "parameter", "fixed", None, f"IKController parameter {name}" + _IGNORED,
                             start, kind="String")
        for name, unit, desc, start in INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start))
        for name, unit, desc in COMMANDS:
            fmuvars.register(self, name, "output", "continuous", unit, desc, getter=lambda: 0.0, depends_on=())
        for k, (name, unit, desc, deps) in enumerate(DIAGNOSTICS):
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda k=k: self._diagnostics()[k], depends_on=deps)
        for name, unit, desc, start in RATE_INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start))
        for name, unit, desc in DERIVATIVE_OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc, getter=lambda: 0.0, depends_on=())
        fmuvars.register(self, "predict_outputs", "parameter", "fixed", None,
                         "IKController parameter predict_outputs" + _IGNORED + " (the outputs are constant)",
                         False, kind="Boolean")

    def _geom(self):
        return CraneGeometry(**{n: float(getattr(self, n)) for n, *_ in GEOMETRY})

    def _diagnostics(self):
        px, pz, pt = float(self.payload_x), float(self.payload_z), float(self.payload_theta)
        try:
            r1, r2, _, _ = hoist_fall_angles(self._geom(), (float(self.x_s), float(self.z_s), float(self.theta_s)),
                                             float(self.beta1), float(self.beta2), px, pz, pt)
        except Exception:  # noqa: BLE001 - a diagnostic only: undefined geometry reads NaN
            r1 = r2 = math.nan
        return float(r1), float(r2), 1.0, px, pz, pt

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        self._t = current_time + step_size
        return True
