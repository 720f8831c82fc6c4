"""ShipMotion.fmu beyond sinusoids: an irregular sea through RAOs, recorded motion, Froude
scaling and the hexapod motion base, each compared with the core object it wraps
(`dualcrane.fmu.interface`, `dualcrane.core.motion.seaway`, `dualcrane.core.motion.recorded`, `dualcrane.core.scaling`,
`dualcrane.core.hexapod`) at the communication points.

Tolerance ``SAME_CORE = 1e-12`` (relative, floor 1 in the unit): the adapter calls the
same core code with the same doubles, so the values must be bit-identical up to the
order of a few float operations (see tests/fmu/test_fmus.py).
"""

import math

import numpy as np
import pytest

import dualcrane  # noqa: F401  (the host copy before any FMU is loaded)
from dualcrane.core import hexapod
from dualcrane.fmu import interface as motion
from dualcrane.core import scaling
from dualcrane.core.motion import seaway
from dualcrane.core.motion.recorded import RecordedMotion
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid

from fmu_helpers import ERROR, OK, ROOT, Instance, WARNING

SAME_CORE = 1e-12
POSE = ("x", "x_dot", "x_ddot", "z", "z_dot", "z_ddot", "theta", "theta_dot", "theta_ddot")
LAM = 1.0 / 32.0


def close(a, b, rtol=SAME_CORE):
    return abs(a - b) <= rtol * max(1.0, abs(b))


def run(fmu, params, t0, h, n):
    """[(t, {output: value})] after initialization and after each of n steps."""
    s = Instance(fmu).init(start_time=t0, **params)
    names = [v.name for v in s.md.modelVariables if v.causality == "output"]
    out = [(t0, dict(zip(names, s.get_many(names))))]
    try:
        for k in range(n):
            t = t0 + k * h
            s.step(t, h)
            out.append((t + h, dict(zip(names, s.get_many(names)))))
    finally:
        s.free()
    return out


def assert_pose(rows, core):
    for t, v in rows:
        st = core.evaluate(t)
        for n in POSE:
            assert close(v[n], getattr(st, n)), (t, n, v[n], getattr(st, n))


def test_seaway_equals_the_core_sea_through_the_shipped_rao(fmus):
    params = {"motion_source": "seaway", "spectrum": "jonswap", "Hs": 3.0, "Tp": 9.0, "gamma": 2.0, "seed": 11,
              "n_components": 150, "ramp_time": 4.0}
    sea = seaway.Seaway(seaway.Jonswap(3.0, 9.0, 2.0), seaway.example_rao(), n_components=150, seed=11,
                        ramp_time=4.0)
    rows = run(fmus["ShipMotion"], params, 0.0, 0.1, 120)
    assert_pose(rows, sea)
    for t, v in rows:
        assert close(v["elevation"], sea.elevation(t))
    assert max(abs(v["z"]) for _, v in rows) > 0.1  # a real heave was compared
    # another seed is another sea
    other = run(fmus["ShipMotion"], dict(params, seed=12), 0.0, 0.1, 120)
    assert max(abs(a[1]["z"] - b[1]["z"]) for a, b in zip(rows, other)) > 0.05


def test_pierson_moskowitz_and_froude_scale(fmus):
    params = {"motion_source": "seaway", "spectrum": "pierson-moskowitz", "Hs": 2.0, "Tp": 8.0, "seed": 3,
              "n_components": 80, "ramp_time": 5.0, "froude_scale": LAM}
    sea = seaway.Seaway(seaway.PiersonMoskowitz(2.0, 8.0), seaway.example_rao(), n_components=80, seed=3,
                        ramp_time=5.0)
    scaled = scaling.ScaledMotion(sea, LAM)
    rows = run(fmus["ShipMotion"], params, 0.0, 0.02, 100)
    assert_pose(rows, scaled)
    for t, v in rows:  # the elevation is a length: lambda eta(t / sqrt(lambda))
        assert close(v["elevation"], LAM * sea.elevation(t / math.sqrt(LAM)))


def test_froude_scale_of_sinusoids_is_the_table7_image(fmus):
    """31.25 mm at 2.65 s from 1 m at 15 s (Chapter VII), exactly scaling.scale_motion."""
    full = ShipMotion((Sinusoid("surge", 1.0, 15.0), Sinusoid("pitch", math.radians(5.0), 12.0)), 5.0)
    params = dict(motion.parameters_of(full, LAM))
    rows = run(fmus["ShipMotion"], params, 0.0, 0.01, 400)
    assert_pose(rows, scaling.scale_motion(full, LAM))
    assert max(abs(v["x"]) for _, v in rows) == pytest.approx(0.03125, rel=1e-3)


def _record(tmp_path):
    t = np.arange(0.0, 20.0 + 1e-9, 0.1)
    lines = ["# test record", "time [s],surge [m],heave [mm],pitch [deg]"]
    for tt in t:
        lines.append(f"{tt:.1f},{0.5 * math.sin(0.7 * tt)!r},{300.0 * math.sin(0.5 * tt + 1.0)!r},"
                     f"{2.0 * math.sin(0.9 * tt)!r}")
    p = tmp_path / "record.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_recorded_motion_equals_the_core_playback_and_stops_at_the_end_of_the_record(fmus, tmp_path):
    path = _record(tmp_path)
    core = RecordedMotion.from_csv(path, kind="cubic", ramp_time=1.0)
    params = {"motion_source": "recorded", "record_file": str(path), "record_interpolation": "cubic",
              "ramp_time": 1.0}
    rows = run(fmus["ShipMotion"], params, 0.0, 0.05, 100)
    assert_pose(rows, core)
    s = Instance(fmus["ShipMotion"]).init(start_time=19.0, **dict(params, record_file=path.as_uri()))
    try:
        assert s.try_step(19.0, 0.5) == OK
        assert s.try_step(19.5, 0.75) == ERROR  # t = 20.25 is past the 20 s record
        errors = s.messages(ERROR)
        assert errors and "record.csv" in errors[0] and "t=20.25" in errors[0] and "ends at t=20" in errors[0]
    finally:
        s.free()


HEX = {"surge_amplitude_1": 1.0, "surge_period_1": 15.0, "heave_amplitude_1": 1.0, "heave_period_1": 15.0,
       "pitch_amplitude_1": math.radians(5.0), "pitch_period_1": 12.0, "ramp_time": 5.0, "froude_scale": LAM,
       "hexapod": True}


def test_hexapod_legs_equal_the_core_leg_kinematics(fmus):
    rows = run(fmus["ShipMotion"], HEX, 0.0, 0.01, 300)
    full = ShipMotion((Sinusoid("surge", 1.0, 15.0), Sinusoid("heave", 1.0, 15.0),
                       Sinusoid("pitch", math.radians(5.0), 12.0)), 5.0)
    traj = hexapod.trajectory(scaling.scale_motion(full, LAM), [t for t, _ in rows])
    worst = 0.0
    for k, (t, v) in enumerate(rows):
        for i in range(6):
            for q, arr in (("stroke", traj.legs.stroke), ("rate", traj.legs.rate),
                           ("acceleration", traj.legs.acceleration)):
                assert close(v[f"leg_{q}_{i + 1}"], arr[k, i]), (t, q, i)
            worst = max(worst, abs(v[f"leg_stroke_{i + 1}"]))
        assert v["hexapod_limit_exceeded"] == 0.0
    assert worst > 0.01  # strokes of centimetres were compared (the Chapter VII combined case)


def test_hexapod_limit_is_an_error_naming_leg_time_and_value_or_a_flag(fmus):
    big = dict(HEX, froude_scale=1.0 / 16.0)  # 62.5 mm of surge: beyond the 1.5 in range
    s = Instance(fmus["ShipMotion"]).init(**big)
    try:
        statuses = [s.try_step(k * 0.05, 0.05) for k in range(100)]
        assert ERROR in statuses
        k = statuses.index(ERROR)
        msg = s.messages(ERROR)[0]
        assert "motion base:" in msg and "exceeds" in msg and f"t={(k + 1) * 0.05:.6f}" in msg
        assert "hexapod_limits = 'flag'" in msg
    finally:
        s.free()
    rows = run(fmus["ShipMotion"], dict(big, hexapod_limits="flag"), 0.0, 0.05, 100)
    flags = [v["hexapod_limit_exceeded"] for _, v in rows]
    assert flags[k + 1] == 1.0 and flags[0] == 0.0 and set(flags) == {0.0, 1.0}
    s = Instance(fmus["ShipMotion"]).init(**dict(big, hexapod_limits="flag"))
    try:
        for j in range(100):
            assert s.try_step(j * 0.05, 0.05) == OK
        warnings = s.messages(WARNING)
        assert warnings and all("motion base:" in w for w in warnings)
        assert len(warnings) == len(set(warnings))  # one warning per channel, not per step
    finally:
        s.free()


def test_hexapod_off_leaves_the_legs_at_zero(fmus):
    rows = run(fmus["ShipMotion"], dict(HEX, hexapod=False), 0.0, 0.05, 20)
    assert all(v[f"leg_stroke_{i}"] == 0.0 and v[f"leg_rate_{i}"] == 0.0 for _, v in rows for i in range(1, 7))


def test_a_second_simulate_fmu_in_the_same_process_finds_the_lazily_imported_core(fmus, tmp_path):
    """fmpy.simulate_fmu deletes its unzip directory after each run, and our wrapper imports
    an adapter only once per process: a later run that needs a core module or data file
    the first run did not (recorded motion, the shipped RAO table) must find them in its
    own unzip directory.  A fresh interpreter that never imports the host's dualcrane."""
    import json
    import os
    import subprocess
    import sys
    import textwrap

    record = _record(tmp_path)
    code = textwrap.dedent(f"""
        import json, sys
        from fmpy import simulate_fmu
        fmu = {str(fmus["ShipMotion"])!r}
        out = []
        for sv in ({{"surge_amplitude_1": 1.0, "surge_period_1": 8.0}},
                   {{"motion_source": "recorded", "record_file": {str(record)!r}}},
                   {{"motion_source": "seaway", "Hs": 2.0, "Tp": 9.0}}):
            r = simulate_fmu(fmu, stop_time=1.0, step_size=0.1, start_values=sv, output=["x", "z"])
            out.append([float(r["x"][-1]), float(r["z"][-1])])
        # the FMU ran its own copy under its build's name, never a plain "dualcrane"
        assert "dualcrane" not in sys.modules and any(m.startswith("dualcrane_") for m in sys.modules)
        print(json.dumps(out))
    """)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DUALCRANE_FMU_DIR")}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=str(tmp_path),
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    rec = RecordedMotion.from_csv(record, ramp_time=5.0).evaluate(1.0)  # the FMU default ramp
    assert close(got[1][0], rec.x) and close(got[1][1], rec.z)
    sea = seaway.Seaway(seaway.Jonswap(2.0, 9.0), seaway.example_rao(), ramp_time=5.0).evaluate(1.0)
    assert close(got[2][1], sea.z)
