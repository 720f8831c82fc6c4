"""The run records of the C++ hosts (``--engine libcosim`` / ``ecos``) carry what the plots
of drives, faults and W changes need (issue 15, `dualcrane.cli.fault_plots.record_marks`),
as the fmpy engine's do: the resolved parameter values (``values``: the drives' rate
limits, the IK's) and the changes the run applied (``schedule``: the files' dualcrane.schedule
annotations, then ``--at``).  The hosts run a flattened archive and bypassed
`runner.run_one`, where those are filled, so their records had neither (``values`` None,
``schedule`` None: no limit bands, no W change in the figures).

The shipped `Limits_rate` for 0.3 s with a W change at 0.1 s (``--at``, `RunRequest.schedule`):
the host's record equals the fmpy engine's in both, and its marks are the limit bands of
the four drives and the change.
"""

import pytest

from dualcrane.cosim import ecos_host, libcosim_host
from dualcrane.cosim.schedule import Change
from dualcrane.experiments import paper
from dualcrane.experiments.record import build_record
from dualcrane.experiments.request import RunRequest, run

STOP = 0.3
AT = (Change(0.1, "ik", "W_11", factor=10.0),)
HOSTS = [pytest.param("libcosim", marks=pytest.mark.prerequisite("libcosim (libcosimpy)", libcosim_host.available(),
                                                                  "pip install -e .[test]")),
         pytest.param("ecos", marks=pytest.mark.prerequisite("Ecos (ecospy, libtbb12)", ecos_host.available(),
                                                              "pip install -e .[test]"))]


def record_of(engine):
    case = RunRequest(engine, scenario=paper.LIMITS_NAME, engine=engine, stop_time=STOP, schedule=AT)
    res, _ = run(case)
    assert res.ok, res.error
    return build_record(case, res)


@pytest.fixture(scope="module")
def fmpy_record(fmu_dir):
    return record_of("fmpy")


@pytest.mark.parametrize("engine", HOSTS)
def test_a_hosts_run_record_has_the_values_and_the_schedule(fmpy_record, engine):
    from dualcrane.cli.fault_plots import record_marks
    rec = record_of(engine)
    assert rec["values"] == fmpy_record["values"]
    assert rec["schedule"] == fmpy_record["schedule"] and len(rec["schedule"]) == 1
    assert rec["values"]["luff2"]["rate_limit"] == paper.LIMITS_RATES[1]
    assert rec["values"]["ik"]["rate_limit_Lh2"] == paper.LIMITS_RATES[3]
    marks = record_marks(rec)
    assert marks.bands == {d: {"rate": r} for d, r in zip(("luff1", "luff2", "hoist1", "hoist2"), paper.LIMITS_RATES)}
    assert [(t0, lab) for t0, _, lab in marks.ramps] == [(0.1, "ik.W_11 x10")]
