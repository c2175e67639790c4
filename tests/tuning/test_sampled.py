"""The sampled loop: its frequency response against a 40-digit mpmath evaluation of the same
sampled-data system (written without the δ-form), its margins against python-control where
python-control is well conditioned, and the continuous loop as the limit Ts -> 0."""

import math

import control as ct
import mpmath as mp
import numpy as np
import pytest

from kitune.symbolic import Controller, preset
from kitune.tuning.analysis import loop_margins_all, operating_loop
from kitune.tuning.sampled import SampledLoop, sampled_margins, sampled_polynomials


@pytest.fixture(scope="module")
def rig_loops(model):
    params = preset("bonnaud2015-rig")
    return {th: operating_loop(model, params, math.radians(th), 0.1255) for th in (30, 60, 100)}


def _mp_response(loop, w, dps=40):
    """L(e^{jωTs}) from Φ = e^{ATs} and the delayed-input integrals, in 40 digits."""
    with mp.workdps(dps):
        tau = mp.mpf(loop.valve_tau)
        if tau > 0:
            A = mp.matrix([[0, 1, 0], [-loop.a1, -loop.a2, loop.b0], [0, 0, -1 / tau]])
            B = mp.matrix([0, 0, 1 / tau])
        else:
            A = mp.matrix([[0, 1], [-loop.a1, -loop.a2]])
            B = mp.matrix([0, loop.b0])
        n = A.rows
        Ts = mp.mpf(loop.sample_time)
        steps = mp.mpf(loop.delay) / Ts
        d = int(mp.floor(steps + mp.mpf("1e-12")))
        f = steps - d
        if f < mp.mpf("1e-12"):
            f = mp.mpf(0)

        def block(h):     # (e^{Ah}, ∫_0^h e^{As} ds B)
            M = mp.zeros(n + 1, n + 1)
            for i in range(n):
                for j in range(n):
                    M[i, j] = A[i, j] * h
                M[i, n] = B[i] * h
            E = mp.expm(M)
            return E[:n, :n], E[:n, n]
        Phi, _ = block(Ts)
        E0, G0 = block((1 - f) * Ts)
        _, Gf = block(f * Ts)
        G1 = E0 * Gf
        z = mp.exp(1j * mp.mpf(w) * Ts)
        x = mp.lu_solve(z * mp.eye(n) - Phi, G0 + G1 / z)
        plant = x[0] * z ** (-d)
        k = mp.mpf(loop.k_i)
        ctrl = Ts * k / (z - 1) if loop.integrator == "euler" else Ts * k * (z + 1) / (2 * (z - 1))
        return complex(ctrl * plant)


@pytest.mark.parametrize("ts, delay, tau, integrator", [
    (1e-5, 0.0, 0.0, "euler"), (1e-3, 0.0025, 0.0, "euler"), (0.01, 0.02, 0.05, "euler"),
    (0.01, 0.013, 0.02, "tustin"), (0.05, 0.0, 0.0, "tustin")])
def test_frequency_response_matches_40_digits(rig_loops, ts, delay, tau, integrator):
    for op in rig_loops.values():
        loop = SampledLoop(op.a2, op.a1, op.b0, op.k_i, ts, delay, tau, integrator)
        w = np.array([1e-3, 0.3, 3.0, 20.0, 0.9 * math.pi / ts])
        ours = loop.frequency_response(w)
        exact = np.array([_mp_response(loop, x) for x in w])
        assert np.max(np.abs(ours / exact - 1)) < 1e-9


@pytest.mark.parametrize("ts, delay, tau", [(1e-5, 0.0, 0.0), (0.01, 0.02, 0.05),
                                            (0.02, 0.031, 0.1)])
def test_every_crossover_is_one_to_1e8(rig_loops, ts, delay, tau):
    for op in rig_loops.values():
        loop = SampledLoop(op.a2, op.a1, op.b0, op.k_i, ts, delay, tau)
        m = sampled_margins(loop)
        assert m.gain_crossovers_rad_s and m.phase_crossovers_rad_s
        for w in m.gain_crossovers_rad_s:
            assert abs(abs(_mp_response(loop, w)) - 1) < 1e-8
        for w in m.phase_crossovers_rad_s:
            L = _mp_response(loop, w)
            assert abs(L.imag) < 1e-8 * abs(L) and L.real < 0


@pytest.mark.parametrize("ts, delay, tau, integrator", [
    (0.01, 0.0, 0.0, "euler"), (0.01, 0.02, 0.05, "euler"), (0.05, 0.1, 0.0, "tustin")])
def test_margins_agree_with_python_control_where_it_is_well_conditioned(rig_loops, ts, delay,
                                                                         tau, integrator):
    for op in rig_loops.values():
        loop = SampledLoop(op.a2, op.a1, op.b0, op.k_i, ts, delay, tau, integrator)
        m = sampled_margins(loop)
        plant = ct.tf([op.b0], [1.0, op.a2, op.a1])
        if tau:
            plant = plant * ct.tf([1.0], [tau, 1.0])
        C = ct.c2d(ct.tf([op.k_i], [1.0, 0.0]), ts, "tustin") if integrator == "tustin" else \
            ct.tf([ts * op.k_i], [1.0, -1.0], ts)
        L = C * ct.c2d(plant, ts, "zoh") * ct.tf([1.0], [1.0] + [0.0] * round(delay / ts), ts)
        gm, pm, sm, *_ = ct.stability_margins(L, method="poly")
        assert m.gain_margin == pytest.approx(gm, rel=1e-9)
        assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)  # 'poly' loses digits in PM
        # sm = min |1 + L| on the unit circle against a 10^6-point brute force; python-control's
        # discrete sm is a local search, which can only find a larger value
        assert m.stability_margin <= sm * (1 + 1e-9)
        w = np.linspace(1e-5, math.pi / ts * (1 - 1e-9), 1_000_000)
        brute = np.min(np.abs(1 + loop.frequency_response(w)))
        assert brute * (1 - 1e-9) <= m.stability_margin * (1 + 1e-12) and \
            m.stability_margin == pytest.approx(brute, rel=1e-6)
        assert m.ms == pytest.approx(1 / m.stability_margin, rel=1e-15)
        rho = np.max(np.abs(ct.poles(ct.feedback(L, 1))))
        assert m.spectral_radius == pytest.approx(rho, rel=1e-10)


def test_at_gm_times_the_gain_the_spectral_radius_is_one(rig_loops):
    for op in rig_loops.values():
        loop = SampledLoop(op.a2, op.a1, op.b0, op.k_i, 0.02, 0.03, 0.05)
        m = sampled_margins(loop)
        assert loop.spectral_radius(m.gain_margin * op.k_i) == pytest.approx(1.0, abs=1e-9)
        assert loop.spectral_radius(0.99 * m.gain_margin * op.k_i) < 1
        assert loop.spectral_radius(1.01 * m.gain_margin * op.k_i) > 1


def test_the_continuous_loop_is_the_limit(rig_loops):
    for op in rig_loops.values():
        cont = loop_margins_all(op)
        m = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, op.k_i, 1e-6))
        assert m.gain_margin == pytest.approx(cont.gain_margin, rel=1e-4)
        assert m.phase_margin_deg == pytest.approx(cont.phase_margin_deg, abs=1e-3)
        assert m.stable and m.spectral_radius < 1


def test_a_gain_safe_continuous_is_unsafe_sampled(rig_loops):
    """At 60 deg on the rig, GM ≈ 40 continuous: 35 × k_I is stable there but not with a 0.2 s
    delay and a 0.1 s valve lag at Ts = 0.05 s."""
    op = rig_loops[60]
    k = 0.9 * loop_margins_all(op).gain_margin * op.k_i
    assert loop_margins_all(operating_loop_like(op, k)).stable
    loop = SampledLoop(op.a2, op.a1, op.b0, k, 0.05, 0.2, 0.1)
    m = sampled_margins(loop)
    assert not m.stable and m.gain_margin < 1 and m.spectral_radius > 1


def operating_loop_like(op, k):
    import dataclasses
    return dataclasses.replace(op, k_i=k, a0=k * op.b0)


def test_tune_finds_the_gain_that_sampling_makes_unsafe(model):
    """fig6 at Ts = 100 s: the continuous tuned gain is unstable sampled at the worst point
    (20 deg, the largest inertia); the sampled tuning's gain is stable there and everywhere on
    its grid, with GM >= 2 and PM >= 30 deg met."""
    from kitune.symbolic import apply_overrides
    from kitune.tuning.design import choose_integral_gain, tuning_domain
    from kitune.tuning.sampled import sampled_gain
    from kitune.tuning.design import Requirements
    params = preset("bonnaud2015-fig6")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    k_c = choose_integral_gain(model, params, domain, req, verify=False).k_i
    got = sampled_gain(model, params, domain, req, k_c, sample_time=100.0)
    assert got.k_i < 0.5 * k_c and got.stable and got.all_met
    assert got.min_gain_margin >= 2 * (1 - 1e-9) and got.min_phase_margin_deg >= 30 - 1e-4
    heavy = apply_overrides(params, {"dynamics.inertia": domain.y_hi})
    op = operating_loop(model, heavy, domain.theta_lo, k_c)
    continuous = SampledLoop(op.a2, op.a1, op.b0, k_c, 100.0)
    assert loop_margins_all(op).stable and continuous.spectral_radius() > 1
    assert SampledLoop(op.a2, op.a1, op.b0, got.k_i, 100.0).spectral_radius() < 1


def test_a_long_delay_keeps_the_phase_margin_everywhere(model):
    """With 0.3 s of delay the phase wraps near the rig's resonance and the PM is smallest at
    points other than where it started smallest: every grid point still meets it."""
    from kitune.tuning.design import tuning_domain
    from kitune.tuning.sampled import sampled_gain
    from kitune.tuning.design import Requirements
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    got = sampled_gain(model, params, domain, req, 0.1255, sample_time=0.01, delay=0.3,
                       valve_tau=0.05)
    assert got.all_met and got.min_phase_margin_deg >= 30 - 1e-6
    assert got.min_gain_margin >= 2 * (1 - 1e-9)


_CONTROLLERS = [Controller(0.01), Controller(1.0, 0.35, None, "tustin"),
                Controller(0.02, 0.03, 0.05), Controller(1e-4, 2e-4, 0.01, "tustin"),
                Controller(10.0, 5.0), Controller(0.01, 0.6)]


@pytest.mark.parametrize("name, k_i", [("bonnaud2015-fig6", 3.2e-4),
                                       ("bonnaud2015-rig", 0.12)])
@pytest.mark.parametrize("controller", _CONTROLLERS, ids=lambda c: c.describe())
def test_closed_form_poles_agree_with_the_state_matrix(model, name, k_i, controller):
    """The CasADi path (Taylor exponential, Faddeev–LeVerrier, δ-polynomials) against scipy's
    expm and the eigenvalues of the closed loop's state matrix: poles within 1e-6 in z, the
    frequency response to 1e-9."""
    params = preset(name)
    theta = np.radians([30.0, 60.0, 100.0])
    got = sampled_polynomials(model, params, theta, k_i, controller)
    w = np.array([1e-3, 0.1, 1.0, 10.0, 100.0])
    w = w[w < 0.9 * math.pi / controller.sample_time]
    for j, th in enumerate(theta):
        loop = SampledLoop.at(operating_loop(model, params, th, k_i), controller)
        eig = list(np.linalg.eigvals(loop.closed_loop_matrix()))
        for z in got.poles[j]:     # one to one: each pole takes its nearest eigenvalue
            i = int(np.argmin(np.abs(np.array(eig) - z)))
            assert abs(eig.pop(i) - z) < 1e-6
        # the state matrix has one more eigenvalue without a fractional delay: the unused
        # lag state's, at (or, rounded, next to) z = 0
        assert len(eig) == (0 if loop.split_delay()[1] > 0 else 1)
        assert all(abs(z) < 1e-6 for z in eig)
        np.testing.assert_allclose(got.frequency_response(w)[j],
                                   loop.frequency_response(w), rtol=1e-9)


def test_closed_form_tends_to_the_continuous_cubic(model):
    """As Ts -> 0 the δ-poles tend to the continuous closed loop's, by O(Ts)."""
    params = preset("bonnaud2015-rig")
    op = operating_loop(model, params, math.radians(60.0), 0.12)
    cont = np.sort_complex(np.roots([1.0, op.a2, op.a1, op.a0]))
    errors = []
    for ts in (1e-3, 1e-4, 1e-5):
        got = sampled_polynomials(model, params, [op.theta], 0.12, Controller(ts))
        delta = np.sort_complex((got.poles[0] - 1.0) / ts)
        errors.append(np.max(np.abs(delta - cont) / np.abs(cont)))
    assert errors[-1] < 1e-3
    assert errors[1] / errors[0] < 0.15 and errors[2] / errors[1] < 0.15   # first order


@pytest.mark.parametrize("ts, delay, tau, pm, dm", [(0.01, 0.0, 0.0, 30.0, 0.0),
                                                   (0.05, 0.2, 0.1, 30.0, 0.0),
                                                   (0.5, 0.0, 0.0, 30.0, 0.0),
                                                   (0.01, 0.02, 0.0, 0.0, 3.0),
                                                   (0.02, 0.03, 0.05, 45.0, 1.0)])
def test_the_crossover_bound_is_where_a_requirement_becomes_equality(rig_loops, ts, delay,
                                                                     tau, pm, dm):
    """sampled_margins (root-finding on the crossovers of k L, another route) finds both
    requirements met 1e-6 below the bound and one of them failing 1e-4 above it (at the bound
    a crossover either sits on PM = P or delay margin = S, or is born at a resonance peak
    where the phase is already too low); bisection on sampled_margins, on a grid fine enough
    to see a crossover pair just born (40 000 points), lands on the same gain to 2e-6."""
    from kitune.tuning.sampled import crossover_gain_bound
    for op in rig_loops.values():
        loop = SampledLoop(op.a2, op.a1, op.b0, 1.0, ts, delay, tau)
        k = crossover_gain_bound(loop, pm, dm)
        below = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, k * (1 - 1e-6), ts, delay,
                                            tau))
        assert below.phase_margin_deg >= pm and below.delay_margin_s >= dm
        above = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, k * (1 + 1e-4), ts, delay,
                                            tau))
        assert above.phase_margin_deg < pm or above.delay_margin_s < dm

        def ok(g, op=op):
            m = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, g, ts, delay, tau),
                                n_grid=40000)
            return m.phase_margin_deg >= pm and m.delay_margin_s >= dm
        lo, hi = 0.5 * k, 2 * k
        while hi - lo > 1e-7 * k:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        assert lo == pytest.approx(k, rel=2e-6)


@pytest.mark.parametrize("settings, pm, dm", [
    ({"sample_time": 0.01, "delay": 0.0, "valve_tau": 0.0, "integrator": "euler"}, 30.0, 0.0),
    ({"sample_time": 0.05, "delay": 0.2, "valve_tau": 0.1, "integrator": "euler"}, 30.0, 0.0),
    ({"sample_time": 0.02, "delay": 0.03, "valve_tau": 0.05, "integrator": "tustin"}, 45.0,
     1.0)])
def test_the_grid_crossover_bounds_are_the_pointwise_ones(model, settings, pm, dm):
    """The crossover bounds of 40 points at once, from the CasADi closed form's δ
    polynomials (grid_crossover_bounds), against crossover_gain_bound point by point (the
    loop's frequency response through scipy's matrix exponential): within 1e-9."""
    from kitune.tuning.sampled import crossover_gain_bound, grid_crossover_bounds, \
        grid_polynomials
    params, k = preset("bonnaud2015-rig"), 0.1
    theta = np.radians(np.linspace(5.0, 115.0, 40))
    polys, omega_min, (a2, a1, b0) = grid_polynomials(model, params, theta, k, settings)
    got = grid_crossover_bounds(polys, k, settings["sample_time"], omega_min, pm, dm)
    want = [crossover_gain_bound(SampledLoop(a2[i], a1[i], b0[i], k, **settings), pm, dm)
            for i in range(theta.size)]
    np.testing.assert_allclose(got, want, rtol=1e-9)


@pytest.mark.parametrize("name, settings", [
    ("bonnaud2015-rig", {"sample_time": 0.01, "delay": 0.01, "valve_tau": 0.02}),
    ("bonnaud2015-rig", {"sample_time": 0.05, "delay": 0.3, "valve_tau": 0.05}),
    ("bonnaud2015-rig", {"sample_time": 0.05, "delay": 0.1, "integrator": "tustin"}),
    ("bonnaud2015-fig6", {"sample_time": 100.0})])
def test_the_sampled_gain_holds_on_an_independent_grid_and_is_the_largest(model, name,
                                                                          settings):
    """The densely verified sampled gain meets GM >= 2 and PM >= 30 deg at every point of a
    481 x 17 grid (other points than the 1001 x 10 of its verification), the 20 tightest
    recomputed one by one by sampled_margins (scipy's expm and root-finding); 1e-4 above it,
    a point of that grid fails: it is within 1e-4 of the largest gain that meets them."""
    from kitune.tuning.design import Requirements, choose_integral_gain, tuning_domain
    from kitune.tuning.sampled import sampled_gain, verify_sampled_gain
    params = preset(name)
    domain, req = tuning_domain(params), Requirements.from_params(params)
    k_c = choose_integral_gain(model, params, domain, req, verify=False).k_i
    got = sampled_gain(model, params, domain, req, k_c, verify=True, **settings)
    v = got.verified
    assert got.all_met and v.all_met and v.grid_points >= 10_000
    assert v.max_gain_margin_difference < 1e-9 and v.max_phase_margin_difference_deg < 1e-6
    check, m = verify_sampled_gain(model, params, domain, req, got.k_i, grid=(481, 17),
                                   n_cross_check=20, **settings)
    assert check.all_met and check.grid_points == 481 * 17
    assert np.all(m["spectral_radius"] < 1)
    assert m["gain_margin"].min() >= 2 * (1 - 1e-9)
    assert m["phase_margin_deg"].min() >= 30 - 1e-6
    assert check.max_gain_margin_difference < 1e-9
    assert check.max_phase_margin_difference_deg < 1e-6
    above, _ = verify_sampled_gain(model, params, domain, req, got.k_i * (1 + 1e-4),
                                   grid=(481, 17), n_cross_check=2, **settings)
    assert not above.all_met


def test_where_the_dense_grid_lowers_the_gain_it_names_what_binds(model):
    """The rig at Ts = 0.3 s: on the 25 x 3 tuning grid the phase margin binds (a crossover
    pair with PM < 30 deg is born at a resonance just above its gain), the dense grid then
    lowers the gain to its own GM bound: the binding requirement and the point reported are
    the dense grid's, where sampled_margins gives GM = 2."""
    from kitune.tuning.design import Requirements, choose_integral_gain, tuning_domain
    from kitune.tuning.sampled import sampled_gain
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    k_c = choose_integral_gain(model, params, domain, req, verify=False).k_i
    coarse = sampled_gain(model, params, domain, req, k_c, sample_time=0.3)
    got = sampled_gain(model, params, domain, req, k_c, sample_time=0.3, verify=True)
    assert coarse.binding == "phase_margin" and got.k_i < coarse.k_i
    assert got.binding == "gain_margin" and got.verified.all_met
    op = operating_loop(model, params, math.radians(got.worst_theta_deg), got.k_i,
                        inertia=got.worst_load)
    at = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, got.k_i, 0.3))
    assert at.gain_margin == pytest.approx(2.0, rel=1e-9)


def test_the_dense_scan_does_not_depend_on_its_passes(model):
    """The grid is scanned a few hundred rows at a time, in passes of equal size: the brackets
    are the same, bit for bit, whatever the rows a pass (2, 7 and all 30 at once: 7 makes
    passes of six), and no rows give empty margins. (A pass of one row would be a
    matrix-vector product, rounded differently: equal passes make one only for one row.)"""
    from kitune.tuning.design import tuning_domain
    from kitune.tuning.sampled._dense import _scan, dense_sampled_margins, grid_polynomials
    from kitune.tuning.sampled._loop import _grid
    params = preset("bonnaud2015-rig")
    settings = {"sample_time": 0.02, "delay": 0.05, "valve_tau": 0.03, "integrator": "euler"}
    theta, loads, key = _grid(tuning_domain(params), 15, 2)
    polys, omega_min, _ = grid_polynomials(model, params, theta, 0.11, settings,
                                           **{key: loads})
    num, den, stages = polys
    w = np.geomspace(omega_min, math.pi / 0.02 * (1 - 1e-9), 300)
    scans = [_scan(num, den, w, 0.02, rows_per_pass=n, stages=stages)
             for n in (2, 7, num.shape[0])]
    flat = [np.concatenate([np.ravel(a) for part in scan for a in
                            (part if isinstance(part, tuple) else (part,))]) for scan in scans]
    assert flat[0].size > 3 * num.shape[0]   # every row has crossings of both kinds
    assert all(np.array_equal(f, flat[0]) for f in flat[1:])
    empty = dense_sampled_margins((num[:0], den[:0], stages), 0.02, omega_min)
    assert all(v.shape == (0,) for v in empty.values())


@pytest.mark.parametrize("delay", [0.35, 0.6, 1.0])
def test_a_long_delay_line_has_the_state_matrix_spectral_radius(model, delay):
    """35 to 100 samples of delay (the rig at Ts = 10 ms): at every point of a 6 x 2 grid the
    dense margins' spectral radius is that of the closed loop's state matrix (scipy's expm, in
    z) to 1e-12, stable there, and GM, PM and the delay margin are sampled_margins'. (The
    companion of the expanded characteristic polynomial put it at 1.06 to 4.2: the D-fold
    roots of (1 + Ts delta)^D at z = 0, scattered by the expansion's rounding.)"""
    from kitune.tuning.design import Requirements, tuning_domain
    from kitune.tuning.sampled import verify_sampled_gain
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    settings = {"sample_time": 0.01, "delay": delay}
    _, m = verify_sampled_gain(model, params, domain, req, 0.12, grid=(6, 2),
                               n_cross_check=2, **settings)
    for i in range(m["theta"].size):
        op = operating_loop(model, params, m["theta"][i], 0.12, inertia=m["load"][i])
        exact = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, 0.12, **settings))
        assert exact.spectral_radius < 1
        assert m["spectral_radius"][i] == pytest.approx(exact.spectral_radius, rel=1e-12)
        assert m["gain_margin"][i] == pytest.approx(exact.gain_margin, rel=1e-9)
        assert m["phase_margin_deg"][i] == pytest.approx(min(exact.phase_margins_deg), abs=1e-7)
        assert m["delay_margin_s"][i] == pytest.approx(exact.delay_margin_s, rel=1e-7)


def test_a_gain_the_dense_grid_fails_is_refused_with_that_grids_minima(model, monkeypatch):
    """Where the dense verification still fails after lowering the gain, tune_loop refuses
    it, naming the dense grid's minima (not the tuning grid's, which were met) and its
    instability (a verification made to fail: none of the presets' loops gets there)."""
    import dataclasses

    from kitune.symbolic import InfeasibleError
    from kitune.tuning import sampled
    from kitune.tuning.design import tune_loop, tuning_domain
    params = preset("bonnaud2015-rig")
    real = sampled.sampled_gain

    def failing(*args, **kwargs):
        got = real(*args, **kwargs)
        v = dataclasses.replace(got.verified, min_gain_margin=1.5, max_spectral_radius=1.2,
                                all_met=False)
        return dataclasses.replace(got, all_met=False, verified=v)
    monkeypatch.setattr(sampled, "sampled_gain", failing)
    with pytest.raises(InfeasibleError) as err:
        tune_loop(model, params, tuning_domain, controller=Controller(0.01), certify=False,
                  verify=False)
    assert "on the 10010-point grid" in str(err.value)
    assert "min GM 1.5, min PM " in str(err.value) and "unstable at some point" in str(err.value)


def test_the_dense_margins_match_sampled_margins_point_by_point(model):
    """The vectorised dense margins against sampled_margins at 60 points of the rig with
    delay and valve lag, every point (not only the tightest)."""
    from kitune.tuning.design import Requirements, tuning_domain
    from kitune.tuning.sampled import verify_sampled_gain
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    settings = {"sample_time": 0.02, "delay": 0.05, "valve_tau": 0.03}
    _, m = verify_sampled_gain(model, params, domain, req, 0.11, grid=(20, 3),
                               n_cross_check=2, **settings)
    for i in range(m["theta"].size):
        op = operating_loop(model, params, m["theta"][i], 0.11, inertia=m["load"][i])
        exact = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, 0.11, **settings))
        assert m["gain_margin"][i] == pytest.approx(exact.gain_margin, rel=1e-9)
        assert m["phase_margin_deg"][i] == pytest.approx(min(exact.phase_margins_deg), abs=1e-7)
        assert m["delay_margin_s"][i] == pytest.approx(exact.delay_margin_s, rel=1e-7)
        assert m["spectral_radius"][i] == pytest.approx(exact.spectral_radius, rel=1e-9)
