"""The controller base class: what every crane controller FMU of dualcrane shares.

A controller variant is a pythonfmu ``Fmi2Slave`` subclass of :class:`ControllerBase`
that overrides ONE method, ``commands(u) -> (beta1_dot, beta2_dot, Lh1_dot, Lh2_dot)``,
and declares its extra parameters in ``PARAMETERS`` (one :func:`parameter` call each)::

    from dualcrane.fmu import runtime as fmuvars
    fmuvars.bootstrap(__file__)
    from dualcrane.fmu.controller import ControllerBase, parameter

    class Damped(ControllerBase):
        "Pays cable out against the payload's vertical velocity."
        description = "luff still, hoists against the payload velocity"
        PARAMETERS = (parameter("c", 0.5, "1", "gain on payload_z_dot", tunable=True),)

        def commands(self, u):
            return 0.0, 0.0, -self.c * u.payload_z_dot, -self.c * u.payload_z_dot

The base owns everything else (fmus/README.md, "Controller variants"):

* **the interface** -- the variables of IKController.fmu and HoldController.fmu, in their
  order (same value references): the rig geometry parameters ds1 ... g, the IK's
  parameters W_11 ... W_44, W_scheme, payload_sensing, row3 (accepted by every variant, so
  that any parameter set of the ik component fits), the 15 inputs (ship pose and
  velocities, crane positions, measured payload pose, operator commands), the 10 outputs
  (4 rate commands, rho_I1, rho_I2, cond, the payload pose the controller used), the 10
  rate inputs, the 4 command derivatives and predict_outputs; then, with RATE_LIMITS, the
  rate limits and compensation_factor; then the variant's own
  ``PARAMETERS`` (after all of them: a variant keeps its parent's value references).
  Units (core/units) and a description for every variable; ``DESCRIPTIONS`` replaces a
  description, ``GEOMETRY_NOTES`` appends to a geometry parameter's.
* **caching keyed on every input and parameter** (and the reference pose and the
  initialization state): the outputs are recomputed when any of them changed since the
  last evaluation, whatever ``commands`` reads -- a rate input, a tunable parameter.
  ``commands`` must therefore be a function of ``u`` and of the parameters (``self.<name>``)
  only: no state of its own, no time (``u.t`` is for messages).
* **the command derivatives** ``*_ddot_cmd`` (for a first-order hold in the master): the
  base differentiates ``commands`` itself, by the central difference
  (commands(u(+eps)) - commands(u(-eps))) / 2 eps, eps = 1e-4 s, along the inputs' own
  rates (ship: x + tau x' + tau^2/2 x'', x' + tau x''; cranes and payload: p + tau p';
  "reference": the reference pose moved by x8_dot_cmd, z8_dot_cmd); error ~ eps^2 x'''/6.
* **ModelStructure**: the commands depend on ``COMMAND_INPUTS`` (default: all 25 inputs),
  the derivatives on all inputs (none if the commands depend on none); rho_I1/2 and the
  payload outputs on the pose inputs; ``DEPENDENCIES`` overrides an output's list.
* **payload_sensing** ("measured": ``u.pose`` = the payload inputs; "reference": the
  static equilibrium pose at initialization, moved by the operator commands each step)
  and **predict_outputs** (after doStep(t, h), an input not set again reads as its
  extrapolation to t + h: for Jacobi masters);
* **checks and errors**: geometry > 0 and finite, payload_sensing, each extra parameter's
  check at exitInitializationMode (fmi2Error naming it); a NaN input in doStep (fmi2Error
  naming it and the time); commands not computable (a DualCraneError, ValueError,
  ArithmeticError or LinAlgError from ``commands``): NaN outputs and one warning when read,
  fmi2Discard in doStep (so the master may repair a tunable parameter and retry); a
  tunable extra parameter that fails its check in doStep: fmi2Discard.
* **FMU state** (get/set/serialize): the base's own state plus the variant's ``STATE_ATTRS``.

Optional hooks for variants that need more (the shipped IK uses them): ``check_parameters(t)``
(more checks at exitInitializationMode, after the base's), ``initialize()`` (build what
``commands`` needs, once the parameters are final), ``u.diagnostics`` (``commands`` may
report ``rho_I1``, ``rho_I2``, ``cond`` there; missing ones are the base's: the hoist-fall
angles of ``u.pose``, cond = 1).  ``PASSIVE = True`` (the hold controller): no checks, no
reference pose, no prediction -- a controller that must never fail, whatever it is given.
``RATE_LIMITS`` (#15, a controller that knows its drives' limits; True by default, so that
every variant, the shipped IK and the hold have the same interface and an ik parameter set
with rate limits fits them all): tunable parameters rate_limit_beta1 ... rate_limit_Lh2
(0 = none, the default: the commands are then exactly ``commands(u)``, bit for bit) and the
output compensation_factor; the base scales the commands by one factor k <= 1 so that none
exceeds its limit (core.actuators.scale_to_rate_limits), derivatives included (the probes are
scaled each by its own k: the derivative is that of the scaled command).  ``RATE_LIMITS =
False`` drops the five variables (the variant's interface then differs from the IK's).
"""

from __future__ import annotations

import abc
import math
import operator

import numpy as np
from pythonfmu import Fmi2Slave

from dualcrane.core.actuators import scale_to_rate_limits
from dualcrane.core.configurator import configure
from dualcrane.core.errors import DualCraneError
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles
from dualcrane.core.motion.sinusoids import ShipState
from dualcrane.core.statics import equilibrium_pose
from dualcrane.fmu import runtime as fmuvars

__all__ = ["ControllerBase", "Inputs", "parameter", "INPUTS", "RATE_INPUTS", "ALL_INPUTS", "COMMANDS",
           "DIAGNOSTICS", "DERIVATIVE_OUTPUTS", "DERIVATIVE_EPS", "PREDICTION", "RATE_LIMIT_PARAMETERS",
           "RATE_LIMIT_NAMES", "NOT_COMPUTABLE"]

_C0 = configure(CraneGeometry(), 5.0, 0.0, 0.0)  # default inputs: Table 4 "+5 m", theta_p = 0, rho_I = 0

#: The 15 inputs of the rate map: (name, unit, description, start).
INPUT_TABLE = (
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
#: The 10 rate inputs (the derivative outputs and the prediction use them; a variant may read them).
RATE_TABLE = (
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
INPUTS = tuple(n for n, *_ in INPUT_TABLE)
RATE_INPUTS = tuple(n for n, *_ in RATE_TABLE)
ALL_INPUTS = INPUTS + RATE_INPUTS
_POSE = ("x_s", "z_s", "theta_s", "payload_x", "payload_z", "payload_theta")

#: The outputs: (name, unit, description).
COMMAND_TABLE = (
    ("beta1_dot_cmd", "rad/s", "luff rate command of jib 1"),
    ("beta2_dot_cmd", "rad/s", "luff rate command of jib 2"),
    ("Lh1_dot_cmd", "m/s", "hoist rate command of cable 1 (positive = pay out)"),
    ("Lh2_dot_cmd", "m/s", "hoist rate command of cable 2"),
)
DIAGNOSTIC_TABLE = (
    ("rho_I1", "rad", "inertial hoist-fall angle of cable 1 used by the controller"),
    ("rho_I2", "rad", "inertial hoist-fall angle of cable 2 used by the controller"),
    ("cond", "1", "condition number of the controller's map (1: it inverts no matrix)"),
    ("payload_x_ctrl", "m", "payload x8 the controller used: measured input or reference pose"),
    ("payload_z_ctrl", "m", "payload z8 the controller used (positive down)"),
    ("payload_theta_ctrl", "rad", "payload angle theta_p the controller used"),
)
DERIVATIVE_TABLE = (
    ("beta1_ddot_cmd", "rad/s2", "time derivative of beta1_dot_cmd along the inputs' rates (first-order hold: "
                                 "connect to the luff actuator's rate_command_dot)"),
    ("beta2_ddot_cmd", "rad/s2", "time derivative of beta2_dot_cmd along the inputs' rates"),
    ("Lh1_ddot_cmd", "m/s2", "time derivative of Lh1_dot_cmd along the inputs' rates (first-order hold: "
                             "connect to the hoist actuator's rate_command_dot)"),
    ("Lh2_ddot_cmd", "m/s2", "time derivative of Lh2_dot_cmd along the inputs' rates"),
)
COMMANDS = tuple(n for n, *_ in COMMAND_TABLE)
DIAGNOSTICS = tuple(n for n, *_ in DIAGNOSTIC_TABLE)
DERIVATIVE_OUTPUTS = tuple(n for n, *_ in DERIVATIVE_TABLE)
#: default direct dependencies of the diagnostic outputs (ModelStructure)
_DIAGNOSTIC_DEPENDENCIES = {
    "rho_I1": _POSE + ("beta1",), "rho_I2": _POSE + ("beta2",), "cond": (),
    "payload_x_ctrl": ("payload_x",), "payload_z_ctrl": ("payload_z",), "payload_theta_ctrl": ("payload_theta",),
}
W_NAMES = tuple(f"W_{i}{j}" for i in range(1, 5) for j in range(1, 5))
_IK_PARAMETER = " (an IKController parameter, accepted so that the IK's parameter sets fit; not used here)"

#: predict_outputs: how an input is extrapolated from the step start over h,
#: name -> ((input, coefficient of h), (input, coefficient of h^2)); absent = held.
PREDICTION = {
    **{p: ((f"{p}_dot", 1.0), (f"{p}_ddot", 0.5)) for p in ("x_s", "z_s", "theta_s")},
    **{f"{p}_dot": ((f"{p}_ddot", 1.0),) for p in ("x_s", "z_s", "theta_s")},
    **{p: ((f"{p}_dot", 1.0),) for p in ("beta1", "beta2", "Lh1", "Lh2", "payload_x", "payload_z",
                                          "payload_theta")},
}
#: Half-width (s) of the central difference of the command derivatives (the IK's
#: IKController.rates_and_derivatives uses the same).
DERIVATIVE_EPS = 1e-4
#: what `commands` may raise for inputs where it is not defined: NaN outputs (a warning),
#: fmi2Discard in doStep.  Anything else is a bug and fails the FMI call.
NOT_COMPUTABLE = (DualCraneError, ValueError, ArithmeticError, np.linalg.LinAlgError)


def parameter(name: str, start, unit: str | None, description: str, *, tunable: bool = False,
              kind: str | None = None, check=None, requirement: str | None = None) -> dict:
    """One extra parameter of a variant, for its ``PARAMETERS`` tuple.

    ``unit``: an SI unit of core/units ("1" for a number; None for Integer/Boolean/String).
    ``kind``: Real, Integer, Boolean or String; default from the start value (bool, str, an
    int without a unit: Integer; any number with a unit: Real).  ``tunable``:
    the master may change it between steps (it is in the cache key like every parameter).
    ``check``: a predicate on the value, checked at exitInitializationMode (fmi2Error naming
    the parameter) and, for a tunable one, at every doStep (fmi2Discard); default for a
    Real: finite.  ``requirement``: the words of the message ("finite and > 0")."""
    if kind is None:  # an int start with a unit is a Real (parameter("k", 1, "1", ...)), without one an Integer
        kind = {bool: "Boolean", str: "String"}.get(type(start)) or (
            "Integer" if type(start) is int and unit is None else "Real")
    if kind == "Real" and check is None:
        check, requirement = fmuvars.is_finite, requirement or "finite"
    return {"name": name, "start": float(start) if kind == "Real" else start, "unit": unit,
            "description": description, "tunable": bool(tunable), "kind": kind, "check": check,
            "requirement": requirement or "valid"}


#: ``RATE_LIMITS = True``: the drives' rate limits, each 0 = none (what the actuators'
#: rate_limit says), and the factor the base scales the commands by (issue #15).
RATE_LIMIT_PARAMETERS = tuple(
    parameter(f"rate_limit_{ch}", 0.0, unit, f"rate limit of the {what} drive ({unit}; 0 = none): the base scales "
                                             "all four rate commands by one factor k <= 1 so that none exceeds its "
                                             "limit (direction kept, core.actuators.scale_to_rate_limits); tunable",
              tunable=True, check=lambda v: math.isfinite(v) and v >= 0.0, requirement="finite and >= 0")
    for ch, unit, what in (("beta1", "rad/s", "luff 1"), ("beta2", "rad/s", "luff 2"), ("Lh1", "m/s", "hoist 1"),
                           ("Lh2", "m/s", "hoist 2")))
RATE_LIMIT_NAMES = tuple(spec["name"] for spec in RATE_LIMIT_PARAMETERS)


class Inputs:
    """The controller inputs at one instant, as ``commands`` sees them: one attribute per
    input (``u.x_s``, ``u.beta1_dot``, ...), plus

    * ``u.x8, u.z8, u.theta_p`` -- the payload pose the controller uses (the measured
      inputs, or the reference pose with payload_sensing = "reference"); ``u.pose`` the triple;
    * ``u.ship`` (a core ShipState), ``u.crane`` (beta1, beta2, Lh1, Lh2), ``u.crane_rates``;
    * ``u.t`` -- the time of these inputs (t, or t +- eps for the derivative probes): for
      messages only, the outputs are cached on the inputs, not on the time;
    * ``u.probe`` -- True while the base evaluates the derivative probes (skip expensive
      diagnostics then);
    * ``u.diagnostics`` -- a dict where ``commands`` may report ``rho_I1``, ``rho_I2``, ``cond``.
    """

    __slots__ = ALL_INPUTS + ("x8", "z8", "theta_p", "t", "probe", "diagnostics")

    def __init__(self, values, pose, t, probe=False):
        for name, value in zip(ALL_INPUTS, values):
            setattr(self, name, value)
        self.x8, self.z8, self.theta_p = pose
        self.t, self.probe, self.diagnostics = t, probe, {}

    @property
    def pose(self):
        return self.x8, self.z8, self.theta_p

    @property
    def ship(self) -> ShipState:
        return ShipState(x=self.x_s, x_dot=self.x_s_dot, x_ddot=self.x_s_ddot, z=self.z_s, z_dot=self.z_s_dot,
                         z_ddot=self.z_s_ddot, theta=self.theta_s, theta_dot=self.theta_s_dot,
                         theta_ddot=self.theta_s_ddot)

    @property
    def crane(self):
        return self.beta1, self.beta2, self.Lh1, self.Lh2

    @property
    def crane_rates(self):
        return self.beta1_dot, self.beta2_dot, self.Lh1_dot, self.Lh2_dot

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n in ALL_INPUTS}


def _at(values: tuple, pose, tau: float, sensing: str):
    """(inputs, payload pose) moved by tau along the inputs' own rates: the derivative
    probes, in the operation order of core.ik.IKController.rates_and_derivatives."""
    v = dict(zip(ALL_INPUTS, values))
    for p in ("x_s", "z_s", "theta_s"):
        x, xd, xdd = v[p], v[p + "_dot"], v[p + "_ddot"]
        v[p] = x + tau * (xd + 0.5 * tau * xdd)
        v[p + "_dot"] = xd + tau * xdd
    for p in ("beta1", "beta2", "Lh1", "Lh2", "payload_x", "payload_z", "payload_theta"):
        v[p] = v[p] + tau * v[p + "_dot"]
    if sensing == "reference":
        moved = (pose[0] + tau * v["x8_dot_cmd"], pose[1] + tau * v["z8_dot_cmd"], pose[2])
    else:
        moved = (v["payload_x"], v["payload_z"], v["payload_theta"])
    return tuple(v[n] for n in ALL_INPUTS), moved


class BatchedReals:
    """fmi2GetReal/fmi2SetReal of a pythonfmu slave without pythonfmu's per-variable type
    check (put it before ``Fmi2Slave`` in the bases): the Real getters and setters by value
    reference, collected once; a reference that is not a Real variable falls back to
    pythonfmu's loop, which raises its TypeError.  A master reads every output each step, so
    this loop runs for each of them (the Python-flavour speed of issue #11)."""

    _real_access = None

    def _reals(self):
        if self._real_access is None:
            from pythonfmu.variables import Real
            reals = {vr: v for vr, v in self.vars.items() if isinstance(v, Real)}
            self._real_access = ({vr: v.getter for vr, v in reals.items()},
                                 {vr: v.setter for vr, v in reals.items() if v.setter is not None})
        return self._real_access

    def get_real(self, vrs):
        getters = self._reals()[0]
        try:
            return [float(getters[vr]()) for vr in vrs]
        except KeyError:
            return super().get_real(vrs)

    def set_real(self, vrs, values):
        setters = self._reals()[1]
        try:
            for vr, value in zip(vrs, values):
                setters[vr](value)
        except KeyError:  # pythonfmu's loop sets the same values again and raises at the bad one
            return super().set_real(vrs, values)


class ControllerBase(BatchedReals, fmuvars.FmuStateMixin, Fmi2Slave):
    """A crane controller with the IKController interface; override :meth:`commands`.

    Class attributes a variant may set (all optional): ``description`` (the FMU's),
    ``PARAMETERS`` (extra parameters: :func:`parameter` specs), ``COMMAND_INPUTS`` (the
    inputs the commands depend on, for ModelStructure; default all 25), ``DEPENDENCIES``
    ({output: inputs}), ``DESCRIPTIONS`` ({variable: description}), ``GEOMETRY_NOTES``
    ({geometry parameter: text appended}), ``STATE_ATTRS`` (own attributes of the FMU
    state), ``PASSIVE``, ``RATE_LIMITS``.  See the module docstring and fmus/README.md."""

    description = "dualcrane controller on dualcrane.fmu.controller.ControllerBase"
    author = "dualcrane"
    PARAMETERS: tuple = ()
    COMMAND_INPUTS: tuple = ALL_INPUTS
    DEPENDENCIES: dict = {}
    DESCRIPTIONS: dict = {}
    GEOMETRY_NOTES: dict = {}
    STATE_ATTRS: tuple = ()
    PASSIVE = False
    RATE_LIMITS = True
    _BASE_STATE = ("_t", "_initialized", "_ref", "_fresh", "_u_step", "_h")
    #: bumped whenever what the outputs depend on may have changed: any public attribute set
    #: (every input and parameter, by the host or by a test: `__setattr__`), a doStep, a state
    #: restored (`_forget`).  The getters of one communication point then share one
    #: evaluation without rebuilding and comparing its key (`_evaluate`'s memo).
    _version = 0

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name[0] != "_":
            object.__setattr__(self, "_version", self._version + 1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._initialized = False  # exitInitializationMode succeeded
        self._ref = None            # reference pose [x8, z8, theta_p] ("reference", once initialized)
        self._fresh = set()         # inputs set since the last doStep (predict_outputs)
        self._u_step = None         # the inputs the last doStep started from (predict_outputs)
        self._h = 0.0               # its step size
        self._forget()
        self._key_getter = None     # operator.attrgetter of every input and parameter (built once)
        self._register_interface()

    # --- the interface ------------------------------------------------------------------
    def _describe(self, name: str, default: str) -> str:
        return self.DESCRIPTIONS.get(name, default)

    def _register_interface(self):
        reg, d = fmuvars.register, self._describe
        for name, unit, desc, start in fmuvars.geometry_parameters(self.GEOMETRY_NOTES):
            reg(self, name, "parameter", "fixed", unit, d(name, desc), start)
        for i in range(1, 5):
            for j in range(1, 5):
                name = f"W_{i}{j}"
                reg(self, name, "parameter", "tunable", "1",
                    d(name, f"weighting matrix entry W[{i},{j}]" + _IK_PARAMETER), 1.0 if i == j else 0.0)
        for name, start in (("W_scheme", "custom"), ("payload_sensing", "measured"), ("row3", "derived")):
            default = (_IK_PARAMETER.strip(" ()") if name != "payload_sensing" else
                       "'measured': the controller uses the payload inputs; 'reference': the equilibrium pose at "
                       "initialization moved by the commanded rates (no payload sensor)")
            reg(self, name, "parameter", "fixed", None, d(name, f"{name}: {default}"), start, kind="String")
        for name, unit, desc, start in INPUT_TABLE:
            reg(self, name, "input", "continuous", unit, d(name, desc), float(start),
                setter=lambda v, n=name: self._set_input(n, v))
        command_deps = tuple(self.COMMAND_INPUTS)
        k = 0
        for name, unit, desc in COMMAND_TABLE + DIAGNOSTIC_TABLE:
            deps = self.DEPENDENCIES.get(name, command_deps if name in COMMANDS else _DIAGNOSTIC_DEPENDENCIES[name])
            reg(self, name, "output", "continuous", unit, d(name, desc),
                getter=lambda k=k: self._evaluate()[0][k], depends_on=deps)
            k += 1
        for name, unit, desc, start in RATE_TABLE:
            reg(self, name, "input", "continuous", unit, d(name, desc), float(start),
                setter=lambda v, n=name: self._set_input(n, v))
        for k, (name, unit, desc) in enumerate(DERIVATIVE_TABLE):
            deps = self.DEPENDENCIES.get(name, ALL_INPUTS if command_deps else ())
            reg(self, name, "output", "continuous", unit, d(name, desc),
                getter=lambda k=k: self._evaluate_derivatives()[0][k], depends_on=deps)
        reg(self, "predict_outputs", "parameter", "fixed", None,
            d("predict_outputs", "false (default): the outputs are always the map of the inputs as last set; true: "
                                 "after doStep(t, h) every input not set again since is read as its extrapolation to "
                                 "t + h (positions by their rates, ship also by its accelerations), so that a Jacobi "
                                 "master reading the outputs right after the step gets the commands for t + h"),
            False, kind="Boolean")
        if self.RATE_LIMITS:  # the drives' limits and the factor they cost (#15), before the variant's own
            for spec in RATE_LIMIT_PARAMETERS:
                reg(self, spec["name"], "parameter", "tunable", spec["unit"], d(spec["name"], spec["description"]),
                    spec["start"])
            reg(self, "compensation_factor", "output", "continuous", "1",
                d("compensation_factor", "k in (0, 1]: the factor the rate commands were scaled by to respect the "
                                         "rate limits (1: none binds; 1 - k is the share of the compensation given "
                                         "up)"),
                getter=lambda: self._evaluate()[0][len(COMMANDS) + len(DIAGNOSTICS)], depends_on=command_deps)
        seen = set()
        for cls in reversed(type(self).__mro__):  # the parent's parameters first: their value references stay
            for spec in cls.__dict__.get("PARAMETERS", ()):
                if spec["name"] in seen:
                    continue
                seen.add(spec["name"])
                reg(self, spec["name"], "parameter", "tunable" if spec["tunable"] else "fixed", spec["unit"],
                    spec["description"], spec["start"], kind=spec["kind"])
        self._extra = ([*RATE_LIMIT_PARAMETERS] if self.RATE_LIMITS else []) + [
            s for cls in reversed(type(self).__mro__) for s in cls.__dict__.get("PARAMETERS", ())]

    # --- what a variant overrides ---------------------------------------------------------
    @abc.abstractmethod
    def commands(self, u: Inputs):
        """(beta1_dot, beta2_dot, Lh1_dot, Lh2_dot) for the inputs ``u`` (rad/s, m/s)."""
        raise NotImplementedError(f"{type(self).__name__} must override commands(u)")

    def check_parameters(self, t):
        """More parameter checks at exitInitializationMode (use fmuvars.check_parameter / fail)."""

    def initialize(self):
        """Called at exitInitializationMode after the checks: build what commands needs."""

    def crane_geometry(self) -> CraneGeometry:
        """The rig geometry of the parameters ds1 ... g."""
        return CraneGeometry(**{n: float(getattr(self, n)) for n, *_ in fmuvars.GEOMETRY_PARAMETERS})

    # --- inputs, caching --------------------------------------------------------------------
    def _set_input(self, name, value):
        d = self.__dict__  # a plain attribute: past __setattr__, the version bumped here
        d[name] = value
        d["_version"] = self._version + 1
        self._fresh.add(name)

    def _forget(self):
        self._version += 1
        self._memo = (-1, None)
        self._dmemo = (-1, None)
        self._ememo = (-1, None)
        self._cache = (None, None)
        self._dcache = (None, None)
        self._reported = None
        self._dreported = None

    def _actual_inputs(self):
        """All inputs (ALL_INPUTS order) as last set."""
        return tuple(float(getattr(self, n)) for n in ALL_INPUTS)

    def _effective(self):
        """All inputs at the current communication point: as last set, or -- with
        predict_outputs after a doStep -- an input not set since then extrapolated from the
        step's start values over the step (PREDICTION)."""
        if self._ememo[0] == self._version:  # outputs and derivatives read at one point
            return self._ememo[1]
        out = self._effective_now()
        self._ememo = (self._version, out)
        return out

    def _effective_now(self):
        actual = self._actual_inputs()
        if self.PASSIVE or self._u_step is None or len(self._fresh) == len(ALL_INPUTS):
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

    def _key(self, u):
        """Everything the outputs depend on: the inputs u, every parameter (the interface's
        and the variant's, whatever its kind), the reference pose, initialized or not."""
        if self._key_getter is None:
            meta = self.__dict__[fmuvars._META_ATTR]
            attrs = [m["attr"] for m in meta.values() if m["causality"] == "parameter" and m["attr"]]
            self._key_getter = operator.attrgetter(*attrs)
        return (u, self._key_getter(self), None if self._ref is None else tuple(self._ref), self._initialized)

    def _sensing(self):
        return "measured" if self.PASSIVE else self.payload_sensing

    def _pose(self, values):
        """The payload pose the controller uses for these inputs; raises (no equilibrium)."""
        if self._sensing() != "reference":
            v = dict(zip(ALL_INPUTS, values))
            return v["payload_x"], v["payload_z"], v["payload_theta"]
        if self._ref is None:  # before exitInitializationMode: the equilibrium of the inputs as set
            return tuple(self._initial_reference(self._actual_inputs()))
        return tuple(self._ref)

    def _initial_reference(self, values):
        v = dict(zip(ALL_INPUTS, values))
        return list(equilibrium_pose(self.crane_geometry(), (v["x_s"], v["z_s"], v["theta_s"]),
                                     v["beta1"], v["beta2"], v["Lh1"], v["Lh2"]))

    def _commands(self, u):
        """(the 4 rate commands, the rate-limit factor k): ``commands(u)``, scaled by k <= 1
        with RATE_LIMITS (k = 1 otherwise)."""
        cmd = self.commands(u)
        if len(cmd) != 4:
            raise TypeError(f"{type(self).__name__}.commands returned {len(cmd)} values, not the 4 rate commands")
        cmd = tuple(float(c) for c in cmd)
        if not self.RATE_LIMITS:
            return cmd, 1.0
        scaled, k = scale_to_rate_limits(cmd, [float(getattr(self, n)) for n in RATE_LIMIT_NAMES])
        return tuple(scaled), k

    def _default_rho(self, u):
        try:
            r1, r2, _, _ = hoist_fall_angles(self.crane_geometry(), (u.x_s, u.z_s, u.theta_s), u.beta1, u.beta2,
                                             *u.pose)
            return float(r1), float(r2)
        except Exception:  # noqa: BLE001 - a diagnostic only: an undefined geometry reads NaN
            return math.nan, math.nan

    def _compute(self, values):
        """The outputs (commands, DIAGNOSTICS, the rate-limit factor) for the inputs ``values``; raises."""
        u = Inputs(values, self._pose(values), self._t)
        cmd, k = self._commands(u)
        diag = u.diagnostics
        if "rho_I1" in diag and "rho_I2" in diag:
            rho = (float(diag["rho_I1"]), float(diag["rho_I2"]))
        else:
            rho = self._default_rho(u)
        return cmd + rho + (float(diag.get("cond", 1.0)),) + tuple(float(p) for p in u.pose) + (k,)

    def _compute_derivatives(self, values):
        """The 4 command derivatives: central difference of ``commands`` along the rates."""
        pose = self._pose(values)
        sensing = self._sensing()
        probes = []
        for tau in (DERIVATIVE_EPS, -DERIVATIVE_EPS):
            vals, moved = _at(values, pose, tau, sensing)
            probes.append(self._commands(Inputs(vals, moved, self._t + tau, probe=True))[0])
        (xp, xm), eps = probes, DERIVATIVE_EPS
        return tuple(float((a - b) / (2.0 * eps)) for a, b in zip(xp, xm))

    def _evaluate(self, values=None):
        """(outputs, error message or None) for the inputs (default: at the current
        communication point), recomputed only when an input, a parameter or the pose changed."""
        if values is None:  # the getters' call: one evaluation per version of the inputs
            version = self._version
            if self._memo[0] == version:
                return self._memo[1]
            out = self._evaluate(self._effective())
            self._memo = (version, out)
            return out
        key = self._key(values)
        if self._cache[0] != key:
            try:
                value = (self._compute(values), None)
            except NOT_COMPUTABLE as exc:
                value = ((math.nan,) * (len(COMMANDS) + len(DIAGNOSTICS) + 1), f"{type(exc).__name__}: {exc}")
                if self._reported != key:
                    self._reported = key
                    fmuvars.report(self, f"outputs not computable, they are NaN: {value[1]}", status="warning",
                                   time=self._t)
            self._cache = (key, value)
        return self._cache[1]

    def _evaluate_derivatives(self):
        """(derivative outputs, error message or None), cached like `_evaluate`; NaN
        whenever the outputs themselves are not computable."""
        version = self._version
        if self._dmemo[0] == version:
            return self._dmemo[1]
        values = self._effective()
        key = self._key(values)
        if self._dcache[0] != key:
            try:
                _, err = self._evaluate()  # the same effective inputs: the getters' memo, no second key
                if err is not None:
                    raise _NotComputable(err)
                value = (self._compute_derivatives(values), None)
            except (_NotComputable, *NOT_COMPUTABLE) as exc:
                text = str(exc) if isinstance(exc, _NotComputable) else f"{type(exc).__name__}: {exc}"
                value = ((math.nan,) * len(DERIVATIVE_OUTPUTS), text)
                if self._dreported != key:
                    self._dreported = key
                    fmuvars.report(self, f"derivative outputs not computable, they are NaN: {text}",
                                   status="warning", time=self._t)
            self._dcache = (key, value)
        self._dmemo = (version, self._dcache[1])
        return self._dcache[1]

    # --- FMI callbacks --------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        if self.PASSIVE:
            self._initialized = True
            self._forget()
            return
        t = self._t
        for name, *_ in fmuvars.GEOMETRY_PARAMETERS:
            fmuvars.check_parameter(self, name, fmuvars.is_positive_finite, "finite and > 0", time=t)
        self.check_parameters(t)
        fmuvars.check_parameter(self, "payload_sensing", lambda s: s in ("measured", "reference"),
                                "'measured' or 'reference'", time=t)
        for spec in self._extra:
            if spec["check"] is not None:
                fmuvars.check_parameter(self, spec["name"], spec["check"], spec["requirement"], time=t)
        values = self._actual_inputs()
        bad = [f"{n}={x!r}" for n, x in zip(ALL_INPUTS, values) if not math.isfinite(x)]
        if bad:
            fmuvars.fail(self, f"input(s) not finite at initialization: {', '.join(bad)}", time=t)
        self.initialize()
        ref = None
        if self.payload_sensing == "reference":
            try:
                ref = self._initial_reference(values)
            except DualCraneError as exc:
                fmuvars.fail(self, "payload_sensing = 'reference': no static equilibrium of the payload for the "
                                   "geometry " + ", ".join(f"{n}={getattr(self, n)!r}"
                                                           for n, *_ in fmuvars.GEOMETRY_PARAMETERS[:6])
                                   + f" and the initial crane inputs: {exc}", time=t)
        self._ref, self._initialized = ref, True
        self._forget()
        self._fresh, self._u_step = set(), None
        _, err = self._evaluate()
        if err is not None:
            self._ref, self._initialized = None, False
            self.uninitialize()
            fmuvars.fail(self, f"controller not defined for the initial inputs: {err}", time=t)

    def uninitialize(self):
        """Called when exitInitializationMode fails after ``initialize`` (undo it)."""

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        if self.PASSIVE:
            self._t = current_time + step_size
            return True
        values = self._actual_inputs()  # the values set before doStep(t, h) = the inputs at t
        if not math.isfinite(sum(values)):  # the check names them (it costs a dict of every variable)
            fmuvars.check_finite_inputs(self, ALL_INPUTS, time=current_time)  # NaN/inf: fmi2Error
        for spec in self._extra:
            if spec["tunable"] and spec["check"] is not None:
                value = getattr(self, spec["name"])
                try:
                    ok = bool(spec["check"](value))
                except Exception:  # noqa: BLE001
                    ok = False
                if not ok:
                    return fmuvars.discard(self, f"tunable parameter '{spec['name']}' = {value!r} is invalid: must "
                                                 f"be {spec['requirement']}; step not taken", time=current_time)
        # the map of the inputs at t: what the getters saw, unless a prediction was pending
        _, err = self._evaluate(None if self._u_step is None or self.PASSIVE else values)
        if err is not None:  # e.g. W tuned to a non-SPD matrix: the master may repair and retry
            return fmuvars.discard(self, f"{err}; step not taken", time=current_time)
        if self._ref is not None:  # the reference pose moves with the commanded rates (held over the step)
            self._ref[0] += self.x8_dot_cmd * step_size
            self._ref[1] += self.z8_dot_cmd * step_size
        if self.predict_outputs:
            self._u_step, self._h, self._fresh = values, float(step_size), set()
        self._t = current_time + step_size
        self._version += 1
        return True

    # --- FMU state ------------------------------------------------------------------------
    def fmu_get_state(self) -> dict:
        return {a: getattr(self, a) for a in self._BASE_STATE + tuple(self.STATE_ATTRS)}

    def fmu_set_state(self, state: dict) -> None:
        super().fmu_set_state(state)
        self._forget()


class _NotComputable(Exception):
    """The outputs are not computable, so neither are their derivatives (message as is)."""
