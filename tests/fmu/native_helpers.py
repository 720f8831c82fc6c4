"""Helpers of tests/fmu/test_native.py: building the native FMUs, reading their binaries
(ELF, PE, Mach-O headers parsed here, so no binutils are needed), driving an FMU through
fmpy with seeded inputs, and comparing two runs.

Nothing here imports dualcrane at module level (the test module imports it first, before
any Python-flavour FMU is loaded)."""

from __future__ import annotations

import concurrent.futures
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FMUS = ROOT / "fmus"
SYSTEMS = ROOT / "systems"
C_HOST = HERE / "c_host" / "native_host.c"

#: the six native models: modelIdentifier -> model folder (as dualcrane.fmu.native.MODEL_FOLDERS)
MODELS = {
    "LuffActuator": "actuators/native",
    "HoistActuator": "actuators/native",
    "HoldController": "hold_controller/native",
    "DualCranePlant": "dualcrane_plant/native",
    "IKController": "ik_controller/native",
    "ShipMotion": "ship_motion/native",
}
PLATFORMS = {"linux64": "so", "win64": "dll", "darwin64": "dylib"}

FMI2_FUNCTIONS = sorted("""fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate
fmi2FreeInstance fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate
fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives
fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus
fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split())
assert len(FMI2_FUNCTIONS) == 34


# ======================================================================================
# which models exist, building
# ======================================================================================
def missing_sources(mid: str) -> str | None:
    """None when fmus/<folder> has the model's C sources, else why not."""
    d = FMUS / MODELS[mid]
    if not d.is_dir():
        return f"no folder fmus/{MODELS[mid]}"
    if not any(d.glob("*.c")):
        return f"no C sources in fmus/{MODELS[mid]}"
    return None


def build_native(pyfmus: dict, out_dir: Path, targets, mids=None) -> dict:
    """Build the native FMU of every model in ``mids`` (default: all with C sources) from
    the Python-flavour FMUs ``pyfmus`` ({modelIdentifier: path}), in parallel threads (the
    work is zig subprocesses).  Returns {mid: Path | str}: the FMU, or the build error."""
    from dualcrane.fmu import native

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    todo = [m for m in (mids or MODELS) if missing_sources(m) is None]

    def one(mid):
        ref = pyfmus.get(mid)
        if ref is None:
            return mid, f"no Python-flavour {mid}.fmu was built (needed for the modelDescription)"
        try:
            return mid, native.build_native_fmu(FMUS / MODELS[mid], ref, out_dir / f"{mid}.fmu", tuple(targets))
        except native.NativeBuildError as exc:
            return mid, f"{type(exc).__name__}: {exc}"

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        return dict(pool.map(one, todo))


# ======================================================================================
# binaries: headers parsed here
# ======================================================================================
def _cstr(data: bytes, off: int) -> str:
    end = data.index(b"\0", off)
    return data[off:end].decode("utf-8", "replace")


def elf_info(data: bytes) -> dict:
    """A 64-bit little-endian ELF shared object: machine, NEEDED, RPATH/RUNPATH, exported
    (defined global/weak default-visibility dynamic) symbols, imported symbols and the
    symbol versions required from each library (verneed)."""
    assert data[:4] == b"\x7fELF", "not an ELF file"
    assert data[4] == 2 and data[5] == 1, "not ELFCLASS64 little-endian"
    (e_type, e_machine, _v, _entry, _phoff, e_shoff, _flags, _ehsize, _phentsize, _phnum, e_shentsize, e_shnum,
     _shstrndx) = struct.unpack_from("<HHIQQQIHHHHHH", data, 16)
    secs = [struct.unpack_from("<IIQQQQIIQQ", data, e_shoff + i * e_shentsize) for i in range(e_shnum)]
    by_type = {}
    for s in secs:
        by_type.setdefault(s[1], []).append(s)

    def strtab(index):
        s = secs[index]
        return data[s[4]:s[4] + s[5]]

    info = {"type": e_type, "machine": e_machine, "needed": [], "rpath": [], "exports": [], "imports": [],
            "verneed": {}}
    for s in by_type.get(6, []):  # SHT_DYNAMIC
        strs = strtab(s[6])
        for off in range(s[4], s[4] + s[5], 16):
            tag, val = struct.unpack_from("<qQ", data, off)
            if tag == 0:
                break
            if tag == 1:  # DT_NEEDED
                info["needed"].append(_cstr(strs, val))
            elif tag in (15, 29):  # DT_RPATH, DT_RUNPATH
                info["rpath"].append(_cstr(strs, val))
    for s in by_type.get(11, []):  # SHT_DYNSYM
        strs = strtab(s[6])
        for off in range(s[4] + 24, s[4] + s[5], 24):  # entry 0 is the null symbol
            st_name, st_info, st_other, st_shndx, _value, _size = struct.unpack_from("<IBBHQQ", data, off)
            name, bind = _cstr(strs, st_name), st_info >> 4
            if st_shndx == 0:
                info["imports"].append(name)
            elif bind in (1, 2) and (st_other & 3) == 0:  # GLOBAL/WEAK, STV_DEFAULT
                info["exports"].append(name)
    for s in by_type.get(0x6FFFFFFE, []):  # SHT_GNU_verneed
        strs = strtab(s[6])
        off = s[4]
        while True:
            _ver, cnt, vn_file, vn_aux, vn_next = struct.unpack_from("<HHIII", data, off)
            names, a = [], off + vn_aux
            for _ in range(cnt):
                _hash, _fl, _other, vna_name, vna_next = struct.unpack_from("<IHHII", data, a)
                names.append(_cstr(strs, vna_name))
                a += vna_next
            info["verneed"][_cstr(strs, vn_file)] = names
            if not vn_next:
                break
            off += vn_next
    return info


def _version_tuple(v: str) -> tuple:
    return tuple(int(x) for x in re.findall(r"\d+", v))


def glibc_versions(info: dict) -> list[str]:
    """Every GLIBC_x.y version the object requires (any library)."""
    return sorted({v for names in info["verneed"].values() for v in names if v.startswith("GLIBC_")},
                  key=lambda v: _version_tuple(v))


def pe_info(data: bytes) -> dict:
    """A PE32+ DLL: machine, characteristics, imported DLLs (with their functions),
    delay-loaded DLLs, exported names."""
    assert data[:2] == b"MZ", "not a PE file"
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    assert data[pe:pe + 4] == b"PE\0\0", "no PE signature"
    machine, nsec, _ts, _ps, _ns, opt_size, chars = struct.unpack_from("<HHIIIHH", data, pe + 4)
    opt = pe + 24
    magic = struct.unpack_from("<H", data, opt)[0]
    assert magic == 0x20B, "not PE32+"
    n_dirs = struct.unpack_from("<I", data, opt + 108)[0]
    dirs = [struct.unpack_from("<II", data, opt + 112 + 8 * i) for i in range(n_dirs)]
    sections = []
    sh = opt + opt_size
    for i in range(nsec):
        name, vsize, va, rsize, rptr = struct.unpack_from("<8sIIII", data, sh + 40 * i)
        sections.append((va, max(vsize, rsize), rptr))

    def off(rva):
        for va, size, rptr in sections:
            if va <= rva < va + size:
                return rva - va + rptr
        raise ValueError(f"RVA {rva:#x} in no section")

    info = {"machine": machine, "dll": bool(chars & 0x2000), "imports": {}, "delay_imports": [], "exports": []}
    exp_rva, exp_size = dirs[0]
    if exp_rva:
        e = off(exp_rva)
        (_c, _t, _mj, _mn, _name, _base, _nfun, nnames, _afun, anames, _aord) = struct.unpack_from("<IIHHIIIIIII",
                                                                                                  data, e)
        info["exports"] = [_cstr(data, off(struct.unpack_from("<I", data, off(anames) + 4 * i)[0]))
                           for i in range(nnames)]
    imp_rva, _ = dirs[1]
    if imp_rva:
        d = off(imp_rva)
        while True:
            oft, _t, _f, name_rva, ft = struct.unpack_from("<IIIII", data, d)
            if not (oft or name_rva or ft):
                break
            funcs, t = [], off(oft or ft)
            while True:
                thunk = struct.unpack_from("<Q", data, t)[0]
                if not thunk:
                    break
                funcs.append(f"#{thunk & 0xFFFF}" if thunk >> 63 else _cstr(data, off(thunk & 0x7FFFFFFF) + 2))
                t += 8
            info["imports"][_cstr(data, off(name_rva))] = funcs
            d += 20
    if n_dirs > 13 and dirs[13][0]:  # delay-load import descriptors
        d = off(dirs[13][0])
        while True:
            vals = struct.unpack_from("<8I", data, d)
            if not any(vals):
                break
            info["delay_imports"].append(_cstr(data, off(vals[1])))
            d += 32
    return info


_CPU = {0x01000007: "x86_64", 0x0100000C: "arm64"}
_LC_DYLIBS = {0xC: "load", 0x80000018: "weak", 0x8000001F: "reexport", 0x20: "lazy", 0x80000023: "upward"}


def _uleb(data: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        b = data[i]
        i += 1
        result |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return result, i


def _export_trie(data: bytes) -> list[str]:
    out = []

    def walk(node, prefix, depth=0):
        assert depth < 1000
        size, i = _uleb(data, node)
        if size:
            out.append(prefix)
        i += size
        nchild = data[i]
        i += 1
        for _ in range(nchild):
            end = data.index(b"\0", i)
            edge = data[i:end].decode()
            child, i = _uleb(data, end + 1)
            walk(child, prefix + edge, depth + 1)

    if data:
        walk(0, "")
    return out


def macho_slice_info(data: bytes) -> dict:
    magic, cputype, _sub, filetype, ncmds, _size, _flags, _res = struct.unpack_from("<IiiIIIII", data, 0)
    assert magic == 0xFEEDFACF, "not a 64-bit little-endian Mach-O slice"
    info = {"arch": _CPU.get(cputype & 0xFFFFFFFF, hex(cputype)), "filetype": filetype, "dylibs": [],
            "rpaths": [], "code_signature": False, "exports_trie": None, "exports_symtab": []}
    off = 32
    for _ in range(ncmds):
        cmd, cmdsize = struct.unpack_from("<II", data, off)
        if cmd in _LC_DYLIBS:
            name_off = struct.unpack_from("<I", data, off + 8)[0]
            info["dylibs"].append((_LC_DYLIBS[cmd], _cstr(data, off + name_off)))
        elif cmd == 0x8000001C:  # LC_RPATH
            info["rpaths"].append(_cstr(data, off + struct.unpack_from("<I", data, off + 8)[0]))
        elif cmd == 0x1D:  # LC_CODE_SIGNATURE
            info["code_signature"] = True
        elif cmd in (0x22, 0x80000022):  # LC_DYLD_INFO(_ONLY)
            eoff, esize = struct.unpack_from("<II", data, off + 40)
            info["exports_trie"] = _export_trie(data[eoff:eoff + esize])
        elif cmd == 0x80000033:  # LC_DYLD_EXPORTS_TRIE
            eoff, esize = struct.unpack_from("<II", data, off + 8)
            info["exports_trie"] = _export_trie(data[eoff:eoff + esize])
        elif cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _strsize = struct.unpack_from("<IIII", data, off + 8)
            for k in range(nsyms):
                strx, ntype, _sect, _desc, _val = struct.unpack_from("<IBBHQ", data, symoff + 16 * k)
                if ntype & 0x01 and (ntype & 0x0E) == 0x0E:  # N_EXT, N_SECT
                    info["exports_symtab"].append(_cstr(data, stroff + strx))
        off += cmdsize
    return info


def macho_info(data: bytes) -> dict:
    """{'universal': bool, 'slices': [slice info]} of a (fat) Mach-O file."""
    if struct.unpack_from(">I", data, 0)[0] == 0xCAFEBABE:
        n = struct.unpack_from(">I", data, 4)[0]
        slices = []
        for i in range(n):
            _cpu, _sub, offset, size, _align = struct.unpack_from(">IIIII", data, 8 + 20 * i)
            slices.append(macho_slice_info(data[offset:offset + size]))
        return {"universal": True, "slices": slices}
    return {"universal": False, "slices": [macho_slice_info(data)]}


def fmu_binary(fmu: Path, platform: str) -> tuple[str, bytes] | None:
    """(zip member name, bytes) of the FMU's binary for ``platform``, or None."""
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith(f"binaries/{platform}/")]
        mid = fmu.stem
        want = f"binaries/{platform}/{mid}.{PLATFORMS[platform]}"
        return (want, z.read(want)) if want in names else None


# ======================================================================================
# driving an FMU through fmpy
# ======================================================================================
class FMUFile:
    """A model description + one extraction of an FMU, shared by its instances."""

    _cache: dict = {}

    def __init__(self, path):
        from fmpy import extract, read_model_description
        self.path = Path(path)
        self.md = read_model_description(str(path))
        self.unzip = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.mid = self.md.coSimulation.modelIdentifier

    @classmethod
    def get(cls, path) -> "FMUFile":
        key = str(Path(path).resolve())
        if key not in cls._cache:
            cls._cache[key] = cls(path)
        return cls._cache[key]

    def names(self, causality, typ=None):
        return [v.name for v in self.md.modelVariables if v.causality == causality and (typ is None or v.type == typ)]

    @property
    def outputs(self):
        return self.names("output", "Real")

    @property
    def inputs(self):
        return self.names("input", "Real")

    @classmethod
    def cleanup(cls):
        for f in cls._cache.values():
            shutil.rmtree(f.unzip, ignore_errors=True)
        cls._cache.clear()


class Slave:
    """One fmpy FMU2Slave with its own logger (no fmpy logger proxy: that keeps one Python
    logger per process) and typed set/get by name."""

    def __init__(self, path, name="inst", logging_on=True):
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        self.file = FMUFile.get(path)
        self.vars = self.file.vars
        self.log = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=self.file.md.guid, unzipDirectory=self.file.unzip, modelIdentifier=self.file.mid,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self.freed = False

    def _log(self, env, name, status, category, message):
        self.log.append((int(status), message.decode("utf-8", "replace").replace("%%", "%")))

    def vrs(self, names):
        return [self.vars[n].valueReference for n in names]

    def set(self, values: dict):
        groups = {}
        for k, x in values.items():
            groups.setdefault(self.vars[k].type, []).append((self.vars[k].valueReference, x))
        for typ, items in groups.items():
            vr = [v for v, _ in items]
            if typ == "Real":
                self.fmu.setReal(vr, [float(x) for _, x in items])
            elif typ == "Integer":
                self.fmu.setInteger(vr, [int(x) for _, x in items])
            elif typ == "Boolean":
                self.fmu.setBoolean(vr, [bool(x) for _, x in items])
            else:
                self.fmu.setString(vr, [str(x) for _, x in items])

    def set_reals(self, vrs, values):
        self.fmu.setReal(vrs, [float(x) for x in values])

    def get_reals(self, vrs):
        return self.fmu.getReal(vrs)

    def get(self, name):
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            return self.fmu.getReal(vr)[0]
        if v.type == "Integer":
            return self.fmu.getInteger(vr)[0]
        if v.type == "Boolean":
            return bool(self.fmu.getBoolean(vr)[0])
        return self.fmu.getString(vr)[0].decode()

    def free(self):
        if self.freed:
            return
        self.freed = True
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 -- an instance in the error state may refuse
            pass
        self.fmu.freeInstance()


# ---- the cases: shipped parameter sets + seeded inputs ------------------------------
#: component of the shipped systems whose parameter set each model takes
COMPONENT = {"LuffActuator": "luff1", "HoistActuator": "hoist1", "HoldController": "ik", "DualCranePlant": "plant",
             "IKController": "ik", "ShipMotion": "ship"}


def parameter_set(set_name: str) -> Path:
    hits = sorted(SYSTEMS.glob(f"*/parameters/{set_name}"))
    assert len(hits) == 1, f"parameter set {set_name!r}: {hits}"
    return hits[0]


def read_parameters(set_name: str, component: str) -> dict:
    """{name: value} of systems/*/parameters/<set_name>/<component>.ssv (empty if none)."""
    from dualcrane.cosim import ssp
    f = parameter_set(set_name) / f"{component}.ssv"
    return {p.name: p.value for p in ssp.read_ssv(f)} if f.is_file() else {}


def scenario_step(set_name: str) -> float:
    """The stepSize of the set's dualcrane.scenario annotation (0.01 s if none)."""
    for f in sorted(parameter_set(set_name).glob("*.ssv")):
        m = re.search(r'stepSize="([^"]+)"', f.read_text(encoding="utf-8"))
        if m:
            return float(m.group(1))
    return 0.01


def shipped_sets() -> list[str]:
    return sorted(p.name for p in SYSTEMS.glob("*/parameters/*") if p.is_dir())


class Smooth:
    """A seeded smooth signal: sum of ``n`` sinusoids (value, first and second derivative)."""

    def __init__(self, rng, amp, f_lo=0.05, f_hi=0.8, n=3):
        self.a = amp * rng.uniform(0.3, 1.0, n) / n
        self.w = 2 * np.pi * rng.uniform(f_lo, f_hi, n)
        self.p = rng.uniform(0, 2 * np.pi, n)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)[:, None]
        ph = self.w * t + self.p
        s, c = np.sin(ph), np.cos(ph)
        return (s * self.a).sum(1), (c * self.a * self.w).sum(1), (-s * self.a * self.w ** 2).sum(1)


#: Outputs that are round-off by construction, and the input whose peak is the scale of
#: their error: the plant's residual1/2 are the cable-length constraint residuals after
#: the projection (|residual| ~ eps x the cable length, ~1e-15 m): a relative comparison
#: against their own peak compares noise with noise, so they are compared relative to
#: the cable length they constrain.
ROUNDOFF_OUTPUTS = {"DualCranePlant": {"residual1": "Lh1", "residual2": "Lh2"}}


@dataclass
class Case:
    mid: str
    label: str
    params: dict
    times: np.ndarray  # communication points t_0 .. t_n (n steps)
    inputs: dict = field(default_factory=dict)  # input name -> values at t_0 .. t_{n-1} (set before each step)
    #: output -> the scale of its difference when the output itself is round-off by
    #: construction (see ROUNDOFF_OUTPUTS)
    scales: dict = field(default_factory=dict)

    @property
    def steps(self):
        return len(self.times) - 1


def make_case(mid: str, set_name: str, steps: int, seed: int, vary_h: bool = True) -> Case:
    """The shipped parameter set ``set_name`` of the model's component and seeded inputs:
    smooth random motion around the set's operating point (scaled with the rig: the lab
    model is 1/32) plus white noise on the controllers' measurements, and (vary_h) 20 % of
    the steps at another step size."""
    rng = np.random.default_rng(seed)
    comp = COMPONENT[mid]
    params = read_parameters(set_name, comp)
    h0 = scenario_step(set_name)
    h = np.full(steps, h0)
    if vary_h:
        pick = rng.random(steps) < 0.2
        h[pick] = h0 * rng.choice([0.1, 0.25, 0.5, 2.0], int(pick.sum()))
    times = np.concatenate([[0.0], np.cumsum(h)])
    t = times[:-1]
    plant = read_parameters(set_name, "plant")
    L = float(plant.get("ds1", 36.0)) / 36.0  # length scale of the rig
    fs = 1.0 / math.sqrt(L)  # Froude: frequencies scale with 1 / sqrt(length)
    luff = [float(read_parameters(set_name, f"luff{i}").get("position0", math.pi / 4)) for i in (1, 2)]
    hoist = [float(read_parameters(set_name, f"hoist{i}").get("position0", 19.0 * L)) for i in (1, 2)]
    inputs = {}

    def smooth(name, base, amp, dname=None, ddname=None, noise=0.0):
        v, d, dd = Smooth(rng, amp, 0.05 * fs, 0.8 * fs)(t)
        inputs[name] = base + v + noise * rng.standard_normal(len(t))
        if dname:
            inputs[dname] = d
        if ddname:
            inputs[ddname] = dd

    if mid in ("LuffActuator", "HoistActuator"):
        amp = 0.05 if mid == "LuffActuator" else 0.2 * L
        smooth("rate_command", 0.0, amp, "rate_command_dot", noise=0.1 * amp)
        inputs["rate_command_dot"] *= rng.random(len(t)) < 0.5  # first-order hold on half of the steps
    elif mid == "DualCranePlant":
        for q, amp in (("x_s", 0.5 * L), ("z_s", 0.5 * L), ("theta_s", 0.03)):
            smooth(q, 0.0, amp, f"{q}_dot", f"{q}_ddot")
        for i in (1, 2):
            smooth(f"beta{i}", luff[i - 1], 0.005, f"beta{i}_dot", f"beta{i}_ddot")
            smooth(f"Lh{i}", hoist[i - 1], 0.05 * L, f"Lh{i}_dot", f"Lh{i}_ddot")
    elif mid in ("IKController", "HoldController"):
        for q, amp in (("x_s", 0.5 * L), ("z_s", 0.5 * L), ("theta_s", 0.03)):
            smooth(q, 0.0, amp, f"{q}_dot", f"{q}_ddot")
        for i in (1, 2):
            smooth(f"beta{i}", luff[i - 1], 0.01, f"beta{i}_dot", noise=1e-4)
            smooth(f"Lh{i}", hoist[i - 1], 0.1 * L, f"Lh{i}_dot", noise=1e-3 * L)
        x0, z0, th0 = (float(plant.get(k, d)) for k, d in (("payload_x0", 0.0), ("payload_z0", -5.0 * L),
                                                             ("payload_theta0", 0.0)))
        smooth("payload_x", x0, 0.05 * L, "payload_x_dot", noise=1e-4 * L)
        smooth("payload_z", z0, 0.05 * L, "payload_z_dot", noise=1e-4 * L)
        smooth("payload_theta", th0, 0.005, "payload_theta_dot", noise=1e-5)
        smooth("x8_dot_cmd", 0.0, 0.01 * L)
        smooth("z8_dot_cmd", 0.0, 0.01 * L)
    scales = {out: float(np.max(np.abs(inputs[src]))) for out, src in ROUNDOFF_OUTPUTS.get(mid, {}).items()}
    return Case(mid, f"{set_name} seed {seed}", params, times, inputs, scales)


@dataclass
class Run:
    outputs: list
    rows: np.ndarray  # [k] = outputs read ... (see drive)
    labels: list  # what each row is: "init", "exit", "pre k", "post k"
    error: tuple | None = None  # (call, status) of the FMI call that failed
    log: list = field(default_factory=list)


class Driver:
    """One instance of the FMU ``path`` running ``case`` step by step (see drive)."""

    def __init__(self, path, case: Case, name="inst", pre_reads=True):
        self.s = Slave(path, name)
        self.case, self.pre_reads = case, pre_reads
        self.outputs = self.s.file.outputs
        self.ovr = self.s.vrs(self.outputs)
        self.in_names = [n for n in case.inputs if n in self.s.vars]
        self.ivr = self.s.vrs(self.in_names)
        self.table = (np.array([case.inputs[n] for n in self.in_names]).T if self.in_names
                      else np.zeros((case.steps, 0)))
        self.rows, self.labels, self.error, self.k = [], [], None, 0

    def _call(self, what, fn, *args):
        from fmpy.fmi1 import FMICallException
        if self.error:
            return False
        try:
            fn(*args)
            return True
        except FMICallException as exc:
            self.error = (what, int(getattr(exc, "status", -1)))
            return False

    def _read(self, label):
        from fmpy.fmi1 import FMICallException
        try:
            self.rows.append(self.s.get_reals(self.ovr))
            self.labels.append(label)
        except FMICallException as exc:
            self.error = ("fmi2GetReal", int(getattr(exc, "status", -1)))

    def start(self):
        s, c = self.s, self.case
        if (self._call("fmi2SetupExperiment", lambda: s.fmu.setupExperiment(startTime=float(c.times[0])))
                and self._call("fmi2EnterInitializationMode", s.fmu.enterInitializationMode)
                and self._call("fmi2Set* (parameters)", s.set, c.params)
                and (not self.in_names or self._call("fmi2SetReal (inputs)", s.set_reals, self.ivr, self.table[0]))):
            self._read("init")
            if self._call("fmi2ExitInitializationMode", s.fmu.exitInitializationMode):
                self._read("exit")
        return self

    @property
    def done(self):
        return self.error is not None or self.k >= self.case.steps

    def step(self):
        """Step k: inputs, read ("pre k"), doStep, read ("post k")."""
        if self.done:
            return
        k, s = self.k, self.s
        t, h = float(self.case.times[k]), float(self.case.times[k + 1] - self.case.times[k])
        if self.in_names and not self._call("fmi2SetReal (inputs)", s.set_reals, self.ivr, self.table[k]):
            return
        if self.pre_reads:
            self._read(f"pre {k}")
        if self._call(f"fmi2DoStep({t!r}, {h!r})",
                      lambda: s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)):
            self._read(f"post {k}")
        self.k += 1

    def finish(self) -> "Run":
        log = list(self.s.log)
        self.s.free()
        return Run(self.outputs, np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.outputs)),
                   self.labels, self.error, log)


def drive(path, case: Case, name="inst", pre_reads=True) -> "Run":
    """Run ``case`` on one instance of the FMU ``path``: setupExperiment(t0), enter
    initialization, set the parameters and the first inputs, read every Real output
    ("init"), exit initialization, read ("exit"); then per step k: set the inputs, read
    ("pre k": direct feedthrough / extrapolated values, what a Jacobi master sees), doStep,
    read ("post k").  A failing FMI call ends the run (``error`` = (call, status))."""
    d = Driver(path, case, name, pre_reads).start()
    while not d.done:
        d.step()
    return d.finish()


def drive_interleaved(path, cases, names=None) -> list:
    """Several instances of one FMU in this process, stepped in turn (step k of every
    instance before step k + 1 of any)."""
    ds = [Driver(path, c, (names or [f"inst{i}" for i in range(len(cases))])[i]).start()
          for i, c in enumerate(cases)]
    while not all(d.done for d in ds):
        for d in ds:
            d.step()
    return [d.finish() for d in ds]


def compare_runs(a: Run, b: Run, scales=None) -> dict:
    """{output: (max |a - b| / scale, scale, label of the worst row)} over the rows both
    have; scale = the output's peak |b| over the run (the pointwise relative difference of
    a value that is round-off around 0, e.g. a settled acceleration, means nothing), or
    ``scales[output]`` if given (Case.scales).  A differing NaN pattern is reported as inf."""
    n = min(len(a.rows), len(b.rows))
    out = {}
    for j, name in enumerate(a.outputs):
        x, y = a.rows[:n, j], b.rows[:n, j]
        if not np.array_equal(np.isnan(x), np.isnan(y)):
            k = int(np.argmax(np.isnan(x) != np.isnan(y)))
            out[name] = (math.inf, math.nan, a.labels[k])
            continue
        fin = ~np.isnan(y)
        if not fin.any():
            out[name] = (0.0, 0.0, "")
            continue
        d = np.where(fin, np.abs(x - y), 0.0)
        scale = float(np.max(np.abs(y[fin])))
        if scales and name in scales:
            scale = max(scale, scales[name])
        k = int(np.argmax(d))
        err = float(d[k]) / scale if scale > 0 else (0.0 if d[k] == 0 else math.inf)
        out[name] = (err, scale, a.labels[k])
    return out


def same_run_exactly(a: Run, b: Run) -> bool:
    return a.rows.shape == b.rows.shape and np.array_equal(a.rows, b.rows, equal_nan=True) and a.error == b.error


# ======================================================================================
# the C host
# ======================================================================================
def c_compiler() -> list[str] | None:
    """The system C compiler ($CC, cc, gcc, clang), else zig's cc (a dependency)."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand.split()[0]):
            return cand.split()
    try:
        import ziglang  # noqa: F401
    except ImportError:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def build_host(out: Path) -> Path:
    cc = c_compiler()
    assert cc, "no C compiler (cc / gcc / clang) and no ziglang package"
    cmd = [*cc, "-std=c99", "-O1", "-Wall", "-Wextra", "-o", str(out), str(C_HOST), "-ldl", "-lpthread", "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0 and out.is_file(), f"{' '.join(cmd)}\n{res.stdout}{res.stderr}"
    return out


def host_args(f: FMUFile, case: Case, input_file: Path) -> list[str]:
    """The native_host options that run ``case``: typed parameters, the inputs file, every
    Real output."""
    args = []
    for k, x in case.params.items():
        v = f.vars[k]
        if v.type == "Real":
            args += ["-p", f"{v.valueReference}={float(x)!r}"]
        elif v.type == "Integer":
            args += ["-i", f"{v.valueReference}={int(x)}"]
        elif v.type == "Boolean":
            args += ["-b", f"{v.valueReference}={int(bool(x))}"]
        else:
            args += ["-s", f"{v.valueReference}={x}"]
    write_inputs(f, case, input_file)
    args += ["-U", str(input_file)]
    for name in f.outputs:
        args += ["-o", str(f.vars[name].valueReference)]
    return args


def write_inputs(f: FMUFile, case: Case, path: Path) -> None:
    """The inputs file of native_host: line 1 the value references, then per step the step
    size and the values (repr: exact round trip)."""
    names = [n for n in case.inputs if n in f.vars]
    lines = [" ".join(str(f.vars[n].valueReference) for n in names) or "-"]
    for k in range(case.steps):
        h = float(case.times[k + 1] - case.times[k])
        lines.append(" ".join([repr(h)] + [repr(float(case.inputs[n][k])) for n in names]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def parse_host_output(text: str) -> dict:
    """{'env': int, 'maps': [...], 'instances': {k: {'rows': array, 'labels': [...],
    'status': [...], 'log': [...]}}} of native_host's output."""
    res = {"env": None, "maps": [], "instances": {}}
    for line in text.splitlines():
        parts = line.split(" ")
        if parts[0] == "env":
            res["env"] = int(parts[1])
        elif parts[0] == "map":
            res["maps"].append(" ".join(parts[1:]))
        elif parts[0] in ("init", "exit", "pre", "post", "status", "log"):
            k = int(parts[1])
            inst = res["instances"].setdefault(k, {"rows": [], "labels": [], "status": [], "log": []})
            if parts[0] == "status":
                inst["status"].append(" ".join(parts[2:]))
            elif parts[0] == "log":
                inst["log"].append(" ".join(parts[2:]))
            elif parts[0] in ("init", "exit"):
                inst["labels"].append(parts[0])
                inst["rows"].append([float(v) for v in parts[2:]])
            else:
                inst["labels"].append(f"{parts[0]} {parts[2]}")
                inst["rows"].append([float(v) for v in parts[3:]])
    for inst in res["instances"].values():
        inst["rows"] = np.array(inst["rows"], dtype=float)
    return res


# ======================================================================================
# whole systems
# ======================================================================================
#: Agreement of two runs of one system: relative to the signal's peak, with an absolute
#: floor for the signals that are round-off by construction (the plant's constraint
#: residuals, ~1e-15 m); the payload accelerations are (tension terms of order g) - g,
#: so their round-off scale is g, not their own small peak (as tests/interop).
SYSTEM_SCALE = {"plant.payload_x_ddot": 9.81, "plant.payload_z_ddot": 9.81, "plant.payload_theta_ddot": 9.81}
SYSTEM_ATOL = 1e-12
#: the plant's cable-length residuals |P4/6| - Lh1 are differences of two ~19 m lengths
#: (1e-13 m after the projection, up to 1e-6 m when read after the next Lh input arrived):
#: their round-off scale is the cable length (ROUNDOFF_OUTPUTS), the column named here
SYSTEM_SCALE_FROM = {"plant.residual1": "hoist1.position", "plant.residual2": "hoist2.position"}


def system_differences(a: dict, b: dict, skip=()) -> dict:
    """{column: (max |a - b|, scale)} over the columns of ``b`` but 'time' and ``skip``;
    scale = the column's peak |b| (or SYSTEM_SCALE's); two runs agree to ``rtol`` when
    every max |a - b| <= rtol * scale + SYSTEM_ATOL."""
    out = {}
    for k, y in b.items():
        if k in ("time", "_log") or k in skip:
            continue
        x, y = np.asarray(a[k], dtype=float), np.asarray(y, dtype=float)
        assert x.shape == y.shape, f"{k}: {x.shape} vs {y.shape}"
        scale = max(float(np.max(np.abs(y))) if y.size else 0.0, SYSTEM_SCALE.get(k, 0.0))
        if SYSTEM_SCALE_FROM.get(k) in b:
            scale = max(scale, float(np.max(np.abs(np.asarray(b[SYSTEM_SCALE_FROM[k]], dtype=float)))))
        out[k] = (float(np.max(np.abs(x - y))) if x.size else 0.0, scale)
    return out


def system_failures(diffs: dict, rtol: float) -> list[str]:
    return [f"{k}: max |native - python| = {e:.3g} (peak {sc:.3g}: {e / sc if sc else math.inf:.2e} relative)"
            for k, (e, sc) in sorted(diffs.items(), key=lambda kv: -kv[1][0] / (kv[1][1] or 1e-300))
            if not e <= rtol * sc + SYSTEM_ATOL]


def worst_relative(diffs: dict) -> tuple[float, str]:
    """(max |a - b| / peak, column) over the columns whose peak is well above the floor."""
    return max(((e / sc, k) for k, (e, sc) in diffs.items() if sc > 1e3 * SYSTEM_ATOL), default=(0.0, ""))


def copy_system(name: str, dest: Path, fmus: dict | None = None, hold: bool = False) -> Path:
    """systems/<name> copied to ``dest``; ``fmus`` ({modelIdentifier: path}) copied into its
    resources/; ``hold``: the ik component's source swapped to HoldController.fmu (the one
    edit of systems/README.md, "Swapping the controller")."""
    shutil.copytree(SYSTEMS / name, dest, ignore=shutil.ignore_patterns("README.md"))
    if fmus:
        (dest / "resources").mkdir(exist_ok=True)
        for mid, p in fmus.items():
            shutil.copy2(p, dest / "resources" / f"{mid}.fmu")
    if hold:
        ssd = dest / "SystemStructure.ssd"
        text = ssd.read_text(encoding="utf-8")
        old = 'source="resources/IKController.fmu"'
        assert text.count(old) == 1
        ssd.write_text(text.replace(old, 'source="resources/HoldController.fmu"'), encoding="utf-8")
    return dest
