"""Plots of a fault run (issue 15): what a user wants to see -- the payload's motion and the
four actuator rates, with the fault instant and the parameter changes (the W change of
reweighting on line) marked.

`fault_figure` draws one or more runs (e.g. the healthy run, the fault without reweighting
and the reweighted one) over each other; `marks` reads the fault instants from a run's
resolved parameter values (the drives' fault_mode / fault_time) and the ramps from its
schedule (`dualcrane.cosim.schedule.Change`s).  matplotlib with the Agg backend: files only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["RATES", "fault_figure", "marks"]

#: the actuator rate columns and their axis labels (SI units)
RATES = (("luff1.rate", "luff1 rate (rad/s)"), ("luff2.rate", "luff2 rate (rad/s)"),
         ("hoist1.rate", "hoist1 rate (m/s)"), ("hoist2.rate", "hoist2 rate (m/s)"))
PAYLOAD = (("plant.payload_x", "payload x - x(0) (m)", 1.0), ("plant.payload_z", "payload z - z(0) (m)", 1.0),
           ("plant.payload_theta", "payload theta - theta(0) (deg)", 180.0 / np.pi))
DRIVES = ("luff1", "luff2", "hoist1", "hoist2")


def marks(values: dict, changes=()) -> tuple:
    """(faults, ramps) of a run: faults [(t, "luff1 stuck"), ...] of the drives whose
    fault_mode is not none ({instance: {variable: value}}, `runner.values_of`); ramps
    [(t_start, t_end, "ik.W_11 x1e+06"), ...] of the schedule's changes."""
    faults = []
    for d in DRIVES:
        v = values.get(d, {})
        mode = str(v.get("fault_mode", "none"))
        if mode != "none":
            faults.append((float(v.get("fault_time", 0.0)), f"{d} {mode}"))
    ramps = []
    for c in changes:
        what = f"x{c.factor:g}" if c.factor is not None else f"= {c.value:g}"
        ramps.append((float(c.time), float(c.time + c.ramp), f"{c.name} {what}"))
    return faults, ramps


def fault_figure(runs: dict, path, faults=(), ramps=(), title: str | None = None, t_range=None) -> Path:
    """Write a figure of ``runs`` ({label: columns with time, plant.payload_x/z/theta and
    the four actuators' rate}) to ``path`` (PNG, PDF, SVG by suffix): three payload panels
    (deviation from the first row) and four rate panels, a red dashed line at each fault
    (t, label) and a shaded band with a line at the start of each parameter ramp (t0, t1,
    label).  t_range: (t_min, t_max) shown (default all)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(c, lab, f) for c, lab, f in PAYLOAD] + [(c, lab, 1.0) for c, lab in RATES]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 2.0 * len(panels)))
    for ax, (col, label, factor) in zip(axes, panels):
        for run, cols in runs.items():
            if col not in cols:
                continue
            t = np.asarray(cols["time"], dtype=float)
            y = np.asarray(cols[col], dtype=float)
            if col.startswith("plant."):
                y = y - y[0]
            ax.plot(t, factor * y, label=run, lw=1.0)
        for t, lab in faults:
            ax.axvline(t, color="red", ls="--", lw=1.2, label=f"fault: {lab} (t = {t:g} s)")
        for t0, t1, lab in ramps:
            if t1 > t0:
                ax.axvspan(t0, t1, color="tab:green", alpha=0.15)
            ax.axvline(t0, color="tab:green", ls=":", lw=1.2, label=f"change: {lab} (t = {t0:g} s"
                       + (f", ramp to {t1:g} s)" if t1 > t0 else ")"))
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    if t_range is not None:
        axes[-1].set_xlim(*t_range)
    axes[-1].set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    axes[0].legend(seen.values(), seen.keys(), fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
