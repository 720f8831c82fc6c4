"""The ship's ramp shape (issue 13): ``ramp_shape`` = "quintic" (default) | "cubic".

References: the closed forms written out here (not the module's), the one-sided limits of
the motion at the ramp's end, and the reference engine against itself at a 100x tighter
tolerance.  (The FMU side -- native twin bit for bit, FMU engine against the reference --
is in tests/fmu/test_drive_limits.py.)

Tolerances:

* ``CLOSED_FORM_TOL = 4e-15`` (relative to the component's scale): the cubic ramp and the
  product rule against 3u^2 - 2u^3, 6u(1 - u) / T, (6 - 12u) / T^2 written out here;
  measured 6.7e-16.
* ``C1_TOL = 1e-10`` (m, m/s, and m/s^2 for the jump): one-sided values at t = T -+ 1e-12 s
  differ by the derivative times 2e-12 s plus round-off (measured <= 3e-12); the
  acceleration's jump must equal 6 s(T) / T^2 (T = ramp time, s(T) the unramped
  sinusoid) to the same.  A C0-only ramp fails on the velocity by ~0.1 m/s.
* ``SEGMENT_TOL = 2e-11`` (m): the reference engine on DOP853 (rtol 1e-10), which it
  stops at the cubic ramp's end, against the same engine at rtol 1e-12; measured
  5.7e-12 m.  Stepping over the jump instead (no breakpoint) measured 4.6e-11 m, so the
  test fails without it.  The test runs DOP853 because an explicit method needs the
  breakpoint most; the closed loop's default, Radau, rejects steps at the jump and came
  within 5.6e-11 m of DOP853 at rtol 1e-13 with or without it.
"""

import math

import numpy as np
import pytest

from dualcrane.core.errors import ParameterError
from dualcrane.core.motion.sinusoids import ShipMotion, Sinusoid, ramp, smoothstep_cubic
from dualcrane.fmu.interface import motion_from_parameters, parameters_of

CLOSED_FORM_TOL = 4e-15
C1_TOL = 1e-10
SEGMENT_TOL = 2e-11

T_RAMP = 2.0
COMPONENTS = (Sinusoid("surge", 1.0, 8.75, 0.3), Sinusoid("heave", 0.8, 10.0, -1.1),
              Sinusoid("pitch", math.radians(5.0), 7.0, 0.5))


def closed_form(t, c: Sinusoid, T):
    """(q, q', q'') of r(t) A sin(w t + phi) with r = 3u^2 - 2u^3, u = t / T in [0, T]."""
    u = t / T
    r, dr, ddr = 3 * u ** 2 - 2 * u ** 3, (6 * u - 6 * u ** 2) / T, (6 - 12 * u) / T ** 2
    w = 2 * math.pi / c.period
    s, sd, sdd = (c.amplitude * math.sin(w * t + c.phase), c.amplitude * w * math.cos(w * t + c.phase),
                  -c.amplitude * w * w * math.sin(w * t + c.phase))
    return r * s, dr * s + r * sd, ddr * s + 2 * dr * sd + r * sdd


def test_cubic_ramp_is_its_closed_form():
    m = ShipMotion(COMPONENTS, T_RAMP, "cubic")
    worst = 0.0
    for t in np.linspace(0.0, T_RAMP, 401):
        st = m.evaluate(t)
        for i, c in enumerate(COMPONENTS):
            got = (st.x, st.x_dot, st.x_ddot, st.z, st.z_dot, st.z_ddot, st.theta, st.theta_dot,
                   st.theta_ddot)[3 * i:3 * i + 3]
            want = closed_form(t, c, T_RAMP) if 0.0 < t < T_RAMP else None
            if want is None:
                continue
            scale = (c.amplitude, c.amplitude * 2 * math.pi / c.period, c.amplitude * (2 * math.pi / c.period) ** 2
                     + 6 * c.amplitude / T_RAMP ** 2)
            worst = max(worst, *(abs(g - w) / s for g, w, s in zip(got, want, scale)))
    assert worst < CLOSED_FORM_TOL, worst
    # the array form (seaway, recorded sources use it) agrees with the scalar one, 0 outside (0, T)
    t = np.array([-1.0, 0.0, 0.3, 1.0, 1.7, 2.0, 5.0])
    arr = ramp(t, T_RAMP, "cubic")
    for j, tj in enumerate(t):
        assert tuple(a[j] for a in arr) == pytest.approx(ramp(float(tj), T_RAMP, "cubic"), abs=1e-16)
    assert smoothstep_cubic(0.5) == (0.5, 1.5, 0.0)


def test_cubic_ramp_is_c1_and_its_acceleration_jumps_by_the_stated_amount_at_the_end():
    m = ShipMotion(COMPONENTS, T_RAMP, "cubic")
    eps = 1e-12
    before, after = m.evaluate(T_RAMP - eps), m.evaluate(T_RAMP + eps)
    for i, c in enumerate(COMPONENTS):
        q0, q1 = (np.array((s.x, s.x_dot, s.x_ddot, s.z, s.z_dot, s.z_ddot, s.theta, s.theta_dot,
                            s.theta_ddot)[3 * i:3 * i + 3]) for s in (before, after))
        assert abs(q1[0] - q0[0]) < C1_TOL and abs(q1[1] - q0[1]) < C1_TOL  # C0, C1
        w = 2 * math.pi / c.period
        jump = 6.0 / T_RAMP ** 2 * c.amplitude * math.sin(w * T_RAMP + c.phase)  # 0 - (-6 / T^2) s(T)
        assert abs((q1[2] - q0[2]) - jump) < C1_TOL, (c.dof, q1[2] - q0[2], jump)
        assert abs(jump) > 0.05 * c.amplitude  # a real jump (this case is chosen for it)
    # the quintic ramp is C2 there
    mq = ShipMotion(COMPONENTS, T_RAMP)
    assert abs(mq.evaluate(T_RAMP + eps).x_ddot - mq.evaluate(T_RAMP - eps).x_ddot) < C1_TOL


def test_breakpoints_and_the_parameter():
    assert ShipMotion(COMPONENTS, T_RAMP, "cubic").breakpoints() == (T_RAMP,)
    assert ShipMotion(COMPONENTS, T_RAMP).breakpoints() == ()
    assert ShipMotion(COMPONENTS, T_RAMP, " Cubic").ramp_shape == "cubic"
    with pytest.raises(ParameterError, match="'ramp_shape' = 'linear' is invalid: must be one of quintic, cubic"):
        ShipMotion(COMPONENTS, T_RAMP, "linear")
    # the flat parameters (FMU and reference engine): default quintic, listed only when cubic
    vals = {"surge_amplitude_1": 1.0, "surge_period_1": 8.0, "ramp_time": 3.0}
    assert motion_from_parameters(vals).full_scale.ramp_shape == "quintic"
    cubic = motion_from_parameters({**vals, "ramp_shape": "cubic", "froude_scale": 0.25})
    assert cubic.full_scale.ramp_shape == "cubic" and cubic.breakpoints() == (1.5,)  # at the model's scale
    assert ("ramp_shape", "cubic") in parameters_of(cubic.full_scale)
    assert all(n != "ramp_shape" for n, _ in parameters_of(ShipMotion(COMPONENTS, T_RAMP)))
    with pytest.raises(ParameterError, match="cubic ramp is available for motion_source 'sinusoids' only"):
        motion_from_parameters({"motion_source": "seaway", "ramp_shape": "cubic"})


def test_reference_engine_stops_at_the_ramps_end():
    from dualcrane.engine import reference
    from dualcrane.experiments.paper import run_scenario
    sc = run_scenario("Run37", duration=3.0)
    sc = sc.with_(ship=ShipMotion(sc.ship.components, 1.0, "cubic"))
    from scipy.integrate import DOP853
    a = reference.simulate(sc, rtol=1e-10, integrator=DOP853)
    tight = reference.simulate(sc, rtol=1e-12, integrator=DOP853)
    assert a.ok and tight.ok and a.info["breakpoints"] == [1.0]
    err = max(float(np.max(np.abs(a[k] - tight[k]))) for k in ("payload_x", "payload_z"))
    err = max(err, float(np.max(np.abs(a["payload_theta"] - tight["payload_theta"]))) * sc.geom.payload_length)
    assert err < SEGMENT_TOL, err
