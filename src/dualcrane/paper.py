"""The dissertation's runs as Scenarios (with the settings of ERRATA.md), and their
comparison with Tables 2, 4 and 5.

This module is the single table of scenario definitions: the `paper` command, the tests
and the generated parameter sets all build their runs from `table2_scenario` and
`run_scenario`.
"""

from __future__ import annotations

import math

from . import paper_data as pd
from .geometry import CraneGeometry
from .plant import PlantParams
from .scenario import Scenario
from .ship import ShipMotion, Sinusoid

#: Ramp-in of the ship motion (ERRATA.md: about 3 s open loop, about 5 s closed loop), s.
OPEN_LOOP_RAMP = 3.0
CLOSED_LOOP_RAMP = 5.0
OPEN_LOOP_DURATION = 1000.0
CLOSED_LOOP_DURATION = 100.0

#: Weighting of each Table 4 label (ERRATA.md "Weights").
_W_BY_LABEL = {
    "Power": "constant_power_symmetric",
    "Coord. Balance": "coordinate_balance",
    "Jib1-off": "luff1_off",
    "Hoist2-off": "hoist2_off",
    "Jib2-slo": "luff2_slow",
    "FP": "franklin_powell",
}
#: The runs labelled "Identity" that really used W = I; the others used the listing's
#: constant power weights.
_TRUE_IDENTITY = {"Run06", "Run07"}


def paper_plant() -> PlantParams:
    return PlantParams(CraneGeometry())


def table2_scenario(T_F: float, rho_deg: float, duration: float = OPEN_LOOP_DURATION) -> Scenario:
    """Open-loop Table 2 run: 0.1 m surge at period T_F, payload 5 m above the hinges."""
    return Scenario(
        name=f"Table2_T{T_F:g}_rho{rho_deg:g}", plant=paper_plant(), height=5.0,
        rho_I=math.radians(rho_deg),
        ship=ShipMotion((Sinusoid("surge", 0.1, T_F),), OPEN_LOOP_RAMP),
        control="off", duration=duration, output_step=0.01,
        description=f"Table 2: open loop, surge 0.1 m at {T_F:g} s, rho = {rho_deg:g} deg, payload +5 m")


def _components(excitation):
    out = []
    for dof, amp, period in excitation:
        out.append(Sinusoid(dof, math.radians(amp) if dof == "pitch" else amp, period))
    return tuple(out)


def run_weighting(name: str) -> str:
    label = pd.TABLE4[name][0]
    if label == "Identity":
        return "identity" if name in _TRUE_IDENTITY else "constant_power"
    return _W_BY_LABEL[label]


def run_scenario(name: str, control: str = "ik", duration: float = CLOSED_LOOP_DURATION) -> Scenario:
    """Closed-loop run of Table 4 (control='off' gives the same run with the cranes held)."""
    if name not in pd.TABLE4:
        raise KeyError(f"unknown run {name!r}; known: {', '.join(pd.TABLE4)}")
    label, rho, height, excitation, _ = pd.TABLE4[name]
    bandwidth = 10.0 if name == "Run08A" else 500.0  # ERRATA.md: Run08A is a double pole at -10 rad/s
    desc = ", ".join(f"{d} {a:g}{' deg' if d == 'pitch' else ' m'} / {p:g} s" for d, a, p in excitation)
    return Scenario(
        name=name if control == "ik" else f"{name}_off", plant=paper_plant(), height=float(height),
        rho_I=math.radians(rho), ship=ShipMotion(_components(excitation), CLOSED_LOOP_RAMP),
        control=control, W=run_weighting(name), actuator_bandwidth=bandwidth,
        duration=duration, output_step=0.01,
        description=f"Table 4 {name}: W {label}, rho {rho} deg, payload {height:+g} m, {desc}")


def table2_values(metrics: dict, scenario: Scenario) -> dict:
    """Our Table 2 row (table units) from a result's metrics."""
    c = scenario.configuration()
    return {"L_h": c.Lh1, "X_max": metrics["X_max"], "Z_max": metrics["Z_max"],
            "theta_max_deg": math.degrees(metrics["theta_max"]), "J_l": metrics["J_l"],
            "J_theta": metrics["J_theta"], "J_l_theta": metrics["J_l_theta"]}


def run_values(metrics: dict) -> dict:
    """Our Table 4/5 values (table units, per crane [c1, c2]) from a result's metrics."""
    return {
        "hoist_rate_max": metrics["hoist_rate_max"],
        "luff_rate_max_deg_s": [math.degrees(v) for v in metrics["luff_rate_max"]],
        "tension_max_kN": [v / 1e3 for v in metrics["tension_max"]],
        "torque_max_kNm": [v / 1e3 for v in metrics["torque_max"]],
        "power_max_kW": metrics["power_max"] / 1e3,
        "J_rate": metrics["J_rate"],
        "J_power_kW": metrics["J_power"] / 1e3,
        "J_L_theta": metrics["J_l_theta"],
    }


def paper_run_values(name: str) -> dict:
    """The table's values for a run in the layout of `run_values` (per crane where given)."""
    tq, hr, lr, pw, jr, jp, jl = pd.TABLE5[name]
    ten = pd.TABLE4[name][4]
    return {"hoist_rate_max": hr, "luff_rate_max_deg_s": lr, "tension_max_kN": ten,
            "torque_max_kNm": [v * 100.0 for v in tq] if isinstance(tq, list) else tq * 100.0,
            "power_max_kW": pw, "J_rate": jr, "J_power_kW": jp, "J_L_theta": jl}


def compare_value(paper, ours):
    """Relative error |ours - paper| / |paper|; per-crane values compare crane by crane,
    a single table value with the larger of our two cranes (ERRATA.md)."""
    if isinstance(paper, list):
        return [compare_value(p, o) for p, o in zip(paper, ours)]
    if isinstance(ours, list):
        ours = max(ours)
    if paper == 0.0:
        return 0.0 if abs(ours) < 1e-6 else math.inf
    return abs(ours - paper) / abs(paper)


def max_of(v):
    return max(v) if isinstance(v, list) else v
