"""Playback of recorded ship motion (dualcrane.core.motion.recorded)."""

import math

import numpy as np
import pytest

from dualcrane.core.datafile import DataFileError
from dualcrane.core.motion.recorded import RecordedMotion, RecordEndError
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid

W = (2 * math.pi / 8.75, 2 * math.pi / 10.0, 2 * math.pi / 7.0)


def _truth(t):
    """x, z, theta and derivatives of a smooth reference motion."""
    a = (1.0, 0.8, math.radians(5))
    return [(A * math.sin(w * t + 0.3), A * w * math.cos(w * t + 0.3), -A * w * w * math.sin(w * t + 0.3))
            for A, w in zip(a, W)]


def _write(tmp_path, text, name="motion.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def record(tmp_path):
    t = np.arange(0.0, 60.0 + 1e-9, 0.05)
    lines = ["# recorded on the test bench", "time [s],surge [m],heave [mm],pitch [deg]"]
    for tt in t:
        x, z, th = (q[0] for q in _truth(tt))
        lines.append(f"{tt:.2f},{x!r},{z * 1e3!r},{math.degrees(th)!r}")
    return _write(tmp_path, "\n".join(lines) + "\n")


@pytest.mark.parametrize("kind, tol", [("quintic", 2e-6), ("cubic", 2e-4)])
def test_playback_matches_the_recorded_motion_and_its_derivatives(record, kind, tol):
    m = RecordedMotion.from_csv(record, kind=kind, relative=False)
    assert m.end == pytest.approx(60.0)
    for t in (0.5, 7.31, 22.225, 59.5):
        s = m.evaluate(t)
        for q, (v, vd, vdd) in zip(("x", "z", "theta"), _truth(t)):
            scale = 1.0 if q != "theta" else math.radians(5)
            assert getattr(s, q) == pytest.approx(v, abs=tol * scale * 0.1)
            assert getattr(s, q + "_dot") == pytest.approx(vd, abs=tol * scale)
            assert getattr(s, q + "_ddot") == pytest.approx(vdd, abs=10 * tol * scale)


def test_samples_are_reproduced_and_units_converted(record):
    m = RecordedMotion.from_csv(record, relative=False)
    t, Y = m.samples
    for k in (0, 17, 400, len(t) - 1):
        s = m.evaluate(t[k])
        assert (s.x, s.z, s.theta) == pytest.approx(tuple(Y[k]), rel=1e-12, abs=1e-14)
    # heave was written in mm and pitch in deg: SI inside
    assert Y[17, 1] == pytest.approx(_truth(t[17])[1][0], rel=1e-12)
    assert Y[17, 2] == pytest.approx(_truth(t[17])[2][0], rel=1e-12)


@pytest.mark.parametrize("kind", ["quintic", "cubic"])
def test_velocity_and_acceleration_are_continuous_and_consistent(record, kind):
    m = RecordedMotion.from_csv(record, kind=kind)
    knot = 12.35  # a sample time
    a, b = m.evaluate(knot - 1e-9), m.evaluate(knot + 1e-9)
    for q in ("x", "z", "theta"):
        assert getattr(a, q + "_dot") == pytest.approx(getattr(b, q + "_dot"), abs=1e-7)
        assert getattr(a, q + "_ddot") == pytest.approx(getattr(b, q + "_ddot"), abs=1e-6)
    h = 1e-4
    for t in (3.3, knot, 40.02):
        s, sp, sm = m.evaluate(t), m.evaluate(t + h), m.evaluate(t - h)
        for q in ("x", "z", "theta"):
            assert getattr(s, q + "_dot") == pytest.approx((getattr(sp, q) - getattr(sm, q)) / (2 * h), abs=1e-8)
            assert getattr(s, q + "_ddot") == pytest.approx(
                (getattr(sp, q + "_dot") - getattr(sm, q + "_dot")) / (2 * h), abs=1e-6)


def test_relative_start_and_ramp(record):
    raw = RecordedMotion.from_csv(record, relative=False)
    rel = RecordedMotion.from_csv(record)
    s0 = rel.evaluate(0.0)
    assert (s0.x, s0.z, s0.theta) == (0.0, 0.0, 0.0)
    assert rel.evaluate(10.0).z == pytest.approx(raw.evaluate(10.0).z - raw.evaluate(0.0).z, abs=1e-15)
    ramped = RecordedMotion.from_csv(record, ramp_time=5.0)
    s = ramped.evaluate(0.0)
    assert (s.x, s.x_dot, s.z_dot, s.theta_dot) == (0.0, 0.0, 0.0, 0.0)
    assert ramped.evaluate(7.0).x == pytest.approx(rel.evaluate(7.0).x, abs=1e-15)


def test_record_time_offset_and_arrays():
    t = np.arange(100.0, 130.0, 0.1)
    m = RecordedMotion(t, heave=0.5 * np.sin(t), relative=False)
    assert m.end == pytest.approx(29.9)
    assert m.evaluate(2.0).z == pytest.approx(0.5 * math.sin(102.0), abs=1e-6)
    assert m.evaluate(2.0).x == 0.0


def test_past_the_end_names_time_and_end(record):
    m = RecordedMotion.from_csv(record)
    m.evaluate(60.0)  # the last sample is fine
    with pytest.raises(RecordEndError, match=r"motion.csv: requested t=60.5 s, past the end of the record "
                                             r"\(it ends at t=60 s\)") as err:
        m.evaluate(60.5)
    assert err.value.time == 60.5 and err.value.end == pytest.approx(60.0)
    with pytest.raises(RecordEndError, match="before the start"):
        m.evaluate(-1.0)


def test_recorded_motion_drives_the_reference_simulation(tmp_path):
    from dualcrane.experiments import paper
    from dualcrane.engine import reference
    ship = ShipMotion((Sinusoid("surge", 0.1, 8.75),), 3.0)
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    st = [ship.evaluate(tt) for tt in t]
    m = RecordedMotion(t, [s.x for s in st], [s.z for s in st], [s.theta for s in st])
    sc = paper.table2_scenario(8.75, 0.0, duration=3.0)
    a = reference.simulate(sc)
    b = reference.simulate(sc.with_(ship=m))
    assert b.ok
    assert np.max(np.abs(a["payload_x"] - b["payload_x"])) < 1e-6


HDR = "time [s],surge [m],heave [m],pitch [rad]"
ROWS = "".join(f"{0.1 * k:.1f},0,0,0\n" for k in range(8))


@pytest.mark.parametrize("text, match", [
    (HDR + "\n" + ROWS.replace("0.2,0,0,0", "0.1,0,0,0"),
     r"motion.csv, line 4, column 'time \[s\]': time \[s\] must increase strictly: 0.1 after 0.1"),
    ("surge [m],heave [m]\n" + "".join(f"{k},0\n" for k in range(8)),
     r"column 'time \[s\]': missing column 'time \[s\]'"),
    ("time [s],roll [rad]\n" + "".join(f"{k},0\n" for k in range(8)),
     "missing columns: need at least one of"),
    (HDR + "\n" + ROWS.replace("0.3,0,0,0", "0.3,0,nan,0"),
     r"line 5, column 'heave \[m\]': value 'nan' is not finite"),
    (HDR.replace("surge [m]", "surge [deg]") + "\n" + ROWS,
     r"column 'surge \[deg\]': unknown unit 'deg' for surge \(known: m, mm\)"),
    (HDR.replace("pitch [rad]", "pitch") + "\n" + ROWS, r"column 'pitch': column header must be 'name \[unit\]'"),
    (HDR.replace("pitch [rad]", "speed [m/s]") + "\n" + ROWS, r"unknown column 'speed'"),
    (HDR.replace("surge [m]", "heave [mm]") + "\n" + ROWS, r"column 'heave \[m\]': heave given twice"),
    (HDR + "\n0,0,0,0\n1,0,0,0\n", r"2 samples; the quintic spline needs at least 6"),
])
def test_bad_files_name_the_problem(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(DataFileError, match=match) as err:
        RecordedMotion.from_csv(p)
    assert str(p) in str(err.value)


def test_past_the_end_of_a_froude_scaled_record_names_both_clocks(record):
    """At lambda = 1/32 the simulation time t is the record time t / sqrt(32): the error gives
    the record's time and end and the simulation time (its .time, as every run error)."""
    from dualcrane.fmu.interface import motion_from_parameters
    m = motion_from_parameters({"motion_source": "recorded", "record_file": str(record), "ramp_time": 0.0,
                                "froude_scale": 1 / 32})
    t_model = 61.0 / math.sqrt(32)
    with pytest.raises(RecordEndError, match=r"requested t=61 s of the record \(simulation time t=10.78") as info:
        m.evaluate(t_model)
    assert info.value.time == pytest.approx(t_model) and info.value.end == pytest.approx(60.0)
