"""The one parameter reader (`dualcrane.cosim.parameters`, RIG_SPEC rules 1-7): precedence,
shared files, parameter-set folders, the rig given once, Jp following mp, the pose, and the
strict refusals.  Nothing is simulated: the variable tables are the built FMUs'
modelDescriptions (`parameters.variables_of`)."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import pytest

from dualcrane.core.configurator import configure
from dualcrane.core.geometry import CraneGeometry
from dualcrane.cosim import parameters, ssp
from dualcrane.cosim.ssp_package import render_ssv
from dualcrane.experiments import runner

#: the configurator's values reach position0 through the same function: round-off only
SAME_FUNCTION = 1e-12
#: an asymmetric rig (unequal spacing, jibs and payload arms)
ASYM = {"ds1": 30.0, "ds2": 40.0, "Lb1": 30.0, "Lb2": 36.0, "dp1": 10.0, "dp2": 14.0, "mp": 3000.0,
        "Jp": 3000.0 / 12 * (3 + 24.0 ** 2), "g": 9.81}
RIG_UNITS = {"mp": "kg", "Jp": "kg.m2", "g": "m/s2"}
PLANT_SHARED = ("c_x", "c_z", "c_theta", "Ib1", "Ib2", "start_in_equilibrium")
RUN = "Case"


def _shipped(closed: bool):
    """(system, Resolution) of the shipped Run37, closed loop or its open-loop twin."""
    system_dir, sets = runner.scenario_parameter_sets("Run37", "on" if closed else "off")
    system = ssp.load_system(system_dir)
    return system, runner.resolve_values(system, sets, skip_unknown_components=True)


def _write(path: Path, name: str, params) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_ssv(name, params, description=f"test {name}"))
    return path


def _flat(res, inst, names=None, skip=()):
    return [row for row in res.flat(inst) if (names is None or row[0] in names) and row[0] not in skip]


def new_layout_system(tmp_path, closed=False, rig=None, pose=(5.0, 0.0, 0.0), commands=True, name="sys"):
    """A system in the RIG_SPEC layout, written from the shipped Run37's resolved values:
    parameters/rig.ssv bound to plant (and ik), parameters/plant.ssv, parameters/drives.ssv
    bound to the four actuators, the open loop's zero rate commands (``commands``), and the
    run folder parameters/Case/ (ship.ssv, ik.ssv, pose.ssv) named by the pose annotation."""
    system, res = _shipped(closed)
    src = Path(system.path)
    d = tmp_path / name
    d.mkdir()
    p = d / "parameters"
    rig_values = dict(res.rig)
    rig_values.update(rig or {})
    _write(p / "rig.ssv", "rig", [(k, "Real", float(v), RIG_UNITS.get(k, "m")) for k, v in rig_values.items()])
    _write(p / "plant.ssv", "plant", _flat(res, "plant", PLANT_SHARED))
    _write(p / "drives.ssv", "drives", _flat(res, "luff1", ("bandwidth", "damping")))
    _write(p / "luff_commands.ssv", "luff_commands", [("rate_command", "Real", 0.0, "rad/s"),
                                                      ("rate_command_dot", "Real", 0.0, "rad/s2")])
    _write(p / "hoist_commands.ssv", "hoist_commands", [("rate_command", "Real", 0.0, "m/s"),
                                                        ("rate_command_dot", "Real", 0.0, "m/s2")])
    _write(p / RUN / "ship.ssv", RUN, _flat(res, "ship"))
    if closed:
        _write(p / RUN / "ik.ssv", RUN, _flat(res, "ik", skip=parameters.RIG + ("x8_dot_cmd", "z8_dot_cmd"))
               + [("x8_dot_cmd", "Real", 0.0, "m/s"), ("z8_dot_cmd", "Real", 0.0, "m/s")])
    if pose is not None:
        h, th, rho = pose
        _write(p / RUN / "pose.ssv", RUN, [("height", "Real", h, "m"), ("theta_p", "Real", th, "rad"),
                                          ("rho_I1", "Real", rho, "rad")])
    bindings = {"ship": [f"parameters/{RUN}/ship.ssv"], "plant": ["parameters/rig.ssv", "parameters/plant.ssv"],
                "ik": ["parameters/rig.ssv", f"parameters/{RUN}/ik.ssv"]}
    for a in ("luff1", "luff2", "hoist1", "hoist2"):
        bindings[a] = ["parameters/drives.ssv"] + (
            [f"parameters/{a[:-1]}_commands.ssv"] if commands and not closed else [])
    text = src.read_text()

    def rebind(m):
        files = bindings[m.group(2)]
        return m.group(1) + "<ssd:ParameterBindings>" + "".join(
            f'<ssd:ParameterBinding source="{f}"/>' for f in files) + "</ssd:ParameterBindings>"

    text = re.sub(r'(<ssd:Component name="(\w+)".*?)<ssd:ParameterBindings>.*?</ssd:ParameterBindings>', rebind,
                  text, flags=re.S)
    text = re.sub(r"\s*<ssd:Annotations>\s*<ssc:Annotation type=\"dualcrane.pose\">.*?</ssd:Annotations>", "", text,
                  flags=re.S)
    if pose is not None:
        text = text.replace("</ssd:Connections>", '</ssd:Connections><ssd:Annotations><ssc:Annotation '
                            'type="dualcrane.pose"><dc:Pose xmlns:dc="urn:dualcrane:ssp:1" '
                            f'source="parameters/{RUN}/pose.ssv"/></ssc:Annotation></ssd:Annotations>', 1)
    (d / "SystemStructure.ssd").write_text(text)
    return d


def _resolve(d, sets=(), overrides=(), **kw):
    system = ssp.load_system(d)
    return runner.resolve_values(system, sets, overrides, **kw)


def _refused(d, sets=(), overrides=(), **kw) -> str:
    with pytest.raises(ssp.SystemFileError) as exc:
        _resolve(d, sets, overrides, **kw)
    return str(exc.value)


# --------------------------------------------------------------------------------------
def test_variables_come_from_the_model_description(fmu_dir):
    vs = parameters.variables_of(fmu_dir / "DualCranePlant.fmu")
    mp, beta1, frame = vs["mp"], vs["beta1"], vs["ship_translation_frame"]
    assert (mp.type, mp.causality, mp.unit, mp.exponents) == ("Real", "parameter", "kg", (1, 0, 0, 0, 0, 0, 0, 0))
    assert beta1.causality == "input" and beta1.exponents == (0, 0, 0, 0, 0, 0, 0, 1)
    assert frame.type == "String" and frame.start == "inertial"
    assert vs["payload_x"].causality == "output" and not vs["payload_x"].settable


def test_precedence_binding_folder_qualified_file_set(fmu_dir, tmp_path):
    """SSD binding < parameter folder < qualified .ssv < --set, the origin of each kept."""
    d = new_layout_system(tmp_path)
    base = _resolve(d)
    amp = base.values["ship"]["surge_amplitude_1"]
    assert amp.origin.startswith(str(d / "parameters" / RUN / "ship.ssv") + ":")
    folder = tmp_path / "F"
    _write(folder / "ship.ssv", "F", [("surge_amplitude_1", "Real", 0.25, "m")])
    qualified = _write(tmp_path / "q.ssv", "q", [("ship.surge_amplitude_1", "Real", 0.5, "m"),
                                                 ("ship.heave_amplitude_1", "Real", 0.75, "m")])
    r = _resolve(d, [folder])
    assert r.values["ship"]["surge_amplitude_1"].value == 0.25
    # a folder's ship.ssv replaces the run's ship.ssv: what it does not give is the FMU's start value
    assert "heave_amplitude_1" not in r.values["ship"] or r.values["ship"]["heave_amplitude_1"].origin.startswith(
        str(folder))
    r = _resolve(d, [folder, qualified])
    assert (r.values["ship"]["surge_amplitude_1"].value, r.values["ship"]["heave_amplitude_1"].value) == (0.5, 0.75)
    r = _resolve(d, [folder, qualified], ["ship.surge_amplitude_1=0.125"])
    v = r.values["ship"]["surge_amplitude_1"]
    assert (v.value, v.origin) == (0.125, "--set ship.surge_amplitude_1=0.125")


def test_a_shared_file_gives_each_component_the_names_its_fmu_has(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, closed=True, rig=ASYM, pose=(4.0, 0.0, 0.0))
    r = _resolve(d)
    rig_file = str(d / "parameters" / "rig.ssv")
    for comp in ("plant", "ik"):
        for k, v in ASYM.items():
            assert r.values[comp][k].value == v and r.values[comp][k].origin.startswith(rig_file + ":"), (comp, k)
    assert r.rig == ASYM and r.rig_components == ["ik", "plant"]
    # drives.ssv is bound to four components and gives each its bandwidth
    assert {r.values[a]["bandwidth"].origin.split(":")[0] for a in ("luff1", "luff2", "hoist1", "hoist2")} == {
        str(d / "parameters" / "drives.ssv")}
    # a name that none of the bound components has is refused with the file's line
    text = (d / "parameters" / "rig.ssv").read_text()
    (d / "parameters" / "rig.ssv").write_text(text.replace('name="g"', 'name="gravity"'))
    msg = _refused(d)
    assert re.search(r"rig\.ssv:\d+: parameter 'gravity' of the shared file rig\.ssv \(bound to ik, plant\): none "
                     "of these components' FMUs has it", msg), msg
    # a file bound to one component is strict
    (d / "parameters" / "rig.ssv").write_text(text)
    f = d / "parameters" / "plant.ssv"
    f.write_text(f.read_text().replace('name="c_x"', 'name="cx"'))
    msg = _refused(d)
    assert re.search(r"plant\.ssv:\d+: parameter plant\.cx: the FMU DualCranePlant\.fmu has no variable 'cx' "
                     r"\(did you mean 'c_x'\?\)", msg), msg


def test_a_folder_replaces_by_stem_and_adds_a_component_file_on_top(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, closed=True)
    folder = tmp_path / "other_rig"
    _write(folder / "rig.ssv", "other", [(k, "Real", v, RIG_UNITS.get(k, "m")) for k, v in ASYM.items()])
    _write(folder / "plant.ssv", "other", [("ship_translation_frame", "String", "ship", None)])
    _write(folder / "luff1.ssv", "other", [("damping", "Real", 0.7, "1")])
    _write(folder / "pose.ssv", "other", [("height", "Real", 4.0, "m"), ("theta_p", "Real", 0.0, "rad"),
                                           ("rho_I1", "Real", math.radians(5.0), "rad")])
    r = _resolve(d, [folder])
    assert r.rig == ASYM  # rig.ssv replaced for plant and ik at once
    assert r.values["ik"]["Lb2"].origin.startswith(str(folder / "rig.ssv"))
    # plant.ssv is the name of a component and replaces no run file: on top, nothing dropped
    assert r.values["plant"]["ship_translation_frame"].value == "ship"
    assert r.values["plant"]["Ib1"].origin.startswith(str(d / "parameters" / "plant.ssv"))
    assert r.values["luff1"]["damping"].value == 0.7 and r.values["luff1"]["bandwidth"].value == 500.0
    assert r.pose["rho_I1"] == math.radians(5.0)
    # a file for nothing the system has: refused, or skipped on request
    _write(folder / "hold.ssv", "other", [("W_11", "Real", 1.0, "1")])
    assert "parameter set for component 'hold', which the system" in _refused(d, [folder])
    assert "hold" not in _resolve(d, [folder], skip_unknown_components=True).values


def test_the_pose_sets_the_initial_positions_by_the_configurator(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, rig=ASYM, pose=(4.0, math.radians(2.0), math.radians(5.0)))
    r = _resolve(d)
    conf = configure(CraneGeometry(**ASYM), 4.0, math.radians(2.0), math.radians(5.0))
    for comp, var, attr in parameters.POSE_TARGETS:
        assert r.values[comp][var].value == pytest.approx(getattr(conf, attr), abs=SAME_FUNCTION), (comp, var)
        assert r.values[comp][var].origin.startswith("pose ("), (comp, var)
    assert r.pose["rho_I2"] == pytest.approx(conf.rho_I2, abs=SAME_FUNCTION)
    assert any("rho_I2 = " in n and "static equilibrium (Eq. IV.1)" in n for n in r.notes), r.notes
    # pose.* overrides; an explicit position0 that disagrees is refused naming both
    r = _resolve(d, overrides=["pose.rho_I2=0.1"])
    assert r.pose["rho_I2"] == 0.1
    msg = _refused(d, overrides=["luff1.position0=0.5"])
    assert "luff1.position0 = 0.5 rad (--set luff1.position0=0.5) but the pose gives" in msg, msg
    exact = f"luff1.position0={conf.beta1!r}"
    assert _resolve(d, overrides=[exact]).values["luff1"]["position0"].value == pytest.approx(conf.beta1, abs=1e-15)


def test_an_unreachable_pose_is_refused_with_the_configurators_reason(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path)
    msg = _refused(d, overrides=["pose.x8=200"])
    assert "the pose cannot be reached: crane 1: no real hoist length reaches the payload" in msg, msg
    assert "jib (Lb=33.9411 m) is too short" in msg and "x8 = 200 (--set pose.x8=200)" in msg, msg
    msg = _refused(d, overrides=["pose.height=100"])
    assert "the pose cannot be reached: crane 1: hoist length Lh=-76 m <= 0" in msg, msg


def test_jp_follows_mp_unless_given(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, closed=True)
    r = _resolve(d, overrides=["rig.mp=8000"])
    want = 8000 / 12 * (3 + (12.0 + 12.0) ** 2)
    for comp in ("plant", "ik"):
        assert r.values[comp]["mp"].value == 8000.0
        assert r.values[comp]["Jp"].value == pytest.approx(want, rel=SAME_FUNCTION)
    assert any(n.startswith("Jp follows mp: Jp = 386000 kg.m2 (uniform bar, Eq. III.1)") for n in r.notes), r.notes
    r = _resolve(d, overrides=["rig.mp=8000", "rig.Jp=1e5"])
    assert r.values["plant"]["Jp"].value == r.values["ik"]["Jp"].value == 1e5
    assert not any("Jp follows" in n for n in r.notes)
    # a payload arm changes Jp too; setting mp to the value it has changes nothing
    assert _resolve(d, overrides=["rig.dp1=10"]).values["plant"]["Jp"].value == pytest.approx(
        2000 / 12 * (3 + 22.0 ** 2), rel=SAME_FUNCTION)
    assert _resolve(d, overrides=["rig.mp=2000"]).notes == []


def test_rig_set_reaches_plant_and_ik_and_a_difference_is_refused(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, closed=True)
    r = _resolve(d, overrides=["rig.Lb1=30"])
    assert r.values["plant"]["Lb1"].value == r.values["ik"]["Lb1"].value == r.rig["Lb1"] == 30.0
    msg = _refused(d, overrides=["plant.Lb1=30"])
    assert re.search(r"ik\.Lb1 = 33\.941125497 m \(.*rig\.ssv:\d+\) but plant\.Lb1 = 30 m \(--set plant\.Lb1=30\); "
                     r"the rig must be the same on ik, plant: set rig\.Lb1 to change the rig for every component",
                     msg), msg
    # the old layout (the rig in plant.ssv and ik.ssv) is held to the same rule
    system, _ = _shipped(True)
    with pytest.raises(ssp.SystemFileError, match=r"but plant\.mp = 3000 kg \(--set plant\.mp=3000\)"):
        runner.resolve_values(system, runner.scenario_parameter_sets("Run37", "on")[1], ["plant.mp=3000"])
    assert "rig has no parameter 'Lb'" in _refused(d, overrides=["rig.Lb=3"])


@pytest.mark.parametrize("edit, needle", [
    (("mp", "kg", "kN"), "parameter plant.mp: cannot convert 'kN' to 'kg' (different dimensions: kg.m.s^-2 vs kg)"),
    (("Lb1", "m", "kg"), "parameter plant.Lb1: cannot convert 'kg' to 'm' (different dimensions: kg vs m)"),
    (("mp", "kg", "tonne"), "parameter plant.mp: unit 'tonne' is not defined"),
])
def test_units_are_checked_by_dimension(fmu_dir, tmp_path, edit, needle):
    """The rig file bound to the plant alone (the open loop): its line is named."""
    d = new_layout_system(tmp_path)
    name, unit, other = edit
    f = d / "parameters" / "rig.ssv"
    text = f.read_text()
    old = re.search(rf'<ssv:Parameter name="{name}"><ssv:Real value="[^"]+" unit="{unit}"/>', text).group(0)
    f.write_text(text.replace(old, old.replace(f'unit="{unit}"', f'unit="{other}"')))
    msg = _refused(d)
    assert re.search(r"rig\.ssv:\d+: ", msg) and needle in msg, msg


def test_a_unit_of_the_same_dimension_is_converted(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path)
    f = d / "parameters" / RUN / "ship.ssv"
    text = f.read_text()
    old = re.search(r'<ssv:Parameter name="pitch_amplitude_1"><ssv:Real value="([^"]+)" unit="rad"/>', text)
    f.write_text(text.replace(old.group(0), '<ssv:Parameter name="pitch_amplitude_1"><ssv:Real value="5" '
                                            'unit="deg"/>'))
    assert _resolve(d).values["ship"]["pitch_amplitude_1"].value == pytest.approx(math.radians(5.0), rel=1e-15)


@pytest.mark.parametrize("override, needle", [
    ("plant.Mp=1000", "--set 'plant.Mp=1000': instance 'plant' has no variable 'Mp' (did you mean 'mp'?)"),
    ("ship.heave_amplitude=1", "--set 'ship.heave_amplitude=1': instance 'ship' has no variable 'heave_amplitude'"),
    ("plant.mp=true", "--set 'plant.mp=true': 'true' is not a valid Real"),
    ("plant.payload_x=1", "--set plant.payload_x=1: parameter plant.payload_x is a output (continuous); only "
                          "parameters and inputs can be set"),
    ("crane.mp=1", "--set 'crane.mp=1': no instance 'crane'"),
    ("pose.z8=1", "--set pose.z8=1: pose has no variable 'z8'"),
    ("plant.beta1=0.3", "--set plant.beta1=0.3: input plant.beta1 is connected ("),
])
def test_bad_overrides_are_refused_naming_the_text(fmu_dir, tmp_path, override, needle):
    msg = _refused(new_layout_system(tmp_path), overrides=[override])
    assert needle in msg, msg


def test_a_boolean_in_a_file_for_a_real_is_refused(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path)
    f = d / "parameters" / "rig.ssv"
    text = f.read_text()
    old = re.search(r'<ssv:Real value="[^"]+" unit="kg"/>', text).group(0)
    f.write_text(text.replace(old, '<ssv:Boolean value="true"/>'))
    msg = _refused(d)
    assert re.search(r"rig\.ssv:\d+: parameter plant\.mp: the file gives a Boolean but the variable is Real", msg), msg


def test_an_unconnected_input_of_our_fmus_is_refused(fmu_dir, tmp_path):
    """With a pose (the new layout) every input of dualcrane's FMUs must be connected or
    given; the old layout keeps FMI's start values unless asked (strict_inputs)."""
    d = new_layout_system(tmp_path, commands=False)
    msg = _refused(d)
    assert re.search(r"SystemStructure\.ssd:\d+: component 'luff1': input 'rate_command' is neither connected nor "
                     "given a value", msg), msg
    assert _resolve(new_layout_system(tmp_path, name="ok")).values["luff1"]["rate_command"].value == 0.0
    system, _ = _shipped(False)
    sets = runner.scenario_parameter_sets("Run37", "off")[1]
    runner.resolve_values(system, sets, skip_unknown_components=True)  # no pose: FMI start values
    if system.pose is None:
        with pytest.raises(ssp.SystemFileError, match="input 'rate_command' is neither connected nor given"):
            runner.resolve_values(system, sets, skip_unknown_components=True, strict_inputs=True)


def test_flat_lists_every_resolved_value_of_an_instance(fmu_dir, tmp_path):
    r = _resolve(new_layout_system(tmp_path, closed=True))
    rows = {n: (t, v, u) for n, t, v, u in r.flat("plant")}
    assert rows["mp"] == ("Real", 2000.0, "kg") and rows["start_in_equilibrium"][:2] == ("Boolean", True)
    assert rows["payload_z0"] == ("Real", -5.0, "m")  # from the pose


def test_every_shipped_run_resolves_in_both_control_modes(fmu_dir):
    """The shipped parameter sets satisfy the strict reader (one rig on plant and IK, known
    names and units), with control on and on the open-loop twin."""
    n = 0
    for name in runner.shipped_scenarios():
        for control in ("on", "off"):
            system_dir, sets = runner.scenario_parameter_sets(name, control)
            res = runner.resolve_values(ssp.load_system(system_dir), sets, skip_unknown_components=True)
            assert res.rig["mp"] > 0 and res.values["luff1"]["position0"].value > 0, (name, control)
            n += 1
    assert n >= 100


def test_a_closed_loop_run_on_the_open_loop_takes_its_own_shared_files(fmu_dir, tmp_path, monkeypatch):
    """Control off maps a closed-loop run onto open_loop with [its system's parameters/, its
    run folder] (RIG_SPEC rule 2): the closed loop's rig replaces the open loop's."""
    new_layout_system(tmp_path, closed=True, rig=ASYM, pose=(4.0, 0.0, 0.0), name="ik_compensation")
    new_layout_system(tmp_path, closed=False, name="open_loop")
    monkeypatch.setenv("DUALCRANE_SYSTEMS", str(tmp_path))
    system_dir, sets = runner.scenario_parameter_sets(RUN, "off")
    assert Path(system_dir).name == "open_loop"
    assert sets == [tmp_path / "ik_compensation" / "parameters", tmp_path / "ik_compensation" / "parameters" / RUN]
    r = runner.resolve_values(ssp.load_system(system_dir), sets, skip_unknown_components=True)
    assert r.rig == ASYM and r.values["plant"]["Lb2"].origin.startswith(str(sets[0] / "rig.ssv"))
    assert r.values["luff1"]["rate_command"].value == 0.0  # the open loop's own command file stays
    assert r.pose["height"] == 4.0
