"""The Python flavour's output memo and batched Real access (issue #11's speed): a Python
FMU evaluates its outputs once per version of its inputs and parameters, and any set
between two reads -- an input, a tunable parameter -- gives the outputs a fresh instance
computes for those values (bit for bit: same code, same inputs)."""

import pytest
from fmpy.fmi1 import FMICallException
from fmu_helpers import Instance

CMD = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd", "cond", "beta1_ddot_cmd")


def test_ik_outputs_follow_sets_between_reads_without_a_step(fmus):
    a = Instance(fmus["IKController"], name="a").init()
    before = a.get_many(CMD)
    a.set("W_11", 1e3)              # tunable parameter
    a.set("x_s_dot", 0.3)           # input
    after = a.get_many(CMD)
    fresh = Instance(fmus["IKController"], name="b").init(W_11=1e3, x_s_dot=0.3).get_many(CMD)
    assert after == fresh and after != before
    a.set("W_11", 1.0)
    a.set("x_s_dot", 0.0)
    assert a.get_many(CMD) == before


def test_plant_outputs_follow_an_input_set_without_a_step(fmus):
    names = ("F1", "F2", "payload_x_ddot")
    a = Instance(fmus["DualCranePlant"], name="a").init()
    before = a.get_many(names)
    a.set("beta1_ddot", 0.5)
    assert a.get_many(names) != before
    a.set("beta1_ddot", 0.0)
    assert a.get_many(names) == before


@pytest.mark.parametrize("mid", ["IKController", "DualCranePlant"])
def test_batched_get_real_is_the_single_reads_and_refuses_other_types(mid, fmus):
    a = Instance(fmus[mid], name="a").init()
    reals = [v for v in a.md.modelVariables if v.type == "Real"]
    batch = a.fmu.getReal([v.valueReference for v in reals])
    assert batch == [a.get(v.name) for v in reals]
    other = next(v for v in a.md.modelVariables if v.type == "String")
    with pytest.raises(FMICallException):  # pythonfmu's TypeError: not a Real variable
        a.fmu.getReal([reals[0].valueReference, other.valueReference])
