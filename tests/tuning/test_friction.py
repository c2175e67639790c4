"""Dry friction (docs/model.md, "Dry friction"): the stick-slip simulator against an event-driven
integration typed again here, the stick conditions, and zero friction as no friction."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kitune.symbolic import apply_overrides, preset
from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop, \
    stick_slip_callables

from .test_simulate import LIGHT, NO_LIMITS, _reference_rhs

FRICTION = ["dynamics.coulomb=0.05", "dynamics.stiction=0.12", "dynamics.stribeck_speed=0.02",
            "biceps.dry_friction=2", "triceps.dry_friction=1"]


def _retyped_stick_slip(params, k_i, target, x0, t_end, t_eval):
    """Karnopp's model with a Stribeck curve typed again in numpy over the retyped loop, and
    integrated with DOP853's events: an independent route (another integrator, other code)."""
    smooth = _reference_rhs(params, k_i, target)
    g_, bi, tr, dy = params.geometry, params.biceps, params.triceps, params.dynamics
    ratio, speed = dy.stiction / dy.coulomb, dy.stribeck_speed

    def levels(th, u):
        d = g_.a * g_.b * math.sin(th) / math.sqrt(g_.a**2 + g_.b**2
                                                   + 2 * g_.a * g_.b * math.cos(th))
        tau_c = dy.coulomb + abs(d) * bi.dry_friction * u + g_.r * tr.dry_friction * (1 - u)
        return tau_c, ratio * tau_c

    def applied(t, y):  # the torque without dry friction: I times the smooth acceleration
        return smooth(t, y)[1] * dy.inertia

    def rhs(t, y, mode):
        th, om, u = y
        if mode == 0:
            return [0.0, 0.0, k_i * (target - th)]
        tau_c, tau_s = levels(th, u)
        level = tau_c + (tau_s - tau_c) * math.exp(-(om / speed)**2)
        return [om, (applied(t, y) - mode * level) / dy.inertia, k_i * (target - th)]

    def mode_at_rest(t, y):
        tau_a, tau_s = applied(t, y), levels(y[0], y[2])[1]
        return 0 if abs(tau_a) <= tau_s * (1 + 1e-10) else int(np.sign(tau_a))

    t, y, mode = 0.0, np.array(x0, float), None
    mode = mode_at_rest(t, y)
    pieces, stuck = [], []
    while t < t_end:
        if mode == 0:
            ev = [lambda s, v: applied(s, v) - levels(v[0], v[2])[1] * (1 + 1e-10),
                  lambda s, v: applied(s, v) + levels(v[0], v[2])[1] * (1 + 1e-10)]
            for e, d in zip(ev, (1, -1)):
                e.terminal, e.direction = True, d
        else:
            ev = [lambda s, v: v[1]]
            ev[0].terminal, ev[0].direction = True, -mode
        sol = solve_ivp(lambda s, v, m=mode: rhs(s, v, m), (t, t_end), y, method="DOP853",
                        rtol=1e-11, atol=1e-13, events=ev, dense_output=True)
        pieces.append((t, sol.t[-1], sol.sol))
        if mode == 0:
            stuck.append((t, sol.t[-1]))
        t, y = sol.t[-1], sol.y[:, -1].copy()
        if sol.status == 1:
            y[1] = 0.0
            mode = (1 if sol.t_events[0].size else -1) if mode == 0 else mode_at_rest(t, y)
    theta = np.empty(len(t_eval))
    for i, s in enumerate(t_eval):
        t0, t1, dense = next(p for p in pieces if p[0] <= s <= p[1])
        theta[i] = dense(s)[0]
    return theta, np.array(stuck)


@pytest.mark.parametrize("k_i", [0.15, 0.6])
def test_stick_slip_matches_an_event_driven_integration_typed_again(model, k_i):
    """θ(t) within 1e-6 rad and the same stuck intervals to 1e-6 s (measured: 1.8e-8 rad and
    8.5e-8 s); k_I 0.6 hunts (29 break-aways in 20 s), 0.15 breaks away 8 times."""
    params = apply_overrides(preset(), LIGHT + FRICTION)
    target, th0 = math.radians(60), math.radians(45)
    run = simulate_closed_loop(model, params, k_i, Reference("step", target=target),
                               duration=20, output_rate=100, theta0=th0, settings=NO_LIMITS)
    theta, stuck = _retyped_stick_slip(params, k_i, target, [th0, 0.0, run.u[0]], 20.0, run.t)
    assert np.max(np.abs(run.theta - theta)) < 1e-6
    mine = run.stick_slip.stuck_intervals()
    assert mine.shape == stuck.shape and mine.shape[0] >= 3
    assert np.max(np.abs(mine - stuck)) < 1e-6
    assert run.metrics.stick_slip_cycles == len(run.stick_slip.breakaways) >= 3


def test_stuck_means_at_rest_inside_the_stiction_band(model):
    """While stuck ω = 0 exactly and |τ_a| <= τ_S; at every break-away |τ_a| = τ_S (1e-9)."""
    params = apply_overrides(preset(), LIGHT + FRICTION)
    target = math.radians(60)
    run = simulate_closed_loop(model, params, 0.6, Reference("step", target=target),
                               duration=15, output_rate=200, theta0=math.radians(45))
    k_i = 0.6
    P = np.r_[params.vector(), k_i, *Reference("step", target=target).vector(), 1.0, 1.0, 0.0]
    _, torques = stick_slip_callables(model, P)
    stuck = run.stick_slip.stuck_intervals()
    inside = np.zeros(run.t.size, bool)
    for a, b in stuck:
        inside |= (run.t > a) & (run.t < b)
    assert inside.sum() > 100
    assert np.all(run.omega[inside] == 0.0)
    states = run.stick_slip.states(run.t[inside])
    for t, y in zip(run.t[inside], states.T):
        tau_a, tau_s = torques(t, y)
        assert abs(tau_a) <= tau_s * (1 + 1e-9)
    assert len(run.stick_slip.breakaways) >= 5
    for _t, direction, tau_a, tau_s in run.stick_slip.breakaways:
        assert tau_a == pytest.approx(direction * tau_s, rel=1e-9)


@pytest.mark.parametrize("method", ["LSODA", "BDF", "DOP853"])
def test_a_phase_is_solve_ivps_step_for_step(model, method):
    """The phases' own loop over scipy's solvers (``_solve``) against ``solve_ivp`` with the
    same events and dense output: a stuck phase ended by the break-away (two events), the slip
    after it ended by ω = 0, and a stretch with no event: the steps, states, event times,
    status and dense output equal, bit for bit (BDF's Newton systems solved through LAPACK's
    getrf/getrs directly, as scipy's lu_factor/lu_solve solve them)."""
    from kitune.tuning.simulate._stickslip import FORWARD, STUCK, _events, _solve
    params = apply_overrides(preset(), LIGHT + FRICTION)
    k_i, target, th0 = 0.6, math.radians(60), math.radians(45)
    P = np.r_[params.vector(), k_i, *Reference("step", target=target).vector(), 1.0, 1.0, 0.0]
    rhs, torques = stick_slip_callables(model, P)
    u0 = float(model.evaluate("u_eq_gravity", th0, params))
    y, t, ended = np.array([th0, 0.0, u0]), 0.0, []
    for mode, t_end in ((STUCK, 20.0), (FORWARD, 20.0), (FORWARD, None)):
        events = _events(torques, mode)
        fun = lambda s, v, m=mode: rhs(s, v, m)  # noqa: E731
        span = (t, t + 1e-3 if t_end is None else t_end)
        mine = _solve(fun, span, y, method, events if t_end else [], {"rtol": 1e-8,
                                                                      "atol": 1e-10})
        ref = solve_ivp(fun, span, y, method=method, events=(events if t_end else None),
                        dense_output=True, rtol=1e-8, atol=1e-10)
        assert mine.status == ref.status
        assert np.array_equal(mine.t, ref.t) and np.array_equal(mine.y, ref.y)
        grid = np.linspace(*mine.t[[0, -1]], 97)
        assert np.array_equal(mine.sol(grid), ref.sol(grid))
        if t_end:
            assert all(np.array_equal(a, b) for a, b in zip(mine.t_events, ref.t_events))
        ended.append((mine.status, mine.t.size))
        t, y = float(mine.t[-1]), mine.y[:, -1].copy()
        y[1] = 0.0 if mode == FORWARD and t_end else y[1]
    # the break-away, the stop, the stretch's end; the slip over many steps
    assert [status for status, _ in ended] == [1, 1, 0] and ended[1][1] > 10


@pytest.mark.parametrize("plant", [False, True])
def test_the_compiled_stick_slip_calls_are_casadis_bit_for_bit(model, plant):
    """The right-hand side and torques called through ctypes (``kernels.NativeFunction``)
    against CasADi's own call, the one used without gcc: equal bit for bit in every mode, at
    random states, and for the plant under held inputs set in turn (a held input stays until
    it is set again)."""
    from kitune.symbolic import build_actuator_model
    from kitune.symbolic.kernels import compiler_available
    if not compiler_available():
        pytest.skip("no gcc on the PATH: there is no compiled call to compare")
    interpreted = build_actuator_model.__wrapped__()   # a model of its own, never compiled
    interpreted.memo(("sim_stick_slip_native", plant), lambda: False)
    params = apply_overrides(preset("bonnaud2015-rig"), FRICTION)
    P = np.r_[params.vector(), 0.3, *Reference("step", target=1.0).vector(), 1.0, 1.0, 0.0]
    fast = stick_slip_callables(model, P, plant=plant)
    slow = stick_slip_callables(interpreted, P, plant=plant)
    rng = np.random.default_rng(7)
    for v, tau in ((0.3, 0.02), (0.7, 0.0), (None, None)):
        if plant and v is not None:
            fast[2](v, tau)
            slow[2](v, tau)
        for _ in range(20):
            t, y = rng.uniform(0, 5), rng.uniform([0.4, -2, 0.0], [2.4, 2, 1.0])
            for mode in (1, -1, 0, 2):
                a, b = fast[0](t, y, mode), slow[0](t, y, mode)
                assert a.dtype == b.dtype == float and np.array_equal(a, b), (t, y, mode)
            assert fast[1](t, y) == slow[1](t, y)
            assert all(type(x) is float for x in fast[1](t, y))
    # a result is the caller's: the next call does not change it
    first = fast[0](1.0, np.array([1.0, 0.5, 0.5]), 1)
    kept = first.copy()
    fast[0](2.0, np.array([1.5, -0.5, 0.2]), -1)
    assert np.array_equal(first, kept)


def test_zero_friction_is_no_friction(model):
    """Friction levels written as zero take the frictionless path: the same run, bit for bit."""
    params = preset("bonnaud2015-fig4")
    zero = apply_overrides(params, ["dynamics.coulomb=0", "biceps.dry_friction=0"])
    runs = [simulate_closed_loop(model, p, 0.05, Reference("step", target=math.radians(60)),
                                 duration=5, output_rate=100, theta0=math.radians(30))
            for p in (params, zero)]
    assert runs[1].stick_slip is None and runs[1].metrics.stick_slip_cycles is None
    assert np.array_equal(runs[0].theta, runs[1].theta)
    assert runs[0].metrics == runs[1].metrics


@pytest.mark.parametrize("settings", [{}, {"antiwindup": False}])
def test_friction_runs_every_scenario(model, settings):
    from kitune.tuning.simulate import SCENARIOS, run_scenario
    params = apply_overrides(preset(), LIGHT + FRICTION)
    for scenario in SCENARIOS:
        res = run_scenario(model, params, scenario, 0.3, duration=8.0,
                           settings=SimulationSettings(**settings))
        for run in res.runs:
            assert run.metrics.stick_time_s > 0 and run.metrics.error_band_deg >= 0
        assert any("stick-slip" in n for n in res.notes)


def test_a_predicted_limit_cycle_is_the_one_a_long_run_settles_into(model):
    """The fixed point of the return map against a 40 s step run: amplitude and period within
    1 %; the describing function, which ignores sticking, predicts no cycle at all."""
    from kitune.tuning.hunting import hunting_point
    params = apply_overrides(preset(), LIGHT + FRICTION)
    target = math.radians(60)
    point = hunting_point(model, params, 0.6, target)
    assert point.hunts and point.linear_stable
    run = simulate_closed_loop(model, params, 0.6, Reference("step", target=target),
                               duration=40, output_rate=2000, theta0=math.radians(50))
    forward = [b[0] for b in run.stick_slip.breakaways if b[1] > 0]
    period = np.mean(np.diff(forward[-4:]))
    last = run.t >= forward[-3]
    amplitude = np.rad2deg(np.ptp(run.theta[last])) / 2
    assert point.period_s == pytest.approx(period, rel=1e-2)
    assert point.amplitude_deg == pytest.approx(amplitude, rel=1e-2)
    assert not point.describing_function.predicts_cycle


def test_a_gain_predicted_not_to_hunt_settles_inside_its_band(model):
    """k_I = 0.005 at 60 deg: no cycle; a run twice the horizon ends inside the band."""
    from kitune.tuning.hunting import hunting_point
    params = apply_overrides(preset(), LIGHT + FRICTION)
    target = math.radians(60)
    point = hunting_point(model, params, 0.005, target)
    assert point.linear_stable and not point.hunts and point.cycles == ()
    run = simulate_closed_loop(model, params, 0.005, Reference("step", target=target),
                               duration=2 * point.horizon_s, output_rate=50,
                               theta0=target - math.radians(point.step_deg))
    assert 0 < run.metrics.error_band_deg <= point.error_band_deg + 1e-9


def test_a_heavily_damped_joint_creeps_onto_its_target_and_does_not_hunt(model):
    """The paper's fig6 joint with Coulomb friction at its tuned gain, 50 deg: every slip
    creeps onto the target for an hour (the slow pole near 0.002 1/s), where LSODA stalls in
    its non-stiff mode (1.3 million evaluations for one slip) and BDF takes the run over. The
    map's next stick from 40 deg is the target within 1e-9 deg either way; no cycle; a run
    of the simulator half again as long as the horizon ends inside the reported band."""
    from kitune.tuning.hunting import hunting_point
    from kitune.tuning.simulate import integrate_stick_slip, simulation_flags
    params = apply_overrides(preset("bonnaud2015-fig6"), ["dynamics.coulomb=0.05"])
    k_i, target = 0.000326, math.radians(50)
    P = np.r_[params.vector(), simulation_flags(k_i, Reference("step", target=target),
                                                SimulationSettings()), 0.0]
    rhs, torques = stick_slip_callables(model, P)
    start = np.array([math.radians(40), 0.0, 0.0])
    lo, hi = (torques(0.0, np.r_[start[:2], u])[0] for u in (0.2, 0.6))
    start[2] = 0.2 - lo * 0.4 / (hi - lo)   # at rest with no applied torque
    sticks = []
    for method in ("LSODA", "BDF"):
        traj = integrate_stick_slip(rhs, torques, start, [(0.0, 1e7, False)], sticks=1,
                                    rtol=1e-10, atol=1e-12, method=method)
        assert traj.method == "BDF" and traj.pieces[-1][1] > 3000
        sticks.append(math.degrees(traj.state[0]))
    assert sticks == pytest.approx([50.0, 50.0], abs=1e-9)
    point = hunting_point(model, params, k_i, target)
    assert point.linear_stable and not point.hunts and point.cycles == ()
    assert point.undecided == 0
    run = simulate_closed_loop(model, params, k_i, Reference("step", target=target),
                               duration=1.5 * point.horizon_s, output_rate=1,
                               theta0=target - math.radians(point.step_deg))
    assert 0 < run.metrics.error_band_deg <= point.error_band_deg + 1e-9


def test_the_hunting_free_gain_does_not_hunt_and_the_next_gain_up_does(model):
    """From k_I = 0.03 at 60 deg (it hunts there) down to a gain that creeps onto its
    target: that gain does not hunt (hunting_point again), the smallest hunting gain tried above
    it does."""
    from kitune.tuning.hunting import hunting_free_gain, hunting_point
    params = apply_overrides(preset(), LIGHT + FRICTION)
    free = hunting_free_gain(model, params, 0.03, [60.0], refine=2)
    assert free.limited and free.k_i < 0.03 and free.at_top.points[0].hunts
    assert not hunting_point(model, params, free.k_i, math.radians(60)).hunts
    above = min(k for k in free.gains_tried if k > free.k_i)
    assert above / free.k_i < 0.7 ** -0.25 + 1e-12  # two bisections of a x0.7 step
    assert hunting_point(model, params, above, math.radians(60)).hunts


@pytest.mark.parametrize("controller", [
    {"sample_time": 0.01},
    {"sample_time": 0.01, "delay": 0.015, "valve_tau": 0.02},
    {"sample_time": 0.02, "integrator": "tustin", "delay": 0.005},
])
def test_the_sampled_stick_slip_loop_without_friction_is_the_sampled_simulator(model, controller):
    """Without friction the sampled stick-slip loop (its controller in Python, its plant by
    LSODA) and the sampled simulator (CasADi's mapaccum of RK4 periods) are two codes of one
    loop: θ within 1e-6 rad (1.1e-7 measured), every sample's state within 1e-5."""
    from kitune.tuning.simulate._simulate import _SampledPlant, _SampledStickSlip
    params = apply_overrides(preset(), LIGHT)
    th0, ref = math.radians(45), Reference("step", target=math.radians(60))
    x0 = np.array([th0, 0.0, float(model.evaluate("u_eq_gravity", th0, params))])
    flags = [0.3, *ref.vector(), 1.0, 1.0]
    settings = SimulationSettings(**controller)
    args = (model, x0, params.vector(), flags, [(0.0, 5.0, False)], settings, 5.0)
    old, new = _SampledPlant(*args), _SampledStickSlip(*args)
    t = np.linspace(0.0, 5.0, 501)
    assert np.max(np.abs(old.states(t)[0] - new.states(t)[0])) < 1e-6
    assert np.max(np.abs(old.X - new.X)) < 1e-5


def test_a_sampled_controller_frees_a_stuck_joint_at_its_samples(model):
    """With a held command the torque on a stuck joint changes only at the samples, so every
    break-away is at a sample instant; through the valve's lag it changes between them, and the
    joint breaks away where |τ_a| reaches τ_S (1e-9)."""
    params = apply_overrides(preset(), LIGHT + FRICTION)
    ref = Reference("step", target=math.radians(60))
    held = simulate_closed_loop(model, params, 0.6, ref, duration=10, output_rate=100,
                                theta0=math.radians(45),
                                settings=SimulationSettings(sample_time=0.01))
    times = np.array([b[0] for b in held.stick_slip.breakaways])
    assert times.size >= 5
    assert np.max(np.abs(times / 0.01 - np.round(times / 0.01))) < 1e-9
    lagged = simulate_closed_loop(model, params, 0.6, ref, duration=10, output_rate=100,
                                  theta0=math.radians(45),
                                  settings=SimulationSettings(sample_time=0.01, valve_tau=0.02))
    between = [b for b in lagged.stick_slip.breakaways
               if abs(b[0] / 0.01 - round(b[0] / 0.01)) > 1e-6]
    assert len(between) >= 3
    for _t, direction, tau_a, tau_s in between:
        assert tau_a == pytest.approx(direction * tau_s, rel=1e-9)
