"""Irregular seas: spectra, the random-phase realization, RAO tables (dualcrane.core.motion.seaway)."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import get_window, welch

from dualcrane.core.datafile import DataFileError
from dualcrane.core.errors import ParameterError
from dualcrane.core.motion.seaway import (RAO, Jonswap, PiersonMoskowitz, Seaway, box_barge_rao, example_rao,
                              example_rao_path)
from dualcrane.core.motion.sinusoids import ShipState

FS = 2.0              # Hz, sampling of the long records (Nyquist 6.3 rad/s, above every band)
RECORD = 3 * 3600.0   # s
NPERSEG = 256         # Welch segments: resolution 2 pi FS / NPERSEG = 0.049 rad/s
#: Welch estimate vs the expected Welch estimate, over the band where S > 5 % of its peak:
#: largest pointwise relative error and rms relative error.  (Measured over 8 seeds with
#: 1000 components: at most 10 % and 5.2 %.)
TOL_POINT, TOL_RMS = 0.20, 0.08


def welch_expected(spec, fs, nperseg, nfft=2 ** 17):
    """What Welch's method (Hann window) returns on average for a process of spectrum
    ``spec``: the one-sided density in m^2/Hz, i.e. 2 pi S(2 pi f) convolved with the
    window's spectral kernel |W(nu)|^2 / (fs sum w^2)."""
    w = get_window("hann", nperseg)
    K = np.abs(np.fft.fft(w, nfft)) ** 2 / (fs * np.sum(w ** 2))
    f = np.fft.fftfreq(nfft, 1.0 / fs)
    S2 = 0.5 * 2 * np.pi * spec(2 * np.pi * np.abs(f))  # two-sided
    P2 = np.real(np.fft.ifft(np.fft.fft(S2) * np.fft.fft(K))) * fs / nfft
    return 2.0 * P2[:: nfft // nperseg][: nperseg // 2 + 1]


@pytest.fixture(scope="module", params=["PM", "JONSWAP"])
def record(request):
    spec = PiersonMoskowitz(2.0, 9.0) if request.param == "PM" else Jonswap(2.0, 9.0, 3.3)
    sea = Seaway(spec, n_components=1000, seed=1, ramp_time=0.0)
    t = np.arange(0.0, RECORD, 1.0 / FS)
    return spec, sea, sea.elevation(t)


# --- spectra ---------------------------------------------------------------------------------

@pytest.mark.parametrize("spec", [PiersonMoskowitz(3.0, 10.0), Jonswap(3.0, 10.0, 3.3), Jonswap(1.5, 7.0, 6.0)])
def test_spectra_are_normalized_to_hs(spec):
    wp = spec.omega_peak
    m0 = sum(quad(spec, a, b, limit=200)[0] for a, b in ((0, wp), (wp, 3 * wp), (3 * wp, np.inf)))
    assert 4.0 * math.sqrt(m0) == pytest.approx(spec.hs, rel=1e-7)
    w = np.linspace(0.3 * wp, 3 * wp, 20001)
    assert w[np.argmax(spec(w))] == pytest.approx(wp, rel=1e-3)
    lo, hi = spec.band(0.99)
    assert spec.cumulative(lo) == pytest.approx(0.005, abs=1e-6)
    assert spec.cumulative(hi) == pytest.approx(0.995, abs=1e-6)


def test_jonswap_reduces_to_pm_and_normalization_is_close_to_the_usual_fit():
    w = np.linspace(0.2, 3.0, 50)
    assert np.allclose(Jonswap(2.0, 8.0, 1.0)(w), PiersonMoskowitz(2.0, 8.0)(w), rtol=1e-7)
    assert Jonswap(2.0, 8.0, 3.3).normalization == pytest.approx(1 - 0.287 * math.log(3.3), rel=0.01)
    with pytest.raises(ParameterError, match="gamma"):
        Jonswap(2.0, 8.0, 0.5)
    with pytest.raises(ParameterError, match="hs"):
        PiersonMoskowitz(-1.0, 8.0)


# --- the realization -------------------------------------------------------------------------

def test_elevation_spectrum_matches_target(record):
    spec, sea, eta = record
    f, P = welch(eta, fs=FS, nperseg=NPERSEG)
    E = welch_expected(spec, FS, NPERSEG)
    target = 2 * np.pi * spec(2 * np.pi * f)
    lo, hi = sea.omega_range
    df = 2 * FS / NPERSEG  # stay two bins inside the realized band (the 0.5 % tails are cut off)
    band = (target > 0.05 * target.max()) & (f > lo / (2 * np.pi) + df) & (f < hi / (2 * np.pi) - df)
    assert band.sum() >= 10
    rel = P[band] / E[band] - 1.0
    assert np.max(np.abs(rel)) < TOL_POINT
    assert math.sqrt(np.mean(rel ** 2)) < TOL_RMS
    # energy outside the realized band is only the cut-off tails
    assert np.trapezoid(P, f) == pytest.approx(sea.hs_realized ** 2 / 16, rel=0.05)


def test_significant_wave_height_of_a_long_record(record):
    spec, sea, eta = record
    assert 4.0 * np.std(eta) == pytest.approx(spec.hs, rel=0.05)
    assert sea.hs_realized == pytest.approx(spec.hs * math.sqrt(0.99), rel=0.01)  # 99 % of m0 realized


def test_same_seed_same_signal_other_seed_other_signal():
    spec, rao = Jonswap(3.0, 10.0), example_rao()
    t = np.linspace(0, 300, 1201)
    a, b, c = (Seaway(spec, rao, seed=s) for s in (7, 7, 8))
    assert np.array_equal(a.elevation(t), b.elevation(t))
    assert a.evaluate(123.4) == b.evaluate(123.4)
    assert not np.allclose(a.elevation(t), c.elevation(t))
    assert a.evaluate(123.4).z != c.evaluate(123.4).z
    # the jitter moves the frequencies off the regular grid, so the record does not repeat
    assert np.std(np.diff(a.omega)) > 0.1 * a.d_omega
    assert np.all((a.omega > a.omega_range[0]) & (a.omega < a.omega_range[1]))


@pytest.mark.parametrize("t", [0.3, 2.5, 4.99, 5.01, 47.3, 1234.5])
def test_derivatives_equal_central_differences(t):
    sea = Seaway(Jonswap(3.0, 10.0), example_rao(), seed=3, ramp_time=5.0)
    h = 1e-4
    s, sp, sm = sea.evaluate(t), sea.evaluate(t + h), sea.evaluate(t - h)
    for q in ("x", "z", "theta"):
        assert getattr(s, q + "_dot") == pytest.approx((getattr(sp, q) - getattr(sm, q)) / (2 * h), rel=1e-6, abs=1e-9)
        assert getattr(s, q + "_ddot") == pytest.approx((getattr(sp, q + "_dot") - getattr(sm, q + "_dot")) / (2 * h),
                                                        rel=1e-6, abs=1e-9)
    e, ed, edd = sea.elevation(t, derivatives=True)
    ep, em = sea.elevation(t + h), sea.elevation(t - h)
    assert ed == pytest.approx((ep - em) / (2 * h), rel=1e-6, abs=1e-9)
    # the second difference divides the rounding of the phases omega t (eps * 1000 rad at
    # t = 1234.5 s) by h2^2: h2 = 1e-3 s keeps that noise at 2e-7 m/s^2 and the truncation
    # error h2^2 omega^4 / 12 at about 1e-6 m/s^2
    h2 = 1e-3
    e2p, e2m = sea.elevation(t + h2), sea.elevation(t - h2)
    assert edd == pytest.approx((e2p - 2 * e + e2m) / h2 ** 2, rel=1e-5, abs=2e-6)
    # the vectorized form agrees with evaluate
    m = sea.motion([t])
    assert m["theta_ddot"][0] == pytest.approx(s.theta_ddot, rel=1e-12, abs=1e-15)
    assert sea.elevation(np.array([t]))[0] == pytest.approx(e, rel=1e-12, abs=1e-15)


def test_ramp_starts_at_rest_and_motions_follow_the_rao():
    rao = example_rao()
    sea = Seaway(PiersonMoskowitz(2.0, 9.0), rao, n_components=1, jitter=0.0, omega_range=(0.5, 0.6),
                 seed=0, ramp_time=5.0)
    assert sea.evaluate(0.0) == ShipState()
    (w,), (a,), (phi,) = sea.omega, sea.amplitude, sea.phase
    assert w == pytest.approx(0.55)
    t = 40.0
    s = sea.evaluate(t)
    assert sea.elevation(t) == pytest.approx(a * math.cos(w * t + phi))
    for q, dof in (("x", "surge"), ("z", "heave"), ("theta", "pitch")):
        amp, ph = rao(dof, w)
        assert getattr(s, q) == pytest.approx(a * amp * math.cos(w * t + phi + ph), rel=1e-12)
    only_heave = Seaway(PiersonMoskowitz(2.0, 9.0), rao, n_components=1, jitter=0.0, omega_range=(0.5, 0.6),
                        dofs=("heave",))
    assert only_heave.evaluate(t).x == 0.0 and only_heave.evaluate(t).z == s.z


def test_band_outside_the_rao_table_is_an_error():
    with pytest.raises(ParameterError, match=r"not inside the RAO table \[0.05, 5\]"):
        Seaway(PiersonMoskowitz(2.0, 3.0), example_rao())
    with pytest.raises(ParameterError, match="n_components"):
        Seaway(PiersonMoskowitz(2.0, 9.0), n_components=0)


def test_seaway_drives_the_reference_simulation():
    from dualcrane.experiments import paper
    from dualcrane.engine import reference
    sea = Seaway(Jonswap(2.0, 9.0), example_rao(), seed=5, ramp_time=2.0)
    res = reference.simulate(paper.table2_scenario(8.75, 0.0, duration=4.0).with_(ship=sea))
    assert res.ok
    assert np.allclose(res["z_s"][::50], [sea.evaluate(t).z for t in res["time"][::50]], rtol=0, atol=1e-15)


# --- RAO tables ----------------------------------------------------------------------------

def test_shipped_table_is_the_box_barge_model_and_has_the_long_wave_limits():
    rao = example_rao()
    ref = box_barge_rao(rao.omega)
    for d in ("surge", "heave", "pitch"):
        assert np.allclose(rao.amplitude[d], ref.amplitude[d], rtol=1e-9, atol=1e-15)
        assert np.allclose(rao.phase[d], ref.phase[d], rtol=0, atol=1e-9)
    text = Path(example_rao_path()).read_text()
    assert "box barge" in text and "heave + DOWN" in text
    w = 0.05
    assert rao("heave", w)[0] == pytest.approx(1.0, abs=0.01)
    assert abs(rao("heave", w)[1]) == pytest.approx(math.pi, abs=0.03)  # z down: the barge rises with the crest
    assert rao("surge", w)[0] == pytest.approx(1.0, abs=0.001)
    assert rao("surge", w)[1] == pytest.approx(math.pi / 2)
    assert rao("pitch", w)[0] == pytest.approx(w * w / 9.81, rel=0.01)  # the wave slope k
    assert rao("pitch", w)[1] == pytest.approx(math.pi / 2, abs=0.03)


def test_rao_interpolation_reproduces_table_points():
    rao = example_rao()
    for d in ("surge", "heave", "pitch"):
        amp, ph = rao(d, rao.omega)
        assert np.array_equal(amp, rao.amplitude[d])
        assert np.allclose(np.exp(1j * ph), np.exp(1j * rao.phase[d]), atol=1e-12)
        mid = 0.5 * (rao.omega[10] + rao.omega[11])
        assert rao(d, mid)[0] == pytest.approx(0.5 * (rao.amplitude[d][10] + rao.amplitude[d][11]))
    with pytest.raises(ParameterError, match="outside the table"):
        rao("heave", 6.0)


HEADER = "omega_rad_s,surge_amp_m_per_m,surge_phase_rad,heave_amp_m_per_m,heave_phase_rad,pitch_amp_rad_per_m,pitch_phase_rad"


def _write(tmp_path, text, name="rao.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_table_in_degrees_is_converted(tmp_path):
    p = _write(tmp_path, "# a comment\n" + HEADER.replace("pitch_amp_rad_per_m", "pitch_amp_deg_per_m")
               .replace("heave_phase_rad", "heave_phase_deg") + "\n0.1,1,0,1,180,1,0\n0.2,1,0,1,90,2,0\n")
    rao = RAO.from_csv(p)
    assert rao.phase["heave"][0] == pytest.approx(math.pi)
    assert rao.amplitude["pitch"][1] == pytest.approx(math.radians(2))


@pytest.mark.parametrize("body, match", [
    (HEADER.replace(",pitch_phase_rad", "") + "\n0.1,1,0,1,0,1\n",
     r"rao.csv, column 'pitch_phase_rad': missing column pitch_phase_<unit>"),
    (HEADER + "\n0.1,1,0,1,0,1,0\n0.3,1,0,1,0,1,0\n0.2,1,0,1,0,1,0\n",
     r"rao.csv, line 4, column 'omega_rad_s': omega_rad_s must increase strictly: 0.2 after 0.3"),
    (HEADER + "\n0.1,1,0,1,0,1,0\n0.2,1,0,nan,0,1,0\n",
     r"rao.csv, line 3, column 'heave_amp_m_per_m': value 'nan' is not finite"),
    (HEADER + "\n0.1,1,0,1,0,1,0\n0.2,1,0,x,0,1,0\n",
     r"line 3, column 'heave_amp_m_per_m': value 'x' is not a number"),
    (HEADER.replace("surge_amp_m_per_m", "surge_amp_ft_per_ft") + "\n0.1,1,0,1,0,1,0\n",
     r"column 'surge_amp_ft_per_ft': unknown unit 'ft_per_ft'"),
    (HEADER.replace("omega_rad_s", "period_s") + "\n10,1,0,1,0,1,0\n",
     r"missing column 'omega_rad_s' \(frequencies must be given as omega in rad/s"),
    (HEADER + "\n0.1,1,0,1,0,1\n", r"line 2: 6 values but the header \(line 1\) has 7 columns"),
    (HEADER + "\n0.1,1,0,-1,0,1,0\n", r"line 2, column 'heave_amp_m_per_m': negative amplitude"),
    ("# only a comment\n", "no header line"),
])
def test_bad_tables_name_the_problem(tmp_path, body, match):
    p = _write(tmp_path, body)
    with pytest.raises(DataFileError, match=match) as err:
        RAO.from_csv(p)
    assert str(p) in str(err.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(DataFileError, match="nope.csv: cannot read the RAO table"):
        RAO.from_csv(tmp_path / "nope.csv")


def test_seaway_random_numbers_are_splitmix64():
    """The documented generator (seaway.py, "The random numbers of a sea"): the vectorized
    draws equal the scalar definition in Python integers, and Vigna's splitmix64.c seeded
    with 1234567 gives 6457827717110365317 first."""
    from dualcrane.core.motion.seaway import SeawayRng, splitmix64
    mask = (1 << 64) - 1
    s, ref = 1234567, []
    for _ in range(5):
        s = (s + 0x9E3779B97F4A7C15) & mask
        z = ((s ^ (s >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        ref.append(z ^ (z >> 31))
    assert [int(v) for v in splitmix64(1234567, 5)] == ref
    assert ref[0] == 6457827717110365317
    rng = SeawayRng(1234567)
    assert rng.random(2).tolist() == [(v >> 11) * 2.0 ** -53 for v in ref[:2]]
    assert rng.uniform(0.0, 2.0 * math.pi, 1)[0] == 2.0 * math.pi * ((ref[2] >> 11) * 2.0 ** -53)
