"""The physical joint: attachment offsets, muscles in parallel, muscle damping."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from kitune.symbolic import PhysicalRangeError, apply_overrides, preset
from kitune.symbolic.params import NEUTRAL_BRAID_DEG
from kitune.symbolic.statics import check_theta, reachable_range

OFFSETS = {"geometry.h_a": 0.02, "geometry.h_b": 0.015}


def _points(theta, a, b, h_a, h_b):
    """A and B as vectors (E at the origin, arm along -x), as docs/model.md places them."""
    A = np.array([-a, h_a, 0.0])
    B = np.array([b * math.cos(theta) - h_b * math.sin(theta),
                  b * math.sin(theta) + h_b * math.cos(theta), 0.0])
    return A, B


@settings(max_examples=60)
@given(st.floats(0.0, 2.5), st.floats(0.0, 0.05), st.floats(-0.01, 0.05))
def test_offset_geometry_against_the_vectors(model, theta, h_a, h_b):
    """L, d and ε_b against the points themselves: |B - A|, and the cross product for the
    distance of E from the line AB (not the formula the code uses)."""
    params = apply_overrides(preset(), {"geometry.h_a": h_a, "geometry.h_b": max(h_b, 0.0)})
    g = params.geometry
    A, B = _points(theta, g.a, g.b, g.h_a, g.h_b)
    A0, B0 = _points(0.0, g.a, g.b, g.h_a, g.h_b)
    length = np.linalg.norm(B - A)
    arm = np.cross(B, A)[2] / length  # |A x B| / |B - A|: E to the line AB, flexion > 0
    v = model.evaluate(["length_ab", "moment_arm", "eps_biceps"], theta, params, check=False)
    assert v["length_ab"] == pytest.approx(length, rel=1e-12)
    assert v["moment_arm"] == pytest.approx(arm, rel=1e-10, abs=1e-15)
    expected_eps = (np.linalg.norm(B0 - A0) - length) / params.biceps.l0
    assert v["eps_biceps"] == pytest.approx(expected_eps, rel=1e-9, abs=1e-14)


def test_offsets_make_the_zero_angle_stabilisable(model):
    params = apply_overrides(preset(), OFFSETS)
    g = params.geometry
    d0 = model.evaluate("moment_arm", 0.0, params)
    assert d0 == pytest.approx((g.a * g.h_b + g.b * g.h_a) / math.hypot(g.a + g.b, g.h_b - g.h_a),
                               rel=1e-14)
    v = model.evaluate(["f", "k_lim_gravity"], 0.0, params)
    assert v["f"] > 0 and v["k_lim_gravity"] > 0  # the paper's f(0) = 0 is gone
    assert check_theta("theta_deg", 0.0, params)[0] == 0.0
    with pytest.raises(PhysicalRangeError, match=r"f\(0\) = 0"):
        check_theta("theta_deg", 0.0, preset())


def test_reach_with_offsets_is_where_the_biceps_is_fully_contracted(model):
    params = apply_overrides(preset(), OFFSETS)
    rr = reachable_range(params)
    eps_max = params.biceps.eps_max

    def gap(theta):
        return model.evaluate("eps_biceps", theta, params, check=False) - eps_max
    root = brentq(gap, 0.5, 3.0, xtol=1e-14)
    assert rr.limited_by == "biceps" and rr.theta_max == pytest.approx(root, abs=1e-10)
    assert rr.theta_max != reachable_range(preset()).theta_max


def test_muscles_in_parallel_scale_the_forces(model):
    one, two = preset(), apply_overrides(preset(), {"triceps.count": 2, "biceps.count": 3})
    theta = np.deg2rad([20.0, 70.0, 120.0])
    a = model.evaluate(["force_biceps", "force_triceps"], theta, one, u=0.4)
    b = model.evaluate(["force_biceps", "force_triceps"], theta, two, u=0.4)
    np.testing.assert_allclose(b["force_biceps"], 3 * a["force_biceps"], rtol=1e-14)
    np.testing.assert_allclose(b["force_triceps"], 2 * a["force_triceps"], rtol=1e-14)


@settings(max_examples=40)
@given(st.floats(0.05, 2.3), st.floats(0.0, 500.0), st.floats(0.0, 500.0))
def test_muscle_damping_adds_to_the_joint(model, theta, c_b, c_t):
    """f_v,tot = f_v + c_b d² + c_t r², and the Jacobian's (2,2) entry is -f_v,tot / I."""
    params = apply_overrides(preset(), {"biceps.viscous": c_b, "triceps.viscous": c_t})
    v = model.evaluate(["viscous_total", "moment_arm", "jacobian", "inertia_total"], theta,
                       params, k_i=1e-3)
    expected = params.dynamics.viscous + c_b * v["moment_arm"]**2 + c_t * params.geometry.r**2
    assert v["viscous_total"] == pytest.approx(expected, rel=1e-13)
    assert v["jacobian"][1, 1] == pytest.approx(-expected / v["inertia_total"], rel=1e-12)


@pytest.mark.parametrize("override, match", [
    ({"geometry.h_a": -0.05, "geometry.h_b": 0.0}, r"behind the joint"),
    ({"triceps.count": 1.5}, r"triceps\.count=1\.5 must be a whole number"),
    ({"triceps.count": 0}, r"triceps\.count=0"),
    ({"biceps.viscous": -1.0}, r"biceps\.viscous=-1 N s/m is outside"),
    ({"geometry.h_b": 0.9}, r"geometry\.h_b=0\.9 m is outside"),
    # inside the schema's +-0.5 m, but longer than the link to the attachment
    ({"geometry.a": 0.3, "geometry.h_a": 0.45},
     r"geometry\.h_a=0\.45 m is outside \(-geometry\.a, geometry\.a\) = \(-0\.3, 0\.3\) m"),
    ({"geometry.h_b": -0.2}, r"geometry\.h_b=-0\.2 m is outside \(-geometry\.b, geometry\.b\)"),
])
def test_bad_physical_parameters(override, match):
    with pytest.raises(PhysicalRangeError, match=match):
        apply_overrides(preset(), override)


MCK = {"pressure.p_max_bar": 4.0, "biceps.law": "mckibben", "biceps.r0": 0.008,
       "biceps.alpha0_deg": 23.0, "biceps.k_end": 1.25}


def _tondu_lopez(p_pa, eps, r0, alpha0_deg, k):
    """Tondu & Lopez 2000, typed from the paper's form."""
    a0 = math.radians(alpha0_deg)
    return math.pi * r0**2 * p_pa * (3 / math.tan(a0)**2 * (1 - k * eps)**2 - 1 / math.sin(a0)**2)


@settings(max_examples=60)
@given(st.floats(0.5, 8.0), st.floats(0.05, 1.0), st.floats(0.003, 0.02), st.floats(15.0, 50.0),
       st.floats(1.0, 1.6), st.floats(0.05, 2.0))
def test_mckibben_force_against_the_closed_form(model, p_bar, u, r0, alpha0, k, theta):
    params = apply_overrides(preset(), {**MCK, "pressure.p_max_bar": p_bar, "biceps.r0": r0,
                                        "biceps.alpha0_deg": alpha0, "biceps.k_end": k})
    theta = min(theta, reachable_range(params).theta_max)
    v = model.evaluate(["force_biceps", "eps_biceps"], theta, params, u=u)
    expected = _tondu_lopez(u * p_bar * 1e5, v["eps_biceps"], r0, alpha0, k)
    assert v["force_biceps"] == pytest.approx(expected, rel=1e-11, abs=1e-9)


def test_the_linear_law_is_the_tangent_of_the_mckibben_law():
    """At ε = 0 the paper's law with F_max = π r0² P_max (α - β) and ε_max = (α - β)/(2αk)
    has the McKibben law's value and slope (central differences on the closed form)."""
    from kitune.symbolic.muscle import mckibben_force, muscle_force
    import casadi as ca
    r0, a0, k, p = 0.008, math.radians(23.0), 1.25, 4e5
    alpha, beta = 3 / math.tan(a0)**2, 1 / math.sin(a0)**2
    f_max, eps_max = math.pi * r0**2 * p * (alpha - beta), (alpha - beta) / (2 * alpha * k)
    eps = ca.SX.sym("eps")
    mck = ca.Function("m", [eps], [mckibben_force(p, eps, r0, a0, k)])
    lin = ca.Function("l", [eps], [muscle_force(1.0, eps, f_max, eps_max)])
    h = 1e-6
    assert float(mck(0.0)) == pytest.approx(float(lin(0.0)), rel=1e-14)
    slope_mck = (float(mck(h)) - float(mck(-h))) / (2 * h)
    slope_lin = (float(lin(h)) - float(lin(-h))) / (2 * h)
    assert slope_mck == pytest.approx(slope_lin, rel=1e-6)


def test_mckibben_derived_limits():
    params = apply_overrides(preset(), MCK)
    bi = params.biceps
    assert _tondu_lopez(4e5, bi.contraction_max, bi.r0, bi.alpha0_deg, bi.k_end) == \
        pytest.approx(0.0, abs=1e-9)
    assert bi.force_max(4.0) == pytest.approx(_tondu_lopez(4e5, 0.0, 0.008, 23.0, 1.25))
    assert params.vector()[3:6].tolist() == [bi.l0, bi.force_max(4.0), bi.contraction_max]


@pytest.mark.parametrize("override, match", [
    ({"biceps.alpha0_deg": 54.8}, r"biceps\.alpha0_deg=54\.8 deg is outside .*neutral"),
    ({"biceps.alpha0_deg": NEUTRAL_BRAID_DEG}, r"outside the braid angles that contract"),
    ({"biceps.r0": 0.0}, r"biceps\.r0=0 m must be positive"),
    ({"biceps.k_end": 0.9}, r"biceps\.k_end=0\.9 is outside the range kitune accepts \[1, 10\]"),
    ({"biceps.law": "mckibbon"}, r"did you mean 'mckibben'"),
    ({"pressure.p_max_bar": None}, r"needs pressure\.p_max_bar"),
    ({"biceps.f_max": 900.0}, r"biceps\.f_max is not used by law = \"mckibben\""),
])
def test_bad_mckibben_parameters(override, match):
    from kitune.symbolic import ActuatorError
    overrides = {**MCK, **override}
    if overrides["pressure.p_max_bar"] is None:
        del overrides["pressure.p_max_bar"]
    with pytest.raises(ActuatorError, match=match):
        apply_overrides(preset(), overrides)


def test_a_mckibben_config_reads_back(tmp_path):
    from kitune.symbolic import load_config, to_toml
    params = apply_overrides(preset(), MCK)
    path = tmp_path / "mck.toml"
    path.write_text(to_toml(params))
    assert load_config(path) == params
    assert "# eps_max = 0.298" in to_toml(params) and "(derived" in to_toml(params)


CO = {"pressure.mode": "co-contraction", "pressure.p0_bar": 2.0}


@pytest.mark.parametrize("name, overrides", [
    ("bonnaud2015-fig6", {}),
    ("bonnaud2015-rig", {}),
    ("bonnaud2015-fig6", {"pressure.p_max_bar": 4.0, **CO}),
    ("bonnaud2015-rig", {**CO, "pressure.p0_bar": 1.3}),
])
def test_f_and_g_are_the_torques_slope_and_bias_in_the_control(model, name, overrides):
    """f = ∂T/∂u and g = T(u = 0) for both drives, by central differences in the control
    (the torque is affine in it, so the difference is exact up to rounding)."""
    params = apply_overrides(preset(name), overrides)
    lo, hi = params.pressure.control_range
    theta = np.deg2rad([10.0, 45.0, 80.0, 110.0])
    v = model.evaluate(["f", "g"], theta, params)
    h = (hi - lo) / 4
    mid = (lo + hi) / 2
    t_plus = model.evaluate("torque", theta, params, u=mid + h)
    t_minus = model.evaluate("torque", theta, params, u=mid - h)
    assert v["f"] == pytest.approx((t_plus - t_minus) / (2 * h), rel=1e-10)
    at_zero = 2 * model.evaluate("torque", theta, params, u=mid) - mid / h * (t_plus - t_minus)
    assert v["g"] == pytest.approx(at_zero / 2, rel=1e-9, abs=1e-9)


def test_cocontraction_at_half_pressure_is_the_antagonistic_drive(model):
    """With P0 = P_max/2, P_b = P0 + ΔP is u P_max for u = 1/2 + ΔP/P_max: the torques agree,
    f in N m/bar is f in N m over P_max, and the gain in bar/(rad s) is the same."""
    rig = preset("bonnaud2015-rig")
    co = apply_overrides(rig, CO)
    theta = np.deg2rad(np.linspace(5.0, 115.0, 23))
    dp = np.linspace(-2.0, 2.0, 23)
    t_co = model.evaluate("torque", theta, co, u=dp)
    t_an = model.evaluate("torque", theta, rig, u=0.5 + dp / 4.0)
    np.testing.assert_allclose(t_co, t_an, rtol=1e-12, atol=1e-12)
    v_co = model.evaluate(["f", "stiffness", "k_lim"], theta, co)
    v_an = model.evaluate(["f", "stiffness", "k_lim"], theta, rig)
    np.testing.assert_allclose(v_co["f"] * 4.0, v_an["f"], rtol=1e-12)
    np.testing.assert_allclose(v_co["stiffness"], v_an["stiffness"], rtol=1e-10)
    np.testing.assert_allclose(v_co["k_lim"], v_an["k_lim"] * 4.0, rtol=1e-10)
    assert co.pressure.control_range == (-2.0, 2.0)
    assert co.pressure.gain_scale == ("bar/(rad s)", 1.0)


def test_cocontraction_stiffens_the_joint_as_p0_grows(model):
    """Forces are linear in the pressure, so with P_b,t = P0 ± ΔP the bias g and the stiffness
    S = f'g/f - g' grow in proportion to P0 (a closed form for both laws)."""
    theta = np.deg2rad([20.0, 50.0, 80.0, 110.0])
    for name, extra in (("bonnaud2015-rig", {}), ("bonnaud2015-fig6", {"pressure.p_max_bar": 4.0})):
        s = [model.evaluate("stiffness", theta, apply_overrides(
            preset(name), {**extra, **CO, "pressure.p0_bar": p0})) for p0 in (0.5, 1.0, 2.0, 3.5)]
        for p0, values in zip((0.5, 1.0, 2.0, 3.5), s):
            np.testing.assert_allclose(values, s[0] * p0 / 0.5, rtol=1e-10)
        assert np.all(np.diff(np.array(s), axis=0) > 0)


def test_the_control_range_bounds_the_held_angles_and_the_inputs(model):
    """u_eq outside ±min(P0, P_max - P0) cannot be held; controls outside it are refused."""
    co = apply_overrides(preset("bonnaud2015-rig"), {**CO, "pressure.p0_bar": 1.0})
    theta = np.deg2rad(np.linspace(1.0, 119.0, 60))
    v = model.evaluate(["u_eq_gravity", "held", "u_min", "u_max"], theta, co)
    assert np.all(v["u_min"] == -1.0) and np.all(v["u_max"] == 1.0)
    np.testing.assert_array_equal(v["held"], np.abs(v["u_eq_gravity"]) <= 1.0)
    assert v["held"].any() and not v["held"].all()
    with pytest.raises(PhysicalRangeError, match=r"u=1\.5 bar is outside the control range"):
        model.evaluate("torque", 0.5, co, u=1.5)


@pytest.mark.parametrize("override, match", [
    ({"pressure.p0_bar": 4.5}, r"pressure\.p0_bar=4\.5 bar is outside the range between 0 "
                               r"and pressure\.p_max_bar \(0, 4\) bar"),
    ({"pressure.p0_bar": 4.0}, r"pressure\.p0_bar=4 bar is outside"),
    ({"pressure.p0_bar": 0.0}, r"pressure\.p0_bar=0 bar must be positive"),
    ({"pressure.mode": "cocontraction"}, r"did you mean 'co-contraction'"),
    ({"pressure.p0_bar": None}, r"key pressure\.p0_bar is missing"),
    ({"pressure.mode": "antagonistic"}, r"pressure\.p0_bar is used by mode = \"co-contraction\""),
])
def test_bad_pressure_parameters(override, match):
    from kitune.symbolic import ActuatorError
    overrides = {**CO, **override}
    if overrides["pressure.p0_bar"] is None:
        del overrides["pressure.p0_bar"]
    with pytest.raises(ActuatorError, match=match):
        apply_overrides(preset("bonnaud2015-rig"), overrides)


def test_cocontraction_needs_a_pressure_scale():
    from kitune.symbolic import ActuatorError
    with pytest.raises(ActuatorError, match=r"co-contraction\" needs pressure\.p_max_bar"):
        apply_overrides(preset(), CO)
