"""The master loop's FMI traffic per step (issue #11, speed): one batched fmi2GetReal per FMU
(per dependency level in the ordered algorithm) for everything connected or recorded, one
fmi2SetReal per consumer, one fmi2DoStep per FMU.  (The time per step is measured by
tests/cosim/overhead.py, never in a test.)"""

import ctypes

import pytest

from dualcrane.cosim import ssp
from dualcrane.cosim.master import Master

from .conftest import Model, Var

SRC = Model("Src", [Var("a", causality="output", depends=[]), Var("b", causality="output", depends=[]),
                    Var("c", causality="output", depends=[])],
            hooks={"calc": "V(a) = T; V(b) = 2 * T; V(c) = 3 * T;"})
MID = Model("Mid", [Var("u", causality="input"), Var("v", causality="input"), Var("y", causality="output",
                                                                                    depends=["u", "v"]),
                    Var("w", causality="output", depends=[])],
            hooks={"calc": "V(y) = V(u) + V(v); V(w) = S(0);", "step": "S(0) += h;"})
END = Model("End", [Var("u", causality="input"), Var("x", causality="input"), Var("z", causality="output",
                                                                                  depends=[])],
            hooks={"calc": "V(z) = S(0);", "step": "S(0) += h * (V(u) + V(x));"})


def _count(m: Master):
    counts = {}
    for inst in m.instances.values():
        for name in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"):
            raw = inst.f[name]

            def wrapped(*args, _raw=raw, _key=(inst.name, name)):
                counts[_key] = counts.get(_key, 0) + 1
                return _raw(*args)
            inst.f[name] = wrapped
    return counts


@pytest.mark.parametrize("algorithm, gets, sets", [
    ("jacobi", {"src": 1, "mid": 1, "end": 1}, {"mid": 1, "end": 1}),
    # ordered: mid's feedthrough y is read after its inputs are set, with its recorded state
    # output w in the same call; end is set twice (src.c at level 0, mid.y at level 1)
    ("ordered", {"src": 1, "mid": 1, "end": 1}, {"mid": 1, "end": 2})])
def test_one_batched_call_per_fmu_and_step(make_system, algorithm, gets, sets):
    d = make_system("chain", {"src": SRC, "mid": MID, "end": END},
                    ["src.a -> mid.u", "src.b -> mid.v", "mid.y -> end.u", "src.c -> end.x"])
    with Master(ssp.load_system(d), algorithm=algorithm) as m:
        counts = _count(m)
        m.initialize(0.0, 1.0)
        at_init = dict(counts)
        res = m.run(1.0, 0.01)  # 100 steps after the propagation at t0
        assert res.ok, res.error
    run = {k: v - at_init.get(k, 0) for k, v in counts.items()}
    for inst in ("src", "mid", "end"):
        assert run[(inst, "fmi2DoStep")] == 100
    assert {k[0]: v / 100 for k, v in run.items() if k[1] == "fmi2GetReal"} == gets
    assert {k[0]: v / 100 for k, v in run.items() if k[1] == "fmi2SetReal"} == sets


def test_the_buffers_are_preallocated(make_system):
    """The per-step plan reads into and writes from arrays made once (no allocation per
    step other than numpy's views)."""
    d = make_system("chain2", {"src": SRC, "mid": MID, "end": END},
                    ["src.a -> mid.u", "src.b -> mid.v", "mid.y -> end.u", "src.c -> end.x"])
    with Master(ssp.load_system(d), algorithm="jacobi") as m:
        m.initialize(0.0, 1.0)
        plan = m._run_plan
        R = plan.R
        ptrs = [g[4] for reads, _ in plan.levels for g in reads]
        m._propagate(0.01, plan)
        assert plan.R is R and [g[4] for reads, _ in plan.levels for g in reads] == ptrs
        assert all(isinstance(p, ctypes.POINTER(ctypes.c_double)) for p in ptrs)
