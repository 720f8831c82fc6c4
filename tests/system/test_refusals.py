"""The bad-input catalogue of issue #13 through BOTH engines: `runner.run_one` with engine
fmpy and reference refuses each case with the same message (one reader,
`dualcrane.cosim.parameters`), and so does the master itself; the reference engine also
refuses a system whose wiring it does not model, and says when the listing's IK row 3 is
used on an asymmetric rig."""

from __future__ import annotations

import math
import re

import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import Master
from dualcrane.cosim.ssp_package import render_ssv
from dualcrane.experiments import runner
from dualcrane.experiments.request import RunRequest

from cosim.test_parameters import ASYM, new_layout_system  # the RIG_SPEC layout, written in tmp_path

ENGINES = ("fmpy", "reference")


def _qualified(tmp_path, name, typ, value, unit, written_unit=None):
    """A qualified .ssv with one value; ``written_unit`` replaces the unit as written (a unit
    the table does not know)."""
    f = tmp_path / "qualified.ssv"
    text = render_ssv("q", [(name, typ, value, unit)])
    f.write_text(text.replace(f'unit="{unit}"', f'unit="{written_unit}"') if written_unit else text)
    return f


def _refusal(case_kw, engine):
    with pytest.raises(ssp.SystemFileError) as exc:
        runner.run_one(RunRequest("c", engine=engine, stop_time=0.1, **case_kw))
    return str(exc.value)


#: (id, how to build the request in tmp_path, what the message says)
CATALOGUE = [
    ("unknown name plant.Mp", lambda t: dict(scenario="Run37", overrides=["plant.Mp=1000"]),
     "--set 'plant.Mp=1000': instance 'plant' has no variable 'Mp' (did you mean 'mp'?)"),
    ("unknown name ship.heave_amplitude", lambda t: dict(scenario="Run37", overrides=["ship.heave_amplitude=1"]),
     "--set 'ship.heave_amplitude=1': instance 'ship' has no variable 'heave_amplitude'"),
    ("a mass in kN", lambda t: dict(scenario="Run37", parameters=[_qualified(t, "rig.mp", "Real", 2.0, "kN")]),
     "parameter rig.mp: cannot convert 'kN' to 'kg' (different dimensions"),
    ("kg for a length", lambda t: dict(scenario="Run37", parameters=[_qualified(t, "rig.Lb1", "Real", 30.0, "kg")]),
     "cannot convert 'kg' to 'm' (different dimensions"),
    ("an unknown unit", lambda t: dict(scenario="Run37", parameters=[_qualified(t, "rig.mp", "Real", 2.0, "kg", "tonne")]),
     "unit 'tonne' is not defined"),
    ("Boolean true for mp", lambda t: dict(scenario="Run37", parameters=[_qualified(t, "rig.mp", "Boolean", True,
                                                                                     None)]),
     "the file gives a Boolean but the variable is Real"),
    ("Boolean true for mp in --set", lambda t: dict(scenario="Run37", overrides=["rig.mp=true"]),
     "--set 'rig.mp=true': 'true' is not a valid Real"),
    ("an output as parameter", lambda t: dict(scenario="Run37", overrides=["plant.payload_x=1"]),
     "parameter plant.payload_x is a output (continuous); only parameters and inputs can be set"),
    ("a rig that differs between plant and ik", lambda t: dict(scenario="Run37", overrides=["plant.Lb1=30"]),
     "but plant.Lb1 = 30 m (--set plant.Lb1=30); the rig must be the same on ik, plant: set rig.Lb1"),
    ("an unreachable pose", lambda t: dict(system=str(new_layout_system(t)), overrides=["pose.x8=200"]),
     "the pose cannot be reached: crane 1: no real hoist length reaches the payload"),
    ("a value for a connected input", lambda t: dict(scenario="Run37", overrides=["plant.beta1=0.3"]),
     "--set plant.beta1=0.3: input plant.beta1 is connected ("),
    ("an input left unconnected", lambda t: dict(system=str(new_layout_system(t, commands=False))),
     "component 'luff1': input 'rate_command' is neither connected nor given a value"),
]


@pytest.mark.parametrize("build, needle", [c[1:] for c in CATALOGUE], ids=[c[0] for c in CATALOGUE])
def test_both_engines_refuse_the_catalogue_with_the_same_message(fmu_dir, tmp_path, build, needle):
    kw = build(tmp_path)
    msgs = {e: _refusal(kw, e) for e in ENGINES}
    assert needle in msgs["fmpy"], msgs["fmpy"]
    assert msgs["reference"] == msgs["fmpy"]
    # the master refuses it by itself too (the reader is its own, not only run_one's)
    if kw.get("scenario"):
        system_dir, sets = runner.scenario_parameter_sets(kw["scenario"], "on")
    else:
        system_dir, sets = kw["system"], []
    with pytest.raises(ssp.SystemFileError) as exc:
        Master(ssp.load_system(system_dir), parameter_sets=sets + list(kw.get("parameters", [])),
               overrides=kw.get("overrides", ()), fmu_dirs=[fmu_dir], skip_unknown_components=True)
    assert str(exc.value) == msgs["fmpy"]


def test_file_refusals_name_the_file_and_line(fmu_dir, tmp_path):
    f = _qualified(tmp_path, "rig.mp", "Real", 2.0, "kN")
    msg = _refusal(dict(scenario="Run37", parameters=[f]), "reference")
    assert re.match(rf"{re.escape(str(f))}:\d+: parameter rig\.mp: cannot convert 'kN'", msg), msg


def test_the_reference_engine_refuses_wiring_it_does_not_model(fmu_dir, tmp_path):
    d = new_layout_system(tmp_path, closed=True)
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    gone = '<ssd:Connection startElement="plant" startConnector="payload_theta_dot" endElement="ik" ' \
           'endConnector="payload_theta_dot"/>'
    assert gone in text
    ssd.write_text(text.replace(gone, ""))
    with pytest.raises(runner.RunError, match=r"SystemStructure\.ssd:\d+: the system lacks the connection "
                                              r"plant\.payload_theta_dot -> ik\.payload_theta_dot"):
        runner.run_one(RunRequest("c", system=str(d), engine="reference", stop_time=0.1,
                                  overrides=["ik.payload_theta_dot=0"]))
    # a connection the reference does not model, with its line
    ssd.write_text(text.replace(gone, gone.replace('startConnector="payload_theta_dot"', 'startConnector="payload_x_dot"')))
    with pytest.raises(runner.RunError, match=r"SystemStructure\.ssd:\d+: connection plant\.payload_x_dot -> "
                                              r"ik\.payload_theta_dot is not part of the closed-loop system"):
        runner.run_one(RunRequest("c", system=str(d), engine="reference", stop_time=0.1))


def test_notes_and_the_listing_warning_reach_the_result_of_both_engines(fmu_dir, tmp_path):
    """An asymmetric rig with row3 = listing: warned (docs/errata.md#e13); a changed mp: Jp
    follows it, said in res.info['parameter_notes'] of either engine."""
    d = new_layout_system(tmp_path, closed=True, rig=ASYM, pose=(4.0, 0.0, math.radians(5.0)))
    for engine in ENGINES:
        lines = []
        res, _ = runner.run_one(RunRequest("c", system=str(d), engine=engine, stop_time=0.05,
                                     overrides=["ik.row3=listing", "rig.mp=4000"]), log=lines.append)
        assert res.error is None, (engine, res.error)
        notes = res.info["parameter_notes"]
        assert runner.LISTING_WARNING in notes and runner.LISTING_WARNING in lines, engine
        assert "docs/errata.md#e13" in runner.LISTING_WARNING
        assert any(n.startswith(f"Jp follows mp: Jp = {4000 / 12 * (3 + 24.0 ** 2):.12g} kg.m2") for n in notes), notes
        assert res.info["rig"]["mp"] == 4000.0 and res.info["pose"]["height"] == 4.0
    res, _ = runner.run_one(RunRequest("c", system=str(d), engine="reference", stop_time=0.05,
                                 overrides=["ik.row3=derived"]))
    assert runner.LISTING_WARNING not in res.info["parameter_notes"]
