"""Slack cables in the plant FMU (issue 15), both flavours: the default still stops with
the named error, the unilateral mode lets the cables go slack and snap, and the native
twin repeats the Python flavour.

The plant alone is driven (tests/fmu/native_helpers.drive) with the seeded inputs of the
twin tests around Run37's operating point plus a heave of 4 m at 2 s (peak ship
acceleration 39 m/s^2 > g: the cables go slack within the first second, and the payload
flies, snaps and hangs again all along).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dualcrane  # noqa: F401 -- the host copy first, before any Python-flavour FMU is loaded

import native_helpers as H

MID = "DualCranePlant"

#: native against Python in the unilateral mode (600 steps, 20 % of them at other step
#: sizes, several dozen slackenings and snaps), per output relative to its peak as in
#: tests/fmu/test_native.py: measured 0 (the same events at the same bisection points, bit
#: for bit); held to the twin tolerance of test_native
UNILATERAL_TWIN_RTOL = 1e-12
#: the largest snap impulse of the mild heave with 1 and 3 substeps (other RK4 paths to the
#: same events): measured 1.1e-11 relative
SUBSTEP_IMPULSE_RTOL = 1e-10
#: constraint drift of the taut cables (against the inputs integrated to): measured 7.1e-15 m
CONSTRAINT_TOL = 1e-13


@pytest.fixture(scope="module")
def flavours(fmus, tmp_path_factory):
    """{"python": plant FMU, "native": its native twin (linux64)}."""
    built = H.build_native(fmus, tmp_path_factory.mktemp("native_plant"), ["linux64"], [MID])
    native = built.get(MID)
    if not hasattr(native, "is_file"):
        pytest.fail(f"the native {MID} does not build: {native}", pytrace=False)
    yield {"python": fmus[MID], "native": native}
    H.FMUFile.cleanup()


def heave_case(steps, seed, model="unilateral", e=0.0, vary_h=True, amplitude=4.0, period=2.0):
    """make_case's seeded plant inputs plus a heave (m, s): 4 m at 2 s throws the payload up
    for seconds; 0.7 m at 1.6 s (10.8 m/s^2) slackens the cables briefly in every cycle."""
    c = H.make_case(MID, "Run37", steps, seed, vary_h=vary_h)
    t = c.times[:-1]
    w = 2 * math.pi / period
    c.inputs["z_s"] = c.inputs["z_s"] + amplitude * np.sin(w * t)
    c.inputs["z_s_dot"] = c.inputs["z_s_dot"] + amplitude * w * np.cos(w * t)
    c.inputs["z_s_ddot"] = c.inputs["z_s_ddot"] - amplitude * w * w * np.sin(w * t)
    c.params.update({"cable_model": model, "cable_restitution": e})
    return c


def _col(run, name, posts=True):
    j = run.outputs.index(name)
    rows = [k for k, lab in enumerate(run.labels) if lab.startswith("post")] if posts else slice(None)
    return run.rows[rows, j]


def test_variables_have_units_and_descriptions(flavours):
    f = H.FMUFile.get(flavours["python"])
    want = {"cable_model": None, "cable_restitution": "1", "cable1_slack": "1", "cable2_slack": "1",
            "peak_snap_impulse": "N.s", "peak_snap_tension": "N", "constraint_residual": "m"}
    for name, unit in want.items():
        v = f.vars[name]
        assert v.unit == unit and len(v.description) > 40, (name, v.unit, v.description)
    assert f.vars["cable_model"].start == "error" and float(f.vars["cable_restitution"].start) == 0.0
    assert "substep" in f.vars["peak_snap_tension"].description
    for name in ("cable1_slack", "cable2_slack", "peak_snap_impulse", "peak_snap_tension"):
        assert f.vars[name].causality == "output"


@pytest.mark.parametrize("flavour", ["python", "native"])
def test_default_stops_with_the_named_error(flavour, flavours):
    run = H.drive(flavours[flavour], heave_case(300, 7, model="error"))
    assert run.error is not None and run.error[0].startswith("fmi2DoStep(") and run.error[1] == 3
    msg = [m for s, m in run.log if s >= 3][-1]
    assert " rejected, cable " in msg and " went slack at t=" in msg and "the two-cable model is invalid" in msg
    assert np.all(_col(run, "cable1_slack") == 0.0) and np.all(_col(run, "peak_snap_impulse") == 0.0)


def test_default_errors_are_the_same_in_both_flavours(flavours):
    case = heave_case(300, 7, model="error")
    a, b = H.drive(flavours["native"], case), H.drive(flavours["python"], case)
    assert a.error == b.error and [m for s, m in a.log if s >= 1] == [m for s, m in b.log if s >= 1]
    assert H.same_run_exactly(a, b)


@pytest.mark.parametrize("heave", [(4.0, 2.0), (0.7, 1.6)], ids=["4m_2s", "0.7m_1.6s"])
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_unilateral_native_twin_agrees(e, heave, flavours):
    case = heave_case(600, 11, e=e, amplitude=heave[0], period=heave[1])
    a, b = H.drive(flavours["native"], case), H.drive(flavours["python"], case)
    assert b.error is None and a.error is None, (a.error, b.error, b.log[-2:])
    worst = 0.0
    for name, (err, scale, where) in H.compare_runs(a, b, case.scales).items():
        assert err <= UNILATERAL_TWIN_RTOL, f"{name}: {err:.3g} x its peak {scale:.4g} at {where}"
        worst = max(worst, err)
    slack = _col(b, "cable1_slack") + _col(b, "cable2_slack")
    assert np.sum(slack > 0) > 100 and np.sum(slack == 0) > 20  # it goes slack and hangs again
    assert _col(b, "peak_snap_impulse")[-1] > 1e3


def test_tension_is_never_negative_and_zero_on_a_slack_cable(flavours):
    case = heave_case(600, 12, e=0.3, vary_h=False)
    h = float(case.times[1] - case.times[0])
    for flavour in ("python", "native"):
        run = H.drive(flavours[flavour], case)
        assert run.error is None, run.log[-2:]
        for i in (1, 2):
            F, slack = _col(run, f"F{i}"), _col(run, f"cable{i}_slack")
            assert np.min(F) >= 0.0 and np.max(F) > 1e4
            assert np.all(F[slack == 1.0] == 0.0) and np.all(F[slack == 0.0] > 0.0)
            # also with the new inputs set before a step ("pre" rows: what a master reads at
            # t_k), which differ from the extrapolation the step integrated to: a taut cable
            # about to go slack reads 0, not a negative tension
            F_all, slack_all = _col(run, f"F{i}", posts=False), _col(run, f"cable{i}_slack", posts=False)
            assert np.min(F_all) >= 0.0 and np.all(F_all[slack_all == 1.0] == 0.0)
        assert np.max(_col(run, "constraint_residual")) < CONSTRAINT_TOL
        P, Fs = _col(run, "peak_snap_impulse"), _col(run, "peak_snap_tension")
        assert np.all(np.diff(P) >= 0.0) and P[-1] > 0.0
        # n_substeps = 1 and one step size: the peak snap tension is the impulse over h (the
        # step sizes t_k+1 - t_k of the cumulated grid differ from h in the last bits)
        assert Fs[-1] == pytest.approx(P[-1] / h, rel=1e-12)


@pytest.mark.parametrize("flavour", ["python", "native"])
def test_fmu_state_replays_slack_and_snaps_exactly(flavour, flavours):
    # saved before the cables first slacken (about step 110), replayed through slackening,
    # snaps (e = 0.5: rebounds) and the cables taut again
    case = heave_case(300, 13, e=0.5, amplitude=0.7, period=1.6)
    d = H.Driver(flavours[flavour], case, "one").start()
    for _ in range(100):
        d.step()
    assert d.error is None
    fmu = d.s.fmu
    state = fmu.getFMUstate()
    n0 = len(d.rows)
    for _ in range(200):
        d.step()
    assert d.error is None
    tail = d.rows[n0:]
    tail_a = np.array(tail)
    slack = tail_a[:, d.outputs.index("cable1_slack")] + tail_a[:, d.outputs.index("cable2_slack")]
    peak = tail_a[:, d.outputs.index("peak_snap_impulse")]
    assert len(set(slack)) > 1 and peak[-1] > peak[0]  # the replayed part slackens and snaps
    fmu.setFMUstate(state)
    d.k, d.rows = 100, d.rows[:n0]
    for _ in range(200):
        d.step()
    assert d.rows[n0:] == tail
    fmu.freeFMUstate(state)
    d.finish()


@pytest.mark.parametrize("params,message", [
    ({"cable_model": "slack"}, "parameter 'cable_model' = 'slack' is invalid: must be 'error' or 'unilateral'"),
    ({"cable_model": "unilateral", "cable_restitution": 1.5},
     "parameter 'cable_restitution' = 1.5 is invalid: must be finite and in [0, 1]"),
])
def test_bad_cable_parameters_are_refused_by_name(params, message, flavours):
    logs = []
    for flavour in ("python", "native"):
        case = heave_case(5, 1)
        case.params.update(params)
        run = H.drive(flavours[flavour], case)
        assert run.error == ("fmi2ExitInitializationMode", 3)
        logs.append([m for s, m in run.log if s >= 1])
        assert any(message in m for m in logs[-1]), logs[-1]
    assert logs[0] == logs[1]


def test_slack_cables_in_a_system_through_our_master(flavours):
    """The open_loop system (cranes held, the Default scenario's rig and pose) under a heave
    of 2.5 m at 3 s (11 m/s^2 > g), unilateral plastic cables (e = 0), 60 s through our
    master: the cables go slack and snap, no tension is negative in any recorded row, and
    the run with the native plant (the other FMUs Python) is the all-Python run bit for bit.
    (This run once ended at t = 54.3 s with "more than 64 cable events in one substep": a
    taut cable carried the inputs' jump at t_k, 3.6e-6 m beyond its length, until a snap of
    the other cable let it go slack there; the event rule now puts such a cable back on its
    length.)"""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import Master
    from dualcrane.experiments import runner
    system_dir, sets = runner.scenario_parameter_sets("Default", "off")
    overrides = ["plant.cable_model=unilateral", "plant.cable_restitution=0.0", "ship.heave_amplitude_1=2.5",
                 "ship.heave_period_1=3.0"]
    runs = []
    for dirs in ([flavours["python"].parent], [flavours["native"].parent, flavours["python"].parent]):
        with Master(ssp.load_system(system_dir), parameter_sets=sets, overrides=overrides,
                    skip_unknown_components=True, fmu_dirs=dirs) as m:
            assert m.instances["plant"].fmu_path.parent == dirs[0]
            res = m.run(60.0, 0.01)
        assert res.error is None, res.error
        runs.append({k: np.asarray(v) for k, v in res.columns.items()})
    a, b = runs
    for i in (1, 2):
        assert np.sum(a[f"plant.cable{i}_slack"]) > 100 and np.min(a[f"plant.F{i}"]) >= 0.0
    assert a["plant.peak_snap_impulse"][-1] > 1e3 and np.max(a["plant.constraint_residual"]) < CONSTRAINT_TOL
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_substeps_agree_in_both_flavours_and_set_the_snap_tension(flavours):
    """n_substeps = 3: both flavours agree bit for bit (both cable models), the snap
    impulses stay (events are located to 1e-10 s either way) and the peak snap tension is
    the impulse over h / 3."""
    h = None
    peaks = {}
    for model in ("error", "unilateral"):
        for n in (1, 3):
            case = heave_case(400, 21, model=model, e=0.0, vary_h=False, amplitude=0.7, period=1.6)
            case.params["n_substeps"] = n
            h = float(case.times[1] - case.times[0])
            a, b = H.drive(flavours["native"], case), H.drive(flavours["python"], case)
            assert H.same_run_exactly(a, b), (model, n, a.error, b.error)
            if model == "unilateral":
                assert b.error is None
                peaks[n] = (_col(b, "peak_snap_impulse")[-1], _col(b, "peak_snap_tension")[-1])
            else:
                assert b.error is not None and b.error[1] == 3  # the default stops at the slack cable
    (P1, F1), (P3, F3) = peaks[1], peaks[3]
    assert P1 > 100 and P3 == pytest.approx(P1, rel=SUBSTEP_IMPULSE_RTOL)
    assert F1 == pytest.approx(P1 / h, rel=1e-12) and F3 == pytest.approx(3 * P3 / h, rel=1e-12)
