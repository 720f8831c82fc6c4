"""A catalogue of a user's mistakes: each one is one message naming the file, line,
instance, variable or time, with the documented exit code (2 bad input, 1 a run that
stopped with its rows kept), and never a traceback."""

import io
import re
import shutil
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from dualcrane.cli.main import main
from dualcrane.cosim import tempfiles

from . import cfmu
from .conftest import Model, Var, run_cli

RAMP = Model("Ramp", [Var("rate", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
             hooks={"calc": "V(y) = V(rate) * T;"})
GAIN = Model("Gain", [Var("k", causality="parameter", start=2.0), Var("u", causality="input"),
                      Var("y", causality="output", depends=["u"])],
             hooks={"calc": "V(y) = V(k) * V(u);"})
PICKY = Model("Picky", [Var("m", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
              hooks={"exit_init": "if (!(V(m) > 0)) FAIL(\"parameter m = %g must be > 0\", V(m));",
                     "calc": "V(y) = V(m);"})
FAILING = Model("Failing", [Var("y", causality="output", depends=[])],
                hooks={"calc": "V(y) = T;", "step": "if (t >= 0.045) FAIL(\"y: cannot go on at t = %g\", t);"})
LOOP_A = Model("LoopA", [Var("u", causality="input"), Var("y", causality="output", depends=["u"])],
               hooks={"calc": "V(y) = 0.5 * V(u);"})


def cli(args):
    """main(ARGS) in this process -> (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def good(tmp_path, fmu_cache):
    return cfmu.write_system(tmp_path / "good", {"ramp": RAMP, "gain": GAIN}, ["ramp.y -> gain.u"],
                             cache_dir=fmu_cache, stop_time=0.1, step=0.01)


def _rewrite_fmu(path: Path, edit):
    """Rewrite an FMU's entries through edit(name, data) -> (name, data) or None (drop)."""
    with zipfile.ZipFile(path) as zf:
        items = [(i.filename, zf.read(i)) for i in zf.infolist()]
    path.unlink()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in items:
            r = edit(name, data)
            if r is not None:
                zf.writestr(r[0], r[1])


def _md(edit):
    return lambda name, data: (name, edit(data.decode()).encode()) if name == "modelDescription.xml" else (name, data)


def _ssd(good, old, new):
    p = good / "SystemStructure.ssd"
    text = p.read_text()
    assert old in text, old
    p.write_text(text.replace(old, new, 1))


def _ssp(tmp_path, entries: dict) -> Path:
    p = tmp_path / "x.ssp"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return p


def _system(tmp_path, fmu_cache, name, comps, conns=(), params=None):
    return cfmu.write_system(tmp_path / name, comps, conns, params, cache_dir=fmu_cache, stop_time=0.1, step=0.01)


# (id, how to make the arguments from (tmp_path, good system, fmu cache, monkeypatch), exit code, message regex)
CATALOGUE = [
    ("output is a folder", lambda t, g, c, m: [g, "--output", t], 2, r"--output .*: is a folder"),
    ("output folder missing", lambda t, g, c, m: [g, "--output", t / "no" / "x.csv"], 2,
     r"--output .*x\.csv: the folder .*no does not exist"),
    ("output on a full disk", lambda t, g, c, m: [g, "--output", "/dev/full"], 2,
     r"cannot write /dev/full: No space left on device"),
    ("--out is a file", lambda t, g, c, m: ((t / "f").write_text(""), [g, "--out", t / "f"])[1], 2,
     r"--out folder .*f: is a file, not a folder"),
    ("--plots under a file", lambda t, g, c, m: ((t / "f").write_text(""), [g, "--out", t, "--plots", t / "f" / "p"])[1],
     2, r"--plots folder .*: .*f is a file, not a folder"),
    ("missing FMU", lambda t, g, c, m: (g / "resources" / "Gain.fmu").unlink() or [g], 2,
     r"SystemStructure\.ssd:\d+: component 'gain': FMU 'resources/Gain\.fmu' not found; looked at .*Gain\.fmu"),
    ("empty FMU", lambda t, g, c, m: (g / "resources" / "Gain.fmu").write_bytes(b"") or [g], 2,
     r"Gain\.fmu: the FMU is an empty file"),
    ("corrupt FMU", lambda t, g, c, m: ((g / "resources" / "Gain.fmu").write_bytes(b"\x00garbage" * 100), [g])[1], 2,
     r"Gain\.fmu: the FMU is not a readable zip archive"),
    ("truncated FMU", lambda t, g, c, m: ((g / "resources" / "Gain.fmu").write_bytes(
        (g / "resources" / "Gain.fmu").read_bytes()[:3000]), [g])[1], 2, r"Gain\.fmu: the FMU is not a readable zip"),
    ("FMU without modelDescription", lambda t, g, c, m: _rewrite_fmu(
        g / "resources" / "Gain.fmu", lambda n, d: None if n == "modelDescription.xml" else (n, d)) or [g], 2,
     r"Gain\.fmu: the FMU has no modelDescription\.xml \(entries: binaries/linux64/Gain\.so"),
    ("modelDescription not XML", lambda t, g, c, m: _rewrite_fmu(
        g / "resources" / "Gain.fmu", _md(lambda s: s[:200])) or [g], 2,
     r"Gain\.fmu!modelDescription\.xml:\d+: not well-formed XML"),
    ("FMI 1.0 FMU", lambda t, g, c, m: _rewrite_fmu(
        g / "resources" / "Gain.fmu", _md(lambda s: s.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))) or [g], 2,
     r"component 'gain': .*Gain\.fmu is an FMI 1\.0 FMU; this master runs FMI 2\.0 co-simulation"),
    ("model exchange only", lambda t, g, c, m: _rewrite_fmu(
        g / "resources" / "Gain.fmu", _md(lambda s: s.replace("<CoSimulation", "<ModelExchange"))) or [g], 2,
     r"Gain\.fmu has no CoSimulation interface"),
    ("no binary for this platform", lambda t, g, c, m: _rewrite_fmu(
        g / "resources" / "Gain.fmu", lambda n, d: (n.replace("linux64/Gain.so", "win64/Gain.dll"), d)) or [g], 2,
     r"Gain\.fmu has no binary for this platform \(binaries/linux64/Gain\.so; the FMU has win64\)"),
    ("proxyfmu source", lambda t, g, c, m: _ssd(g, 'source="resources/Gain.fmu"',
                                                'source="proxyfmu://localhost?file=resources/Gain.fmu"') or [g], 2,
     r"component 'gain': source 'proxyfmu://localhost\?file=resources/Gain\.fmu' is a proxyfmu: URI"),
    ("stop time nan", lambda t, g, c, m: [g, "--stop-time", "nan"], 2, r"--stop-time: 'nan' is not a finite number"),
    ("stop time inf", lambda t, g, c, m: [g, "--stop-time", "inf"], 2, r"--stop-time: 'inf' is not a finite number"),
    ("stop time words", lambda t, g, c, m: [g, "--stop-time", "ten"], 2, r"--stop-time: 'ten' is not a number"),
    ("stop before start", lambda t, g, c, m: [g, "--stop-time", "-1"], 2, r"stop time -1 s is before the start time 0 s"),
    ("step zero", lambda t, g, c, m: [g, "--step", "0"], 2, r"step 0\.0 s must be > 0"),
    ("too many steps", lambda t, g, c, m: [g, "--stop-time", "1e6", "--step", "0.01"], 2,
     r"100000000 steps .* give --force"),
    ("unknown --set instance", lambda t, g, c, m: [g, "--set", "nope.k=1"], 2, r"--set 'nope\.k=1': no instance 'nope'"),
    ("unknown --set variable", lambda t, g, c, m: [g, "--set", "gain.kk=1"], 2,
     r"--set 'gain\.kk=1': instance 'gain' has no variable 'kk'"),
    ("bad --set value", lambda t, g, c, m: [g, "--set", "gain.k=abc"], 2, r"--set 'gain\.k=abc': 'abc' is not a valid Real"),
    ("--set an output", lambda t, g, c, m: [g, "--set", "gain.y=1"], 2,
     r"parameter gain\.y is a output .*only parameters and inputs can be set"),
    ("--set without =", lambda t, g, c, m: [g, "--set", "gain.k"], 2, r"expected instance\.variable=value"),
    ("unknown --record", lambda t, g, c, m: [g, "--record", "gain.zz"], 2, r"cannot record 'gain\.zz'"),
    ("malformed .ssd", lambda t, g, c, m: ((g / "SystemStructure.ssd").write_text(
        (g / "SystemStructure.ssd").read_text()[:400]), [g])[1], 2, r"SystemStructure\.ssd:\d+: "),
    ("connection to a missing connector", lambda t, g, c, m: _ssd(g, 'endConnector="u"', 'endConnector="uu"') or [g], 2,
     r"SystemStructure\.ssd:\d+: connection end gain\.uu: component 'gain' has no connector 'uu'"),
    ("no such system", lambda t, g, c, m: [t / "nothing"], 2, r"nothing: no such system folder or file"),
    ("archive over the size limit", lambda t, g, c, m: m.setattr(tempfiles, "MAX_BYTES", 2**20) or [
        _ssp(t, {"SystemStructure.ssd": "<x/>", "resources/big.bin": b"\0" * (3 * 2**20)})], 2,
     r"x\.ssp: would extract to 3 MiB, more than the limit of 1 MiB"),
    ("extraction limit that is not a number", lambda t, g, c, m: m.setenv("DUALCRANE_EXTRACT_MAX_MB", "abc") or [
        _ssp(t, {"SystemStructure.ssd": "<x/>"})], 2,
     r"\$DUALCRANE_EXTRACT_MAX_MB='abc' is not a positive number \(the default is 2048\)"),
    ("archive with too many entries", lambda t, g, c, m: m.setattr(tempfiles, "MAX_ENTRIES", 5) or [
        _ssp(t, {f"f{i}": "" for i in range(6)})], 2, r"x\.ssp: 6 entries, more than the limit of 5"),
    ("archive entry escaping", lambda t, g, c, m: [_ssp(t, {"SystemStructure.ssd": "<x/>", "../evil": "x"})], 2,
     r"entry '\.\./evil' escapes the extraction folder"),
    ("not an archive", lambda t, g, c, m: ((t / "y.ssp").write_text("hello"), [t / "y.ssp"])[1], 2,
     r"y\.ssp: not a readable \.ssp archive"),
    ("archive with several .ssd, none default", lambda t, g, c, m: [
        _ssp(t, {"A.ssd": "<x/>", "B.ssd": "<x/>"})], 2, r"no SystemStructure\.ssd at the archive's root; it holds "
                                                        r"A\.ssd, B\.ssd: choose one with --ssd NAME"),
    ("--ssd not in the archive", lambda t, g, c, m: [_ssp(t, {"A.ssd": "<x/>"}), "--ssd", "C"], 2,
     r"--ssd C: .*x\.ssp has no C\.ssd at its root \(it has A\.ssd\)"),
    ("--ssd without an archive", lambda t, g, c, m: [g, "--ssd", "C"], 2, r"--ssd C: .* is not an \.ssp archive"),
    ("algebraic loop", lambda t, g, c, m: [_system(t, c, "loop", {"a": LOOP_A, "b": GAIN}, ["a.y -> b.u", "b.y -> a.u"])],
     2, r"an algebraic loop .*a\.y depends on a\.u, which b\.y feeds \(.*SystemStructure\.ssd:\d+\)"),
    ("parameter refused at initialization", lambda t, g, c, m: [_system(t, c, "picky", {"p": PICKY}), "--set", "p.m=0"],
     2, r"p: fmi2ExitInitializationMode returned fmi2Error at t=0 s: parameter m = 0 must be > 0 \[set by: p\.m = 0 "
        r"\(--set p\.m=0\)\]"),
    ("SYSTEM and --scenario", lambda t, g, c, m: [g, "--scenario", "Run37"], 2, r"give either a SYSTEM or --scenario"),
    ("unknown scenario", lambda t, g, c, m: ["--scenario", "Run99"], 2, r"unknown scenario 'Run99'"),
    ("unknown algorithm", lambda t, g, c, m: [g, "--algorithm", "magic"], 2, r"argument --algorithm: invalid choice"),
    ("OSP function", lambda t, g, c, m: ((t / "OspSystemStructure.xml").write_text(
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
        '<Simulators/>\n<Functions><Sum name="s" inputCount="2"/></Functions></OspSystemStructure>'),
        [t / "OspSystemStructure.xml"])[1], 2, r"OspSystemStructure\.xml:2: OSP function Sum 's' is not supported"),
]


@pytest.mark.parametrize("make_args, code, message", [c[1:] for c in CATALOGUE], ids=[c[0] for c in CATALOGUE])
def test_bad_input(make_args, code, message, good, tmp_path, fmu_cache, monkeypatch):
    before = set(tempfiles.registered())
    args = make_args(tmp_path, good, fmu_cache, monkeypatch)
    got, out, err = cli(["run", *args, "--plots", "none", "--quiet", "--out", tmp_path / "out"]
                        if "--out" not in map(str, args) else ["run", *args, "--quiet"])
    print(err)
    assert got == code, out + err
    assert re.search(message, err), err
    assert "Traceback" not in out + err
    assert set(tempfiles.registered()) <= before, tempfiles.registered()  # no temporary folder left behind


def test_an_fmu_error_while_stepping_keeps_the_rows_and_exits_1(tmp_path, fmu_cache):
    d = _system(tmp_path, fmu_cache, "failing", {"f": FAILING})
    out = tmp_path / "f.csv"
    code, stdout, err = cli(["run", d, "--output", out, "--plots", "none", "--quiet", "--out", tmp_path])
    assert code == 1, stdout + err
    assert re.search(r"stopped: f: fmi2DoStep returned fmi2Error at t=0\.05 s: y: cannot go on at t = 0\.05", err)
    assert "the 6 rows computed before are in" in err and "Traceback" not in err
    assert out.read_text().splitlines()[0] == "time,f.y" and len(out.read_text().splitlines()) == 1 + 6


def test_sweep_output_is_checked_before_the_cases_run(good, tmp_path):
    code, out, err = cli(["sweep", good, "--output", tmp_path, "--quiet", "--jobs", "1"])
    assert code == 2 and "--output" in err and "is a folder" in err and "Traceback" not in err


def test_no_traceback_from_the_command_itself(good, tmp_path):
    """The same through `python -m dualcrane.cli` (a fresh process, its real exit code)."""
    (good / "resources" / "Gain.fmu").write_bytes(b"")
    p = run_cli(["run", good, "--plots", "none", "--quiet", "--out", tmp_path], cwd=tmp_path)
    assert p.returncode == 2 and "the FMU is an empty file" in p.stderr and "Traceback" not in p.stderr
    shutil.rmtree(good)


def test_plant_mp_zero_is_reported_as_the_plants_parameter(fmu_dir, tmp_path, monkeypatch):
    """Our own system: rig.mp = 0 (the one rig of plant and ik) is refused by the reader
    before any FMU starts (the configurator needs the rig to place the pose), naming the
    parameter and the --set that gave it."""
    monkeypatch.setenv("DUALCRANE_FMU_DIR", str(fmu_dir))
    code, out, err = cli(["run", "--scenario", "Run37", "--control", "on", "--stop-time", "1", "--set", "rig.mp=0",
                          "--out", tmp_path, "--plots", "none", "--quiet"])
    assert code == 2, out + err
    assert re.search(r"mp ?= ?0(\.0)? .*must be > 0", err), err
    assert "--set rig.mp=0" in err and "Traceback" not in err
    assert not (tmp_path / "Run37.csv").exists()  # nothing was simulated, nothing written
