"""Controller swap: HoldController.fmu in place of IKController.fmu by changing ONE
component source in the ik_compensation system file (systems/README.md, "Swapping the
controller")."""

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from .conftest import SYSTEMS, copy_system, metrics_of

STOP = 20.0
#: what the IK leaves of the payload motion with the cranes held (J_L+theta, Run37, 20 s):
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
    # the control-off twin of Run37: the open_loop system with the Run37 parameter directory
    off_params = SYSTEMS / "ik_compensation" / "parameters" / "Run37"
    out = {
        "ik": simulate_system(ik_sys, stop_time=STOP, fmu_dirs=[fmu_dir]),
        "hold": simulate_system(hold_sys, stop_time=STOP, fmu_dirs=[fmu_dir]),
        "open_loop": simulate_system(SYSTEMS / "open_loop", parameter_sets=[off_params], stop_time=STOP,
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
