"""Irregular seas: wave spectra, response amplitude operators (RAOs) and a seeded
random-phase realization of the wave elevation and of the ship's surge, heave and pitch.

Conventions (those of dualcrane, see `dualcrane.core.motion.sinusoids`): the ship-frame origin (point 1)
is the reference point; surge x positive towards the bow (crane 1), heave z positive
**down**, pitch theta positive **bow up**; the wave elevation eta is positive **up** (the
usual oceanographic sign) at the reference point.  Waves are long-crested head seas
(coming from the bow, travelling towards -x), zero forward speed, deep water
(k = omega^2 / g).

Spectra (one-sided, S(omega) in m^2 s/rad, so m0 = integral S d omega and Hs = 4 sqrt(m0)):

* Pierson-Moskowitz in (Hs, Tp):  S = 5/16 Hs^2 wp^4 / w^5 exp(-5/4 (wp/w)^4), wp = 2 pi / Tp
  (its m0 is exactly Hs^2/16);
* JONSWAP:  S = A S_PM(w) gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2)), sigma = 0.07 for
  w <= wp and 0.09 above; A is computed by quadrature so that 4 sqrt(m0) = Hs exactly.

Realization (`Seaway`): N components over the band [w_lo, w_hi] that holds
``energy_fraction`` of m0 (equal tails cut off, default 99 %), split into N equal bins of
width dw.  Component k has frequency w_k = w_lo + (k + 1/2 + jitter (u_k - 1/2)) dw with
u_k ~ U(0, 1) (the jitter keeps the record from repeating with period 2 pi / dw),
amplitude a_k = sqrt(2 S(w_k) dw) and phase phi_k ~ U(0, 2 pi); both u and phi are drawn,
in that order, from the splitmix64 generator of `SeawayRng` (defined bit for bit, so the
native ShipMotion FMU draws the same sea), so a seed fixes the signal everywhere.  Then

    eta(t) = r(t) sum_k a_k cos(w_k t + phi_k)
    q(t)   = r(t) sum_k a_k |H_q(w_k)| cos(w_k t + phi_k + arg H_q(w_k)),  q = x, z, theta

with r the quintic ramp of `dualcrane.core.motion.sinusoids.smoothstep` over ``ramp_time``; first and
second derivatives are analytic (product rule through the ramp), as in ShipMotion.

RAO tables (`RAO.from_csv`): frequencies as **omega in rad/s** (column ``omega_rad_s``,
strictly increasing), and per DOF an amplitude and a phase column named
``<dof>_amp_<unit>`` / ``<dof>_phase_<unit>``: surge and heave amplitudes in ``m_per_m``,
pitch in ``rad_per_m`` or ``deg_per_m``, phases in ``rad`` or ``deg``.  The phase is the
lead of the response over the wave elevation at the reference point (response =
amp * a cos(w t + phi + phase)).  Between table points amplitude and (unwrapped) phase
are interpolated linearly; a frequency outside the table is an error.

A table may hold several wave headings: a column ``heading_deg`` gives each row's heading
(deg; 180 = head seas, the waves coming from the bow and travelling towards -x, 0 =
following seas), and the rows of one heading have increasing omega.  `RAO.from_csv` then
reads the rows of the ``heading`` asked for (any order of the rows; a heading the table
lacks is refused naming the file and the headings it has; without ``heading`` a table of
one heading is read as it is, one of several is refused).  A table without the column is
a head-sea table (heading 180).  `rao_headings` lists a table's headings.  The heading
only chooses the RAOs: the sea stays long-crested and the planar model moves in surge,
heave and pitch alone (no sway, roll or yaw), so a beam-sea table's x, z, theta columns
are all that is used of it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from dualcrane.core.datafile import DataFileError, Table, check_increasing, read_table
from dualcrane.core.errors import ParameterError, check_finite, check_nonnegative, check_positive
from dualcrane.core.geometry import G_STANDARD
from dualcrane.core.motion.sinusoids import DOFS, ShipState, ramp

#: gravity of the deep-water dispersion relation omega^2 = g k, m/s^2 (the rig's constant)
G = G_STANDARD


# --- spectra -------------------------------------------------------------------------------

class Spectrum:
    """Base class: a one-sided wave spectrum S(omega), m^2 s/rad."""

    hs: float
    tp: float

    @property
    def omega_peak(self) -> float:
        return 2.0 * math.pi / self.tp

    def __call__(self, omega):
        raise NotImplementedError

    @property
    def m0(self) -> float:
        """Zeroth moment Hs^2 / 16, m^2 (both spectra are normalized to it)."""
        return self.hs * self.hs / 16.0

    def cumulative(self, omega):
        """Fraction of m0 below omega (numerical quadrature)."""
        wp = self.omega_peak
        w = float(omega)
        if w <= 0.0:
            return 0.0
        pts = [p for p in (0.5 * wp, wp, 1.5 * wp) if p < w]
        edges = [0.0] + pts + [w]
        from scipy.integrate import quad  # here: scipy.integrate costs 0.17 s to import, and most runs need none
        total = sum(quad(self, a, b, limit=200)[0] for a, b in zip(edges[:-1], edges[1:]))
        return total / self.m0

    def band(self, energy_fraction: float = 0.99):
        """(w_lo, w_hi) in rad/s with (1 - energy_fraction)/2 of m0 below w_lo and as much above w_hi."""
        from scipy.optimize import brentq
        if not 0.0 < energy_fraction < 1.0:
            raise ParameterError(f"energy_fraction={energy_fraction!r} must be in (0, 1)")
        tail = 0.5 * (1.0 - energy_fraction)
        wp = self.omega_peak
        lo = brentq(lambda w: self.cumulative(w) - tail, 1e-3 * wp, wp, xtol=1e-10 * wp)
        hi = brentq(lambda w: self.cumulative(w) - (1.0 - tail), wp, 1e3 * wp, xtol=1e-10 * wp)
        return lo, hi


def _pm_shape_scalar(w: float, hs: float, wp: float) -> float:
    if not w > 0.0:
        return 0.0
    wr = wp / w
    return 5.0 / 16.0 * hs * hs / wp * wr ** 5 * math.exp(-1.25 * wr ** 4)


def _elementwise(f, omega, *args):
    """f of a scalar (a float back) or elementwise of an array: the spectra are evaluated
    with the math module (the C library), not numpy's SIMD exp and power, which differ in
    the last bit for a few per cent of the arguments; the band edge is a root on the flat
    tail of the cumulative spectrum, so one ulp there moves the phases of a long run by
    1e-11 -- and the native ShipMotion FMU evaluates them with the C library."""
    w = np.asarray(omega, dtype=float)
    if w.ndim == 0:
        return f(float(w), *args)
    return np.fromiter((f(float(v), *args) for v in w.ravel()), dtype=float, count=w.size).reshape(w.shape)


def _pm_shape(omega, hs, wp):
    """5/16 Hs^2 / wp (wp/w)^5 exp(-5/4 (wp/w)^4), 0 for w <= 0 (Pierson-Moskowitz shape)."""
    return _elementwise(_pm_shape_scalar, omega, float(hs), float(wp))


def _jonswap_raw_scalar(w, hs, wp, gamma, sigma_low, sigma_high):
    sigma = sigma_low if w <= wp else sigma_high
    d = w - wp
    return _pm_shape_scalar(w, hs, wp) * gamma ** math.exp(-(d * d) / (2.0 * sigma * sigma * wp * wp))


# --- The random numbers of a sea (splitmix64) ---------------------------------------------
# Defined bit for bit so that the Python core and the native ShipMotion FMU
# (fmus/ship_motion/native/seaway.c, sea_rng_next) draw the same sea from the same seed:
# the 64-bit state starts at seed mod 2^64; each draw adds 0x9E3779B97F4A7C15 and returns
# mix(state) = z ^ (z >> 31) with z = (s ^ (s >> 30)) * 0xBF58476D1CE4E5B9,
# z = (z ^ (z >> 27)) * 0x94D049BB133111EB (mod 2^64); the double is (z >> 11) 2^-53.
# A sea of N components draws the N frequency jitters first, then the N phases 2 pi v.
# Check value: seed 1234567 gives 6457827717110365317 as its first draw.

_SM_GAMMA = 0x9E3779B97F4A7C15
_SM_MIX1 = 0xBF58476D1CE4E5B9
_SM_MIX2 = 0x94D049BB133111EB
_MASK = (1 << 64) - 1


def splitmix64(seed: int, count: int, start: int = 0) -> np.ndarray:
    """Outputs start+1 .. start+count of splitmix64 with initial state seed mod 2**64
    (uint64): state_k = seed + k GAMMA, z = mix(state_k)."""
    k = np.arange(start + 1, start + count + 1, dtype=np.uint64)
    z = np.uint64(int(seed) & _MASK) + k * np.uint64(_SM_GAMMA)          # wraps mod 2**64
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_SM_MIX1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_SM_MIX2)
    return z ^ (z >> np.uint64(31))


def to_unit(z: np.ndarray) -> np.ndarray:
    """(z >> 11) * 2**-53: the top 53 bits as a double in [0, 1) (exact)."""
    return (z >> np.uint64(11)).astype(np.float64) * (2.0 ** -53)


class SeawayRng:
    """The two methods of numpy.random.Generator that Seaway uses, on splitmix64."""

    def __init__(self, seed: int):
        self.seed = int(seed) & _MASK
        self.drawn = 0

    def random(self, n: int) -> np.ndarray:
        u = to_unit(splitmix64(self.seed, int(n), self.drawn))
        self.drawn += int(n)
        return u

    def uniform(self, low: float, high: float, n: int) -> np.ndarray:
        return low + (high - low) * self.random(n)


@dataclass(frozen=True)
class PiersonMoskowitz(Spectrum):
    """Pierson-Moskowitz spectrum of significant wave height ``hs`` (m) and peak period ``tp`` (s)."""

    hs: float
    tp: float

    def __post_init__(self):
        check_positive("hs", self.hs)
        check_positive("tp", self.tp)

    def __call__(self, omega):
        return _pm_shape(omega, self.hs, self.omega_peak)

    def cumulative(self, omega):
        w = float(omega)
        return 0.0 if w <= 0.0 else math.exp(-1.25 * (self.omega_peak / w) ** 4)


@dataclass(frozen=True)
class Jonswap(Spectrum):
    """JONSWAP spectrum (Hs m, Tp s, peak enhancement gamma >= 1, sigma 0.07 / 0.09),
    normalized by quadrature so that 4 sqrt(m0) = Hs."""

    hs: float
    tp: float
    gamma: float = 3.3
    sigma_low: float = 0.07
    sigma_high: float = 0.09
    _norm: float = field(default=1.0, init=False, repr=False, compare=False)

    def __post_init__(self):
        check_positive("hs", self.hs)
        check_positive("tp", self.tp)
        if check_finite("gamma", self.gamma) < 1.0:
            raise ParameterError(f"parameter gamma={self.gamma!r} must be >= 1")
        check_positive("sigma_low", self.sigma_low)
        check_positive("sigma_high", self.sigma_high)
        from scipy.integrate import quad  # (imported here, see `cumulative`)
        wp = self.omega_peak
        f = lambda w: float(self._raw(np.array([w]))[0])  # noqa: E731
        m0 = quad(f, 0.0, wp, limit=200)[0] + quad(f, wp, 3.0 * wp, limit=200)[0] + quad(f, 3.0 * wp, np.inf, limit=200)[0]
        object.__setattr__(self, "_norm", self.m0 / m0)

    def _raw(self, w):
        return _elementwise(_jonswap_raw_scalar, w, float(self.hs), float(self.omega_peak), float(self.gamma),
                            float(self.sigma_low), float(self.sigma_high))

    @property
    def normalization(self) -> float:
        """A, the factor that makes 4 sqrt(m0) = Hs (about 1 - 0.287 ln gamma)."""
        return self._norm

    def __call__(self, omega):
        out = self._norm * self._raw(omega)
        return out if np.ndim(omega) else float(out)


# --- response amplitude operators ----------------------------------------------------------

_AMP_UNITS = {"surge": {"m_per_m": 1.0}, "heave": {"m_per_m": 1.0},
              "pitch": {"rad_per_m": 1.0, "deg_per_m": math.pi / 180.0}}
_PHASE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
OMEGA_COLUMN = "omega_rad_s"
HEADING_COLUMN = "heading_deg"
#: the heading of a table without a heading column: head seas (waves from the bow)
HEAD_SEAS_DEG = 180.0
#: two headings (deg) closer than this are the same (tables print them with few digits)
HEADING_TOL_DEG = 1e-9


def same_heading(a: float, b: float) -> bool:
    """a and b (deg) are the same direction (modulo 360)."""
    return abs((float(a) - float(b) + 180.0) % 360.0 - 180.0) <= HEADING_TOL_DEG


def _headings_of(t) -> list:
    """The distinct headings of a table in the order they first appear ([180] without the column)."""
    if HEADING_COLUMN not in t.columns:
        return [HEAD_SEAS_DEG]
    out = []
    for h in t.column(HEADING_COLUMN):
        if not any(same_heading(h, g) for g in out):
            out.append(float(h))
    return out


def _headings_text(headings) -> str:
    return ", ".join(f"{h:g}" for h in headings) + " deg"


def rao_headings(path) -> list:
    """The wave headings (deg) of the RAO table ``path``, in file order: the distinct values
    of its ``heading_deg`` column, or [180] (head seas) for a table without one."""
    return _headings_of(read_table(path, "RAO table"))


def _select_heading(t, heading):
    """(the rows of ``t`` at ``heading`` as a table without the heading column, heading)."""
    headings = _headings_of(t)
    if HEADING_COLUMN not in t.columns:
        if heading is not None and not same_heading(heading, HEAD_SEAS_DEG):
            raise DataFileError(t.path, f"no wave heading {heading:g} deg: the table has no {HEADING_COLUMN!r} "
                                        f"column, so it holds head seas only ({HEAD_SEAS_DEG:g} deg)")
        return t, HEAD_SEAS_DEG
    if heading is None:
        if len(headings) > 1:
            raise DataFileError(t.path, f"the table has {len(headings)} wave headings ({_headings_text(headings)}); "
                                        "choose one (the heading to read)", None, HEADING_COLUMN)
        heading = headings[0]
    if not any(same_heading(heading, h) for h in headings):
        raise DataFileError(t.path, f"no wave heading {heading:g} deg; the table has {_headings_text(headings)}",
                            None, HEADING_COLUMN)
    keep = np.array([same_heading(h, heading) for h in t.column(HEADING_COLUMN)])
    j = t.columns.index(HEADING_COLUMN)
    cols = [c for c in t.columns if c != HEADING_COLUMN]
    data = np.delete(t.data[keep], j, axis=1)
    chosen = next(h for h in headings if same_heading(h, heading))
    return Table(t.path, cols, data, t.lines[keep], t.header_line), chosen


@dataclass(frozen=True, eq=False)
class RAO:
    """Response amplitude operators per unit wave amplitude at the frequencies ``omega``
    (rad/s, increasing): ``amplitude[dof]`` (m/m or rad/m) and ``phase[dof]`` (rad)."""

    omega: np.ndarray
    amplitude: dict
    phase: dict
    source: str = ""
    heading: float = HEAD_SEAS_DEG  # deg, 180 = head seas (module docstring)

    def __post_init__(self):
        w = np.asarray(self.omega, dtype=float)
        if w.ndim != 1 or w.size < 2 or np.any(np.diff(w) <= 0) or w[0] <= 0 or not np.all(np.isfinite(w)):
            raise ParameterError("RAO omega must be at least two positive, finite, strictly increasing values")
        object.__setattr__(self, "omega", w)
        amp, ph = {}, {}
        for dof in DOFS:
            if dof not in self.amplitude or dof not in self.phase:
                raise ParameterError(f"RAO has no {dof} amplitude/phase")
            a = np.asarray(self.amplitude[dof], dtype=float)
            p = np.asarray(self.phase[dof], dtype=float)
            if a.shape != w.shape or p.shape != w.shape:
                raise ParameterError(f"RAO {dof}: amplitude and phase need {w.size} values")
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(p))) or np.any(a < 0):
                raise ParameterError(f"RAO {dof}: amplitudes must be finite and >= 0, phases finite")
            amp[dof], ph[dof] = a, p
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "phase", ph)
        object.__setattr__(self, "_unwrapped", {d: np.unwrap(ph[d]) for d in DOFS})

    @property
    def omega_range(self):
        return float(self.omega[0]), float(self.omega[-1])

    def __call__(self, dof: str, omega):
        """Interpolated (amplitude, phase) of ``dof`` at ``omega`` (rad/s)."""
        if dof not in DOFS:
            raise ParameterError(f"dof={dof!r} is not one of {DOFS}")
        w = np.asarray(omega, dtype=float)
        lo, hi = self.omega_range
        if np.any(w < lo * (1 - 1e-12)) or np.any(w > hi * (1 + 1e-12)):
            bad = w[(w < lo) | (w > hi)].ravel()[0]
            raise ParameterError(f"RAO{' ' + self.source if self.source else ''}: omega={bad:.6g} rad/s is outside "
                                 f"the table [{lo:.6g}, {hi:.6g}] rad/s")
        return (np.interp(w, self.omega, self.amplitude[dof]),
                np.interp(w, self.omega, self._unwrapped[dof]))

    def complex(self, dof: str, omega):
        a, p = self(dof, omega)
        return a * np.exp(1j * p)

    @classmethod
    def from_csv(cls, path, heading: float | None = None) -> "RAO":
        """Read a table in the format of the module docstring, at ``heading`` (deg) if it has
        several (see there); errors name file, line, column."""
        t, heading = _select_heading(read_table(path, "RAO table"), heading)
        cols = t.columns
        if OMEGA_COLUMN not in cols:
            hint = (" (frequencies must be given as omega in rad/s: omega_rad_s = 2 pi / period)"
                    if any(c.startswith("period") for c in cols) else "")
            raise DataFileError(t.path, f"missing column {OMEGA_COLUMN!r}{hint}; header is {','.join(cols)}", None,
                                OMEGA_COLUMN)
        known = {OMEGA_COLUMN}
        amp, ph = {}, {}
        for dof in DOFS:
            for kind, units, out in (("amp", _AMP_UNITS[dof], amp), ("phase", _PHASE_UNITS, ph)):
                prefix = f"{dof}_{kind}_"
                found = [c for c in cols if c.startswith(prefix)]
                if not found:
                    raise DataFileError(t.path, f"missing column {prefix}<unit> (units: {', '.join(units)})",
                                        None, prefix + next(iter(units)))
                if len(found) > 1:
                    raise DataFileError(t.path, f"{dof} {kind} given twice: {found}", None, found[1])
                c = found[0]
                unit = c[len(prefix):]
                if unit not in units:
                    raise DataFileError(t.path, f"unknown unit {unit!r} (known: {', '.join(units)})", None, c)
                known.add(c)
                v = t.column(c) * units[unit]
                if kind == "amp" and np.any(v < 0):
                    i = int(np.nonzero(v < 0)[0][0])
                    raise DataFileError(t.path, f"negative amplitude {float(t.data[i, cols.index(c)])!r}", t.line_of(i), c)
                out[dof] = v
        extra = [c for c in cols if c not in known]
        if extra:
            raise DataFileError(t.path, f"unknown column {extra[0]!r}", None, extra[0])
        check_increasing(t, OMEGA_COLUMN)
        w = t.column(OMEGA_COLUMN)
        if w[0] <= 0:
            raise DataFileError(t.path, f"omega must be > 0, got {w[0]!r}", t.line_of(0), OMEGA_COLUMN)
        return cls(w, amp, ph, source=os.fspath(path), heading=heading)

    def to_csv(self, path, comment: str = "", digits: int = 12) -> None:
        """Write the table (rad units, one heading, no heading column) with ``comment`` lines
        prefixed by '# '; ``digits`` significant digits (17: read back bit for bit)."""
        with open(path, "w", encoding="utf-8") as f:
            for line in comment.splitlines():
                f.write(f"# {line}".rstrip() + "\n")
            f.write(",".join([OMEGA_COLUMN, "surge_amp_m_per_m", "surge_phase_rad", "heave_amp_m_per_m",
                              "heave_phase_rad", "pitch_amp_rad_per_m", "pitch_phase_rad"]) + "\n")
            for i, w in enumerate(self.omega):
                vals = [w] + [v for d in DOFS for v in (self.amplitude[d][i], self.phase[d][i])]
                f.write(",".join(f"{v:.{digits}g}" for v in vals) + "\n")


def box_barge_rao(omega, length: float = 120.0, beam: float = 24.0, draft: float = 6.0,
                  heave_damping: float = 0.15, pitch_damping: float = 0.15, g: float = G) -> RAO:
    """Head-sea RAOs of a rectangular box barge (L x B x T, m), zero speed, deep water.

    Only Froude-Krylov pressures of the incident wave eta = a cos(w t + k x), k = w^2/g,
    are integrated over the box (no diffraction or radiation analysis); u = kL/2:

    * heave (up):  F3 = rho g B L a e^(-kT) sin(u)/u, C33 = rho g B L, mass m = rho L B T,
      added mass a33 = rho pi B^2 L / 8 (half-circle section of diameter B), damping
      b33 = 2 zeta33 sqrt(C33 (m + a33)):  H_up = e^(-kT) sinc(u) C33 / (C33 - (m + a33) w^2 + i w b33);
      z is down, so H_z = -H_up (long waves: amplitude 1, phase pi);
    * pitch (bow up):  M5 = i rho g B a e^(-kT) I(k), I(k) = 2 (sin u / k^2 - L cos u / (2k)),
      C55 = rho g B L^3/12 (waterplane only, GM_L ~ BM_L for L >> T), I55 = m L^2/12,
      a55 = a33 L^2/12, b55 from zeta55:  H_theta = M5 / (C55 - (I55 + a55) w^2 + i w b55)
      (long waves: the wave slope, amplitude k, phase pi/2);
    * surge:  the Froude-Krylov force on the end faces, F1 = -2i rho g B a sin(u)(1 - e^(-kT))/k,
      with the diffraction force taken at its long-wave value a11/m F1, so the added mass
      cancels and m x'' = F1:  H_x = i sinc(u) (1 - e^(-kT))/(kT) (long waves: the water
      particle's horizontal excursion, amplitude 1, phase pi/2).

    The damping ratios are assumptions (no radiation-damping computation); rho cancels.
    Illustrative only: this is not a model of the T-ACS ship of the dissertation.
    """
    w = np.asarray(omega, dtype=float)
    L, B, T = (check_positive(n, v) for n, v in (("length", length), ("beam", beam), ("draft", draft)))
    k = w * w / g
    u = 0.5 * k * L
    sinc = np.sinc(u / math.pi)
    att = np.exp(-k * T)
    # per unit rho: stiffness, mass, added mass
    C33, m, a33 = g * B * L, L * B * T, math.pi * B * B * L / 8.0
    b33 = 2.0 * heave_damping * math.sqrt(C33 * (m + a33))
    H_up = att * sinc * C33 / (C33 - (m + a33) * w * w + 1j * w * b33)
    H_z = -H_up
    C55, J55 = g * B * L ** 3 / 12.0, (m + a33) * L * L / 12.0
    b55 = 2.0 * pitch_damping * math.sqrt(C55 * J55)
    Ik = 2.0 * (np.sin(u) / (k * k) - 0.5 * L * np.cos(u) / k)
    H_th = 1j * g * B * att * Ik / (C55 - J55 * w * w + 1j * w * b55)
    H_x = 1j * sinc * (-np.expm1(-k * T)) / (k * T)
    amp = {"surge": np.abs(H_x), "heave": np.abs(H_z), "pitch": np.abs(H_th)}
    ph = {"surge": np.angle(H_x), "heave": np.angle(H_z), "pitch": np.angle(H_th)}
    return RAO(w, amp, ph, source=f"box barge L={L:g} m, B={B:g} m, T={T:g} m")


BOX_BARGE_COMMENT = """\
Example RAO table: rectangular box barge, L = 120 m, B = 24 m, T = 6 m, head seas, zero speed, deep water.
Computed by dualcrane.core.motion.seaway.box_barge_rao (see its docstring and data/README.md): Froude-Krylov
pressure integration over the box, added mass a33 = rho pi B^2 L / 8, assumed damping ratios 0.15
(heave, pitch); surge with the long-wave diffraction force. An approximation, not a hydrodynamic
analysis and not the dissertation's T-ACS ship.
Conventions: omega in rad/s; per unit wave amplitude (eta positive up at the ship-frame origin);
response = amp * a * cos(omega t + phi + phase); surge + towards the bow, heave + DOWN, pitch + bow up."""


def write_box_barge_table(path) -> RAO:
    """(Re)generate ``data/rao_box_barge.csv``: omega = 0.05 .. 5 rad/s in steps of 0.05."""
    rao = box_barge_rao(np.round(np.arange(1, 101) * 0.05, 10))
    rao.to_csv(path, BOX_BARGE_COMMENT)
    return rao


def example_rao_path() -> str:
    """Path of the shipped box-barge table: the first ``data/rao_box_barge.csv`` along the
    package's search path (inside an FMU the live vendored copy comes first, see
    `dualcrane.fmu.runtime.use_vendored`)."""
    import dualcrane
    for d in dualcrane.__path__:
        p = os.path.join(d, "core", "data", "rao_box_barge.csv")
        if os.path.isfile(p):
            return p
    raise DataFileError("dualcrane/core/data/rao_box_barge.csv", "the shipped example RAO table is missing from the "
                                                             f"package (searched {list(dualcrane.__path__)})")


def example_rao() -> RAO:
    """The shipped box-barge RAO table (`write_box_barge_table`)."""
    return RAO.from_csv(str(example_rao_path()))


# --- realization ---------------------------------------------------------------------------

class Seaway:
    """A seeded irregular sea and the ship motion it causes; ``evaluate(t) -> ShipState``
    like `dualcrane.core.motion.sinusoids.ShipMotion`, plus ``elevation(t)``.

    spectrum: a Spectrum; rao: an RAO (None: elevation only, the ship stays still);
    n_components: N; seed: int for `SeawayRng` (splitmix64); omega_range: (w_lo, w_hi) in
    rad/s, default ``spectrum.band(energy_fraction)``; jitter in [0, 1]: fraction of a bin
    over which each frequency is moved at random; dofs: the motions to include;
    ramp_time (s): quintic ramp-in multiplying elevation and motions alike.
    """

    def __init__(self, spectrum: Spectrum, rao: RAO | None = None, *, n_components: int = 200, seed: int = 0,
                 omega_range=None, energy_fraction: float = 0.99, jitter: float = 1.0, dofs=DOFS,
                 ramp_time: float = 5.0):
        if int(n_components) != n_components or n_components < 1:
            raise ParameterError(f"parameter n_components={n_components!r} must be a positive integer")
        if not 0.0 <= check_finite("jitter", jitter) <= 1.0:
            raise ParameterError(f"parameter jitter={jitter!r} must be in [0, 1]")
        for d in dofs:
            if d not in DOFS:
                raise ParameterError(f"dofs: {d!r} is not one of {DOFS}")
        self.spectrum = spectrum
        self.rao = rao
        self.seed = seed
        self.dofs = tuple(dofs)
        self.ramp_time = check_nonnegative("ramp_time", ramp_time)
        lo, hi = spectrum.band(energy_fraction) if omega_range is None else (float(omega_range[0]), float(omega_range[1]))
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ParameterError(f"omega_range=({lo!r}, {hi!r}) must satisfy 0 < w_lo < w_hi")
        if rao is not None and self.dofs:
            rlo, rhi = rao.omega_range
            if lo < rlo or hi > rhi:
                raise ParameterError(
                    f"the sea's frequency band [{lo:.4g}, {hi:.4g}] rad/s is not inside the RAO table "
                    f"[{rlo:.4g}, {rhi:.4g}] rad/s{' (' + rao.source + ')' if rao.source else ''}; "
                    "pass omega_range or a smaller energy_fraction, or extend the table")
        n = int(n_components)
        rng = SeawayRng(seed)
        u = rng.random(n)
        phi = rng.uniform(0.0, 2.0 * math.pi, n)
        dw = (hi - lo) / n
        self.omega_range = (lo, hi)
        self.d_omega = dw
        self.omega = lo + (np.arange(n) + 0.5 + jitter * (u - 0.5)) * dw
        self.amplitude = np.sqrt(2.0 * spectrum(self.omega) * dw)
        self.phase = phi
        # rows: elevation, then x, z, theta
        A = np.zeros((4, n))
        P = np.zeros((4, n))
        A[0], P[0] = self.amplitude, phi
        for i, d in enumerate(DOFS):
            if rao is not None and d in self.dofs:
                ra, rp = rao(d, self.omega)
                A[i + 1], P[i + 1] = self.amplitude * ra, phi + rp
        self._A, self._P = A, P
        self._Aw, self._Aww = A * self.omega, A * self.omega ** 2
        # cos(w t + P) = cos(w t) cos P - sin(w t) sin P: one matrix-vector product per
        # instant gives values and derivatives of all four rows (rows 0-3 value, 4-7 first,
        # 8-11 second derivative) from [cos(w t), sin(w t)].
        C, S = A * np.cos(P), A * np.sin(P)
        w = self.omega
        self._K = np.vstack([np.hstack([C, -S]), np.hstack([-S * w, -C * w]), np.hstack([-C * w * w, S * w * w])])

    @property
    def hs_realized(self) -> float:
        """4 sqrt(sum a_k^2 / 2): the Hs of this set of components (a long record's value)."""
        return 4.0 * math.sqrt(0.5 * float(np.sum(self.amplitude ** 2)))

    def _series(self, t: float):
        """Rows (eta, x, z, theta) as (value, first, second derivative) lists at scalar t."""
        wt = self.omega * t
        q = (self._K @ np.concatenate((np.cos(wt), np.sin(wt)))).tolist()
        r, dr, ddr = ramp(t, self.ramp_time)
        return [(r * q[i], dr * q[i] + r * q[i + 4], ddr * q[i] + 2.0 * dr * q[i + 4] + r * q[i + 8])
                for i in range(4)]

    def evaluate(self, t: float) -> ShipState:
        _, x, z, th = self._series(float(t))
        return ShipState(*x, *z, *th)

    def elevation(self, t, derivatives: bool = False):
        """eta(t) in m, positive up, for a scalar or an array t; with ``derivatives`` also
        eta' and eta''."""
        ts = np.asarray(t, dtype=float)
        out = np.empty((3,) + ts.shape)
        flat = ts.ravel()
        o3 = out.reshape(3, -1)
        chunk = max(1, 2 ** 20 // self.omega.size)
        for i in range(0, flat.size, chunk):
            tt = flat[i:i + chunk]
            arg = np.outer(tt, self.omega) + self._P[0]
            c = np.cos(arg)
            v = c @ self._A[0]
            if derivatives:
                vd = -(np.sin(arg) @ self._Aw[0])
                vdd = -(c @ self._Aww[0])
            else:
                vd = vdd = np.zeros_like(v)
            r, dr, ddr = ramp(tt, self.ramp_time)
            o3[0, i:i + chunk] = r * v
            o3[1, i:i + chunk] = dr * v + r * vd
            o3[2, i:i + chunk] = ddr * v + 2.0 * dr * vd + r * vdd
        if ts.ndim == 0:
            out = out.reshape(3)
            return (float(out[0]), float(out[1]), float(out[2])) if derivatives else float(out[0])
        return (out[0], out[1], out[2]) if derivatives else out[0]

    def motion(self, t):
        """Ship motion for an array of times: dict x, x_dot, ..., theta_ddot of arrays."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        keys = ("x", "x_dot", "x_ddot", "z", "z_dot", "z_ddot", "theta", "theta_dot", "theta_ddot")
        out = {k: np.empty(ts.shape) for k in keys}
        chunk = max(1, 2 ** 19 // self.omega.size)
        for i in range(0, ts.size, chunk):
            tt = ts[i:i + chunk]
            r, dr, ddr = ramp(tt, self.ramp_time)
            for j, q in enumerate(("x", "z", "theta")):
                arg = np.outer(tt, self.omega) + self._P[j + 1]
                c, s = np.cos(arg), np.sin(arg)
                v, vd, vdd = c @ self._A[j + 1], -(s @ self._Aw[j + 1]), -(c @ self._Aww[j + 1])
                out[q][i:i + chunk] = r * v
                out[q + "_dot"][i:i + chunk] = dr * v + r * vd
                out[q + "_ddot"][i:i + chunk] = ddr * v + 2.0 * dr * vd + r * vdd
        return out
