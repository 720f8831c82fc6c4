"""OSP files (dualcrane.cosim.osp): an OspModelDescription per FMU and an OspSystemStructure per
system, all valid against the OSP schemas
(osp.schema_dir(): $OSP_SCHEMA_DIR, else shared/schemas/osp beside the checkout)."""

from pathlib import Path

import pytest
from lxml import etree

from dualcrane.cosim import osp

from .conftest import SYSTEMS

pytestmark = pytest.mark.skipif(not (osp.schema_dir() / "OspSystemStructure.xsd").exists(),
                                reason=f"OSP schemas not found in {osp.schema_dir()} (set OSP_SCHEMA_DIR)")
SYSTEM_NAMES = sorted(p.parent.name for p in SYSTEMS.glob("*/SystemStructure.ssd"))
MD = "{%s}" % osp.OSPMD_NS
SS = "{%s}" % osp.OSPSS_NS


@pytest.fixture(scope="module")
def model_descriptions(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ospmd")
    return {p.stem: osp.write_model_description(p, out) for p in sorted(Path(fmu_dir).glob("*.fmu"))}


def test_every_fmu_gets_a_valid_model_description(model_descriptions):
    assert set(model_descriptions) >= {"ShipMotion", "LuffActuator", "HoistActuator", "DualCranePlant",
                                       "IKController", "HoldController"}
    for model, path in model_descriptions.items():
        assert path.name == f"{model}_OspModelDescription.xml"
        assert osp.validate(path, "model") == [], model


def test_groups_reference_real_variables_with_their_units(fmu_dir, model_descriptions):
    for model, path in model_descriptions.items():
        _, variables = osp._fmu_variables(Path(fmu_dir) / f"{model}.fmu")
        by_name = {n: (c, t, u) for n, c, t, u in variables}
        root = etree.parse(str(path)).getroot()
        names = set()
        for g in root.find(MD + "VariableGroups"):
            if not isinstance(g.tag, str):
                continue
            gtype = etree.QName(g).localname
            assert g.get("name") not in names, (model, g.get("name"))
            names.add(g.get("name"))
            causalities = set()
            for v in g.findall(MD + "Variable"):
                causality, typ, unit = by_name[v.get("ref")]
                assert typ == "Real" and v.get("unit") == unit and osp.GROUP_TYPES[unit] == gtype, (model, v.get("ref"))
                causalities.add(causality)
            assert len(causalities) == 1, (model, g.get("name"))  # one causality per group




def test_plant_groups(model_descriptions):
    root = etree.parse(str(model_descriptions["DualCranePlant"])).getroot()
    groups = {g.get("name"): (etree.QName(g).localname, [(v.get("ref"), v.get("axis")) for v in g])
              for g in root.find(MD + "VariableGroups") if isinstance(g.tag, str)}
    assert groups["payload_xz"] == ("LinearDisplacement", [("payload_x", "x"), ("payload_z", "z")])
    assert groups["payload_theta"] == ("AngularDisplacement", [("payload_theta", "y")])
    assert groups["payload_xz_ddot"][0] == "LinearAcceleration"
    assert groups["F1"] == ("Force", [("F1", None)]) and groups["tau2"] == ("Torque", [("tau2", "y")])
    assert groups["xz_s_in"] == ("LinearDisplacement", [("x_s", "x"), ("z_s", "z")])
    assert "power" not in groups and "residual1" not in groups


@pytest.mark.parametrize("system", SYSTEM_NAMES)
def test_system_structure_is_valid_and_complete(system, tmp_path):
    from dualcrane.cosim import ssp
    path = osp.write_system_structure(SYSTEMS / system, tmp_path / "OspSystemStructure.xml")
    assert osp.validate(path, "system") == []
    root = etree.parse(str(path)).getroot()
    assert root.get("version") == "0.1"
    assert float(root.findtext(SS + "BaseStepSize")) == 0.01
    s = ssp.load_system(SYSTEMS / system)
    sims = root.find(SS + "Simulators").findall(SS + "Simulator")
    assert [(e.get("name"), e.get("source")) for e in sims] == [(c.name, c.source) for c in s.components.values()]
    for e in sims:
        comp = s.components[e.get("name")]
        got = {iv.get("variable"): (etree.QName(iv[0]).localname, iv[0].get("value"))
               for iv in e.iter(SS + "InitialValue")}
        assert set(got) == {p.name for p in comp.parameters}
        for p in comp.parameters:
            typ, value = got[p.name]
            assert typ == p.type
            if p.type == "Real":
                assert float(value) == float(p.value)  # repr round trip: exact
    conns = root.find(SS + "Connections").findall(SS + "VariableConnection")
    assert [tuple((v.get("simulator"), v.get("name")) for v in vc) for vc in conns] == \
        [((c.start_element, c.start_connector), (c.end_element, c.end_connector)) for c in s.connections]


def test_validate_reports_errors():
    bad = b'<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.2"/>'
    assert osp.validate(bad, "system")
    bad = (b'<OspModelDescription xmlns="https://open-simulation-platform.com/OspModelDescription/1.0.1" '
           b'version="1.0"><VariableGroups><Force name="f"><Variable ref="a"/><Variable ref="b"/>'
           b'<Variable ref="c"/><Variable ref="d"/></Force></VariableGroups></OspModelDescription>')
    assert osp.validate(bad, "model")  # at most 3 variables in a Force


def test_osp_folder(fmu_dir, tmp_path):
    xml = osp.write_osp_folder(SYSTEMS / "ik_compensation", fmu_dir, tmp_path / "osp")
    assert osp.validate(xml, "system") == []
    for model in ("ShipMotion", "IKController", "LuffActuator", "HoistActuator", "DualCranePlant"):
        assert (tmp_path / "osp" / "resources" / f"{model}.fmu").exists()
        assert osp.validate(tmp_path / "osp" / "resources" / f"{model}_OspModelDescription.xml", "model") == []
