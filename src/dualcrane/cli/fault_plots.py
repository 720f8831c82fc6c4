"""Plots of drives, faults and cables (issue 15): what a user wants to see of a run with
drive limits, a fault, a W change or slack cables -- the payload's motion, the cable
tensions and each drive's position and rate, with

* the drives' limit bands (rate_limit, acceleration_limit, position_min / position_max
  with position_limits on) as dashed lines;
* each fault instant (a drive's fault_mode from fault_time) as a red dashed line;
* each scheduled parameter change (the W change of reweighting on line: the run's
  ``dualcrane.schedule`` annotations and ``--at``) as a green dotted line, its ramp shaded;
* where a limit acted, a last row with the IK's compensation_factor k (the share 1 - k of
  its command given up to stay within the rate limits it knows) and each drive's
  time_in_limits (its own clipping);
* the intervals in which a cable is slack (the plant's cable1_slack / cable2_slack
  columns) shaded, and the peak snap tension (the plant FMU's peak_snap_tension; the
  reference engine, which has no substep, gives the snap impulse) named with its time.

The marks come from the run record (`dualcrane.experiments.record`: its ``values``, the
resolved parameter values, and ``schedule``, the changes the run applied), `record_marks`;
a record without them (written before they were recorded) is resolved again from its
system, parameter sets and overrides, which needs the FMUs' modelDescriptions and misses
``--at`` changes (`Marks.note` says so).  `fault_figure` draws one or more runs (e.g. the
healthy run, the fault without reweighting and the reweighted one) over each other;
`plots.plot_runs` writes it as ``drives.png`` for every run that has any of the marks.
matplotlib with the Agg backend: files only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DRIVES", "Marks", "drive_bands", "fault_figure", "fault_axes", "limit_text", "marks", "merge_marks",
           "record_marks", "slack_intervals", "snap_peak"]

#: the drive instances of the shipped systems and their channel (core column name, position unit)
DRIVES = ("luff1", "luff2", "hoist1", "hoist2")
CHANNEL = {"luff1": ("beta1", "rad"), "luff2": ("beta2", "rad"), "hoist1": ("Lh1", "m"), "hoist2": ("Lh2", "m")}
#: plot factor and unit of a channel's position by its SI unit (luffs in deg, hoists in m)
PLOT_UNIT = {"rad": (180.0 / math.pi, "deg"), "m": (1.0, "m")}
#: a scheduled change or a fault this close to the run's end or before its start is still drawn (s)
_EDGE = 1e-9


@dataclass
class Marks:
    """What the plots of one run mark (module docstring), in SI units.

    faults: [(t, "luff1 stuck"), ...]; ramps: [(t_start, t_end, "ik.W_11 x1e+06"), ...];
    bands: {drive: {"rate": R, "acceleration": A, "position": (min, max)}}, only the limits
    that are on; note: why some marks may be missing ("" when the record had everything)."""

    faults: list = field(default_factory=list)
    ramps: list = field(default_factory=list)
    bands: dict = field(default_factory=dict)
    note: str = ""

    def __bool__(self):
        return bool(self.faults or self.ramps or self.bands)

    def within(self, t0: float, t1: float) -> "Marks":
        """The marks of the times a run's rows cover ([t0, t1]): a fault or change after
        the run's end is not drawn."""
        return Marks([f for f in self.faults if t0 - _EDGE <= f[0] <= t1 + _EDGE],
                     [r for r in self.ramps if t0 - _EDGE <= r[0] <= t1 + _EDGE], dict(self.bands), self.note)


def _truthy(v) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes", "on")
    return bool(v)


def drive_bands(values: dict) -> dict:
    """{drive: {"rate": R, "acceleration": A, "position": (min, max)}} of the limits that
    are on in ``values`` ({instance: {variable: SI value}}): rate_limit, acceleration_limit
    > 0, position_limits true (0 and false = off, the actuator FMUs' convention)."""
    out = {}
    for d in DRIVES:
        v = values.get(d) or {}
        b = {}
        for key, name in (("rate", "rate_limit"), ("acceleration", "acceleration_limit")):
            x = float(v.get(name, 0.0) or 0.0)
            if x > 0.0:
                b[key] = x
        if _truthy(v.get("position_limits", False)):
            b["position"] = (float(v.get("position_min", 0.0)), float(v.get("position_max", 0.0)))
        if b:
            out[d] = b
    return out


def marks(values: dict, changes=()) -> tuple:
    """(faults, ramps) of a run: faults [(t, "luff1 stuck"), ...] of the drives whose
    fault_mode is not none ({instance: {variable: value}}, `runner.values_of`); ramps
    [(t_start, t_end, "ik.W_11 x1e+06"), ...] of the schedule's changes
    (`dualcrane.cosim.schedule.Change`s)."""
    faults = []
    for d in DRIVES:
        v = values.get(d, {})
        mode = str(v.get("fault_mode", "none")).strip().lower()
        if mode != "none":
            faults.append((float(v.get("fault_time", 0.0)), f"{d} {mode}"))
    ramps = []
    for c in changes:
        what = f"x{c.factor:g}" if c.factor is not None else f"= {c.value:g}"
        ramps.append((float(c.time), float(c.time + c.ramp), f"{c.name} {what}"))
    return faults, ramps


def _changes_of(entries) -> list:
    from dualcrane.cosim.schedule import Change
    out = []
    for e in entries or ():
        if isinstance(e, Change):
            out.append(e)
            continue
        keys = ("time", "instance", "variable", "value", "factor", "ramp", "steps", "law", "origin")
        kw = {k: e[k] for k in keys if k in e}
        for k in ("time", "ramp"):
            if k in kw:
                kw[k] = float(kw[k])
        out.append(Change(**kw))
    return out


def _resolve_again(rec: dict):
    """(values, changes of its parameter files, "") of an older record, resolved from its
    system, parameter sets and overrides with the FMUs the master would use (none is
    built), or (None, [], why not)."""
    from dualcrane.core.errors import DualCraneError
    from dualcrane.cosim import schedule, ssp
    from dualcrane.experiments import runner
    try:
        system = ssp.load_system(rec["system"])
    except (DualCraneError, OSError, KeyError) as exc:
        return None, [], f"the record has no parameter values and its system cannot be read again ({exc})"
    try:
        res = runner.resolve_values(system, [Path(p) for p in rec.get("parameter_sets") or []],
                                    list(rec.get("overrides") or []), skip_unknown_components=bool(rec.get("scenario")),
                                    build_missing=None)
        return runner.values_of(res), schedule.from_files(res), ""
    except (DualCraneError, OSError, ValueError) as exc:
        return None, [], f"the record has no parameter values and they cannot be resolved again ({exc})"
    finally:
        ssp.release(system)


def record_marks(rec: dict | None) -> Marks:
    """The `Marks` of a run from its record: the drives' bands and faults from its
    ``values``, the changes from its ``schedule``; an older record without them is
    resolved again (module docstring)."""
    if not rec:
        return Marks()
    values, changes, note = rec.get("values"), rec.get("schedule"), ""
    if values is None:
        values, again, note = _resolve_again(rec)
        if values is None:
            return Marks(note=note)
        if changes is None:
            changes = again
            note = ("the record has no schedule: the changes of its parameter files are shown, not those of --at "
                    "(older record)")
    faults, ramps = marks(values, _changes_of(changes))
    return Marks(faults, ramps, drive_bands(values), note)


def merge_marks(per_run: dict) -> tuple:
    """The marks of several runs ({label: Marks}) drawn once each: (faults, ramps, bands)
    with the runs' labels on marks that not all runs share: faults [(t, label)], ramps
    [(t0, t1, label)], bands {drive: {kind: [(value, runs label)]}}."""
    n = len(per_run)

    def who(labels):  # a mark of every run needs no names
        return "" if len(labels) == n else f" ({', '.join(labels)})"

    seen_f, seen_r, seen_b = {}, {}, {}
    for label, m in per_run.items():
        for f in m.faults:
            seen_f.setdefault(f, []).append(label)
        for r in m.ramps:
            seen_r.setdefault(r, []).append(label)
        for d, b in m.bands.items():
            for kind, v in b.items():
                seen_b.setdefault((d, kind, v), []).append(label)
    faults = [(t, lab + who(ls)) for (t, lab), ls in sorted(seen_f.items())]
    ramps = [(t0, t1, lab + who(ls)) for (t0, t1, lab), ls in sorted(seen_r.items())]
    bands = {}
    for (d, kind, v), ls in seen_b.items():
        bands.setdefault(d, {}).setdefault(kind, []).append((v, who(ls)))
    return faults, ramps, bands


def slack_intervals(cols: dict, cable: int) -> list:
    """[(t_start, t_end), ...] of the rows in which cable 1 or 2 is slack (its
    ``cable<i>_slack`` column >= 0.5): from the first slack row to the first taut row
    after it (or the last row); [] without the column."""
    key = f"cable{cable}_slack"
    if key not in cols and f"plant.{key}" in cols:
        key = f"plant.{key}"
    if key not in cols or "time" not in cols:
        return []
    t = np.asarray(cols["time"], dtype=float)
    s = np.asarray(cols[key], dtype=float) >= 0.5
    out, i, n = [], 0, len(t)
    while i < n:
        if s[i]:
            j = i
            while j < n and s[j]:
                j += 1
            out.append((float(t[i]), float(t[j] if j < n else t[-1])))
            i = j
        else:
            i += 1
    return out


def snap_peak(cols: dict):
    """(value, t, kind) of the largest snap of a run, or None: the plant FMU's
    peak_snap_tension (N, the impulse over its substep; kind "tension") or, without it,
    the reference engine's peak_snap_impulse (N s, kind "impulse"); t is the first row
    at which the running peak reaches its final value."""
    t = cols.get("time")
    for key, kind in (("plant.peak_snap_tension", "tension"), ("peak_snap_tension", "tension"),
                      ("peak_snap_impulse", "impulse"), ("plant.peak_snap_impulse", "impulse")):
        if key in cols and t is not None and len(t):
            v = np.asarray(cols[key], dtype=float)
            peak = float(np.max(v))
            if peak > 0.0:
                return peak, float(np.asarray(t, dtype=float)[int(np.argmax(v >= peak))]), kind
            return None
    return None


def _core(cols: dict) -> dict:
    from dualcrane.core.results import FROM_CSV
    return {FROM_CSV.get(k, k): v for k, v in cols.items()}


def limit_text(v: float, unit: str, per: str = "") -> str:
    """A limit (SI ``v`` in ``unit``, rad or m, ``per`` "/s" or "/s2") as a plot names it: in
    the plot's unit to 4 digits, with the SI value beside a converted one
    ("6.875 deg/s (0.12 rad/s)")."""
    f, shown = PLOT_UNIT[unit]
    text = f"{f * v:.4g} {shown}{per}"
    return text if f == 1.0 else f"{text} ({v:.4g} {unit}{per})"


def band(kind: str, v, unit: str, who: str = "") -> tuple:
    """(the band's two lines in plot units, its legend text) of a drive's "position" limits
    ``v`` = (min, max) or its "rate" limit ``v`` (SI, ``unit`` rad or m)."""
    f, shown = PLOT_UNIT[unit]
    if kind == "position":
        ys = (f * v[0], f * v[1])
        return ys, f"position limits [{ys[0]:.6g}, {ys[1]:.6g}] {shown}{who}"
    return (-f * v, f * v), f"rate limit \u00b1{limit_text(v, unit, '/s')}{who}"


def _set_ylim(ax, lines, data_lo, data_hi):
    """y limits of the data, widened to the band lines within one data span of it; returns
    the lines left off the scale."""
    span = max(data_hi - data_lo, 1e-12 + 1e-9 * max(abs(data_lo), abs(data_hi)))
    lo, hi = data_lo, data_hi
    off = []
    for y in lines:
        if data_lo - span <= y <= data_hi + span:
            lo, hi = min(lo, y), max(hi, y)
        else:
            off.append(y)
    pad = 0.06 * (hi - lo if hi > lo else span)
    ax.set_ylim(lo - pad, hi + pad)
    return off


def _draw_events(ax, faults, ramps, slack, snap_t, label=True):
    for t, lab in faults:
        ax.axvline(t, color="red", ls="--", lw=1.2, label=f"fault: {lab} at t = {t:g} s" if label else None)
    for t0, t1, lab in ramps:
        if t1 > t0:
            ax.axvspan(t0, t1, color="tab:green", alpha=0.15, lw=0)
        ax.axvline(t0, color="tab:green", ls=":", lw=1.4,
                   label=(f"change: {lab} at t = {t0:g} s" + (f", ramp to {t1:g} s" if t1 > t0 else "")) if label else None)
    for i, (ivs, colour) in enumerate(slack):
        for k, (t0, t1) in enumerate(ivs):
            ax.axvspan(t0, t1, color=colour, alpha=0.12, lw=0,
                       label=f"cable {i + 1} slack" if label and k == 0 else None)
    if snap_t is not None:
        ax.axvline(snap_t[0], color="tab:purple", ls="-.", lw=1.0, label=snap_t[1] if label else None)


def fault_axes(runs: dict, faults=(), ramps=(), bands=None, title: str | None = None, t_range=None, notes=()):
    """The figure of `fault_figure` (matplotlib Figure, not saved): runs {label: columns
    (core names or the CSV's instance.variable headers)}; faults [(t, label)], ramps
    [(t0, t1, label)]; bands {drive: {"rate": R | [(R, who)], "acceleration": ...,
    "position": (min, max) | [((min, max), who)]}} (SI; `drive_bands`, `merge_marks`);
    notes: lines said under the title (e.g. `Marks.note`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {k: _core(v) for k, v in runs.items()}
    bands = bands or {}
    limits_row = any(_limits_acted(c) for c in runs.values())
    fig, axes = plt.subplots(7 if limits_row else 6, 2, sharex=True, figsize=(13, 18.5 if limits_row else 16),
                             layout="constrained")
    colour = {lab: f"C{i % 10}" for i, lab in enumerate(runs)}  # one colour per run in every panel
    slack_colours = ("tab:orange", "tab:purple")
    slack = []
    for i in (1, 2):
        ivs = sorted({iv for c in runs.values() for iv in slack_intervals(c, i)})
        slack.append((ivs, slack_colours[i - 1]))
    peaks = [(p, lab) for lab, c in runs.items() for p in [snap_peak(c)] if p is not None]
    snap = None
    if peaks:
        (v, t, kind), lab = max(peaks, key=lambda x: x[0][0])
        text = (f"peak snap tension {v / 1e3:.4g} kN at t = {t:.6g} s (impulse / plant substep)" if kind == "tension"
                else f"peak snap impulse {v:.4g} N s at t = {t:.6g} s (no substep: no snap tension)")
        snap = (t, text + (f" ({lab})" if len(runs) > 1 else ""))

    def payload(ax, key, factor, ylabel):
        for lab, c in runs.items():
            if key in c:
                y = np.asarray(c[key], dtype=float)
                ax.plot(c["time"], factor * (y - y[0]), lw=1.0, color=colour[lab], label=lab)
        ax.set_ylabel(ylabel, fontsize=8)

    payload(axes[0, 0], "payload_x", 1.0, "payload x - x(0) (m)")
    payload(axes[0, 1], "payload_z", 1.0, "payload z - z(0) (m, down)")
    payload(axes[1, 0], "payload_theta", 180.0 / math.pi, "payload theta - theta(0) (deg)")
    ax = axes[1, 1]
    for lab, c in runs.items():
        for k, ls in (("F1", "-"), ("F2", "--")):
            if k in c:
                ax.plot(c["time"], 1e-3 * np.asarray(c[k], dtype=float), lw=0.9, ls=ls, color=colour[lab])
    ax.set_ylabel("cable tension (kN): F1 solid, F2 dashed", fontsize=8)
    if snap is not None:
        ax.text(0.01, 0.97, snap[1], transform=ax.transAxes, fontsize=7, va="top", color="tab:purple")

    def band_list(b, kind):
        v = b.get(kind)
        if v is None:
            return []
        return v if isinstance(v, list) else [(v, "")]

    for row, d in enumerate(DRIVES, start=2):
        base, unit = CHANNEL[d]
        f, shown = PLOT_UNIT[unit]
        b = bands.get(d, {})
        for col, (key, ylabel, kinds) in enumerate(((base, f"{d} position ({shown})", ("position",)),
                                                    (f"{base}_dot", f"{d} rate ({shown}/s)", ("rate",)))):
            ax = axes[row, col]
            lo, hi = math.inf, -math.inf
            for lab, c in runs.items():
                if key in c:
                    y = f * np.asarray(c[key], dtype=float)
                    ax.plot(c["time"], y, lw=1.0, color=colour[lab])
                    if len(y):
                        lo, hi = min(lo, float(np.min(y))), max(hi, float(np.max(y)))
            lines, texts = [], []
            for kind in kinds:
                for v, who in band_list(b, kind):
                    ys, text = band(kind, v, unit, who)
                    for y in ys:
                        ax.axhline(y, color="k", ls="--", lw=0.9)
                    lines += ys
                    texts.append(text)
            if col == 1:  # the acceleration limit has no panel of its own: named on the rate panel
                for v, who in band_list(b, "acceleration"):
                    texts.append(f"acceleration limit {limit_text(v, unit, '/s2')}{who}")
            if math.isfinite(lo):
                off = _set_ylim(ax, lines, lo, hi)
                if off:
                    texts.append("off scale: " + ", ".join(f"{y:.6g}" for y in off))
            if texts:
                ax.text(0.01, 0.97, "; ".join(texts), transform=ax.transAxes, fontsize=7, va="top")
            ax.set_ylabel(ylabel, fontsize=8)
    if limits_row:
        _limits_panels(axes[6, 0], axes[6, 1], runs, colour)
    for i, ax in enumerate(axes.flat):
        _draw_events(ax, faults, ramps, slack, snap, label=(i == 0))
        ax.grid(True, alpha=0.3)
        if t_range is not None:
            ax.set_xlim(*t_range)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    if seen:
        fig.legend(seen.values(), seen.keys(), fontsize=8, loc="outside lower center", ncol=2, frameon=False)
    if title or notes:
        fig.suptitle("\n".join(([title] if title else []) + list(notes)), fontsize=10 if not notes else 9)
    return fig


def _limits_acted(cols: dict) -> bool:
    """Whether a run's limits acted: the IK scaled its commands (compensation_factor < 1) or
    a drive limited itself (time_in_limits > 0; the actuator FMUs' outputs)."""
    k = cols.get("compensation_factor")
    if k is not None and len(k) and np.min(np.asarray(k, dtype=float)) < 1.0:
        return True
    return any(len(cols.get(f"{d}.time_in_limits", ())) and float(np.asarray(cols[f"{d}.time_in_limits"])[-1]) > 0.0
               for d in DRIVES)


def _limits_panels(ax_k, ax_t, runs: dict, colour: dict) -> None:
    """The loss of compensation (issue 15): the IK's compensation_factor k (1 - k of its
    command given up to stay within the rate limits it knows) and each drive's time in
    limits (its own clipping), with their extremes named."""
    texts = []
    for lab, c in runs.items():
        k = c.get("compensation_factor")
        if k is None or not len(k):
            continue
        k, t = np.asarray(k, dtype=float), np.asarray(c["time"], dtype=float)
        ax_k.plot(t, k, lw=1.0, color=colour[lab])
        i = int(np.argmin(k))
        if k[i] < 1.0:
            dt = float(np.sum(np.diff(t)[k[:-1] < 1.0])) if len(t) > 1 else 0.0
            texts.append(f"min k {k[i]:.4g} at t = {t[i]:.6g} s, k < 1 for {dt:.4g} s"
                         + (f" ({lab.split(',')[0]})" if len(runs) > 1 else ""))
    ax_k.set_ylabel("IK compensation factor k (1)", fontsize=8)
    if texts:
        ax_k.text(0.01, 0.03, ("; " if len(runs) == 1 else "\n").join(texts), transform=ax_k.transAxes, fontsize=7,
                  va="bottom")
    styles = dict(zip(DRIVES, ("-", "--", "-.", ":")))
    named = []
    for lab, c in runs.items():
        for d in DRIVES:
            y = c.get(f"{d}.time_in_limits")
            if y is None or not len(y) or float(np.asarray(y)[-1]) <= 0.0:
                continue
            ax_t.plot(c["time"], y, lw=1.0, ls=styles[d], color=colour[lab])
            named.append(f"{d} {float(np.asarray(y)[-1]):.4g} s ({styles[d]})"
                         + (f" ({lab.split(',')[0]})" if len(runs) > 1 else ""))
    ax_t.set_ylabel("drives' time in limits (s)", fontsize=8)
    sep = "; " if len(runs) == 1 else "\n"  # one line per drive and run when several runs are drawn
    ax_t.text(0.01, 0.97, sep.join(named) if named else "no drive limited itself", transform=ax_t.transAxes,
              fontsize=7, va="top")


def fault_figure(runs: dict, path, faults=(), ramps=(), title: str | None = None, t_range=None, bands=None,
                 notes=()) -> Path:
    """Write a figure of ``runs`` to ``path`` (PNG, PDF, SVG by suffix): payload x, z, theta
    (deviation from the first row) and the cable tensions, then each drive's position and
    rate with its limit bands; a red dashed line at each fault (t, label), a green dotted
    line and a shaded ramp at each parameter change (t0, t1, label), the cables' slack
    intervals shaded and the peak snap named (`fault_axes`).  t_range: (t_min, t_max)
    shown (default all)."""
    import matplotlib.pyplot as plt
    fig = fault_axes(runs, faults, ramps, bands, title, t_range, notes)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
