"""ShipMotion and RAO tables with a ``heading_deg`` column (#14), in both flavours: a table
of one heading is read as the same table without the column (bit for bit), one of several
is refused at initialization with the Python flavour's text, which names the file and its
headings (the FMU has no heading parameter: `dualcrane operability --heading` hands it a
one-heading table)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

import dualcrane  # noqa: F401 -- the host copy first, before any Python-flavour FMU is loaded

import native_helpers as H

MID = "ShipMotion"


@pytest.fixture(scope="module")
def ship_fmus(fmus, tmp_path_factory):
    """{'python': the Python-flavour ShipMotion.fmu, 'native': its native twin (linux64)}."""
    why = H.missing_sources(MID)
    if why:
        pytest.skip(why)
    built = H.build_native(fmus, tmp_path_factory.mktemp("native_ship"), ["linux64"], mids=[MID])[MID]
    if isinstance(built, str):
        pytest.fail(f"the native {MID} does not build: {built}", pytrace=False)
    return {"python": fmus[MID], "native": built}


def _tables(tmp_path):
    """(the shipped box barge as written, the same with heading_deg = 180 on every row,
    a 2-heading table: 180 and 150 with half the amplitudes)."""
    from dualcrane.core.motion import seaway as sw
    rao = sw.example_rao()
    plain = tmp_path / "plain.csv"
    rao.to_csv(plain, digits=17)
    header = plain.read_text().splitlines()[0]
    rows = plain.read_text().splitlines()[1:]
    one = tmp_path / "one_heading.csv"
    one.write_text("\n".join(["heading_deg," + header] + ["180," + r for r in rows]) + "\n")
    two = tmp_path / "two_headings.csv"
    half = [",".join(repr(v * (0.5 if j % 2 == 1 and j > 0 else 1.0)) for j, v in
                     enumerate(float(x) for x in r.split(","))) for r in rows]
    two.write_text("\n".join(["heading_deg," + header] + ["180," + r for r in rows] + ["150," + r for r in half])
                   + "\n")
    return plain, one, two


def _case(rao_file):
    case = H.make_case(MID, "Sea_JONSWAP_Hs2_Tp10", 60, zlib.crc32(b"rao heading"))
    case.params.update({"motion_source": "seaway", "rao_file": str(rao_file)})
    return case


def test_a_one_heading_column_is_read_like_the_plain_table(ship_fmus, tmp_path):
    plain, one, _ = _tables(tmp_path)
    for flavour, path in ship_fmus.items():
        a, b = H.drive(path, _case(one)), H.drive(path, _case(plain))
        assert a.error is None and b.error is None, (flavour, a.log[-3:], b.log[-3:])
        assert np.array_equal(a.rows, b.rows), flavour
        assert np.max(np.abs(a.rows)) > 0


def test_a_table_of_several_headings_is_refused_alike(ship_fmus, tmp_path):
    _, _, two = _tables(tmp_path)
    runs = {flavour: H.drive(path, _case(two)) for flavour, path in ship_fmus.items()}
    for flavour, run in runs.items():
        assert run.error is not None and run.error[1] == 3, (flavour, run.error)  # fmi2Error
    msgs = {flavour: [m for st, m in run.log if st >= 1] for flavour, run in runs.items()}
    assert msgs["native"] == msgs["python"]
    text = " ".join(msgs["python"])
    assert f"{two}, column 'heading_deg': the table has 2 wave headings (180, 150 deg); choose one" in text
