"""An FMU that ends the run (fmi2DoStep returns fmi2Discard with fmi2Terminated true, #12
"nothing computed is lost"): when its fmi2LastSuccessfulTime is the step's end t + h, the
row at t + h is kept, as fmpy.simulate_fmu keeps it (the Reference-FMUs Stair: 46 rows, we
had 45); the other FMUs take their step too and see its outputs at t + h."""

import math

import fmpy
import numpy as np

from dualcrane.cosim.master import simulate_system

from . import cfmu
from .conftest import Model, Var

#: ends the simulation at the end of the step that reaches t_end (like Stair at its 10th count)
ENDER = Model("Ender", [Var("t_end", causality="parameter", start=0.9), Var("y", causality="output", depends=[]),
                        Var("n", "Integer", "output", depends=[])],
              hooks={"calc": "V(y) = 1.0 + T * T;",
                     "step": "V(n) += 1; if (t + h >= V(t_end) - 1e-9) TERMINATE(t + h);"})
#: ends the simulation in the middle of the step that would pass t_end
MID = Model("EnderMid", [Var("t_end", causality="parameter", start=0.9), Var("y", causality="output", depends=[])],
            hooks={"calc": "V(y) = 1.0 + T * T;", "step": "if (t + h >= V(t_end) - 1e-9) TERMINATE(t + 0.5 * h);"})
#: direct feedthrough w = 2 u (and its own step count)
DOUBLER = Model("Doubler", [Var("u", causality="input", start=0.0), Var("w", causality="output", depends=["u"]),
                            Var("k", "Integer", "output", depends=[])],
                hooks={"calc": "V(w) = 2.0 * V(u);", "step": "V(k) += 1;"})


def test_the_row_at_the_last_successful_time_is_kept_as_fmpy_keeps_it(tmp_path, fmu_cache):
    path = cfmu.build(ENDER, tmp_path, cache_dir=fmu_cache)
    res = simulate_system(path, stop_time=2.0, step=0.1)
    ref = fmpy.simulate_fmu(str(path), stop_time=2.0, output_interval=0.1, fmi_type="CoSimulation")
    assert res.error is None
    assert len(res.columns["time"]) == len(ref) == 10  # rows at 0, 0.1, ..., 0.9
    np.testing.assert_allclose(res.columns["time"], ref["time"], rtol=0, atol=1e-15)  # 0.9: ours t0 + 9 h
    # the values (y = 1 + t^2, the steps counted) are fmpy's; y to 1 ulp: fmpy's communication
    # points are sums of h, ours t0 + k h (0.6 vs 0.6000000000000001; measured 2.2e-16)
    np.testing.assert_allclose(res.columns["Ender.y"], ref["y"], rtol=0, atol=4.5e-16)
    assert list(res.columns["Ender.n"]) == list(ref["n"])
    assert res.columns["Ender.n"][-1] == 9 and res.columns["Ender.y"][-1] == 1.0 + 0.9 * 0.9
    assert "Ender ended the simulation at t = 0.9 s (fmi2Discard, fmi2Terminated)" in res.info["note"]


def test_the_other_fmus_step_too_and_see_its_outputs_at_t_plus_h(make_system):
    d = make_system("ender_sys", {"e": ENDER, "d": DOUBLER}, ["e.y -> d.u"])
    res = simulate_system(d, stop_time=2.0, step=0.1)
    c = res.columns
    assert res.error is None and len(c["time"]) == 10 and math.isclose(c["time"][-1], 0.9)
    assert c["d.k"][-1] == 9 and c["e.n"][-1] == 9  # both took the last step
    assert c["d.w"][-1] == 2.0 * c["e.y"][-1] == 2.0 * (1.0 + 0.9 * 0.9)  # its input set at t + h


def test_an_fmu_that_ends_in_the_middle_of_a_step_leaves_the_row_at_the_steps_start(tmp_path, fmu_cache):
    """fmpy records a row at the FMU's last successful time 0.85 s; with several FMUs such a
    row would mix times, so ours ends at the step's start (and says so)."""
    path = cfmu.build(MID, tmp_path, cache_dir=fmu_cache)
    res = simulate_system(path, stop_time=2.0, step=0.1)
    ref = fmpy.simulate_fmu(str(path), stop_time=2.0, output_interval=0.1, fmi_type="CoSimulation")
    assert len(ref) == 10 and math.isclose(ref["time"][-1], 0.85)
    assert len(res.columns["time"]) == 9 and math.isclose(res.columns["time"][-1], 0.8)
    np.testing.assert_allclose(res.columns["EnderMid.y"], ref["y"][:9], rtol=0, atol=4.5e-16)
    assert "EnderMid ended the simulation at t = 0.8 s (fmi2Discard, fmi2Terminated)" in res.info["note"]
