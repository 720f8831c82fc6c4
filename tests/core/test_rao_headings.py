"""RAO tables with several wave headings (`RAO.from_csv(path, heading)`): the heading's rows
are read, a heading the table lacks is refused naming the file and the headings it has,
and the motion of a sea is linear in the RAO amplitude, so a heading whose amplitudes are
half those of another moves the ship exactly half as far."""

import math

import numpy as np
import pytest

from dualcrane.core.datafile import DataFileError
from dualcrane.core.motion import seaway as sw

#: the ratio of the 150 deg heading's amplitudes to the 180 deg heading's in the table below
FACTOR = 0.5


def two_heading_table(path, rows_of=None, factor=FACTOR):
    """A 2-heading table made from the shipped box barge: heading 180 (head seas) as it
    is, heading 150 with every amplitude times ``factor`` and the same phases; the 150 deg
    rows first and the pitch in deg, so that neither order nor units are assumed."""
    rao = sw.example_rao()
    lines = ["# two headings for the tests: 150 deg = 0.5 x head seas",
             "heading_deg,omega_rad_s,surge_amp_m_per_m,surge_phase_rad,heave_amp_m_per_m,heave_phase_rad,"
             "pitch_amp_deg_per_m,pitch_phase_deg"]
    for heading, f in ((150.0, factor), (180.0, 1.0)):
        for i, w in enumerate(rao.omega):
            a = {d: f * rao.amplitude[d][i] for d in sw.DOFS}
            p = {d: rao.phase[d][i] for d in sw.DOFS}
            vals = [heading, w, a["surge"], p["surge"], a["heave"], p["heave"],
                    math.degrees(a["pitch"]), math.degrees(p["pitch"])]
            lines.append(",".join(repr(float(v)) for v in vals))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_headings_are_listed_and_read(tmp_path):
    f = two_heading_table(tmp_path / "rao2.csv")
    assert sw.rao_headings(f) == [150.0, 180.0]
    assert sw.rao_headings(sw.example_rao_path()) == [180.0]  # no heading column: head seas
    head = sw.RAO.from_csv(f, heading=180)
    beam = sw.RAO.from_csv(f, heading=150.0)
    ref = sw.example_rao()
    assert (head.heading, beam.heading) == (180.0, 150.0)
    np.testing.assert_array_equal(head.omega, ref.omega)
    for d in sw.DOFS:
        # deg -> rad and back: a few ulp on the pitch, none on surge and heave (m/m and rad as written)
        np.testing.assert_allclose(head.amplitude[d], ref.amplitude[d], rtol=1e-15, atol=0)
        np.testing.assert_allclose(beam.amplitude[d], FACTOR * ref.amplitude[d], rtol=1e-15, atol=0)
        np.testing.assert_allclose(beam.phase[d], ref.phase[d], rtol=1e-15, atol=0)
    # -180 is the same direction as 180
    assert sw.RAO.from_csv(f, heading=-180).heading == 180.0


def test_a_heading_the_table_lacks_is_refused_by_name(tmp_path):
    f = two_heading_table(tmp_path / "rao2.csv")
    with pytest.raises(DataFileError, match=r"rao2\.csv, column 'heading_deg': no wave heading 90 deg; "
                                            r"the table has 150, 180 deg"):
        sw.RAO.from_csv(f, heading=90)
    with pytest.raises(DataFileError, match=r"rao2\.csv, column 'heading_deg': the table has 2 wave headings "
                                            r"\(150, 180 deg\); choose one"):
        sw.RAO.from_csv(f)
    with pytest.raises(DataFileError, match=r"rao_box_barge\.csv: no wave heading 150 deg: the table has no "
                                            r"'heading_deg' column, so it holds head seas only \(180 deg\)"):
        sw.RAO.from_csv(sw.example_rao_path(), heading=150)
    assert sw.RAO.from_csv(sw.example_rao_path(), heading=180).heading == 180.0


def test_omega_must_increase_within_a_heading(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("heading_deg,omega_rad_s,surge_amp_m_per_m,surge_phase_rad,heave_amp_m_per_m,heave_phase_rad,"
                 "pitch_amp_rad_per_m,pitch_phase_rad\n"
                 "180,0.1,1,0,1,0,0,0\n90,0.1,1,0,1,0,0,0\n180,0.3,1,0,1,0,0,0\n180,0.2,1,0,1,0,0,0\n")
    with pytest.raises(DataFileError, match=r"bad\.csv, line 5, column 'omega_rad_s': omega_rad_s must increase "
                                            r"strictly: 0.2 after 0.3 \(line 4\)"):
        sw.RAO.from_csv(f, heading=180)
    with pytest.raises(sw.ParameterError, match="at least two"):
        sw.RAO.from_csv(f, heading=90)  # the 90 deg heading has one row: not a table


def test_the_motion_scales_with_the_headings_amplitude_ratio(tmp_path):
    """Same spectrum and seed: every motion of the 150 deg heading is FACTOR times the head
    sea's at every instant (the sea is a sum of components a_k |H| cos(...), linear in |H|);
    measured: equal to 1 ulp."""
    f = two_heading_table(tmp_path / "rao2.csv")
    spec = sw.Jonswap(2.0, 10.0)
    t = np.linspace(0.0, 60.0, 601)
    m180 = sw.Seaway(spec, sw.RAO.from_csv(f, heading=180), seed=7).motion(t)
    m150 = sw.Seaway(spec, sw.RAO.from_csv(f, heading=150), seed=7).motion(t)
    for k, v in m180.items():
        assert np.max(np.abs(v)) > 0, k
        np.testing.assert_allclose(m150[k], FACTOR * v, rtol=0, atol=1e-14 * np.max(np.abs(v)))


def test_a_selected_heading_written_with_17_digits_reads_back_bit_for_bit(tmp_path):
    f = two_heading_table(tmp_path / "rao2.csv")
    rao = sw.RAO.from_csv(f, heading=150)
    out = tmp_path / "one.csv"
    rao.to_csv(out, "heading 150 deg", digits=17)
    back = sw.RAO.from_csv(out)
    np.testing.assert_array_equal(back.omega, rao.omega)
    for d in sw.DOFS:
        np.testing.assert_array_equal(back.amplitude[d], rao.amplitude[d])
        np.testing.assert_array_equal(back.phase[d], rao.phase[d])
