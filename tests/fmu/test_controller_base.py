"""dualcrane.fmu.controller.ControllerBase (issue #17): what the base guarantees a variant
that overrides only ``commands`` and declares its parameters.

A test variant (written here, built like a user's with ``build_paths``) reads a rate input,
ship velocities, a ship position, a tunable and a String parameter:

    beta1_dot_cmd = s c beta1_dot      (s = -1 for mode = 'neg', else 1)
    beta2_dot_cmd = z_s_dot
    Lh1_dot_cmd   = payload_theta_dot
    Lh2_dot_cmd   = c x_s

References: the formulas themselves (exact), and for the command derivatives the chain
rule along the inputs' rates: d/dt(c x_s) = c x_s_dot, d/dt(z_s_dot) = z_s_ddot; a command
of rates alone has derivative 0 (the rates are held along the probes).  The base's central
difference of a function linear in the probe time is exact up to round-off of the inputs
over 2 eps: |x| 2^-52 / 1e-4 ~ 2e-12 for |x| ~ 1, hence DERIVATIVE_ROUNDOFF.
"""

import math
import re
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmu_helpers import DISCARD, ERROR, OK, Instance

#: the base's central difference (eps = 1e-4 s) of a linear function: round-off of
#: O(1) inputs over 2 eps (measured below 5e-13 here); 4x that bound
DERIVATIVE_ROUNDOFF = 1e-11
ROOT = Path(__file__).resolve().parents[2]

VARIANT = '''
"""A test variant of the controller base: reads a rate input and a tunable parameter."""
from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.fmu.controller import ControllerBase, parameter  # noqa: E402


class RateReader(ControllerBase):
    """Commands from a rate input, ship velocities, a ship position and two parameters."""

    description = "test variant of ControllerBase"
    PARAMETERS = (
        parameter("c", 2.0, "1", "gain (tunable)", tunable=True),
        parameter("mode", "plain", None, "'plain' or 'neg' (sign of beta1_dot_cmd)",
                  check=lambda s: s in ("plain", "neg"), requirement="'plain' or 'neg'"),
    )

    def commands(self, u):
        s = -1.0 if self.mode == "neg" else 1.0
        return s * self.c * u.beta1_dot, u.z_s_dot, u.payload_theta_dot, self.c * u.x_s
'''
CMD = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd")
DCMD = ("beta1_ddot_cmd", "beta2_ddot_cmd", "Lh1_ddot_cmd", "Lh2_ddot_cmd")


@pytest.fixture(scope="module")
def variant_fmu(tmp_path_factory):
    from dualcrane.fmu.build import build_paths
    src = tmp_path_factory.mktemp("variant") / "cb_rate_reader"
    src.mkdir()
    (src / "cb_rate_reader.py").write_text(VARIANT, encoding="utf-8")
    (rec,) = build_paths([src], tmp_path_factory.mktemp("variant_fmu"))
    return rec["fmu"]


@pytest.fixture(scope="module")
def shipped_controllers(tmp_path_factory):
    """IKController.fmu and HoldController.fmu of this checkout (built alone: the test
    needs no other FMU)."""
    from dualcrane.fmu.build import FMUS_DIR, build_paths
    recs = build_paths([FMUS_DIR / "ik_controller", FMUS_DIR / "hold_controller"], tmp_path_factory.mktemp("ctl"))
    return {r["fmu"].stem: r["fmu"] for r in recs}


@pytest.fixture
def inst(variant_fmu):
    i = Instance(variant_fmu, name="rr")
    yield i
    i.free()


def test_a_rate_input_changed_alone_between_steps_changes_the_output(inst):
    """The old IK cache keyed on the first 15 inputs: a variant reading a rate input saw
    the value of its first read until one of those changed."""
    inst.init()
    assert inst.get("beta1_dot_cmd") == 0.0
    t = 0.0
    for value in (0.3, 0.5, -0.25):
        inst.set("beta1_dot", value)  # nothing else changes
        assert inst.get("beta1_dot_cmd") == 2.0 * value
        inst.step(t, 0.01)
        t += 0.01
        assert inst.get("beta1_dot_cmd") == 2.0 * value
    inst.set("payload_theta_dot", 0.125)
    inst.step(t, 0.01)
    assert inst.get("Lh1_dot_cmd") == 0.125


def test_a_parameter_changed_alone_changes_the_output(inst):
    inst.init(beta1_dot=0.5)
    assert inst.get("beta1_dot_cmd") == 1.0
    inst.step(0.0, 0.01)
    inst.set("c", 3.0)  # tunable, between steps
    assert inst.get("beta1_dot_cmd") == 1.5
    assert inst.get("Lh2_dot_cmd") == 0.0  # c x_s, x_s = 0


def test_a_string_parameter_is_in_the_cache_key(variant_fmu):
    for mode, sign in (("plain", 1.0), ("neg", -1.0)):
        i = Instance(variant_fmu, name=f"rr_{mode}")
        try:
            i.setup(beta1_dot=0.5)
            assert i.get("beta1_dot_cmd") == 1.0  # read in initialization mode, before the mode is set
            i.set("mode", mode)
            assert i.get("beta1_dot_cmd") == sign * 1.0
            i.fmu.exitInitializationMode()
            assert i.get("beta1_dot_cmd") == sign * 1.0
        finally:
            i.free()


def test_the_base_differentiates_the_commands_along_the_rates(inst):
    inst.init(x_s=1.0, x_s_dot=0.25, z_s_dot=0.7, z_s_ddot=-0.4, beta1_dot=0.3, payload_theta_dot=0.2)
    d = dict(zip(DCMD, inst.get_many(DCMD)))
    assert d["beta1_ddot_cmd"] == 0.0 and d["Lh1_ddot_cmd"] == 0.0  # functions of rates only: held
    assert abs(d["beta2_ddot_cmd"] - (-0.4)) < DERIVATIVE_ROUNDOFF
    assert abs(d["Lh2_ddot_cmd"] - 2.0 * 0.25) < DERIVATIVE_ROUNDOFF
    inst.set("x_s_dot", -0.5)  # a rate input alone: the derivative follows
    assert abs(inst.get("Lh2_ddot_cmd") - 2.0 * -0.5) < DERIVATIVE_ROUNDOFF


def test_predict_outputs_extrapolates_what_was_not_set_again(inst):
    inst.init(predict_outputs=True, x_s=1.0, x_s_dot=0.25, x_s_ddot=0.5)
    inst.step(0.0, 0.1)
    # x_s read as x_s + h x_s_dot + h^2/2 x_s_ddot (the same doubles as the base's PREDICTION)
    assert inst.get("Lh2_dot_cmd") == 2.0 * (1.0 + 0.25 * 0.1 + 0.5 * 0.1 ** 2 * 0.5)
    inst.set("x_s", 2.0)  # set again: used as set
    assert inst.get("Lh2_dot_cmd") == 4.0


def test_parameters_are_checked_and_named(variant_fmu):
    i = Instance(variant_fmu, name="rr_bad")
    try:
        i.setup(mode="sideways")
        with pytest.raises(Exception):
            i.fmu.exitInitializationMode()
        assert any("parameter 'mode' = 'sideways' is invalid: must be 'plain' or 'neg'" in m
                   for m in i.messages(ERROR))
    finally:
        i.free()
    i = Instance(variant_fmu, name="rr_nan")
    try:
        i.init()
        i.set("c", math.nan)  # a tunable parameter gone bad: the master may repair and retry
        assert i.try_step(0.0, 0.01) == DISCARD
        assert any("tunable parameter 'c' = nan is invalid: must be finite" in m for m in i.messages(DISCARD))
        i.set("c", 1.0)
        assert i.try_step(0.0, 0.01) == OK
        i.set("x_s_dot", math.nan)
        assert i.try_step(0.01, 0.01) == ERROR
        assert any("input(s) not finite: x_s_dot=nan" in m for m in i.messages(ERROR))
    finally:
        i.free()


def test_fmu_state_restores_the_outputs(inst):
    inst.init(beta1_dot=0.5)
    state = inst.fmu.getFMUstate()
    inst.set("beta1_dot", 0.75)
    assert inst.get("beta1_dot_cmd") == 1.5
    inst.fmu.setFMUstate(state)
    assert inst.get("beta1_dot_cmd") == 1.0
    inst.fmu.freeFMUstate(state)


def test_model_structure_and_value_references(variant_fmu, shipped_controllers):
    """The variant has the IK's variables with the IK's value references, its own
    parameters after them; its commands depend on every input (it may read any), the IK's
    on the 15 of the map, the hold's on none."""
    def outputs(path):
        md = read_model_description(str(path))
        return md, {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}

    mv, ov = outputs(variant_fmu)
    mi, oi = outputs(shipped_controllers["IKController"])
    _, oh = outputs(shipped_controllers["HoldController"])
    key = [(v.name, v.valueReference, v.causality, v.variability, v.type) for v in mi.modelVariables]
    mine = [(v.name, v.valueReference, v.causality, v.variability, v.type) for v in mv.modelVariables]
    assert mine[:len(key)] == key
    assert [v[0] for v in mine[len(key):]] == ["c", "mode"]
    inputs = sorted(v.name for v in mi.modelVariables if v.causality == "input")
    assert len(inputs) == 25
    from dualcrane.fmu.controller import INPUTS
    for c in CMD + DCMD:
        assert ov[c] == inputs, c
        assert oh[c] == [], c
        assert oi[c] == (inputs if c in DCMD else sorted(INPUTS)), c
    assert all(v.description for v in mv.modelVariables)
    assert {v.name: v.unit or (v.declaredType and v.declaredType.unit) for v in mv.modelVariables}["c"] == "1"


# --------------------------------------------------------------------------------------
# The native port of fmus/README.md ("Porting `commands` to the native flavour")
# --------------------------------------------------------------------------------------
PROBE_VARIANT = '''
"""A test variant whose commands have non-zero derivatives along every kind of probe."""
from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.fmu.controller import ControllerBase, parameter  # noqa: E402


class ProbeVar(ControllerBase):
    """Ship position, ship angle times a crane position, the payload pose."""

    description = "test variant of ControllerBase (native port)"
    PARAMETERS = (parameter("k", 0.5, "1", "gain (tunable)", tunable=True),)

    def commands(self, u):
        return 0.1 * u.x_s, 0.2 * u.theta_s * u.beta1, -self.k * u.payload_theta, self.k * u.z8 * u.z_s
'''
PROBE_COMMANDS_C = """
static int variant_commands(const Model *m, const double u[25], const double pose[3], double cmd[4]) {
    cmd[0] = 0.1 * u[X_S]; cmd[1] = 0.2 * u[THETA_S] * u[BETA1]; cmd[2] = -m->k * u[PTH];
    cmd[3] = m->k * pose[1] * u[Z_S];
    return 0;
}
"""


def _readme_c_blocks():
    """The C code blocks of fmus/README.md's porting section, in order."""
    text = (ROOT / "fmus" / "README.md").read_text(encoding="utf-8")
    section = text[text.index("**Porting `commands` to the native flavour**"):]
    section = section[:section.index("\n## ")]
    return re.findall(r"```c\n(.*?)```", section, re.S)


def _native_model(md, commands_c: str, probe_c: str) -> str:
    """A complete native model for a ControllerBase variant's modelDescription: one field
    and one binding per variable, the IK model's input enum, the README's functions, and
    an update hook that calls them as the README says (commands at the inputs and at the
    two derivative probes; measured pose; no prediction)."""
    from dualcrane.fmu.controller import ALL_INPUTS, COMMANDS, DERIVATIVE_OUTPUTS
    model_c = (ROOT / "fmus" / "ik_controller" / "native" / "model.c").read_text(encoding="utf-8")
    enum = re.search(r"enum \{ X_S,.*?\};", model_c, re.S).group(0)
    ctype = {"Real": "double", "Integer": "int", "Boolean": "int", "String": "char *"}
    bind = {"Real": "BIND_REAL", "Integer": "BIND_INTEGER", "Boolean": "BIND_BOOLEAN", "String": "BIND_STRING"}
    fields = "\n".join(f"    {ctype[v.type]} {v.name};" for v in md.modelVariables)
    bindings = "\n".join(f"    {bind[v.type]}({v.name}, {v.name})," for v in md.modelVariables)
    u = ", ".join(f"m->{n}" for n in ALL_INPUTS)
    set_cmd = "\n".join(f"    m->{n} = cmd[{i}];" for i, n in enumerate(COMMANDS))
    set_ddot = "\n".join(f"    m->{n} = (xp[{i}] - xm[{i}]) / (2.0 * 1e-4);" for i, n in enumerate(DERIVATIVE_OUTPUTS))
    return f"""/* generated by tests/fmu/test_controller_base.py from fmus/README.md */
#include <math.h>
#include <string.h>
#include "model_api.h"
#include "model_vars.h"

typedef struct {{
{fields}
}} Model;
#define MODEL_STRUCT Model

const ModelBinding MODEL_BINDINGS[MODEL_N_VR] = {{
{bindings}
}};

{enum}
{commands_c}
{probe_c}
static fmi2Status update(ModelInstance *inst, void *p) {{
    Model *m = (Model *)p;
    double u[25] = {{{u}}};
    double pose[3] = {{m->payload_x, m->payload_z, m->payload_theta}}, v[25], pp[3], cmd[4], xp[4], xm[4];
    (void)inst;
    variant_commands(m, u, pose, cmd);
    probe(u, pose, 1e-4, 0, v, pp);
    variant_commands(m, v, pp, xp);
    probe(u, pose, -1e-4, 0, v, pp);
    variant_commands(m, v, pp, xm);
{set_cmd}
{set_ddot}
    return fmi2OK;
}}
static fmi2Status exit_init(ModelInstance *inst, void *p) {{ (void)inst, (void)p; return fmi2OK; }}
static fmi2Status do_step(ModelInstance *inst, void *p, double t, double h) {{
    (void)inst, (void)p, (void)t, (void)h;
    return fmi2OK;
}}
const ModelHooks MODEL_HOOKS = {{.size = sizeof(Model), .exit_init = exit_init, .do_step = do_step, .update = update}};
"""


@pytest.mark.parametrize("variant", ["readme", "probes"])
def test_the_readme_native_port_is_bit_identical_with_the_python_variant(variant, tmp_path):
    """The README's C functions (its variant_commands for the DampedHoist template, or a
    variant with non-zero derivatives along every probe with the README's probe()) in a
    native model on model_api.h: the commands and their derivatives equal the Python FMU's
    bit for bit, read after every input change and every step (300 steps, k tuned mid-run)."""
    import random
    import struct

    from dualcrane.cli.controllers import new_controller
    from dualcrane.fmu import native
    from dualcrane.fmu.build import FMUS_DIR, build_paths
    from dualcrane.fmu.controller import COMMANDS, DERIVATIVE_OUTPUTS
    commands_c, probe_c = _readme_c_blocks()
    if variant == "readme":
        folder = new_controller("damped_hoist", "hold", tmp_path)
    else:
        folder = tmp_path / "probe_var"
        folder.mkdir()
        (folder / "probe_var.py").write_text(PROBE_VARIANT, encoding="utf-8")
        commands_c = PROBE_COMMANDS_C
    (rec,) = build_paths([folder], tmp_path / "py")
    md = read_model_description(str(rec["fmu"]))
    (folder / "native").mkdir()
    (folder / "native" / "variant.c").write_text(_native_model(md, commands_c, probe_c), encoding="utf-8")
    nat = native.build_native_fmu(folder / "native", rec["fmu"], tmp_path / "nat" / rec["fmu"].name, ["linux64"],
                                  native_dir=FMUS_DIR / "_native")
    a, b = Instance(rec["fmu"], name="py"), Instance(nat, name="nat")
    try:
        names = COMMANDS + DERIVATIVE_OUTPUTS
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        for i in (a, b):
            i.init(k=0.7)
        base = {n: a.get(n) for n in inputs}
        rng, t, reads, nonzero = random.Random(3), 0.0, 0, set()
        for step in range(300):
            values = {n: base[n] + 0.05 * (2 * rng.random() - 1) for n in rng.sample(inputs, 8)}
            if step % 50 == 25:
                values["k"] = rng.random()
            for i in (a, b):
                i.set_many(values)
            for phase in ("set", "step"):
                ra, rb = a.get_many(names), b.get_many(names)
                assert [struct.pack("<d", x) for x in ra] == [struct.pack("<d", x) for x in rb], (step, phase)
                nonzero |= {n for n, x in zip(names, ra) if x != 0.0}
                reads += 1
                if phase == "set":
                    for i in (a, b):
                        i.step(t, 0.01)
                    t += 0.01
        assert reads == 600
        if variant == "probes":  # every derivative really exercised a probe
            assert set(DERIVATIVE_OUTPUTS) <= nonzero
    finally:
        a.free()
        b.free()


# --------------------------------------------------------------------------------------
# RATE_LIMITS (issue #15): a controller that knows its drives' rate limits
# --------------------------------------------------------------------------------------
LIMITED = '''
"""A test variant with RATE_LIMITS: the base scales its commands to the drives' limits."""
from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from dualcrane.fmu.controller import ControllerBase  # noqa: E402


class Limited(ControllerBase):
    """beta1' = x_s, beta2' = 2 x_s, Lh1' = z_s, Lh2' = -z_s before the rate limits."""

    description = "test variant of ControllerBase with RATE_LIMITS"
    RATE_LIMITS = True

    def commands(self, u):
        return u.x_s, 2.0 * u.x_s, u.z_s, -u.z_s
'''
#: d/dtau of z_s / (2 x_s(tau)) by the base's central difference: round-off (DERIVATIVE_ROUNDOFF)
#: plus the truncation eps^2/6 |f'''| = 2.5e-12 of this case; 4x the sum
LIMITED_DERIVATIVE_TOL = 2e-11


@pytest.fixture(scope="module")
def limited_fmu(tmp_path_factory):
    from dualcrane.fmu.build import build_paths
    src = tmp_path_factory.mktemp("limited") / "cb_limited"
    src.mkdir()
    (src / "cb_limited.py").write_text(LIMITED, encoding="utf-8")
    (rec,) = build_paths([src], tmp_path_factory.mktemp("limited_fmu"))
    return rec["fmu"]


def test_rate_limits_scale_the_command_vector_keeping_its_direction(limited_fmu, shipped_controllers):
    i = Instance(limited_fmu, name="lim")
    try:
        i.init(x_s=1.0, z_s=0.5, x_s_dot=0.1)
        assert i.get_many(CMD) == [1.0, 2.0, 0.5, -0.5] and i.get("compensation_factor") == 1.0  # no limits: as is
        i.set("rate_limit_beta2", 1.0)  # tunable: beta2' = 2 exceeds it -> k = 1/2 on all four
        assert i.get_many(CMD) == [0.5, 1.0, 0.25, -0.25] and i.get("compensation_factor") == 0.5
        i.set("rate_limit_Lh1", 0.1)  # the tighter one wins: k = 0.1 / 0.5
        assert i.get("compensation_factor") == 0.1 / 0.5
        i.set("rate_limit_Lh1", 0.0)
        # derivatives of the SCALED commands: beta1', beta2' stay 0.5 and 1 (k = 1/(2 x_s)), Lh1' = z_s/(2 x_s)
        d = dict(zip(DCMD, i.get_many(DCMD)))
        assert abs(d["beta1_ddot_cmd"]) < LIMITED_DERIVATIVE_TOL and abs(d["beta2_ddot_cmd"]) < LIMITED_DERIVATIVE_TOL
        assert abs(d["Lh1_ddot_cmd"] - (-0.5 * 0.1 / 2.0)) < LIMITED_DERIVATIVE_TOL
        i.set("rate_limit_beta1", -1.0)
        assert i.try_step(0.0, 0.01) == DISCARD
        assert any("tunable parameter 'rate_limit_beta1' = -1.0 is invalid: must be finite and >= 0" in m
                   for m in i.messages(DISCARD))
    finally:
        i.free()
    md, mi = read_model_description(str(limited_fmu)), read_model_description(str(shipped_controllers["IKController"]))
    names = [v.name for v in md.modelVariables]
    assert names == [v.name for v in mi.modelVariables]  # the rate limits are the base's: the shipped IK has them
    assert names[-5:] == ["rate_limit_beta1", "rate_limit_beta2", "rate_limit_Lh1", "rate_limit_Lh2",
                          "compensation_factor"]
