"""What the two engines of `dualcrane.experiments.runner` do with the ship component's parameters, as a
user gives them (`--set` values are strings): both engines must agree on what runs, what
stops and which rows are kept."""

import math

import numpy as np
import pytest

from dualcrane.experiments import runner
from dualcrane.core.motion.recorded import RecordEndError
from dualcrane.experiments.request import RunRequest

LAB_STEP = 0.01 * math.sqrt(1 / 32)
#: a recorded motion played back by both engines (and by an .ssp) against RecordedMotion
#: itself: the same core spline at the same instants, round-off only; measured 2.2e-16 m
#: on signals of 0.27-0.5 m (10x)
SAME_CORE = 2.5e-15


def run(engine, **kw):
    return runner.run_one(RunRequest("case", engine=engine, **kw))[0]


@pytest.mark.parametrize("text, on", [("false", False), ("0", False), ("true", True), ("1", True)])
def test_boolean_set_values_mean_the_same_in_both_engines(fmu_dir, text, on):
    """`--set ship.hexapod=false` must turn the legs off in the reference engine too (the
    string 'false' is not truthy there); Lab_heave: 31.25 mm heave, inside every limit."""
    res = {e: run(e, scenario="Lab_heave", control="off", stop_time=0.5, overrides=[f"ship.hexapod={text}"])
           for e in ("fmpy", "reference")}
    for e, r in res.items():
        assert r.error is None, e
        peak = np.max(np.abs(r.columns["ship.leg_stroke_1"]))
        assert (peak > 1e-4) if on else (peak == 0.0), (e, text)
    ship = {e: sorted(k for k in r.columns if k.startswith("ship.") and "_dot" not in k) for e, r in res.items()}
    assert ship["fmpy"] == ship["reference"]  # the same ship outputs, legs included, on or off


def test_a_boolean_that_is_not_one_is_refused_naming_it(fmu_dir):
    """One Boolean parser (errors.parse_boolean) for .ssv files and --set, and one parameter
    reader for both engines: the master used to read 'maybe' as false, and the reference
    engine had a message of its own."""
    from dualcrane.cosim.ssp import SystemFileError
    for engine in ("reference", "fmpy"):
        with pytest.raises(SystemFileError, match=r"--set 'ship.hexapod=maybe': 'maybe' is not a valid Boolean"):
            run(engine, scenario="Lab_heave", stop_time=0.1, overrides=["ship.hexapod=maybe"])


def test_bad_motion_base_parameters_are_refused_before_the_run_with_the_fmu_names(fmu_dir):
    """A value of the wrong type is the reader's refusal; a well-typed but invalid value is
    the motion base's, named with the FMU's parameter."""
    from dualcrane.cosim.ssp import SystemFileError
    with pytest.raises(SystemFileError, match=r"--set 'ship.hexapod_limit_stroke=abc': 'abc' is not a valid Real"):
        run("reference", scenario="Lab_heave", stop_time=100.0, overrides=["ship.hexapod_limit_stroke=abc"])
    for text, needle in (("ship.hexapod_base_radius=-1", "'hexapod_base_radius' = -1.0"),
                         ("ship.hexapod_limits=bogus", "'hexapod_limits' = 'bogus'")):
        with pytest.raises(runner.RunError, match="ship: invalid motion-base parameters") as info:
            run("reference", scenario="Lab_heave", stop_time=100.0, overrides=[text])
        assert needle in str(info.value), text


def test_a_record_shorter_than_the_run_keeps_the_same_rows_in_both_engines(fmu_dir, tmp_path):
    """The reference engine's adaptive integrator would probe the motion at the stop time and
    stop before its first row; it now runs to the record's last communication point and
    reports the error the FMU reports at the next one."""
    t = np.arange(0.0, 3.0 + 1e-9, 0.05)
    rec = tmp_path / "short.csv"
    rec.write_text("time [s],surge [m]\n" + "".join(f"{x!r},{0.5 * math.sin(0.8 * x)!r}\n" for x in t.tolist()))
    over = ["ship.motion_source=recorded", f"ship.record_file={rec}", "ship.ramp_time=0"]
    res = {e: run(e, scenario="Run37", control="off", stop_time=5.0, overrides=over) for e in ("fmpy", "reference")}
    ref = res["reference"]
    assert isinstance(ref.error, RecordEndError) and "short.csv" in str(ref.error)
    assert "past the end of the record (it ends at t=3 s)" in str(ref.error)
    assert "short.csv" in str(res["fmpy"].error) and "ends at t=3 s" in str(res["fmpy"].error)
    assert len(ref.columns["time"]) == len(res["fmpy"].columns["time"]) == 301  # 0 ... 3 s at 0.01 s
    np.testing.assert_allclose(ref.columns["ship.x"], res["fmpy"].columns["ship.x"], rtol=0, atol=SAME_CORE)


def test_a_system_folder_runs_at_its_own_base_step(fmu_dir):
    """systems/lab_model's DefaultExperiment gives osp:FixedStepAlgorithm baseStepSize =
    0.01 / sqrt(32) s: run as a folder (not as a shipped scenario) it uses that step."""
    r = run("fmpy", system=str(runner.systems_dir() / "lab_model"), stop_time=0.1)
    assert r.error is None
    t = r.columns["time"]
    assert t[1] == pytest.approx(LAB_STEP, rel=1e-12) and len(t) == int(math.floor(0.1 / LAB_STEP + 1e-9)) + 1


def test_a_record_next_to_its_parameter_file_travels_with_it(fmu_dir, tmp_path, monkeypatch):
    """A ship.ssv with record_file="rec.csv" means the rec.csv beside it: for our master and
    the reference engine (from any working directory) and inside an .ssp packaged from it."""
    import zipfile

    from dualcrane.cosim.master import simulate_system
    from dualcrane.core.motion.recorded import RecordedMotion
    from dualcrane.cosim.ssp_package import package_ssp

    src = runner.systems_dir() / "open_loop" / "parameters" / "Default_off"  # ship.ssv, pose.ssv
    sets = tmp_path / "my_sets" / "Recorded"
    sets.mkdir(parents=True)
    for f in src.glob("*.ssv"):
        text = f.read_text()
        if f.stem == "ship":
            text = text.replace("  </ssv:Parameters>",
                                '    <ssv:Parameter name="motion_source"><ssv:String value="recorded"/></ssv:Parameter>\n'
                                '    <ssv:Parameter name="record_file"><ssv:String value="rec.csv"/></ssv:Parameter>\n'
                                "  </ssv:Parameters>")
        (sets / f.name).write_text(text)
    t = np.arange(0.0, 10.0 + 1e-9, 0.05)
    (sets / "rec.csv").write_text("time [s],heave [m]\n" + "".join(f"{x!r},{0.4 * math.sin(0.6 * x)!r}\n"
                                                                   for x in t.tolist()))
    want = RecordedMotion.from_csv(sets / "rec.csv", ramp_time=5.0)  # the set's ramp_time
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    system = str(runner.systems_dir() / "open_loop")
    for engine in ("fmpy", "reference"):
        r = run(engine, system=system, parameters=[str(sets)], stop_time=3.0)
        assert r.error is None, (engine, r.error)
        z = [want.evaluate(float(x)).z for x in r.columns["time"]]
        np.testing.assert_allclose(r.columns["ship.z"], z, rtol=0, atol=SAME_CORE, err_msg=engine)
    archive = package_ssp(runner.systems_dir() / "open_loop", fmu_dir, tmp_path / "rec.ssp", parameters=str(sets))
    assert "parameters/Recorded/rec.csv" in zipfile.ZipFile(archive).namelist()
    res = simulate_system(archive, stop_time=3.0, step=0.01)
    assert res.ok, res.error
    np.testing.assert_allclose(res.columns["ship.z"], [want.evaluate(float(x)).z for x in res.columns["time"]],
                               rtol=0, atol=SAME_CORE)
