"""OSP LinearTransformation functions (OspSystemStructure.xml <Functions>, #12 "what ship
builders hand over"): a function fed by one variable and feeding others is a Real
connection with its factor and offset, out = offset + factor * in, computed in the same
transfer as the variable connections (libcosim: function/linear_transformation.cpp,
fixed_step_algorithm calculate_and_transfer); checked against libcosim on the file itself."""

import re

import pytest

from dualcrane.cosim import master, ssp

from . import cfmu
from .conftest import assert_columns_equal, libcosim_or_skip
from .test_archives import GAIN, RAMP

OSP = """<?xml version="1.0" encoding="utf-8" ?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.1</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="ramp" source="resources/Ramp.fmu"/>
        <Simulator name="g1" source="resources/Gain.fmu">
            <InitialValues><InitialValue variable="k"><Real value="3.0"/></InitialValue></InitialValues>
        </Simulator>
        <Simulator name="g2" source="resources/Gain.fmu"/>
    </Simulators>
    <Functions>
        <LinearTransformation name="scaling" factor="0.1" offset="123.4"/>
        <LinearTransformation name="twice" factor="-2"/>
    </Functions>
    <Connections>
        <SignalConnection>
            <Variable simulator="ramp" name="y"/>
            <Signal function="scaling" name="in"/>
        </SignalConnection>
        <SignalConnection>
            <Signal function="scaling" name="out"/>
            <Variable simulator="g1" name="u"/>
        </SignalConnection>
        <SignalConnection>
            <Variable simulator="g1" name="y"/>
            <Signal function="twice" name="in"/>
        </SignalConnection>
        <SignalConnection>
            <Signal function="twice" name="out"/>
            <Variable simulator="g2" name="u"/>
        </SignalConnection>
    </Connections>
</OspSystemStructure>
"""


@pytest.fixture
def osp_system(tmp_path, fmu_cache):
    d = cfmu.write_system(tmp_path / "sys", {"ramp": RAMP, "g1": GAIN, "g2": GAIN}, cache_dir=fmu_cache)
    (d / "OspSystemStructure.xml").write_text(OSP)
    return d / "OspSystemStructure.xml"


def test_a_linear_transformation_runs_as_libcosim_runs_it(osp_system):
    names = ["ramp.y", "g1.u", "g1.y", "g2.u", "g2.y"]
    ours = master.simulate_system(osp_system, stop_time=1.0, algorithm="jacobi", record=names)
    assert ours.ok, ours.error
    c = ours.columns
    assert len(c["time"]) == 11
    # analytic: g1.u = 123.4 + 0.1 ramp.y, g2.u = -2 g1.y (offset 0: the default), each from the
    # step before (Jacobi, as over a variable connection); y = k u (k 3 and 2)
    assert list(c["g1.u"][1:]) == [123.4 + 0.1 * y for y in c["ramp.y"][:-1]]
    assert list(c["g2.u"][1:]) == [-2.0 * y for y in c["g1.y"][:-1]]
    assert list(c["g1.y"]) == [3.0 * u for u in c["g1.u"]] and list(c["g2.y"]) == [2.0 * u for u in c["g2.u"]]
    lc = libcosim_or_skip().run_libcosim(osp_system, stop_time=1.0, step=None, osp=True, record=names)
    # to 1e-12: libcosim's times are integer nanoseconds, the FMUs' T differs by an ulp (ramp.y 0.3 vs
    # 0.30000000000000004; measured max 1.1e-16 absolute, the transformed values alike)
    assert_columns_equal(lc, c, names, what="LinearTransformation in libcosim vs ours")


BAD = [
    ('<Sum name="s" inputCount="2"/>', "", r"OSP function Sum 's' is not supported \(LinearTransformation is\)"),
    ('<LinearTransformation name="f" factor="x"/>', "", r"LinearTransformation 'f': factor 'x'"),
    ('<LinearTransformation name="f"/>', '<SignalConnection><Signal function="f" name="out"/>'
     '<Variable simulator="g1" name="u"/></SignalConnection>', r"'f' needs one input connection \(signal 'in'\), it has 0"),
    ('<LinearTransformation name="f"/>', '<SignalConnection><Variable simulator="ramp" name="y"/>'
     '<Signal function="nope" name="in"/></SignalConnection>', r"function 'nope' is not in Functions"),
    ('<LinearTransformation name="f"/>', '<SignalConnection><Variable simulator="ramp" name="y"/>'
     '<Signal function="f" name="in"/></SignalConnection><SignalConnection><Signal function="f" name="out"/>'
     '<Variable simulator="g1" name="u"/></SignalConnection><SignalConnection><Signal function="f" name="out"/>'
     '<Variable simulator="g2" name="u"/></SignalConnection>',
     r"'f' needs one output connection \(signal 'out'\), it has 2 \(.*xml:\d+, .*xml:\d+\); libcosim connects one"),
    ('<LinearTransformation name="f"/>', '<SignalConnection><Variable simulator="ramp" name="y"/>'
     '<Signal function="f" name="in[0]"/></SignalConnection>', r"has no signal 'in\[0\]' \(it has in and out\)"),
]


@pytest.mark.parametrize("functions, connection, message", BAD)
def test_what_is_not_a_linear_transformation_is_refused_with_its_line(osp_system, functions, connection, message):
    text = re.sub(r"<Functions>.*</Functions>", f"<Functions>{functions}</Functions>", OSP, flags=re.S)
    text = re.sub(r"<Connections>.*</Connections>", f"<Connections>{connection}</Connections>", text, flags=re.S)
    osp_system.write_text(text)
    with pytest.raises(ssp.SystemFileError, match=r"OspSystemStructure\.xml:\d+: .*" + message):
        ssp.load_system(osp_system)
