"""`dualcrane configure`: check a rig and a payload pose before running them.

A user gives what an engineer knows -- the rig (jib hinges ds1/ds2, jib lengths Lb1/Lb2,
payload arms dp1/dp2, mass mp, inertia Jp, g) and the payload's pose (height above the
jib hinges, angle theta_p, hoist-fall angle rho_I1 and, for an asymmetric rig, rho_I2
from static equilibrium) -- and gets the crane state that holds it (the configurator,
Eq. III.2-III.5, `dualcrane.core.configurator.configure`) with the static cable tensions
(Eq. IV.1-IV.3, `dualcrane.core.statics.static_tensions`).  ``--write-pose`` writes the
pose as a ``pose.ssv`` for a parameter-set folder (systems/README.md).

Exit codes: 0 reachable; 1 the pose cannot be reached (the configurator's reason: a jib
too short, no real hoist length, a fall angle >= 90 deg, ...); 2 bad input (a rig file
or --set that is refused, naming file and line or the --set text).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from dualcrane.core.errors import DualCraneError

#: the rig's parameters (RIG_SPEC.md) and their SI units
RIG_UNITS = {"ds1": "m", "ds2": "m", "Lb1": "m", "Lb2": "m", "dp1": "m", "dp2": "m", "mp": "kg",
             "Jp": "kg.m2", "g": "m/s2"}
#: the shipped system whose rig is the default
DEFAULT_SYSTEM = "ik_compensation"


class RigError(DualCraneError, ValueError):
    """A rig file or --set that cannot be read (exit code 2)."""

    exit_code = 2


def add_parser(sub) -> None:
    import argparse
    p = sub.add_parser(
        "configure", help="crane state and static tensions that hold a payload pose on a rig (check before a run)",
        description="Compute the luff angles beta1/beta2, hoist lengths L_h1/L_h2 and the static cable tensions "
                    "T1/T2 that hold the payload at rest at the given pose on the given rig (the configurator, "
                    "Eq. III.2-III.5; tensions Eq. IV.1-IV.3). Exit 1 with the reason if the pose cannot be "
                    "reached.",
        epilog="""\
examples:
  dualcrane configure --height 5 --rho-I1 0                 # the shipped rig, the Table 4 pose
  dualcrane configure --system systems/lab_model --height -0.0127
  dualcrane configure --rig my_rig.ssv --set rig.Lb2=30 --height 4 --theta-p 2 --rho-I1 5 \\
      --write-pose my_runs/Case1/pose.ssv

angles are in degrees on the command line (--theta-p, --rho-I1, --rho-I2); lengths in m.
The rig: --rig FILE.ssv (a rig.ssv: ds1 ds2 Lb1 Lb2 dp1 dp2 mp Jp g, SSP 1.0, any units of
the unit table), else --system DIR (its parameters/rig.ssv), else the shipped
ik_compensation rig; --set rig.NAME=VALUE (SI) changes one value. Jp follows mp: when
--set changes mp, dp1 or dp2 and not Jp, Jp = mp/12 (3 + (dp1+dp2)^2) (uniform bar, Eq. III.1).""",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--rig", metavar="FILE.ssv", help="the rig as a parameter file (rig.ssv)")
    src.add_argument("--system", metavar="DIR",
                     help=f"a system folder: its parameters/rig.ssv (default: the shipped {DEFAULT_SYSTEM})")
    p.add_argument("--set", action="append", default=[], metavar="rig.NAME=VALUE",
                   help="change one rig value, SI units (repeatable), e.g. rig.Lb2=30")
    p.add_argument("--height", type=float, default=5.0,
                   help="payload centre of mass above the jib hinges, m (default 5; negative: below them)")
    p.add_argument("--theta-p", type=float, default=0.0, help="payload angle theta_p, deg (default 0)")
    p.add_argument("--rho-I1", type=float, default=0.0, help="hoist-fall angle of crane 1 rho_I1, deg (default 0)")
    p.add_argument("--rho-I2", type=float, default=None,
                   help="hoist-fall angle of crane 2, deg (default: the static equilibrium, Eq. IV.1)")
    p.add_argument("--x8", type=float, default=0.0, help="payload position along the deck, m (default 0)")
    p.add_argument("--write-pose", metavar="FILE", help="also write the pose as a pose.ssv (SI units)")
    p.set_defaults(func=cmd_configure)


def _shipped_rig() -> Path:
    from dualcrane.experiments.runner import systems_dir
    return systems_dir() / DEFAULT_SYSTEM / "parameters" / "rig.ssv"


def read_rig(path) -> dict:
    """{name: (SI value, origin 'file:line')} of a rig.ssv; unknown names, non-Real values and
    units of another dimension are refused naming file and line."""
    from dualcrane.cosim import ssp
    path = Path(path)
    if not path.is_file():
        raise RigError(f"rig file {path} not found")
    try:
        params = ssp.read_ssv(path)
    except ssp.SystemFileError as exc:
        raise RigError(str(exc)) from None
    out = {}
    for prm in params:
        if prm.name not in RIG_UNITS:
            raise RigError(f"{prm.origin}: {prm.name!r} is not a rig parameter (the rig: {', '.join(RIG_UNITS)})")
        if prm.type != "Real":
            raise RigError(f"{prm.origin}: {prm.name} is a {prm.type}; a rig value is a Real")
        try:
            f, o = ssp.unit_conversion(prm.units, prm.unit, RIG_UNITS[prm.name], f"{prm.origin}: {prm.name}")
        except ssp.SystemFileError as exc:
            raise RigError(str(exc)) from None
        out[prm.name] = (f * float(prm.value) + o, prm.origin)
    return out


def resolve_rig(rig: dict, overrides=()):
    """(CraneGeometry, {name: origin}, notes) of a rig read by `read_rig` with --set
    rig.NAME=VALUE overrides applied (RIG_SPEC rule 4: Jp follows mp, dp1, dp2)."""
    from dualcrane.core.geometry import CraneGeometry
    values = {k: v for k, (v, _) in rig.items()}
    origins = {k: o for k, (_, o) in rig.items()}
    changed = set()
    for text in overrides:
        lhs, sep, rhs = text.partition("=")
        inst, dot, name = lhs.strip().partition(".")
        if not sep or inst != "rig" or not dot:
            raise RigError(f"--set {text!r}: expected rig.NAME=VALUE (NAME one of {', '.join(RIG_UNITS)})")
        if name not in RIG_UNITS:
            raise RigError(f"--set {text!r}: {name!r} is not a rig parameter ({', '.join(RIG_UNITS)})")
        try:
            v = float(rhs)
        except ValueError:
            raise RigError(f"--set {text!r}: {rhs.strip()!r} is not a number ({RIG_UNITS[name]})") from None
        values[name] = v
        origins[name] = f"--set {text.strip()}"
        changed.add(name)
    notes = []
    if changed & {"mp", "dp1", "dp2"} and "Jp" not in changed:
        values.pop("Jp", None)
    try:
        geom = CraneGeometry(**values)
    except DualCraneError as exc:
        raise RigError(f"rig: {exc}") from None
    if "Jp" not in values:
        origins["Jp"] = "uniform bar, Eq. III.1"
        notes.append(f"Jp follows mp: Jp = {geom.Jp:.10g} kg.m2 (uniform bar, Eq. III.1)")
    for name in RIG_UNITS:
        origins.setdefault(name, "dualcrane.core.geometry default")
    return geom, origins, notes


def configure_pose(geom, height, theta_p_deg, rho_I1_deg, rho_I2_deg=None, x8=0.0):
    """(Configuration, (T1, T2)) of a pose given in the CLI's units (m, deg); raises
    ConfigurationError with the configurator's reason."""
    from dualcrane.core.configurator import configure
    from dualcrane.core.statics import static_tensions
    rho2 = None if rho_I2_deg is None else math.radians(rho_I2_deg)
    c = configure(geom, height, math.radians(theta_p_deg), math.radians(rho_I1_deg), rho2, x8)
    return c, static_tensions(geom, c.theta_p, c.rho_I1, c.rho_I2)


def cmd_configure(args) -> int:
    from dualcrane.core.errors import ConfigurationError, ParameterError
    if args.rig:
        rig_path = Path(args.rig)
    elif args.system:
        rig_path = Path(args.system) / "parameters" / "rig.ssv"
    else:
        rig_path = _shipped_rig()
    geom, origins, notes = resolve_rig(read_rig(rig_path), args.set)
    print(f"rig: {rig_path}")
    for name, unit in RIG_UNITS.items():
        print(f"  {name:4s} = {getattr(geom, name):.10g} {unit}  ({origins[name]})")
    for n in notes:
        print(f"  note: {n}")
    eq = args.rho_I2 is None
    print(f"pose: height {args.height:g} m above the jib hinges, theta_p {args.theta_p:g} deg, "
          f"rho_I1 {args.rho_I1:g} deg, rho_I2 " + ("from static equilibrium (Eq. IV.1)" if eq else
                                                    f"{args.rho_I2:g} deg") + f", x8 {args.x8:g} m")
    try:
        c, (T1, T2) = configure_pose(geom, args.height, args.theta_p, args.rho_I1, args.rho_I2, args.x8)
    except (ConfigurationError, ParameterError) as exc:
        print(f"dualcrane configure: the pose cannot be reached: {exc}", file=sys.stderr)
        return 1
    print("crane state that holds it (Eq. III.2-III.5):")
    for name, v in (("beta1", c.beta1), ("beta2", c.beta2)):
        print(f"  {name}  = {math.degrees(v):.10g} deg  ({v:.12g} rad)")
    print(f"  L_h1   = {c.Lh1:.12g} m")
    print(f"  L_h2   = {c.Lh2:.12g} m")
    for name, v in (("rho_I1", c.rho_I1), ("rho_I2", c.rho_I2)):
        print(f"  {name} = {math.degrees(v):.10g} deg  ({v:.12g} rad)"
              + ("  (static equilibrium)" if name == "rho_I2" and eq else ""))
    print(f"  payload x8 = {c.x8:.12g} m, z8 = {c.z8:.12g} m, theta_p = {c.theta_p:.12g} rad")
    print("static cable tensions (Eq. IV.1-IV.3):")
    print(f"  T1 = {T1:.10g} N")
    print(f"  T2 = {T2:.10g} N")
    if T1 <= 0.0 or T2 <= 0.0:
        print(f"dualcrane configure: the pose cannot be held: a cable would push (T1 = {T1:.6g} N, "
              f"T2 = {T2:.6g} N; a cable only pulls)", file=sys.stderr)
        return 1
    if args.write_pose:
        from dualcrane.cosim.ssp_package import pose_parameters, render_ssv
        out = Path(args.write_pose)
        params = pose_parameters(args.height, math.radians(args.theta_p), math.radians(args.rho_I1),
                                 None if eq else math.radians(args.rho_I2), args.x8)
        desc = ("payload pose (height above the jib hinges, theta_p, rho_I1" + (", rho_I2" if not eq else "")
                + ", x8), SI; " + ("rho_I2 from static equilibrium (Eq. IV.1) on the run's rig" if eq else
                                   "rho_I2 given"))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(render_ssv(out.parent.name or "pose", params, desc, generation_tool="dualcrane configure"),
                       encoding="utf-8")
        print(f"pose written to {out}")
    return 0
