"""Operability studies (issue #14): statistics and criteria against hand values, the
workable probability against a hand sum, a boundary in Hs from the linearity of the
uncontrolled response, and the same summary on local processes and on a Dask
LocalCluster."""

import csv
import json
import math

import numpy as np
import pytest

from dualcrane.experiments import operability as op
from dualcrane.experiments.runner import resolve
from dualcrane.experiments.scheduler import SchedulerError, parse_scheduler

SEA = "Sea_JONSWAP_Hs2_Tp10"


def test_statistics_against_hand_values():
    v = [3.0, 1.0, 2.0, 4.0]
    assert op.Statistic().of(v, "max") == 2.5
    # numpy's default (linear) quantile: position q (n - 1) = 2.7 -> 3 + 0.7 (4 - 3)
    assert op.parse_statistic("quantile:0.9").of(v, "max") == pytest.approx(3.7, abs=1e-12)
    # for a minimum the conservative side is the low one: the 0.1 quantile, 1 + 0.3 (2 - 1)
    assert op.parse_statistic("quantile:0.9").of(v, "min") == pytest.approx(1.3, abs=1e-12)
    assert math.isnan(op.Statistic().of([1.0, math.nan], "max"))  # a stopped seed has no value
    assert op.parse_statistic("quantile:0.9").describe("min", 4) == "0.1-quantile (linear) of the 4 seeds' minima"


@pytest.mark.parametrize("text, message", [
    ("excursion_max>=1", "is a maximum"), ("tension_min<=1", "is a minimum"), ("bogus<=1", "unknown criterion"),
    ("excursion_max<=nan", "not a finite number"), ("excursion_max", "expected NAME"),
])
def test_bad_criteria_are_refused_by_name(text, message):
    with pytest.raises(ValueError, match=message):
        op.parse_criterion(text)


def test_criterion_senses():
    assert op.parse_criterion("excursion_max<=0.5").met(0.5) and not op.parse_criterion("excursion_max<=0.5").met(0.51)
    assert op.parse_criterion("tension_min>=1e4").met(1e4) and not op.parse_criterion("tension_min=1e4").met(9999.0)
    assert not op.parse_criterion("excursion_max<=0.5").met(math.nan)


@pytest.mark.parametrize("text, kind, workers", [
    ("processes", "processes", 2), ("processes:3", "processes", 3), ("local:2", "local", 2),
    ("tcp://10.1.2.3:8786", "address", None)])
def test_scheduler_names(text, kind, workers):
    s = parse_scheduler(text, jobs=2)
    assert (s.kind, s.workers) == (kind, workers)


@pytest.mark.parametrize("text", ["local:0", "local:x", "mpi:2", "processes:1.5"])
def test_bad_schedulers_are_refused(text):
    with pytest.raises(SchedulerError, match="--scheduler"):
        parse_scheduler(text)


def _study(tmp_path, **kw):
    system, params = resolve(SEA, "on")
    args = dict(hs=[1.0, 2.0], tp=[8.0, 10.0], seeds=[1, 2], duration=10.0, controllers={"on": (system, params)},
                criteria=[op.parse_criterion("excursion_max<=0.05")])
    args.update(kw)
    return op.Study(**args)


def test_workable_probability_against_a_hand_sum(tmp_path):
    """A 2 x 2 scatter diagram (occurrences 40, 30, 20, 10) and hand-made case rows: the
    cells (1, 8) and (2, 10) are workable, so the operability is (40 + 10) / 100."""
    f = tmp_path / "scatter.csv"
    f.write_text("# site X\nHs,Tp,occurrence\n1,8,40\n1,10,30\n2,8,20\n2,10,10\n")
    scatter = op.read_scatter(f)
    assert scatter == {(1.0, 8.0): 0.4, (1.0, 10.0): 0.3, (2.0, 8.0): 0.2, (2.0, 10.0): 0.1}
    study = _study(tmp_path, scatter=scatter)
    value = {(1.0, 8.0): 0.01, (1.0, 10.0): 0.06, (2.0, 8.0): 0.04, (2.0, 10.0): 0.02}
    rows = {}
    for c in study.cases():
        r = {**c, "completed": True, "stopped_at": "", "error": "", **{k: math.nan for k in op.CRITERIA}}
        r["excursion_max"] = value[(c["Hs"], c["Tp"])]
        rows[c["label"]] = r
    # the (2, 8) cell has a seed whose run stopped: not workable although its mean meets the limit
    stopped = op.case_label("on", 2.0, 8.0, 2)
    rows[stopped].update(completed=False, stopped_at=3.2, reason="cable 1 slack", error="cable 1 went slack")
    s = op.summarize(study, rows, tmp_path)
    work = {(c["Hs"], c["Tp"]): c["workable"] for c in s["cells"]}
    assert work == {(1.0, 8.0): True, (1.0, 10.0): False, (2.0, 8.0): False, (2.0, 10.0): True}
    assert s["operability"]["on"] == pytest.approx(0.4 + 0.1, abs=1e-15)
    assert s["failed_cases"] == [{"label": stopped, "stopped_at": 3.2, "reason": "cable 1 slack",
                                  "error": "cable 1 went slack"}]
    # the summary says how many seeds of each cell completed and which stopped, where and why (#17)
    cell = {(c["Hs"], c["Tp"]): c for c in s["cells"]}
    assert (cell[(2.0, 8.0)]["completed"], cell[(1.0, 8.0)]["completed"]) == (1, 2)
    assert cell[(2.0, 8.0)]["stopped"] == f"{stopped} stopped at t = 3.2 s (cable 1 slack)"
    assert cell[(1.0, 8.0)]["stopped"] == ""
    summary_rows = list(csv.DictReader(line for line in (tmp_path / "summary.csv").open() if not line.startswith("#")))
    assert [r["stopped"] for r in summary_rows].count(f"{stopped} stopped at t = 3.2 s (cable 1 slack)") == 1
    assert s["estimators"] == {"excursion_max": "mean of the 2 seeds' maxima"}
    text = (tmp_path / "summary.csv").read_text()
    assert text.startswith("# statistic: excursion_max: mean of the 2 seeds' maxima\n")


def test_scatter_file_errors_name_file_and_line(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("Hs,Tp,probability\n1,8,0.5\n1,8,0.5\n")
    with pytest.raises(op.DataFileError, match=r"s\.csv, line 3: the cell Hs 1 m, Tp 8 s appears twice"):
        op.read_scatter(f)


#: linearity of the uncontrolled response in Hs at fixed seed and Tp (every wave
#: amplitude scales with Hs, the phases do not): measured ratios 4.00 and 4.00 of the
#: Hs 4 m to the Hs 1 m excursion over 10 s; the payload swing is small enough (< 1 m on a
#: 24 m cable) for the pendulum to stay linear to 1 %.
LINEARITY_TOL = 0.02


def test_cells_above_a_chosen_hs_fail(fmu_dir, tmp_path):
    """Uncontrolled (cranes held still), one seed: the excursion grows linearly with Hs, so
    a limit between the Hs 1 m values of every Tp and the Hs 4 m values makes exactly the
    Hs 4 m row fail; the table shows that boundary."""
    system, params = resolve(SEA, "off")
    study = _study(tmp_path, hs=[1.0, 4.0], seeds=[1], controllers={"off": (system, params)})
    s = op.run_study(study, tmp_path / "a", scheduler=parse_scheduler("processes:2"), fmu_dir=fmu_dir)
    stat = {(c["Hs"], c["Tp"]): c["excursion_max"] for c in s["cells"]}
    for tp in study.tp:
        assert stat[(4.0, tp)] / stat[(1.0, tp)] == pytest.approx(4.0, rel=LINEARITY_TOL)
    lo, hi = max(stat[(1.0, tp)] for tp in study.tp), min(stat[(4.0, tp)] for tp in study.tp)
    assert lo < hi  # the boundary exists for one limit across the Tp columns
    rows = op.read_cases(tmp_path / "a" / "cases.csv")
    study.criteria = [op.Criterion("excursion_max", math.sqrt(lo * hi))]
    s2 = op.summarize(study, rows, tmp_path / "a")
    assert {(c["Hs"], c["Tp"]): c["workable"] for c in s2["cells"]} == {
        (1.0, 8.0): True, (1.0, 10.0): True, (4.0, 8.0): False, (4.0, 10.0): False}


def _sorted_cases(path):
    with open(path, newline="") as f:
        return sorted(csv.DictReader(f), key=lambda r: r["label"])


@pytest.mark.slow
def test_processes_and_local_cluster_give_identical_summaries(fmu_dir, tmp_path):
    """The study of issue #14: 2 Hs x 2 Tp x 2 seeds x 60 s at the sea-state example's rig,
    on two local processes and on a Dask LocalCluster of two workers: the same numbers, bit
    for bit, and a heat map."""
    from dualcrane.cli.operability import plot_heatmaps
    study = _study(tmp_path, duration=60.0)
    a = op.run_study(study, tmp_path / "p", scheduler=parse_scheduler("processes:2"), fmu_dir=fmu_dir)
    b = op.run_study(study, tmp_path / "d", scheduler=parse_scheduler("local:2"), fmu_dir=fmu_dir)
    assert a == b
    assert (tmp_path / "p" / "summary.csv").read_bytes() == (tmp_path / "d" / "summary.csv").read_bytes()
    assert _sorted_cases(tmp_path / "p" / "cases.csv") == _sorted_cases(tmp_path / "d" / "cases.csv")
    pngs = plot_heatmaps(a, tmp_path / "p")
    assert pngs and all(p.stat().st_size > 10_000 for p in pngs)


def test_local_cluster_equals_processes_on_a_small_study(fmu_dir, tmp_path):
    """The default run's version of the test above: 2 Hs x 1 Tp x 1 seed x 10 s."""
    study = _study(tmp_path, tp=[10.0], seeds=[1])
    a = op.run_study(study, tmp_path / "p", scheduler=parse_scheduler("processes:2"), fmu_dir=fmu_dir)
    b = op.run_study(study, tmp_path / "d", scheduler=parse_scheduler("local:2"), fmu_dir=fmu_dir)
    assert a == b
    assert _sorted_cases(tmp_path / "p" / "cases.csv") == _sorted_cases(tmp_path / "d" / "cases.csv")
    # every case wrote its time series, and the summary kept the exact floats
    assert len(list((tmp_path / "p" / "cases").glob("*.csv"))) == 2
    assert all(np.isfinite(c["excursion_max"]) for c in a["cells"])
    # each case's time series carries its run record: the rig `dualcrane metrics` reads, the case, completion
    from dualcrane.experiments.record import read_record
    for path in (tmp_path / "p" / "cases").glob("*.csv"):
        rec = read_record(path)
        assert rec["completed"] and rec["stop_time"] == 10.0 and rec["end_time"] == pytest.approx(10.0, abs=1e-9)
        assert rec["study"]["Hs"] in (1.0, 2.0) and rec["study"]["seed"] == 1 and f"ship.Hs={rec['study']['Hs']!r}" \
            in rec["overrides"]
        assert rec["rig"]["Lb1"] > 0 and rec["rows"] == len(path.read_text().splitlines()) - 1


def test_resume_skips_finished_cases(fmu_dir, tmp_path):
    study = _study(tmp_path, hs=[1.0], tp=[10.0], seeds=[1, 2])
    out = tmp_path / "r"
    op.run_study(study, out, scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir)
    before = (out / "cases.csv").read_text()
    ran = []
    s = op.run_study(study, out, scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir, resume=True,
                     on_case=ran.append)
    assert ran == [] and (out / "cases.csv").read_text() == before
    assert s["cells"][0]["seeds"] == 2


def _two_heading_rao(path, factor):
    """The shipped box barge as heading 180 and, as heading 150, the same table with every
    amplitude times ``factor`` (phases unchanged)."""
    from dualcrane.core.motion import seaway as sw
    rao = sw.example_rao()
    lines = ["heading_deg,omega_rad_s,surge_amp_m_per_m,surge_phase_rad,heave_amp_m_per_m,heave_phase_rad,"
             "pitch_amp_rad_per_m,pitch_phase_rad"]
    for heading, f in ((180.0, 1.0), (150.0, factor)):
        for i, w in enumerate(rao.omega):
            lines.append(",".join(repr(float(v)) for v in [heading, w, *(
                x for d in sw.DOFS for x in (f * rao.amplitude[d][i], rao.phase[d][i]))]))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_heading_chooses_the_rows_of_a_two_heading_rao_table(fmu_dir, tmp_path):
    """--heading through a study (the table travels in the archive): the 150 deg heading's
    RAOs are half the head sea's, so the ship moves exactly half as far at every instant
    (measured: equal to 1e-16 of the amplitude) and the uncontrolled payload about half
    (linear response, LINEARITY_TOL); a heading the table lacks is refused by name."""
    rao = _two_heading_rao(tmp_path / "rao2.csv", 0.5)
    system, params = resolve(SEA, "off")
    cols, exc = {}, {}
    for heading in (180.0, 150.0):
        study = _study(tmp_path, hs=[2.0], tp=[10.0], seeds=[1], duration=6.0, controllers={"off": (system, params)},
                       heading=heading, rao_file=str(rao))
        out = tmp_path / f"h{heading:g}"
        s = op.run_study(study, out, scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir)
        assert s["heading_deg"] == heading and s["rao_file"] == str(rao)
        label = op.case_label("off", 2.0, 10.0, 1)
        with open(out / "cases" / f"{label}.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        cols[heading] = {k: np.array([float(r[k]) for r in rows]) for k in ("ship.x", "ship.z", "ship.theta")}
        exc[heading] = s["cells"][0]["excursion_max"]
    for k, v in cols[180.0].items():
        assert np.max(np.abs(v)) > 0
        np.testing.assert_allclose(cols[150.0][k], 0.5 * v, rtol=0, atol=1e-12 * np.max(np.abs(v)))
    assert exc[150.0] / exc[180.0] == pytest.approx(0.5, rel=LINEARITY_TOL)
    bad = _study(tmp_path, controllers={"off": (system, params)}, heading=90.0, rao_file=str(rao))
    with pytest.raises(op.DataFileError, match=r"rao2\.csv, column 'heading_deg': no wave heading 90 deg; "
                                               r"the table has 180, 150 deg"):
        op.study_raos(bad)
    # the shipped table is head seas only; without --heading a table of several is refused
    with pytest.raises(op.DataFileError, match=r"rao_box_barge\.csv: no wave heading 90 deg"):
        op.study_raos(_study(tmp_path, controllers={"off": (system, params)}, heading=90.0))
    with pytest.raises(op.DataFileError, match=r"the table has 2 wave headings \(180, 150 deg\); choose one"):
        op.study_raos(_study(tmp_path, controllers={"off": (system, params)}, rao_file=str(rao)))


class _RecordingScheduler:
    """Takes the tasks and the shared value of a study without running them."""

    def run(self, fn, tasks, on_result=None, on_progress=None, shared=None):
        self.fn, self.tasks, self.shared = fn, list(tasks), shared
        return [None] * len(self.tasks)


#: a case task without its archive: its labels, overrides and geometry (measured 0.6 kB)
TASK_BYTES_MAX = 2_000


def test_archives_travel_once_per_controller_not_once_per_case(fmu_dir, tmp_path):
    """16 cases of two controllers: the two archives (about 1 MB each) are the scheduler's
    shared value, sent to each worker once; each task names its archive by sha256 only."""
    import pickle
    study = _study(tmp_path, controllers={"on": resolve(SEA, "on"), "off": resolve(SEA, "off")})
    rec = _RecordingScheduler()
    op.run_study(study, tmp_path / "x", scheduler=rec, fmu_dir=fmu_dir)
    assert len(rec.tasks) == 16 and rec.fn is op.run_case_task
    assert len(rec.shared) == 2 and all(len(v) > 100_000 for v in rec.shared.values())
    assert {t["sha256"] for t in rec.tasks} == set(rec.shared)
    assert max(len(pickle.dumps(t)) for t in rec.tasks) < TASK_BYTES_MAX


def test_a_case_a_signal_stopped_is_run_again_on_resume(fmu_dir, tmp_path):
    """SIGTERM during a case: the run stops at its next step with its rows and reason
    'interrupted, SIGTERM' (#12); such a row is not done, so --resume runs that case again
    and no other."""
    import signal

    from dualcrane.cosim import interrupt
    study = _study(tmp_path, hs=[1.0], tp=[10.0], seeds=[1, 2], duration=2.0)
    rec = _RecordingScheduler()
    op.run_study(study, tmp_path / "x", scheduler=rec, fmu_dir=fmu_dir)
    first, second = rec.tasks
    try:
        with interrupt.stop_on_signals():
            interrupt.request(signal.SIGTERM)
            row = op.run_case_task(second, rec.shared)
    finally:
        interrupt.clear()  # the flag outlives the block: the other tests' runs must not see it
    assert not row["completed"] and row["reason"] == "interrupted, SIGTERM" and op.is_interrupted(row)
    out = tmp_path / "r"
    out.mkdir()
    with open(out / "cases.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=op.CASE_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerow({**first, "completed": True, "excursion_max": 0.01})
        w.writerow(row)
    op.run_study(study, out, scheduler=rec, fmu_dir=fmu_dir, resume=True)
    assert [t["label"] for t in rec.tasks] == [second["label"]]


def test_a_study_that_cannot_mean_what_it_says_is_refused(tmp_path):
    """Before anything runs: a base case not driven by the sea, stroke_max without the
    motion base, a --set of what the study sets itself; a resumed study whose cases were run
    with other settings (the grid and the criteria may change, the runs' settings may not)."""
    from dualcrane.core.errors import ParameterError
    run37 = resolve("Run37", "on")
    with pytest.raises(ParameterError, match=r"ship.motion_source is 'sinusoids', so Hs, Tp and the seed would "
                                             r"change nothing"):
        op.check_study(_study(tmp_path, controllers={"on": run37}))
    with pytest.raises(ParameterError, match=r"stroke_max needs the motion base's legs; --set ship.hexapod=true"):
        op.check_study(_study(tmp_path, criteria=[op.parse_criterion("stroke_max<=0.1")]))
    op.check_study(_study(tmp_path, criteria=[op.parse_criterion("stroke_max<=0.1")], overrides=["ship.hexapod=true"]))
    with pytest.raises(ParameterError, match=r"--set ship.Tp=8: ship.Tp is set by the study itself"):
        op.check_study(_study(tmp_path, overrides=["ship.Tp=8"]))
    before = json.loads(json.dumps(op.study_parameters(_study(tmp_path)), default=str))
    assert op.resume_conflicts(before, _study(tmp_path, hs=[1.0, 2.0, 3.0], seeds=[1, 2, 3],
                                              criteria=[op.parse_criterion("tension_min>=1e4")])) == []
    assert op.resume_conflicts(before, _study(tmp_path, duration=20.0, overrides=["rig.mp=2000"])) == [
        "duration: 10.0 before, 20.0 now", "overrides: [] before, ['rig.mp=2000'] now"]


def test_seaway_command_takes_the_heading(tmp_path, capsys):
    """`dualcrane seaway --rao T --heading 150`: the ship moves half as far as at 180 (the
    table's 150 deg amplitudes are half); a heading the table lacks is refused by name."""
    from dualcrane.cli.main import main
    rao = _two_heading_rao(tmp_path / "rao2.csv", 0.5)
    cols = {}
    for h in (180, 150):
        out = tmp_path / f"sea{h}.csv"
        assert main(["seaway", "--hs", "2", "--tp", "10", "--duration", "20", "--seed", "3", "--rao", str(rao),
                     "--heading", str(h), "--output", str(out)]) == 0
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        cols[h] = data[:, 2:]
    np.testing.assert_allclose(cols[150], 0.5 * cols[180], rtol=0, atol=1e-14 * np.max(np.abs(cols[180])))
    with pytest.raises(SystemExit, match=r"no wave heading 90 deg; the table has 180, 150 deg"):
        main(["seaway", "--hs", "2", "--tp", "10", "--duration", "20", "--seed", "3", "--rao", str(rao),
              "--heading", "90", "--output", str(tmp_path / "x.csv")])


def test_fmus_built_from_other_sources_are_refused_before_the_study(fmu_dir, tmp_path):
    """An IKController.fmu without the variables the system connects (here: another FMU
    under its name) would make every case fail alike on the workers: refused at once, naming
    the FMU and the variable, with the rebuild command."""
    import shutil
    from dualcrane.cosim.ssp import SystemFileError
    stale = tmp_path / "fmus"
    shutil.copytree(fmu_dir, stale)
    shutil.copy(stale / "LuffActuator.fmu", stale / "IKController.fmu")
    study = _study(tmp_path)
    with pytest.raises(SystemFileError, match=r"controller 'on': the FMU .*IKController.fmu of 'ik' has no variable "
                                              r"'\w+' that the system connects \(\d+ missing\).*dualcrane build-fmus"):
        op.run_study(study, tmp_path / "x", scheduler=_RecordingScheduler(), fmu_dir=stale)
    op.check_fmus(study, fmu_dir)  # the session's FMUs are the systems'


def test_the_archive_cache_of_a_worker_is_bounded(tmp_path, monkeypatch):
    """Content-addressed archives in the temp folder: written once, found again; writing a
    new one keeps the CACHE_KEEP newest (itself included) and any used recently."""
    import os
    import tempfile
    import time
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    old = time.time() - 10 * op.CACHE_GRACE_S
    for i in range(op.CACHE_KEEP + 5):
        f = tmp_path / f"{op.CACHE_PREFIX}{i:016x}.ssp"
        f.write_bytes(b"x")
        os.utime(f, (old + i, old + i))
    recent = tmp_path / f"{op.CACHE_PREFIX}{'f' * 16}.ssp"
    recent.write_bytes(b"y")  # used just now by another case
    calls = []
    path = op.cached_archive("ab" * 32, lambda: calls.append(1) or b"archive")
    assert path.read_bytes() == b"archive" and calls == [1]
    assert op.cached_archive("ab" * 32, lambda: calls.append(1) or b"other") == path and calls == [1]
    left = sorted(p.name for p in tmp_path.glob(f"{op.CACHE_PREFIX}*.ssp"))
    newest_old = [f"{op.CACHE_PREFIX}{i:016x}.ssp" for i in range(5 + 2, op.CACHE_KEEP + 5)]
    assert left == sorted([path.name, recent.name] + newest_old)  # CACHE_KEEP - 2 old ones + recent + new
    # archives used within CACHE_GRACE_S are never removed, however many there are
    for i in range(2 * op.CACHE_KEEP):
        (tmp_path / f"{op.CACHE_PREFIX}{i:015x}g.ssp").write_bytes(b"z")
    before = set(tmp_path.glob(f"{op.CACHE_PREFIX}*g.ssp"))
    op.cached_archive("cd" * 32, lambda: b"third")
    assert set(tmp_path.glob(f"{op.CACHE_PREFIX}*g.ssp")) == before


def test_a_study_leaves_no_temporary_files(fmu_dir, tmp_path, monkeypatch):
    """#12: nothing is left in the temp folder, in this process or in worker processes: the
    study's archive copies are removed at its end (without that, one per controller and
    study stayed), a case's extracted archive and FMUs after it (the master and the ssp
    reader remove their own; run_case_task removes whatever else a case registered, since a
    worker process ends with os._exit and never runs atexit)."""
    import tempfile
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setenv("TMPDIR", str(tmp))  # worker processes' too (measured: processes:2 leaves none either,
    study = _study(tmp_path, hs=[1.0], tp=[10.0], seeds=[1], duration=1.0)  # 8 s more here: not in the default run)
    s = op.run_study(study, tmp_path / "out", scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir)
    assert [c["completed"] for c in s["cells"]] == [1]
    assert sorted(p.name for p in tmp.iterdir()) == []


def test_a_case_over_the_step_bound_is_refused_unless_forced(fmu_dir, tmp_path, capsys):
    """`dualcrane run`'s bound of 10^7 steps, per case (here a bound of 50 against a 1 s case
    at 0.01 s: 100 steps, so nothing steps); --force (max_steps None) runs it; the command
    line refuses a study whose --duration / --step is over the bound before it starts."""
    from dualcrane.cli.main import main
    capped = _study(tmp_path, hs=[1.0], tp=[10.0], seeds=[1], duration=1.0, step=0.01, max_steps=50)
    op.run_study(capped, tmp_path / "c", scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir)
    (row,) = op.read_cases(tmp_path / "c" / "cases.csv").values()
    assert "100 steps" in row["error"] and "--force" in row["error"] and not row["completed"]
    forced = _study(tmp_path, hs=[1.0], tp=[10.0], seeds=[1], duration=1.0, step=0.01, max_steps=None)
    op.run_study(forced, tmp_path / "f", scheduler=parse_scheduler("processes:1"), fmu_dir=fmu_dir)
    (row,) = op.read_cases(tmp_path / "f" / "cases.csv").values()
    assert row["completed"] and not row["error"]
    assert main(["operability", "--scenario", SEA, "--hs", "1", "--tp", "10", "--duration", "2e5", "--step", "0.01",
                 "--criterion", "excursion_max<=0.05", "--out", str(tmp_path / "o")]) == 2
    assert "2e+07 steps per case, more than 1e+07: give --force" in capsys.readouterr().err
    for bad in ("0", "-0.01", "nan"):  # a step that makes no grid: one message, no traceback
        assert main(["operability", "--scenario", SEA, "--hs", "1", "--tp", "10", "--duration", "10", "--step", bad,
                     "--criterion", "excursion_max<=0.05", "--out", str(tmp_path / "o")]) == 2
        assert f"--step {float(bad)}: must be finite and > 0 s" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
