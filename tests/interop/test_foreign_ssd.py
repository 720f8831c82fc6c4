"""An .ssd/.ssv written by another tool's conventions, read by our ssp reader and master:
parameter names prefixed with the component name, values in other (display) units with
their ssv:Units, one system-level parameter file with qualified names.  Each is either
read correctly (same run as the shipped files) or refused with a message that names the
file, the parameter and the problem.

The other tool's system is what such a tool writes: one binding per component holding every
value, the initial positions explicit (no pose) -- the flattened archive of the shipped
open-loop default (`package_ssp`), extracted; and, for the factored form, the shipped folder
itself with the other tool's conventions in its shared files."""

import math
import os
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dualcrane.cosim import ssp

from . import conftest

#: the systems under test: the checkout's, or $DUALCRANE_SYSTEMS (as the runner reads them)
SYSTEMS = Path(os.environ.get("DUALCRANE_SYSTEMS") or conftest.SYSTEMS)
STOP = 3.0
SET = "Default_off"
#: (component, parameter) -> (unit, factor from SI to that unit) written by the "other tool"
DISPLAY = {("luff1", "position0"): ("deg", 180.0 / math.pi), ("luff2", "position0"): ("deg", 180.0 / math.pi),
           ("ship", "pitch_amplitude_1"): ("deg", 180.0 / math.pi), ("hoist1", "position0"): ("mm", 1e3),
           ("plant", "ds1"): ("mm", 1e3)}
UNITS_XML = {"deg": '<ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="0.017453292519943295"/></ssc:Unit>',
             "mm": '<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>',
             "t": '<ssc:Unit name="t"><ssc:BaseUnit kg="1" factor="1000"/></ssc:Unit>'}
PAYLOAD = ("plant.payload_x", "plant.payload_z", "plant.payload_theta", "plant.F1")


def foreign_ssv(path, component, *, prefix=True, display=DISPLAY, extra_units=()):
    """Rewrite a shipped .ssv the other tool's way: names 'component.variable', selected
    Reals in other units (with ssv:Units definitions)."""
    text = path.read_text(encoding="utf-8")
    used = set(extra_units)

    def param(m):
        name, body = m.group(1), m.group(2)
        if (component, name) in display:
            unit, f = display[(component, name)]
            v = float(re.search(r'value="([^"]+)"', body).group(1)) * f
            body = re.sub(r'value="[^"]+"', f'value="{v!r}"', body)
            body = re.sub(r'unit="[^"]+"', f'unit="{unit}"', body)
            used.add(unit)
        return f'<ssv:Parameter name="{component + "." if prefix else ""}{name}">{body}</ssv:Parameter>'

    text = re.sub(r'<ssv:Parameter name="([^"]+)">(.*?)</ssv:Parameter>', param, text)
    if used:
        defs = "".join(UNITS_XML[u] for u in sorted(used))
        text = text.replace("<ssv:Units>", "<ssv:Units>" + defs, 1) if "<ssv:Units>" in text else \
            text.replace("</ssv:Parameters>", f"</ssv:Parameters>\n  <ssv:Units>{defs}</ssv:Units>", 1)
    path.write_text(text, encoding="utf-8")


@pytest.fixture(scope="module")
def reference(fmu_dir):
    from dualcrane.cosim.master import simulate_system
    res = simulate_system(SYSTEMS / "open_loop", stop_time=STOP, fmu_dirs=[fmu_dir])
    assert res.ok, res.error
    return res


def copy_system(name, dest, fmu_dir=None):
    """The other tool's copy of SYSTEMS/<name>: its flattened archive (one binding per
    component, every value, initial positions explicit), extracted into dest."""
    from dualcrane.cosim.ssp_package import package_ssp
    archive = package_ssp(SYSTEMS / name, fmu_dir or conftest.ROOT / "build" / "fmus", Path(str(dest) + ".ssp"))
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(dest)
    assert sorted(p.name for p in (dest / "parameters").iterdir()) == [SET]
    return dest


def refusal(d, fmu_dir) -> str:
    """The message with which the master refuses the system (raised before the run)."""
    with pytest.raises(ssp.SystemFileError) as err:
        run(d, fmu_dir)
    return str(err.value)


def run(d, fmu_dir, **kw):
    from dualcrane.cosim.master import simulate_system
    return simulate_system(d, stop_time=STOP, fmu_dirs=[fmu_dir], **kw)


def test_prefixed_names_and_units_in_component_files_are_read(reference, fmu_dir, tmp_path):
    d = copy_system("open_loop", tmp_path / "foreign", fmu_dir)
    for f in sorted((d / "parameters" / SET).glob("*.ssv")):
        foreign_ssv(f, f.stem)
    assert ssp.validate(d / "parameters" / SET / "plant.ssv", "ssv") == []
    s = ssp.load_system(d)
    luff1 = {p.name: p for p in s.components["luff1"].parameters}
    assert luff1["position0"].unit == "deg" and "luff1.position0" not in luff1  # prefix stripped
    res = run(d, fmu_dir)
    assert res.ok, res.error
    for k in PAYLOAD + ("luff1.position", "hoist1.position", "ship.theta"):
        np.testing.assert_allclose(res[k], reference[k], rtol=1e-9, atol=1e-12, err_msg=k)


def test_one_system_level_file_with_qualified_names(reference, fmu_dir, tmp_path):
    """All parameters in one system-level .ssv ('luff1.position0', ...), as e.g. the FMI
    composers write it (libcosim and Ecos ignore system-level bindings; our master reads them)."""
    d = copy_system("open_loop", tmp_path / "syslevel", fmu_dir)
    pdir = d / "parameters" / SET
    params = []
    for f in sorted(pdir.glob("*.ssv")):
        foreign_ssv(f, f.stem)
        body = f.read_text(encoding="utf-8")
        params += re.findall(r'<ssv:Parameter name="[^"]+">.*?</ssv:Parameter>', body)
    all_ssv = d / "parameters" / "all.ssv"
    all_ssv.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="all">\n'
        "  <ssv:Parameters>\n    " + "\n    ".join(params) + "\n  </ssv:Parameters>\n"
        "  <ssv:Units>" + UNITS_XML["deg"] + UNITS_XML["mm"] + "</ssv:Units>\n</ssv:ParameterSet>\n",
        encoding="utf-8")
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text(encoding="utf-8")
    text, n = re.subn(r"\s*<ssd:ParameterBindings>\s*<ssd:ParameterBinding source=\"parameters/[^\"]+\"\s*/>\s*"
                      r"</ssd:ParameterBindings>", "", text)
    assert n == 6  # one binding per component
    text = text.replace("    <ssd:Elements>", '    <ssd:ParameterBindings><ssd:ParameterBinding source='
                        '"parameters/all.ssv"/></ssd:ParameterBindings>\n    <ssd:Elements>', 1)  # SSP 1.0 order
    ssd.write_text(text, encoding="utf-8")
    shutil.rmtree(pdir)
    assert ssp.validate(ssd, "ssd") == []
    s = ssp.load_system(d)
    assert all(not c.parameters for c in s.components.values()) and len(s.parameters) == len(params)
    res = run(d, fmu_dir)
    assert res.ok, res.error
    for k in PAYLOAD:
        np.testing.assert_allclose(res[k], reference[k], rtol=1e-9, atol=1e-12, err_msg=k)


def test_unit_defined_only_in_the_ssv_is_converted(reference, fmu_dir, tmp_path):
    """mp in tonnes ('t', defined only in the file's ssv:Units): converted to kg, the run is
    the shipped one."""
    d = copy_system("open_loop", tmp_path / "tonnes", fmu_dir)
    foreign_ssv(d / "parameters" / SET / "plant.ssv", "plant", display={("plant", "mp"): ("t", 1e-3)})
    text = (d / "parameters" / SET / "plant.ssv").read_text()
    assert 'unit="t"' in text and '<ssc:Unit name="t">' in text
    res = run(d, fmu_dir)
    assert res.ok, res.error
    for k in PAYLOAD:
        np.testing.assert_allclose(res[k], reference[k], rtol=1e-9, atol=1e-12, err_msg=k)


def test_wrong_dimension_is_refused(fmu_dir, tmp_path):
    d = copy_system("open_loop", tmp_path / "dim", fmu_dir)
    foreign_ssv(d / "parameters" / SET / "plant.ssv", "plant", display={("plant", "mp"): ("mm", 1.0)})
    msg = refusal(d, fmu_dir)
    assert "plant.ssv:" in msg and "cannot convert 'mm' to 'kg'" in msg, msg


def test_prefix_of_another_name_is_refused(fmu_dir, tmp_path):
    """'Plant.mp' / 'crane.plant.mp' (another tool's instance name) is no variable of the FMU."""
    d = copy_system("open_loop", tmp_path / "other", fmu_dir)
    f = d / "parameters" / SET / "plant.ssv"
    f.write_text(f.read_text(encoding="utf-8").replace('name="mp"', 'name="Crane.plant.mp"'), encoding="utf-8")
    msg = refusal(d, fmu_dir)
    assert "plant.ssv" in msg and "'Crane.plant.mp'" in msg and "has no variable" in msg, msg


def test_the_factored_folder_with_another_tools_conventions_in_its_shared_files(reference, fmu_dir, tmp_path):
    """The shipped factored folder, its shared files written the other tool's way: rig.ssv
    with ds1 in mm and plant.ssv's names prefixed (both bound to plant alone in the open
    loop), and the pose in degrees: the same run."""
    d = tmp_path / "factored"
    shutil.copytree(SYSTEMS / "open_loop", d, ignore=shutil.ignore_patterns("README.md"))
    foreign_ssv(d / "parameters" / "rig.ssv", "plant", prefix=False)
    foreign_ssv(d / "parameters" / "plant.ssv", "plant")
    foreign_ssv(d / "parameters" / SET / "pose.ssv", "pose", prefix=False,
                display={("pose", "rho_I1"): ("deg", 180.0 / math.pi)})
    assert 'unit="mm"' in (d / "parameters" / "rig.ssv").read_text() and 'name="plant.c_x"' in \
        (d / "parameters" / "plant.ssv").read_text()
    res = run(d, fmu_dir)
    assert res.ok, res.error
    for k in PAYLOAD + ("luff1.position", "hoist1.position"):
        np.testing.assert_allclose(res[k], reference[k], rtol=1e-9, atol=1e-12, err_msg=k)
