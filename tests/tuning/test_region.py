"""The certified region of attraction: trajectories from inside converge (kitune's cvodes and
scipy's LSODA), dV/dt < 0 on samples of the set, the level is below any sampled failure."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kitune.symbolic import preset
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.certify import boundary_trajectories, region_of_attraction
from kitune.tuning.design import Requirements
from kitune.tuning.simulate import Reference, simulate_closed_loop, simulate_from_state

CASES = {"bonnaud2015-fig6": 80.0, "bonnaud2015-rig": 60.0}


@pytest.fixture(scope="module", params=list(CASES))
def case(request, model):
    params = preset(request.param)
    k = choose_integral_gain(model, params, tuning_domain(params),
                             Requirements.from_params(params), verify=False).k_i
    region = region_of_attraction(model, params, k, math.radians(CASES[request.param]),
                                  q_weights=(1.0, 1.0, 1.0))
    return params, k, region


def _inside(region, rng, n, shrink=0.98):
    """States uniformly in direction, spread in radius, inside {V <= shrink · level}."""
    L = np.linalg.cholesky(region.P)
    d = rng.normal(size=(3, n))
    d /= np.linalg.norm(d, axis=0)
    r = math.sqrt(region.level * shrink) * rng.uniform(0.05, 1.0, n) ** (1 / 3)
    return np.asarray(region.x_eq)[:, None] + np.linalg.solve(L.T, d * r)


def _rhs(model, params, k, theta_d):
    p = params.vector()
    f = model.functions["rhs"]
    return lambda t, x: np.asarray(f(x, theta_d, k, p, 0.0)).ravel()


def _jac(model, params, k, theta_d):
    """∂F/∂x for scipy's stiff integrator (the fast mode is ~10⁶ times the slow one)."""
    import casadi as ca
    x = ca.SX.sym("x", 3)
    J = ca.Function("J", [x], [ca.jacobian(model.functions["rhs"](x, theta_d, k,
                                                                   params.vector(), 0.0), x)])
    return lambda t, xv: np.asarray(J(xv))


def test_level_is_positive_and_inside_the_caps(case):
    _, _, region = case
    assert 0 < region.level <= region.level_cap
    assert region.max_step_deg > 0.1
    assert region.level <= region.sampled_level


def test_dv_dt_is_negative_on_samples_of_the_set(case, model):
    """Pointwise, in floats, at 4000 states of the set (outside the equilibrium's ball)."""
    params, k, region = case
    rhs = _rhs(model, params, k, region.theta_d)
    x = _inside(region, np.random.default_rng(1), 4000, shrink=1.0)
    for xi in x.T:
        d = xi - np.asarray(region.x_eq)
        assert 2 * d @ region.P @ rhs(0, xi) < 0


def test_trajectories_from_inside_converge(case, model):
    """kitune's simulator and scipy's LSODA (ODEPACK: stiff, and independent of CasADi's
    SUNDIALS; Radau gives the same to 1e-8 in 6-14 times as long) agree that starts inside the
    set converge, with V decreasing all the way."""
    params, k, region = case
    A = np.asarray(model.functions["jacobian"](region.theta_d, k, params.vector()))
    slowest = -np.max(np.linalg.eigvals(A).real)
    t = np.linspace(0, 15 / slowest, 400)
    rhs = _rhs(model, params, k, region.theta_d)
    for x0 in _inside(region, np.random.default_rng(2), 4).T:
        ours = simulate_from_state(model, params, k, region.theta_d, x0, t)
        sol = solve_ivp(rhs, (0, t[-1]), x0, method="LSODA", t_eval=t, rtol=1e-9, atol=1e-12,
                        jac=_jac(model, params, k, region.theta_d))
        for X in (ours, sol.y):
            V = region.value(X)
            assert V[-1] < 1e-6 * region.level
            assert np.all(np.diff(V) <= 1e-9 * region.level)
        assert np.max(np.abs(ours[0] - sol.y[0])) < 1e-5


def test_boundary_runs_converge_and_the_figure_draws_them(case, model, tmp_path):
    params, k, region = case
    runs = boundary_trajectories(model, params, region, n=6)
    assert all(r["converged"] for r in runs)
    from kitune.reports.figures import plot_region
    ax = plot_region(region, runs)
    path = tmp_path / "region.png"
    ax.figure.savefig(path)
    assert path.stat().st_size > 10_000
    # the drawn edge is the level set: V = c on it
    edge = region.boundary(50, shrink=1.0)
    assert np.allclose(region.value(edge), region.level, rtol=1e-9)


def test_certified_steps_converge_from_rest(case, model):
    """The certified step's rest starts are in the set, and the simulated step converges."""
    params, k, region = case
    for sign, step in ((1, region.start_above_deg), (-1, region.start_below_deg)):
        theta0 = region.theta_d + sign * math.radians(step) * 0.999
        u0 = float(model.evaluate("u_eq_gravity", theta0, params))
        assert region.value([theta0, 0.0, u0]) <= region.level
        A = np.asarray(model.functions["jacobian"](region.theta_d, k, params.vector()))
        run = simulate_closed_loop(model, params, k, Reference("step", target=region.theta_d),
                                   duration=12 / -np.max(np.linalg.eigvals(A).real),
                                   output_rate=1.0 / 10, theta0=theta0)
        assert abs(run.theta[-1] - region.theta_d) < 1e-3 * abs(theta0 - region.theta_d)


def test_the_level_is_below_where_trajectories_first_fail(case, model):
    """Along rays from x_d, the first start whose trajectory does not converge (or whose V
    grows at first) lies at or beyond the certified level."""
    params, k, region = case
    rhs = _rhs(model, params, k, region.theta_d)
    L = np.linalg.cholesky(region.P)
    rng = np.random.default_rng(3)
    for d in rng.normal(size=(12, 3)):
        d /= np.linalg.norm(d)
        for scale in np.sqrt(region.level_cap) * np.geomspace(0.01, 1.0, 25):
            x0 = np.asarray(region.x_eq) + np.linalg.solve(L.T, d * scale)
            v0 = region.value(x0)
            if 2 * (x0 - region.x_eq) @ region.P @ rhs(0, x0) >= 0:
                assert v0 >= region.level
                break


def test_the_level_is_below_the_first_start_that_fails_to_converge(case, model):
    """Along rays from x_d out to three times the capped level, the first start from which
    the simulated loop (saturation and anti-windup on) does not settle has V >= the level."""
    params, k, region = case
    A = np.asarray(model.functions["jacobian"](region.theta_d, k, params.vector()))
    t = np.linspace(0, 15 / -np.max(np.linalg.eigvals(A).real), 200)
    L = np.linalg.cholesky(region.P)
    for d in np.random.default_rng(4).normal(size=(6, 3)):
        d /= np.linalg.norm(d)
        for scale in np.sqrt(3 * region.level_cap) * np.geomspace(0.05, 1.0, 10):
            x0 = np.asarray(region.x_eq) + np.linalg.solve(L.T, d * scale)
            if not 0 < x0[0] < math.pi:
                break
            try:
                x = simulate_from_state(model, params, k, region.theta_d, x0, t)
                settled = abs(x[0, -1] - region.theta_d) < 1e-3
            except RuntimeError:       # the integrator gave up: not converging either
                settled = False
            if not settled:
                assert region.value(x0) >= region.level
                break


def test_the_lyapunov_matrix_is_bartels_stewarts_and_the_kronecker_solve_agrees(case, model):
    """P of Aᵀ P + P A = -Q at the case's equilibrium: scipy's Schur method's P bit for bit
    (the branch and bound's level moves with P's last digits), and the Kronecker solve kept
    for the matrices it fails on gives the same P to 1e-9."""
    from scipy.linalg import solve_continuous_lyapunov

    from kitune.tuning.certify._region import _kronecker_lyapunov, _lyapunov
    params, k, region = case
    A = np.asarray(model.functions["jacobian"](region.theta_d, k, params.vector()), dtype=float)
    Q = np.diag([1.0, 2.0, 3.0])
    expected = solve_continuous_lyapunov(A.T, -Q)
    assert np.array_equal(_lyapunov(A, Q), (expected + expected.T) / 2)
    assert _kronecker_lyapunov(A, Q) == pytest.approx(expected, rel=1e-9,
                                                      abs=1e-12 * np.abs(expected).max())


def test_the_lyapunov_matrix_of_a_slow_lightly_damped_pair_is_positive_definite():
    """A joint hypothesis drew (stiffness 7e-5 N m/rad, viscous decay 70 1/s, k_I 9.4e-12):
    its slow poles -5e-7 ± 1.8e-6j make LAPACK's Sylvester step perturb the Schur form (a
    RuntimeWarning) and scipy's P indefinite, residual 117; the P kitune uses is positive
    definite, its residual 3e-11 against |P| |A| = 1.4e18."""
    from scipy.linalg import solve_continuous_lyapunov

    from kitune.tuning.certify._region import _lyapunov
    A = np.array([[0.0, 1.0, 0.0],
                  [-6.943880403100182e-05, -69.96109982041425, 25.374457788262603],
                  [-9.399548475067853e-12, 0.0, 0.0]])
    Q = np.diag([1.0, 14401.169691136065, 1.0])
    with pytest.warns(RuntimeWarning, match="eigenvalue pair whose sum"):
        solve_continuous_lyapunov(A.T, -Q)
    P = _lyapunov(A, Q)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    np.linalg.cholesky(P)
    residual = A.T @ P + P @ A + Q
    assert np.abs(residual).max() <= 1e-24 * np.abs(P).max() * np.abs(A).max()
