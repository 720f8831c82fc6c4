"""Tests of the generic FMU infrastructure (dualcrane.fmu.build / dualcrane.fmu.runtime) on toy FMUs.

The FMUs are built with the default binary, our own wrapper fmus/_wrapper/pyfmi2.c
(tests/fmu/test_wrapper.py tests the wrapper itself): a Python exception in an FMI call
is fmi2Error. Tests that need a pristine interpreter (vendoring, several FMUs sharing
sys.modules) run in a subprocess, and so do the failure loops (a regression guard: with
pythonfmu 0.7.0's binary that path had a double DECREF). This module must not import
dualcrane at top level: subprocesses import it by path as a host helper.
"""

import ctypes
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]
TOY = ROOT / "fmus" / "_toy" / "toy.py"
FATAL, ERROR, DISCARD = 4, 3, 2


# --------------------------------------------------------------------------------------
# host helper (also used by the subprocesses)
# --------------------------------------------------------------------------------------
class Instance:
    """One FMU2Slave instance with a capturing logger (loggingOn=True: pythonfmu forwards
    log messages -- even errors -- only when logging is on)."""

    def __init__(self, fmu_path, unzip_dir=None, name="inst", logging_on=True, logs=None):
        from fmpy.logging import addLoggerProxy

        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzip = str(unzip_dir or extract(str(fmu_path)))
        self.logs = [] if logs is None else logs  # pass a list to keep logs of a failed instantiate
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self.callbacks))  # formats printf-style like a C host
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def _log(self, env, name, status, category, message):
        self.logs.append((status, (category or b"").decode(), message.decode()))

    def init(self, start_time=0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            self.set(k, v)
        self.fmu.exitInitializationMode()
        return self

    def set(self, name, value):
        self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def get_int(self, name):
        return self.fmu.getInteger([self.vr[name]])[0]

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def lag_exact(y0, u, tau, t):
    return u + (y0 - u) * math.exp(-t / tau)


def run_py(code, *args, isolated=False, timeout=120):
    """Run python code in a fresh interpreter; the code gets `H` = this module."""
    prelude = textwrap.dedent(f"""
        import importlib.util, json, sys
        _s = importlib.util.spec_from_file_location("fmuhost", {str(HERE)!r})
        H = importlib.util.module_from_spec(_s); _s.loader.exec_module(H)
    """)
    cmd = [sys.executable] + (["-I"] if isolated else []) + ["-c", prelude + textwrap.dedent(code)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if not isolated:
        env["PYTHONPATH"] = str(ROOT / "src")
    proc = subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=str(ROOT))
    return proc


def last_json(proc):
    assert proc.returncode == 0, f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


GAIN_SRC = '''
from pythonfmu import Fmi2Slave
from dualcrane.fmu import runtime as fmuvars
fmuvars.bootstrap(__file__)

from dualcrane.core import units as core_units  # noqa: E402


class {cls}(Fmi2Slave):
    """Static gain y = k*u*TEST_GAIN (second toy FMU; TEST_GAIN: 1 unless its core sets it)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmuvars.register(self, "k", "parameter", "fixed", "1", "Gain", 1.0 / 3.0)
        fmuvars.register(self, "u", "input", "continuous", "N", "Input force", 0.0)
        fmuvars.register(self, "y", "output", "continuous", "N", "Output force", depends_on=("u",))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u * getattr(core_units, "TEST_GAIN", 1.0)
        return True
'''


def modified_package(dest, version="9.9.9", test_gain=2.0):
    """A copy of the checkout's package with another __version__ and a core that sets
    dualcrane.core.units.TEST_GAIN (what the gain FMUs multiply by)."""
    import re

    from dualcrane.fmu.build import PACKAGE_DIR

    pkg = Path(dest) / "dualcrane"
    shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    init = pkg / "__init__.py"
    init.write_text(re.sub(r"""__version__\s*=\s*['"][^'"]+['"]""", f'__version__ = "{version}"', init.read_text()))
    units = pkg / "core" / "units.py"
    units.write_text(units.read_text() + f"\n\n#: a modified core (tests/fmu/test_fmubuild.py)\nTEST_GAIN = {test_gain!r}\n")
    return pkg


@pytest.fixture(scope="session")
def gain_fmu(fmu_out):
    from dualcrane.fmu.build import build_fmu

    src = fmu_out / "gain_src" / "toy_gain.py"
    src.parent.mkdir()
    src.write_text(GAIN_SRC.format(cls="ToyGain"))
    return build_fmu(src, fmu_out / "gain")


@pytest.fixture(scope="session")
def gain_fmu_other_core(fmu_out):
    """The same kind of FMU built from other sources: a dualcrane copy whose __version__
    is 9.9.9 and whose core sets TEST_GAIN = 2 (so this FMU's y is twice gain_fmu's)."""
    from dualcrane.fmu.build import build_fmu

    pkg = modified_package(fmu_out / "pkg999")
    src = fmu_out / "gain999_src" / "toy_gain_nine.py"
    src.parent.mkdir()
    src.write_text(GAIN_SRC.format(cls="ToyGainNine"))
    return build_fmu(src, fmu_out / "gain999", package_dir=pkg)


# --------------------------------------------------------------------------------------
# build, stamp, vendoring, validation
# --------------------------------------------------------------------------------------
def test_tooling_imports_without_pythonfmu_and_fmpy():
    proc = run_py("""
        sys.modules["pythonfmu"] = None; sys.modules["fmpy"] = None   # make them unimportable
        for m in list(sys.modules):
            if m.startswith(("pythonfmu.", "fmpy.")): del sys.modules[m]
        import dualcrane.fmu.build as fb, dualcrane.fmu.runtime as fv
        print(json.dumps([fb.package_version(), len(fv.UNITS)]))
    """)
    version, n_units = last_json(proc)
    assert version and n_units >= 13


def test_validate_fmu_reports_no_problems(toy_fmu, gain_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(toy_fmu)) == []
    assert validate_fmu(str(gain_fmu)) == []


def test_plain_pythonfmu_output_fails_validation_on_initial_unknowns(tmp_path):
    """Documents why the post-processing exists (pythonfmu 0.7.0 emits no InitialUnknowns)."""
    from fmpy.validation import validate_fmu

    src = tmp_path / "plainlag.py"
    src.write_text(textwrap.dedent("""
        from pythonfmu import Fmi2Slave, Fmi2Causality, Real
        class PlainLag(Fmi2Slave):
            def __init__(self, **kw):
                super().__init__(**kw)
                self.y = 0.0
                self.register_variable(Real("y", causality=Fmi2Causality.output))
            def do_step(self, t, h):
                return True
    """))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(tmp_path)],
                   check=True, capture_output=True, cwd=tmp_path)
    assert validate_fmu(str(tmp_path / "PlainLag.fmu")) == [
        "ModelStructure/InitialUnknowns does not contain the expected set of variables. "
        "Expected {y} but was {}."]


def test_version_stamp(toy_fmu):
    """Version = package version + the git commit of the source (+ .dirty), in both
    records; the sha256 of the vendored tree and the package name derived from it."""
    import re

    import dualcrane
    from dualcrane.fmu.build import PACKAGE_DIR, _git, read_fmu_stamp

    stamp = read_fmu_stamp(toy_fmu)
    version = stamp["version"]
    assert stamp["xml_version"] == version
    assert f"dualcrane {version}" in stamp["generationTool"]
    assert len(stamp["sha256"]) == 64 and stamp["package"] == "dualcrane_" + stamp["sha256"][:12]
    if _git(["rev-parse", "HEAD"], PACKAGE_DIR) is None:  # not a git checkout: the package version
        assert version == dualcrane.__version__
        return
    m = re.fullmatch(re.escape(dualcrane.__version__) + r"\+g([0-9a-f]{7,40})(\.dirty)?", version)
    assert m, version
    assert _git(["rev-parse", "--verify", "--quiet", m.group(1) + "^{commit}"], PACKAGE_DIR), version


def test_stamp_version_follows_git_and_changes_with_the_code(tmp_path):
    """Build twice from a git checkout, with a vendored file changed in between: the version
    gains .dirty, the sha256 and the package name change; a commit makes it clean again;
    outside a git checkout the version is the package's."""
    from dualcrane.fmu.build import build_fmu, package_version, read_fmu_stamp, source_version

    if shutil.which("git") is None:
        pytest.skip("git not installed")
    repo = tmp_path / "repo"
    pkg = modified_package(repo / "src", version="0.7.1")

    def git(*args):
        return subprocess.run(["git", "-c", "user.name=test", "-c", "user.email=test@example.invalid",
                               "-c", "commit.gpgsign=false", "-c", "init.defaultBranch=main", *args],
                              cwd=repo, check=True, capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    git("add", "-A")
    git("commit", "-q", "-m", "first")
    head1 = git("rev-parse", "--short", "HEAD")
    first = read_fmu_stamp(build_fmu(TOY, tmp_path / "first", package_dir=pkg))
    assert first["version"] == f"0.7.1+g{head1}" == first["xml_version"]

    cli = pkg / "cli" / "main.py"  # not vendored: the stamp does not change
    cli.write_text(cli.read_text() + "\n# an edit outside the vendored tree\n")
    assert source_version(pkg) == f"0.7.1+g{head1}"
    plant = pkg / "core" / "plant.py"  # vendored: a changed comment is a changed core
    plant.write_text(plant.read_text() + "\n# an edit of the core\n")
    second = read_fmu_stamp(build_fmu(TOY, tmp_path / "second", package_dir=pkg))
    assert second["version"] == f"0.7.1+g{head1}.dirty" != first["version"]
    assert second["sha256"] != first["sha256"] and second["package"] != first["package"]

    git("commit", "-q", "-am", "second")
    head2 = git("rev-parse", "--short", "HEAD")
    assert head2 != head1 and source_version(pkg) == f"0.7.1+g{head2}"
    (pkg / "core" / "new_module.py").write_text("X = 1\n")  # an untracked vendored file
    assert source_version(pkg) == f"0.7.1+g{head2}.dirty"

    plain = tmp_path / "plain" / "dualcrane"  # no git checkout around it
    shutil.copytree(pkg, plain)
    assert source_version(plain) == package_version(plain) == "0.7.1"


def test_vendored_package_is_the_source_with_its_name_changed(toy_fmu):
    """resources/dualcrane_<hash>/ is the vendored part of the checkout with only the NAME
    tokens `dualcrane` renamed: renamed back it hashes to the stamp's sha256, which is the
    checkout's; strings and comments keep `dualcrane`; nothing imports the plain name."""
    from dualcrane.fmu.build import (PACKAGE_DIR, _plain_references, _snapshot_sha256, _tree_files,
                                     _tree_sha256, read_fmu_stamp, rename_package)

    stamp = read_fmu_stamp(toy_fmu)
    pkg = stamp["package"]
    with zipfile.ZipFile(toy_fmu) as zf:
        names = set(zf.namelist())
        vendored = {n[len(f"resources/{pkg}/"):]: zf.read(n) for n in sorted(names)
                    if n.startswith(f"resources/{pkg}/")}
        toy = zf.read("resources/toy.py").decode()
    assert not any(n.startswith("resources/dualcrane/") for n in names)
    restored = [(rel, rename_package(data.decode(), "dualcrane", old=pkg).encode() if rel.endswith(".py") else data)
                for rel, data in sorted(vendored.items())]
    assert _snapshot_sha256(restored) == stamp["sha256"]
    assert stamp["sha256"] == _tree_sha256(PACKAGE_DIR)  # the checkout's sources (as long as nobody edits them)
    assert set(vendored) == {p.relative_to(PACKAGE_DIR).as_posix() for p in _tree_files(PACKAGE_DIR)}
    assert all(_plain_references(data.decode()) == [] for rel, data in vendored.items() if rel.endswith(".py"))
    runtime = vendored["fmu/runtime.py"].decode()
    assert f"from {pkg}.core import units as _units" in runtime
    assert "``dualcrane_<hash>.fmu.runtime``" in runtime  # docstrings untouched
    # the adapter: its imports renamed, its strings not
    assert f"from {pkg}.fmu import runtime as fmuvars" in toy and 'author = "dualcrane"' in toy
    assert _plain_references(toy) == []
    # the core and the FMU runtime, and nothing the FMU does not run
    assert {"__init__.py", "core/plant.py", "fmu/runtime.py", "fmu/interface.py"} <= set(vendored)
    assert not any(n.startswith(("cli/", "cosim/", "engine/", "experiments/")) or n == "fmu/build.py"
                   for n in vendored)
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert {"resources/toy.py", "resources/slavemodule.txt", "resources/dualcrane_version.txt",
            "binaries/linux64/ToyLag.so", "modelDescription.xml"} <= names


def test_rename_package_changes_names_only():
    from dualcrane.fmu.build import _plain_references, _renamed_module, rename_package

    src = ('"""dualcrane.core in a docstring"""\r\n'
           "import dualcrane\n"
           "import dualcrane.core.plant as plant  # dualcrane in a comment\n"
           "from dualcrane.fmu import runtime\n"
           "x = (dualcrane.__path__, 'dualcrane', dualcrane_plant, mydualcrane, f'dualcrane {dualcrane.x!r}')\n"
           "y = f\"\"\"é\n{dualcrane}\"\"\"\n")
    want = ('"""dualcrane.core in a docstring"""\r\n'
            "import dc_0\n"
            "import dc_0.core.plant as plant  # dualcrane in a comment\n"
            "from dc_0.fmu import runtime\n"
            "x = (dc_0.__path__, 'dualcrane', dualcrane_plant, mydualcrane, f'dualcrane {dc_0.x!r}')\n"
            "y = f\"\"\"é\n{dc_0}\"\"\"\n")
    assert rename_package(src, "dc_0") == want
    assert _plain_references(want) == [] and len(_plain_references(src)) == 6
    # a module name in a string is not renamed: the build refuses it instead of shipping it
    with pytest.raises(ValueError, match=r"import the host's dualcrane.*import_module\('dualcrane.core'\)"):
        _renamed_module(b"import importlib\nm = importlib.import_module('dualcrane.core')\n", "dc_0", "x.py")


def test_check_versions_compares_the_core_hash(toy_fmu, gain_fmu, gain_fmu_other_core, tmp_path):
    """Same core: accepted whatever the version strings say (a variant with its own version);
    another core: refused, naming each FMU and how to rebuild."""
    from dualcrane.fmu.build import _rewrite_zip, check_versions, read_fmu_stamp, read_fmu_version

    sha = read_fmu_stamp(toy_fmu)["sha256"]
    assert check_versions([toy_fmu, gain_fmu]) == sha
    variant = tmp_path / "ToyGainVariant.fmu"
    shutil.copyfile(gain_fmu, variant)
    with zipfile.ZipFile(variant) as zf:
        text = zf.read("resources/dualcrane_version.txt").decode()
        md = ET.fromstring(zf.read("modelDescription.xml"))
    md.set("version", "3.0+my.variant")
    _rewrite_zip(variant, {"resources/dualcrane_version.txt": text.replace(text.split()[0], "3.0+my.variant").encode(),
                           "modelDescription.xml": ET.tostring(md)})
    assert read_fmu_version(variant) == "3.0+my.variant"
    assert check_versions([toy_fmu, variant]) == sha
    assert read_fmu_version(gain_fmu_other_core).startswith("9.9.9")
    with pytest.raises(ValueError) as exc:
        check_versions([toy_fmu, gain_fmu_other_core])
    msg = str(exc.value)
    assert "FMUs built from different dualcrane sources" in msg
    assert f"ToyGainNine.fmu: {read_fmu_version(gain_fmu_other_core)} (core " in msg
    assert "`dualcrane build-fmus`" in msg and "`dualcrane build-fmus PATH/adapter.py`" in msg


def test_start_values_round_trip_exactly(gain_fmu):
    md = read_model_description(str(gain_fmu))
    k = next(v for v in md.modelVariables if v.name == "k")
    assert float(k.start) == 1.0 / 3.0  # pythonfmu alone writes 16 digits: 0.3333333333333333 != 1/3


# --------------------------------------------------------------------------------------
# units
# --------------------------------------------------------------------------------------
EXPECTED_BASE = {  # independent dimensional analysis
    "m": {"m": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2}, "s": {"s": 1}, "1": {},
}
DEG = 57.29577951308232
EXPECTED_DISPLAY = {"rad": ("deg", DEG), "rad/s": ("deg/s", DEG), "rad/s2": ("deg/s2", DEG)}


def test_unit_definitions_have_correct_base_unit_exponents():
    from dualcrane.fmu.build import unit_definitions_element

    el = ET.fromstring(ET.tostring(unit_definitions_element(EXPECTED_BASE)))
    parsed = {}
    for u in el.findall("Unit"):
        base = u.find("BaseUnit")
        parsed[u.get("name")] = ({k: int(v) for k, v in base.attrib.items()},
                                 [(d.get("name"), float(d.get("factor")), float(d.get("offset", 0)))
                                  for d in u.findall("DisplayUnit")])
    assert {k: v[0] for k, v in parsed.items()} == EXPECTED_BASE
    for unit, (dname, factor) in EXPECTED_DISPLAY.items():
        assert parsed[unit][1] == [(dname, factor, 0.0)]
    assert DEG == 180.0 / math.pi
    assert all(not parsed[u][1] for u in EXPECTED_BASE if u not in EXPECTED_DISPLAY)


def test_toy_fmu_units_and_descriptions(toy_fmu):
    md = read_model_description(str(toy_fmu))
    units = {u.name: u for u in md.unitDefinitions}
    assert set(units) == {"s", "rad", "rad/s"}
    assert units["rad"].baseUnit.rad == 1 and units["rad"].baseUnit.s == 0
    assert units["rad/s"].baseUnit.rad == 1 and units["rad/s"].baseUnit.s == -1
    assert units["s"].baseUnit.s == 1 and units["s"].baseUnit.rad == 0
    assert [(d.name, d.factor, d.offset) for d in units["rad"].displayUnits] == [("deg", DEG, 0.0)]
    assert [(d.name, d.factor) for d in units["rad/s"].displayUnits] == [("deg/s", DEG)]
    got = {v.name: (v.unit, v.displayUnit) for v in md.modelVariables}
    assert got == {"tau": ("s", None), "y0": ("rad", "deg"), "u": ("rad", "deg"), "y": ("rad", "deg"),
                   "w": ("rad/s", "deg/s"), "steps": (None, None)}
    assert all(v.description for v in md.modelVariables)
    deps = {u.variable.name: u.dependencies for u in md.outputs}
    assert deps["y"] == [] and [d.name for d in deps["w"]] == ["u"] and deps["steps"] == []
    assert [u.variable.name for u in md.initialUnknowns] == ["y", "w", "steps"]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


# --------------------------------------------------------------------------------------
# numerics, instances, state
# --------------------------------------------------------------------------------------
def test_toy_output_equals_analytic_lag(toy_fmu):
    tau, y0, u, h = 0.5, 0.2, 1.3, 0.05
    inst = Instance(toy_fmu).init(tau=tau, y0=y0, u=u)
    try:
        assert inst.get("y") == y0 and inst.get_int("steps") == 0
        for k in range(1, 41):
            inst.step((k - 1) * h, h)
            y = inst.get("y")
            assert abs(y - lag_exact(y0, u, tau, k * h)) <= 1e-12
            assert abs(inst.get("w") - (u - y) / tau) <= 1e-12
            assert inst.get_int("steps") == k
        assert abs(inst.get("y") - (1.3 - 1.1 * math.exp(-4.0))) <= 1e-12
    finally:
        inst.free()


def test_two_instances_side_by_side(toy_fmu):
    """Same unzip dir (a, b) and a separately extracted dir (c), stepped interleaved."""
    a = Instance(toy_fmu, name="a")
    b = Instance(toy_fmu, unzip_dir=a.unzip, name="b")
    c = Instance(toy_fmu, name="c")
    assert c.unzip != a.unzip
    try:
        a.init(tau=0.5, u=1.0)
        b.init(tau=2.0, u=1.0)
        c.init(tau=0.5, u=1.0)
        h = 0.1
        for k in range(1, 21):
            for inst in (a, b, c):
                inst.step((k - 1) * h, h)
            ya, yb, yc = a.get("y"), b.get("y"), c.get("y")
            assert abs(ya - lag_exact(0.0, 1.0, 0.5, k * h)) <= 1e-12
            assert abs(yb - lag_exact(0.0, 1.0, 2.0, k * h)) <= 1e-12
            assert ya == yc and ya != yb
        assert a.get_int("steps") == b.get_int("steps") == c.get_int("steps") == 20
    finally:
        for inst in (a, b, c):
            inst.free()


def test_fmu_state_restore_is_bit_identical(toy_fmu):
    inst = Instance(toy_fmu).init(tau=0.7, y0=-0.3, u=0.9)
    other = Instance(toy_fmu, unzip_dir=inst.unzip, name="other").init(tau=0.7, y0=5.0, u=0.0)
    h = 0.05

    def run(i, k0, n, u_of_k):
        out = []
        for k in range(k0, k0 + n):
            i.set("u", u_of_k(k))
            i.step(k * h, h)
            out.append((i.get("y"), i.get("w"), i.get_int("steps")))
        return out

    def u_of_k(k):
        return 0.9 + 0.4 * math.sin(0.3 * k)

    try:
        run(inst, 0, 5, u_of_k)
        state = inst.fmu.getFMUstate()
        first = run(inst, 5, 7, u_of_k)
        inst.fmu.setFMUstate(state)
        second = run(inst, 5, 7, u_of_k)
        inst.fmu.setFMUstate(state)  # restoring the same state twice must work (deep copy)
        third = run(inst, 5, 7, u_of_k)
        assert first == second == third  # bit for bit
        assert first[0][2] == 6 and first[-1][2] == 12

        blob = inst.fmu.serializeFMUstate(state)
        state2 = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(state2)  # another instance takes over the saved state
        assert run(other, 5, 7, u_of_k) == first
        other.fmu.freeFMUstate(state2)
        inst.fmu.freeFMUstate(state)
    finally:
        inst.free()
        other.free()


def test_fmpy_simulate_fmu(toy_fmu):
    from fmpy import simulate_fmu

    res = simulate_fmu(str(toy_fmu), start_values={"tau": 0.25, "u": 2.0}, stop_time=1.0,
                       step_size=0.01, output_interval=0.01, output=["y"])
    assert len(res) == 101
    assert max(abs(y - lag_exact(0.0, 2.0, 0.25, t)) for t, y in zip(res["time"], res["y"])) <= 1e-12


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
def test_bad_parameter_fails_initialization_naming_tau_and_time(toy_fmu):
    """Every bad value in one process (5 rounds; pythonfmu's binary segfaulted by the third
    failed instance without fmuvars.fail's keep-alive): fmi2Error and ONE error message
    (the wrapper does not repeat the exception that fmuvars.fail has logged)."""
    proc = run_py("""
        import gc
        fmu = sys.argv[1]
        unzip = H.extract(fmu)
        out = []
        for rnd in range(5):
            for name, value in (("tau", -1.0), ("tau", 0.0), ("tau", float("nan")), ("y0", float("inf"))):
                inst = H.Instance(fmu, unzip_dir=unzip, name=f"bad{rnd}")
                inst.fmu.setupExperiment(startTime=1.5)
                inst.fmu.enterInitializationMode()
                inst.set(name, value)
                try:
                    inst.fmu.exitInitializationMode()
                    status = 0
                except H.FMICallException as e:
                    status = e.status
                inst.fmu.freeInstance()
                gc.collect()
                out.append([name, repr(value), status, inst.logs])
        print(json.dumps(out))
    """, toy_fmu)
    results = last_json(proc)
    assert len(results) == 20
    for name, value, status, logs in results:
        assert status == ERROR  # own wrapper: Python exception -> fmi2Error (pythonfmu 0.7.0: fmi2Fatal)
        errors = [m for s, c, m in logs if s == ERROR]
        assert len(errors) == 1, logs
        assert f"parameter '{name}' = {value}" in errors[0]
        assert "at t=1.5" in errors[0]
        assert [c for s, c, m in logs if s == ERROR] == ["logStatusError"]


def test_nonfinite_input_fails_the_step_and_instance_recovers(toy_fmu):
    """NaN input -> fmi2Error naming the input and the time; a step the toy refuses
    (h > 10 tau) -> fmi2Discard; after both, restoring a saved state continues exactly."""
    inst = Instance(toy_fmu).init(tau=1.0, u=1.0)
    try:
        inst.step(0.0, 0.1)
        state = inst.fmu.getFMUstate()
        inst.set("u", float("nan"))
        with pytest.raises(FMICallException) as exc:
            inst.step(0.1, 0.1)
        assert exc.value.status == ERROR
        msgs = [m for s, c, m in inst.logs if s == ERROR]
        assert len(msgs) == 1 and "input(s) not finite: u=nan" in msgs[0] and "at t=0.1:" in msgs[0]
        inst.fmu.setFMUstate(state)
        with pytest.raises(FMICallException) as exc:
            inst.step(0.1, 100.0)
        assert exc.value.status == DISCARD
        assert "retry with a smaller step" in [m for s, c, m in inst.logs if s == DISCARD][-1]
        inst.step(0.1, 0.1)
        assert abs(inst.get("y") - lag_exact(0.0, 1.0, 1.0, 0.2)) <= 1e-12
        inst.fmu.freeFMUstate(state)
    finally:
        inst.free()


# --------------------------------------------------------------------------------------
# vendoring and several FMUs in one process
# --------------------------------------------------------------------------------------
def test_fmu_runs_on_its_vendored_dualcrane(toy_fmu):
    """Fresh isolated interpreter (-I: no PYTHONPATH, no cwd): the FMU imports its own copy
    under its build-unique name and nothing named plain `dualcrane`, whether or not some
    dualcrane is installed."""
    from dualcrane.fmu.build import read_fmu_stamp

    proc = run_py("""
        assert not any(m.startswith("dualcrane") for m in sys.modules)
        inst = H.Instance(sys.argv[1]).init(tau=0.5, u=1.0)
        inst.step(0.0, 0.5)
        tops = sorted({m.split(".")[0] for m in sys.modules if m.startswith("dualcrane")})
        toy = sys.modules["toy"]
        print(json.dumps([inst.unzip, tops, sys.modules[tops[0]].__file__, toy.fmuvars.__name__,
                          inst.get("y"), toy.__file__]))
        inst.free()
    """, toy_fmu, isolated=True)
    unzip, tops, pkg_file, runtime_name, y, toy_file = last_json(proc)
    pkg = read_fmu_stamp(toy_fmu)["package"]
    res = Path(unzip).resolve() / "resources"
    assert tops == [pkg] and runtime_name == f"{pkg}.fmu.runtime"
    assert Path(pkg_file).resolve() == res / pkg / "__init__.py"
    assert Path(toy_file).resolve() == res / "toy.py"
    assert abs(y - lag_exact(0.0, 1.0, 0.5, 0.5)) <= 1e-12


def test_two_fmus_of_one_build_share_its_vendored_copy(toy_fmu, gain_fmu):
    """Same sources, same package name: one copy in sys.modules; when the directory it was
    imported from goes away (fmpy.simulate_fmu deletes its unzip dir), a later lazy import
    resolves in the copy of the instance still alive (fmuvars.use_vendored)."""
    from dualcrane.fmu.build import read_fmu_stamp

    pkg = read_fmu_stamp(toy_fmu)["package"]
    assert read_fmu_stamp(gain_fmu)["package"] == pkg
    proc = run_py("""
        import shutil
        pkg = sys.argv[3]
        lag = H.Instance(sys.argv[1], name="lag").init(tau=0.5, u=1.0)
        gain = H.Instance(sys.argv[2], name="gain").init(u=3.0)
        top = sys.modules[pkg]
        paths = list(top.__path__)
        for k in range(4):
            lag.step(0.1 * k, 0.1); gain.step(0.1 * k, 0.1)
        y_lag, y_gain = lag.get("y"), gain.get("y")
        # the copy that was imported first goes away (fmpy.simulate_fmu deletes its unzip dir)
        lag.free(); shutil.rmtree(lag.unzip)
        import importlib
        late = importlib.import_module(pkg + ".fmu.interface")  # a submodule nobody imported yet
        gain.set("u", 6.0); gain.step(0.4, 0.1)
        print(json.dumps([lag.unzip, gain.unzip, top.__file__, paths, late.__file__,
                          y_lag, y_gain, gain.get("y"), sorted(m for m in sys.modules if m.startswith("dualcrane"))[:1]]))
        gain.free()
    """, toy_fmu, gain_fmu, pkg, isolated=True)
    lag_dir, gain_dir, pkg_file, paths, late_file, y_lag, y_gain, y_gain2, first = last_json(proc)
    lag_pkg = str(Path(lag_dir).resolve() / "resources" / pkg)
    gain_pkg = str(Path(gain_dir).resolve() / "resources" / pkg)
    assert str(Path(pkg_file).resolve().parent) == lag_pkg  # first FMU's copy is shared
    # the latest instance's copy first (fmuvars.use_vendored): lazy imports and package data
    # resolve in a directory that exists as long as that instance lives
    assert [str(Path(p).resolve()) for p in paths] == [gain_pkg, lag_pkg]
    assert str(Path(late_file).resolve().parent.parent) == gain_pkg
    assert first == [pkg]  # the plain name is never imported
    assert abs(y_lag - lag_exact(0.0, 1.0, 0.5, 0.4)) <= 1e-12
    assert y_gain == 3.0 * (1.0 / 3.0) and y_gain2 == 6.0 * (1.0 / 3.0)


def test_fmus_of_different_builds_run_side_by_side_each_on_its_own_core(toy_fmu, gain_fmu, gain_fmu_other_core):
    """In a host that has imported (and changed) its own dualcrane: the gain FMU of the
    checkout's build multiplies by 1, the one whose vendored core sets TEST_GAIN = 2 by 2,
    the host's TEST_GAIN = 100 reaches neither, and the lag FMU is unaffected."""
    from dualcrane.fmu.build import read_fmu_stamp

    mine, other = read_fmu_stamp(gain_fmu)["package"], read_fmu_stamp(gain_fmu_other_core)["package"]
    assert mine != other
    proc = run_py("""
        import dualcrane.core.units as host_units
        host_units.TEST_GAIN = 100.0   # the host's core, changed in this process
        lag = H.Instance(sys.argv[1], name="lag").init(tau=0.5, u=1.0)
        gain = H.Instance(sys.argv[2], name="gain").init(u=3.0)
        nine = H.Instance(sys.argv[3], name="nine").init(u=3.0)
        ys = []
        for k in range(3):
            gain.set("u", 3.0 + k); nine.set("u", 3.0 + k)
            for inst in (lag, gain, nine):
                inst.step(0.1 * k, 0.1)
            ys.append([lag.get("y"), gain.get("y"), nine.get("y")])
        units = [sys.modules[m].core_units.__name__ for m in ("toy_gain", "toy_gain_nine")]
        tops = sorted({m.split(".")[0] for m in sys.modules if m.startswith("dualcrane")})
        print(json.dumps([ys, units, tops, nine.md.version, host_units.TEST_GAIN]))
        for inst in (lag, gain, nine):
            inst.free()
    """, toy_fmu, gain_fmu, gain_fmu_other_core)
    ys, units, tops, nine_version, host_gain = last_json(proc)
    for k, (y_lag, y_gain, y_nine) in enumerate(ys):
        assert abs(y_lag - lag_exact(0.0, 1.0, 0.5, 0.1 * (k + 1))) <= 1e-12
        assert y_gain == (3.0 + k) * (1.0 / 3.0) and y_nine == 2.0 * y_gain, ys
    assert units == [f"{mine}.core.units", f"{other}.core.units"]
    assert tops == sorted(["dualcrane", mine, other]) and host_gain == 100.0
    assert nine_version.startswith("9.9.9")


def _pre_rename_copy(fmu, dest):
    """``fmu`` as dualcrane.fmu.build wrote FMUs before the vendored copy was renamed:
    resources/dualcrane/, adapter importing `dualcrane`, stamp without package line."""
    from dualcrane.fmu.build import _rewrite_zip, read_fmu_stamp, rename_package

    pkg = read_fmu_stamp(fmu)["package"]
    shutil.copyfile(fmu, dest)
    with zipfile.ZipFile(dest) as zf:
        entries = {n: zf.read(n) for n in zf.namelist()}
    old = {}
    for name, data in entries.items():
        if name.startswith(f"resources/{pkg}/"):
            name = "resources/dualcrane/" + name[len(f"resources/{pkg}/"):]
        if name.endswith(".py") and not name.startswith("resources/pythonfmu/"):
            data = rename_package(data.decode(), "dualcrane", old=pkg).encode()
        if name == "resources/dualcrane_version.txt":
            data = b"\n".join(ln for ln in data.splitlines() if not ln.startswith(b"package:")) + b"\n"
        old[name] = data
    with zipfile.ZipFile(dest, "w") as zf:
        for name, data in old.items():
            zf.writestr(name, data)
    return dest


def test_an_fmu_that_would_run_the_hosts_code_is_refused(toy_fmu, gain_fmu, tmp_path):
    """What is still refused: an FMU of the old layout (vendored as plain `dualcrane`) in a
    host that has its own dualcrane would run the host's code; fmi2Instantiate fails with
    the reason and how to rebuild, and the process's other FMUs are unaffected."""
    old = _pre_rename_copy(toy_fmu, tmp_path / "ToyLag.fmu")
    proc = run_py("""
        import dualcrane
        gain = H.Instance(sys.argv[1], name="gain").init(u=1.5)
        logs, err = [], None
        try:
            H.Instance(sys.argv[2], name="old", logs=logs)
        except Exception as e:
            err = str(e)
        gain.step(0.0, 0.5)
        print(json.dumps([err, logs, gain.get("y")]))
        gain.free()
    """, gain_fmu, old)
    err, logs, y = last_json(proc)
    assert err == "Failed to instantiate model"
    fatal = [m for s, c, m in logs if s == FATAL]
    assert len(fatal) == 1, logs
    assert "not the code its FMU ships" in fatal[0] and "built before dualcrane.fmu.build renamed" in fatal[0]
    assert "`dualcrane build-fmus`" in fatal[0] and "`dualcrane build-fmus PATH/adapter.py`" in fatal[0]
    assert y == 1.5 * (1.0 / 3.0)


# --------------------------------------------------------------------------------------
# build_all and adapter discovery
# --------------------------------------------------------------------------------------
def test_build_all_skips_underscore_folders_and_adds_helper_files(tmp_path):
    from dualcrane.fmu.build import build_all, discover_adapters

    fmus = tmp_path / "fmus"
    (fmus / "_hidden").mkdir(parents=True)
    (fmus / "_hidden" / "hidden_gain.py").write_text(GAIN_SRC.format(cls="HiddenGain"))
    (fmus / "gain").mkdir()
    (fmus / "gain" / "ba_gain.py").write_text(GAIN_SRC.format(cls="BaGain"))
    (fmus / "gain" / "table.csv").write_text("t,y\n0,1\n")
    assert discover_adapters(fmus) == [fmus / "gain" / "ba_gain.py"]
    built = build_all(tmp_path / "out", fmus_dir=fmus)
    assert [p.name for p in built] == ["BaGain.fmu"]
    with zipfile.ZipFile(built[0]) as zf:
        assert zf.read("resources/table.csv") == b"t,y\n0,1\n"


def test_adapter_module_names_must_be_unique_and_not_shadow_modules(tmp_path):
    from dualcrane.fmu.build import build_fmu, discover_adapters

    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "adapter.py").write_text(GAIN_SRC.format(cls=f"Gain{sub.upper()}"))
    with pytest.raises(ValueError, match="duplicate adapter module name 'adapter'"):
        discover_adapters(tmp_path)
    (tmp_path / "json.py").write_text(GAIN_SRC.format(cls="JsonGain"))
    with pytest.raises(ValueError, match="clash"):
        build_fmu(tmp_path / "json.py", tmp_path / "out")


def test_register_rejects_missing_unit_or_description():
    pythonfmu = pytest.importorskip("pythonfmu")
    from dualcrane.fmu import runtime as fmuvars

    class M(pythonfmu.Fmi2Slave):
        def do_step(self, t, h):
            return True

    m = M(instance_name="m")
    with pytest.raises(ValueError, match="unit 'furlong'"):
        fmuvars.register(m, "x", "output", "continuous", "furlong", "length")
    with pytest.raises(ValueError, match="description"):
        fmuvars.register(m, "x", "output", "continuous", "m", "")
    with pytest.raises(ValueError, match="illegal causality/variability"):
        fmuvars.register(m, "p", "parameter", "continuous", "m", "a parameter")
    fmuvars.register(m, "a", "output", "continuous", "rad", "angle")
    assert fmuvars.metadata(m)["variables"][0]["display_unit"] == "deg"


# --------------------------------------------------------------------------------------
# non-Python hosts (prototype)
# --------------------------------------------------------------------------------------
def test_add_libpython_needed(tmp_path):
    """The patchelf prototype for pythonfmu's binary (wrapper="pythonfmu"; our own wrapper
    is linked against libpython already)."""
    from dualcrane.fmu.build import add_libpython_needed, build_fmu, find_libpython, find_patchelf

    patchelf = find_patchelf()
    if not patchelf:
        pytest.skip("patchelf not installed (pip install patchelf)")
    try:
        libpython = find_libpython()
    except (RuntimeError, FileNotFoundError) as e:
        pytest.skip(str(e))
    toy_fmu = build_fmu(TOY, tmp_path / "pythonfmu", wrapper="pythonfmu")
    with zipfile.ZipFile(toy_fmu) as zf:
        assert "resources/python_env.txt" not in zf.namelist()
        so = tmp_path / "orig.so"
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    assert libpython.name not in subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True,
                                                text=True, check=True).stdout.split()
    patched = add_libpython_needed(toy_fmu, out_path=tmp_path / "ToyLag.fmu")
    with zipfile.ZipFile(patched) as zf:
        so = tmp_path / "ToyLag.so"
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    needed = subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True, text=True,
                            check=True).stdout.split()
    rpath = subprocess.run([patchelf, "--print-rpath", str(so)], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert libpython.name in needed and rpath == str(libpython.parent)
    add_libpython_needed(patched)  # idempotent
    with zipfile.ZipFile(patched) as zf:
        so.write_bytes(zf.read("binaries/linux64/ToyLag.so"))
    needed2 = subprocess.run([patchelf, "--print-needed", str(so)], capture_output=True, text=True,
                             check=True).stdout.split()
    assert needed2.count(libpython.name) == 1
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(patched)) == []
    proc = run_py("""
        inst = H.Instance(sys.argv[1]).init(tau=0.5, u=1.0); inst.step(0.0, 0.5)
        print(json.dumps(inst.get("y"))); inst.free()
    """, patched, isolated=True)
    assert abs(last_json(proc) - lag_exact(0.0, 1.0, 0.5, 0.5)) <= 1e-12


def test_log_messages_are_printf_safe():
    from dualcrane.fmu import runtime as fmuvars

    class Fake:
        instance_name = "fake"
        log_queue = []

        def log(self, msg, status, category):
            self.log_queue.append((msg, int(status), category))

    f = Fake()
    assert fmuvars.discard(f, "u = 50% of %s", time=0.25) is False
    assert f.log_queue == [("fake (Fake) at t=0.25: u = 50%% of %%s", DISCARD, "logStatusDiscard")]
    with pytest.raises(fmuvars.FmuError, match="at initialization: bad"):
        fmuvars.fail(f, "bad")
    assert f.log_queue[-1][1:] == (ERROR, "logStatusError")
