"""FMU adapter: the inverse-kinematic motion compensator (``dualcrane.ik.IKController``)
as an FMI 2.0 co-simulation slave.

Thin adapter (see README.md): the outputs are ``IKController.rates`` of the inputs as
they are *now*; they are recomputed lazily whenever an output is read after an input or
a W entry changed (a static map: direct feedthrough, valid for Gauss-Seidel and Jacobi
masters and in initialization mode). ``doStep(t, h)`` only checks that the map is
defined for the inputs at t (error status otherwise) and, for
``payload_sensing = "reference"``, moves the reference pose by the commanded rates.
"""

import math

import numpy as np
from pythonfmu import Fmi2Slave

from dualcrane import fmuvars

fmuvars.bootstrap(__file__)

from dualcrane import ik as core_ik  # noqa: E402  (after the vendored-copy check)
from dualcrane.errors import DualCraneError, WeightingError  # noqa: E402
from dualcrane.geometry import CraneGeometry, configure, equilibrium_pose  # noqa: E402
from dualcrane.ship import ShipState  # noqa: E402

_GEOM = CraneGeometry()
_C0 = configure(_GEOM, 5.0, 0.0, 0.0)  # default inputs: Table 4 "+5 m", theta_p = 0, rho_I = 0

GEOMETRY = (
    ("ds1", "m", "distance from the ship-frame origin (point 1) to the crane 1 jib hinge, along +x", _GEOM.ds1),
    ("ds2", "m", "distance from the ship-frame origin to the crane 2 jib hinge, along -x", _GEOM.ds2),
    ("Lb1", "m", "jib length of crane 1 (ERRATA: 24 sqrt(2) m)", _GEOM.Lb1),
    ("Lb2", "m", "jib length of crane 2", _GEOM.Lb2),
    ("dp1", "m", "payload centre of mass to end 6 (cable 1)", _GEOM.dp1),
    ("dp2", "m", "payload centre of mass to end 7 (cable 2)", _GEOM.dp2),
    ("mp", "kg", "payload mass (force balance, Eq. IV.1)", _GEOM.mp),
    ("Jp", "kg.m2", "payload inertia: not used by the controller; accepted so that one geometry parameter "
                    "set fits plant and controller", _GEOM.Jp),
    ("g", "m/s2", "gravitational acceleration (force balance, Eq. IV.1)", _GEOM.g),
)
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
SCHEMES = tuple(s for s in core_ik.SCHEMES if s != "dynamic_power")


class IKController(fmuvars.FmuStateMixin, Fmi2Slave):
    """Inverse-kinematic feedforward motion compensator with a tunable weighting matrix W."""

    description = ("dualcrane inverse-kinematic motion compensator (Chapter IV): weighted minimum-norm "
                   "actuator rate commands that keep the payload still in inertial space (z down)")
    author = "dualcrane"
    STATE_ATTRS = ("_t", "_ctrl", "_ref")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._ctrl = None   # IKController once initialized (W follows the W_ij parameters)
        self._ref = None    # reference pose [x8, z8, theta_p] once initialized ("reference")
        self._cache = (None, None)
        self._pre = (None, None)  # initialization-mode controller / reference pose cache
        self._reported = None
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
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start))
        for k, (name, unit, desc, deps) in enumerate(OUTPUTS):
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda k=k: self._evaluate()[0][k], depends_on=deps)

    # --- helpers -------------------------------------------------------------------------
    def _geom(self):
        return CraneGeometry(**{n: float(getattr(self, n)) for n, *_ in GEOMETRY})

    def _W(self):
        return np.array([float(getattr(self, n)) for n in W_NAMES]).reshape(4, 4)

    def _inputs(self):
        return tuple(float(getattr(self, n)) for n in NAMES)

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
        u = self._inputs()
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

    def _compute(self):
        """(outputs tuple, None) or raise DualCraneError / ValueError."""
        if self._ctrl is None:
            ctrl, ref = self._pre_initialization()
        else:
            ctrl, ref = self._ctrl, self._ref
            W = self._W()
            if not np.array_equal(W, ctrl.W):  # a tunable W entry changed: re-check SPD
                try:
                    ctrl.set_weighting(W)
                except WeightingError as exc:
                    raise WeightingError(self._w_text(exc)) from None
        v = dict(zip(NAMES, self._inputs()))
        ship = ShipState(x=v["x_s"], x_dot=v["x_s_dot"], z=v["z_s"], z_dot=v["z_s_dot"],
                         theta=v["theta_s"], theta_dot=v["theta_s_dot"])
        pose = tuple(ref) if ctrl.payload_sensing == "reference" else (v["payload_x"], v["payload_z"],
                                                                       v["payload_theta"])
        x, rho1, rho2, cond = ctrl.rates(self._t, ship, (v["beta1"], v["beta2"], v["Lh1"], v["Lh2"]), pose,
                                         v["x8_dot_cmd"], v["z8_dot_cmd"], exact_cond=True)
        return tuple(float(c) for c in x) + (rho1, rho2, cond) + tuple(float(p) for p in pose)

    def _evaluate(self):
        """(outputs, error message or None), recomputed only when inputs/W/pose changed."""
        key = (self._inputs(), tuple(getattr(self, n) for n in W_NAMES),
               None if self._ref is None else tuple(self._ref), self._ctrl is None,
               tuple(getattr(self, n) for n, *_ in GEOMETRY), self.W_scheme, self.payload_sensing, self.row3)
        if self._cache[0] != key:
            try:
                value = (self._compute(), None)
            except (DualCraneError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                value = ((math.nan,) * len(OUTPUTS), f"{type(exc).__name__}: {exc}")
                if self._reported != key:
                    self._reported = key
                    fmuvars.report(self, f"outputs not computable, they are NaN: {value[1]}", status="warning",
                                   time=self._t)
            self._cache = (key, value)
        return self._cache[1]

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
        u = self._inputs()
        bad = [f"{n}={x!r}" for n, x in zip(NAMES, u) if not math.isfinite(x)]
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
                ref = self._initial_reference(geom, u)
            except DualCraneError as exc:
                fmuvars.fail(self, "payload_sensing = 'reference': no static equilibrium of the payload for the "
                                   "geometry " + ", ".join(f"{n}={getattr(self, n)!r}" for n, *_ in GEOMETRY[:6])
                                   + f" and the initial crane inputs: {exc}", time=t)
        self._ctrl, self._ref = ctrl, ref
        self._cache = (None, None)
        _, err = self._evaluate()
        if err is not None:
            self._ctrl = self._ref = None
            fmuvars.fail(self, f"controller not defined for the initial inputs: {err}", time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        _, err = self._evaluate()  # the map of the inputs at t (set before doStep)
        if err is not None:
            u = self._inputs()
            bad = [f"{n}={x!r}" for n, x in zip(NAMES, u) if not math.isfinite(x)]
            what = f"input(s) not finite: {', '.join(bad)}" if bad else err
            return fmuvars.discard(self, f"{what}; step not taken", time=current_time)
        if self._ref is not None:  # reference pose moves with the commanded rates (held over the step)
            self._ref[0] += self.x8_dot_cmd * step_size
            self._ref[1] += self.z8_dot_cmd * step_size
        self._t = current_time + step_size
        return True

    def fmu_set_state(self, state):
        super().fmu_set_state(state)
        self._cache = (None, None)
        self._pre = (None, None)
