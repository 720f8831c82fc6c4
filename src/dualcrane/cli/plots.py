"""The dissertation's figure set for a run, as PNG files (matplotlib, no display needed).

For each run: payload x, z, theta against the ship motion (Figures 40, 64); beta,
beta_dot, L_h, L_h_dot (Figure 65); the inertial hoist-fall angles rho_I (Figure 66);
cable tensions (Figure 67); jib torques; power (Figure 68); with a motion base, its leg
strokes, rates and accelerations against the Appendix F limits; in a sea, the wave elevation.  Several runs (for example
control on and off) are overlaid, labelled by name.  Inputs are column dicts with the
core's signal names (see `dualcrane.core.results`), SI units; plots use deg, kN, kW.
With the runs' records (`dualcrane.experiments.record`: rig, frame, completion) each
legend carries the run's J_L+theta on its own rig and frame, and a run that did not
finish is marked "[stopped at t = ... s (reason)]" with a dotted line at its last time.

Drives, faults and cables (issue 15, `dualcrane.cli.fault_plots`): with a run's record
(``meta[label]["record"]``, or its ``Marks`` as ``meta[label]["marks"]``) every figure
marks the fault instants (red dashed) and the scheduled changes such as the W change
(green dotted, the ramp shaded); crane_motion draws the drives' rate and position limit
bands; tensions shades the slack intervals of each cable and names the peak snap; and
drives.png (`fault_plots.fault_figure`) shows payload, tensions and each drive's position
and rate with all of these, whenever a run has any of them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _has(cols, *keys):
    return all(k in cols for k in keys)


def run_labels(runs: dict, meta: dict | None) -> dict:
    """{label: legend label}: with a run's metadata (``meta[label]``: ``rig`` = (Lb1, Lb2,
    payload length), ``frame``, ``stopped`` = "stopped at t = ... s (reason)" or None), the
    legend carries the run's J_L+theta on its own rig and frame (as `dualcrane metrics`
    computes it) and marks a run that did not finish."""
    from dualcrane.core.metrics import all_metrics
    out = {}
    for label, c in runs.items():
        m = (meta or {}).get(label) or {}
        text = label
        if m.get("rig") and _has(c, "payload_x", "payload_z", "payload_theta") and len(c["time"]) > 1:
            try:
                j = all_metrics(c, *m["rig"], ship_translation_frame=m.get("frame") or "inertial")["J_l_theta"]
                text += f", J_L+theta {j:.4g} m"
            except (KeyError, ValueError):
                pass
        if m.get("stopped"):
            text += f" [{m['stopped']}]"
        out[label] = text
    return out


def plot_runs(runs: dict, out_dir, title: str = "", meta: dict | None = None) -> list[Path]:
    """runs: {label: columns}; writes PNGs into out_dir and returns their paths.  meta:
    {label: {"rig": (Lb1, Lb2, Lp), "frame": ..., "stopped": text or None}} (`run_labels`);
    a stopped run's last time is marked with a dotted line in every plot; with frame
    "ship" the payload displacements are the dissertation's (`core.metrics.payload_position`),
    the ones its metrics use."""
    from dualcrane.core.metrics import payload_position
    from dualcrane.cli import fault_plots as fp
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    first = next(iter(runs.values()))
    names = run_labels(runs, meta)
    runs = {names[k]: v for k, v in runs.items()}
    frames = {names[k]: ((meta or {}).get(k) or {}).get("frame") or "inertial" for k in names}
    stops = [(names[k], float(runs[names[k]]["time"][-1])) for k in names
             if ((meta or {}).get(k) or {}).get("stopped") and len(runs[names[k]]["time"])]
    # the drives' marks (issue 15) of each run that has a record, within the times it covers
    per_run = {}
    for k in names:
        m = (meta or {}).get(k) or {}
        mk = m.get("marks")
        if mk is None and m.get("record"):
            mk = fp.record_marks(m["record"])
        t = runs[names[k]].get("time")
        if mk is not None and t is not None and len(t):
            per_run[names[k]] = mk.within(float(t[0]), float(t[-1]))
    faults, ramps, bands = fp.merge_marks(per_run)
    slack = [sorted({iv for c in runs.values() for iv in fp.slack_intervals(c, i)}) for i in (1, 2)]
    snaps = [p for c in runs.values() for p in [fp.snap_peak(c)] if p is not None]

    def mark_stops(fig):
        for a in fig.axes:
            for _, t in stops:
                a.axvline(t, color="k", ls=":", lw=0.8)
            for t, _ in faults:
                a.axvline(t, color="red", ls="--", lw=1.0)
            for t0, t1, _ in ramps:
                if t1 > t0:
                    a.axvspan(t0, t1, color="tab:green", alpha=0.12, lw=0)
                a.axvline(t0, color="tab:green", ls=":", lw=1.2)
        if fig.axes and (faults or ramps):  # what the lines are: named once, at the top of the first panel
            a = fig.axes[0]
            for t, lab, colour, ha in [(f[0], f[1], "red", "right") for f in faults] + \
                    [(r[0], r[2], "tab:green", "left") for r in ramps]:
                a.text(t, 0.98, " " + lab.split(" (")[0] + " ", transform=a.get_xaxis_transform(), color=colour,
                       fontsize=6, rotation=90, va="top", ha=ha, clip_on=True, in_layout=False)

    def save(fig, name):
        mark_stops(fig)
        fig.suptitle(f"{title} - {name.replace('_', ' ')}" if title else name.replace("_", " "))
        fig.tight_layout()
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    # payload motion against ship motion
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    if _has(first, "x_s"):
        ax[0].plot(first["time"], first["x_s"] - first["x_s"][0], "b", lw=0.8, label="ship surge x_s")
        ax[1].plot(first["time"], first["z_s"] - first["z_s"][0], "b", lw=0.8, label="ship heave z_s")
        ax[2].plot(first["time"], np.degrees(first["theta_s"]), "b", lw=0.8, label="ship pitch theta_s")
    for label, c in runs.items():
        if not _has(c, "payload_x"):
            continue
        try:
            px, pz = payload_position(c, frames.get(label, "inertial"))
        except (KeyError, ValueError):
            px, pz = c["payload_x"], c["payload_z"]
        ax[0].plot(c["time"], px - px[0], lw=1.0, label=f"payload x ({label})")
        ax[1].plot(c["time"], pz - pz[0], lw=1.0, label=f"payload z ({label})")
        ax[2].plot(c["time"], np.degrees(c["payload_theta"] - c["payload_theta"][0]), lw=1.0,
                   label=f"payload theta ({label})")
    for a, yl in zip(ax, ("x - x(0) (m)", "z - z(0) (m, down)", "angle (deg)")):
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    ax[-1].set_xlabel("time (s)")
    save(fig, "payload_motion")

    if _has(first, "beta1", "Lh1"):
        fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
        for label, c in runs.items():
            for i, (key, conv, a) in enumerate((("beta", math.degrees(1), ax[0, 0]), ("beta_dot", math.degrees(1), ax[0, 1]),
                                                ("Lh", 1.0, ax[1, 0]), ("Lh_dot", 1.0, ax[1, 1]))):
                base = key.split("_")[0]
                suffix = key[len(base):]
                for j in (1, 2):
                    name = f"{base}{j}{suffix}"
                    if name in c:
                        a.plot(c["time"], conv * c[name], lw=0.9, label=f"{name} ({label})")
        for a, yl in zip(ax.flat, ("luff angle beta (deg)", "luff rate (deg/s)", "hoist length L_h (m)", "hoist rate (m/s)")):
            a.set_ylabel(yl)
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7)
        _draw_bands(ax, bands)
        ax[1, 0].set_xlabel("time (s)")
        ax[1, 1].set_xlabel("time (s)")
        save(fig, "crane_motion")

    for name, keys, conv, ylabel in (("hoist_fall_angles", ("rho_I1", "rho_I2"), math.degrees(1), "rho_I (deg)"),
                                     ("tensions", ("F1", "F2"), 1e-3, "cable tension (kN)"),
                                     ("jib_torques", ("tau1", "tau2"), 1e-3, "jib torque (kN m)"),
                                     ("power", ("power",), 1e-3, "power (kW)")):
        if not _has(first, keys[0]):
            continue
        fig, ax = plt.subplots(figsize=(9, 4))
        for label, c in runs.items():
            for k in keys:
                if k in c:
                    ax.plot(c["time"], conv * c[k], lw=0.9, label=f"{k} ({label})")
        if name == "tensions":
            for i, (ivs, colour) in enumerate(zip(slack, ("tab:orange", "tab:purple"))):
                for j, (t0, t1) in enumerate(ivs):
                    ax.axvspan(t0, t1, color=colour, alpha=0.15, lw=0, label=f"cable {i + 1} slack" if j == 0 else None)
            if snaps:
                v, t, kind = max(snaps)
                ax.axvline(t, color="tab:purple", ls="-.", lw=1.0,
                           label=f"peak snap tension {v / 1e3:.4g} kN at t = {t:.6g} s (impulse / plant substep)"
                           if kind == "tension" else f"peak snap impulse {v:.4g} N s at t = {t:.6g} s")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        save(fig, name)

    if per_run and any(per_run.values()) or any(slack) or snaps:
        notes = sorted({m.note for m in per_run.values() if m.note})
        head = f"{title} - drives, faults and cables" if title else "drives, faults and cables"
        p = fp.fault_figure(runs, out / "drives.png", faults, ramps, title=head, bands=bands, notes=notes)
        written.append(p)

    legs = [k for k in ("stroke", "rate", "acceleration") if _has(first, f"ship.leg_{k}_1")]
    if legs and np.any(np.asarray(first["ship.leg_stroke_1"]) != 0.0):
        # the motion base (ShipMotion with hexapod on; off, the legs stay 0): the first run drives it
        from dualcrane.core.hexapod import HexapodLimits
        lim = HexapodLimits()
        fig, ax = plt.subplots(len(legs), 1, figsize=(9, 2.6 * len(legs) + 1), sharex=True, squeeze=False)
        for a, q in zip(ax[:, 0], legs):
            for i in range(1, 7):
                a.plot(first["time"], 1e3 * first[f"ship.leg_{q}_{i}"], lw=0.8, label=f"leg {i}")
            limit = 1e3 * {"stroke": lim.stroke, "rate": lim.speed, "acceleration": lim.acceleration}[q]
            if q == "stroke" or np.max(np.abs(1e3 * first[f"ship.leg_{q}_1"])) > 0.2 * limit:
                for sgn in (-1, 1):
                    a.axhline(sgn * limit, color="r", ls="--", lw=0.8)
            a.set_ylabel({"stroke": "stroke (mm)", "rate": "leg rate (mm/s)", "acceleration": "leg accel. (mm/s2)"}[q])
            a.grid(True, alpha=0.3)
        ax[0, 0].legend(fontsize=7, ncol=6, loc="upper right")
        ax[-1, 0].set_xlabel("time (s)")
        save(fig, "motion_base_legs")
    if _has(first, "ship.elevation") and np.any(np.asarray(first["ship.elevation"]) != 0.0):
        fig, ax = plt.subplots(figsize=(9, 3.5))
        ax.plot(first["time"], first["ship.elevation"], "b", lw=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("wave elevation (m, up)")
        ax.grid(True, alpha=0.3)
        save(fig, "wave_elevation")
    return written


def _draw_bands(ax, bands) -> None:
    """The drives' limit bands on crane_motion's 2 x 2 panels (beta, beta_dot / L_h,
    L_h_dot; deg and m): dashed lines at the position and rate limits near the data, named
    in the panel's legend (one entry for the drives that share a limit); a limit far outside
    the data is named in the panel, not drawn."""
    from dualcrane.cli.fault_plots import CHANNEL, _set_ylim, band
    panels = {("rad", "position"): ax[0, 0], ("rad", "rate"): ax[0, 1], ("m", "position"): ax[1, 0],
              ("m", "rate"): ax[1, 1]}
    # per panel: {the limit's text: (its lines [(y, colour)], the drives that have it)}
    found = {id(a): {} for a in panels.values()}
    for d, b in bands.items():
        base, unit = CHANNEL[d]
        for kind in ("position", "rate"):
            a = panels[(unit, kind)]
            name = base if kind == "position" else f"{base}_dot"
            # in the colour of the channel's (first run's) line: a panel holds both cranes' channels
            colour = next((ln.get_color() for ln in a.get_lines() if str(ln.get_label()).startswith(f"{name} (")), "k")
            for v, who in b.get(kind, []):
                ys, text = band(kind, v, unit, who)
                lines, drives = found[id(a)].setdefault(text, ([], []))
                lines += [(y, colour) for y in ys]
                drives.append(d)
    for a in panels.values():
        if not found[id(a)]:
            continue
        ys = [y for ln in a.get_lines() for y in np.asarray(ln.get_ydata(), dtype=float).ravel() if np.isfinite(y)]
        if not ys:
            continue
        off = _set_ylim(a, [y for lines, _ in found[id(a)].values() for y, _ in lines], min(ys), max(ys))
        far = []
        for text, (lines, drives) in found[id(a)].items():
            label = f"{', '.join(drives)} {text}"
            for y, colour in lines:
                if y not in off:
                    a.axhline(y, color=colour, ls="--", lw=0.9, label=label)
                    label = None  # one legend entry per limit
            if any(y in off for y, _ in lines):
                far.append(f"{', '.join(drives)} {text}")
        if far:
            a.text(0.01, 0.02, "off scale: " + "; ".join(far), transform=a.transAxes, fontsize=6, va="bottom")
        a.legend(fontsize=7)
