"""FMU adapter: the inverse-kinematic motion compensator (``dualcrane.core.ik.IKController``)
as an FMI 2.0 co-simulation slave.

Thin adapter (see README.md): the outputs are ``IKController.rates`` of the inputs as
they are *now*, and the derivative outputs ``*_ddot_cmd`` the time derivatives of those
rate commands along the inputs' own rates (``IKController.rates_and_derivatives``; for a
first-order hold of the commands in the master). They are recomputed lazily whenever an
output is read after an input or a W entry changed (a static map: direct feedthrough,
valid for Gauss-Seidel and Jacobi masters and in initialization mode). ``doStep(t, h)``
only checks that the map is defined for the inputs at t (error status otherwise), for
``payload_sensing = "reference"`` moves the reference pose by the commanded rates, and
for ``predict_outputs = true`` makes every input not set again since the step read as
its extrapolation to t + h (so a Jacobi master reads the commands for t + h).
"""

import math

import numpy as np
from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.core import ik as core_ik  # noqa: E402  (after the vendored-copy check)
from dualcrane.core.errors import DualCraneError, WeightingError  # noqa: E402
from dualcrane.core.geometry import CraneGeometry  # noqa: E402
from dualcrane.core.statics import equilibrium_pose  # noqa: E402
from dualcrane.core.configurator import configure  # noqa: E402
from dualcrane.core.motion.sinusoids import ShipState  # noqa: E402

_GEOM = CraneGeometry()
_C0 = configure(_GEOM, 5.0, 0.0, 0.0)  # default inputs: Table 4 "+5 m", theta_p = 0, rho_I = 0

GEOMETRY = fmuvars.geometry_parameters({
    "mp": " (force balance, Eq. IV.1)", "g": " (force balance, Eq. IV.1)",
    "Jp": ": not used by the controller; accepted so that one geometry parameter set fits plant and controller"})
INPUTS = (  # name, unit, description, start
    ("x_s", "m", "ship surge: inertial x of the ship-frame origin (point 1)", 0.0),
    ("z_s", "m", "ship heave: inertial z of the ship-frame origin, positive DOWN", 0.0),
    ("theta_s", "rad", "ship pitch angle about +y (positive bow up)", 0.0),
    ("x_s_dot", "m/s", "ship surge velocity", 0.0),
    ("z_s_dot", "m/s", "ship heave velocity (positive down)", 0.0),
    ("theta_s_dot", "rad/s", "ship pitch rate", 0.0),
    ("beta1", "rad", "luff angle of jib 1 above the deck (actuator position)", _C0.beta1),
    ("beta2", "rad", "luff angle of jib 2 above the deck", _C0.beta2),
    ("Lh1", "m", "hoist cable 1 length (actuator position)", _C0.Lh1),
    ("Lh2", "m", "hoist cable 2 length", _C0.Lh2),
    ("payload_x", "m", "measured payload x8, inertial (ignored when payload_sensing = 'reference')", _C0.x8),
    ("payload_z", "m", "measured payload z8, inertial, positive down (ignored for 'reference')", float(_C0.z8)),
    ("payload_theta", "rad", "measured payload angle theta_p (ignored for 'reference')", _C0.theta_p),
    ("x8_dot_cmd", "m/s", "operator-commanded inertial payload rate x8' (Eq. IV.10)", 0.0),
    ("z8_dot_cmd", "m/s", "operator-commanded inertial payload rate z8' (positive down)", 0.0),
)
NAMES = tuple(n for n, *_ in INPUTS)
_POSE = ("x_s", "z_s", "theta_s", "payload_x", "payload_z", "payload_theta")
OUTPUTS = (  # name, unit, description, direct dependencies
    ("beta1_dot_cmd", "rad/s", "luff rate command of jib 1 (Eq. IV.11)", NAMES),
    ("beta2_dot_cmd", "rad/s", "luff rate command of jib 2 (Eq. IV.11)", NAMES),
    ("Lh1_dot_cmd", "m/s", "hoist rate command of cable 1 (Eq. IV.11; positive = pay out)", NAMES),
    ("Lh2_dot_cmd", "m/s", "hoist rate command of cable 2 (Eq. IV.11)", NAMES),
    ("rho_I1", "rad", "inertial hoist-fall angle of cable 1 used by the controller", _POSE + ("beta1",)),
    ("rho_I2", "rad", "inertial hoist-fall angle of cable 2 used by the controller", _POSE + ("beta2",)),
    ("cond", "1", "2-norm condition number of A W^-1 A^T (Eq. IV.11); > 1e12 is treated as singular",
     _POSE + ("beta1", "beta2", "Lh1", "Lh2")),
    ("payload_x_ctrl", "m", "payload x8 the controller used: measured input or reference pose", ("payload_x",)),
    ("payload_z_ctrl", "m", "payload z8 the controller used (positive down)", ("payload_z",)),
    ("payload_theta_ctrl", "rad", "payload angle theta_p the controller used", ("payload_theta",)),
)
W_NAMES = tuple(f"W_{i}{j}" for i in range(1, 5) for j in range(1, 5))
#: Inputs used only by the derivative outputs and by the prediction: the rates of the
#: inputs above. Registered after all original variables (their value references stay).
RATE_INPUTS = (  # name, unit, description, start
    ("x_s_ddot", "m/s2", "ship surge acceleration (derivative outputs, prediction)", 0.0),
    ("z_s_ddot", "m/s2", "ship heave acceleration, positive down (derivative outputs, prediction)", 0.0),
    ("theta_s_ddot", "rad/s2", "ship pitch acceleration (derivative outputs, prediction)", 0.0),
    ("beta1_dot", "rad/s", "luff rate of jib 1, from the luff actuator (derivative outputs, prediction)", 0.0),
    ("beta2_dot", "rad/s", "luff rate of jib 2 (derivative outputs, prediction)", 0.0),
    ("Lh1_dot", "m/s", "hoist cable 1 rate, from the hoist actuator (derivative outputs, prediction)", 0.0),
    ("Lh2_dot", "m/s", "hoist cable 2 rate (derivative outputs, prediction)", 0.0),
    ("payload_x_dot", "m/s", "measured payload velocity x8', inertial (derivative outputs, prediction; "
                             "ignored for 'reference')", 0.0),
    ("payload_z_dot", "m/s", "measured payload velocity z8', inertial, positive down (ignored for "
                             "'reference')", 0.0),
    ("payload_theta_dot", "rad/s", "measured payload rotation rate theta_p' (ignored for 'reference')", 0.0),
)
RATE_NAMES = tuple(n for n, *_ in RATE_INPUTS)
ALL_INPUTS = NAMES + RATE_NAMES
DERIVATIVE_OUTPUTS = (  # name, unit, description; they depend directly on every input
    ("beta1_ddot_cmd", "rad/s2", "time derivative of beta1_dot_cmd along the inputs' rates (first-order hold: "
                                 "connect to the luff actuator's rate_command_dot)"),
    ("beta2_ddot_cmd", "rad/s2", "time derivative of beta2_dot_cmd along the inputs' rates"),
    ("Lh1_ddot_cmd", "m/s2", "time derivative of Lh1_dot_cmd along the inputs' rates (first-order hold: "
                             "connect to the hoist actuator's rate_command_dot)"),
    ("Lh2_ddot_cmd", "m/s2", "time derivative of Lh2_dot_cmd along the inputs' rates"),
)
#: predict_outputs: how an input is extrapolated from the step start over h,
#: name -> ((input, coefficient of h), (input, coefficient of h^2)); absent = held.
PREDICTION = {
    **{p: ((f"{p}_dot", 1.0), (f"{p}_ddot", 0.5)) for p in ("x_s", "z_s", "theta_s")},
    **{f"{p}_dot": ((f"{p}_ddot", 1.0),) for p in ("x_s", "z_s", "theta_s")},
    **{p: ((f"{p}_dot", 1.0),) for p in ("beta1", "beta2", "Lh1", "Lh2", "payload_x", "payload_z",
                                          "payload_theta")},
}
#: Half-width (s) of the central difference of IKController.rates_and_derivatives.
DERIVATIVE_EPS = 1e-4
SCHEMES = tuple(s for s in core_ik.SCHEMES if s != "dynamic_power")


class IKController(fmuvars.FmuStateMixin, Fmi2Slave):
    """Inverse-kinematic feedforward motion compensator with a tunable weighting matrix W."""

    description = ("dualcrane inverse-kinematic motion compensator (Chapter IV): weighted minimum-norm "
                   "actuator rate commands that keep the payload still in inertial space (z down)")
    author = "dualcrane"
    STATE_ATTRS = ("_t", "_ctrl", "_ref", "_fresh", "_u_step", "_h")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._ctrl = None   # IKController once initialized (W follows the W_ij parameters)
        self._ref = None    # reference pose [x8, z8, theta_p] once initialized ("reference")
        self._fresh = set()  # inputs set since the last doStep (predict_outputs)
        self._u_step = None  # the inputs the last doStep started from (predict_outputs)
        self._h = 0.0        # its step size
        self._cache = (None, None)
        self._dcache = (None, None)
        self._pre = (None, None)  # initialization-mode controller / reference pose cache
        self._reported = None
        self._dreported = None
        for name, unit, desc, start in GEOMETRY:
            fmuvars.register(self, name, "parameter", "fixed", unit, desc, start)
        for i in range(1, 5):
            for j in range(1, 5):
                fmuvars.register(self, f"W_{i}{j}", "parameter", "tunable", "1",
                                 f"weighting matrix entry W[{i},{j}] of Eq. IV.11 (rates ordered beta1', beta2', "
                                 "Lh1', Lh2'); tunable: may change between steps; W must stay symmetric "
                                 "positive definite", 1.0 if i == j else 0.0)
        fmuvars.register(self, "W_scheme", "parameter", "fixed", None,
                         "'custom' (default): W = W_11..W_44; or a Chapter V scheme that pre-fills W_11..W_44 "
                         f"at initialization: {', '.join(SCHEMES)}", "custom", kind="String")
        fmuvars.register(self, "payload_sensing", "parameter", "fixed", None,
                         "'measured': rho_I, theta_p from the payload inputs (Appendix D); 'reference': from the "
                         "equilibrium pose at initialization moved by the commanded rates (no payload sensor)",
                         "measured", kind="String")
        fmuvars.register(self, "row3", "parameter", "fixed", None,
                         "third row of A: 'derived' (true derivative of Eq. IV.1) or 'listing' (Appendix D "
                         "J55/J56, ERRATA)", "derived", kind="String")
        for name, unit, desc, start in INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start),
                             setter=lambda v, n=name: self._set_input(n, v))
        for k, (name, unit, desc, deps) in enumerate(OUTPUTS):
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda k=k: self._evaluate()[0][k], depends_on=deps)
        # --- added for the first-order hold and for Jacobi masters (after the original variables)
        for name, unit, desc, start in RATE_INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start),
                             setter=lambda v, n=name: self._set_input(n, v))
        for k, (name, unit, desc) in enumerate(DERIVATIVE_OUTPUTS):
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda k=k: self._evaluate_derivatives()[0][k], depends_on=ALL_INPUTS)
        fmuvars.register(self, "predict_outputs", "parameter", "fixed", None,
                         "false (default): the outputs are always the map of the inputs as last set; true: after "
                         "doStep(t, h) every input not set again since is read as its extrapolation to t + h "
                         "(positions by their rates, ship also by its accelerations), so that a Jacobi master "
                         "reading the outputs right after the step gets the commands for t + h", False,
                         kind="Boolean")

    # --- helpers -------------------------------------------------------------------------
    def _set_input(self, name, value):
        setattr(self, name, value)
        self._fresh.add(name)

    def _geom(self):
        return CraneGeometry(**{n: float(getattr(self, n)) for n, *_ in GEOMETRY})

    def _W(self):
        return np.array([float(getattr(self, n)) for n in W_NAMES]).reshape(4, 4)

    def _actual_inputs(self):
        """All inputs (ALL_INPUTS order) as last set."""
        return tuple(float(getattr(self, n)) for n in ALL_INPUTS)

    def _effective(self):
        """All inputs at the current communication point: as last set, or -- with
        predict_outputs after a doStep -- an input not set since then extrapolated from the
        step's start values over the step (PREDICTION)."""
        actual = self._actual_inputs()
        if self._u_step is None or len(self._fresh) == len(ALL_INPUTS):
            return actual
        u0, h = dict(zip(ALL_INPUTS, self._u_step)), self._h
        out = []
        for n, a in zip(ALL_INPUTS, actual):
            if n in self._fresh:
                out.append(a)
                continue
            v = u0[n]
            for power, (src, coef) in enumerate(PREDICTION.get(n, ()), start=1):
                v += coef * h ** power * u0[src]
            out.append(v)
        return tuple(out)

    def _inputs(self):
        """The 15 inputs of the rate map (NAMES order) at the current communication point."""
        return self._effective()[:len(NAMES)]

    @staticmethod
    def _w_text(exc):
        return (f"parameters W_11..W_44 do not form a symmetric positive definite matrix: {exc} "
                "(W[i,j] here counts from 0: W[0,1] is W_12)")

    def _new_controller(self, geom, W):
        return core_ik.IKController(geom, W, payload_sensing=self.payload_sensing, row3=self.row3)

    def _initial_reference(self, geom, u):
        v = dict(zip(NAMES, u))
        return list(equilibrium_pose(geom, (v["x_s"], v["z_s"], v["theta_s"]),
                                     v["beta1"], v["beta2"], v["Lh1"], v["Lh2"]))

    def _scheme_W(self, geom):
        return core_ik.weighting_matrix(self.W_scheme, geom)

    def _pre_initialization(self):
        """Controller and reference pose for the current parameters and inputs before
        exitInitializationMode (so that outputs can be read in initialization mode)."""
        u = self._actual_inputs()[:len(NAMES)]
        key = (tuple(getattr(self, n) for n, *_ in GEOMETRY), tuple(getattr(self, n) for n in W_NAMES),
               self.W_scheme, self.payload_sensing, self.row3,
               u if self.payload_sensing == "reference" else None)
        if self._pre[0] != key:
            geom = self._geom()
            W = self._W() if self.W_scheme == "custom" else self._scheme_W(geom)
            ctrl = self._new_controller(geom, W)
            ref = self._initial_reference(geom, u) if self.payload_sensing == "reference" else None
            self._pre = (key, (ctrl, ref))
        return self._pre[1]

    def _controller(self):
        """(IKController, reference pose or None) for the current parameters; raises."""
        if self._ctrl is None:
            return self._pre_initialization()
        ctrl = self._ctrl
        W = self._W()
        if not np.array_equal(W, ctrl.W):  # a tunable W entry changed: re-check SPD
            try:
                ctrl.set_weighting(W)
            except WeightingError as exc:
                raise WeightingError(self._w_text(exc)) from None
        return ctrl, self._ref

    @staticmethod
    def _ship(v):
        return ShipState(x=v["x_s"], x_dot=v["x_s_dot"], x_ddot=v["x_s_ddot"], z=v["z_s"], z_dot=v["z_s_dot"],
                         z_ddot=v["z_s_ddot"], theta=v["theta_s"], theta_dot=v["theta_s_dot"],
                         theta_ddot=v["theta_s_ddot"])

    @staticmethod
    def _pose(ctrl, ref, v):
        if ctrl.payload_sensing == "reference":
            return tuple(ref)
        return v["payload_x"], v["payload_z"], v["payload_theta"]

    def _compute(self, u):
        """Outputs tuple (OUTPUTS order) for the inputs u (ALL_INPUTS order), or raise
        DualCraneError / ValueError."""
        ctrl, ref = self._controller()
        v = dict(zip(ALL_INPUTS, u))
        pose = self._pose(ctrl, ref, v)
        x, rho1, rho2, cond = ctrl.rates(self._t, self._ship(v), (v["beta1"], v["beta2"], v["Lh1"], v["Lh2"]),
                                         pose, v["x8_dot_cmd"], v["z8_dot_cmd"], exact_cond=True)
        return tuple(float(c) for c in x) + (rho1, rho2, cond) + tuple(float(p) for p in pose)

    def _compute_derivatives(self, u):
        """The four command derivatives for the inputs u (ALL_INPUTS order); raises."""
        ctrl, ref = self._controller()
        v = dict(zip(ALL_INPUTS, u))
        _, xd, _, _, _ = ctrl.rates_and_derivatives(
            self._t, self._ship(v), (v["beta1"], v["beta2"], v["Lh1"], v["Lh2"]),
            (v["beta1_dot"], v["beta2_dot"], v["Lh1_dot"], v["Lh2_dot"]), self._pose(ctrl, ref, v),
            (v["payload_x_dot"], v["payload_z_dot"], v["payload_theta_dot"]), v["x8_dot_cmd"], v["z8_dot_cmd"],
            eps=DERIVATIVE_EPS)
        return tuple(float(d) for d in xd)

    def _key(self, u):
        return (u, tuple(getattr(self, n) for n in W_NAMES), None if self._ref is None else tuple(self._ref),
                self._ctrl is None, tuple(getattr(self, n) for n, *_ in GEOMETRY), self.W_scheme,
                self.payload_sensing, self.row3)

    def _evaluate(self, u=None):
        """(outputs, error message or None) for the inputs u (default: at the current
        communication point), recomputed only when inputs/W/pose changed."""
        u = self._effective() if u is None else u
        key = self._key(u[:len(NAMES)])
        if self._cache[0] != key:
            try:
                value = (self._compute(u), None)
            except (DualCraneError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                value = ((math.nan,) * len(OUTPUTS), f"{type(exc).__name__}: {exc}")
                if self._reported != key:
                    self._reported = key
                    fmuvars.report(self, f"outputs not computable, they are NaN: {value[1]}", status="warning",
                                   time=self._t)
            self._cache = (key, value)
        return self._cache[1]

    def _evaluate_derivatives(self):
        """(derivative outputs, error message or None), cached like `_evaluate`."""
        u = self._effective()
        key = self._key(u)
        if self._dcache[0] != key:
            try:
                value = (self._compute_derivatives(u), None)
            except (DualCraneError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                value = ((math.nan,) * len(DERIVATIVE_OUTPUTS), f"{type(exc).__name__}: {exc}")
                if self._dreported != key:
                    self._dreported = key
                    fmuvars.report(self, f"derivative outputs not computable, they are NaN: {value[1]}",
                                   status="warning", time=self._t)
            self._dcache = (key, value)
        return self._dcache[1]

    # --- FMI callbacks -------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        t = self._t
        for name, *_ in GEOMETRY:
            fmuvars.check_parameter(self, name, fmuvars.is_positive_finite, "finite and > 0", time=t)
        for name in W_NAMES:
            fmuvars.check_parameter(self, name, fmuvars.is_finite, "finite", time=t)
        fmuvars.check_parameter(self, "W_scheme", lambda s: s == "custom" or s in SCHEMES,
                                f"'custom' or one of {', '.join(SCHEMES)} ('dynamic_power' needs torques and "
                                "tensions the FMU does not have, and is unstable: Figure 90)", time=t)
        fmuvars.check_parameter(self, "payload_sensing", lambda s: s in ("measured", "reference"),
                                "'measured' or 'reference'", time=t)
        fmuvars.check_parameter(self, "row3", lambda s: s in ("derived", "listing"), "'derived' or 'listing'",
                                time=t)
        u = self._actual_inputs()
        bad = [f"{n}={x!r}" for n, x in zip(ALL_INPUTS, u) if not math.isfinite(x)]
        if bad:
            fmuvars.fail(self, f"input(s) not finite at initialization: {', '.join(bad)}", time=t)
        geom = self._geom()
        if self.W_scheme != "custom":  # the scheme pre-fills W_11..W_44 (they stay tunable)
            for name, value in zip(W_NAMES, self._scheme_W(geom).ravel()):
                setattr(self, name, float(value))
        try:
            ctrl = self._new_controller(geom, self._W())
        except WeightingError as exc:
            fmuvars.fail(self, self._w_text(exc), time=t)
        except DualCraneError as exc:
            fmuvars.fail(self, str(exc), time=t)
        ref = None
        if self.payload_sensing == "reference":
            try:
                ref = self._initial_reference(geom, u[:len(NAMES)])
            except DualCraneError as exc:
                fmuvars.fail(self, "payload_sensing = 'reference': no static equilibrium of the payload for the "
                                   "geometry " + ", ".join(f"{n}={getattr(self, n)!r}" for n, *_ in GEOMETRY[:6])
                                   + f" and the initial crane inputs: {exc}", time=t)
        self._ctrl, self._ref = ctrl, ref
        self._cache = self._dcache = (None, None)
        self._fresh, self._u_step = set(), None
        _, err = self._evaluate()
        if err is not None:
            self._ctrl = self._ref = None
            fmuvars.fail(self, f"controller not defined for the initial inputs: {err}", time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        u = self._actual_inputs()  # the values set before doStep(t, h) = the inputs at t
        fmuvars.check_finite_inputs(self, ALL_INPUTS, time=current_time)  # NaN/inf: fmi2Error
        _, err = self._evaluate(u)  # the map of the inputs at t
        if err is not None:  # e.g. W tuned to a non-SPD matrix: the master may repair and retry
            return fmuvars.discard(self, f"{err}; step not taken", time=current_time)
        if self._ref is not None:  # reference pose moves with the commanded rates (held over the step)
            self._ref[0] += self.x8_dot_cmd * step_size
            self._ref[1] += self.z8_dot_cmd * step_size
        if self.predict_outputs:
            self._u_step, self._h, self._fresh = u, float(step_size), set()
        self._t = current_time + step_size
        return True

    def fmu_set_state(self, state):
        super().fmu_set_state(state)
        self._cache = self._dcache = (None, None)
        self._pre = (None, None)
