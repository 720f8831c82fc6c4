"""`dualcrane configure` (src/dualcrane/cli/configure.py): a rig and a pose in an engineer's
terms give the crane state of the configurator (Eq. III.2-III.5) and the static tensions
(Eq. IV.1-IV.3); an unreachable pose exits 1 with the configurator's reason, no traceback.

The command is driven through its own parser (cli/main.py registers it)."""

import argparse
import math
import re

import pytest

from dualcrane.cli import configure as cfg
from dualcrane.core.configurator import configure
from dualcrane.core.geometry import CraneGeometry
from dualcrane.core.statics import static_tensions
from dualcrane.cosim import ssp
from dualcrane.cosim.ssp_package import render_ssv

#: printed with 10-12 significant digits: agreement with the core to this relative error
PRINT_PRECISION = 1e-9
ASYM = CraneGeometry(ds1=30.0, ds2=40.0, Lb1=30.0, Lb2=36.0, dp1=10.0, dp2=14.0, mp=3000.0)


def rig_file(path, geom=CraneGeometry(), units=None):
    units = units or {}
    si = cfg.RIG_UNITS
    params = []
    for n in si:
        unit, factor = units.get(n, (si[n], 1.0))
        params.append((n, "Real", float(getattr(geom, n)) / factor, unit))
    path.write_text(render_ssv("rig", params, "a test rig"), encoding="utf-8")
    return path


def run(capsys, *argv):
    ap = argparse.ArgumentParser(prog="dualcrane")
    sub = ap.add_subparsers(dest="command")
    cfg.add_parser(sub)
    args = ap.parse_args(["configure", *argv])
    rc = args.func(args)
    out = capsys.readouterr()
    return rc, out.out, out.err


def printed(out, name, unit):
    m = re.search(rf"^\s*{re.escape(name)}\s*=\s*(\S+) {re.escape(unit)}", out, re.M)
    assert m, (name, out)
    return float(m.group(1))


def printed_rad(out, name):
    m = re.search(rf"^\s*{re.escape(name)}\s*=\s*\S+ deg\s+\((\S+) rad\)", out, re.M)
    assert m, (name, out)
    return float(m.group(1))


def test_the_symmetric_run37_pose_gives_45_degrees(tmp_path, capsys):
    rc, out, err = run(capsys, "--rig", str(rig_file(tmp_path / "rig.ssv")), "--height", "5", "--rho-I1", "0")
    assert rc == 0, err
    assert printed(out, "beta1", "deg") == pytest.approx(45.0, rel=PRINT_PRECISION)
    assert printed(out, "beta2", "deg") == pytest.approx(45.0, rel=PRINT_PRECISION)
    # Lb = 24 sqrt(2): tips 24 m in and 24 m up; payload ends 12 m in, 5 m up: Lh = 24 - 5
    assert printed(out, "L_h1", "m") == pytest.approx(19.0, rel=PRINT_PRECISION)
    assert printed(out, "T1", "N") == pytest.approx(2000.0 * 9.81 / 2, rel=PRINT_PRECISION)  # half the weight each


def test_printed_values_are_the_configurators_and_the_statics(tmp_path, capsys):
    """An asymmetric rig, given in other units (mm, t): every printed value equals
    core.configurator.configure and core.statics.static_tensions to print precision."""
    rig = rig_file(tmp_path / "rig.ssv", ASYM, units={"ds1": ("mm", 1e-3), "Lb2": ("mm", 1e-3)})
    rc, out, err = run(capsys, "--rig", str(rig), "--height", "4", "--theta-p", "3", "--rho-I1", "6", "--x8", "0.5")
    assert rc == 0, err
    c = configure(ASYM, 4.0, math.radians(3.0), math.radians(6.0), None, 0.5)
    T1, T2 = static_tensions(ASYM, c.theta_p, c.rho_I1, c.rho_I2)
    assert c.rho_I2 != pytest.approx(c.rho_I1, abs=1e-3)  # asymmetric: the equilibrium differs
    for name, want in (("beta1", c.beta1), ("beta2", c.beta2), ("rho_I1", c.rho_I1), ("rho_I2", c.rho_I2)):
        assert printed_rad(out, name) == pytest.approx(want, rel=PRINT_PRECISION), name
        assert printed(out, name, "deg") == pytest.approx(math.degrees(want), rel=PRINT_PRECISION), name
    assert printed(out, "L_h1", "m") == pytest.approx(c.Lh1, rel=PRINT_PRECISION)
    assert printed(out, "L_h2", "m") == pytest.approx(c.Lh2, rel=PRINT_PRECISION)
    assert printed(out, "T1", "N") == pytest.approx(T1, rel=PRINT_PRECISION)
    assert printed(out, "T2", "N") == pytest.approx(T2, rel=PRINT_PRECISION)
    # the vertical balance (Eq. IV.1): the two cables carry the weight
    assert T1 * math.cos(c.rho_I1) + T2 * math.cos(c.rho_I2) == pytest.approx(ASYM.mp * ASYM.g, rel=1e-12)
    # a given rho_I2 is used as given
    rc, out, _ = run(capsys, "--rig", str(rig), "--height", "4", "--theta-p", "3", "--rho-I1", "6",
                     "--rho-I2", "2", "--x8", "0.5")
    assert rc == 0 and printed(out, "rho_I2", "deg") == pytest.approx(2.0, rel=PRINT_PRECISION)


@pytest.mark.parametrize("argv, reason", [
    (("--set", "rig.Lb1=5", "--height", "5"), r"crane 1: no real hoist length .* jib \(Lb=5 m\) is too short"),
    (("--height", "5", "--x8", "-30"), r"crane 1: no real hoist length reaches the payload \(discriminant"),
    (("--height", "80"), r"crane 1: hoist length Lh=-56 m <= 0"),  # above the jib tips
    (("--height", "5", "--rho-I1", "90"), r"rho_I1=90 deg: a hoist fall must hang below its jib tip"),
    (("--height", "5", "--rho-I1", "20", "--rho-I2", "-95"), r"rho_I2=-95 deg: a hoist fall must hang below"),
])
def test_an_unreachable_pose_exits_1_with_the_reason(tmp_path, capsys, argv, reason):
    rc, out, err = run(capsys, "--rig", str(rig_file(tmp_path / "rig.ssv")), *argv)
    assert rc == 1
    assert re.search(reason, err), err
    assert "Traceback" not in err and "beta1" not in out


def test_set_and_jp_follows_mp_and_a_pose_file(tmp_path, capsys):
    rig = rig_file(tmp_path / "rig.ssv")
    pose = tmp_path / "runs" / "Case1" / "pose.ssv"
    rc, out, err = run(capsys, "--rig", str(rig), "--set", "rig.mp=3000", "--height", "5", "--rho-I1", "4",
                       "--write-pose", str(pose))
    assert rc == 0, err
    jp = 3000.0 / 12.0 * (3.0 + 24.0 ** 2)
    assert f"Jp follows mp: Jp = {jp:.10g} kg.m2" in out
    assert printed(out, "T1", "N") + 0 > 0
    values = {p.name: (float(p.value), p.unit) for p in ssp.read_ssv(pose)}  # schema-validated
    assert values == {"height": (5.0, "m"), "theta_p": (0.0, "rad"), "rho_I1": (math.radians(4.0), "rad"),
                      "x8": (0.0, "m")}  # rho_I2 left to the equilibrium on the run's rig
    # an explicit Jp stays
    rc, out, _ = run(capsys, "--rig", str(rig), "--set", "rig.mp=3000", "--set", "rig.Jp=1e5", "--height", "5")
    assert rc == 0 and "Jp follows mp" not in out and printed(out, "Jp", "kg.m2") == 1e5


def test_a_bad_rig_is_refused_naming_file_and_line(tmp_path, capsys):
    from dualcrane.core.errors import DualCraneError
    bad = tmp_path / "rig.ssv"
    rig_file(bad, units={"mp": ("m", 1.0)})  # a mass in metres
    with pytest.raises(DualCraneError, match=r"rig.ssv:\d+: mp: cannot convert 'm' to 'kg'") as e:
        run(capsys, "--rig", str(bad))
    assert e.value.exit_code == 2
    with pytest.raises(DualCraneError, match=r"--set 'rig.Mp=3': 'Mp' is not a rig parameter"):
        run(capsys, "--rig", str(rig_file(tmp_path / "ok.ssv")), "--set", "rig.Mp=3")
    text = (tmp_path / "ok.ssv").read_text().replace('name="dp2"', 'name="dp3"')
    (tmp_path / "typo.ssv").write_text(text)
    with pytest.raises(DualCraneError, match=r"typo.ssv:\d+: 'dp3' is not a rig parameter"):
        run(capsys, "--rig", str(tmp_path / "typo.ssv"))


def test_the_shipped_rigs_are_the_scenarios(capsys):
    """No --rig: the shipped ik_compensation rig (the dissertation's); --system lab_model: the
    1/32 rig."""
    from dualcrane.experiments import labmodel
    from dualcrane.experiments.runner import systems_dir
    rc, out, err = run(capsys, "--height", "5")
    assert rc == 0, err
    assert "ik_compensation/parameters/rig.ssv" in out
    assert printed(out, "beta1", "deg") == pytest.approx(45.0, rel=PRINT_PRECISION)
    sc = labmodel.lab_scenario("Lab_surge")
    rc, out, err = run(capsys, "--system", str(systems_dir() / "lab_model"), "--height", repr(sc.height))
    assert rc == 0, err
    assert printed(out, "L_h1", "m") == pytest.approx(sc.configuration().Lh1, rel=PRINT_PRECISION)
