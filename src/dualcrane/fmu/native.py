"""Build the native (C99, libc and libm only) flavour of the dualcrane FMUs: no Python at
run time, binaries for linux64, win64 and darwin64 cross-compiled from any one machine
with zig's ``cc`` (the ``ziglang`` package from PyPI, a dependency of dualcrane: one pip
install gives a C toolchain for every target, including an old glibc for Linux, with no
system compiler).

What :func:`build_native_fmu` does (see ``fmus/_native/README.md`` for the model API):

1. reads ``modelDescription.xml`` of the Python-flavour FMU of the same model, so both
   flavours have the same variables, value references, units, start values and
   ModelStructure;
2. generates ``model_vars.h`` (``#define VR_<name> <vr>``, ``MODEL_N_VR``) and
   ``model_vars.c`` (the variable table with exact start values, the modelIdentifier and
   GUID strings) -- and fails if a variable of the XML is not bound by the model (the
   model sources are scanned for ``BIND_*(name``), if the model binds a variable twice,
   or with a type other than the XML's;
3. compiles ``fmus/_native/glue.c`` + ``model_vars.c`` + the model's ``*.c`` (+ every
   ``fmus/_native/<x>.c`` whose ``<x>.h`` a model source includes) with
   ``python -m ziglang cc -O2 -std=c99 -ffp-contract=off`` for each target;
4. writes the FMU atomically (a uniquely named ``.fmu.tmp`` in the destination folder,
   checked and renamed: `dualcrane.fmu.build.atomic_output`): the reference's
   modelDescription.xml with generationTool "dualcrane native", needsExecutionTool="false",
   canGetAndSetFMUstate="true", canSerializeFMUstate="true",
   canBeInstantiatedOnlyOncePerProcess="false" and a GUID derived from the XML and the C
   sources (reproducible), and ``binaries/<platform>/<modelIdentifier>.<so|dll|dylib>``.

Targets: ``linux64`` (x86_64-linux-gnu.2.17: glibc >= 2.17), ``win64``
(x86_64-windows-gnu), ``darwin64`` (x86_64-macos and aarch64-macos merged into one
universal Mach-O by :func:`merge_macho_universal`; ``darwin64-x86_64`` builds the x86_64
slice only).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import uuid
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from dualcrane.fmu.build import atomic_output

GENERATION_TOOL = "dualcrane native"

#: FMI platform folder -> (zig targets, file extension). Several zig targets = a universal binary.
TARGETS = {
    "linux64": (("x86_64-linux-gnu.2.17",), "so"),
    "win64": (("x86_64-windows-gnu",), "dll"),
    "darwin64": (("x86_64-macos", "aarch64-macos"), "dylib"),
    "darwin64-x86_64": (("x86_64-macos",), "dylib"),
}
DEFAULT_TARGETS = ("linux64", "win64", "darwin64")

CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math", "-fno-sanitize=all", "-fvisibility=hidden",
          "-Wall", "-Wextra", "-Wno-unused-parameter", "-Wno-missing-field-initializers"]

#: modelIdentifier -> model folder below fmus/ (for --all)
MODEL_FOLDERS = {
    "LuffActuator": "actuators/native",
    "HoistActuator": "actuators/native",
    "HoldController": "hold_controller/native",
    "DualCranePlant": "dualcrane_plant/native",
    "IKController": "ik_controller/native",
    "ShipMotion": "ship_motion/native",
}

_TYPES = {"Real": "MODEL_REAL", "Integer": "MODEL_INTEGER", "Boolean": "MODEL_BOOLEAN", "String": "MODEL_STRING"}
_CAUSALITY = {"parameter": "MODEL_PARAMETER", "calculatedParameter": "MODEL_CALCULATED_PARAMETER",
              "input": "MODEL_INPUT", "output": "MODEL_OUTPUT", "local": "MODEL_LOCAL",
              "independent": "MODEL_INDEPENDENT"}
_VARIABILITY = {"constant": "MODEL_CONSTANT", "fixed": "MODEL_FIXED", "tunable": "MODEL_TUNABLE",
                "discrete": "MODEL_DISCRETE", "continuous": "MODEL_CONTINUOUS"}
_BIND_RE = re.compile(r"\bBIND_(REAL|INTEGER|BOOLEAN|STRING|CUSTOM)\s*\(\s*([A-Za-z_]\w*)\s*(?:,\s*(MODEL_\w+))?")
_BIND_TYPES = {"REAL": "Real", "INTEGER": "Integer", "BOOLEAN": "Boolean", "STRING": "String"}
_CUSTOM_TYPES = {"MODEL_REAL": "Real", "MODEL_INTEGER": "Integer", "MODEL_BOOLEAN": "Boolean",
                 "MODEL_STRING": "String"}


class NativeBuildError(Exception):
    """The native FMU cannot be built (unbound variable, compiler error, ...)."""


# ------------------------------------------------------------------------------------
# modelDescription
# ------------------------------------------------------------------------------------
def read_model_description(reference_fmu) -> str:
    with zipfile.ZipFile(reference_fmu) as z:
        return z.read("modelDescription.xml").decode("utf-8")


def parse_variables(xml_text: str) -> dict:
    """{'model_identifier', 'guid', 'variables': [dict(name, vr, type, causality, variability, start)]}"""
    root = ET.fromstring(xml_text.encode("utf-8"))
    cs = root.find("CoSimulation")
    if cs is None:
        raise NativeBuildError("the reference modelDescription has no CoSimulation element")
    out = {"model_identifier": cs.get("modelIdentifier"), "guid": root.get("guid"), "variables": []}
    mv = root.find("ModelVariables")
    for sv in (mv if mv is not None else []):
        typ = None
        for child in sv:
            if child.tag in _TYPES:
                typ = child
                break
            if child.tag == "Enumeration":
                raise NativeBuildError(f"variable {sv.get('name')!r}: Enumeration is not supported")
        if typ is None:
            raise NativeBuildError(f"variable {sv.get('name')!r}: no type element")
        out["variables"].append({
            "name": sv.get("name"),
            "vr": int(sv.get("valueReference")),
            "type": typ.tag,
            "causality": sv.get("causality", "local"),
            "variability": sv.get("variability", "continuous"),
            "start": typ.get("start"),
        })
    return out


def c_identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name)
    if ident[:1].isdigit():
        ident = "_" + ident
    return ident


def _c_string(s: str) -> str:
    out = []
    for ch in s.encode("utf-8"):
        c = chr(ch)
        if c in "\\\"":
            out.append("\\" + c)
        elif 32 <= ch < 127 and c != "?":
            out.append(c)
        else:
            out.append(f"\\{ch:03o}")
    return '"' + "".join(out) + '"'


def _c_double(text: str) -> str:
    x = float(text)
    if x != x or x in (float("inf"), float("-inf")):
        raise NativeBuildError(f"start value {text!r} is not finite")
    return f"{x.hex()} /* {x!r} */"


def generate_vars(info: dict, guid: str) -> tuple[str, str]:
    """(model_vars.h, model_vars.c) for the parsed modelDescription ``info``."""
    vs = info["variables"]
    vrs = [v["vr"] for v in vs]
    if len(set(vrs)) != len(vrs):
        raise NativeBuildError("value references are not unique across types (not supported by the glue)")
    idents = [c_identifier(v["name"]) for v in vs]
    if len(set(idents)) != len(idents):
        raise NativeBuildError("two variable names map to the same C identifier")
    n = max(vrs) + 1 if vrs else 0
    if n > 100000:
        raise NativeBuildError("value references too large for a dense table")
    mid = info["model_identifier"]
    h = [f"/* GENERATED by native_build.py from the modelDescription.xml of {mid}: do not edit */",
         "#ifndef DUALCRANE_MODEL_VARS_H", "#define DUALCRANE_MODEL_VARS_H", "",
         f"#define MODEL_N_VR {n}", f"#define MODEL_IDENTIFIER {_c_string(mid)}", f"#define MODEL_GUID {_c_string(guid)}",
         ""]
    for v, ident in zip(vs, idents):
        h.append(f"#define VR_{ident} {v['vr']} /* {v['type']} {v['causality']} {v['variability']} */")
    h += ["", "#endif", ""]
    c = [f"/* GENERATED by native_build.py from the modelDescription.xml of {mid}: do not edit */",
         '#include "model_api.h"', '#include "model_vars.h"', "",
         f"const char MODEL_IDENTIFIER_STRING[] = {_c_string(mid)};",
         f"const char MODEL_GUID_STRING[] = {_c_string(guid)};",
         "const unsigned int MODEL_VARIABLE_COUNT = MODEL_N_VR;", "",
         "const ModelVariable MODEL_VARIABLES[MODEL_N_VR] = {"]
    for v, ident in zip(vs, idents):
        start = v["start"]
        has = 0 if start is None else 1
        real, integer, string = "0.0", "0", "NULL"
        if start is not None:
            if v["type"] == "Real":
                real = _c_double(start)
            elif v["type"] == "Integer":
                integer = str(int(start))
            elif v["type"] == "Boolean":
                if start not in ("true", "false", "1", "0"):
                    raise NativeBuildError(f"variable {v['name']!r}: Boolean start {start!r}")
                integer = "1" if start in ("true", "1") else "0"
            else:
                string = _c_string(start)
        if v["causality"] not in _CAUSALITY or v["variability"] not in _VARIABILITY:
            raise NativeBuildError(f"variable {v['name']!r}: causality/variability not supported")
        c.append(f"    [VR_{ident}] = {{{_c_string(v['name'])}, {_TYPES[v['type']]}, {_CAUSALITY[v['causality']]}, "
                 f"{_VARIABILITY[v['variability']]}, {has}, {real}, {integer}, {string}}},")
    c += ["};", ""]
    return "\n".join(h), "\n".join(c)


def check_bindings(info: dict, sources) -> None:
    """Fail unless the model sources bind every variable exactly once with its type."""
    bound: dict[str, list[str]] = {}
    for src in sources:
        text = Path(src).read_text(encoding="utf-8")
        text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)  # comments
        text = re.sub(r"//[^\n]*", " ", text)
        text = re.sub(r"#\s*define[^\n]*(\\\n[^\n]*)*", " ", text)  # macro definitions
        for kind, name, ctype in _BIND_RE.findall(text):
            typ = _CUSTOM_TYPES.get(ctype, "?") if kind == "CUSTOM" else _BIND_TYPES[kind]
            bound.setdefault(name, []).append(typ)
    problems = []
    by_ident = {c_identifier(v["name"]): v for v in info["variables"]}
    for ident, v in by_ident.items():
        got = bound.get(ident)
        if not got:
            problems.append(f"variable {v['name']!r} ({v['type']} {v['causality']}) is not bound by the model")
        elif len(got) > 1:
            problems.append(f"variable {v['name']!r} is bound {len(got)} times")
        elif got[0] != v["type"]:
            problems.append(f"variable {v['name']!r} is a {v['type']} but bound as {got[0]}")
    for name in bound:
        if name not in by_ident:
            problems.append(f"the model binds {name!r}, which the modelDescription does not have")
    if problems:
        raise NativeBuildError(f"{info['model_identifier']}: " + "; ".join(problems))


def native_model_description(xml_text: str, guid: str, date: str | None = None) -> str:
    """The reference XML with the attributes of a native FMU (text edits: the rest stays byte-identical)."""

    def set_attr(text, element, attr, value):
        pat = re.compile(r"(<" + element + r"\b[^>]*?\s" + attr + r'=)"[^"]*"', re.S)
        if pat.search(text):
            return pat.sub(lambda m: m.group(1) + '"' + value + '"', text, count=1)
        pat2 = re.compile(r"(<" + element + r"\b)", re.S)
        return pat2.sub(lambda m: m.group(1) + f' {attr}="{value}"', text, count=1)

    out = xml_text
    out = set_attr(out, "fmiModelDescription", "guid", guid)
    out = set_attr(out, "fmiModelDescription", "generationTool", GENERATION_TOOL)
    if date:
        out = set_attr(out, "fmiModelDescription", "generationDateAndTime", date)
    for attr, value in (("needsExecutionTool", "false"), ("canGetAndSetFMUstate", "true"),
                        ("canSerializeFMUstate", "true"), ("canBeInstantiatedOnlyOncePerProcess", "false"),
                        ("canNotUseMemoryManagementFunctions", "true")):
        out = set_attr(out, "CoSimulation", attr, value)
    return out


# ------------------------------------------------------------------------------------
# compiling
# ------------------------------------------------------------------------------------
def find_native_dir(model_dir: Path) -> Path:
    for parent in [model_dir, *model_dir.parents]:
        cand = parent / "_native"
        if (cand / "glue.c").is_file():
            return cand
    raise NativeBuildError(f"no fmus/_native/glue.c above {model_dir}")


def model_sources(model_dir: Path, native_dir: Path) -> tuple[list[Path], list[Path]]:
    """(model .c files, shared fmus/_native/*.c they need through their #include "x.h")."""
    own = sorted(model_dir.glob("*.c"))
    if not own:
        raise NativeBuildError(f"no C sources in {model_dir}")
    shared: list[Path] = []
    todo = list(own)
    seen = set()
    while todo:
        src = todo.pop()
        if src in seen:
            continue
        seen.add(src)
        text = src.read_text(encoding="utf-8")
        for inc in re.findall(r'#\s*include\s*"([^"]+)\.h"', text):
            cand = native_dir / f"{inc}.c"
            if cand.is_file() and cand.name != "glue.c" and cand not in shared:
                shared.append(cand)
                todo.append(cand)
    return own, shared


def zig_cc() -> list[str]:
    try:
        import ziglang  # noqa: F401
    except ImportError as exc:
        raise NativeBuildError("the 'ziglang' package is missing: pip install ziglang") from exc
    return [sys.executable, "-m", "ziglang", "cc"]


def compile_binary(zig_target: str, sources, include_dirs, out: Path, ext: str) -> None:
    cmd = [*zig_cc(), "-target", zig_target, "-shared", *CFLAGS]
    if ext == "so":
        cmd += ["-fPIC", "-Wl,--no-undefined"]
    for d in include_dirs:
        cmd += ["-I", str(d)]
    cmd += [str(s) for s in sources]
    cmd += ["-o", str(out), "-s"]  # -s: strip (no symbol table/debug info beyond the exports)
    if ext in ("so", "dylib"):
        cmd += ["-lm"]
    env = dict(os.environ)
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0 or not out.is_file():
        raise NativeBuildError(f"compiling for {zig_target} failed:\n{' '.join(cmd)}\n{res.stdout}{res.stderr}")
    if res.stderr.strip():
        warnings.warn(f"[{zig_target}] {res.stderr.strip()}", RuntimeWarning, stacklevel=2)


_CPU_TYPES = {0x01000007: "x86_64", 0x0100000C: "arm64"}


def merge_macho_universal(slices, out: Path) -> None:
    """Write a universal ("fat") Mach-O from thin 64-bit Mach-O files (what lipo -create does)."""
    datas = [Path(s).read_bytes() for s in slices]
    archs = []
    for d in datas:
        magic, cputype, cpusubtype = struct.unpack_from("<III", d, 0)
        if magic != 0xFEEDFACF:
            raise NativeBuildError("not a thin 64-bit little-endian Mach-O file")
        align = 14 if cputype == 0x0100000C else 12
        archs.append((cputype, cpusubtype, align, d))
    header = struct.pack(">II", 0xCAFEBABE, len(archs))
    offset = 8 + 20 * len(archs)
    entries, body = [], []
    for cputype, cpusubtype, align, d in archs:
        a = 1 << align
        offset = (offset + a - 1) // a * a
        entries.append(struct.pack(">IIIII", cputype, cpusubtype, offset, len(d), align))
        body.append((offset, d))
        offset += len(d)
    buf = bytearray(header + b"".join(entries))
    for off, d in body:
        buf += b"\0" * (off - len(buf))
        buf += d
    out.write_bytes(bytes(buf))


def build_binary(platform: str, sources, include_dirs, out: Path) -> None:
    zig_targets, ext = TARGETS[platform]
    with tempfile.TemporaryDirectory(prefix="dcnative-") as tmp:
        thin = []
        for zt in zig_targets:
            p = Path(tmp) / zt / f"{out.stem}.{ext}"
            p.parent.mkdir(parents=True)
            compile_binary(zt, sources, include_dirs, p, ext)
            thin.append(p)
        if len(thin) == 1:
            shutil.copyfile(thin[0], out)
        else:
            merge_macho_universal(thin, out)


# ------------------------------------------------------------------------------------
# the FMU
# ------------------------------------------------------------------------------------
def _platform_folder(platform: str) -> str:
    return "darwin64" if platform.startswith("darwin64") else platform


def build_native_fmu(model_dir, reference_fmu, out_path, targets=DEFAULT_TARGETS, *, native_dir=None,
                     keep_generated=None) -> Path:
    """Build the native FMU of ``model_dir`` (fmus/<name>/native) with the variables of the
    Python-flavour ``reference_fmu``; returns ``out_path``.  ``keep_generated``: a folder to
    keep model_vars.h/.c in (for debugging)."""
    model_dir = Path(model_dir).resolve()
    out_path = Path(out_path)
    native_dir = Path(native_dir).resolve() if native_dir else find_native_dir(model_dir)
    for t in targets:
        if t not in TARGETS:
            raise NativeBuildError(f"unknown target {t!r} (known: {', '.join(TARGETS)})")
    xml_text = read_model_description(reference_fmu)
    info = parse_variables(xml_text)
    mid = info["model_identifier"]
    own, shared = model_sources(model_dir, native_dir)
    check_bindings(info, own)
    digest = hashlib.sha256(xml_text.encode("utf-8"))
    for src in [native_dir / "glue.c", *sorted(native_dir.glob("*.h")), *own, *shared,
                *sorted(model_dir.glob("*.h"))]:
        digest.update(src.name.encode() + b"\0" + src.read_bytes())
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, "dualcrane-native:" + mid + ":" + digest.hexdigest()))
    header, table = generate_vars(info, guid)
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc) if epoch else _dt.datetime.now(_dt.timezone.utc)
    md = native_model_description(xml_text, guid, when.strftime("%Y-%m-%dT%H:%M:%SZ"))
    with tempfile.TemporaryDirectory(prefix="dcnative-gen-") as tmp:
        gen = Path(tmp)
        (gen / "model_vars.h").write_text(header, encoding="utf-8")
        (gen / "model_vars.c").write_text(table, encoding="utf-8")
        if keep_generated:
            kg = Path(keep_generated)
            kg.mkdir(parents=True, exist_ok=True)
            shutil.copy(gen / "model_vars.h", kg / "model_vars.h")
            shutil.copy(gen / "model_vars.c", kg / "model_vars.c")
        sources = [native_dir / "glue.c", gen / "model_vars.c", *own, *shared]
        include_dirs = [gen, native_dir, model_dir]
        binaries = {}
        for t in targets:
            _, ext = TARGETS[t]
            b = gen / "bin" / _platform_folder(t) / f"{mid}.{ext}"
            b.parent.mkdir(parents=True, exist_ok=True)
            build_binary(t, sources, include_dirs, b)
            binaries[_platform_folder(t)] = b
        # a unique temporary in out_path's folder, checked and renamed (as for the Python
        # flavour): concurrent builds of one FMU, and readers of it, never see a partial zip
        with atomic_output(out_path) as tmp_out:
            with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", md)
                for plat, b in binaries.items():
                    z.write(b, f"binaries/{plat}/{b.name}")
    return out_path


def build_all(pyfmu_dir, out_dir, fmus_dir=None, targets=DEFAULT_TARGETS, only=None) -> tuple[list[Path], dict]:
    """Build the native FMU of every model folder that exists (``only``: modelIdentifiers)
    from the Python-flavour FMUs in ``pyfmu_dir``; returns (built paths, {modelIdentifier:
    why it was skipped})."""
    fmus_dir = Path(fmus_dir) if fmus_dir else _fmus_dir()
    built, skipped = [], {}
    for mid, folder in MODEL_FOLDERS.items():
        if only and mid not in only:
            continue
        model_dir = fmus_dir / folder
        ref = Path(pyfmu_dir) / f"{mid}.fmu"
        if not model_dir.is_dir() or not any(model_dir.glob("*.c")):
            skipped[mid] = f"no native model in {model_dir}"
            continue
        if not ref.is_file():
            skipped[mid] = f"no Python-flavour {ref} to take the modelDescription from"
            continue
        built.append(build_native_fmu(model_dir, ref, Path(out_dir) / f"{mid}.fmu", targets))
    return built, skipped


def _fmus_dir() -> Path:
    from dualcrane.fmu.build import FMUS_DIR
    return FMUS_DIR
