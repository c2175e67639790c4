"""Margins across θ: the closed-form CasADi path against python-control, the reference."""

import math

import control as ct
import numpy as np
import pytest

from kitune.symbolic import PhysicalRangeError, apply_overrides, preset
from kitune.symbolic.statics import reachable_range
from tests.strategies import angle_grid, random_actuators
from kitune.tuning.analysis import margin_sweep, operating_loop

PRESETS = ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"]


def _random_sweeps(model, n_actuators=100, seed=0):
    """600 operating points: 100 random actuators × 6 angles, range ends included."""
    rng = np.random.default_rng(seed)
    for params in random_actuators(rng, n_actuators):
        theta_max = reachable_range(params).theta_max
        theta = theta_max * np.array([1e-3, 0.02, rng.uniform(0.05, 0.5), rng.uniform(0.5, 0.95),
                                      0.999, 1.0])
        k_lim = model.evaluate("k_lim_gravity", theta, params)
        scale = np.where(k_lim > 0, k_lim, 1.0)
        k_i = scale * 10 ** rng.uniform(-3, 0.3, theta.size)
        payload = rng.uniform(0, 1.0)
        yield params, theta, k_i, payload


def test_closed_form_matches_python_control_on_600_random_points(model):
    n_checked = 0
    for params, theta, k_i, payload in _random_sweeps(model):
        cf = margin_sweep(model, params, theta, k_i, payload_mass=payload)
        pc = margin_sweep(model, params, theta, k_i, payload_mass=payload,
                          method="python-control")
        ok = ~cf.unstable_for_all
        assert np.array_equal(cf.unstable_for_all, pc.unstable_for_all)
        for name in ("gain_margin", "phase_margin_deg", "crossover", "delay_margin",
                     "decay_rate", "damping_min"):
            a, b = getattr(cf, name)[ok], getattr(pc, name)[ok]
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(cf.stable, pc.stable)
        n_checked += int(ok.sum())
    assert n_checked >= 500


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_python_control_gain_margin_is_k_lim_over_k(model, name, gravity):
    params = apply_overrides(preset(name), [f"dynamics.gravity={gravity}"])
    theta = np.array(angle_grid(params, 12))
    k_i = 2.5
    pc = margin_sweep(model, params, theta, k_i, method="python-control")
    k_lim = model.evaluate("k_lim_gravity", theta, params)
    np.testing.assert_allclose(pc.gain_margin, k_lim / k_i, rtol=1e-9)


@pytest.mark.parametrize("theta_deg", [10.0, 45.0, 90.0, 140.0])
def test_python_control_poles_are_the_jacobian_eigenvalues(model, params, theta_deg):
    theta = math.radians(theta_deg)
    loop = operating_loop(model, params, theta, 3.0, payload_mass=0.3)
    poles = np.sort_complex(ct.poles(loop.closed_loop))
    jac = model.evaluate("jacobian", theta, params, k_i=3.0,
                         vary={"payload_mass": 0.3})
    eig = np.sort_complex(np.linalg.eigvals(jac))
    np.testing.assert_allclose(poles, eig, rtol=1e-9, atol=1e-9 * np.abs(eig).max())


def test_hand_solved_third_order_loop(model):
    # A hand-solved loop (python-control 0.10.2 gives the same): I=0.02, fv=0.1, S=1.5,
    # k f = 4 -> gm 1.875, pm 77.49 deg at 2.943 rad/s.
    # the closed form only sees (a2, a1, b0) = (fv/I, S/I, f/I)
    import casadi as ca

    from kitune.symbolic.closed_loop import loop_margins
    a2, a1, b0 = ca.SX.sym("a2"), ca.SX.sym("a1"), ca.SX.sym("b0")
    k = ca.SX.sym("k")
    out = loop_margins(a2, a1, b0, k)
    fn = ca.Function("m", [a2, a1, b0, k], [out["gain_margin"], out["phase_margin_deg"],
                                            out["crossover"]])
    gm, pm, wgc = (float(v) for v in fn(0.1 / 0.02, 1.5 / 0.02, 4.0 / 0.02, 1.0))
    assert gm == pytest.approx(1.875, rel=1e-12)
    assert pm == pytest.approx(77.49, abs=0.01)
    assert wgc == pytest.approx(2.943, abs=1e-3)


def test_delay_margin_is_pm_over_crossover(model, params):
    theta = np.deg2rad([30.0, 80.0, 130.0])
    s = margin_sweep(model, params, theta, 0.5)
    np.testing.assert_allclose(s.delay_margin, np.deg2rad(s.phase_margin_deg) / s.crossover,
                               rtol=1e-12)


def test_unstable_for_every_gain_is_flagged(model):
    # forearm horizontal at θ = 0 and a heavy link: gravity beats the muscles' stiffness
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    theta = np.deg2rad([5.0, 15.0, 30.0])
    s_eff = model.evaluate("stiffness_eff", theta, params)
    assert np.all(s_eff < 0)
    for method in ("closed-form", "python-control"):
        for k_i in (1e-4, 1.0, 1e3):
            s = margin_sweep(model, params, theta, k_i, method=method)
            assert s.unstable_for_all.all() and not s.stable.any()
            # the phase never crosses -180 deg there: both paths say GM = inf, as
            # python-control does, and the loop is unstable
            assert np.all(np.isinf(s.gain_margin)) and np.all(s.delay_margin == 0)
            assert np.all(np.isfinite(s.phase_margin_deg)) and np.all(s.decay_rate < 0)


def test_bad_gain_is_refused(model, params):
    with pytest.raises(PhysicalRangeError, match=r"k_i=-3 1/\(rad s\) must be positive"):
        margin_sweep(model, params, [0.5], -3.0)


def test_inertia_below_link_is_refused(model, params):
    with pytest.raises(PhysicalRangeError, match=r"below the link's own inertia"):
        margin_sweep(model, params, [0.5], 1.0, inertia=0.01)
