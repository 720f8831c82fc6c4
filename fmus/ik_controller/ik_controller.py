"""FMU adapter: the inverse-kinematic motion compensator (``dualcrane.core.ik.IKController``)
as an FMI 2.0 co-simulation slave, written on ``dualcrane.fmu.controller.ControllerBase``.

Thin adapter (see README.md): ``commands`` is ``IKController.rates`` of the inputs; the
base does the rest -- the interface, the cache (every input and parameter), the command
derivatives ``*_ddot_cmd`` (its central difference along the inputs' rates is, operation
for operation, ``IKController.rates_and_derivatives``), payload_sensing = "reference",
predict_outputs, the checks and the FMU state, and the drives' rate limits (RATE_LIMITS, issue 15:
rate_limit_beta1..Lh2, 0 = none, the commands and the derivative probes scaled by one factor
k each, output compensation_factor = k; the native twin does the same in ik_core.c).  What the IK adds: the weighting matrix
W_11..W_44 (tunable: a changed W is re-checked when next used), W_scheme, row3, and the
exact condition number ``cond`` as a diagnostic output.
"""

import operator

import numpy as np

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.core import ik as core_ik  # noqa: E402  (after the vendored-copy check)
from dualcrane.core.errors import DualCraneError, WeightingError  # noqa: E402
from dualcrane.fmu.controller import INPUTS, W_NAMES, ControllerBase  # noqa: E402

SCHEMES = tuple(s for s in core_ik.SCHEMES if s != "dynamic_power")
_POSE = ("x_s", "z_s", "theta_s", "payload_x", "payload_z", "payload_theta")


class IKController(ControllerBase):
    """Inverse-kinematic feedforward motion compensator with a tunable weighting matrix W."""

    description = ("dualcrane inverse-kinematic motion compensator (Chapter IV): weighted minimum-norm "
                   "actuator rate commands that keep the payload still in inertial space (z down)")
    STATE_ATTRS = ("_ctrl",)
    #: the rate commands depend on the 15 inputs of the map (the rate inputs only feed the derivatives)
    COMMAND_INPUTS = INPUTS
    DEPENDENCIES = {"cond": _POSE + ("beta1", "beta2", "Lh1", "Lh2")}
    GEOMETRY_NOTES = {
        "mp": " (force balance, Eq. IV.1)", "g": " (force balance, Eq. IV.1)",
        "Jp": ": not used by the controller; accepted so that one geometry parameter set fits plant and controller"}
    DESCRIPTIONS = {
        **{f"W_{i}{j}": (f"weighting matrix entry W[{i},{j}] of Eq. IV.11 (rates ordered beta1', beta2', Lh1', "
                         "Lh2'); tunable: may change between steps; W must stay symmetric positive definite")
           for i in range(1, 5) for j in range(1, 5)},
        "W_scheme": ("'custom' (default): W = W_11..W_44; or a Chapter V scheme that pre-fills W_11..W_44 "
                     f"at initialization: {', '.join(SCHEMES)}"),
        "payload_sensing": ("'measured': rho_I, theta_p from the payload inputs (Appendix D); 'reference': from the "
                            "equilibrium pose at initialization moved by the commanded rates (no payload sensor)"),
        "row3": ("third row of A: 'derived' (true derivative of Eq. IV.1, the default) or 'listing' (Appendix D "
                 "J55/J56, docs/errata.md#e13)"),
        "beta1_dot_cmd": "luff rate command of jib 1 (Eq. IV.11)",
        "beta2_dot_cmd": "luff rate command of jib 2 (Eq. IV.11)",
        "Lh1_dot_cmd": "hoist rate command of cable 1 (Eq. IV.11; positive = pay out)",
        "Lh2_dot_cmd": "hoist rate command of cable 2 (Eq. IV.11)",
        "cond": "2-norm condition number of A W^-1 A^T (Eq. IV.11); > 1e12 is treated as singular",
    }

    def __init__(self, **kwargs):
        self._ctrl = None         # core IKController once initialized (W follows the W_ij parameters)
        self._pre = (None, None)  # the controller for outputs read before exitInitializationMode
        self._w_getter = operator.attrgetter(*W_NAMES)
        self._w_seen = None       # the W_ij values _ctrl was last checked against
        super().__init__(**kwargs)

    # --- the controller -------------------------------------------------------------------
    def _W(self):
        return np.array([float(getattr(self, n)) for n in W_NAMES]).reshape(4, 4)

    @staticmethod
    def _w_text(exc):
        return (f"parameters W_11..W_44 do not form a symmetric positive definite matrix: {exc} "
                "(W[i,j] here counts from 0: W[0,1] is W_12)")

    def _new_controller(self, geom, W):
        return core_ik.IKController(geom, W, payload_sensing=self.payload_sensing, row3=self.row3)

    def _controller(self):
        """The core IKController for the current parameters; raises."""
        if self._ctrl is None:  # outputs read in initialization mode: one for the parameters as set
            key = (tuple(getattr(self, n) for n, *_ in fmuvars.GEOMETRY_PARAMETERS),
                   tuple(getattr(self, n) for n in W_NAMES), self.W_scheme, self.payload_sensing, self.row3)
            if self._pre[0] != key:
                geom = self.crane_geometry()
                W = self._W() if self.W_scheme == "custom" else core_ik.weighting_matrix(self.W_scheme, geom)
                self._pre = (key, self._new_controller(geom, W))
            return self._pre[1]
        ctrl = self._ctrl
        w = self._w_getter(self)  # the 16 entries as set: one C call, no 4x4 array per call
        if w != self._w_seen:  # a tunable W entry was set: re-check SPD if it changed
            W = np.array([float(v) for v in w]).reshape(4, 4)
            if not np.array_equal(W, ctrl.W):
                try:
                    ctrl.set_weighting(W)
                except WeightingError as exc:
                    raise WeightingError(self._w_text(exc)) from None
            self._w_seen = w
        return ctrl

    def commands(self, u):
        # exact cond for the output; the derivative probes only need the singularity screen
        x, rho1, rho2, cond = self._controller().rates(u.t, u.ship, u.crane, u.pose, u.x8_dot_cmd, u.z8_dot_cmd,
                                                       exact_cond=not u.probe)
        u.diagnostics.update(rho_I1=rho1, rho_I2=rho2, cond=cond)
        return x

    # --- the base's hooks -----------------------------------------------------------------
    def check_parameters(self, t):
        for name in W_NAMES:
            fmuvars.check_parameter(self, name, fmuvars.is_finite, "finite", time=t)
        fmuvars.check_parameter(self, "W_scheme", lambda s: s == "custom" or s in SCHEMES,
                                f"'custom' or one of {', '.join(SCHEMES)} ('dynamic_power' needs torques and "
                                "tensions the FMU does not have, and is unstable: Figure 90)", time=t)
        fmuvars.check_parameter(self, "row3", lambda s: s in ("derived", "listing"), "'derived' or 'listing'",
                                time=t)

    def initialize(self):
        geom = self.crane_geometry()
        if self.W_scheme != "custom":  # the scheme pre-fills W_11..W_44 (they stay tunable)
            for name, value in zip(W_NAMES, core_ik.weighting_matrix(self.W_scheme, geom).ravel()):
                setattr(self, name, float(value))
        self._w_seen = None
        try:
            self._ctrl = self._new_controller(geom, self._W())
        except WeightingError as exc:
            fmuvars.fail(self, self._w_text(exc), time=self._t)
        except DualCraneError as exc:
            fmuvars.fail(self, str(exc), time=self._t)

    def uninitialize(self):
        self._ctrl = None
        self._w_seen = None

    def fmu_set_state(self, state):
        super().fmu_set_state(state)
        self._pre = (None, None)
        self._w_seen = None
