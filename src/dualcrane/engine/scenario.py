"""A scenario: everything that defines one run of the dual-crane system, in SI units.

The same Scenario drives the monolithic reference (`dualcrane.engine.reference`) and, through
generated parameter sets, the FMU co-simulation, so both solve the same problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dualcrane.core.actuators import DEFAULT_BANDWIDTH, DEFAULT_DAMPING, Drive
from dualcrane.core.errors import ParameterError, check_finite, check_positive
from dualcrane.core.configurator import Configuration, configure
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.ik import weighting_matrix
from dualcrane.core.plant import PlantParams
from dualcrane.core.results import Result  # noqa: F401  (the one result type, re-exported)
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid


@dataclass(frozen=True)
class Scenario:
    """One run.

    height: payload height above the jib hinges, m; theta_p0: payload angle, rad;
    rho_I: inertial hoist-fall angle of crane 1, rad (crane 2: equilibrium value unless
    rho_I2 is given).  control: "off" (cranes hold still) or "ik".  W: a scheme name of
    `dualcrane.core.ik.SCHEMES` or a 4x4 matrix; W_scale multiplies its diagonal.
    payload_sensing: "measured" (Appendix D) or "reference" (no payload sensor).
    ik_row3: "derived" (the true derivative of Eq. IV.1) or "listing" (J55/J56 of Appendix D).
    initial_crane: optional (beta1, beta2, Lh1, Lh2) to start from instead of the
    configurator's; the payload then starts in the static equilibrium under them.
    The protocol option ship_translation_frame ("inertial" | "ship") is a plant
    parameter (`PlantParams`); `metrics` follows it (`ship_translation_frame`).
    drives: optional four `dualcrane.core.actuators.Drive` (beta1, beta2, Lh1, Lh2) with
    each channel's bandwidth, damping, limits and fault (issue 15); None: all four are
    Drive(actuator_bandwidth, actuator_damping) without limits or faults
    (`dualcrane.fmu.interface.drives_from_values` reads them from a system's parameters).
    With drives, actuator_bandwidth and actuator_damping must be the first drive's.
    ik_rate_limits: optional (beta1, beta2, Lh1, Lh2) rate limits the IK controller knows
    (rad/s, m/s; 0 = none): it scales its command vector by one factor to stay within them
    (`dualcrane.core.actuators.scale_to_rate_limits`; the IK FMU's rate_limit_* parameters
    of a controller with RATE_LIMITS on).
    W_changes: reweighting on line (issue 15), ((t, W), ...): from time t (s) on, the IK
    uses W (a scheme name or a 4x4 matrix, W_scale applied as to W; not "dynamic_power"),
    with no restart of anything else; times ascending in (0, duration).
    """

    name: str = "custom"
    plant: PlantParams = PlantParams()
    height: float = 5.0
    theta_p0: float = 0.0
    rho_I: float = 0.0
    rho_I2: float | None = None
    ship: ShipMotion = ShipMotion.still()
    control: str = "off"
    W: object = "identity"
    W_scale: tuple | None = None
    payload_sensing: str = "measured"
    ik_row3: str = "derived"
    x8_dot: float = 0.0
    z8_dot: float = 0.0
    actuator_bandwidth: float = DEFAULT_BANDWIDTH
    actuator_damping: float = DEFAULT_DAMPING
    duration: float = 100.0
    output_step: float = 0.01
    description: str = ""
    initial_crane: tuple | None = None
    drives: tuple | None = None
    ik_rate_limits: tuple | None = None
    W_changes: tuple = ()

    def __post_init__(self):
        if self.control not in ("off", "ik"):
            raise ParameterError(f"scenario {self.name}: control={self.control!r} is not 'off' or 'ik'")
        check_positive("duration", self.duration)
        check_positive("output_step", self.output_step)
        check_positive("actuator_bandwidth", self.actuator_bandwidth)
        check_positive("actuator_damping", self.actuator_damping)
        for n in ("height", "theta_p0", "rho_I", "x8_dot", "z8_dot"):
            check_finite(n, getattr(self, n))
        changes = tuple((float(t), W) for t, W in self.W_changes)
        times = [t for t, _ in changes]
        if any(not (math.isfinite(t) and t > 0.0) for t in times) or times != sorted(times) or \
                any(isinstance(W, str) and W == "dynamic_power" for _, W in changes):
            raise ParameterError(f"scenario {self.name}: W_changes must be (time > 0, W) pairs in ascending time, "
                                 f"W a constant scheme or matrix, not {self.W_changes!r}")
        object.__setattr__(self, "W_changes", changes)
        if self.ik_rate_limits is not None:
            lim = tuple(self.ik_rate_limits)
            if len(lim) != 4 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in lim):
                raise ParameterError(f"scenario {self.name}: ik_rate_limits must be four finite values >= 0 (beta1, "
                                     f"beta2, Lh1, Lh2; 0 = none), not {self.ik_rate_limits!r}")
            object.__setattr__(self, "ik_rate_limits", tuple(float(v) for v in lim))
        if self.drives is not None:
            drives = tuple(self.drives)
            if len(drives) != 4 or not all(isinstance(d, Drive) for d in drives):
                raise ParameterError(f"scenario {self.name}: drives must be four Drive objects (beta1, beta2, Lh1, "
                                     f"Lh2), not {self.drives!r}")
            object.__setattr__(self, "drives", drives)
            # actuator_bandwidth / actuator_damping mirror the first drive, so that a change of them alone
            # (e.g. engine.scaling's Froude scaling, which does not know the drives) is refused, not ignored
            if (self.actuator_bandwidth, self.actuator_damping) != (drives[0].bandwidth, drives[0].damping):
                raise ParameterError(
                    f"scenario {self.name}: with drives given, actuator_bandwidth and actuator_damping must be the "
                    f"first drive's ({drives[0].bandwidth!r}, {drives[0].damping!r}), not "
                    f"({self.actuator_bandwidth!r}, {self.actuator_damping!r}): change the drives instead")

    def drive_list(self) -> tuple:
        """The four channels' Drives (beta1, beta2, Lh1, Lh2): ``drives``, or Eq. IV.12 with
        actuator_bandwidth and actuator_damping and no limits or faults."""
        if self.drives is not None:
            return self.drives
        d = Drive(self.actuator_bandwidth, self.actuator_damping)
        return (d, d, d, d)

    @property
    def geom(self) -> CraneGeometry:
        return self.plant.geom

    @property
    def ship_translation_frame(self) -> str:
        """The plant's protocol option: "inertial" (physically consistent, default) or
        "ship" (the dissertation's convention, see `dualcrane.core.plant.PlantParams`)."""
        return self.plant.ship_translation_frame

    def configuration(self) -> Configuration:
        if self.initial_crane is None:
            return configure(self.geom, self.height, self.theta_p0, self.rho_I, self.rho_I2)
        from dualcrane.core.statics import equilibrium_pose
        from dualcrane.core.geometry import hoist_fall_angles
        b1, b2, L1, L2 = (float(v) for v in self.initial_crane)
        pose = equilibrium_pose(self.geom, (0.0, 0.0, 0.0), b1, b2, L1, L2)
        r1, r2, _, _ = hoist_fall_angles(self.geom, (0.0, 0.0, 0.0), b1, b2, *pose)
        return Configuration(b1, b2, L1, L2, pose[0], pose[1], pose[2], r1, r2)

    def weighting(self, torques=None, tensions=None, W=None) -> np.ndarray:
        """The 4x4 weighting of ``W`` (default: the scenario's), W_scale applied."""
        W = self.W if W is None else W
        if isinstance(W, str):
            if W == "dynamic_power":
                return weighting_matrix("dynamic_power", self.geom, torques=torques, tensions=tensions,
                                        scale=self.W_scale)
            return weighting_matrix(W, self.geom, scale=self.W_scale)
        W = np.asarray(W, dtype=float)
        if self.W_scale is not None:
            W = W * np.sqrt(np.outer(self.W_scale, self.W_scale))
        return W

    def with_(self, **changes) -> "Scenario":
        return replace(self, **changes)


def sinusoids(surge=None, heave=None, pitch_deg=None) -> tuple[Sinusoid, ...]:
    """Components from (amplitude, period) pairs; pitch amplitude in degrees."""
    out = []
    if surge:
        out.append(Sinusoid("surge", surge[0], surge[1]))
    if heave:
        out.append(Sinusoid("heave", heave[0], heave[1]))
    if pitch_deg:
        out.append(Sinusoid("pitch", math.radians(pitch_deg[0]), pitch_deg[1]))
    return tuple(out)
