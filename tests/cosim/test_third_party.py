"""FMUs that behave like exported third-party ones, in our master and in libcosim.

Each system runs in our master (Jacobi, libcosim's algorithm, and where it applies the
ordered one) and in libcosim; the Jacobi results agree with libcosim's to 1e-12.  Where
libcosim differs by design the test says so and checks ours against the FMI/SSP text.
"""

import re

import numpy as np
import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import InitializationError, Master, simulate_system

from .conftest import Model, Var, assert_columns_equal, damper_controller, libcosim_or_skip, mass_spring

STOP, STEP = 2.0, 0.01


def _both(system, record, **kw):
    lc = libcosim_or_skip().run_libcosim(system, stop_time=STOP, step=STEP, record=record)
    ours = simulate_system(system, stop_time=STOP, step=STEP, algorithm="jacobi", record=record, **kw)
    assert ours.ok, ours.error
    return lc, ours.columns


# --- a feedback loop between FMUs that declare no dependencies ---------------------------
def test_feedback_loop_without_dependency_declarations(make_system):
    """FMI 2.0: an output without a dependency declaration depends on every input.  The
    spring's x, v and the controller's F then form a formal algebraic loop: Jacobi runs it
    (libcosim does too, and agrees to 1e-12); the ordered algorithm refuses it, naming the
    variables and the connections' lines."""
    d = make_system("loop_undeclared", {"mass": mass_spring(declare=False), "ctrl": damper_controller(declare=False)},
                    ["mass.x -> ctrl.x", "mass.v -> ctrl.v", "ctrl.F -> mass.F"], {"mass.k": 9.0})
    rec = ["mass.x", "mass.v", "ctrl.F"]
    lc, ours = _both(d, rec)
    assert_columns_equal(lc, ours, rec, what="undeclared loop, Jacobi vs libcosim")
    assert abs(ours["mass.x"][-1]) < 0.9  # damped
    with pytest.raises(ssp.SystemFileError) as err:
        Master(ssp.load_system(d), algorithm="ordered")
    msg = str(err.value)
    print("\n" + msg)
    assert "algebraic loop" in msg and "ctrl.F depends on ctrl." in msg and "mass." in msg
    assert re.search(r"SystemStructure\.ssd:\d+", msg)


def test_declared_feedthrough_loop_runs_ordered(make_system):
    """With declarations the same loop is no algebraic loop (x, v are states): the ordered
    algorithm resolves the controller's feedthrough at t_k; its result differs from
    Jacobi's by the one-step lag only."""
    d = make_system("loop_declared", {"mass": mass_spring(), "ctrl": damper_controller()},
                    ["mass.x -> ctrl.x", "mass.v -> ctrl.v", "ctrl.F -> mass.F"])
    rec = ["mass.x", "ctrl.F"]
    lc, jac = _both(d, rec)
    assert_columns_equal(lc, jac, rec, what="declared loop, Jacobi vs libcosim")
    ordered = simulate_system(d, stop_time=STOP, step=STEP, record=rec)
    assert ordered.ok
    # ordered: F(t_k) from x(t_k), v(t_k); Jacobi: F recorded at t_k is from t_(k-1)
    x, v = ordered["mass.x"], simulate_system(d, stop_time=STOP, step=STEP, record=["mass.v"])["mass.v"]
    np.testing.assert_allclose(ordered["ctrl.F"], -0.8 * v - 0.5 * x, rtol=1e-14, atol=1e-15)
    assert np.max(np.abs(ordered["mass.x"] - jac["mass.x"])) < 0.05


# --- parameters read only before initialization --------------------------------------------
LATCHING_GAIN = Model("LatchingGain", [
    Var("k", causality="parameter", start=1.0), Var("u", causality="input"),
    Var("y", causality="output", depends=["u"])],
    # like many generated FMUs: parameters are copied into the model at fmi2EnterInitializationMode
    hooks={"enter_init": "S(0) = V(k);", "calc": "V(y) = S(0) * V(u);"})
RAMP = Model("Ramp", [Var("rate", causality="parameter", start=1.0), Var("y", causality="output", depends=[])],
             hooks={"calc": "V(y) = V(rate) * T;"})


def test_parameters_read_only_before_initialization(make_system):
    d = make_system("latch", {"ramp": RAMP, "gain": LATCHING_GAIN}, ["ramp.y -> gain.u"],
                    {"gain.k": 3.0, "ramp.rate": 2.0})
    rec = ["ramp.y", "gain.y"]
    lc, ours = _both(d, rec)
    assert_columns_equal(lc, ours, rec, what="latching parameters")
    ordered = simulate_system(d, stop_time=STOP, step=STEP, record=rec, overrides=["gain.k=5"])
    t = ordered["time"]
    np.testing.assert_allclose(ordered["gain.y"], 5.0 * 2.0 * t, rtol=1e-14)  # the --set value reached the FMU


def test_a_fixed_parameter_cannot_change_after_initialization(make_system):
    """The kit's FMUs refuse a fixed parameter set in step mode (as FMI 2.0 says): the
    master never does that (bindings go in before initialization)."""
    d = make_system("fixed", {"ramp": RAMP, "gain": LATCHING_GAIN}, ["ramp.y -> gain.u"])
    with Master(ssp.load_system(d)) as m:
        m.initialize(0.0, 1.0)
        with pytest.raises(Exception, match="fixed parameter"):
            m.instances["gain"].set_values([m.instances["gain"].vars["k"]], [2.0], 0.0)


# --- outputs computed only on leaving initialization ------------------------------------------
LATE_SOURCE = Model("LateSource", [Var("p", causality="parameter", start=1.0),
                                   Var("y", causality="output", depends=[])],
                    hooks={"exit_init": "S(0) = V(p);", "calc": "V(y) = S(0);"}, calc_in_init=False)
INTEGRATOR = Model("Integrator", [
    Var("u", causality="input"), Var("z", causality="output", depends=["u"]),
    Var("s", causality="output", depends=[])],
    hooks={"calc": "V(z) = V(u); V(s) = S(0);", "step": "S(0) += h * V(u);"})


def test_outputs_computed_only_on_leaving_initialization(make_system):
    """The source's output exists only after fmi2ExitInitializationMode.  Every instance
    leaves initialization, then the outputs are propagated once more: the integrator
    integrates p from the first step on, in both algorithms and in libcosim."""
    d = make_system("late", {"src": LATE_SOURCE, "int": INTEGRATOR}, ["src.y -> int.u"], {"src.p": 0.25})
    rec = ["src.y", "int.z", "int.s"]
    lc, ours = _both(d, rec)
    assert_columns_equal(lc, ours, rec, what="late outputs")
    t = ours["time"]
    np.testing.assert_allclose(ours["int.s"], 0.25 * t, rtol=1e-12, atol=1e-15)
    ordered = simulate_system(d, stop_time=STOP, step=STEP, record=rec)
    np.testing.assert_allclose(ordered["int.s"], 0.25 * t, rtol=1e-12, atol=1e-15)
    assert ordered["int.z"][0] == 0.25  # resolved at t0; Jacobi (and libcosim) record the one-step-old 0
    assert ours["int.z"][0] == 0.0 and ours["int.z"][1] == 0.25


# --- String, Integer, Boolean (and Enumeration) connections ------------------------------
COUNTER = Model("Counter", [
    Var("n", "Integer", "output", depends=[]), Var("odd", "Boolean", "output", depends=[]),
    Var("label", "String", "output", depends=[]), Var("r", "Real", "output", depends=[])],
    prelude="#define LBUF 64",
    hooks={"calc": "static char buf[LBUF]; V(n) = (int)S(0); V(odd) = ((int)S(0)) % 2; V(r) = 0.5 * S(0);"
                   "snprintf(buf, LBUF, \"n=%d \\\"q\\\"\", (int)S(0)); free(V(label)); V(label) = strdup(buf);",
           "step": "S(0) += 1.0;"})
ECHO = Model("Echo", [
    Var("n", "Integer", "input"), Var("odd", "Boolean", "input"), Var("label", "String", "input", start=""),
    Var("r", "Real", "input"),
    Var("n2", "Integer", "output", depends=["n"]), Var("even", "Boolean", "output", depends=["odd"]),
    Var("len", "Integer", "output", depends=["label"]), Var("shout", "String", "output", depends=["label"]),
    Var("sum", "Real", "output", depends=["n", "odd", "label", "r"])],
    prelude="#define SBUF 96",
    hooks={"calc": "static char buf[SBUF]; const char *l = V(label) ? V(label) : \"\";"
                   "V(n2) = 2 * V(n); V(even) = !V(odd); V(len) = (int)strlen(l);"
                   "snprintf(buf, SBUF, \"%s!\", l); free(V(shout)); V(shout) = strdup(buf);"
                   "V(sum) = V(n) + (V(odd) ? 0.25 : 0.0) + 0.001 * strlen(l) + V(r);"})


def test_string_integer_boolean_connections_and_recording(make_system, tmp_path):
    d = make_system("types", {"cnt": COUNTER, "echo": ECHO},
                    ["cnt.n -> echo.n", "cnt.odd -> echo.odd", "cnt.label -> echo.label", "cnt.r -> echo.r"])
    rec = ["cnt.n", "cnt.odd", "cnt.label", "echo.n2", "echo.even", "echo.len", "echo.shout", "echo.sum"]
    lc, ours = _both(d, rec)
    assert_columns_equal(lc, ours, rec, what="String/Integer/Boolean, Jacobi vs libcosim")
    assert ours["cnt.n"].dtype.kind == "i" and ours["echo.even"].dtype == bool and ours["echo.shout"].dtype == object
    res = simulate_system(d, stop_time=0.05, step=STEP, record=rec, output=tmp_path / "types.csv")
    assert res.ok, res.error
    assert list(res["echo.shout"]) == [f'n={k} "q"!' for k in range(6)]  # ordered: resolved at t_k
    assert list(res["echo.n2"]) == [2 * k for k in range(6)] and list(res["echo.even"]) == [k % 2 == 0 for k in range(6)]
    np.testing.assert_allclose(res["echo.sum"], [k + (0.25 if k % 2 else 0) + 0.001 * len(f'n={k} "q"') + 0.5 * k
                                                 for k in range(6)])
    import csv
    rows = list(csv.reader(open(tmp_path / "types.csv", newline="")))
    assert rows[0] == ["time"] + rec
    assert rows[2][1:5] == ["1", "1", 'n=1 "q"', "2"]  # integers as integers, Boolean 0/1, the String unquoted by csv


def test_enumeration_connections_and_values(make_system):
    """FMI 2.0 accesses an Enumeration as an Integer; an ssv/--set value names an item.
    (libcosim 0.11 refuses enumeration connections by design, "Can't handle variable of
    type 'enumeration' yet", so this runs in our master only.)"""
    enum = {"Mode": {"off": 1, "slow": 2, "fast": 3}}
    sel = Model("Selector", [Var("mode", "Enumeration", "parameter", start=1), Var("out", "Enumeration", "output",
                                                                                    depends=[])],
                hooks={"calc": "V(out) = V(mode);"}, enumeration=enum)
    use = Model("User", [Var("m", "Enumeration", "input", start=1), Var("speed", "Real", "output", depends=["m"])],
                hooks={"calc": "V(speed) = V(m) == 3 ? 10.0 : (V(m) == 2 ? 1.0 : 0.0);"}, enumeration=enum)
    d = make_system("enum", {"sel": sel, "use": use}, ["sel.out -> use.m"], enumeration_connectors=True)
    res = simulate_system(d, stop_time=0.03, step=STEP, overrides=["sel.mode=fast"])
    assert res.ok, res.error
    assert list(res["sel.out"]) == [3] * 4 and list(res["use.speed"]) == [10.0] * 4
    with pytest.raises(ssp.SystemFileError, match=r"'medium' is not an item of the enumeration \(off, slow, fast\)"):
        simulate_system(d, stop_time=0.03, step=STEP, overrides=["sel.mode=medium"])


# --- an algebraic loop and a self-loop -------------------------------------------------------
SATURATING = Model("Saturating", [Var("u", causality="input"), Var("y", causality="output", depends=["u"])],
                   hooks={"calc": "V(y) = fmin(V(u), 1.0) + 1.0;"})
PASS = Model("Pass", [Var("v", causality="input"), Var("z", causality="output", depends=["v"])],
             hooks={"calc": "V(z) = V(v);"})


def test_algebraic_loop_refused_by_ordered_run_by_jacobi(make_system):
    d = make_system("algebraic", {"a": SATURATING, "b": PASS}, ["a.y -> b.v", "b.z -> a.u"])
    with pytest.raises(ssp.SystemFileError) as err:
        simulate_system(d, stop_time=STOP, step=STEP)
    msg = str(err.value)
    assert "an algebraic loop" in msg and "a.y depends on a.u, which b.z feeds" in msg
    assert "b.z depends on b.v, which a.y feeds" in msg and len(re.findall(r"SystemStructure\.ssd:\d+", msg)) == 2
    rec = ["a.y", "b.z"]
    lc, ours = _both(d, rec)
    # By design libcosim propagates the connections N times (N = number of simulators) at
    # initialization, we until the values no longer change (FMI 2.0 leaves the iteration to
    # the master): here b.z is 1 at t0 in libcosim, 2 (the loop's fixed point) in ours.  From
    # the first step on both carry the same values.
    assert ours["a.y"][0] == 2.0 and ours["b.z"][0] == 2.0 and lc["b.z"][0] == 1.0
    assert_columns_equal(lc, ours, rec, start=1, what="algebraic loop from t1")


def test_self_loop(make_system):
    d = make_system("self", {"a": SATURATING}, ["a.y -> a.u"])
    with pytest.raises(ssp.SystemFileError, match=r"a self-loop .*a\.y depends on a\.u, which a\.y feeds "
                                                  r"\(.*SystemStructure\.ssd:\d+\)"):
        Master(ssp.load_system(d))
    lc, ours = _both(d, ["a.y"])
    assert_columns_equal(lc, ours, ["a.y"], what="self-loop, Jacobi vs libcosim")
    # an output that does not depend on the input it feeds is no loop: the ordered algorithm runs it
    delay = Model("Delay", [Var("u", causality="input"), Var("y", causality="output", depends=[])],
                  hooks={"calc": "V(y) = S(0);", "step": "S(0) = V(u) + 1.0;"})
    d2 = make_system("self_delay", {"a": delay}, ["a.y -> a.u"])
    res = simulate_system(d2, stop_time=0.05, step=STEP)
    assert res.ok and list(res["a.y"]) == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_initialization_that_does_not_settle_names_the_variables(make_system):
    grow = Model("Grow", [Var("u", causality="input"), Var("y", causality="output", depends=["u"])],
                 hooks={"calc": "V(y) = V(u) + 1.0;"})
    d = make_system("nosettle", {"a": grow}, ["a.y -> a.u"])
    res = simulate_system(d, stop_time=STOP, step=STEP, algorithm="jacobi")
    assert isinstance(res.error, InitializationError) and res.error.exit_code == 2
    assert "did not settle after 100 rounds" in str(res.error) and "a.y (100 -> 101)" in str(res.error)


# --- an FMU that refuses its parameter is the one reported ----------------------------------
def test_a_refused_parameter_is_reported_as_that_fmus_parameter(make_system):
    """Like plant.mp = 0: the plant computes NaN outputs from m = 0 in initialization mode,
    the controller (first in the file) would refuse those NaN inputs; the error must be the
    plant's, naming its parameter and where its value came from."""
    ctrl = Model("Ctrl", [Var("x", causality="input"), Var("u", causality="output", depends=["x"])],
                 hooks={"exit_init": "if (!isfinite(V(x))) FAIL(\"input x = %g is not finite\", V(x));",
                        "calc": "V(u) = -V(x);"})
    plant = Model("Plant", [Var("m", causality="parameter", start=1.0), Var("u", causality="input"),
                            Var("x", causality="output", depends=[])],
                  hooks={"exit_init": "if (!(V(m) > 0)) FAIL(\"parameter m = %g must be > 0\", V(m));",
                         "calc": "V(x) = 1.0 / V(m) - 1.0 / V(m);"})
    d = make_system("refused", {"ctrl": ctrl, "plant": plant}, ["plant.x -> ctrl.x", "ctrl.u -> plant.u"],
                    {"plant.m": 2.0})
    res = simulate_system(d, stop_time=STOP, step=STEP, overrides=["plant.m=0"])
    msg = str(res.error)
    print("\n" + msg)
    assert isinstance(res.error, InitializationError) and res.error.instance == "plant"
    assert "fmi2ExitInitializationMode" in msg and "parameter m = 0 must be > 0" in msg
    assert "plant.m = 0 (--set plant.m=0)" in msg and "input x" not in msg
    assert len(res["time"]) == 0
