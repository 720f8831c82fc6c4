"""Parameter changes during a run (issue 15, `dualcrane.cosim.schedule`): the staircase of a
ramp, the ``--at`` form, and the master setting tunable parameters between steps -- and
refusing what it cannot set, by name and time."""

import math

import numpy as np
import pytest

from dualcrane.cosim import schedule
from dualcrane.cosim.master import simulate_system
from dualcrane.cosim.schedule import Change, ScheduleError
from dualcrane.experiments.runner import build_own_fmus, systems_dir

#: log-linear steps are exp/log of the end values: within a few ulps of the exact geometric series
LOG_RTOL = 1e-14


def test_log_linear_ramp_is_a_geometric_staircase_from_the_change_time():
    c = Change(31.0, "ik", "W_11", factor=1e6, ramp=1.0, steps=20)
    steps = schedule.staircase([c], lambda i, n: 2.0)
    assert [s.time for s in steps] == [31.0 + (i - 1) / 20 for i in range(1, 21)]
    for i, s in enumerate(steps, 1):
        assert s.value == pytest.approx(2.0 * 10 ** (6 * i / 20), rel=LOG_RTOL)
    assert steps[-1].value == 2e6  # the target exactly
    lin = schedule.staircase([Change(1.0, "ik", "W_22", value=5.0, ramp=0.5, steps=4, law="linear")],
                             lambda i, n: 1.0)
    assert [(s.time, s.value) for s in lin] == [(1.0, 2.0), (1.125, 3.0), (1.25, 4.0), (1.375, 5.0)]


def test_a_second_change_starts_from_the_first_ones_target_and_overlaps_are_refused():
    a = Change(1.0, "ik", "W_11", factor=10.0)
    b = Change(2.0, "ik", "W_11", factor=10.0)
    assert [s.value for s in schedule.staircase([b, a], lambda i, n: 3.0)] == [30.0, 300.0]
    with pytest.raises(ScheduleError, match="starts before the ramp of the previous change ends"):
        schedule.staircase([Change(1.0, "ik", "W_11", factor=2.0, ramp=2.0), b], lambda i, n: 1.0)
    with pytest.raises(ScheduleError, match="log-linear ramp from 0.0 to 5.0 needs two values of the same sign"):
        schedule.staircase([Change(1.0, "ik", "x", value=5.0, ramp=1.0, steps=20)], lambda i, n: 0.0)


def test_at_option_forms_and_errors():
    c = schedule.parse_at("31:1:ik.W_11=*1e6")
    assert (c.time, c.ramp, c.steps, c.law, c.instance, c.variable, c.factor, c.value) == \
        (31.0, 1.0, 20, "log-linear", "ik", "W_11", 1e6, None)
    c = schedule.parse_at("2.5:0.5:5:linear:ik.W_22=3")
    assert (c.time, c.ramp, c.steps, c.law, c.value) == (2.5, 0.5, 5, "linear", 3.0)
    assert schedule.parse_at("4:ik.W_33=7").steps == 1
    for bad, msg in (("ik.W_11=1", "give --at"), ("3:ik.W_11", "no '='"), ("x:ik.W_11=1", "time 'x' is not a number"),
                     ("3:1:2:cubic:ik.W_11=1", "law 'cubic' is not one of"), ("3:ik.W_11=nan", "is not finite")):
        with pytest.raises(ScheduleError, match=msg):
            schedule.parse_at(bad)


def test_grid_time_is_the_first_communication_point_at_or_after():
    assert schedule.grid_time(2.55, 0.0, 0.01) == pytest.approx(2.55, abs=1e-12)
    assert schedule.grid_time(2.551, 0.0, 0.01) == pytest.approx(2.56, abs=1e-12)
    assert schedule.grid_time(2.55 - 5e-10, 0.0, 0.01) == pytest.approx(2.55, abs=1e-12)


@pytest.fixture(scope="module")
def fmu_dirs(fmu_dir):
    """The session's FMUs of this tree (tests/conftest.py), never a stale build/fmus."""
    return [fmu_dir]


def _run(fmu_dirs, sched, stop=0.3, **kw):
    return simulate_system(systems_dir() / "ik_compensation", stop_time=stop, step=0.01, schedule=sched,
                           record=["ik.W_11", "ik.beta1_dot_cmd"], fmu_dirs=fmu_dirs, build_missing=build_own_fmus,
                           **kw)


def test_master_sets_a_tunable_parameter_between_steps(fmu_dirs):
    """The recorded W_11 follows the staircase on the grid (set before the propagation at
    each point), and the IK's commands change from the first step on, not before."""
    c = Change(0.1, "ik", "W_11", factor=1e6, ramp=0.1, steps=4)
    r = _run(fmu_dirs, (c,))
    base = _run(fmu_dirs, ())
    assert r.ok and base.ok
    W0 = base["ik.W_11"][0]
    t = r["time"]
    expect = np.full_like(t, W0)
    for s in schedule.staircase([c], lambda i, n: W0):
        expect[t >= s.time - 1e-9] = s.value
    assert np.array_equal(r["ik.W_11"], expect)
    # steps due at 0.1, 0.125, 0.15, 0.175 s: set at the first communication point at or after
    assert [round(a, 9) for a, *_ in r.info["schedule"]] == [0.1, 0.13, 0.15, 0.18]
    k = int(np.argmax(t >= 0.1 - 1e-9))
    assert np.array_equal(r["ik.beta1_dot_cmd"][:k], base["ik.beta1_dot_cmd"][:k])
    assert r["ik.beta1_dot_cmd"][k] != base["ik.beta1_dot_cmd"][k]


@pytest.mark.parametrize("change, msg", [
    (Change(0.1, "ik", "W_99", factor=2.0), r"change of ik.W_99 at t = 0.1 s: the FMU IKController.fmu of 'ik' has no "
                                            r"variable 'W_99'"),
    (Change(0.2, "luff1", "bandwidth", value=10.0), r"change of luff1.bandwidth at t = 0.2 s: luff1.bandwidth is a fixed "
                                                    r"parameter, not a tunable parameter"),
    (Change(0.2, "crane3", "W_11", value=1.0), r"change of crane3.W_11 at t = 0.2 s: the system has no component"),
    (Change(0.0, "ik", "W_11", value=1.0), r"change of ik.W_11 at t = 0 s is not after the run's start t = 0 s"),
])
def test_master_refuses_by_name_and_time(fmu_dirs, change, msg):
    with pytest.raises(ScheduleError, match=msg):
        _run(fmu_dirs, (dataclass_origin(change),))


def dataclass_origin(c):
    import dataclasses
    return dataclasses.replace(c, origin="--at test")


def test_an_annotation_in_a_run_file_is_read_and_a_replacing_file_drops_it(fmu_dirs, tmp_path):
    """The schedule of the shipped reweighted run's ik.ssv reaches the master; a user folder
    with its own ik.ssv (here the Default's, no annotation) replaces it, schedule and all."""
    import shutil
    pdir = systems_dir() / "ik_compensation" / "parameters"
    folder = pdir / "Fault_luff1_stuck_reweighted"
    r = simulate_system(systems_dir() / "ik_compensation", parameter_sets=[folder], stop_time=0.02, step=0.01,
                        record=["ik.W_11"], fmu_dirs=fmu_dirs, build_missing=build_own_fmus)
    assert r.ok and "schedule" not in r.info  # due at 31 s: nothing yet ...
    m = _master_steps(fmu_dirs, [folder])
    assert len(m) == 20 and m[0].time == 31.0 and "Fault_luff1_stuck_reweighted/ik.ssv:" in m[0].origin
    own = tmp_path / "mine"
    own.mkdir()
    shutil.copy(pdir / "Default" / "ik.ssv", own / "ik.ssv")
    assert _master_steps(fmu_dirs, [folder, own]) == []
    assert math.isclose(m[-1].value, 1e6 * 78713913600.0, rel_tol=1e-15)


def _master_steps(fmu_dirs, sets):
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import Master
    with Master(ssp.load_system(systems_dir() / "ik_compensation"), parameter_sets=sets, fmu_dirs=fmu_dirs,
                build_missing=build_own_fmus) as m:
        return list(m._steps)


def test_host_steps_are_the_master_grid_points():
    """What a C++ host gets: the grid index j where our master applies each step (the host
    sets it before step j - 1); a step due at or before the start is refused."""
    steps = schedule.staircase([Change(0.1, "ik", "W_11", factor=1e6, ramp=0.1, steps=4)], lambda i, n: 1.0)
    assert [j for j, *_ in schedule.host_steps(steps, 0.01)] == [10, 13, 15, 18]
    with pytest.raises(ScheduleError, match="is not after the run's start"):
        schedule.host_steps([schedule.Step(0.0, "ik", "W_11", 1.0)], 0.01)


def test_resolve_steps_reads_the_factored_folder_as_the_master_does(fmu_dirs):
    folder = systems_dir() / "ik_compensation" / "parameters" / "Fault_luff1_stuck_reweighted"
    assert _master_steps(fmu_dirs, [folder]) == schedule.resolve_steps(systems_dir() / "ik_compensation", [folder],
                                                                      fmu_dirs=fmu_dirs)
