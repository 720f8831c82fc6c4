"""FMU adapter: a passive "hold" controller with the interface of IKController.fmu, written
on ``dualcrane.fmu.controller.ControllerBase``.

Drop-in replacement for ``fmus/ik_controller`` in the ``ik_compensation`` system: the base
gives it exactly the IK controller's variables (names, causalities, variabilities, types,
units, value references), so a system switches controller by changing one component
``source`` (``resources/IKController.fmu`` -> ``resources/HoldController.fmu``; see
systems/README.md, "Swapping the controller").  Every rate command is 0, and so is every
command derivative the base takes of them: the cranes hold still, which is the
``open_loop`` system.  ``PASSIVE``: the inputs and the IK parameters are accepted and
ignored, nothing is refused; the diagnostic outputs are the measured payload pose
(``payload_*_ctrl``), the inertial hoist-fall angles of that pose (``rho_I1/2``, as the IK
reports them; NaN where undefined) and ``cond = 1`` (no matrix is inverted).
"""

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.fmu.controller import (  # noqa: E402  (after the vendored-copy check)
    DERIVATIVE_OUTPUTS, INPUT_TABLE, RATE_LIMIT_NAMES, RATE_TABLE, ControllerBase)

_IGNORED = " (accepted for the IKController interface, not used: the hold controller commands 0)"
#: inputs the hold does use (for its diagnostic outputs); every other input is accepted and ignored
_USED = {
    "x_s": "ship surge: inertial x of the ship-frame origin (point 1)",
    "z_s": "ship heave: inertial z of the ship-frame origin, positive DOWN",
    "theta_s": "ship pitch angle about +y (positive bow up)",
    "beta1": "luff angle of jib 1 above the deck (actuator position)",
    "beta2": "luff angle of jib 2 above the deck",
    "payload_x": "measured payload x8, inertial (reported as payload_x_ctrl)",
    "payload_z": "measured payload z8, inertial, positive down (reported as payload_z_ctrl)",
    "payload_theta": "measured payload angle theta_p (reported as payload_theta_ctrl)",
}
_RATE_TEXT = {
    "x_s_ddot": "ship surge acceleration", "z_s_ddot": "ship heave acceleration, positive down",
    "theta_s_ddot": "ship pitch acceleration", "beta1_dot": "luff rate of jib 1", "beta2_dot": "luff rate of jib 2",
    "Lh1_dot": "hoist cable 1 rate", "Lh2_dot": "hoist cable 2 rate",
    "payload_x_dot": "measured payload velocity x8'", "payload_z_dot": "measured payload velocity z8', positive down",
    "payload_theta_dot": "measured payload rotation rate theta_p'",
}
_INPUT_TEXT = {
    "x_s_dot": "ship surge velocity", "z_s_dot": "ship heave velocity (positive down)",
    "theta_s_dot": "ship pitch rate", "Lh1": "hoist cable 1 length", "Lh2": "hoist cable 2 length",
    "x8_dot_cmd": "operator-commanded inertial payload rate x8'",
    "z8_dot_cmd": "operator-commanded inertial payload rate z8' (positive down)",
}


class HoldController(ControllerBase):
    """Passive controller: zero actuator rate commands (the cranes hold still)."""

    description = ("dualcrane hold controller: the IKController interface with zero rate commands and zero "
                   "command derivatives (cranes hold still; inputs and IK parameters accepted and ignored)")
    PASSIVE = True
    COMMAND_INPUTS = ()  # constant commands: no direct feedthrough
    GEOMETRY_NOTES = {n: _IGNORED for n in ("mp", "Jp", "g")}
    DESCRIPTIONS = {
        **{n: _USED.get(n) or _INPUT_TEXT[n] + _IGNORED for n, *_ in INPUT_TABLE},
        **{n: _RATE_TEXT[n] + _IGNORED for n, *_ in RATE_TABLE},
        **{f"W_{i}{j}": f"weighting matrix entry W[{i},{j}]" + _IGNORED for i in range(1, 5) for j in range(1, 5)},
        **{n: f"IKController parameter {n}" + _IGNORED for n in ("W_scheme", "payload_sensing", "row3")},
        "predict_outputs": "IKController parameter predict_outputs" + _IGNORED + " (the outputs are constant)",
        "beta1_dot_cmd": "luff rate command of jib 1: always 0 (hold)",
        "beta2_dot_cmd": "luff rate command of jib 2: always 0 (hold)",
        "Lh1_dot_cmd": "hoist rate command of cable 1: always 0 (hold)",
        "Lh2_dot_cmd": "hoist rate command of cable 2: always 0 (hold)",
        "rho_I1": "inertial hoist-fall angle of cable 1 from the measured payload pose",
        "rho_I2": "inertial hoist-fall angle of cable 2 from the measured payload pose",
        "cond": "condition number: always 1 (the hold controller inverts no matrix)",
        "payload_x_ctrl": "payload x8 the controller saw: the measured input",
        "payload_z_ctrl": "payload z8 the controller saw (positive down)",
        "payload_theta_ctrl": "payload angle theta_p the controller saw",
        **{n: f"IKController parameter {n}, the drive's rate limit" + _IGNORED for n in RATE_LIMIT_NAMES},
        "compensation_factor": "factor the rate commands were scaled by for the rate limits: always 1 (hold)",
        **dict(zip(DERIVATIVE_OUTPUTS, (
            "time derivative of beta1_dot_cmd: always 0 (to the luff actuator's rate_command_dot)",
            "time derivative of beta2_dot_cmd: always 0",
            "time derivative of Lh1_dot_cmd: always 0 (to the hoist actuator's rate_command_dot)",
            "time derivative of Lh2_dot_cmd: always 0"))),
    }

    def commands(self, u):
        return 0.0, 0.0, 0.0, 0.0
