"""The shipped systems in libcosim (libcosimpy), through the flattened archives that
`dualcrane ssp` (`dualcrane.cosim.ssp_package.package_ssp`) writes for other hosts: the
same numbers as our fmpy master in Jacobi mode (libcosim's algorithm) on the factored
folder at the same step, and the default (ordered) metrics up to the difference of the two
algorithms (HOST_METRICS_TOL).

Why flattened (systems/README.md): libcosim's ssp_loader applies, for its default parameter
set, only the first ParameterBinding of each component, and reads no system-level
connectors; on the factored folder the plant would get the rig and nothing else
(`test_the_factored_folder_is_not_what_libcosim_reads` shows what it makes of it)."""


import numpy as np
import pytest

from dualcrane.cosim import libcosim_host

from . import conftest
from .conftest import HOST_METRICS_TOL, copy_system, assert_same, metrics_of

SYSTEMS = conftest.SYSTEMS



# libcosimpy is a test dependency: skipped without it on a developer's machine, a failure
# in CI (tests/conftest.py)
pytestmark = pytest.mark.prerequisite("libcosim (libcosimpy)", libcosim_host.available(), "pip install -e .[test]")

STOP = 20.0
STEP = 0.01
IK = SYSTEMS / "ik_compensation" / "parameters"


@pytest.fixture(scope="module")
def ik_runs(fmu_dir, tmp_path_factory):
    from dualcrane.cosim.master import simulate_system
    from dualcrane.cosim.ssp_package import package_ssp
    tmp = tmp_path_factory.mktemp("lc")
    d = copy_system("ik_compensation", tmp / "ik", fmu_dir)
    archive = package_ssp(d, None, tmp / "Default.ssp")  # the default run, FMUs from d/resources
    return {
        "libcosim": libcosim_host.run_libcosim(archive, stop_time=STOP, step=STEP),
        "jacobi": simulate_system(d, stop_time=STOP, step=STEP, algorithm="jacobi"),
        "default": simulate_system(d, stop_time=STOP, step=STEP),
        "dir": d, "archive": archive,
    }


def test_ik_compensation_matches_the_jacobi_master(ik_runs):
    assert ik_runs["jacobi"].ok and ik_runs["default"].ok
    assert len(ik_runs["libcosim"]["time"]) == int(round(STOP / STEP)) + 1
    assert_same(ik_runs["libcosim"], ik_runs["jacobi"].columns, "ik_compensation Default (flattened), 20 s")


def test_ik_compensation_metrics_are_those_of_the_default_mode_up_to_jacobi(ik_runs):
    lc = metrics_of({k: v for k, v in ik_runs["libcosim"].items() if k != "_log"})
    gs = metrics_of(ik_runs["default"].columns)
    for k, tol in HOST_METRICS_TOL.items():
        print(f"{k}: libcosim {lc[k]:.6g}, fmpy ordered {gs[k]:.6g} ({100 * (lc[k] / gs[k] - 1):+.4f} %)")
        assert lc[k] == pytest.approx(gs[k], rel=tol), k


def test_the_asymmetric_rig_matches_the_jacobi_master(fmu_dir, tmp_path):
    """The asymmetric example (its own rig.ssv and a pose): the flattened archive carries the
    rig to plant and IK and the pose's initial positions to the actuators."""
    from dualcrane.cosim.master import simulate_system
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "ik_compensation", fmu_dir, tmp_path / "Asym.ssp", parameters="Asym_example")
    lc = libcosim_host.run_libcosim(archive, stop_time=10.0, step=STEP)
    ours = simulate_system(SYSTEMS / "ik_compensation", parameter_sets=[IK / "Asym_example"], stop_time=10.0,
                           step=STEP, algorithm="jacobi", fmu_dirs=[fmu_dir])
    assert ours.ok, ours.error
    assert_same(lc, ours.columns, "ik_compensation Asym_example (flattened), 10 s")
    assert abs(lc["luff1.position"][0] - lc["luff2.position"][0]) > 0.03  # the asymmetric pose


def test_open_loop_ssp_archive_matches_the_jacobi_master(fmu_dir, tmp_path):
    from dualcrane.cosim.master import simulate_system
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / "open_loop", fmu_dir, tmp_path / "T2.ssp", parameters="Table2_T8.75_rho0")
    lc = libcosim_host.run_libcosim(archive, stop_time=10.0, step=STEP)
    ours = simulate_system(SYSTEMS / "open_loop", parameter_sets=[SYSTEMS / "open_loop" / "parameters" /
                                                                  "Table2_T8.75_rho0"],
                           stop_time=10.0, step=STEP, algorithm="jacobi", fmu_dirs=[fmu_dir])
    assert ours.ok
    assert_same(lc, ours.columns, "open_loop Table2_T8.75_rho0 .ssp, 10 s")
    assert np.max(np.abs(lc["plant.payload_x"])) > 0.1  # the resonant row really swings


def test_the_factored_folder_is_not_what_libcosim_reads(ik_runs):
    """The evidence for flattening: libcosim on the factored folder itself applies the first
    binding of each component only -- the plant gets rig.ssv but not plant.ssv, the
    actuators drives.ssv, nobody the pose -- so the actuators start from their FMU defaults
    (beta = 0, Lh = 0) and the plant finds no equilibrium under them."""
    with pytest.raises(libcosim_host.LibcosimError) as err:
        libcosim_host.run_libcosim(ik_runs["dir"], stop_time=1.0, step=STEP)
    msg = str(err.value)
    assert "plant (DualCranePlant) at t=0.0: no initial payload state from the static equilibrium" in msg, msg[:400]
    assert "beta1=0.0, beta2=0.0, Lh1=0.0, Lh2=0.0" in msg, msg[:400]


def test_osp_system_structure_runs_like_the_ssd(ik_runs, fmu_dir, tmp_path):
    """OspSystemStructure.xml written from the flattened archive (its one binding per
    component is what the OSP file's InitialValues hold)."""
    from dualcrane.cosim import osp
    xml = osp.write_osp_folder(ik_runs["archive"], fmu_dir, tmp_path / "osp")
    lc = libcosim_host.run_libcosim(xml, stop_time=5.0, step=None, osp=True)
    n = len(lc["time"])
    assert n == 501
    ref = {k: v[:n] for k, v in ik_runs["libcosim"].items() if k != "_log"}
    assert_same(lc, ref, "OspSystemStructure.xml vs SystemStructure.ssd in libcosim, 5 s")


def test_errors_reach_the_caller(fmu_dir, tmp_path):
    from dualcrane.cosim.ssp_package import package_ssp
    d = copy_system("ik_compensation", tmp_path / "bad", fmu_dir)
    ssv = d / "parameters" / "Default" / "ik.ssv"
    text = ssv.read_text(encoding="utf-8")
    start = text.index('name="W_11"')
    i = text.index('value="', start) + len('value="')
    ssv.write_text(text[:i] + "-1.0" + text[text.index('"', i):], encoding="utf-8")
    archive = package_ssp(d, None, tmp_path / "bad.ssp")  # our reader checks units and types, not W
    with pytest.raises(libcosim_host.LibcosimError) as err:
        libcosim_host.run_libcosim(archive, stop_time=1.0, step=STEP)
    msg = str(err.value)
    print("\n" + msg[:600])
    assert msg.startswith("libcosim: Model error: ik (IKController) at t=0.0: parameters W_11..W_44")
    assert "positive definite" in msg


def test_missing_fmu_is_reported(tmp_path):
    d = copy_system("open_loop", tmp_path / "nofmu")
    with pytest.raises(libcosim_host.LibcosimError) as err:
        libcosim_host.run_libcosim(d, stop_time=1.0, step=STEP)
    assert "ShipMotion.fmu" in str(err.value) or "resources" in str(err.value), str(err.value)[:400]


def test_controller_swap_in_libcosim(fmu_dir, tmp_path):
    """The one-attribute swap (systems/README.md) also holds in libcosim: HoldController in
    ik_compensation gives the open_loop payload motion (both flattened, the default run and
    its control-off twin)."""
    from dualcrane.cosim.ssp_package import package_ssp

    from .test_controller_swap import swap_controller
    hold = copy_system("ik_compensation", tmp_path / "hold", fmu_dir)
    swap_controller(hold / "SystemStructure.ssd")
    a_ssp = package_ssp(hold, None, tmp_path / "hold.ssp")
    b_ssp = package_ssp(SYSTEMS / "open_loop", fmu_dir, tmp_path / "off.ssp", parameters=[IK, IK / "Default"])
    rec = ["plant.payload_x", "plant.payload_z", "plant.payload_theta", "luff1.position"]
    a = libcosim_host.run_libcosim(a_ssp, stop_time=5.0, step=STEP, record=rec + ["ik.beta1_dot_cmd"])
    b = libcosim_host.run_libcosim(b_ssp, stop_time=5.0, step=STEP, record=rec)
    assert np.all(a["ik.beta1_dot_cmd"] == 0.0)
    for k in rec:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12, err_msg=k)
    assert np.max(np.abs(a["plant.payload_x"])) > 0.05


@pytest.mark.parametrize("system, set_name, stop, step", [
    # the lab model's own step 0.01 / sqrt(32) s, on libcosim's nanosecond grid
    ("lab_model", "Lab_combined", 3.0, 1767767e-9),
    ("ik_compensation", "Sea_JONSWAP_Hs2_Tp10", 10.0, STEP),
])
def test_sea_state_and_lab_model_archives_match_the_jacobi_master(fmu_dir, tmp_path, system, set_name, stop, step):
    """The ship FMU's String/Integer/Boolean parameters (motion_source, spectrum, seed, hexapod,
    froude_scale) reach it through libcosim's SSP loader: every output, the leg strokes and the
    wave elevation among them, equals our Jacobi master's on the factored folder."""
    from dualcrane.cosim.master import simulate_system
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / system, fmu_dir, tmp_path / f"{set_name}.ssp", parameters=set_name)
    lc = libcosim_host.run_libcosim(archive, stop_time=stop, step=step)
    ours = simulate_system(SYSTEMS / system, parameter_sets=[SYSTEMS / system / "parameters" / set_name],
                           stop_time=stop, step=step, algorithm="jacobi", fmu_dirs=[fmu_dir])
    assert ours.ok
    assert_same(lc, ours.columns, f"{system} {set_name} .ssp, {stop} s")
    key = "ship.leg_stroke_1" if system == "lab_model" else "ship.elevation"
    assert np.max(np.abs(lc[key])) > 0.005  # the hexapod / the sea really took part
