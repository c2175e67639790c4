"""Reachable range and open-loop equilibria, checked against scipy's brentq and closed forms."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.optimize import brentq

from kitune.symbolic import PhysicalRangeError, preset
from kitune.symbolic.statics import check_theta, open_loop_equilibria, reachable_range
from tests.strategies import actuators


def test_fig6_range_is_144_deg_limited_by_biceps():
    rr = reachable_range(preset("bonnaud2015-fig6"))
    assert rr.limited_by == "biceps"
    assert rr.theta_max_deg == pytest.approx(144.3, abs=0.05)  # docs/model.md: ≈ 144°


def test_fig4_biceps_never_fully_contracts():
    rr = reachable_range(preset("bonnaud2015-fig4"))
    # ΔL(180°) = 2b = 0.1 m < l0 ε_max = 0.125 m: the links fold first
    assert rr.limited_by == "geometry" and rr.theta_max == math.pi


def test_triceps_limit():
    from kitune.symbolic import apply_overrides
    p = apply_overrides(preset(), ["triceps.l0=0.2", "geometry.r=0.05"])
    rr = reachable_range(p)
    assert rr.limited_by == "triceps"
    assert rr.theta_max == pytest.approx(0.25 * 0.2 / 0.05)


def _torque(params):
    """Static torque at u from docs/model.md, in plain math (an independent route)."""
    g, bi, tr = params.geometry, params.biceps, params.triceps

    def torque(theta, u):
        L = math.sqrt(g.a**2 + g.b**2 + 2 * g.a * g.b * math.cos(theta))
        d = g.a * g.b * math.sin(theta) / L
        fb = u * bi.f_max * (1 - (g.a + g.b - L) / (bi.l0 * bi.eps_max))
        ft = (1 - u) * tr.f_max * (g.r * theta / (tr.l0 * tr.eps_max))
        return d * fb - g.r * ft
    return torque


@settings(max_examples=50)
@given(actuators())
def test_equilibria_match_brentq(params):
    u = np.array([0.05, 0.2, 0.5, 0.8, 0.95])
    eq = open_loop_equilibria(params, u)
    torque = _torque(params)
    theta_max = reachable_range(params).theta_max
    lo = theta_max / 512
    for uk, th, where in zip(u, eq.theta_eq, eq.where):
        if where == "interior":
            ref = brentq(lambda t, uk=uk: torque(t, uk), lo, theta_max, xtol=1e-14, rtol=1e-15)
            assert th == pytest.approx(ref, abs=1e-10)
        elif where == "full-extension":
            assert th == 0.0 and torque(lo, uk) <= 0
        else:
            assert th == theta_max and torque(theta_max, uk) > 0


def test_equilibria_increase_with_u():
    eq = open_loop_equilibria(preset(), np.linspace(0.1, 1.0, 10))
    assert np.all(np.diff(eq.theta_eq) > 0)
    assert eq.theta_eq_deg[-1] == pytest.approx(reachable_range(preset()).theta_max_deg, abs=1e-6)


def test_small_u_rests_at_full_extension():
    eq = open_loop_equilibria(preset(), [0.0, 0.05])
    assert eq.where == ("full-extension", "full-extension")
    assert np.all(eq.theta_eq == 0.0)


def test_u_outside_range_is_refused():
    with pytest.raises(PhysicalRangeError,
                       match=r"u=1\.5 is outside the activation range \[0, 1\]"):
        open_loop_equilibria(preset(), 1.5)


@pytest.mark.parametrize("theta_deg", [0.0, -5.0, 150.0, math.nan])
def test_angles_outside_the_range_are_refused(theta_deg):
    with pytest.raises(PhysicalRangeError, match=r"theta_deg=.* (reachable range (is )?\(0, "
                                                 r"144\.341\] deg|not a finite)"):
        check_theta("theta_deg", theta_deg, preset())
