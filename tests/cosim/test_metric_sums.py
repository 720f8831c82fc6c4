"""Metrics without the series (#12 "memory flat"): `core.metrics.MetricSums` sums them on
line from the blocks of rows the master writes, and gives `core.metrics.all_metrics`'s
values bit for bit (two paths: the summed blocks against the whole series; both round the
exact sum once, so the order and the blocks do not matter)."""

import math

import numpy as np
import pytest

from dualcrane.core.metrics import SIGNALS, MetricSums, all_metrics
from dualcrane.experiments.request import RunRequest
from dualcrane.experiments.runner import run_one
from dualcrane.experiments.sweep import run_sweep

from .test_streaming import CHEAP_CRANE


def _compare(ref, got):
    assert set(got) == set(ref)
    for k, v in ref.items():
        assert got[k] == v, (k, got[k], v)  # bit for bit


@pytest.mark.parametrize("frame", ["inertial", "ship"])
def test_summed_blocks_give_the_metrics_of_the_whole_series(frame):
    rng = np.random.default_rng(7)
    n = 100_001
    s = {k: rng.normal(size=n) * 1e3 for k in SIGNALS}
    s["time"] = np.arange(n) * 0.01
    ref = all_metrics(s, 2.0, 3.0, 1.5, ship_translation_frame=frame)
    sums = MetricSums(2.0, 3.0, 1.5, ship_translation_frame=frame)
    i = 0
    while i < n:  # blocks of any length, one row included
        b = int(rng.integers(1, 1500))
        sums.add({k: v[i:i + b] for k, v in s.items()})
        i += b
    _compare(ref, sums.result())
    # and the sums are the exact ones, rounded once (numpy's pairwise sum is a few eps off)
    exact = math.fsum((np.abs(s["power"][:-1]) * np.diff(s["time"])).tolist()) / (s["time"][-1] - s["time"][0])
    assert ref["J_power"] == exact


def test_without_the_payload_signals_there_are_no_metrics():
    sums = MetricSums(2.0, 3.0, 1.5)
    sums.add({"time": np.arange(5.0), "F1": np.ones(5)})
    assert sums.result() == {}
    sums = MetricSums(2.0, 3.0, 1.5)
    sums.add({k: np.zeros(1) for k in SIGNALS})  # one row: no mean
    assert sums.result() == {}


def test_a_run_that_keeps_no_columns_has_the_metrics_of_one_that_keeps_them(make_system, tmp_path):
    """Through the master (2501 rows: blocks of 1024 and a rest): keep=() against the whole run in memory."""
    d = make_system("crane", CHEAP_CRANE)
    case = RunRequest("c", system=str(d), stop_time=250.0, step=0.1)
    whole, ref = run_one(case)
    assert len(whole.columns["time"]) == 2501
    streamed, got = run_one(case, output=tmp_path / "c.csv", keep=())
    assert streamed.columns == {} and streamed.info["end_time"] == 250.0
    assert "J_rate" in got and "power_max" in got
    _compare(ref, got)
    # a sweep case keeps no columns either (no --results: no CSV at all) and is complete
    rows = run_sweep([case], tmp_path / "sweep.csv", jobs=1)
    assert rows[0]["completed"] is True, rows[0]
    assert rows[0]["J_l_theta"] == got["J_l_theta"] and rows[0]["tension_max_2"] == got["tension_max"][1]
