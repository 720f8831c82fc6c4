"""The shipped systems in Ecos (ecospy), through the flattened archives that `dualcrane ssp`
(`dualcrane.cosim.ssp_package.package_ssp`) writes for other hosts: same numbers as our fmpy
master in Jacobi mode on the factored folder at the same step, and the default (ordered)
metrics up to the difference of the two algorithms (HOST_METRICS_TOL).

Why flattened (systems/README.md): Ecos applies one named parameter set (bindings grouped by
their ssv:ParameterSet name) and reads no system-level connectors; the factored folder's
shared files (rig, plant, drives) and run files carry different names, so no one set is
the run (`test_the_factored_folder_is_not_one_named_set`).

Ecos reads outputs *after* its input transfer (libcosim's observer before it), so
outputs with direct feedthrough (IK commands, plant tensions, torques, power,
accelerations) are compared with our Jacobi master sampled after its transfer; the
states (ship, actuators, payload pose and velocity) are the same either way."""


import numpy as np
import pytest

from dualcrane.cosim import ecos_host

from . import conftest
from .conftest import HOST_METRICS_TOL, copy_system, assert_same, jacobi_sampled_after_transfer, metrics_of

SYSTEMS = conftest.SYSTEMS
IK = SYSTEMS / "ik_compensation" / "parameters"


# ecospy is a test dependency and links Debian's libtbb12: skipped without them on a
# developer's machine, a failure in CI (tests/conftest.py)
pytestmark = pytest.mark.prerequisite("Ecos (ecospy, libtbb12)", ecos_host.available(),
                                      "pip install -e .[test]; apt-get install -y libtbb12")

STOP = 20.0
STEP = 0.01
STATES = ("ship.x", "ship.z", "ship.theta", "luff1.position", "hoist2.rate", "plant.payload_x", "plant.payload_z",
          "plant.payload_theta", "plant.payload_x_dot")


@pytest.fixture(scope="module")
def runs(fmu_dir, tmp_path_factory):
    from dualcrane.cosim.master import simulate_system
    from dualcrane.cosim.ssp_package import package_ssp
    tmp = tmp_path_factory.mktemp("ecos")
    d = copy_system("ik_compensation", tmp / "ik", fmu_dir)
    archive = package_ssp(d, None, tmp / "Default.ssp")
    before, after = jacobi_sampled_after_transfer(d, stop_time=STOP, step=STEP)
    return {"ecos": ecos_host.run_ecos(archive, stop_time=STOP, step=STEP), "before": before, "after": after,
            "default": simulate_system(d, stop_time=STOP, step=STEP), "dir": d}


def test_ik_compensation_matches_the_jacobi_master(runs):
    ec = runs["ecos"]
    assert len(ec["time"]) == int(round(STOP / STEP)) + 1
    assert_same(ec, runs["after"], "Ecos vs fmpy jacobi (sampled after transfer), Default 20 s", time_tol=1e-12)
    # the states do not depend on when a host samples
    assert_same({k: ec[k] for k in ("time",) + STATES}, runs["before"], "Ecos states vs fmpy jacobi")


def test_ik_compensation_metrics_are_those_of_the_default_mode_up_to_jacobi(runs):
    ec = metrics_of({k: v for k, v in runs["ecos"].items() if k != "_log"})
    gs = metrics_of(runs["default"].columns)
    for k, tol in HOST_METRICS_TOL.items():
        print(f"{k}: Ecos {ec[k]:.6g}, fmpy ordered {gs[k]:.6g} ({100 * (ec[k] / gs[k] - 1):+.4f} %)")
        assert ec[k] == pytest.approx(gs[k], rel=tol), k


def test_the_asymmetric_rig_matches_the_jacobi_master(fmu_dir, tmp_path):
    """The asymmetric example (its own rig.ssv and a pose), flattened, in Ecos: the states
    equal our Jacobi master's on the factored folder with the example's folder."""
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "ik_compensation", fmu_dir, tmp_path / "Asym.ssp", parameters="Asym_example")
    ec = ecos_host.run_ecos(archive, stop_time=10.0, step=STEP)
    before, after = jacobi_sampled_after_transfer(SYSTEMS / "ik_compensation", stop_time=10.0, step=STEP,
                                                  fmu_dirs=[fmu_dir], parameter_sets=[IK / "Asym_example"])
    assert_same(ec, after, "Ecos Asym_example (flattened) vs fmpy jacobi (sampled after transfer), 10 s")
    assert_same({k: ec[k] for k in ("time",) + STATES}, before, "Ecos Asym_example states vs fmpy jacobi")
    assert abs(ec["luff1.position"][0] - ec["luff2.position"][0]) > 0.03  # the asymmetric pose


def test_open_loop_ssp_archive(fmu_dir, tmp_path):
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "open_loop", fmu_dir, tmp_path / "T2.ssp", parameters="Table2_T8.75_rho0")
    ec = ecos_host.run_ecos(archive, stop_time=5.0, step=STEP)
    _, after = jacobi_sampled_after_transfer(SYSTEMS / "open_loop", stop_time=5.0, step=STEP, fmu_dirs=[fmu_dir],
                                             parameter_sets=[SYSTEMS / "open_loop" / "parameters" /
                                                             "Table2_T8.75_rho0"])
    assert_same(ec, after, "Ecos open_loop .ssp, 5 s")


def test_the_factored_folder_is_not_one_named_set(runs):
    """The evidence for flattening: the factored folder's files name several sets (the shared
    rig, plant, drives and the default run's files), and Ecos applies one by name."""
    with pytest.raises(ecos_host.EcosError, match=r"name different parameter sets \['Default', 'drives', 'plant', "
                                                  r"'rig'\]: Ecos applies one by name"):
        ecos_host.run_ecos(runs["dir"], stop_time=0.1, step=STEP)


def test_without_a_parameter_set_name_ecos_applies_none(fmu_dir, tmp_path):
    """Ecos' own rule (not SSP's): bindings apply only when their set is named; run_ecos
    names the set of the bound .ssv files ("Default_off" here, a flattened archive)."""
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "open_loop", fmu_dir, tmp_path / "ol.ssp")
    named = ecos_host.run_ecos(archive, stop_time=0.1, step=STEP, record=["ship.x"])
    assert "Parameterset 'Default_off' applied to 6 instances" in named["_log"]
    with pytest.raises(ecos_host.EcosError) as err:  # FMU defaults: the plant finds no equilibrium
        ecos_host.run_ecos(archive, stop_time=0.1, step=STEP, record=["ship.x"], parameter_set="")
    assert "Parameterset '' applied to 0 instances" in str(err.value)
    assert "no static equilibrium" in str(err.value)


def test_errors_reach_the_caller(fmu_dir, tmp_path):
    from dualcrane.cosim.ssp_package import package_ssp
    d = copy_system("ik_compensation", tmp_path / "bad", fmu_dir)
    ssv = d / "parameters" / "Default" / "ik.ssv"
    text = ssv.read_text(encoding="utf-8")
    i = text.index('value="', text.index('name="W_11"')) + len('value="')
    ssv.write_text(text[:i] + "-1.0" + text[text.index('"', i):], encoding="utf-8")
    archive = package_ssp(d, None, tmp_path / "bad.ssp")
    with pytest.raises(ecos_host.EcosError) as err:
        ecos_host.run_ecos(archive, stop_time=1.0, step=STEP)
    msg = str(err.value)
    print("\n" + msg[:600])
    # Ecos itself goes on (init returns true, NaN outputs); run_ecos finds the FMU's message
    assert msg.startswith("Ecos: FMU error (Ecos ignored it and went on): fmi2Error")
    assert "positive definite" in msg and "IKController" in msg


def test_lab_model_archive_with_the_hexapod(fmu_dir, tmp_path):
    """The lab model (ship FMU with froude_scale, hexapod and String parameters) in Ecos: the
    ship's outputs (no inputs, so independent of when a host samples), the leg strokes among
    them, and the states equal our Jacobi master's."""
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "lab_model", fmu_dir, tmp_path / "lab.ssp", parameters="Lab_pitch")
    step = 0.01 / 32 ** 0.5
    ec = ecos_host.run_ecos(archive, stop_time=2.0, step=step)
    before, _ = jacobi_sampled_after_transfer(SYSTEMS / "lab_model", stop_time=2.0, step=step, fmu_dirs=[fmu_dir],
                                              parameter_sets=[SYSTEMS / "lab_model" / "parameters" / "Lab_pitch"])
    ship = [k for k in ec if k.startswith("ship.")]
    assert "ship.leg_stroke_3" in ship and np.max(np.abs(ec["ship.leg_stroke_3"])) > 0.005
    assert_same({k: ec[k] for k in ["time"] + ship + list(STATES[3:])}, before, "Ecos lab model vs fmpy jacobi")
