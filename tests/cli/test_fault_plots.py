"""Plots of drives, faults and cables (issue 15, `dualcrane.cli.fault_plots`): the marks a
run's figures draw -- fault instants, parameter changes (the W change), the drives' limit
bands -- are the run record's values, and the figures draw them at those values.

Reference: the numbers given to the run (--set, --at and the shipped run's own parameter
files: luff1 stuck, W_11 x1e6 from 31 s over 1 s), read back from the record
(`dualcrane.experiments.record`) and from the drawn matplotlib artists, never from pixels.
"""

import math

import numpy as np
import pytest

from dualcrane.cli import fault_plots as fp
from dualcrane.cli.main import main

RUN = "Fault_luff1_stuck_reweighted"
#: a 2 s copy of the shipped reweighted fault run: the fault moved to 0.5 s, a second W change
#: by --at, and drive limits that are on (luff2's rate limit binds from 0.8 s; hoist1 moves
#: 19 -> 19.54 m, so both its position limits are within one data span of it and drawn)
FAULT_TIME, AT = 0.5, "1:0.5:ik.W_22=*10"
LIMITS = {"luff2.rate_limit": 0.004, "hoist1.position_limits": "true", "hoist1.position_min": 18.9,
          "hoist1.position_max": 20.0, "hoist2.acceleration_limit": 3.0}
STOP = 2.0


@pytest.fixture(scope="module")
def run(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("fault_plots")
    args = ["run", "--scenario", RUN, "--engine", "reference", "--stop-time", str(STOP), "--out", str(out), "--quiet",
            "--set", f"luff1.fault_time={FAULT_TIME}", "--at", AT]
    for k, v in LIMITS.items():
        args += ["--set", f"{k}={v}"]
    assert main(args) == 0
    return out


def test_the_marks_are_the_run_records(run):
    from dualcrane.experiments.record import read_record
    rec = read_record(run / f"{RUN}.csv")
    m = fp.record_marks(rec)
    assert m.note == ""
    assert m.faults == [(FAULT_TIME, "luff1 stuck")]
    # the shipped run's own change (its ik.ssv annotation), then --at's
    assert m.ramps == [(31.0, 32.0, "ik.W_11 x1e+06"), (1.0, 1.5, "ik.W_22 x10")]
    assert m.bands == {"luff2": {"rate": 0.004}, "hoist1": {"position": (18.9, 20.0)}, "hoist2": {"acceleration": 3.0}}
    # the drawn ones: those within the run's 2 s
    assert m.within(0.0, STOP).ramps == [(1.0, 1.5, "ik.W_22 x10")]
    # an older record (no values, no schedule) is resolved again from its files: --at is lost, and said
    old = {k: v for k, v in rec.items() if k not in ("values", "schedule")}
    m_old = fp.record_marks(old)
    assert m_old.faults == m.faults and m_old.bands == m.bands
    assert m_old.ramps == [(31.0, 32.0, "ik.W_11 x1e+06")] and "--at" in m_old.note
    assert fp.record_marks(None) == fp.Marks() and not fp.Marks()


def test_run_and_plot_write_the_drives_figure(run, tmp_path, capsys):
    assert (run / "plots" / "drives.png").stat().st_size > 50_000  # dualcrane run's plots
    assert main(["plot", str(run / f"{RUN}.csv"), "--out", str(tmp_path)]) == 0
    assert str(tmp_path / "drives.png") in capsys.readouterr().out.split()
    assert (tmp_path / "drives.png").stat().st_size > 50_000


def _vlines(ax, colour):
    """x of the vertical lines (axvline) of a colour in an axes."""
    from matplotlib.colors import same_color
    return sorted({float(ln.get_xdata()[0]) for ln in ax.get_lines()
                   if same_color(ln.get_color(), colour) and len(set(ln.get_xdata())) == 1
                   and tuple(ln.get_ydata()) == (0, 1)})


def _hlines(ax):
    """y of the horizontal band lines (axhline, black dashed) in an axes."""
    return sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines()
                  if tuple(ln.get_xdata()) == (0, 1) and ln.get_linestyle() == "--")


def test_the_figure_draws_the_marks_at_their_values(run):
    from dualcrane.core.results import read_csv
    from dualcrane.experiments.record import read_record
    cols = read_csv(run / f"{RUN}.csv")
    m = fp.record_marks(read_record(run / f"{RUN}.csv")).within(0.0, STOP)
    faults, ramps, bands = fp.merge_marks({"reweighted": m})
    fig = fp.fault_axes({"reweighted": cols}, faults, ramps, bands)
    axes = fig.axes
    try:
        for ax in axes:  # every panel: the fault (red) and the W change (green) at their times
            assert _vlines(ax, "red") == [FAULT_TIME]
            assert _vlines(ax, "tab:green") == [1.0]
        deg = 180.0 / math.pi
        panel = {ax.get_ylabel(): ax for ax in axes}
        assert _hlines(panel["luff2 rate (deg/s)"]) == pytest.approx([-0.004 * deg, 0.004 * deg], rel=1e-15)
        assert _hlines(panel["hoist1 position (m)"]) == [18.9, 20.0]
        assert _hlines(panel["luff1 rate (deg/s)"]) == []
        # the bands are on screen (within the y limits), and luff2 runs at its limit
        lo, hi = panel["hoist1 position (m)"].get_ylim()
        assert lo < 18.9 and hi > 20.0
        assert np.min(cols["beta2_dot"]) == pytest.approx(-0.004, rel=1e-12)
        assert "acceleration limit 3 m/s2" in " ".join(t.get_text() for t in panel["hoist2 rate (m/s)"].texts)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_slack_intervals_and_the_snap_peak():
    t = np.round(np.arange(11) * 0.1, 12)
    cols = {"time": t, "cable1_slack": np.array([0, 0, 1, 1, 0, 0, 0, 1, 1, 1, 1.0]),
            "plant.cable2_slack": np.zeros(11),
            "plant.peak_snap_tension": np.array([0, 0, 0, 0, 5e5, 5e5, 5e5, 5e5, 7e5, 7e5, 7e5])}
    assert fp.slack_intervals(cols, 1) == [(0.2, 0.4), (0.7, 1.0)]  # to the first taut row, else the last
    assert fp.slack_intervals(cols, 2) == [] and fp.slack_intervals({"time": t}, 1) == []
    assert fp.snap_peak(cols) == (7e5, 0.8, "tension")
    # the reference engine has the impulse only (no substep, no tension)
    assert fp.snap_peak({"time": t, "peak_snap_impulse": np.linspace(0, 30.0, 11)}) == (30.0, 1.0, "impulse")
    assert fp.snap_peak({"time": t, "peak_snap_impulse": np.zeros(11)}) is None
    # drawn: each interval shaded, the snap named in the tension panel
    fig = fp.fault_axes({"run": {**cols, "F1": np.full(11, 9.8e3), "F2": np.full(11, 9.8e3)}})
    try:
        panel = {ax.get_ylabel(): ax for ax in fig.axes}
        ax = panel["cable tension (kN): F1 solid, F2 dashed"]
        spans = sorted((round(p.get_x(), 12), round(p.get_x() + p.get_width(), 12)) for p in ax.patches)
        assert spans == [(0.2, 0.4), (0.7, 1.0)]
        assert any("peak snap tension 700 kN at t = 0.8 s" in x.get_text() for x in ax.texts)
        assert _vlines(ax, "tab:purple") == [0.8]
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_marks_of_several_runs_name_the_runs_that_have_them():
    healthy = fp.Marks()
    fault = fp.Marks([(30.0, "luff1 stuck")], [], {"luff2": {"rate": 0.1}})
    rew = fp.Marks([(30.0, "luff1 stuck")], [(31.0, 32.0, "ik.W_11 x1e+06")], {"luff2": {"rate": 0.1}})
    faults, ramps, bands = fp.merge_marks({"healthy": healthy, "fault": fault, "reweighted": rew})
    assert faults == [(30.0, "luff1 stuck (fault, reweighted)")]
    assert ramps == [(31.0, 32.0, "ik.W_11 x1e+06 (reweighted)")]
    assert bands == {"luff2": {"rate": [(0.1, " (fault, reweighted)")]}}
    faults, ramps, bands = fp.merge_marks({"fault": fault, "reweighted": rew})
    assert faults == [(30.0, "luff1 stuck")] and bands == {"luff2": {"rate": [(0.1, "")]}}
