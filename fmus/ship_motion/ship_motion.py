"""FMU adapter: prescribed ship motion (``dualcrane.fmu.interface``) and, optionally, the leg
kinematics of the motion base that reproduces it (``dualcrane.core.hexapod``), as an FMI 2.0
co-simulation slave without inputs.

Thin adapter: the parameters build a ``PrescribedMotion`` (sinusoids, an irregular sea
through RAOs, or a recorded time series; Froude-scaled by ``froude_scale``) and, with
``hexapod`` on, a ``MotionBase``; the outputs are their values at the current
communication point: t = startTime after initialization, t = t_k + h after
``doStep(t_k, h)``. See README.md.
"""

import math

from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.core import hexapod as core_hexapod  # noqa: E402  (after the vendored-copy check)
from dualcrane.fmu import interface as core_motion  # noqa: E402
from dualcrane.core.errors import DualCraneError  # noqa: E402

N_COMPONENTS = core_motion.N_SLOTS
N_LEGS = 6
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
_D = core_motion.DEFAULTS
#: motion-source parameters added after the sinusoid slots: name, kind, unit, start, description
SOURCE_PARAMETERS = (
    ("motion_source", "String", None, _D["motion_source"],
     "where the motion comes from: 'sinusoids' (the slots above), 'seaway' (wave spectrum through RAOs) or "
     "'recorded' (record_file)"),
    ("froude_scale", "Real", "1", _D["froude_scale"],
     "Froude scale lambda of the output (Table 7): the motion parameters describe the full-scale ship; lengths "
     "are multiplied by lambda, times by sqrt(lambda) (1 = full scale, 0.03125 = the 1/32 lab model)"),
    ("spectrum", "String", None, _D["spectrum"], "seaway: 'jonswap' or 'pierson-moskowitz'"),
    ("Hs", "Real", "m", _D["Hs"], "seaway: significant wave height Hs = 4 sqrt(m0) (full scale)"),
    ("Tp", "Real", "s", _D["Tp"], "seaway: spectral peak period (full scale)"),
    ("gamma", "Real", "1", _D["gamma"], "seaway, JONSWAP: peak enhancement factor (>= 1; 1 = Pierson-Moskowitz)"),
    ("seed", "Integer", None, _D["seed"], "seaway: seed of the random frequencies and phases (same seed, same sea)"),
    ("n_components", "Integer", None, _D["n_components"], "seaway: number of wave components"),
    ("rao_file", "String", None, _D["rao_file"],
     "seaway: RAO table (CSV, see README); empty = the shipped box-barge example; relative to the working "
     "directory, or a file:// URI"),
    ("record_file", "String", None, _D["record_file"],
     "recorded: CSV time series, header 'time [s]' and any of 'surge [m]', 'heave [m]', 'pitch [rad]' (mm, deg "
     "accepted); absolute, a file:// URI, or relative to the working directory"),
    ("record_interpolation", "String", None, _D["record_interpolation"],
     "recorded: 'quintic' (continuous jerk) or 'cubic' spline through the samples"),
)
#: parameters added after every earlier variable (value references of the others unchanged)
LATER_PARAMETERS = (
    ("ramp_shape", "String", None, _D["ramp_shape"],
     "shape of the ramp-in over ramp_time, u = t / ramp_time: 'quintic' r = 10u^3 - 15u^4 + 6u^5 (C2, any source) "
     "or 'cubic' r = 3u^2 - 2u^3 (C1: the acceleration jumps at 0 and ramp_time; motion_source 'sinusoids' only)"),
)
_G, _L = core_hexapod.HexapodGeometry(), core_hexapod.HexapodLimits()
#: motion-base parameters: name, kind, unit, start, description
HEXAPOD_PARAMETERS = (
    ("hexapod", "Boolean", None, False,
     "compute the leg kinematics of the Stewart-platform motion base following the (scaled) motion "
     "(Appendix F); off: the leg outputs stay 0"),
    ("hexapod_limits", "String", None, "error",
     "what a motion-base limit violation does: 'error' (the step fails naming leg, time and value), 'flag' "
     "(hexapod_limit_exceeded = 1 and one warning per channel) or 'off'"),
    ("hexapod_base_radius", "Real", "m", _G.base_radius, "radius of the base joint circle (default assumed)"),
    ("hexapod_platform_radius", "Real", "m", _G.platform_radius,
     "radius of the platform joint circle (default assumed)"),
    ("hexapod_neutral_height", "Real", "m", _G.neutral_height,
     "distance between the base and platform joint planes at mid-stroke (default assumed)"),
    ("hexapod_reference_offset", "Real", "m", _G.reference_offset,
     "height of the motion reference point (the ship-frame origin) above the platform joint plane"),
) + tuple(
    (f"hexapod_{which}_angle_{i + 1}", "Real", "rad", math.radians(angles[i]),
     f"angle of {which} joint {i + 1} on its circle, from +x (bow) towards +y (starboard) (default assumed)")
    for which, angles in (("base", _G.base_angles_deg), ("platform", _G.platform_angles_deg)) for i in range(N_LEGS)
) + tuple(
    (f"hexapod_limit_{name}", "Real", unit, getattr(_L, name), what)
    for name, unit, what in (
        ("surge", "m", "specified surge range +- (Appendix F: 1.5 in)"),
        ("sway", "m", "specified sway range +- (1.5 in)"),
        ("heave", "m", "specified heave range +- (3 in)"),
        ("roll", "rad", "specified roll range +- (10 deg)"),
        ("pitch", "rad", "specified pitch range +- (10 deg)"),
        ("yaw", "rad", "specified yaw range +- (10 deg)"),
        ("stroke", "m", "actuator stroke +- about mid-stroke (4 in)"),
        ("speed", "m/s", "actuator speed limit (30 in/s)"),
        ("acceleration", "m/s2", "actuator acceleration limit (700 in/s2)"),
    )
)
#: outputs added after the pose: name, unit, description, getter key
EXTRA_OUTPUTS = (
    (("elevation", "m", "wave elevation at the ship-frame origin, positive UP (0 unless motion_source = "
                        "'seaway'; scaled like the motion)"),)
    + tuple((f"leg_stroke_{i + 1}", "m", f"motion base: stroke of leg {i + 1} from mid-stroke (0 with hexapod off)")
            for i in range(N_LEGS))
    + tuple((f"leg_rate_{i + 1}", "m/s", f"motion base: rate of leg {i + 1}") for i in range(N_LEGS))
    + tuple((f"leg_acceleration_{i + 1}", "m/s2", f"motion base: acceleration of leg {i + 1}")
            for i in range(N_LEGS))
    + (("hexapod_limit_exceeded", "1", "1 while a motion-base limit (pose range, stroke, speed, acceleration) "
                                       "is exceeded, else 0 (hexapod_limits = 'flag')"),)
)


class ShipMotion(fmuvars.FmuStateMixin, Fmi2Slave):
    """Ship motion (sinusoids, irregular sea or record, Froude-scaled) and motion-base legs."""

    description = ("dualcrane ship motion: surge/heave/pitch from sinusoids, an irregular sea through RAOs, or "
                   "a recorded time series, Froude-scaled, with the leg kinematics of the hexapod motion base "
                   "(inertial pose of the ship-frame origin, z down)")
    author = "dualcrane"
    STATE_ATTRS = ("_t", "_motion", "_state", "_base", "_legs", "_flag", "_warned", "_mode")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._t = 0.0
        self._motion = None  # built at exitInitializationMode
        self._state = None   # ShipState at self._t once initialized
        self._base = None    # MotionBase when hexapod is on
        self._legs = None
        self._flag = 0.0
        self._warned = set()
        self._mode = "error"
        self._preview = None  # (parameters, ShipState at startTime) read in initialization mode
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
                         "duration of the ramp-in of the motion (shape: ramp_shape), any source (0 = no ramp; full scale)",
                         5.0)
        for name, unit, desc in OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda n=name: self._output(n), depends_on=())
        for name, kind, unit, start, desc in SOURCE_PARAMETERS + HEXAPOD_PARAMETERS:
            fmuvars.register(self, name, "parameter", "fixed", unit, desc, start, kind=kind)
        for name, unit, desc in EXTRA_OUTPUTS:
            fmuvars.register(self, name, "output", "continuous", unit, desc,
                             getter=lambda n=name: self._extra(n), depends_on=())
        for name, kind, unit, start, desc in LATER_PARAMETERS:
            fmuvars.register(self, name, "parameter", "fixed", unit, desc, start, kind=kind)

    # ---------------------------------------------------------------------------------
    def _values(self):
        names = [f"{d}_{q}_{k}" for d, _, _ in DOFS for q in ("amplitude", "period", "phase")
                 for k in range(1, N_COMPONENTS + 1)]
        names += ["ramp_time"] + [p[0] for p in SOURCE_PARAMETERS + LATER_PARAMETERS]
        return {n: getattr(self, n) for n in names}

    def _build(self):
        return core_motion.motion_from_parameters(self._values())

    def _output(self, name):
        state = self._state
        if state is None:  # initialization mode: the values at startTime for the current parameters
            key = (self._t, tuple(self._values().items()))
            if self._preview is None or self._preview[0] != key:
                # once per parameter set, not once per output (a sea or a record file is costly)
                try:
                    self._preview = (key, self._build().evaluate(self._t))
                except (DualCraneError, ValueError, TypeError, OSError):
                    self._preview = (key, None)  # reported by exitInitializationMode
            state = self._preview[1]
            if state is None:
                return math.nan
        return getattr(state, name)

    def _extra(self, name):
        if name == "elevation":
            return self._motion.elevation(self._t) if self._motion is not None else 0.0
        if name == "hexapod_limit_exceeded":
            return self._flag
        if self._legs is None:
            return 0.0
        quantity, _, leg = name[len("leg_"):].rpartition("_")
        return float(getattr(self._legs, quantity)[int(leg) - 1])

    def _follow(self, t):
        """Evaluate motion and legs at t; a limit violation fails or flags as asked."""
        self._state = self._motion.evaluate(t)
        if self._base is None:
            return
        self._legs, violations = self._base.at(self._state, t, check=self._mode != "off")
        self._flag = 1.0 if violations else 0.0
        if violations and self._mode == "error":
            fmuvars.fail(self, f"{violations[0]} (set hexapod_limits = 'flag' to continue with a flag)", time=t)
        for v in violations:
            key = (v.quantity, v.channel)
            if key not in self._warned:
                self._warned.add(key)
                fmuvars.report(self, str(v), time=t)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    @fmuvars.guarded
    def exit_initialization_mode(self):
        t = self._t
        try:
            self._motion = self._build()
        except (DualCraneError, OSError) as exc:
            fmuvars.fail(self, f"invalid ship motion parameters: {exc}", time=t)
        if self.hexapod:
            try:
                self._base, self._mode = core_hexapod.from_parameters(
                    {p[0]: getattr(self, p[0]) for p in HEXAPOD_PARAMETERS})
            except DualCraneError as exc:
                fmuvars.fail(self, f"invalid motion-base parameters: {exc}", time=t)
        try:
            self._follow(t)
        except DualCraneError as exc:
            fmuvars.fail(self, str(exc), time=t)

    @fmuvars.guarded
    def do_step(self, current_time, step_size):
        t = current_time + step_size
        try:
            self._follow(t)
        except DualCraneError as exc:  # e.g. past the end of a recorded motion
            fmuvars.fail(self, str(exc), time=t)
        self._t = t
        return True
