"""Dimensioning (paper Fig. 5) against the closed form and scipy's bounded minimiser."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from kitune.symbolic import PhysicalRangeError
from kitune.symbolic.dimensioning import dimension_insertion


def test_paper_ratio_at_l0a_one():
    rows = dimension_insertion([1.0], 0.25, 145.0)
    assert rows.ba[0] == pytest.approx(0.14, abs=0.005)  # docs/model.md: b/a ≈ 0.14


@pytest.mark.parametrize("l0a", [0.4, 0.7, 1.0])
@pytest.mark.parametrize("eps_max, theta_max_deg", [(0.25, 145.0), (0.3, 120.0), (0.2, 100.0)])
def test_insertion_reaches_theta_max_with_biceps_fully_contracted(l0a, eps_max, theta_max_deg):
    rows = dimension_insertion([l0a], eps_max, theta_max_deg)
    ba = rows.ba[0]
    theta = math.radians(theta_max_deg)
    L = math.sqrt(1 + ba**2 + 2 * ba * math.cos(theta))
    assert 1 + ba - L == pytest.approx(l0a * eps_max, rel=1e-12)


@pytest.mark.parametrize("l0a", [0.5, 0.8, 1.0])
def test_peak_torque_matches_scipy(l0a):
    eps, theta_max = 0.25, math.radians(145.0)
    rows = dimension_insertion([l0a], eps, 145.0)
    ba = rows.ba[0]

    def minus_torque(t):  # docs/model.md's T_max/(a F_max) expression
        L = math.sqrt(1 + ba**2 + 2 * ba * math.cos(t))
        return -(ba * math.sin(t) / L) * (1 - (1 + ba - L) / (l0a * eps))
    ref = minimize_scalar(minus_torque, bounds=(0, theta_max), method="bounded",
                          options={"xatol": 1e-12})
    assert rows.theta_ext[0] == pytest.approx(ref.x, abs=1e-6)
    assert rows.tmax_norm[0] == pytest.approx(-ref.fun, rel=1e-10)


def test_vectorised_rows_match_single_rows():
    l0a = np.array([0.4, 0.6, 0.8, 1.0])
    rows = dimension_insertion(l0a, 0.25, 145.0)
    for k, v in enumerate(l0a):
        one = dimension_insertion([v], 0.25, 145.0)
        assert rows.tmax_norm[k] == pytest.approx(one.tmax_norm[0], rel=1e-12)


def test_unreachable_range_is_refused():
    with pytest.raises(PhysicalRangeError, match=r"cannot reach theta_max_deg=20 deg"):
        dimension_insertion([1.0], 0.25, 20.0)


def test_muscle_too_long_is_refused():
    with pytest.raises(PhysicalRangeError, match=r"l0a=1\.5 exceeds 1 \+ b/a"):
        dimension_insertion([1.5], 0.25, 145.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(l0a=[-1.0]), r"l0a=-1 must be positive"),
    (dict(l0a=[1.0], eps_max=1.2), r"eps_max=1\.2 is outside"),
    (dict(l0a=[1.0], theta_max_deg=190.0), r"theta_max_deg=190 deg is outside"),
])
def test_bad_inputs(kwargs, match):
    with pytest.raises(PhysicalRangeError, match=match):
        dimension_insertion(**kwargs)
