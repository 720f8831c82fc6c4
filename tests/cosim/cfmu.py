"""Small FMI 2.0 co-simulation FMUs written in C for the master's tests, built with the
system C compiler against the FMI 2.0 headers that ship with fmpy.

They behave like FMUs exported by other tools, in the ways that matter to a master:
whether ModelStructure declares output dependencies, when parameters are read (only
before initialization, like many code generators), when outputs are computed (only on
leaving initialization), value references that are per type (Real 0 and Integer 0 are
different variables), strict state checks (a ``fixed`` parameter set after
initialization is an error), and errors reported through the logger with fmi2Error.

An FMU is described by its variables and a few C snippets (``hooks``):

* ``enter_init`` (at fmi2EnterInitializationMode), ``exit_init`` (at
  fmi2ExitInitializationMode), ``calc`` (computes the outputs; called after every
  setter, on entering and leaving initialization and after every step, unless
  ``calc_in_init=False``: then not before leaving initialization), ``step`` (in
  fmi2DoStep; ``t`` and ``h`` are the communication point and step);
* ``V(name)`` is a variable's storage (``double``, ``int`` or ``const char*``),
  ``S(i)`` the i-th of 16 doubles of scratch state, ``T`` the FMU's time;
  ``FAIL("fmt", ...)`` logs the message with fmi2Error and returns fmi2Error;
  ``TERMINATE(at)`` (in ``step``) ends the step at time ``at`` (fmi2LastSuccessfulTime)
  with fmi2Discard and fmi2Terminated true.

Everything is exported (all 34 fmi2 functions), so FMI Library based hosts (libcosim)
load them too.  Builds are cached by content in ``cache_dir``.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import fmpy

HEADERS = Path(fmpy.__file__).parent / "c-code"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
_ALL = object()


@dataclass
class Var:
    name: str
    type: str = "Real"
    causality: str = "local"
    variability: str | None = None
    start: object = None
    initial: str | None = None
    #: outputs only: None = no ``dependencies`` attribute (FMI: depends on all inputs),
    #: a list of input names = exactly those ([] = none)
    depends: list | None = None
    description: str = ""
    unit: str | None = None


@dataclass
class Model:
    identifier: str
    variables: list
    hooks: dict = field(default_factory=dict)
    calc_in_init: bool = True
    #: list outputs in ModelStructure/Outputs at all (False: an empty ModelStructure)
    structure: bool = True
    default_experiment: dict | None = None
    enumeration: dict | None = None  # {type name: {item: value}}
    #: an extra C source line (a helper function, a #define)
    prelude: str = ""


def _variability(v: Var) -> str:
    if v.variability:
        return v.variability
    if v.causality == "parameter":
        return "fixed"
    return "continuous" if v.type == "Real" else "discrete"


def _slots(model: Model):
    """{name: (array, index)} and the array sizes."""
    counts = {"r": 0, "i": 0, "b": 0, "s": 0}
    slots = {}
    for v in model.variables:
        arr = {"Real": "r", "Integer": "i", "Enumeration": "i", "Boolean": "b", "String": "s"}[v.type]
        slots[v.name] = (arr, counts[arr])
        counts[arr] += 1
    return slots, counts


def _c_value(v: Var) -> str:
    if v.type == "String":
        return "NULL" if v.start is None else '"' + str(v.start).replace("\\", "\\\\").replace('"', '\\"') + '"'
    if v.type == "Boolean":
        return "1" if v.start else "0"
    if v.type == "Real":
        return repr(float(v.start or 0.0))
    return str(int(v.start or 0))


def model_description(model: Model, guid: str) -> str:
    slots, _ = _slots(model)
    index = {v.name: i + 1 for i, v in enumerate(model.variables)}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{model.identifier}" guid="{guid}" '
             'generationTool="dualcrane tests/cosim/cfmu.py" variableNamingConvention="flat" numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{model.identifier}" canHandleVariableCommunicationStepSize="true"/>']
    units = sorted({v.unit for v in model.variables if v.unit})
    if units:
        lines.append("  <UnitDefinitions>")
        for u in units:
            lines.append(f'    <Unit name="{u}"/>')
        lines.append("  </UnitDefinitions>")
    if model.enumeration:
        lines.append("  <TypeDefinitions>")
        for tname, items in model.enumeration.items():
            lines.append(f'    <SimpleType name="{tname}"><Enumeration>')
            for item, value in items.items():
                lines.append(f'      <Item name="{item}" value="{value}"/>')
            lines.append("    </Enumeration></SimpleType>")
        lines.append("  </TypeDefinitions>")
    if model.default_experiment:
        attrs = " ".join(f'{k}="{v}"' for k, v in model.default_experiment.items())
        lines.append(f"  <DefaultExperiment {attrs}/>")
    lines.append("  <ModelVariables>")
    for v in model.variables:
        arr, i = slots[v.name]
        attrs = f'name="{v.name}" valueReference="{i}" causality="{v.causality}" variability="{_variability(v)}"'
        initial = v.initial
        if initial is None and v.start is not None and v.causality in ("local", "output"):
            initial = "exact"
        if initial:
            attrs += f' initial="{initial}"'
        if v.description:
            attrs += f" description={quoteattr(v.description)}"
        has_start = v.start is not None or v.causality in ("parameter", "input") or initial in ("exact", "approx")
        if v.causality in ("output", "local") and initial in (None, "calculated"):
            has_start = False
        tattrs = ""
        if v.type == "Enumeration":
            tattrs += f' declaredType="{next(iter(model.enumeration))}"'
        if v.unit and v.type == "Real":
            tattrs += f' unit="{v.unit}"'
        if has_start:
            start = v.start
            if start is None:
                start = "" if v.type == "String" else (False if v.type == "Boolean" else 0)
            text = ("true" if start else "false") if v.type == "Boolean" else (
                repr(float(start)) if v.type == "Real" else str(start))
            tattrs += f" start={quoteattr(text)}"
        lines.append(f"    <ScalarVariable {attrs}><{v.type}{tattrs}/></ScalarVariable>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    outs = [v for v in model.variables if v.causality == "output"]
    if model.structure and outs:
        lines.append("    <Outputs>")
        for v in outs:
            dep = ""
            if v.depends is not None:
                dep = f' dependencies="{" ".join(str(index[d]) for d in v.depends)}"'
            lines.append(f'      <Unknown index="{index[v.name]}"{dep}/>')
        lines.append("    </Outputs>")
        init = [v for v in outs if v.initial in (None, "calculated") and v.start is None]
        if init:
            lines.append("    <InitialUnknowns>")
            for v in init:
                lines.append(f'      <Unknown index="{index[v.name]}"/>')
            lines.append("    </InitialUnknowns>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


_TEMPLATE = r"""
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define NR @NR@
#define NI @NI@
#define NB @NB@
#define NS @NS@
enum { M_INST, M_INIT, M_STEP, M_TERM };

typedef struct {
    double r[NR + 1];
    int i[NI + 1];
    int b[NB + 1];
    char *s[NS + 1];
    double scratch[16];
    double time;
    int mode;
    int terminated;  /* fmi2GetBooleanStatus(fmi2Terminated); a step hook sets it (TERMINATE) */
    char *name;
    fmi2CallbackFunctions cb;
} M;

static const int fixed_r[NR + 1] = {@FIXED_R@};
static const int fixed_i[NI + 1] = {@FIXED_I@};
static const int fixed_b[NB + 1] = {@FIXED_B@};
static const int fixed_s[NS + 1] = {@FIXED_S@};
static const int output_r[NR + 1] = {@OUT_R@};
static const int output_i[NI + 1] = {@OUT_I@};
static const int output_b[NB + 1] = {@OUT_B@};
static const int output_s[NS + 1] = {@OUT_S@};

static void logmsg(M *m, fmi2Status st, const char *cat, const char *fmt, ...) {
    char buf[1024], esc[2100];
    va_list ap;
    size_t j = 0;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (size_t k = 0; buf[k] && j < sizeof esc - 2; k++) {
        if (buf[k] == '%') esc[j++] = '%';
        esc[j++] = buf[k];
    }
    esc[j] = 0;
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, st, cat, esc);
}

#define V(n) V_##n
@DEFINES@
#define S(k) (m->scratch[k])
#define T (m->time)
/* in a step hook: the FMU reached time `at` (its fmi2LastSuccessfulTime) and asks to end the simulation */
#define TERMINATE(at) do { m->time = (at); m->terminated = 1; calc(m); return fmi2Discard; } while (0)
#define FAIL(...) do { logmsg(m, fmi2Error, "logStatusError", __VA_ARGS__); return fmi2Error; } while (0)

@PRELUDE@

static fmi2Status calc(M *m) {
    if (m->mode == M_INST) return fmi2OK;
    if (!@CALC_IN_INIT@ && m->mode == M_INIT) return fmi2OK;
    {
@CALC@
    }
    return fmi2OK;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    M *m;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, "@GUID@") != 0) return NULL;
    m = (M *)calloc(1, sizeof(M));
    m->name = strdup(name ? name : "?");
    if (cb) m->cb = *cb;
@INIT_VALUES@
    m->mode = M_INST;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    M *m = (M *)c;
    int k;
    if (!m) return;
    for (k = 0; k < NS; k++) free(m->s[k]);
    free(m->name);
    free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    M *m = (M *)c;
    if (m->mode != M_INST) FAIL("fmi2SetupExperiment: not in the instantiated state");
    m->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    M *m = (M *)c;
    if (m->mode != M_INST) FAIL("fmi2EnterInitializationMode: not in the instantiated state");
    m->mode = M_INIT;
    {
@ENTER_INIT@
    }
    return calc(m);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    M *m = (M *)c;
    if (m->mode != M_INIT) FAIL("fmi2ExitInitializationMode: not in initialization mode");
    {
@EXIT_INIT@
    }
    m->mode = M_STEP;
    return calc(m);
}

fmi2Status fmi2Terminate(fmi2Component c) { ((M *)c)->mode = M_TERM; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

#define CHECK_VR(n, N) if (vr[k] >= (N)) FAIL("value reference %u out of range", vr[k])
#define CHECK_SET(fixed, out, what) \
    if ((out)[vr[k]]) FAIL("%s: cannot set an output (vr %u)", what, vr[k]); \
    if (m->mode == M_STEP && (fixed)[vr[k]]) FAIL("%s: vr %u is a fixed parameter, it cannot be set after initialization", what, vr[k])

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NR); v[k] = m->r[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NI); v[k] = m->i[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NB); v[k] = m->b[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NS); v[k] = m->s[vr[k]] ? m->s[vr[k]] : ""; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NR); CHECK_SET(fixed_r, output_r, "fmi2SetReal"); m->r[vr[k]] = v[k]; }
    return calc(m);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NI); CHECK_SET(fixed_i, output_i, "fmi2SetInteger"); m->i[vr[k]] = v[k]; }
    return calc(m);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(k, NB); CHECK_SET(fixed_b, output_b, "fmi2SetBoolean"); m->b[vr[k]] = v[k] ? 1 : 0; }
    return calc(m);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    M *m = (M *)c; size_t k;
    for (k = 0; k < n; k++) {
        CHECK_VR(k, NS); CHECK_SET(fixed_s, output_s, "fmi2SetString");
        free(m->s[vr[k]]);
        m->s[vr[k]] = strdup(v[k] ? v[k] : "");
    }
    return calc(m);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    M *m = (M *)c;
    if (m->mode != M_STEP) FAIL("fmi2DoStep: not in step mode");
    {
@STEP@
    }
    m->time = t + h;
    return calc(m);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { *v = ((M *)c)->time; return fmi2OK; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { *v = s == fmi2Terminated && ((M *)c)->terminated; return fmi2OK; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Discard; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
"""


def c_source(model: Model, guid: str) -> str:
    slots, counts = _slots(model)
    defines = []
    init = []
    flags = {k: [0] * (counts[k] + 1) for k in counts}
    outs = {k: [0] * (counts[k] + 1) for k in counts}
    for v in model.variables:
        arr, i = slots[v.name]
        defines.append(f"#define V_{v.name} (m->{arr}[{i}])")
        if arr == "s":
            init.append(f"    m->s[{i}] = strdup({_c_value(v) if v.start is not None else chr(34) * 2});")
        else:
            init.append(f"    m->{arr}[{i}] = {_c_value(v)};")
        if v.causality == "parameter" and _variability(v) == "fixed":
            flags[arr][i] = 1
        if v.causality == "output":
            outs[arr][i] = 1
    rep = {
        "@NR@": str(counts["r"]), "@NI@": str(counts["i"]), "@NB@": str(counts["b"]), "@NS@": str(counts["s"]),
        "@GUID@": guid, "@DEFINES@": "\n".join(defines), "@INIT_VALUES@": "\n".join(init),
        "@CALC_IN_INIT@": "1" if model.calc_in_init else "0", "@PRELUDE@": model.prelude,
        "@CALC@": model.hooks.get("calc", ""), "@ENTER_INIT@": model.hooks.get("enter_init", ""),
        "@EXIT_INIT@": model.hooks.get("exit_init", ""), "@STEP@": model.hooks.get("step", ""),
    }
    for arr, key in (("r", "R"), ("i", "I"), ("b", "B"), ("s", "S")):
        rep[f"@FIXED_{key}@"] = ", ".join(map(str, flags[arr]))
        rep[f"@OUT_{key}@"] = ", ".join(map(str, outs[arr]))
    text = _TEMPLATE
    for k, v in rep.items():
        text = text.replace(k, v)
    return text


def build(model: Model, out_dir: Path, cache_dir: Path | None = None, cc: str = "cc") -> Path:
    """Compile ``model`` into ``out_dir/<identifier>.fmu`` (cached by content)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    key = hashlib.sha256(repr((Path(__file__).read_bytes(), model.identifier, model.variables, sorted(model.hooks.items()), model.calc_in_init,
                               model.structure, model.default_experiment, model.enumeration,
                               model.prelude)).encode()).hexdigest()[:16]
    guid = str(uuid.UUID(key + key))
    cache_dir = Path(cache_dir or out_dir / ".cfmu-cache")
    cached = cache_dir / f"{model.identifier}-{key}.fmu"
    target = out_dir / f"{model.identifier}.fmu"
    if not cached.exists():
        work = cache_dir / f"build-{key}"
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        src = work / f"{model.identifier}.c"
        src.write_text(c_source(model, guid))
        so = work / f"{model.identifier}.so"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", "-fvisibility=default", f"-I{HEADERS}", str(src), "-o",
                        str(so), "-lm"], check=True, capture_output=True, text=True)
        tmp = cache_dir / f".{cached.name}.tmp"
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", model_description(model, guid))
            zf.write(so, f"binaries/linux64/{model.identifier}.so")
            zf.write(src, f"sources/{model.identifier}.c")
        tmp.replace(cached)
        shutil.rmtree(work, ignore_errors=True)
    if target.resolve() != cached.resolve():
        shutil.copy2(cached, target)
    return target


# --------------------------------------------------------------------------------------
# SSP systems of such FMUs
# --------------------------------------------------------------------------------------
_SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
             'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
             'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
             'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="{name}">\n')


def _ssp_type(v: Var) -> str:
    return "Integer" if v.type == "Enumeration" else v.type


def _value_text(typ, value):
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Real":
        return repr(float(value))
    return str(value)


def write_system(folder, components: dict, connections=(), parameters=None, *, name="test", stop_time=None,
                 step=None, cache_dir=None, ssd_name="SystemStructure.ssd", enumeration_connectors=False) -> Path:
    """folder/SystemStructure.ssd with the FMUs of ``components`` ({instance: Model}) under
    folder/resources/; ``connections``: 'a.y -> b.u' strings; ``parameters``: {'a.k': value}
    as inline bindings on the components (the type is the variable's).  Returns folder."""
    folder = Path(folder)
    res = folder / "resources"
    for inst, model in components.items():
        build(model, res, cache_dir=cache_dir)
    params = {}
    for key, value in (parameters or {}).items():
        inst, _, var = key.partition(".")
        params.setdefault(inst, []).append((var, value))
    out = [_SSD_HEAD.format(name=name), f'  <ssd:System name="{name}">\n    <ssd:Elements>\n']
    for inst, model in components.items():
        out.append(f'      <ssd:Component name="{inst}" type="application/x-fmu-sharedlibrary" '
                   f'source="resources/{model.identifier}.fmu">\n        <ssd:Connectors>\n')
        for v in model.variables:
            if v.causality not in ("input", "output", "parameter"):
                continue
            typ = _ssp_type(v) if not (enumeration_connectors and v.type == "Enumeration") else "Enumeration"
            unit = f' unit="{v.unit}"' if v.unit and typ == "Real" else ""
            if typ == "Enumeration":
                unit = f' name="{next(iter(model.enumeration))}"'
            out.append(f'          <ssd:Connector name="{v.name}" kind="{v.causality}"><ssc:{typ}{unit}/></ssd:Connector>\n')
        out.append("        </ssd:Connectors>\n")
        if inst in params:
            types = {v.name: _ssp_type(v) for v in model.variables}
            out.append('        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                       '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>\n')
            for var, value in params[inst]:
                typ = types.get(var, "Real")
                out.append(f'          <ssv:Parameter name="{var}"><ssv:{typ} value={quoteattr(_value_text(typ, value))}/>'
                           '</ssv:Parameter>\n')
            out.append("        </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
                       "</ssd:ParameterBindings>\n")
        out.append("      </ssd:Component>\n")
    out.append("    </ssd:Elements>\n")
    if connections:
        out.append("    <ssd:Connections>\n")
        for text in connections:
            a, _, b = (s.strip() for s in text.partition("->"))
            se, _, sc = a.partition(".")
            ee, _, ec = b.partition(".")
            out.append(f'      <ssd:Connection startElement="{se}" startConnector="{sc}" endElement="{ee}" '
                       f'endConnector="{ec}"/>\n')
        out.append("    </ssd:Connections>\n")
    out.append("  </ssd:System>\n")
    if stop_time is not None or step is not None:
        attrs = f' startTime="0.0" stopTime="{stop_time}"' if stop_time is not None else ' startTime="0.0"'
        inner = (f'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
                 f'<osp:FixedStepAlgorithm baseStepSize="{step}"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>') if step is not None else ""
        out.append(f"  <ssd:DefaultExperiment{attrs}>{inner}</ssd:DefaultExperiment>\n")
    out.append("</ssd:SystemStructureDescription>\n")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ssd_name).write_text("".join(out))
    return folder
