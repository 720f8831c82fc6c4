"""The native (C99) flavour of the six FMUs (issue 11): built once per session with
dualcrane.fmu.native (zig cc), checked against the FMI standard, against their binaries'
headers and against their Python twins (the pythonfmu flavour of the same model, built
from this checkout).

What "agree" means here (the tolerances, each near what was measured):

* twins (one FMU alone, same inputs): per output and step, |native - python| <= 1e-12 x
  the output's peak |python| over the run.  The pointwise relative difference of a value
  that is round-off around 0 (a settled acceleration) says nothing, so the peak is the
  scale.  NaN must meet NaN.  One kind of output cannot meet this by construction and has
  its own bound: DualCranePlant.residual1/2, the cable-length constraint residuals
  |P4/6| - Lh after the projection, are round-off themselves (~1e-15 m after a step), so
  they are compared to 1e-12 x the cable length they constrain
  (native_helpers.ROUNDOFF_OUTPUTS).  (IKController.cond, a singular-value ratio, once
  differed by ~eps x cond relative between numpy's LAPACK SVD and the native Jacobi SVD;
  since core/linalg computes it in the native operation order it is held to 1e-12 too.)
* the C host and fmpy on the same native FMU: 1e-12 as above (the same binary: measured 0).
* whole systems (our master, every recorded column): |native - python| <= 1e-9 x the
  column's peak + 1e-12, as tests/interop: the payload accelerations take g as their
  scale, the cable residuals the cable length (native_helpers.SYSTEM_SCALE_FROM).
* libcosim and our Jacobi master on the same native FMUs: the same rule (libcosim's
  nanosecond time grid is one ulp off t0 + k h at some steps, see tests/interop/conftest.py).

The native build (tests/fmu/native_helpers.build_native) is done for linux64 only in the
fixture the running tests use; the binary checks build all three targets once, in their
own fixture.  A model folder without C sources skips its tests (fails with CI=true, the
prerequisite rule of tests/conftest.py); a model with sources that does not build fails.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

import dualcrane  # noqa: F401 -- the host copy first, before any Python-flavour FMU is loaded

import native_helpers as H
from native_helpers import MODELS

TWIN_RTOL = 1e-12
HOST_RTOL = 1e-12
SYSTEM_RTOL = 1e-9
LIBCOSIM_RTOL = 1e-9

#: the shipped parameter sets each model's twin test runs in the default run (the slow
#: test runs every shipped set): operating points of Table 4 (Run37, Run08A: actuator
#: bandwidth 10 rad/s, other weights), Table 2 (open loop, rho +-10 deg), the sea state
#: and the 1/32 lab model (h = 1.77 ms, Froude scale, hexapod legs)
TWIN_SETS = {
    "LuffActuator": ["Run37", "Run08A", "Lab_combined"],
    "HoistActuator": ["Run37", "Run08A", "Lab_combined"],
    "HoldController": ["Run37", "Lab_combined"],
    "DualCranePlant": ["Run37", "Table2_T8.05_rho-10", "Lab_combined"],
    "IKController": ["Run37", "Run08A", "Sea_JONSWAP_Hs2_Tp10", "Lab_combined"],
    "ShipMotion": ["Run37", "Table2_T8.75_rho10", "Sea_JONSWAP_Hs2_Tp10", "Lab_combined"],
}
TWIN_STEPS = 200
TWIN_STEPS_SLOW = 1000

#: measured agreement, printed at the end of the module (the report's numbers)
MEASURED: list[str] = []


def _prerequisite(mid):
    return pytest.mark.prerequisite(f"the native model {mid} (C sources in fmus/{MODELS[mid]})",
                                    H.missing_sources(mid), f"write the C model in fmus/{MODELS[mid]}")


def model_params(mids=MODELS):
    return [pytest.param(m, id=m, marks=_prerequisite(m)) for m in mids]


def _system_models(system: str) -> list[str]:
    text = (H.SYSTEMS / system / "SystemStructure.ssd").read_text(encoding="utf-8")
    return sorted(set(re.findall(r'source="resources/(\w+)\.fmu"', text)))


def _system_prerequisite(mids):
    missing = [f"{m} ({H.missing_sources(m)})" for m in mids if H.missing_sources(m)]
    return pytest.mark.prerequisite(f"the native models {', '.join(mids)}",
                                    "; ".join(missing) if missing else None,
                                    "write the missing C models (fmus/<name>/native)")


# ======================================================================================
# fixtures
# ======================================================================================
class _Summary:
    """Prints MEASURED in pytest's terminal summary (a plugin registered by _report)."""

    def pytest_terminal_summary(self, terminalreporter):
        if MEASURED:
            terminalreporter.write_sep("-", "native FMUs: measured agreement (tests/fmu/test_native.py)")
            for line in MEASURED:
                terminalreporter.write_line(line)


@pytest.fixture(scope="module", autouse=True)
def _report(request):
    pm = request.config.pluginmanager
    if not pm.has_plugin("dualcrane-native-summary"):
        pm.register(_Summary(), "dualcrane-native-summary")
    yield
    H.FMUFile.cleanup()


@pytest.fixture(scope="session")
def native_fmus(fmus, tmp_path_factory):
    """{modelIdentifier: native FMU (linux64) | build error text} of every model with C sources."""
    return H.build_native(fmus, tmp_path_factory.mktemp("native_fmus"), ["linux64"])


@pytest.fixture(scope="session")
def native_fmus_all_targets(fmus, tmp_path_factory):
    """The same for linux64, win64 and darwin64 (one FMU with the three binaries)."""
    return H.build_native(fmus, tmp_path_factory.mktemp("native_fmus_all"), ["linux64", "win64", "darwin64"])


def built(builds: dict, mid: str) -> Path:
    r = builds.get(mid)
    if r is None:
        pytest.fail(f"no native {mid} was built: {H.missing_sources(mid)}", pytrace=False)
    if isinstance(r, str):
        pytest.fail(f"the native {mid} does not build: {r}", pytrace=False)
    return r


@pytest.fixture(scope="session")
def native_dir(native_fmus):
    paths = [p for p in native_fmus.values() if isinstance(p, Path)]
    return paths[0].parent if paths else None


def seed_of(*parts) -> int:
    return zlib.crc32("/".join(map(str, parts)).encode())


# ======================================================================================
# agreement of two runs
# ======================================================================================
def twin_failures(mid: str, a: H.Run, b: H.Run, scales=None) -> tuple[list[str], float]:
    """(what exceeds the twin tolerance, the worst relative difference)."""
    fails = []
    if a.error != b.error:
        fails.append(f"the runs end differently: native {a.error}, python {b.error}")
    if len(a.rows) != len(b.rows) or a.labels != b.labels[:len(a.labels)]:
        fails.append(f"{len(a.rows)} native rows, {len(b.rows)} python rows")
    worst = 0.0
    for name, (err, scale, where) in H.compare_runs(a, b, scales).items():
        worst = max(worst, err)
        if not err <= TWIN_RTOL:
            fails.append(f"{name}: max |native - python| = {err:.3g} x its peak {scale:.4g} (at {where})")
    return fails, worst


def twin_check(mid, label, a, b, scales=None):
    fails, worst = twin_failures(mid, a, b, scales)
    MEASURED.append(f"twin {mid:15s} {label:34s} worst {worst:.2e} of the peak"
                    + (f"  FAILS: {fails[0]}" if fails else ""))
    assert not fails, f"{mid} {label}: native and Python twin differ:\n  " + "\n  ".join(fails[:12])


# ======================================================================================
# 1. fmpy: validate, simulate alone
# ======================================================================================
@pytest.mark.parametrize("mid", model_params())
def test_fmpy_validate_is_clean(mid, native_fmus):
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(built(native_fmus, mid)))
    assert problems == [], problems


@pytest.mark.parametrize("mid", model_params())
def test_fmpy_simulate_fmu_runs_it_alone_like_the_python_twin(mid, native_fmus, fmus):
    """fmpy.simulate_fmu on each native FMU alone (Run37 parameters as start values, the
    seeded inputs of the twin test as its input signal, 2 s at 0.01 s), the same on the
    Python twin: every output within the twin tolerance."""
    import fmpy
    case = H.make_case(mid, "Run37", 200, seed_of("simulate", mid), vary_h=False)
    f = H.FMUFile.get(built(native_fmus, mid))
    names = [n for n in case.inputs if n in f.vars]
    signal = None
    if names:
        signal = np.zeros(case.steps + 1, dtype=[("time", float)] + [(n, float) for n in names])
        signal["time"] = case.times
        for n in names:
            signal[n] = np.append(case.inputs[n], case.inputs[n][-1])
    runs = {}
    for flavour, path in (("native", f.path), ("python", fmus[mid])):
        runs[flavour] = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", start_values=dict(case.params),
                                          input=signal, stop_time=float(case.times[-1]), output_interval=0.01,
                                          output=f.outputs)
    a, b = runs["native"], runs["python"]
    assert len(a) == len(b) == case.steps + 1
    np.testing.assert_array_equal(a["time"], b["time"])
    ra = H.Run(f.outputs, np.array([list(r)[1:] for r in a], dtype=float), [f"t={t:g}" for t in a["time"]])
    rb = H.Run(f.outputs, np.array([list(r)[1:] for r in b], dtype=float), [f"t={t:g}" for t in b["time"]])
    assert np.isfinite(ra.rows).any()
    twin_check(mid, "fmpy.simulate_fmu, Run37, 2 s", ra, rb, case.scales)


# ======================================================================================
# 2. binaries of every platform
# ======================================================================================
ALLOWED_DLL = re.compile(r"^(KERNEL32\.dll|msvcrt\.dll|ucrtbase\.dll|api-ms-win-crt-[a-z]+-l1-1-0\.dll)$", re.I)
LINUX_LIBS = {"libc.so.6", "libm.so.6"}
NEWEST_GLIBC = (2, 17)


@pytest.mark.parametrize("mid", model_params())
def test_fmu_holds_a_binary_per_platform_and_nothing_else(mid, native_fmus_all_targets):
    fmu = built(native_fmus_all_targets, mid)
    with zipfile.ZipFile(fmu) as z:
        names = sorted(z.namelist())
    assert names == sorted(["modelDescription.xml"] + [f"binaries/{p}/{mid}.{ext}" for p, ext in H.PLATFORMS.items()])


@pytest.mark.parametrize("mid", model_params())
def test_linux64_binary(mid, native_fmus_all_targets):
    name, data = H.fmu_binary(built(native_fmus_all_targets, mid), "linux64")
    info = H.elf_info(data)
    assert (info["type"], info["machine"]) == (3, 62), "not an x86-64 shared object"
    extra = sorted(set(info["exports"]) ^ set(H.FMI2_FUNCTIONS))
    assert sorted(info["exports"]) == H.FMI2_FUNCTIONS, f"exports differ from the 34 fmi2 functions by {extra}"
    assert set(info["needed"]) <= LINUX_LIBS, f"NEEDED {info['needed']}"
    assert info["rpath"] == []
    assert set(info["verneed"]) <= LINUX_LIBS, info["verneed"]
    versions = H.glibc_versions(info)
    assert versions, "no GLIBC symbol versions at all: not linked against glibc?"
    newest = max(versions, key=H._version_tuple)
    assert H._version_tuple(newest) <= NEWEST_GLIBC, f"{name} needs {newest} (allowed: glibc 2.17)"
    MEASURED.append(f"binary {mid:15s} linux64: NEEDED {sorted(info['needed'])}, newest {newest}, "
                    f"{len(info['imports'])} imported symbols")


@pytest.mark.parametrize("mid", model_params())
def test_win64_binary(mid, native_fmus_all_targets):
    name, data = H.fmu_binary(built(native_fmus_all_targets, mid), "win64")
    info = H.pe_info(data)
    assert info["machine"] == 0x8664 and info["dll"], "not an x64 DLL"
    extra = sorted(set(info["exports"]) ^ set(H.FMI2_FUNCTIONS))
    assert sorted(info["exports"]) == H.FMI2_FUNCTIONS, f"exports differ from the 34 fmi2 functions by {extra}"
    bad = [d for d in info["imports"] if not ALLOWED_DLL.match(d)]
    assert not bad, f"{name} imports {bad} (allowed: KERNEL32, the UCRT api-ms-win-crt-*, msvcrt)"
    assert info["delay_imports"] == []
    assert any(d.upper() == "KERNEL32.DLL" for d in info["imports"])


#: the linker's own data symbols at the Mach-O header's address, which zig's linker exports
#: from every dylib (not functions of the FMU)
MACHO_LINKER_SYMBOLS = {"__mh_dylib_header", "___dso_handle"}


@pytest.mark.parametrize("mid", model_params())
def test_darwin64_binary_is_universal(mid, native_fmus_all_targets):
    name, data = H.fmu_binary(built(native_fmus_all_targets, mid), "darwin64")
    info = H.macho_info(data)
    assert info["universal"], "a thin Mach-O, not a universal binary"
    assert sorted(s["arch"] for s in info["slices"]) == ["arm64", "x86_64"]
    for s in info["slices"]:
        assert s["filetype"] == 6, f"{s['arch']}: not MH_DYLIB"
        assert s["dylibs"] == [("load", "/usr/lib/libSystem.B.dylib")], f"{s['arch']} links {s['dylibs']}"
        assert s["rpaths"] == []
        exports = s["exports_trie"] if s["exports_trie"] is not None else s["exports_symtab"]
        functions = sorted(e[1:] for e in exports if e not in MACHO_LINKER_SYMBOLS)
        assert functions == H.FMI2_FUNCTIONS, (s["arch"], sorted(set(functions) ^ set(H.FMI2_FUNCTIONS)))
    arm = next(s for s in info["slices"] if s["arch"] == "arm64")
    assert arm["code_signature"], "the arm64 slice has no code signature (macOS refuses to load it)"


def _tool(*names):
    return next((shutil.which(n) for n in names if shutil.which(n)), None)


def _run(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("platform", ["linux64", "win64", "darwin64"])
def test_header_parser_agrees_with_binutils(platform, native_fmus_all_targets, tmp_path):
    """The header readers above against readelf/objdump/llvm-objdump where the machine
    has them (so the binary checks do not pass by reading nothing)."""
    tools = {"linux64": ("readelf", "nm"), "win64": ("objdump", "x86_64-w64-mingw32-objdump", "llvm-objdump"),
             "darwin64": ("llvm-objdump", "llvm-objdump-18", "llvm-objdump-17")}[platform]
    if not _tool(*tools):
        pytest.skip(f"none of {tools} on this machine (a cross-check of the header parser only)")
    fmu = next((p for p in native_fmus_all_targets.values() if isinstance(p, Path)), None)
    if fmu is None:
        pytest.fail("no native FMU built")
    name, data = H.fmu_binary(fmu, platform)
    f = tmp_path / Path(name).name
    f.write_bytes(data)
    if platform == "linux64":
        info = H.elf_info(data)
        needed = re.findall(r"\(NEEDED\).*\[(.+)\]", _run(_tool("readelf"), "-d", str(f)))
        assert needed == info["needed"]
        if _tool("nm"):
            syms = _run(_tool("nm"), "-D", "--defined-only", str(f))
            assert sorted(ln.split()[-1] for ln in syms.splitlines() if ln.split()[1:2] in (["T"], ["W"])) \
                == sorted(info["exports"])
        vers = set(re.findall(r"\(?(GLIBC_[0-9.]+)\)?", _run(_tool("readelf"), "-V", str(f))))
        assert vers == set(H.glibc_versions(info))
    elif platform == "win64":
        info = H.pe_info(data)
        p = _run(_tool(*tools), "-p", str(f))
        assert sorted(re.findall(r"DLL Name: (\S+)", p)) == sorted(info["imports"])
        part = p.split("[Ordinal/Name Pointer] Table")[-1].split("The Function Table")[0]
        assert sorted(re.findall(r"\[\s*\d+\]\s+(\w+)", part)) == sorted(info["exports"])
    else:
        info = H.macho_info(data)
        for s in info["slices"]:
            lc = _run(_tool(*tools), "--macho", "--private-headers", f"--arch={s['arch']}", str(f))
            libs = re.findall(r"cmd LC_LOAD_DYLIB\s+cmdsize \d+\s+name (\S+)", lc)
            assert [("load", x) for x in libs] == s["dylibs"]
            assert ("LC_CODE_SIGNATURE" in lc) == s["code_signature"]


# ======================================================================================
# 3. modelDescription: the Python flavour's
# ======================================================================================
#: what may differ: who generated it, when, its GUID, and the co-simulation capability flags
OWN_ROOT_ATTRIBUTES = {"guid", "generationTool", "generationDateAndTime"}
NATIVE_FLAGS = {"needsExecutionTool": "false", "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
                "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
                "canHandleVariableCommunicationStepSize": "true"}


def _canonical(xml: bytes) -> list:
    root = ET.fromstring(xml)
    out = []

    def walk(el, path):
        attrs = dict(el.attrib)
        if el is root:
            attrs = {k: v for k, v in attrs.items() if k not in OWN_ROOT_ATTRIBUTES}
        if el.tag == "CoSimulation":
            attrs = {"modelIdentifier": attrs.get("modelIdentifier")}
        if el.tag == "ScalarVariable":
            path = f"{path}/ScalarVariable[{attrs.get('name')}]"
        else:
            path = f"{path}/{el.tag}"
        out.append((path, tuple(sorted(attrs.items())), (el.text or "").strip()))
        for child in el:
            walk(child, path)

    walk(root, "")
    return out


@pytest.mark.parametrize("mid", model_params())
def test_model_description_is_the_python_flavours(mid, native_fmus, fmus):
    with zipfile.ZipFile(built(native_fmus, mid)) as z:
        nat = z.read("modelDescription.xml")
    with zipfile.ZipFile(fmus[mid]) as z:
        py = z.read("modelDescription.xml")
    a, b = _canonical(nat), _canonical(py)
    diff = [f"native {x}\n    python {y}" for x, y in zip(a, b) if x != y]
    assert len(a) == len(b) and not diff, (f"{len(a)} vs {len(b)} elements; first differences:\n  "
                                           + "\n  ".join(diff[:8]))
    cs = ET.fromstring(nat).find("CoSimulation").attrib
    assert {k: cs.get(k) for k in NATIVE_FLAGS} == NATIVE_FLAGS
    root = ET.fromstring(nat)
    assert root.get("generationTool") == "dualcrane native"
    assert root.get("guid") != ET.fromstring(py).get("guid")
    from fmpy import read_model_description  # the same variables as fmpy reads them
    mn, mp = read_model_description(str(built(native_fmus, mid))), read_model_description(str(fmus[mid]))
    key = [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.start, v.unit,
            v.declaredType and v.declaredType.name) for v in mn.modelVariables]
    assert key == [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.start, v.unit,
                    v.declaredType and v.declaredType.name) for v in mp.modelVariables]
    assert [(u.variable.name, [d.name for d in u.dependencies]) for u in mn.outputs] == \
        [(u.variable.name, [d.name for d in u.dependencies]) for u in mp.outputs]


@pytest.mark.parametrize("mid", model_params())
def test_start_values_in_the_binary_are_the_xmls(mid, native_fmus):
    """After fmi2Instantiate every variable with a start value reads back exactly that
    value (the glue's generated table)."""
    s = H.Slave(built(native_fmus, mid))
    try:
        wrong = []
        for v in s.file.md.modelVariables:
            if v.start is None:
                continue
            want = {"Real": float, "Integer": int, "Boolean": lambda x: x in ("true", "1"),
                    "String": str}[v.type](v.start)
            got = s.get(v.name)
            if not (got == want or (isinstance(want, float) and math.isnan(want) and math.isnan(got))):
                wrong.append(f"{v.name}: {got!r} != start {want!r}")
        assert not wrong, wrong
    finally:
        s.free()


# ======================================================================================
# 4. twins
# ======================================================================================
@pytest.mark.parametrize("mid,set_name", [pytest.param(m, s, id=f"{m}-{s}", marks=_prerequisite(m))
                                          for m in MODELS for s in TWIN_SETS[m]])
def test_twin_agrees_with_the_python_flavour(mid, set_name, native_fmus, fmus):
    """The native FMU and its Python twin, driven by the same seeded inputs (shipped
    parameter set, step sizes of the scenario with 20 % of the steps changed): every
    output at initialization, after every input change (before the step) and after every
    step."""
    case = H.make_case(mid, set_name, TWIN_STEPS, seed_of(mid, set_name))
    a = H.drive(built(native_fmus, mid), case)
    b = H.drive(fmus[mid], case)
    assert b.error is None, f"the Python twin fails: {b.error} {b.log[-3:]}"
    twin_check(mid, f"{set_name} ({case.steps} steps)", a, b, case.scales)


@pytest.mark.slow
@pytest.mark.parametrize("mid", model_params())
def test_twin_agrees_on_every_shipped_parameter_set(mid, native_fmus, fmus):
    fails, worst = [], (0.0, "")
    sets = [s for s in H.shipped_sets() if H.read_parameters(s, H.COMPONENT[mid])]
    for set_name in sets:
        case = H.make_case(mid, set_name, TWIN_STEPS_SLOW, seed_of("slow", mid, set_name))
        a, b = H.drive(built(native_fmus, mid), case), H.drive(fmus[mid], case)
        f, w = twin_failures(mid, a, b, case.scales)
        worst = max(worst, (w, set_name))
        fails += [f"{set_name}: {x}" for x in f[:3]]
    MEASURED.append(f"twin {mid:15s} {len(sets)} shipped sets x {TWIN_STEPS_SLOW} steps: worst {worst[0]:.2e} "
                    f"({worst[1]}){'  FAILS' if fails else ''}")
    assert not fails, "\n".join(fails[:30])


def _record(path: Path, seed: int, units=("m", "m", "rad")) -> Path:
    """A seeded 100 Hz ship-motion record (30 s of smooth motion plus sensor noise)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 30.0 + 1e-9, 0.01)
    cols = []
    for unit, amp in zip(units, (0.5, 0.5, 0.03)):
        v = H.Smooth(rng, amp, 0.05, 0.5)(t)[0] + 1e-4 * amp * rng.standard_normal(t.size)
        cols.append(v * {"m": 1.0, "mm": 1e3, "rad": 1.0, "deg": 180 / math.pi}[unit])
    lines = ["# seeded test record", f"time [s],surge [{units[0]}],heave [{units[1]}],pitch [{units[2]}]"]
    lines += [",".join(repr(float(x)) for x in row) for row in zip(t, *cols)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


#: ShipMotion sources no shipped set uses: recorded motion (both interpolations, other
#: units, Froude-scaled), another seeded sea (Pierson-Moskowitz, 300 components, RAO of
#: the core), and the hexapod in 'flag' mode at a scale that exceeds its limits
SHIP_SOURCES = {
    "recorded quintic": {"motion_source": "recorded", "record_interpolation": "quintic", "ramp_time": 2.0},
    "recorded cubic mm/deg, Froude 1/4": {"motion_source": "recorded", "record_interpolation": "cubic",
                                          "froude_scale": 0.25, "ramp_time": 1.0},
    "seaway Pierson-Moskowitz seed 1234": {"motion_source": "seaway", "spectrum": "pierson-moskowitz", "Hs": 3.0,
                                           "Tp": 9.0, "seed": 1234, "n_components": 300},
    "lab 1/16, hexapod flag": {"froude_scale": 0.0625, "hexapod": True, "hexapod_limits": "flag", "ramp_time": 0.2},
}


@pytest.mark.parametrize("source", list(SHIP_SOURCES), ids=lambda s: s.split(",")[0].replace(" ", "_"))
@pytest.mark.parametrize("mid", model_params(["ShipMotion"]))
def test_ship_motion_sources_agree_with_the_python_twin(mid, source, native_fmus, fmus, tmp_path):
    base = "Lab_combined" if source.startswith("lab") else "Run37"
    case = H.make_case(mid, base, 400, seed_of(mid, source))
    case.params.update(SHIP_SOURCES[source])
    if source.startswith("recorded"):
        units = ("mm", "mm", "deg") if "mm" in source else ("m", "m", "rad")
        case.params["record_file"] = str(_record(tmp_path / "record.csv", seed_of(source), units))
    a, b = H.drive(built(native_fmus, mid), case), H.drive(fmus[mid], case)
    assert b.error is None, b.log[-3:]
    assert [m for st, m in a.log if st >= 1] == [m for st, m in b.log if st >= 1]
    if "flag" in source:
        assert np.nanmax(b.rows[:, b.outputs.index("hexapod_limit_exceeded")]) == 1.0, "no limit was exceeded"
    twin_check(mid, f"{source} ({case.steps} steps)", a, b, case.scales)


#: an invalid parameter value per model, and a NaN input in step 5: both flavours must end
#: the same way (status, call) with the same messages (HoldController refuses nothing: its
#: outputs become NaN, in both)
BAD_PARAMETER = {"LuffActuator": {"bandwidth": -1.0}, "HoistActuator": {"damping": math.nan},
                 "DualCranePlant": {"mp": -1.0}, "IKController": {"W_11": -1.0}, "HoldController": {"Lb1": -1.0},
                 "ShipMotion": {"motion_source": "seaway", "Hs": -1.0}}


@pytest.mark.parametrize("mid,what", [pytest.param(m, w, id=f"{m}-{w}", marks=_prerequisite(m))
                                      for m in MODELS for w in ("bad parameter", "NaN input")
                                      if not (m == "ShipMotion" and w == "NaN input")])  # the ship has no inputs
def test_errors_are_the_python_twins(mid, what, native_fmus, fmus):
    case = H.make_case(mid, "Run37", 12, seed_of("errors", mid))
    if what == "bad parameter":
        case.params.update(BAD_PARAMETER[mid])
    else:
        first = next(iter(case.inputs))
        case.inputs[first] = case.inputs[first].copy()
        case.inputs[first][5] = math.nan
    a, b = H.drive(built(native_fmus, mid), case), H.drive(fmus[mid], case)
    assert a.error == b.error
    assert [m for s, m in a.log if s >= 1] == [m for s, m in b.log if s >= 1]
    assert len(a.rows) == len(b.rows)
    assert np.array_equal(np.isnan(a.rows), np.isnan(b.rows)), "NaN outputs differ"
    if mid == "HoldController":
        assert np.isnan(a.rows).any(), "expected NaN outputs"
    else:
        assert a.error is not None and a.error[1] == 3, "expected fmi2Error"


# ======================================================================================
# 5. FMU state, instances
# ======================================================================================
def _steps(d: H.Driver, n):
    for _ in range(n):
        d.step()
    assert d.error is None, (d.error, d.s.log[-3:])


@pytest.mark.parametrize("mid", model_params())
def test_fmu_state_get_set_serialize_is_exact(mid, native_fmus):
    import ctypes
    path = built(native_fmus, mid)
    case = H.make_case(mid, "Run37", 120, seed_of("state", mid))
    d = H.Driver(path, case, "one").start()
    _steps(d, 60)
    fmu, ovr = d.s.fmu, d.ovr
    saved = fmu.getReal(ovr)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    assert fmu.serializeFMUstate(state) == blob
    from fmpy.fmi1 import FMICallException
    short = ctypes.create_string_buffer(len(blob))
    with pytest.raises(FMICallException):  # a buffer one byte short is refused
        fmu.fmi2SerializeFMUstate(fmu.component, state, short, len(blob) - 1)
    n0 = len(d.rows)
    _steps(d, 60)
    tail = d.rows[n0:]
    # back to the saved point: the same outputs, the same future
    fmu.setFMUstate(state)
    assert fmu.getReal(ovr) == saved
    d.k, d.rows = 60, d.rows[:n0]
    _steps(d, 60)
    assert d.rows[n0:] == tail, "replay after fmi2SetFMUstate differs"
    # fmi2GetFMUstate on an existing state updates it in place
    before = state.value
    fmu.fmi2GetFMUstate(fmu.component, ctypes.byref(state))
    assert state.value == before
    end = fmu.getReal(ovr)
    fmu.setFMUstate(state)
    assert fmu.getReal(ovr) == end
    # deserialized into a second instance of the same FMU: the same future
    e = H.Driver(path, case, "two")
    st2 = e.s.fmu.deSerializeFMUstate(blob)
    st2 = e.s.fmu.deSerializeFMUstate(blob, st2)  # into an existing state object
    e.s.fmu.setFMUstate(st2)
    e.s.fmu.freeFMUstate(st2)
    assert e.s.fmu.getReal(ovr) == saved
    e.k = 60
    _steps(e, 60)
    assert e.rows == tail, "replay in a second instance after deserialization differs"
    fmu.freeFMUstate(state)
    e.finish()
    d.finish()


@pytest.mark.parametrize("mid", model_params())
def test_state_of_another_fmu_is_refused(mid, native_fmus):
    from fmpy.fmi1 import FMICallException
    # the other actuator has the same state struct: only the header (modelIdentifier, GUID) tells
    other = "HoistActuator" if mid == "LuffActuator" else "LuffActuator"
    a = H.Driver(built(native_fmus, other), H.make_case(other, "Run37", 2, 1), "other").start()
    blob = a.s.fmu.serializeFMUstate(a.s.fmu.getFMUstate())
    b = H.Driver(built(native_fmus, mid), H.make_case(mid, "Run37", 2, 1), "me").start()
    try:
        with pytest.raises(FMICallException) as exc:
            b.s.fmu.deSerializeFMUstate(blob)
        assert exc.value.status == 3
        with pytest.raises(FMICallException):
            b.s.fmu.deSerializeFMUstate(blob[:20])  # truncated
    finally:
        a.finish()
        b.finish()


@pytest.mark.parametrize("mid", model_params())
def test_two_instances_in_one_process_share_nothing(mid, native_fmus):
    """Two instances of one native FMU (one library in the process), other parameter sets
    and inputs, stepped in turn: each gives exactly what it gives alone."""
    path = built(native_fmus, mid)
    c1 = H.make_case(mid, "Run37", 150, seed_of("pair", mid, 1))
    c2 = H.make_case(mid, "Lab_combined", 150, seed_of("pair", mid, 2))
    r1, r2 = H.drive_interleaved(path, [c1, c2])
    assert r1.error is None and r2.error is None, (r1.error, r2.error, r1.log[-2:], r2.log[-2:])
    assert H.same_run_exactly(r1, H.drive(path, c1, "inst0"))
    assert H.same_run_exactly(r2, H.drive(path, c2, "inst1"))
    assert not np.array_equal(r1.rows[-1], r2.rows[-1]) or mid == "HoldController"


# ======================================================================================
# 5b/6. the C host: threads, clean environment
# ======================================================================================
HOST_PREREQUISITE = pytest.mark.prerequisite(
    "a C compiler for tests/fmu/c_host/native_host.c (cc, gcc, clang or the ziglang package) on Linux",
    None if (H.c_compiler() and sys.platform.startswith("linux")) else
    ("not Linux" if not sys.platform.startswith("linux") else "no C compiler"), "install gcc or pip install ziglang")


@pytest.fixture(scope="session")
def native_host(tmp_path_factory):
    return H.build_host(tmp_path_factory.mktemp("native_host") / "native_host")


def _host_command(host, f: H.FMUFile, cases, tmp: Path, extra=()):
    binary = Path(f.unzip) / "binaries" / "linux64" / f"{f.mid}.so"
    args = []
    for i, c in enumerate(cases):
        inp = tmp / f"inputs{i}.txt"
        opts = H.host_args(f, c, inp)
        if i == 0:
            args += opts
        else:
            args += ["-U", str(inp)]
    uri = (Path(f.unzip) / "resources").as_uri()
    return [str(host), str(binary), uri, f.md.guid, repr(float(cases[0].times[0])), *args, *extra]


def _host_run(cmd, env=None):
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0 and res.stdout.rstrip().endswith("done"), (res.returncode, res.stdout[-2000:],
                                                                         res.stderr[-2000:])
    return H.parse_host_output(res.stdout), res.stdout


@HOST_PREREQUISITE
@pytest.mark.parametrize("mid", model_params())
def test_threads_step_instances_in_parallel_like_a_serial_run(mid, native_fmus, native_host, tmp_path):
    """native_host: four instances (Run37 parameters, each its own seeded inputs and step
    sizes), each in its own thread, started together; the same one after the other and
    interleaved step by step: the same numbers to the bit, and instance 0 equals fmpy's
    run of the same case."""
    f = H.FMUFile.get(built(native_fmus, mid))
    cases = [H.make_case(mid, "Run37", 1000, seed_of("threads", mid, i)) for i in range(4)]
    out = {}
    for mode in ("serial", "interleaved", "threads"):
        parsed, text = _host_run(_host_command(native_host, f, cases, tmp_path, ["-n", "4", "-m", mode]))
        out[mode] = (parsed, re.sub(r"^(log|status) .*\n", "", text, flags=re.M))
    for k in range(4):
        inst = out["serial"][0]["instances"][k]
        assert not inst["status"], inst["status"][:3]
        assert len(inst["rows"]) == 2 + 2 * cases[k].steps
    assert out["threads"][1] == out["serial"][1], "threads differ from the serial run"
    assert out["interleaved"][1] == out["serial"][1], "interleaved steps differ from the serial run"
    ref = H.drive(f.path, cases[0])
    inst0 = out["threads"][0]["instances"][0]
    assert inst0["labels"] == ref.labels
    np.testing.assert_array_equal(inst0["rows"], ref.rows)


@HOST_PREREQUISITE
@pytest.mark.parametrize("mid", model_params())
def test_clean_environment_c_host_matches_fmpy(mid, native_fmus, native_host, tmp_path):
    """native_host under `env -i` (no PATH, so no Python; no PYTHONPATH, no LD_LIBRARY_PATH):
    it loads the native FMU, maps no Python library, and its numbers are fmpy's."""
    f = H.FMUFile.get(built(native_fmus, mid))
    case = H.make_case(mid, "Run37", 300, seed_of("clean", mid))
    cmd = _host_command(native_host, f, [case], tmp_path, ["-E", "-M", "-l"])
    env_i = shutil.which("env") or "/usr/bin/env"
    parsed, _ = _host_run([env_i, "-i", *cmd] if Path(env_i).exists() else cmd, env={})
    assert parsed["env"] == 0, "the environment was not empty"
    maps = parsed["maps"]
    assert any(m.endswith(f"/{mid}.so") for m in maps), maps
    assert not [m for m in maps if "python" in m.lower()], maps
    libs = {Path(m).name for m in maps if not m.endswith(f"/{mid}.so")}
    assert all(re.match(r"^(ld-linux-x86-64\.so\.2|libc\.so\.6|libm\.so\.6|libdl\.so\.2|libpthread\.so\.0"
                        r"|libc-[0-9.]+\.so|libm-[0-9.]+\.so|ld-[0-9.]+\.so|libdl-[0-9.]+\.so"
                        r"|libpthread-[0-9.]+\.so)$", n) for n in libs), libs
    inst = parsed["instances"][0]
    assert not inst["status"], inst["status"]
    ref = H.drive(f.path, case)
    host = H.Run(ref.outputs, inst["rows"], inst["labels"])
    assert host.labels == ref.labels
    d = H.compare_runs(host, ref)
    worst = max((e for e, _, _ in d.values()), default=0.0)
    MEASURED.append(f"C host {mid:15s} env -i, {case.steps} steps: worst {worst:.2e} vs fmpy "
                    f"(libraries: {', '.join(sorted(libs))})")
    assert worst <= HOST_RTOL, {k: v for k, v in d.items() if v[0] > HOST_RTOL}


# ======================================================================================
# 7. whole systems through our master
# ======================================================================================
#: (system, parameter set, stop time): Table 4 (Run37; Run33: near-singular weights,
#: cond ~ 7e8), Table 2 (resonant open loop), the sea state, the lab model (h = 1.77 ms)
SYSTEM_RUNS = [("ik_compensation", "Run37", 10.0), ("ik_compensation", "Run33", 5.0),
               ("open_loop", "Table2_T8.75_rho0", 10.0), ("ik_compensation", "Sea_JONSWAP_Hs2_Tp10", 5.0),
               ("lab_model", "Lab_combined", 1.0)]
SYSTEM_RUNS_SLOW = [("ik_compensation", s, 100.0) for s in ("Run06", "Run07J", "Run10J", "Run21J", "Run24J", "Run31",
                                                            "Run33", "Run37", "Sea_JONSWAP_Hs2_Tp10")] + \
    [("open_loop", s, 1000.0) for s in ("Table2_T8.75_rho0", "Table2_T8.05_rho-10", "Table2_T8.75_rho10")] + \
    [("lab_model", s, 35.35533905932738) for s in ("Lab_combined", "Lab_heave", "Lab_pitch", "Lab_surge",
                                                    "Lab_surge_rho10")]


def _mixed_dir(tmp: Path, fmus: dict, natives: dict) -> Path:
    """A folder with the Python-flavour FMUs, the ``natives`` in place of theirs."""
    tmp.mkdir(parents=True, exist_ok=True)
    for mid, p in fmus.items():
        shutil.copy2(natives.get(mid, p), tmp / f"{mid}.fmu")
    return tmp


def _simulate(system, set_name, stop, fmu_dir, algorithm="ordered", hold=False, tmp=None):
    from dualcrane.cosim.master import simulate_system
    location = H.SYSTEMS / system
    if hold:
        location = H.copy_system(system, tmp / "hold_system", hold=True)
    res = simulate_system(location, parameter_sets=[H.parameter_set(set_name)], stop_time=stop,
                          step=H.scenario_step(set_name), fmu_dirs=[fmu_dir], algorithm=algorithm)
    assert res.ok, f"{system} {set_name} with {fmu_dir}: {res.error}"
    return res.columns


def _system_check(label, a, b):
    diffs = H.system_differences(a, b)
    fails = H.system_failures(diffs, SYSTEM_RTOL)
    worst = H.worst_relative(diffs)
    MEASURED.append(f"system {label:52s} worst {worst[0]:.2e} ({worst[1]}){'  FAILS' if fails else ''}")
    assert len(a["time"]) == len(b["time"]) and np.array_equal(a["time"], b["time"])
    assert not fails, f"{label}: native and Python flavour differ beyond {SYSTEM_RTOL:g}:\n  " + "\n  ".join(fails[:10])


def _system_params(runs):
    return [pytest.param(sy, s, stop, id=f"{sy}-{s}-{stop:g}s", marks=_system_prerequisite(_system_models(sy)))
            for sy, s, stop in runs]


@pytest.mark.parametrize("system,set_name,stop", _system_params(SYSTEM_RUNS))
def test_system_on_native_fmus_agrees_with_the_python_flavour(system, set_name, stop, native_fmus, fmus, tmp_path):
    natives = {m: built(native_fmus, m) for m in _system_models(system)}
    a = _simulate(system, set_name, stop, _mixed_dir(tmp_path / "native", fmus, natives))
    b = _simulate(system, set_name, stop, fmus[next(iter(fmus))].parent)
    _system_check(f"{system} {set_name} {stop:g} s, all native", a, b)


@pytest.mark.slow
@pytest.mark.parametrize("system,set_name,stop", _system_params(SYSTEM_RUNS_SLOW))
def test_system_on_native_fmus_agrees_over_whole_runs(system, set_name, stop, native_fmus, fmus, tmp_path):
    natives = {m: built(native_fmus, m) for m in _system_models(system)}
    a = _simulate(system, set_name, stop, _mixed_dir(tmp_path / "native", fmus, natives))
    b = _simulate(system, set_name, stop, fmus[next(iter(fmus))].parent)
    _system_check(f"{system} {set_name} {stop:g} s, all native", a, b)


MIXES = {
    "native actuators, Python ship/IK/plant": (False, ["LuffActuator", "HoistActuator"]),
    "native actuators + HoldController, Python ship/plant": (True, ["LuffActuator", "HoistActuator",
                                                                    "HoldController"]),
}


@pytest.mark.parametrize("mix", [pytest.param(k, id=k.split(",")[0].replace(" ", "_"),
                                              marks=_system_prerequisite(v[1])) for k, v in MIXES.items()])
def test_system_with_some_native_fmus_agrees(mix, native_fmus, fmus, tmp_path):
    """ik_compensation Run37 (10 s) with some FMUs native and the others Python; the hold
    variant swaps the controller as systems/README.md does."""
    hold, mids = MIXES[mix]
    natives = {m: built(native_fmus, m) for m in mids}
    a = _simulate("ik_compensation", "Run37", 10.0, _mixed_dir(tmp_path / "mix", fmus, natives), hold=hold,
                  tmp=tmp_path)
    b = _simulate("ik_compensation", "Run37", 10.0, fmus[next(iter(fmus))].parent, hold=hold, tmp=tmp_path / "py")
    _system_check(f"ik_compensation Run37 10 s, {mix}", a, b)


@pytest.mark.slow
@pytest.mark.parametrize("mid", model_params(["ShipMotion", "IKController", "DualCranePlant", "LuffActuator",
                                              "HoistActuator"]))
def test_system_with_one_native_fmu_agrees(mid, native_fmus, fmus, tmp_path):
    """ik_compensation Run37, 100 s, with only ``mid`` native: locates a system-level
    difference in one model."""
    a = _simulate("ik_compensation", "Run37", 100.0, _mixed_dir(tmp_path / "one", fmus, {mid: built(native_fmus, mid)}))
    b = _simulate("ik_compensation", "Run37", 100.0, fmus[next(iter(fmus))].parent)
    _system_check(f"ik_compensation Run37 100 s, only {mid} native", a, b)


# ======================================================================================
# 8. libcosim on the native FMUs
# ======================================================================================
def _libcosim_available():
    from dualcrane.cosim import libcosim_host
    return libcosim_host.available()


@pytest.mark.prerequisite("libcosim (libcosimpy)", _libcosim_available(), "pip install -e .[test]")
@pytest.mark.parametrize("system,set_name,stop", _system_params([("ik_compensation", "Run37", 10.0),
                                                                 ("lab_model", "Lab_combined", 1.0)]))
def test_libcosim_runs_the_native_fmus_like_our_jacobi_master(system, set_name, stop, native_fmus, tmp_path):
    from dualcrane.cosim import libcosim_host
    from dualcrane.cosim.master import simulate_system
    natives = {m: built(native_fmus, m) for m in _system_models(system)}
    from dualcrane.cosim.ssp_package import package_ssp
    d = H.copy_system(system, tmp_path / system, natives)
    # libcosim applies only the first binding of each component: it runs the flattened
    # archive (one binding per component, every resolved value; systems/README.md), our
    # master the factored folder with the same set
    archive = package_ssp(d, tmp_path / "none", tmp_path / f"{set_name}.ssp", parameters=set_name)
    # libcosim's step is whole nanoseconds: run both on that step (the lab's 0.01 / sqrt(32) s
    # is 1767767 ns), to a whole number of steps
    step = libcosim_host.to_ns(H.scenario_step(set_name)) * 1e-9
    stop = round(stop / step) * step
    lc = libcosim_host.run_libcosim(archive, stop_time=stop, step=step)
    ours = simulate_system(d, parameter_sets=[d / "parameters" / set_name], stop_time=stop, step=step,
                           algorithm="jacobi", fmu_dirs=[tmp_path / "none"])
    assert ours.ok, ours.error
    cols = {k: v for k, v in lc.items() if k != "_log"}
    assert len(cols["time"]) == len(ours["time"])
    assert np.max(np.abs(cols["time"] - np.asarray(ours["time"]))) < 1e-12
    diffs = H.system_differences(cols, {k: ours[k] for k in cols})
    fails = H.system_failures(diffs, LIBCOSIM_RTOL)
    worst = H.worst_relative(diffs)
    MEASURED.append(f"libcosim {system} {set_name} {stop:g} s native: worst {worst[0]:.2e} ({worst[1]}) vs Jacobi")
    assert len(diffs) > 20
    assert not fails, "\n".join(fails[:10])
