"""FMU adapter: the payload plant (``dualcrane.core.plant.PlantSimulator``) as an FMI 2.0
co-simulation slave.

Thin adapter (see README.md for the equations and the I/O table):

* ``exitInitializationMode``: checks the parameters, builds ``PlantParams`` and the
  initial payload state -- ``statics.equilibrium_pose`` for the crane and ship inputs
  set so far (``start_in_equilibrium``, the parameters ``payload_*0`` are the Newton
  guess) or the given pose -- and ``plant.project`` onto the cable constraints;
* ``doStep(t, h)``: ``PlantSimulator.step(t, h, ship(t), crane(t))`` with the input
  values as set before the call (the values at t);
* ``cable_model`` (String parameter, "error" | "unilateral") and ``cable_restitution``: a
  slack cable stops the run (default) or goes slack and snaps back (PlantParams, README.md
  "Slack cables"); the taut set, the snap peaks and the constraint drift are outputs of
  the simulator's state (no direct feedthrough);
* ``ship_translation_frame`` (String parameter, "inertial" | "ship"): the protocol option
  of ``PlantParams`` -- with "ship" the payload responds to the ship acceleration rotated
  by the pitch, as in the dissertation (see README.md);
* outputs: the payload state (no direct feedthrough) and ``plant.outputs`` of that
  state and the inputs *at the current communication point* (direct feedthrough): an
  input set after the last ``doStep`` is used as set; an input not set since then is
  replaced by its extrapolation to t + h (the values the plant integrated towards), so
  a Jacobi master that reads outputs right after ``doStep`` gets a consistent set too.
"""

import math

from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.core import plant as core_plant  # noqa: E402  (after the vendored-copy check)
from dualcrane.core.errors import (  # noqa: E402
    ConfigurationError, DualCraneError, NonFiniteInputError, SimulationError, SlackCableError)
from dualcrane.core.geometry import CraneGeometry  # noqa: E402
from dualcrane.core.statics import equilibrium_pose  # noqa: E402
from dualcrane.core.configurator import configure  # noqa: E402
from dualcrane.core.motion.sinusoids import ShipState  # noqa: E402
from dualcrane.fmu.controller import BatchedReals  # noqa: E402

#: A given initial pose (start_in_equilibrium = false) must fit the cables this well, m.
POSE_TOLERANCE = 1e-6

_GEOM = CraneGeometry()
_PLANT = core_plant.PlantParams()
#: Default crane inputs: the Table 4 "+5 m" configuration (payload 5 m above the hinges,
#: theta_p = 0, rho_I = 0) of the default rig, so that the FMU alone starts consistent.
_C0 = configure(_GEOM, 5.0, 0.0, 0.0)

GEOMETRY = fmuvars.geometry_parameters({  # name, unit, description, start
    "Jp": " (default: Eq. III.1 mp/12 (3 + (dp1+dp2)^2) for the default mp, dp1, dp2; not recomputed when they "
          "change)"})
PLANT = (
    ("c_x", "N.s/m", "viscous damping of the inertial payload velocity x8' (end of Chapter II; 0 = none)", 0.0),
    ("c_z", "N.s/m", "viscous damping of the inertial payload velocity z8'", 0.0),
    ("c_theta", "N.m.s/rad", "viscous damping of the payload rotation rate theta_p'", 0.0),
    ("Ib1", "kg.m2", "jib 1 inertia about its hinge in the torque tau1 (Eq. V.2; docs/errata.md#e9)", _PLANT.Ib1),
    ("Ib2", "kg.m2", "jib 2 inertia about its hinge in the torque tau2 (Eq. V.2)", _PLANT.Ib2),
)
SHIP_INPUTS = (  # name, ShipState field, unit, description
    ("x_s", "x", "m", "ship surge: inertial x of the ship-frame origin (point 1)"),
    ("x_s_dot", "x_dot", "m/s", "ship surge velocity"),
    ("x_s_ddot", "x_ddot", "m/s2", "ship surge acceleration"),
    ("z_s", "z", "m", "ship heave: inertial z of the ship-frame origin, positive DOWN"),
    ("z_s_dot", "z_dot", "m/s", "ship heave velocity (positive down)"),
    ("z_s_ddot", "z_ddot", "m/s2", "ship heave acceleration (positive down)"),
    ("theta_s", "theta", "rad", "ship pitch angle about +y (positive bow up)"),
    ("theta_s_dot", "theta_dot", "rad/s", "ship pitch rate"),
    ("theta_s_ddot", "theta_ddot", "rad/s2", "ship pitch acceleration"),
)
CRANE_INPUTS = (  # name, unit, description, start (core order of the crane tuple)
    ("beta1", "rad", "luff angle of jib 1 above the deck (from the luff actuator)", _C0.beta1),
    ("beta1_dot", "rad/s", "luff rate of jib 1", 0.0),
    ("beta1_ddot", "rad/s2", "luff acceleration of jib 1", 0.0),
    ("beta2", "rad", "luff angle of jib 2 above the deck", _C0.beta2),
    ("beta2_dot", "rad/s", "luff rate of jib 2", 0.0),
    ("beta2_ddot", "rad/s2", "luff acceleration of jib 2", 0.0),
    ("Lh1", "m", "hoist cable 1 length (from the hoist actuator)", _C0.Lh1),
    ("Lh1_dot", "m/s", "hoist cable 1 rate (positive = paying out)", 0.0),
    ("Lh1_ddot", "m/s2", "hoist cable 1 acceleration", 0.0),
    ("Lh2", "m", "hoist cable 2 length", _C0.Lh2),
    ("Lh2_dot", "m/s", "hoist cable 2 rate (positive = paying out)", 0.0),
    ("Lh2_ddot", "m/s2", "hoist cable 2 acceleration", 0.0),
)
INPUTS = tuple(n for n, *_ in SHIP_INPUTS) + tuple(n for n, *_ in CRANE_INPUTS)
_POSE = ("x_s", "z_s", "theta_s")
STATE_OUTPUTS = (  # name, unit, description (index into y)
    ("payload_x", "m", "payload centre of mass x8, inertial"),
    ("payload_z", "m", "payload centre of mass z8, inertial, positive DOWN"),
    ("payload_theta", "rad", "payload angle theta_p about +y, inertial"),
    ("payload_x_dot", "m/s", "payload velocity x8', inertial"),
    ("payload_z_dot", "m/s", "payload velocity z8', inertial (positive down)"),
    ("payload_theta_dot", "rad/s", "payload rotation rate theta_p'"),
)
FEEDTHROUGH_OUTPUTS = (  # name, unit, description, inputs it depends on directly
    ("payload_x_ddot", "m/s2", "payload acceleration x8'' (Eq. II.25)", INPUTS),
    ("payload_z_ddot", "m/s2", "payload acceleration z8'' (positive down)", INPUTS),
    ("payload_theta_ddot", "rad/s2", "payload angular acceleration theta_p''", INPUTS),
    ("F1", "N", "hoist cable 1 tension (Eq. II.25; > 0 while the model is valid)", INPUTS),
    ("F2", "N", "hoist cable 2 tension", INPUTS),
    ("rho_I1", "rad", "inertial hoist-fall angle of cable 1 (positive: jib tip outboard of end 6)",
     _POSE + ("beta1",)),
    ("rho_I2", "rad", "inertial hoist-fall angle of cable 2 (positive: jib tip outboard of end 7)",
     _POSE + ("beta2",)),
    ("tau1", "N.m", "luff torque at the jib 1 hinge (Eq. V.2 with the sign and inertia term of docs/errata.md#e9)", INPUTS),
    ("tau2", "N.m", "luff torque at the jib 2 hinge (mirrored: positive holds the jib up)", INPUTS),
    ("power", "W", "power absorbed by both cranes, tau1 beta1' + F1 Lh1' + tau2 beta2' + F2 Lh2' (Eq. V.3)",
     INPUTS),
    ("residual1", "m", "cable 1 constraint residual |P4/6| - Lh1 (Eq. II.10)", _POSE + ("beta1", "Lh1")),
    ("residual2", "m", "cable 2 constraint residual |P5/7| - Lh2 (Eq. II.10)", _POSE + ("beta2", "Lh2")),
)
#: Outputs of the unilateral-cable state (no direct feedthrough): name, unit, description.
CABLE_STATE_OUTPUTS = (
    ("constraint_residual", "m", "cable-length constraint drift: the largest |cable-length residual| of the taut "
     "cables after the last step, against the inputs it integrated to (their extrapolation to t + h; 0 with no "
     "cable taut); residual1/2 are against the inputs at the communication point and include the coupling error"),
    ("cable1_slack", "1", "1 while hoist cable 1 is slack (cable_model = 'unilateral'), else 0"),
    ("cable2_slack", "1", "1 while hoist cable 2 is slack (cable_model = 'unilateral'), else 0"),
    ("peak_snap_impulse", "N.s", "largest cable impulse of a snap (re-engagement of a slack cable) since the "
     "start, either cable (cable_model = 'unilateral'; 0 without snaps)"),
    ("peak_snap_tension", "N", "largest snap impulse divided by the integrator substep h / n_substeps in which it "
     "acts: the mean cable force of that substep, the load that sizes the rigging; inversely proportional to the "
     "step (an inextensible cable's snap force is unbounded)"),
)


#: The protocol option of PlantParams (dualcrane.core.plant), in the modelDescription.
SHIP_TRANSLATION_FRAME_DESCRIPTION = (
    "protocol option: 'inertial' (default, physically consistent): x_s, z_s are the inertial position of the "
    "ship origin; 'ship' (the dissertation's convention, reproduces its Tables 4/5): x_s, z_s are taken along "
    "the pitching ship's axes, so the payload responds to the ship acceleration rotated by theta_s while the jib "
    "tips (and the IK) use the inertial one; identical results without pitch or without surge/heave")
CABLE_MODEL_DESCRIPTION = (
    "'error' (default): a cable whose tension would become <= 0 stops the run (fmi2Error); 'unilateral': a "
    "cable carries tension >= 0 only: it goes slack, the payload moves on the other cable or freely, and a "
    "slack cable that reaches its length again re-engages with a snap (impulse, restitution cable_restitution)")
CABLE_RESTITUTION_DESCRIPTION = (
    "restitution coefficient e of a snap (cable_model = 'unilateral'), 0..1: the gap rate along the cable "
    "after the snap is -e times the one before (0: plastic, the cable stays taut; 1: elastic rebound); the "
    "snap removes (1 - e^2) x the kinetic energy of that rate in the effective mass")


def _unpack(u):
    """(ShipState, crane tuple) from the 21 input values in INPUTS order."""
    return ShipState(*u[:9]), tuple(u[9:])


def _pack(ship, crane):
    return tuple(getattr(ship, f) for _, f, _, _ in SHIP_INPUTS) + tuple(crane)


class DualCranePlant(BatchedReals, fmuvars.FmuStateMixin, Fmi2Slave):
    """Planar dual-crane payload plant: a rigid payload on two inextensible hoist cables."""

    description = ("dualcrane payload plant (Chapter II): rigid payload on two inextensible hoist cables "
                   "from two luffing jibs on a moving ship; inertial frame, z down")
    author = "dualcrane"
    STATE_ATTRS = ("_t", "_sim", "_u0", "_h", "_fresh")
    #: bumped whenever the feedthrough outputs may have changed: any public attribute set
    #: (every input and parameter: `__setattr__`), initialization, a doStep, a state restored;
    #: the getters of one communication point share one `_outputs` (its memo) without
    #: rebuilding and comparing the cache key of the inputs, state and parameters.
    _version = 0
    _memo = (-1, None)

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name[0] != "_":
            object.__setattr__(self, "_version", self._version + 1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._sim = None    # PlantSimulator once initialized
        self._u0 = None     # the 21 input values the last step started from
        self._h = 0.0       # its step size
        self._fresh = set()  # inputs set since the last doStep
        self._cache = (None, None)
        self._init_cache = (None, None)
        self._reported = None
        for name, unit, desc, start in GEOMETRY + PLANT:
            fmuvars.register(self, name, "parameter", "fixed", unit, desc, start)
        fmuvars.register(self, "payload_x0", "parameter", "fixed", "m",
                         "initial payload x8 (inertial); Newton guess when start_in_equilibrium", _C0.x8)
        fmuvars.register(self, "payload_z0", "parameter", "fixed", "m",
                         "initial payload z8 (inertial, z down: -5 = 5 m above the hinges); Newton guess "
                         "when start_in_equilibrium", float(_C0.z8))
        fmuvars.register(self, "payload_theta0", "parameter", "fixed", "rad",
                         "initial payload angle theta_p; Newton guess when start_in_equilibrium", _C0.theta_p)
        fmuvars.register(self, "start_in_equilibrium", "parameter", "fixed", None,
                         "true: start at rest in the static equilibrium for the crane and ship inputs at "
                         "initialization (statics.equilibrium_pose); false: start at payload_x0/z0/theta0, "
                         "which must fit the cables within 1e-6 m", True, kind="Boolean")
        fmuvars.register(self, "ship_translation_frame", "parameter", "fixed", None,
                         SHIP_TRANSLATION_FRAME_DESCRIPTION, core_plant.SHIP_TRANSLATION_FRAMES[0], kind="String")
        fmuvars.register(self, "extrapolation", "parameter", "fixed", None,
                         "inputs inside a step: 'taylor' (second order from value, rate, acceleration) or "
                         "'hold' (constant)", "taylor", kind="String")
        fmuvars.register(self, "rtol", "parameter", "fixed", "1",
                         "not used (kept for older parameter sets): the plant integrates with classical RK4 steps", 1e-10)
        fmuvars.register(self, "atol", "parameter", "fixed", "1",
                         "not used (kept for older parameter sets): the plant integrates with classical RK4 steps", 1e-10)
        for name, _, unit, desc in SHIP_INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, 0.0,
                             setter=lambda v, n=name: self._set_input(n, v))
        for name, unit, desc, start in CRANE_INPUTS:
            fmuvars.register(self, name, "input", "continuous", unit, desc, float(start),
                             setter=lambda v, n=name: self._set_input(n, v))
        for i, (name, unit, desc) in enumerate(STATE_OUTPUTS):
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda i=i: self._state_output(i), depends_on=())
        for name, unit, desc, deps in FEEDTHROUGH_OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda n=name: self._outputs()[n], depends_on=deps)
        for name, unit, desc in CABLE_STATE_OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda n=name: self._cable_output(n), depends_on=())
        # registered last, so the value references of the older variables stay
        fmuvars.register(self, "cable_model", "parameter", "fixed", None, CABLE_MODEL_DESCRIPTION,
                         core_plant.CABLE_MODELS[0], kind="String")
        fmuvars.register(self, "cable_restitution", "parameter", "fixed", "1", CABLE_RESTITUTION_DESCRIPTION, 0.0)
        fmuvars.register(self, "n_substeps", "parameter", "fixed", None,
                         "classical RK4 substeps per communication step (>= 1; PlantSimulator.n_substeps): the "
                         "cable events are located inside them and peak_snap_tension is the impulse over "
                         "h / n_substeps", 1, kind="Integer")

    # --- inputs --------------------------------------------------------------------------
    def _set_input(self, name, value):
        d = self.__dict__  # a plain attribute: past __setattr__, the version bumped here
        d[name] = value
        d["_version"] = self._version + 1
        self._fresh.add(name)

    def _actual_inputs(self):
        return tuple(float(getattr(self, n)) for n in INPUTS)

    def _effective_inputs(self):
        """Inputs at the current communication point: as set since the last doStep, else
        extrapolated (the core's own extrapolation) from the step's start to its end."""
        actual = self._actual_inputs()
        if self._u0 is None or len(self._fresh) == len(INPUTS):
            return actual
        ship, crane = self._sim.inputs_at(*_unpack(self._u0), self._h)
        extrapolated = _pack(ship, crane)
        return tuple(a if n in self._fresh else e for n, a, e in zip(INPUTS, actual, extrapolated))

    # --- parameters and initial state ----------------------------------------------------
    def _params(self):
        geom = CraneGeometry(**{n: float(getattr(self, n)) for n, *_ in GEOMETRY})
        return core_plant.PlantParams(geom, **{n: float(getattr(self, n)) for n, *_ in PLANT},
                                      ship_translation_frame=str(self.ship_translation_frame),
                                      cable_model=str(self.cable_model),
                                      cable_restitution=float(self.cable_restitution))

    def _geometry_text(self):
        return ", ".join(f"{n}={getattr(self, n)!r}" for n, *_ in GEOMETRY[:6])

    def _initial_state(self, params, u):
        """Initial payload state for inputs u; raises ConfigurationError."""
        ship, crane = _unpack(u)
        geom = params.geom
        pose0 = (float(self.payload_x0), float(self.payload_z0), float(self.payload_theta0))
        if self.start_in_equilibrium:
            pose = equilibrium_pose(geom, ship.pose, crane[0], crane[3], crane[6], crane[9], guess=pose0)
        else:
            pose = pose0
            r = core_plant.constraint_residuals(geom, pose + (0.0, 0.0, 0.0), ship, crane)
            if not max(abs(r[0]), abs(r[1])) <= POSE_TOLERANCE:
                raise ConfigurationError(
                    f"the pose payload_x0, payload_z0, payload_theta0 = {pose0} does not hang from the cables: "
                    f"|P4/6| - Lh1 = {r[0]:.6g} m, |P5/7| - Lh2 = {r[1]:.6g} m (allowed {POSE_TOLERANCE:g} m)")
        y0 = core_plant.project(geom, tuple(pose) + (0.0, 0.0, 0.0), ship, crane)
        if not all(math.isfinite(v) for v in y0):
            raise ConfigurationError(f"initial payload state is not finite: {y0}")
        return y0

    def _initial_engagement(self, params, y0, u):
        """A simulator in the initial state: the taut cables both ('error'), or those the
        contact problem keeps taut ('unilateral': PlantSimulator.initial_engagement), and the
        initial constraint residual."""
        sim = core_plant.PlantSimulator(params, y0)
        sim.initial_engagement(*_unpack(u))
        return sim

    def _lazy_initial_state(self):
        """Initialization mode: the initial state for the current parameters and inputs."""
        key = (tuple(getattr(self, n) for n, *_ in GEOMETRY + PLANT), self.ship_translation_frame,
               self.cable_model, self.cable_restitution,
               self.payload_x0, self.payload_z0, self.payload_theta0, self.start_in_equilibrium,
               self._actual_inputs())
        if self._init_cache[0] != key:
            try:
                params = self._params()
                y0 = self._initial_state(params, key[-1])
                value = (params, y0, self._initial_engagement(params, y0, key[-1]))
            except (DualCraneError, ValueError, ArithmeticError):
                value = None  # reported by exitInitializationMode
            self._init_cache = (key, value)
        return self._init_cache[1]

    # --- outputs -------------------------------------------------------------------------
    def _state_output(self, i):
        if self._sim is not None:
            return self._sim.y[i]
        init = self._lazy_initial_state()
        return math.nan if init is None else init[1][i]

    def _cable_output(self, name):
        """cable1_slack, cable2_slack, peak_snap_impulse, peak_snap_tension of the simulator
        (before exitInitializationMode: the initial state's)."""
        if self._sim is not None:
            sim = self._sim
        else:
            init = self._lazy_initial_state()
            if init is None:
                return math.nan
            sim = init[2]
        return {"cable1_slack": 0.0 if sim.engaged[0] else 1.0, "cable2_slack": 0.0 if sim.engaged[1] else 1.0,
                "peak_snap_impulse": sim.peak_snap_impulse, "peak_snap_tension": sim.peak_snap_tension,
                "constraint_residual": sim.constraint_residual}[name]

    def _outputs(self):
        version = self._version
        if self._memo[0] == version:
            return self._memo[1]
        out = self._outputs_now()
        self._memo = (version, out)
        return out

    def _outputs_now(self):
        if self._sim is not None:
            params, y, u, engaged = self._sim.params, self._sim.y, self._effective_inputs(), self._sim.engaged
        else:
            init = self._lazy_initial_state()
            if init is None:
                return {n: math.nan for n, *_ in FEEDTHROUGH_OUTPUTS}
            (params, y, sim0), u = init, self._actual_inputs()
            engaged = sim0.engaged
        key = (u, y, params, engaged)  # PlantParams is a frozen dataclass: compared by value
        if self._cache[0] != key:
            try:
                value = core_plant.outputs(params, y, *_unpack(u), engaged)
            except (DualCraneError, ValueError, ArithmeticError) as exc:
                value = {n: math.nan for n, *_ in FEEDTHROUGH_OUTPUTS}
                if self._reported != key:
                    self._reported = key
                    fmuvars.report(self, f"outputs not computable ({type(exc).__name__}: {exc}); "
                                         "they are NaN", status="warning", time=self._t)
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
        for name, *_ in PLANT:
            fmuvars.check_parameter(self, name, lambda v: math.isfinite(v) and v >= 0.0, "finite and >= 0", time=t)
        for name in ("payload_x0", "payload_z0", "payload_theta0"):
            fmuvars.check_parameter(self, name, fmuvars.is_finite, "finite", time=t)
        for name in ("rtol", "atol"):
            fmuvars.check_parameter(self, name, fmuvars.is_positive_finite, "finite and > 0", time=t)
        fmuvars.check_parameter(self, "extrapolation", lambda v: v in ("taylor", "hold"),
                                "'taylor' or 'hold'", time=t)
        fmuvars.check_parameter(self, "ship_translation_frame", lambda v: v in core_plant.SHIP_TRANSLATION_FRAMES,
                                " or ".join(repr(f) for f in core_plant.SHIP_TRANSLATION_FRAMES), time=t)
        fmuvars.check_parameter(self, "cable_model", lambda v: v in core_plant.CABLE_MODELS,
                                " or ".join(repr(f) for f in core_plant.CABLE_MODELS), time=t)
        fmuvars.check_parameter(self, "cable_restitution", lambda v: math.isfinite(v) and 0.0 <= v <= 1.0,
                                "finite and in [0, 1]", time=t)
        fmuvars.check_parameter(self, "n_substeps", lambda v: v >= 1, "an integer >= 1", time=t)
        u = self._actual_inputs()
        bad = [f"{n}={v!r}" for n, v in zip(INPUTS, u) if not math.isfinite(v)]
        if bad:
            fmuvars.fail(self, f"input(s) not finite at initialization: {', '.join(bad)}", time=t)
        try:
            params = self._params()
            y0 = self._initial_state(params, u)
            sim = core_plant.PlantSimulator(params, y0, rtol=float(self.rtol), atol=float(self.atol),
                                            extrapolation=self.extrapolation, n_substeps=int(self.n_substeps))
        except DualCraneError as exc:
            how = ("static equilibrium (start_in_equilibrium = true, guess payload_x0/z0/theta0)"
                   if self.start_in_equilibrium else "given pose (start_in_equilibrium = false)")
            fmuvars.fail(self, f"no initial payload state from the {how} for the geometry "
                               f"{self._geometry_text()} and the crane inputs beta1={u[9]!r}, beta2={u[12]!r}, "
                               f"Lh1={u[15]!r}, Lh2={u[18]!r}: {exc}", time=t)
        o = core_plant.outputs(params, y0, *_unpack(u))
        for i in (1, 2):
            # 'unilateral' starts with such a cable slack (initial_engagement) instead
            if params.cable_model == "error" and not o[f"F{i}"] > 0.0:
                fmuvars.fail(self, f"cable {i} is slack in the initial state (F{i} = {o[f'F{i}']!r} N <= 0) "
                                   f"for the geometry {self._geometry_text()}", time=t)
        sim.initial_engagement(*_unpack(u))
        self._sim = sim
        self._u0, self._fresh = None, set()
        self._version += 1

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        u = self._actual_inputs()  # the values set before doStep(t, h) = the inputs at t
        # NaN/inf inputs and a slack cable end the step with fmi2Error (the model is not
        # valid any more); the state stays that of the step's start (restore or reset)
        if not math.isfinite(sum(u)):  # the check names them (it costs a dict of every variable)
            fmuvars.check_finite_inputs(self, INPUTS, time=current_time)
        self._version += 1  # also when the step fails part way
        try:
            self._sim.step(current_time, step_size, *_unpack(u))
        except SlackCableError as exc:
            fmuvars.fail(self, f"step to t={current_time + step_size!r} rejected, cable "
                               f"{exc.cable} slack: {exc}", time=current_time)
        except NonFiniteInputError as exc:  # e.g. a non-finite step size
            fmuvars.fail(self, f"{exc}; step not taken", time=current_time)
        except SimulationError as exc:  # the integrator gave up: a smaller step may work
            return fmuvars.discard(self, f"step rejected: {exc}", time=current_time)
        self._u0, self._h, self._fresh = u, float(step_size), set()
        self._t = current_time + step_size
        self._version += 1
        return True

    def fmu_set_state(self, state):
        super().fmu_set_state(state)
        self._version += 1
        self._cache = (None, None)
        self._init_cache = (None, None)
