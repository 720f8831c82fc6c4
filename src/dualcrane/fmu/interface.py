"""Ship motion from one flat set of named parameters, the description shared by the
ShipMotion FMU (fmus/ship_motion) and the monolithic reference engine (`dualcrane.experiments.runner`),
so that both build exactly the same motion from the same .ssv files.

Parameters (SI units; names as the FMU's variables):

* ``motion_source``: ``sinusoids`` (default; `dualcrane.core.motion.sinusoids.ShipMotion` from the slots
  ``<dof>_amplitude_k``, ``<dof>_period_k``, ``<dof>_phase_k``), ``seaway`` (an irregular
  sea, `dualcrane.core.motion.seaway.Seaway`: ``spectrum`` jonswap | pierson-moskowitz, ``Hs`` m,
  ``Tp`` s, ``gamma``, ``seed``, ``n_components``, ``rao_file``; an empty ``rao_file`` is
  the shipped box-barge example table) or ``recorded`` (`dualcrane.core.motion.recorded.RecordedMotion`
  from ``record_file``, ``record_interpolation`` quintic | cubic);
* ``ramp_time`` (s): the ramp-in, for every source; ``ramp_shape``: ``quintic`` (C2,
  default, every source) or ``cubic`` (the C1 smoothstep 3u^2 - 2u^3, source
  ``sinusoids`` only; `dualcrane.core.motion.sinusoids`);
* ``froude_scale`` lambda (default 1): every parameter above describes the **full-scale**
  motion; the motion produced is its Froude-scaled image (Table 7, `dualcrane.core.scaling`):
  q_model(t) = lambda q(t / sqrt(lambda)) for surge and heave, theta_model(t) =
  theta(t / sqrt(lambda)), and the wave elevation as a length.

Relative file names are taken relative to ``base_dir`` (default: the current directory);
``file://`` URIs are accepted.

The actuators' drive parameters (bandwidth, damping, limits, fault; issue 15) are read the
same way for both engines: `drive_from_parameters` builds the `dualcrane.core.actuators.Drive`
of one LuffActuator / HoistActuator from its parameters (the FMU does this at
initialization), `drives_from_values` the four of a system for the reference engine.
"""

from __future__ import annotations

import math
import os
from urllib.parse import unquote, urlparse

from dualcrane.core.actuators import Drive
from dualcrane.core.errors import ParameterError, number_parameter, parse_boolean
from dualcrane.core.motion.recorded import RecordedMotion, RecordEndError
from dualcrane.core.scaling import ScaledMotion
from dualcrane.core.motion.sinusoids import DOFS, RAMP_SHAPES, ShipMotion, ShipState, Sinusoid

SOURCES = ("sinusoids", "seaway", "recorded")
SPECTRA = ("jonswap", "pierson-moskowitz")
INTERPOLATIONS = ("quintic", "cubic")

#: the FMU's parameter defaults (also what an absent parameter means to the reference engine)
DEFAULTS = {
    "motion_source": "sinusoids", "ramp_time": 5.0, "ramp_shape": "quintic", "froude_scale": 1.0,
    "spectrum": "jonswap", "Hs": 2.0, "Tp": 10.0, "gamma": 3.3, "seed": 0, "n_components": 200,
    "rao_file": "", "record_file": "", "record_interpolation": "quintic",
}
#: sinusoid slots per degree of freedom in the FMU
N_SLOTS = 3
UNUSED_PERIOD = 10.0


def resolve_path(value: str, base_dir=None) -> str:
    """A file parameter as a local path: ``file://`` URIs decoded, relative names joined to
    base_dir (default: the current directory)."""
    text = str(value)
    if text.startswith("file:"):
        text = unquote(urlparse(text).path)
    if not os.path.isabs(text):
        text = os.path.join(base_dir or os.getcwd(), text)
    return text


def _get(values: dict, name: str):
    return values.get(name, DEFAULTS.get(name))


def _choice(values, name, allowed):
    v = str(_get(values, name)).strip().lower()
    if v == "pm":
        v = "pierson-moskowitz"
    if v not in allowed:
        raise ParameterError(f"parameter '{name}' = {_get(values, name)!r} is invalid: must be one of "
                             f"{', '.join(allowed)}")
    return v


def _number(values, name, ok, requirement, default=None, integer=False):
    return number_parameter(values, name, DEFAULTS.get(name, default), ok, requirement, integer)


def sinusoids(values: dict, n_slots: int | None = N_SLOTS):
    """The used sinusoid slots (amplitude != 0) as Sinusoid components; n_slots None: any
    k up to 99 (the reference engine reads whatever a parameter set binds)."""
    comps = []
    for dof in DOFS:
        for k in range(1, (n_slots or 99) + 1):
            key = f"{dof}_amplitude_{k}"
            a = _number(values, key, lambda v: True, "finite", 0.0)
            if a != 0.0:
                period = _number(values, f"{dof}_period_{k}", lambda v: v > 0.0,
                                 f"finite and > 0 (since {key} is not 0)", UNUSED_PERIOD)
                phase = _number(values, f"{dof}_phase_{k}", lambda v: True, "finite", 0.0)
                comps.append(Sinusoid(dof, a, period, phase))
    return tuple(comps)


class PrescribedMotion:
    """A ship motion with ``evaluate(t) -> ShipState`` and ``elevation(t)`` (m, positive up;
    0 unless the source is a sea), at the Froude scale of its parameters."""

    def __init__(self, motion, source: str, lam: float = 1.0, sea=None, parameters=None):
        self.source = source
        #: the FMU parameters [(name, value)] that describe this motion (for system files)
        self.parameters = list(parameters or [])
        self.lam = lam
        self.full_scale = motion
        self.sea = sea
        self._motion = motion if lam == 1.0 else ScaledMotion(motion, lam)
        self._sq = math.sqrt(lam)

    def evaluate(self, t: float) -> ShipState:
        if self.lam == 1.0:
            return self._motion.evaluate(t)
        try:
            return self._motion.evaluate(t)
        except RecordEndError as exc:  # name both clocks: the record's and the simulation's
            raise RecordEndError(exc.path, exc.record_time, exc.end, model_time=float(t)) from None

    def breakpoints(self) -> tuple[float, ...]:
        """Times where the motion's second derivative jumps (the cubic ramp's end), at
        this motion's scale: an adaptive integrator stops there."""
        bp = getattr(self.full_scale, "breakpoints", None)
        return tuple(self._sq * t for t in bp()) if bp else ()

    def elevation(self, t: float) -> float:
        if self.sea is None:
            return 0.0
        return self.lam * self.sea.elevation(float(t) / self._sq)

    def __repr__(self):
        return f"PrescribedMotion(source={self.source!r}, lam={self.lam!r}, {self.full_scale!r})"


def motion_from_parameters(values: dict, *, base_dir=None, n_slots: int | None = N_SLOTS) -> PrescribedMotion:
    """Build the motion the parameters describe (module docstring); a bad or missing item
    raises ParameterError naming the parameter (and the file, for data files)."""
    from dualcrane.core.motion import seaway as sw
    source = _choice(values, "motion_source", SOURCES)
    ramp = _number(values, "ramp_time", lambda v: v >= 0.0, "finite and >= 0")
    shape = _choice(values, "ramp_shape", RAMP_SHAPES)
    lam = _number(values, "froude_scale", lambda v: v > 0.0, "finite and > 0 (1 = full scale, 1/32 = the lab model)")
    if shape != "quintic" and source != "sinusoids":
        # the seaway and recorded cores ramp with the quintic smoothstep only
        raise ParameterError(f"parameter 'ramp_shape' = {shape!r} is invalid with motion_source {source!r}: "
                             "the cubic ramp is available for motion_source 'sinusoids' only")
    sea = None
    used = ([("motion_source", source), ("ramp_time", ramp)] + ([("ramp_shape", shape)] if shape != "quintic" else [])
            + ([("froude_scale", lam)] if lam != 1.0 else []))
    if source == "sinusoids":
        motion = ShipMotion(sinusoids(values, n_slots), ramp, shape)
        used = parameters_of(motion, lam) if n_slots else used
    elif source == "seaway":
        kind = _choice(values, "spectrum", SPECTRA)
        hs = _number(values, "Hs", lambda v: v > 0.0, "finite and > 0")
        tp = _number(values, "Tp", lambda v: v > 0.0, "finite and > 0")
        if kind == "jonswap":
            gamma = _number(values, "gamma", lambda v: v >= 1.0, "finite and >= 1")
            spectrum = sw.Jonswap(hs, tp, gamma)
        else:
            gamma = 1.0
            spectrum = sw.PiersonMoskowitz(hs, tp)
        seed = _number(values, "seed", lambda v: v >= 0, "an integer >= 0", integer=True)
        n = _number(values, "n_components", lambda v: 1 <= v <= 100000, "an integer in 1..100000", integer=True)
        rao_file = str(_get(values, "rao_file") or "")
        rao = sw.RAO.from_csv(resolve_path(rao_file, base_dir)) if rao_file else sw.example_rao()
        motion = sea = sw.Seaway(spectrum, rao, n_components=n, seed=seed, ramp_time=ramp)
        used += [("spectrum", kind), ("Hs", hs), ("Tp", tp), ("gamma", gamma), ("seed", seed),
                 ("n_components", n), ("rao_file", rao_file)]
    else:
        path = str(_get(values, "record_file") or "")
        if not path:
            raise ParameterError("parameter 'record_file' is empty: motion_source 'recorded' needs a CSV file "
                                 "(time [s] and any of surge [m], heave [m], pitch [rad])")
        kind = _choice(values, "record_interpolation", INTERPOLATIONS)
        motion = RecordedMotion.from_csv(resolve_path(path, base_dir), kind=kind, ramp_time=ramp)
        used += [("record_file", path), ("record_interpolation", kind)]
    return PrescribedMotion(motion, source, lam, sea, used)


def parameters_of(motion: ShipMotion, lam: float = 1.0, n_slots: int = N_SLOTS) -> list:
    """The FMU parameters [(name, value)] of a sinusoidal ShipMotion (every slot listed,
    unused ones with amplitude 0) and its Froude scale; the inverse of
    motion_from_parameters for source 'sinusoids'."""
    slots = {dof: [] for dof in DOFS}
    for c in motion.components:
        slots[c.dof].append(c)
    out = []
    for dof, comps in slots.items():
        if len(comps) > n_slots:
            raise ParameterError(f"{len(comps)} {dof} components, ShipMotion.fmu has {n_slots} slots")
        for k in range(1, n_slots + 1):
            c = comps[k - 1] if k <= len(comps) else None
            out += [(f"{dof}_amplitude_{k}", float(c.amplitude) if c else 0.0),
                    (f"{dof}_period_{k}", float(c.period) if c else UNUSED_PERIOD),
                    (f"{dof}_phase_{k}", float(c.phase) if c else 0.0)]
    out.append(("ramp_time", float(motion.ramp_time)))
    if motion.ramp_shape != "quintic":  # listed only when not the default: shipped sets stay as they are
        out.append(("ramp_shape", motion.ramp_shape))
    if lam != 1.0:
        out.append(("froude_scale", float(lam)))
    return out


#: the actuator FMUs' drive parameters (LuffActuator, HoistActuator), read by
#: drive_from_parameters; defaults as the FMUs' start values (`dualcrane.core.actuators.Drive`)
DRIVE_PARAMETERS = ("bandwidth", "damping", "rate_limit", "acceleration_limit", "position_limits", "position_min",
                    "position_max", "position_limit_time", "fault_mode", "fault_time", "fault_factor")
#: the four actuator instances of the shipped systems, in the reference engine's order (beta1, beta2, Lh1, Lh2)
DRIVE_INSTANCES = ("luff1", "luff2", "hoist1", "hoist2")


def drive_from_parameters(values: dict) -> Drive:
    """The `Drive` (bandwidth, damping, limits, fault) one actuator FMU's parameters
    describe; an absent parameter has the FMU's start value.  The actuator FMU builds its
    drive with this, and the reference engine through `drives_from_values`, so both read
    the same parameters alike.  A bad value raises ParameterError in the FMU's words."""
    d = Drive()
    kw = {}
    for name in DRIVE_PARAMETERS:
        if name not in values:
            continue
        v = values[name]
        if name == "position_limits":
            try:
                v = parse_boolean(v)
            except ValueError:
                raise ParameterError(f"parameter 'position_limits' = {v!r} is invalid: must be true or false") from None
        elif name == "fault_mode":
            v = str(v)
        else:
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"parameter '{name}' = {v!r} is invalid: must be a number") from None
        kw[name] = v
    return Drive(**{**{n: getattr(d, n) for n in DRIVE_PARAMETERS}, **kw})


def drives_from_values(values: dict, instances=DRIVE_INSTANCES) -> tuple:
    """The four Drives of a system's parameter values {instance: {variable: value}}
    (instances luff1, luff2, hoist1, hoist2), for `dualcrane.engine.scenario.Scenario.drives`;
    a bad value raises ParameterError naming the instance."""
    out = []
    for inst in instances:
        try:
            out.append(drive_from_parameters(values.get(inst, {})))
        except ParameterError as exc:
            raise ParameterError(f"{inst}: {exc}") from None
    return tuple(out)


__all__ = ["SOURCES", "SPECTRA", "DEFAULTS", "PrescribedMotion", "motion_from_parameters", "parameters_of",
           "resolve_path", "sinusoids", "DRIVE_PARAMETERS", "DRIVE_INSTANCES", "drive_from_parameters", "drives_from_values"]
