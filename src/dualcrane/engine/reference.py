"""Monolithic reference simulation: ship -> IK controller -> four actuators -> payload plant
as one ODE, integrated by scipy (Radau for the stiff closed loop, DOP853 for the open loop;
`CLOSED_LOOP_INTEGRATOR`) with tight tolerances and a projection onto the cable
constraints after every step.  This is the ground truth that the FMU
co-simulation is measured against, so it favours accuracy over speed.

State: payload (x8, z8, theta_p, x8', z8', theta_p') inertial, then for the closed loop
the four actuators (beta1, beta2, Lh1, Lh2), each (position, rate, acceleration).

Drives (``sc.drive_list()``, `dualcrane.core.actuators.Drive`): each channel's own
bandwidth and damping, its limits as the continuous-time bands of ``Drive.govern`` on
the command, and its fault from ``fault_time`` (stuck: rate and acceleration set to 0 at
fault_time, then held; slow: the command times fault_factor; bandwidth: wn times
fault_factor).

Breakpoints: where the right-hand side jumps, the integrator (which assumes a smooth one) is
stopped and restarted: the end of a cubic ship ramp (its acceleration jumps, see
`dualcrane.core.motion.sinusoids`) and the drives' fault times.  The run is integrated
over [0, t_1], [t_1, t_2], ..., [t_n, T]; a sample at a breakpoint is the left limit.

Slack cables (``sc.plant.cable_model``, `dualcrane.core.plant`): "error" (default) stops
the run when a tension reaches 0, as before; "unilateral" integrates with the taut set
``engaged`` (`plant.derivatives_active`, `plant.project_active`) and stops the integrator at each
cable event -- a taut cable's tension below 0 or a slack cable's gap above
`plant.GAP_TOL`, checked at the end of every step and located by bisection on the step's
dense output to `plant.EVENT_TIME_TOL` -- applies the plant's event rule there with the
exact inputs (the snap impulse with restitution ``cable_restitution``, the contact
problem for the new taut set, the projection; the plant FMU's `PlantSimulator` rule) and
restarts.  A graze shorter than one integrator step is not seen (as in the FMU, within a
substep).  Columns: F = 0 on a slack cable, residual = its (negative) gap, and
cable1_slack, cable2_slack (1 while slack), peak_snap_impulse (N s, the largest so far),
constraint_residual (m).

Reweighting on line (``sc.W_changes``): at each change time (a breakpoint) the IK's W is
replaced; nothing else restarts.

IK rate limits (``sc.ik_rate_limits``): the controller scales its command vector by one
factor k to stay within them (`dualcrane.core.actuators.scale_to_rate_limits`, as the IK
FMU with RATE_LIMITS); the column compensation_factor records k.

The plant's protocol option ``sc.plant.ship_translation_frame`` ("inertial" | "ship", see
`dualcrane.core.plant.PlantParams`) acts inside ``plant.derivatives``; the result records
it in ``info["ship_translation_frame"]`` and ``Result.metrics`` follows it.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
from scipy.integrate import DOP853, Radau
from scipy.optimize import brentq
from threadpoolctl import threadpool_limits

from dualcrane.core import plant
from dualcrane.core.actuators import FAULT_TIME_TOL, scale_to_rate_limits
from dualcrane.core.errors import DualCraneError, ParameterError, SimulationError, SlackCableError
from dualcrane.core.ik import IKController
from dualcrane.engine.scenario import Result, Scenario

#: Tolerances of the reference integration.  rtol 1e-10 keeps the integration error
#: orders of magnitude below every tolerance we compare against (tests show convergence).
#: Absolute tolerances per state kind: payload pose and velocity, actuator position and
#: rate 1e-10 (m, rad, m/s, rad/s); actuator accelerations 1e-6 (m/s^2, rad/s^2): their
#: -500 rad/s poles would otherwise force ~0.2 ms steps for no gain in the metrics
#: (measured: J_L+theta, J_rate, J_power change by < 1e-6 relative against 1e-13).
RTOL = 1e-10
ATOL_STATE = 1e-10
ATOL_ACTUATOR_ACCELERATION = 1e-6
#: unilateral cables: more events than this in one run is taken as chattering (a run of
#: bounces converging to rest, Zeno-like, would otherwise never end)
MAX_CABLE_EVENTS = 10000
#: The integrators (scipy OdeSolver classes), per model.  The closed loop is stiff (the
#: actuators' -500 rad/s acceleration poles): an explicit method spends its steps on
#: stability rather than accuracy, so it takes Radau IIA (order 5, implicit).  Measured on
#: Run07 (100 s, rtol 1e-10): DOP853 38.8 s CPU, Radau 7.7 s, with J_L+theta, J_rate, X_max
#: within 4e-10 relative of each other, J_power 2.6e-9, payload states 6e-11 m (BDF took
#: 3.1 s but was only within 2e-6 on J_L+theta: its error estimate is looser at the same
#: rtol).  The open loop (the payload alone) is not stiff: DOP853 there, 10.3 s against
#: Radau's 35 s on the Table 2 row T_F 8.75 s, rho 0 (values within 1e-12 relative).  Both
#: are one-step methods, so the projection may replace the state between steps.
#: Radau's default rtol is 1e-11: at 1e-10 its payload error against DOP853 at rtol 1e-13
#: measured 4.9e-10 m (Run37, 20 s), at 1e-11 9.6e-11 m for the same CPU time (DOP853 at
#: 1e-10: 5.2e-12 m in four times the time).
OPEN_LOOP_INTEGRATOR = DOP853
CLOSED_LOOP_INTEGRATOR = Radau
CLOSED_LOOP_RTOL = 1e-11

SHIP_COLUMNS = ("x_s", "x_s_dot", "x_s_ddot", "z_s", "z_s_dot", "z_s_ddot", "theta_s", "theta_s_dot", "theta_s_ddot")
PAYLOAD_COLUMNS = ("payload_x", "payload_z", "payload_theta", "payload_x_dot", "payload_z_dot", "payload_theta_dot")
CRANE_COLUMNS = ("beta1", "beta1_dot", "beta1_ddot", "beta2", "beta2_dot", "beta2_ddot",
                 "Lh1", "Lh1_dot", "Lh1_ddot", "Lh2", "Lh2_dot", "Lh2_ddot")
PLANT_COLUMNS = ("F1", "F2", "rho_I1", "rho_I2", "tau1", "tau2", "power", "residual1", "residual2")
CMD_COLUMNS = ("beta1_dot_cmd", "beta2_dot_cmd", "Lh1_dot_cmd", "Lh2_dot_cmd", "cond")
#: recorded in the unilateral cable mode only (the plant FMU's outputs of the same names)
CABLE_COLUMNS = ("cable1_slack", "cable2_slack", "peak_snap_impulse", "constraint_residual")


class _Model:
    """Common part of the open- and closed-loop monolithic models."""

    def __init__(self, sc: Scenario):
        self.sc = sc
        self.params = sc.plant
        self.geom = sc.geom
        self.config = sc.configuration()
        c = self.config
        self.payload0 = (c.x8, c.z8, c.theta_p, 0.0, 0.0, 0.0)
        self.columns = ("time",) + SHIP_COLUMNS + PAYLOAD_COLUMNS + CRANE_COLUMNS + PLANT_COLUMNS + CMD_COLUMNS
        #: unilateral cable mode: the taut set and the largest snap impulse so far (N s)
        self.unilateral = self.params.cable_model == "unilateral"
        self.engaged = (True, True)
        self.peak_snap_impulse = 0.0
        self.events = 0
        self.event_log = []  # (time, taut set before, after, largest impulse N s)
        self.compensation_factor = 1.0
        if sc.control == "ik" and sc.ik_rate_limits is not None:
            self.columns = self.columns + ("compensation_factor",)
        if self.unilateral:
            self.columns = self.columns + CABLE_COLUMNS

    def plant_derivatives(self, y6, ship, crane):
        if self.unilateral:
            return plant.derivatives_active(self.params, y6, ship, crane, self.engaged)
        return plant.derivatives(self.params, y6, ship, crane)

    def initial_engagement(self, y) -> None:
        """Unilateral mode: the taut cables at t = 0 (`plant.PlantSimulator.initial_engagement`)."""
        if self.unilateral:
            sim = plant.PlantSimulator(self.params, y[:6])
            self.engaged = sim.initial_engagement(self.sc.ship.evaluate(0.0), self.crane(0.0, y))

    def cable_event(self, t, y) -> bool:
        """Unilateral mode: a taut cable's tension < 0 or a slack cable's gap > GAP_TOL at (t, y)."""
        ship, crane = self.sc.ship.evaluate(t), self.crane(t, y)
        e = self.engaged
        if e[0] or e[1]:
            o = plant.solve_active(self.params, y[:6], ship, crane, e)
            if (e[0] and o[3] < 0.0) or (e[1] and o[4] < 0.0):
                return True
        if not (e[0] and e[1]):
            gp = plant.gaps(self.geom, y[:6], ship, crane)
            if (not e[0] and gp[0][0] > plant.GAP_TOL) or (not e[1] and gp[1][0] > plant.GAP_TOL):
                return True
        return False

    def apply_cable_events(self, t, y):
        """The plant's event rule at t with the exact inputs: the snap, the new taut set, the
        projection (PlantSimulator._apply_events with held inputs at tau = 0, which then are
        the exact ones).  Returns the new state."""
        ship, crane = self.sc.ship.evaluate(t), self.crane(t, y)
        sim = plant.PlantSimulator(self.params, y[:6], extrapolation="hold")
        before = self.engaged
        y6, self.engaged, P = sim._apply_events(tuple(float(v) for v in y[:6]), t, 0.0, ship, crane, self.engaged)
        self.peak_snap_impulse = max(self.peak_snap_impulse, P)
        self.events += 1
        self.event_log.append((float(t), before, self.engaged, float(P)))
        out = np.array(y, dtype=float)
        out[:6] = y6
        return out

    def enter_segment(self, t, y=None):
        """The model's modes in the integration segment that starts at t (none here)."""
        return y

    def project(self, t, y):
        ship = self.sc.ship.evaluate(t)
        crane = self.crane(t, y)
        if self.unilateral:
            yp = plant.project_active(self.geom, y[:6], ship, crane, self.engaged)
        else:
            yp = plant.project(self.geom, y[:6], ship, crane)
        out = np.array(y, dtype=float)
        out[:6] = yp
        return out

    def record(self, t, y):
        ship = self.sc.ship.evaluate(t)
        crane = self.crane(t, y)
        o = plant.outputs(self.params, y[:6], ship, crane, self.engaged)
        cmd = self.command(t, y, ship, exact_cond=True) if self.sc.control == "ik" else ((0.0, 0.0, 0.0, 0.0), math.nan)
        row = ((t, ship.x, ship.x_dot, ship.x_ddot, ship.z, ship.z_dot, ship.z_ddot,
                ship.theta, ship.theta_dot, ship.theta_ddot) + tuple(y[:6]) + tuple(crane)
               + tuple(o[k] for k in PLANT_COLUMNS) + tuple(cmd[0]) + (cmd[1],))
        if self.sc.control == "ik" and self.sc.ik_rate_limits is not None:
            row = row + (self.compensation_factor,)  # of the command just computed for this sample
        if self.unilateral:
            row = row + (0.0 if self.engaged[0] else 1.0, 0.0 if self.engaged[1] else 1.0, self.peak_snap_impulse,
                         o["constraint_residual"])
        return row, o


class OpenLoopModel(_Model):
    """Cranes follow a prescribed motion (default: hold the configured state)."""

    integrator = OPEN_LOOP_INTEGRATOR
    rtol = RTOL

    def __init__(self, sc: Scenario, crane_fn=None):
        super().__init__(sc)
        c = self.config
        const = (c.beta1, 0.0, 0.0, c.beta2, 0.0, 0.0, c.Lh1, 0.0, 0.0, c.Lh2, 0.0, 0.0)
        self.crane_fn = crane_fn or (lambda t: const)
        self.y0 = np.array(self.payload0)

    def crane(self, t, y):
        return self.crane_fn(t)

    def rhs(self, t, y):
        return np.array(self.plant_derivatives(y, self.sc.ship.evaluate(t), self.crane_fn(t)))


class ClosedLoopModel(_Model):
    """IK controller in the loop with the four actuators of Eq. IV.12."""

    integrator = CLOSED_LOOP_INTEGRATOR
    rtol = CLOSED_LOOP_RTOL

    def __init__(self, sc: Scenario):
        super().__init__(sc)
        c = self.config
        dynamic = isinstance(sc.W, str) and sc.W == "dynamic_power"
        self.ik = IKController(self.geom, None if dynamic else sc.weighting(),
                               scheme="dynamic_power" if dynamic else None,
                               payload_sensing=sc.payload_sensing, row3=sc.ik_row3)
        if dynamic and sc.W_changes:
            raise ParameterError(f"scenario {sc.name}: W_changes with W = 'dynamic_power' (the IK then computes W "
                                 "itself); give a constant W")
        self.drives = sc.drive_list()
        for d, name, x0 in zip(self.drives, ("beta1", "beta2", "Lh1", "Lh2"), (c.beta1, c.beta2, c.Lh1, c.Lh2)):
            d.check_position(f"{name} (position0)", x0)
        self.enter_segment(0.0)
        self.y0 = np.array(self.payload0 + (c.beta1, 0, 0, c.beta2, 0, 0, c.Lh1, 0, 0, c.Lh2, 0, 0), dtype=float)

    def breakpoints(self) -> list:
        return [d.fault_time for d in self.drives if d.fault_mode != "none"] + [t for t, _ in self.sc.W_changes]

    def enter_segment(self, t, y=None):
        """The drives' modes in the segment that starts at t (a fault acts from its
        fault_time on); a drive that sticks at t stops there.  Returns the state."""
        changes = [W for tc, W in self.sc.W_changes if t >= tc - FAULT_TIME_TOL]
        if changes:  # reweighting on line: the IK's W from the last change at or before t
            self.ik.set_weighting(self.sc.weighting(W=changes[-1]))
        self.modes = []
        for j, d in enumerate(self.drives):
            fault = d.fault_at(t)
            wn, gain = d.effective(fault)
            self.modes.append((fault == "stuck", gain, d if d.limited else None, wn,
                               -wn * wn, -2.0 * d.damping * wn, wn * wn))
            if fault == "stuck" and y is not None:
                y = np.array(y, dtype=float)
                y[7 + 3 * j] = 0.0
                y[8 + 3 * j] = 0.0
        return y

    def crane(self, t, y):
        return tuple(y[6:18])

    def command(self, t, y, ship, exact_cond=False):
        if self.ik.payload_sensing == "measured":
            pose = (y[0], y[1], y[2])
        else:
            x0, z0, th0 = self.payload0[:3]
            pose = (x0 + self.sc.x8_dot * t, z0 + self.sc.z8_dot * t, th0)
        kw = {}
        if self.ik.dynamic:
            o = plant.outputs(self.params, y[:6], ship, self.crane(t, y))
            kw = dict(torques=(o["tau1"], o["tau2"]), tensions=(o["F1"], o["F2"]))
        x, _, _, cond = self.ik.rates(t, ship, (y[6], y[9], y[12], y[15]), pose,
                                      self.sc.x8_dot, self.sc.z8_dot, exact_cond=exact_cond, **kw)
        if self.sc.ik_rate_limits is not None:  # the IK knows the drives' rate limits: one factor, direction kept
            x, self.compensation_factor = scale_to_rate_limits(x, self.sc.ik_rate_limits)
        return x, cond

    def rhs(self, t, y):
        ship = self.sc.ship.evaluate(t)
        crane = tuple(y[6:18])
        d = np.empty(18)
        d[:6] = self.plant_derivatives(y[:6], ship, crane)
        u, _ = self.command(t, y, ship)
        for j in range(4):
            k = 6 + 3 * j
            stuck, gain, limited, wn, a2, a3, bu = self.modes[j]
            if stuck:
                d[k:k + 3] = 0.0
                continue
            uj = u[j] if gain == 1.0 else gain * u[j]
            if limited is not None:
                uj = limited.govern(uj, y[k:k + 3], wn, limited.position_limit_time)
            d[k] = y[k + 1]
            d[k + 1] = y[k + 2]
            d[k + 2] = a2 * y[k + 1] + a3 * y[k + 2] + bu * uj
        return d


def build_model(sc: Scenario, crane_fn=None):
    return ClosedLoopModel(sc) if sc.control == "ik" else OpenLoopModel(sc, crane_fn)


def breakpoints(sc: Scenario, model) -> list:
    """The times in (0, duration) where the right-hand side jumps (module docstring)."""
    ship_bp = getattr(sc.ship, "breakpoints", None)
    times = list(ship_bp()) if ship_bp else []
    if hasattr(model, "breakpoints"):
        times += model.breakpoints()
    return sorted({float(t) for t in times if 0.0 < t < sc.duration})


def simulate(sc: Scenario, *, rtol: float | None = None, atol=None, crane_fn=None,
             progress=None, project: bool = True, integrator=None) -> Result:
    """Run a scenario on the monolithic model.

    Returns a Result whose columns are sampled every ``sc.output_step`` s at
    t_k = k * output_step (no accumulated drift).  If the model becomes invalid (a slack
    cable, a singular IK Jacobian, a non-finite value), the run stops, ``result.error``
    says what and when, and the columns keep every sample computed before that.
    ``progress(t, t_end)`` is called about once per simulated second.  ``rtol`` and
    ``integrator`` (a scipy OdeSolver class) default to the model's (`CLOSED_LOOP_INTEGRATOR`,
    `CLOSED_LOOP_RTOL`; `OPEN_LOOP_INTEGRATOR`, `RTOL`); tests pass another integrator as an
    independent path.
    """
    with threadpool_limits(limits=1, user_api="blas"):  # the same rounding on any machine (pyproject.toml)
        return _simulate(sc, rtol=rtol, atol=atol, crane_fn=crane_fn, progress=progress, project=project,
                         integrator=integrator)


def _simulate(sc, *, rtol, atol, crane_fn, progress, project, integrator) -> Result:
    model = build_model(sc, crane_fn)
    rtol = model.rtol if rtol is None else rtol
    integrator = model.integrator if integrator is None else integrator
    t_end = sc.duration
    n_out = int(math.floor(t_end / sc.output_step + 1e-9)) + 1
    grid = np.arange(n_out) * sc.output_step
    rows = []
    error = None
    wall0 = _time.perf_counter()
    n_steps = 0
    model.initial_engagement(model.y0)
    y = model.project(0.0, model.y0) if project else model.y0
    if atol is None:
        atol = np.full(y.size, ATOL_STATE)
        atol[8::3] = ATOL_ACTUATOR_ACCELERATION
    edges = [0.0] + breakpoints(sc, model) + [t_end]
    try:
        row, o = model.record(0.0, y)
        if not model.unilateral:
            _check_slack(o, 0.0)
        rows.append(row)
        k = 1
        next_progress = 1.0
        for seg in range(len(edges) - 1):
            t_a, t_b = edges[seg], edges[seg + 1]
            if seg > 0:  # restart at a breakpoint: the new segment's modes (and a stuck drive's stop)
                y = model.enter_segment(t_a, y)
                if project:  # a drive stuck here stops at once: put the payload back on the velocity constraint
                    y = model.project(t_a, y)
            restart = True
            while restart:  # a piece of the segment: up to t_b, or to a cable event (then from there)
                restart = False
                solver = integrator(model.rhs, t_a, y, t_b, rtol=rtol, atol=atol,
                                    max_step=max(sc.output_step * 10, 0.05))
                while k < n_out:
                    if solver.status != "running":
                        if seg < len(edges) - 2 and solver.status == "finished":
                            break  # at the breakpoint t_b: on with the next segment
                        raise SimulationError(f"integrator stopped at t={solver.t:.6f} s: {solver.status}", solver.t)
                    msg = solver.step()
                    n_steps += 1
                    if solver.status == "failed":
                        raise SimulationError(f"integrator failed at t={solver.t:.6f} s: {msg}", solver.t)
                    dense = solver.dense_output()
                    t_event = None
                    if model.unilateral and model.cable_event(solver.t, solver.y):
                        lo, hi = solver.t_old, solver.t
                        while hi - lo > plant.EVENT_TIME_TOL:
                            mid = lo + 0.5 * (hi - lo)
                            if model.cable_event(mid, dense(mid)):
                                hi = mid
                            else:
                                lo = mid
                        t_event = hi
                    t_stop = solver.t if t_event is None else t_event
                    t_prev = rows[-1][0]
                    while k < n_out and grid[k] <= t_stop + (1e-12 if t_event is None else 0.0):
                        tk = grid[k]
                        yk = dense(tk)
                        if project:
                            yk = model.project(tk, yk)
                        row, o = model.record(tk, yk)
                        if not np.all(np.isfinite(yk)):
                            raise SimulationError(f"state became non-finite at t={tk:.6f} s", tk)
                        if not model.unilateral and (o["F1"] <= 0.0 or o["F2"] <= 0.0):
                            _raise_slack(model, dense, t_prev, tk, o)
                        rows.append(row)
                        t_prev = tk
                        k += 1
                    if t_event is not None:  # the event: apply the plant's rule there and integrate on from it
                        if model.events > MAX_CABLE_EVENTS:
                            raise SimulationError(f"more than {MAX_CABLE_EVENTS} cable events by t={t_event:.6f} s "
                                                  "(cables chattering)", t_event)
                        y = model.apply_cable_events(t_event, dense(t_event))
                        t_a = t_event
                        restart = True
                        break
                    if project:
                        yp = model.project(solver.t, solver.y)
                        solver.y = yp
                        solver.f = model.rhs(solver.t, yp)
                    if progress is not None and solver.t >= next_progress:
                        progress(solver.t, t_end)
                        next_progress = math.floor(solver.t) + 1.0
            y = solver.y
    except DualCraneError as exc:
        error = exc
    data = np.array(rows, dtype=float) if rows else np.zeros((0, len(model.columns)))
    cols = {name: data[:, i] for i, name in enumerate(model.columns)}
    if sc.control != "ik":
        for name in CMD_COLUMNS:
            cols.pop(name)
    if model.unilateral:
        info_extra = {"cable_events": model.events, "peak_snap_impulse": model.peak_snap_impulse,
                      "cable_event_log": list(model.event_log)}
    else:
        info_extra = {}
    info = {**info_extra, "steps": n_steps, "wall_time_s": _time.perf_counter() - wall0, "configuration": model.config,
            "breakpoints": edges[1:-1],
            "ship_translation_frame": sc.plant.ship_translation_frame}
    return Result(cols, error, info, scenario=sc)


def _check_slack(o, t):
    for i, key in ((1, "F1"), (2, "F2")):
        if o[key] <= 0.0:
            raise SlackCableError(i, t, o[key])


def _raise_slack(model, dense, t_prev, t_now, o_now):
    """Locate the slack instant between two samples and raise SlackCableError."""
    cable = 1 if o_now["F1"] <= 0.0 else 2
    key = f"F{cable}"

    def tension(t):
        y = dense(t)
        ship = model.sc.ship.evaluate(t)
        return plant.outputs(model.params, y[:6], ship, model.crane(t, y))[key]

    t_lo = max(t_prev, getattr(dense, "t_min", t_prev))  # stay inside this step's interpolant
    try:
        ts = brentq(tension, t_lo, t_now, xtol=1e-9) if tension(t_lo) > 0.0 else t_now
    except ValueError:
        ts = t_now
    raise SlackCableError(cable, ts, o_now[key])
