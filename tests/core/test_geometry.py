"""Configurator (Eq. III.2-III.5) and kinematic chain."""

import math

import pytest

from dualcrane.core.errors import ConfigurationError, ParameterError
from dualcrane.core.geometry import CraneGeometry, hoist_fall_angles
from dualcrane.core.configurator import configure
from dualcrane.core.statics import equilibrium_pose, force_balance, static_tensions
from dualcrane.experiments.paper_data import TABLE2

#: Table 2 prints L_h with 4 decimals; the issue asks for 1e-3 m.
LH_TOL = 1e-3
#: Closure of the kinematic loops is exact up to round-off of ~10 trig operations on 40 m.
CLOSURE_TOL = 1e-11


@pytest.mark.parametrize("T_F,rho,L_h", [(r[0], r[1], r[2]) for r in TABLE2])
def test_hoist_length_matches_table2(T_F, rho, L_h):
    c = configure(CraneGeometry(), 5.0, 0.0, math.radians(rho))
    assert c.Lh1 == pytest.approx(L_h, abs=LH_TOL)
    assert c.Lh2 == pytest.approx(L_h, abs=LH_TOL)


def test_rho_zero_is_the_19_m_pendulum_at_45_deg():
    # Section IV.C: 33.94 m jibs at 45 deg over a 24 m payload between hinges 72 m apart
    # (docs/errata.md#e1)
    c = configure(CraneGeometry(), 5.0, 0.0, 0.0)
    assert c.Lh1 == pytest.approx(19.0, abs=1e-12)
    assert math.degrees(c.beta1) == pytest.approx(45.0, abs=1e-12)


@pytest.mark.parametrize("geom,height,theta,rho", [
    (CraneGeometry(), 5.0, 0.0, math.radians(10)),
    (CraneGeometry(ds1=30.0, ds2=38.0, Lb1=30.0, Lb2=36.0, dp1=10.0, dp2=13.0), 3.0, 0.05, math.radians(12)),
    (CraneGeometry(ds1=34.0, Lb2=31.0, dp1=11.0), -10.0, -0.03, math.radians(-5)),
])
def test_configuration_closes_both_loops_and_is_an_equilibrium(geom, height, theta, rho):
    c = configure(geom, height, theta, rho)
    rho1, rho2, n1, n2 = hoist_fall_angles(geom, (0.0, 0.0, 0.0), c.beta1, c.beta2, c.x8, c.z8, c.theta_p)
    assert n1 == pytest.approx(c.Lh1, abs=CLOSURE_TOL)
    assert n2 == pytest.approx(c.Lh2, abs=CLOSURE_TOL)
    assert rho1 == pytest.approx(rho, abs=CLOSURE_TOL)
    assert rho2 == pytest.approx(c.rho_I2, abs=CLOSURE_TOL)
    # the horizontal force balance of Eq. IV.1 holds (relative to the weight)
    assert abs(force_balance(geom, theta, rho1, rho2)) / (geom.mp * geom.g) < 1e-13
    F1, F2 = static_tensions(geom, theta, rho1, rho2)
    assert F1 > 0 and F2 > 0
    # and the equilibrium solver finds the same pose back from the crane state alone
    q = equilibrium_pose(geom, (0.0, 0.0, 0.0), c.beta1, c.beta2, c.Lh1, c.Lh2)
    assert q == pytest.approx((c.x8, c.z8, c.theta_p), abs=1e-9)


def test_unreachable_requests_are_refused_with_reason():
    with pytest.raises(ConfigurationError, match="no real hoist length"):
        configure(CraneGeometry(Lb1=5.0, Lb2=5.0), 5.0, 0.0, 0.0)
    with pytest.raises(ConfigurationError, match="below the deck"):
        configure(CraneGeometry(), -10.0, 0.0, math.radians(-70))
    with pytest.raises(ConfigurationError, match="hang below"):
        configure(CraneGeometry(), 5.0, 0.0, math.radians(95))


@pytest.mark.parametrize("name,value", [("mp", -2000.0), ("Lb1", 0.0), ("ds2", float("nan")), ("dp1", -1.0)])
def test_bad_geometry_names_the_parameter(name, value):
    with pytest.raises(ParameterError, match=f"{name}="):
        CraneGeometry(**{name: value})


def test_nan_request_names_the_parameter():
    with pytest.raises(ParameterError, match="height"):
        configure(CraneGeometry(), float("nan"), 0.0, 0.0)
