"""The 1/32 scale model of Chapter VII and Table 6 (dualcrane.experiments.labmodel)."""

import json
import math

import numpy as np
import pytest

from dualcrane.experiments import labmodel as lm
from dualcrane.core.metrics import input_calibration
from dualcrane.engine.reference import simulate
from dualcrane.core.scaling import scale_metrics

LAM = lm.LAMBDA
SQ = math.sqrt(LAM)

#: Half a unit of Table 6's last printed digit (0.1 mm): a printed value v means [v - 0.05, v + 0.05].
PRINT_HALF_UNIT_MM = 0.05
#: Relative agreement of the lab run with lambda x the full-scale run: both are integrated
#: by DOP853 at rtol 1e-10 with the same absolute tolerances, which at lab scale are
#: 32 times looser relative to the lengths; measured differences are ~1e-11.
FROUDE_IMAGE_RTOL = 1e-6


def test_cases_and_table_transcription():
    """TABLE6's reductions agree with its own J values (a transcription check): each printed
    reduction is 100 (1 - J / J_ref) up to the rounding of J and J_ref to 0.1 mm."""
    assert lm.CASES == ("Lab_surge", "Lab_surge_rho10", "Lab_heave", "Lab_pitch", "Lab_combined")
    assert set(lm.TABLE6) == set(lm.CASES)
    for case, row in lm.TABLE6.items():
        j_in = row["input"]
        for key in ("uncontrolled", "controlled"):
            for col in ("simulation", "model"):
                j = row[key][col]
                tol = 100 * PRINT_HALF_UNIT_MM * (1 / j_in + j / j_in ** 2) + 0.05  # + the printed 0.1 %
                printed = row[key]["reduction_vs_input"][col]
                assert printed == pytest.approx(100 * (1 - j / j_in), abs=tol), (case, key, col)
        for col in ("simulation", "model"):
            ju, jc = row["uncontrolled"][col], row["controlled"][col]
            tol = 100 * PRINT_HALF_UNIT_MM * (1 / ju + jc / ju ** 2) + 0.05
            assert row["controlled"]["reduction_vs_uncontrolled"][col] == pytest.approx(100 * (1 - jc / ju), abs=tol)


def test_lab_scenarios_are_the_stated_forcing():
    """The captions' forcing (31.25 mm at 2.65 s, 5 deg at 2.12 s), height 12.7 mm (z down),
    rho, and the assumed settings at lab scale."""
    for case in lm.CASES:
        for control in ("ik", "off"):
            sc = lm.lab_scenario(case, control)
            assert sc.name == case and sc.control == control
            assert sc.height == pytest.approx(-0.0127, rel=1e-12)
            assert sc.rho_I == pytest.approx(math.radians(10.0 if case == "Lab_surge_rho10" else 0.0))
            for c in sc.ship.components:
                if c.dof == "pitch":
                    assert (c.amplitude, round(c.period, 2)) == (pytest.approx(math.radians(5.0)), 2.12)
                else:
                    assert (c.amplitude, round(c.period, 2)) == (pytest.approx(0.03125), 2.65)
            assert sc.actuator_bandwidth == pytest.approx(500.0)  # Eq. IV.12 unchanged in the lab
            assert sc.W == "constant_power" and sc.W_scale == pytest.approx((1, 1, 1, 1))  # the listing's numbers
            assert sc.duration == pytest.approx(200.0 * SQ) and sc.ship.ramp_time == pytest.approx(5.0 * SQ)
            g = sc.geom
            assert (g.ds1, g.Lb1, g.dp1, g.dp2) == pytest.approx((36 / 32, 24 * math.sqrt(2) / 32, 12 / 32, 12 / 32))
            assert lm.metric_lever(sc) == pytest.approx(0.375)
    dofs = {case: sorted(c.dof for c in lm.lab_scenario(case).ship.components) for case in lm.CASES}
    assert dofs["Lab_combined"] == ["heave", "pitch", "surge"] and dofs["Lab_heave"] == ["heave"]
    with pytest.raises(KeyError):
        lm.lab_scenario("Lab_roll")
    with pytest.raises(ValueError):
        lm.full_scale_scenario("Lab_surge", control="on")


# Table 6's Input column, our value and the tolerance: surge and heave within the printed
# digit; pitch and combined 2.7 % and 1.1 % high because the lever 0.375 m is kept (a lever
# of 0.36 m would fit them to their digits; see labmodel's docstring).
INPUT_TOL = {"Lab_surge": ("abs", PRINT_HALF_UNIT_MM), "Lab_surge_rho10": ("abs", PRINT_HALF_UNIT_MM),
             "Lab_heave": ("abs", PRINT_HALF_UNIT_MM), "Lab_pitch": ("rel", 0.03), "Lab_combined": ("rel", 0.015)}


@pytest.mark.parametrize("case", lm.CASES)
def test_input_column(case):
    sc = lm.lab_scenario(case, "off")
    j = 1e3 * lm.input_j(sc)
    kind, tol = INPUT_TOL[case]
    paper = lm.TABLE6[case]["input"]
    assert j == (pytest.approx(paper, abs=tol) if kind == "abs" else pytest.approx(paper, rel=tol))


def test_input_column_rejects_the_full_payload_length_lever():
    """With dp1 + dp2 = 0.75 m as the lever the pitch and combined inputs would be about 41
    and 53 mm, not 20.0 and 36.4: the evidence for the 0.375 m lever."""
    sc = lm.lab_scenario("Lab_pitch", "off")
    t = np.arange(int(round(sc.duration / sc.output_step)) + 1) * sc.output_step
    th = [sc.ship.evaluate(float(tt)).theta for tt in t]
    zero = np.zeros_like(t)
    j_full_lever = 1e3 * input_calibration(t, zero, zero, th, sc.geom.payload_length)
    assert j_full_lever == pytest.approx(2 * 1e3 * lm.input_j(sc), rel=1e-12)
    assert abs(j_full_lever - 20.0) / 20.0 > 1.0


@pytest.mark.parametrize("control, full_duration", [("off", 30.0), ("ik", 8.0)])
def test_lab_scenario_is_the_froude_image(control, full_duration):
    """A short run at both scales, same number of samples: every payload sample and
    J_L+theta of the lab run are lambda times the full-scale ones (the combined case, so
    all three motions and the payload rotation take part)."""
    full = lm.full_scale_scenario("Lab_combined", control).with_(duration=full_duration)
    lab = lm.lab_scenario("Lab_combined", control).with_(duration=full_duration * SQ)
    rf, rl = simulate(full), simulate(lab)
    assert rf.error is None and rl.error is None
    cf, cl = rf.columns, rl.columns
    assert len(cf["time"]) == len(cl["time"]) == int(round(full_duration / 0.01)) + 1
    assert np.allclose(cl["time"], SQ * cf["time"], rtol=1e-12, atol=1e-12)
    amp = np.max(np.abs(cf["payload_x"]))
    assert np.max(np.abs(cl["payload_x"] - LAM * cf["payload_x"])) <= FROUDE_IMAGE_RTOL * LAM * amp
    th_amp = np.max(np.abs(cf["payload_theta"]))
    assert np.max(np.abs(cl["payload_theta"] - cf["payload_theta"])) <= FROUDE_IMAGE_RTOL * th_amp
    mf, ml = lm.metrics_of(cf, full), lm.metrics_of(cl, lab)
    assert ml["J_l_theta"] == pytest.approx(scale_metrics(mf, LAM)["J_l_theta"], rel=FROUDE_IMAGE_RTOL)
    assert ml["J_l_theta"] == pytest.approx(LAM * mf["J_l_theta"], rel=FROUDE_IMAGE_RTOL)


def test_heave_uncontrolled_follows_the_input_exactly():
    """Uncontrolled heave with symmetric cables: the suspension is a rigid translation of the
    jib tips, so the payload follows the ship exactly (x = theta = 0) and J equals the input
    J (analytic; measured: 5e-15 relative, the engine's tolerance is 1e-10)."""
    sc = lm.lab_scenario("Lab_heave", "off")
    res = simulate(sc)
    assert res.error is None
    c = res.columns
    assert np.max(np.abs(c["payload_x"])) < 1e-12 and np.max(np.abs(c["payload_theta"])) < 1e-12
    assert np.max(np.abs((c["payload_z"] - c["payload_z"][0]) - c["z_s"])) < 1e-9 * 0.03125
    assert lm.metrics_of(c, sc)["J_l_theta"] == pytest.approx(lm.input_j(sc), rel=1e-9)
    assert 1e3 * lm.input_j(sc) == pytest.approx(lm.TABLE6["Lab_heave"]["uncontrolled"]["simulation"],
                                                 abs=PRINT_HALF_UNIT_MM)


def test_table6_bookkeeping_and_report(tmp_path):
    """table6 with a stand-in runner (J = 2 x input uncontrolled, 0.1 x input controlled):
    the reductions are Table 6's definitions; write_report writes both files."""
    inputs = {case: lm.input_j(lm.lab_scenario(case, "off")) for case in lm.CASES}
    calls = []

    def run(sc):
        calls.append((sc.name, sc.control))
        return {"J_l_theta": inputs[sc.name] * (2.0 if sc.control == "off" else 0.1)}

    seen = []
    tab = lm.table6(run=run, progress=lambda i, n, label: seen.append((i, n)))
    assert len(calls) == 10 and seen[-1] == (10, 10)
    for case in lm.CASES:
        row = tab["cases"][case]
        assert row["input_mm"] == pytest.approx(1e3 * inputs[case], rel=1e-12)
        assert row["uncontrolled"]["reduction_vs_input_pct"] == pytest.approx(-100.0)
        assert row["controlled"]["reduction_vs_input_pct"] == pytest.approx(90.0)
        assert row["controlled"]["reduction_vs_uncontrolled_pct"] == pytest.approx(95.0)
        p = lm.TABLE6[case]["uncontrolled"]["simulation"]
        assert row["uncontrolled"]["rel_diff_simulation"] == pytest.approx((2e3 * inputs[case] - p) / p)
    md, js = lm.write_report(tab, tmp_path / "r.md", tmp_path / "r.json")
    text = md.read_text()
    assert text.startswith("## Table 6: the 1/32 scale model")
    for label in ("Surge, rho=10", "Combined", "Assumed model", "What was tried"):
        assert label in text
    data = json.loads(js.read_text())
    assert data["cases"]["Lab_pitch"]["controlled"]["reduction_vs_uncontrolled_pct"] == pytest.approx(95.0)
    assert data["lambda"] == pytest.approx(LAM)


# --- the reproduction (slow: ~3 min) ---------------------------------------------------------

#: Accepted range of ours / Table 6 simulation, from the study in labmodel's docstring.
#: These bands are set around our present results: they catch a regression of the lab
#: model and keep the documented gaps honest, they do not claim agreement with Table 6.
#: uncontrolled surge/pitch/combined depend on the model's unknown dimensions (Table 6 lies
#: between our 1/32 rig and a 37 m / 32 jib); the controlled residuals are 1.2-5 x lower (as
#: for the full-scale combined runs, docs/errata.md#e24, #e25); heave is exact (input) and pure
#: actuator lag (the printed 0.2 means 0.15-0.25 mm).
KNOWN_RATIO = {
    ("Lab_surge", "uncontrolled"): (0.88, 1.0),
    ("Lab_pitch", "uncontrolled"): (0.60, 0.75),
    ("Lab_combined", "uncontrolled"): (0.57, 0.70),
    ("Lab_surge", "controlled"): (0.35, 0.65),
    ("Lab_surge_rho10", "controlled"): (0.6, 1.0),
    ("Lab_heave", "controlled"): (0.75, 1.25),
    ("Lab_pitch", "controlled"): (0.18, 0.40),
    ("Lab_combined", "controlled"): (0.12, 0.30),
}
#: Ours versus the measured model (uncontrolled): the 1/32 rig reproduces the measured
#: swing within 12 % (surge +9 %, pitch -2 %, combined -11 %, rho = 10: +23 %).
MODEL_RTOL = {"Lab_surge": 0.12, "Lab_pitch": 0.12, "Lab_combined": 0.12, "Lab_surge_rho10": 0.30}


@pytest.mark.slow
def test_table6_reproduction():
    tab = lm.table6(jobs=2)
    cases = tab["cases"]
    for (case, key), (lo, hi) in KNOWN_RATIO.items():
        e = cases[case][key]
        assert e.get("error") is None
        ratio = e["simulated_mm"] / e["table_simulation_mm"]
        assert lo <= ratio <= hi, (case, key, e["simulated_mm"], e["table_simulation_mm"])
    for case, tol in MODEL_RTOL.items():
        e = cases[case]["uncontrolled"]
        assert e["simulated_mm"] == pytest.approx(e["table_model_mm"], rel=tol), case
    heave = cases["Lab_heave"]
    assert heave["uncontrolled"]["simulated_mm"] == pytest.approx(heave["input_mm"], rel=1e-9)
    assert heave["uncontrolled"]["simulated_mm"] == pytest.approx(19.8, abs=PRINT_HALF_UNIT_MM)
    # the IK removes >= 93 % of the uncontrolled motion in every case (Table 6: 93.2-99.0 %)
    for case in lm.CASES:
        assert cases[case]["controlled"]["reduction_vs_uncontrolled_pct"] >= 93.0, case
    # rho = 10 uncontrolled: Table 6's 11.8 mm (below the input) is not reproduced; ours
    # exceeds the input like every forced pendulum below resonance
    assert cases["Lab_surge_rho10"]["uncontrolled"]["simulated_mm"] > cases["Lab_surge_rho10"]["input_mm"]
