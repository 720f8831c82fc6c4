"""Controller swap: HoldController.fmu in place of IKController.fmu by changing ONE
component source in the ik_compensation system file (systems/README.md, "Swapping the
controller"), and a variant written from the `dualcrane new-controller` template (#17): the
gain-scaled IK reproduces the IK at k = 1 and the hold controller at k = 0, bit for bit, in
our master and in libcosim."""

import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dualcrane.cosim import libcosim_host

from .conftest import SYSTEMS, copy_system, metrics_of

STOP = 20.0
#: what the IK leaves of the payload motion with the cranes held (J_L+theta, the default run, 20 s):
#: measured 0.33 % (a 99.67 % reduction); 3x that
IK_RESIDUAL = 0.01
IK_SOURCE = 'source="resources/IKController.fmu"'
HOLD_SOURCE = 'source="resources/HoldController.fmu"'
PAYLOAD = ("plant.payload_x", "plant.payload_z", "plant.payload_theta")


def swap_controller(ssd: Path, new_source=HOLD_SOURCE) -> None:
    """The one edit a user makes: the ik component's source attribute."""
    text = ssd.read_text(encoding="utf-8")
    assert text.count(IK_SOURCE) == 1
    ssd.write_text(text.replace(IK_SOURCE, new_source), encoding="utf-8")


@pytest.fixture(scope="module")
def runs(fmu_dir, tmp_path_factory):
    from dualcrane.cosim.master import simulate_system
    base = tmp_path_factory.mktemp("swap")
    ik_sys = copy_system("ik_compensation", base / "ik")
    hold_sys = copy_system("ik_compensation", base / "hold")
    swap_controller(hold_sys / "SystemStructure.ssd")
    # the control-off twin of the default run: the open_loop system with ik_compensation's shared
    # files and its Default run folder (experiments.runner.scenario_parameter_sets, as `dualcrane run
    # --control off` resolves it)
    from dualcrane.experiments.runner import scenario_parameter_sets
    off_system, off_sets = scenario_parameter_sets("Default", "off")
    out = {
        "ik": simulate_system(ik_sys, stop_time=STOP, fmu_dirs=[fmu_dir]),
        "hold": simulate_system(hold_sys, stop_time=STOP, fmu_dirs=[fmu_dir]),
        "open_loop": simulate_system(off_system, parameter_sets=off_sets, stop_time=STOP,
                                     fmu_dirs=[fmu_dir], skip_unknown_components=True),
    }
    for name, res in out.items():
        assert res.ok, f"{name}: {res.error}"
    return out


def test_the_two_system_files_differ_in_one_attribute_only(tmp_path):
    a = (SYSTEMS / "ik_compensation" / "SystemStructure.ssd").read_text(encoding="utf-8")
    copy = copy_system("ik_compensation", tmp_path / "hold")
    swap_controller(copy / "SystemStructure.ssd")
    b = (copy / "SystemStructure.ssd").read_text(encoding="utf-8")
    diff = [(x, y) for x, y in zip(a.splitlines(), b.splitlines()) if x != y]
    assert len(a.splitlines()) == len(b.splitlines()) and len(diff) == 1
    assert re.sub(r"IKController|HoldController", "X", diff[0][0]) == re.sub(r"IKController|HoldController", "X",
                                                                             diff[0][1])


def test_hold_controller_has_the_ik_interface(fmu_dir):
    from fmpy import read_model_description

    def interface(path):
        md = read_model_description(str(path))
        return {v.name: (v.causality, v.variability, v.type, v.unit or (v.declaredType.unit if v.declaredType
                                                                           else None))
                for v in md.modelVariables}

    ik, hold = interface(fmu_dir / "IKController.fmu"), interface(fmu_dir / "HoldController.fmu")
    assert ik == hold
    md = read_model_description(str(fmu_dir / "HoldController.fmu"))
    assert all(v.description for v in md.modelVariables)
    with zipfile.ZipFile(fmu_dir / "HoldController.fmu") as zf:
        assert "resources/hold_controller.py" in zf.namelist()


def test_hold_variant_equals_open_loop(runs):
    hold, off = runs["hold"], runs["open_loop"]
    assert np.array_equal(hold["time"], off["time"])
    for col in PAYLOAD + ("plant.F1", "plant.F2", "plant.tau1", "plant.power", "luff1.position", "hoist2.position"):
        np.testing.assert_allclose(hold[col], off[col], rtol=0, atol=1e-12 * (1 + np.max(np.abs(off[col]))),
                                   err_msg=col)
    for q in ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd", "Lh1_ddot_cmd"):
        assert np.all(hold[f"ik.{q}"] == 0.0)
    mh, mo = metrics_of(hold.columns), metrics_of(off.columns)
    for k in ("J_l", "J_theta", "J_l_theta", "J_rate", "J_power"):
        assert mh[k] == pytest.approx(mo[k], rel=1e-12, abs=1e-15), k


def test_ik_variant_compensates_far_better(runs):
    mi, mh = metrics_of(runs["ik"].columns), metrics_of(runs["hold"].columns)
    print(f"\nJ_l_theta over {STOP} s: IK {mi['J_l_theta']:.4g} m, hold {mh['J_l_theta']:.4g} m "
          f"(reduction {100 * (1 - mi['J_l_theta'] / mh['J_l_theta']):.2f} %)")
    assert mh["J_l_theta"] > 0.1  # the ship really moves the payload when the cranes hold still
    assert mi["J_l_theta"] < IK_RESIDUAL * mh["J_l_theta"]
    assert mh["J_rate"] == 0.0 and mi["J_rate"] > 0.0


# ======================================================================================
# A variant from the `dualcrane new-controller` template (issue #17): the gain-scaled IK
# ======================================================================================
#: the template's example: every IK rate command times a tunable k (fmu/templates/from_ik.py.in)
VARIANT, VARIANT_CLASS = "scaled_ik", "ScaledIk"
VARIANT_STOP = 3.0
#: the controller's own diagnostic: the variant reports the IK's condition number whatever k is
#: (the hold reports 1), so it is the one column where k = 0 and the hold differ
VARIANT_DIAGNOSTIC = "ik.cond"
COMMANDS = ("ik.beta1_dot_cmd", "ik.beta2_dot_cmd", "ik.Lh1_dot_cmd", "ik.Lh2_dot_cmd",
            "ik.beta1_ddot_cmd", "ik.beta2_ddot_cmd", "ik.Lh1_ddot_cmd", "ik.Lh2_ddot_cmd")
K_PARAMETER = '<ssv:Parameter name="k"><ssv:Real value="{k!r}" unit="1"/></ssv:Parameter>'
K_CONNECTOR = '<ssd:Connector name="k" kind="parameter"><ssc:Real unit="1"/></ssd:Connector>'


def archive_with_gain(system: Path, out: Path, k) -> Path:
    """The system as the .ssp other hosts run (`package_ssp`, FMUs from its resources/),
    with the variant's k = ``k`` added to the parameter file the ik component binds first
    -- the one libcosim reads (it applies only a component's first ParameterBinding) -- and
    declared as one of its connectors."""
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(system, None, out)
    if k is None:
        return archive
    with zipfile.ZipFile(archive) as zf:
        files = {n: zf.read(n) for n in zf.namelist()}
    ssd = files["SystemStructure.ssd"].decode("utf-8")
    start = ssd.index('<ssd:Component name="ik"')
    src = re.search(r'<ssd:ParameterBinding source="([^"]+)"', ssd[start:]).group(1)
    ssv = files[src].decode("utf-8")
    at = ssv.index("</ssv:Parameters>")
    files[src] = (ssv[:at] + "  " + K_PARAMETER.format(k=float(k)) + "\n  " + ssv[at:]).encode("utf-8")
    at = ssd.index("</ssd:Connectors>", start)
    files["SystemStructure.ssd"] = (ssd[:at] + "  " + K_CONNECTOR + "\n        " + ssd[at:]).encode("utf-8")
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return archive


@pytest.fixture(scope="module")
def variant_dir(tmp_path_factory):
    """ScaledIk.fmu, written by `new-controller scaled_ik --from ik` and built like a user's
    (`build-fmus PATH`: ik_controller.py packed from the shipped fmus/)."""
    from dualcrane.cli.controllers import new_controller
    from dualcrane.fmu.build import build_paths
    folder = new_controller(VARIANT, "ik", tmp_path_factory.mktemp("variant_src"))
    out = tmp_path_factory.mktemp("variant_fmu")
    (rec,) = build_paths([folder], out)
    assert rec["fmu"].name == f"{VARIANT_CLASS}.fmu"
    with zipfile.ZipFile(rec["fmu"]) as zf:
        assert {"resources/scaled_ik.py", "resources/ik_controller.py"} <= set(zf.namelist())
        assert "resources/test_scaled_ik.py" not in zf.namelist()
    return out


def variant_system(dest: Path, controller: str) -> Path:
    """ik_compensation with the ik component's FMU replaced (one source attribute)."""
    d = copy_system("ik_compensation", dest)
    swap_controller(d / "SystemStructure.ssd", f'source="resources/{controller}.fmu"')
    return d


def assert_reproduces(a: dict, b: dict, what: str, *, except_diagnostic=False):
    """Every column of b in a, bit for bit; with except_diagnostic the variant's cond may
    differ and the rate commands and their derivatives need only be equal as numbers, all
    zero (0 x a negative IK command is -0.0 where the hold writes 0.0, and so may be their
    difference quotient): every other column -- plant, actuators, ship -- bit for bit."""
    names = [n for n in b if n not in ("_log",)]
    assert names and set(names) <= set(a), what
    for n in names:
        x, y = np.asarray(a[n], dtype=float), np.asarray(b[n], dtype=float)
        if except_diagnostic and n == VARIANT_DIAGNOSTIC:
            continue
        if except_diagnostic and n in COMMANDS:
            assert np.array_equal(x, y) and np.all(y == 0.0), f"{what}: {n}"
            continue
        assert x.tobytes() == y.tobytes(), f"{what}: {n} differs (max {np.max(np.abs(x - y)):.3g})"


#: (controller, k) of the four runs: the variant's k set like `dualcrane run --set ik.k=...`
GAIN_RUNS = {"ik": ("IKController", None), "hold": ("HoldController", None), "k1": (VARIANT_CLASS, 1.0),
             "k0": (VARIANT_CLASS, 0.0)}


@pytest.fixture(scope="module")
def gain_runs(fmu_dir, variant_dir, tmp_path_factory):
    from dualcrane.cosim.master import simulate_system
    base = tmp_path_factory.mktemp("gain")
    systems, runs = {}, {}
    for name, (controller, k) in GAIN_RUNS.items():
        systems[name] = variant_system(base / name, controller)
        runs[name] = simulate_system(systems[name], stop_time=VARIANT_STOP, fmu_dirs=[variant_dir, fmu_dir],
                                     overrides=[f"ik.k={k!r}"] if k is not None else [])
        assert runs[name].ok, f"{name}: {runs[name].error}"
    return systems, runs


def test_gain_variant_at_k1_is_the_ik_and_at_k0_the_hold_in_our_master(gain_runs):
    _, runs = gain_runs
    cols = {n: r.columns for n, r in runs.items()}
    assert len(cols["ik"]["time"]) == int(round(VARIANT_STOP / 0.01)) + 1
    assert_reproduces(cols["k1"], cols["ik"], "k = 1 vs IKController (our master)")
    assert_reproduces(cols["k0"], cols["hold"], "k = 0 vs HoldController (our master)", except_diagnostic=True)
    assert np.max(np.abs(cols["k1"]["ik.beta1_dot_cmd"])) > 1e-3  # the IK really commands something
    assert not np.array_equal(cols["k1"]["plant.payload_x"], cols["k0"]["plant.payload_x"])


@pytest.mark.prerequisite("libcosim (libcosimpy)", libcosim_host.available(), "pip install -e .[test]")
def test_gain_variant_at_k1_is_the_ik_and_at_k0_the_hold_in_libcosim(gain_runs, fmu_dir, variant_dir,
                                                                      tmp_path_factory):
    systems, _ = gain_runs
    lc = {}
    for name, d in systems.items():  # the archive takes the FMUs from the system's resources/
        run_dir = tmp_path_factory.mktemp(f"lc_{name}") / name
        shutil.copytree(d, run_dir)
        (run_dir / "resources").mkdir(exist_ok=True)
        for folder in (fmu_dir, variant_dir):
            for p in Path(folder).glob("*.fmu"):
                shutil.copy2(p, run_dir / "resources" / p.name)
        archive = archive_with_gain(run_dir, run_dir.parent / f"{name}.ssp", GAIN_RUNS[name][1])
        lc[name] = {k: v for k, v in libcosim_host.run_libcosim(archive, stop_time=VARIANT_STOP, step=0.01).items()
                    if k != "_log"}
    assert len(lc["ik"]["time"]) == int(round(VARIANT_STOP / 0.01)) + 1
    assert_reproduces(lc["k1"], lc["ik"], "k = 1 vs IKController (libcosim)")
    # the variant predicts its diagnostics for libcosim's Jacobi steps (predict_outputs), the
    # passive hold does not: the payload_*_ctrl and rho columns are the controllers' own
    own = ("ik.rho_I1", "ik.rho_I2", "ik.payload_x_ctrl", "ik.payload_z_ctrl", "ik.payload_theta_ctrl")
    assert_reproduces({k: v for k, v in lc["k0"].items() if k not in own},
                      {k: v for k, v in lc["hold"].items() if k not in own},
                      "k = 0 vs HoldController (libcosim)", except_diagnostic=True)
