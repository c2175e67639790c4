"""Nonlinear simulation: against scipy's solve_ivp, the linear poles, and the rig's limits."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kitune.symbolic import PhysicalRangeError, apply_overrides, preset
from kitune.tuning.simulate import Reference, SimulationSettings, run_scenario, simulate_closed_loop

LIGHT = ["dynamics.viscous=0.5"]  # a lightly damped joint: seconds, not minutes
NO_LIMITS = SimulationSettings(saturation=False, antiwindup=False)


def _reference_rhs(params, k_i, target, payload=0.0):
    """docs/model.md's closed loop typed again in numpy: an independent route."""
    g_, bi, tr, dy, pl = (params.geometry, params.biceps, params.triceps, params.dynamics,
                          params.payload)
    inertia = dy.inertia + payload * pl.distance**2
    moment = (dy.mass * dy.l_g + payload * pl.distance) * dy.gravity
    mount = math.radians(dy.mount_deg)

    def rhs(t, x):
        th, om, u = x
        L = math.sqrt(g_.a**2 + g_.b**2 + 2 * g_.a * g_.b * math.cos(th))
        d = g_.a * g_.b * math.sin(th) / L
        fb = u * bi.f_max * (1 - (g_.a + g_.b - L) / (bi.l0 * bi.eps_max))
        ft = (1 - u) * tr.f_max * (g_.r * th / (tr.l0 * tr.eps_max))
        torque = d * fb - g_.r * ft - moment * math.sin(th + mount)
        return [om, (torque - dy.viscous * om) / inertia, k_i * (target - th)]
    return rhs


@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_trajectory_matches_solve_ivp(model, gravity):
    params = apply_overrides(preset(), LIGHT + [f"dynamics.gravity={gravity}"])
    k_i, target, th0 = 0.3, math.radians(70), math.radians(30)
    run = simulate_closed_loop(model, params, k_i, Reference("step", target=target), duration=5,
                               output_rate=200, theta0=th0, settings=NO_LIMITS)
    sol = solve_ivp(_reference_rhs(params, k_i, target), (0, 5), [th0, 0.0, run.u[0]],
                    method="LSODA", t_eval=run.t, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(run.theta - sol.y[0])) < 1e-6


def _stepped(model, params, k_i, reference, x0, t, n_sub):
    """θ at the times t, ``loop_flow`` stepped from each time to the next."""
    from kitune.tuning.simulate import loop_flow
    P = np.r_[params.vector(), k_i, reference.vector(), 0.0, 0.0, 0.0]
    flow, x, theta = loop_flow(model, n_sub), np.asarray(x0, dtype=float), [x0[0]]
    for t0, t1 in zip(t[:-1], t[1:]):
        x = flow(x, t0, t1 - t0, P).full().ravel()
        theta.append(x[0])
    return np.array(theta)


def test_the_fits_rk4_loop_matches_solve_ivp_and_cvodes(model):
    """``loop_flow`` (the continuous loop by RK4, as the fits integrate it): a step against
    solve_ivp on the loop typed again in numpy (1.6e-9 rad measured with 4 substeps of 2.5 ms,
    2.6e-8 with 2: RK4's order), and a sine (the reference's time inside the RK4 stages)
    against the simulator's cvodes run."""
    params = apply_overrides(preset(), LIGHT)
    k_i, target, th0 = 0.3, math.radians(70), math.radians(30)
    step = Reference("step", target=target)
    t = np.linspace(0.0, 5.0, 501)
    u0 = simulate_closed_loop(model, params, k_i, step, duration=0.01, theta0=th0,
                              settings=NO_LIMITS).u[0]
    sol = solve_ivp(_reference_rhs(params, k_i, target), (0, 5), [th0, 0.0, u0],
                    method="LSODA", t_eval=t, rtol=1e-11, atol=1e-13)
    theta = _stepped(model, params, k_i, step, [th0, 0.0, u0], t, 4)
    assert np.max(np.abs(theta - sol.y[0])) < 1e-8
    sine = Reference("sine", low=math.radians(30), high=math.radians(90), period=2.0)
    run = simulate_closed_loop(model, params, k_i, sine, duration=5, output_rate=100,
                               theta0=th0, settings=SimulationSettings(
                                   saturation=False, antiwindup=False, rtol=1e-12, atol=1e-14))
    theta = _stepped(model, params, k_i, sine, [th0, 0.0, run.u[0]], run.t, 4)
    assert np.max(np.abs(theta - run.theta)) < 1e-8


def test_initial_state_is_at_rest_on_the_equilibrium(model):
    params = preset()
    th0 = math.radians(5)
    run = simulate_closed_loop(model, params, 1e-3, Reference("step", target=th0), duration=5,
                               theta0=th0)
    u_eq = model.evaluate("u_eq_gravity", th0, params)
    assert run.u[0] == pytest.approx(u_eq, rel=1e-12)
    np.testing.assert_allclose(run.theta, th0, atol=1e-9)  # nothing moves


def test_below_k_lim_settles_on_target(model):
    params = apply_overrides(preset(), LIGHT)
    target = math.radians(80)
    k_lim = model.evaluate("k_lim_gravity", target, params)
    run = simulate_closed_loop(model, params, 0.3 * k_lim, Reference("step", target=target),
                               duration=30, output_rate=100, theta0=math.radians(60))
    assert abs(run.theta[-1] - target) < 1e-3


def test_above_k_lim_oscillation_grows(model):
    params = apply_overrides(preset(), LIGHT)
    target = math.radians(80)
    k_lim = model.evaluate("k_lim_gravity", target, params)
    # the linear growth rate is about 0.9 1/s: over 4 s a 0.05 deg step stays small
    run = simulate_closed_loop(model, params, 1.3 * k_lim, Reference("step", target=target),
                               duration=4, output_rate=200, theta0=target - math.radians(0.05),
                               settings=NO_LIMITS)
    err = np.abs(run.theta - target)
    n = err.size
    assert err[3 * n // 4:].max() > 3 * err[n // 4:n // 2].max()


def test_small_step_matches_the_linear_poles(model):
    params = apply_overrides(preset(), LIGHT)
    target = math.radians(80)
    k_lim = model.evaluate("k_lim_gravity", target, params)
    k_i = 0.5 * k_lim
    poles = model.evaluate(["poles_re", "poles_im"], target, params, k_i=k_i)
    re, im = poles["poles_re"][:, 0], poles["poles_im"][:, 0]
    j = int(np.argmax(np.abs(im)))
    sigma, omega = -re[j], abs(im[j])
    run = simulate_closed_loop(model, params, k_i, Reference("step", target=target), duration=40,
                               output_rate=500, theta0=target - math.radians(2),
                               settings=NO_LIMITS)
    e = run.theta - target
    peaks = [i for i in range(1, e.size - 1) if abs(e[i]) >= abs(e[i - 1])
             and abs(e[i]) >= abs(e[i + 1]) and run.t[i] > 2.0 and abs(e[i]) > 1e-9]
    t_pk = run.t[peaks]
    # successive |e| extrema are half a period apart
    omega_sim = math.pi / np.mean(np.diff(t_pk[:8]))
    decay_sim = -np.polyfit(t_pk[:8], np.log(np.abs(e[peaks][:8])), 1)[0]
    assert omega_sim == pytest.approx(omega, rel=0.05)
    assert decay_sim == pytest.approx(sigma, rel=0.05)


def test_saturation_keeps_u_in_range(model):
    params = apply_overrides(preset(), LIGHT)
    res = run_scenario(model, params, "hold", 0.5, hold_duration=6.0)
    for run in res.runs:
        assert run.u.min() >= 0.0 and run.u.max() <= 1.0
    assert max(run.u.max() for run in res.runs) == 1.0  # it did saturate


def test_antiwindup_reduces_the_overshoot_after_a_hold(model):
    params = apply_overrides(preset(), LIGHT)
    kw = dict(hold_duration=6.0)
    with_aw = run_scenario(model, params, "hold", 0.5, **kw).runs[0]
    without = run_scenario(model, params, "hold", 0.5, settings=SimulationSettings(
        antiwindup=False), **kw).runs[0]
    assert (with_aw.metrics.max_error_after_release_deg
            < without.metrics.max_error_after_release_deg)


def test_sampled_controller_converges_to_continuous(model):
    params = apply_overrides(preset(), LIGHT)
    ref = Reference("step", target=math.radians(70))
    kw = dict(duration=5, output_rate=100, theta0=math.radians(30))
    cont = simulate_closed_loop(model, params, 0.3, ref, **kw)
    errs = []
    for ts in (1e-2, 1e-3):
        samp = simulate_closed_loop(model, params, 0.3, ref,
                                    settings=SimulationSettings(sample_time=ts), **kw)
        errs.append(np.max(np.abs(samp.theta - cont.theta)))
    assert errs[1] < errs[0] / 5 and errs[1] < 5e-3


@pytest.mark.parametrize("scenario, n_runs", [("step", 1), ("steps", 5), ("payload", 5),
                                              ("sine", 2), ("hold", 1)])
@pytest.mark.parametrize("name", ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"])
def test_every_scenario_runs_on_every_preset(model, scenario, n_runs, name):
    res = run_scenario(model, preset(name), scenario, 3e-4, duration=20, output_rate=20)
    assert len(res.runs) == n_runs and res.notes
    assert all(np.all(np.isfinite(r.theta)) for r in res.runs)


def test_step_metrics_on_a_known_response(model):
    params = apply_overrides(preset(), LIGHT)
    run = simulate_closed_loop(model, params, 0.2, Reference("step", target=math.radians(90)),
                               duration=20, output_rate=1000, theta0=math.radians(60))
    frac = (run.theta - run.theta0) / (math.radians(90) - run.theta0)
    m = run.metrics
    assert m.overshoot_pct == pytest.approx(max(0.0, (frac.max() - 1) * 100))
    i10 = np.argmax(frac >= 0.1)
    i90 = np.argmax(frac >= 0.9)
    assert m.rise_time_s == pytest.approx(run.t[i90] - run.t[i10], abs=2e-3)
    after = run.t >= m.settling_time_s
    assert np.all(np.abs(frac[after] - 1) <= 0.02)


@pytest.mark.parametrize("kwargs, match", [
    (dict(k_i=0.0), r"k_i=0 1/\(rad s\) must be positive"),
    (dict(duration=0.0), r"duration=0 s must be positive"),
    (dict(target=math.radians(170)), r"target_deg=170 deg is outside the reachable range"),
    (dict(duration=2e4, output_rate=1000.0), r"more than the limit of 1e\+07"),
    (dict(sample_time=5.0, duration=1.0), r"sample_time=5 s is longer than the run"),
])
def test_bad_input(model, params, kwargs, match):
    k_i = kwargs.pop("k_i", 1e-3)
    target = kwargs.pop("target", math.radians(60))
    ts = kwargs.pop("sample_time", 0.0)
    kw = dict(duration=1.0, output_rate=100.0, theta0=math.radians(5),
              settings=SimulationSettings(sample_time=ts))
    kw.update(kwargs)
    with pytest.raises(PhysicalRangeError, match=match):
        simulate_closed_loop(model, params, k_i, Reference("step", target=target), **kw)


def test_sampled_output_is_the_plant_under_the_held_input(model):
    """With a slow controller (T_s = 0.2 s), the output between samples is the plant's own
    motion under the held u: solve_ivp on the retyped plant, interval by interval, with u
    frozen at the value the run reports, gives the same angles."""
    params = apply_overrides(preset(), LIGHT)
    ts, rate = 0.2, 100.0
    run = simulate_closed_loop(model, params, 0.3, Reference("step", target=math.radians(70)),
                               duration=4, output_rate=rate, theta0=math.radians(40),
                               settings=SimulationSettings(sample_time=ts, saturation=False,
                                                           antiwindup=False))
    k = np.floor(np.arange(run.t.size) / (rate * ts) + 1e-9).astype(int)  # exact sample index
    # the u reported at each output time is the sample held then, never the next one
    for j in range(k.max() + 1):
        assert np.all(run.u[k == j] == run.u[k == j][0])
    rhs = _reference_rhs(params, 0.0, 0.0)
    x = [run.theta[0], 0.0]
    worst = 0.0
    for j in range(k.max() + 1):
        inside = np.flatnonzero(k == j)
        t0 = min(j * ts, run.t[inside[0]])  # j T_s and j/rate may differ in the last bit
        u = run.u[inside[0]]
        sol = solve_ivp(lambda t, y, u=u: rhs(t, [y[0], y[1], u])[:2], (t0, t0 + ts), x,
                        t_eval=run.t[inside], rtol=1e-11, atol=1e-13, method="LSODA")
        worst = max(worst, float(np.max(np.abs(sol.y[0] - run.theta[inside]))))
        x = solve_ivp(lambda t, y, u=u: rhs(t, [y[0], y[1], u])[:2], (t0, t0 + ts), x,
                      rtol=1e-11,
                      atol=1e-13, method="LSODA").y[:, -1]
    assert worst < 1e-4  # RK4 substeps in kitune, LSODA here: 1.2 deg off once


@pytest.mark.parametrize("sample_time", [0.0, 0.05], ids=["continuous", "sampled"])
def test_metrics_do_not_depend_on_the_output_rate(model, sample_time):
    params = apply_overrides(preset(), LIGHT)
    runs = [simulate_closed_loop(model, params, 0.2, Reference("step", target=math.radians(90)),
                                 duration=20, output_rate=rate, theta0=math.radians(60),
                                 settings=SimulationSettings(sample_time=sample_time))
            for rate in (1000.0, 1.0)]
    fine, coarse = (r.metrics for r in runs)
    for key in ("rise_time_s", "settling_time_s"):
        assert getattr(coarse, key) == pytest.approx(getattr(fine, key), rel=1e-2), key
    assert coarse.overshoot_pct == pytest.approx(fine.overshoot_pct, rel=1e-2, abs=1e-3)
    assert runs[1].t.size == 21 and runs[0].t.size == 20001


def test_a_gain_above_k_lim_is_flagged(model):
    params = preset()
    target = math.radians(60)
    k_lim = model.evaluate("k_lim_gravity", target, params)
    run = simulate_closed_loop(model, params, 1.5 * k_lim, Reference("step", target=target),
                               duration=5, theta0=math.radians(30))
    assert any("above the Routh bound" in w for w in run.warnings)
    assert "above the Routh bound" in " ".join(run.to_dict(series=False)["warnings"])
    ok = simulate_closed_loop(model, params, 0.5 * k_lim, Reference("step", target=target),
                              duration=5, theta0=math.radians(30))
    assert ok.warnings == ()


_RIG_LOOP = dict(sample_time=0.02, delay=0.03, valve_tau=0.02)


def _small_step(model, params, k_i, settings, theta_deg=60.0, step_deg=0.2, duration=4.0):
    th = math.radians(theta_deg)
    return th, simulate_closed_loop(model, params, k_i, Reference("step", target=th),
                                    duration=duration, output_rate=1 / settings.sample_time,
                                    theta0=th - math.radians(step_deg), settings=settings)


@pytest.mark.parametrize("integrator", ["euler", "tustin"])
def test_sampled_simulation_has_the_discrete_linear_models_poles(model, integrator):
    """A 0.2 deg step of the rig at 60 deg, Ts = 20 ms, 30 ms of delay (a fraction of Ts), a
    20 ms valve lag: Prony's fit of the simulated samples finds the discrete linear loop's
    dominant poles within 5 % (the state matrix's eigenvalues), and the samples follow
    python-control's step response of the discrete closed loop to 1 % of the step."""
    import control as ct

    from kitune.tuning.analysis import operating_loop
    from kitune.tuning.sampled import SampledLoop
    params, k_i = preset("bonnaud2015-rig"), 0.12
    settings = SimulationSettings(saturation=False, antiwindup=False, integrator=integrator,
                                  **_RIG_LOOP)
    th, run = _small_step(model, params, k_i, settings)
    err = run.theta - th
    order = 5                   # the poles that the step excites, of the six
    rows = np.array([err[i - order:i][::-1] for i in range(order, err.size)])
    coeffs = np.linalg.lstsq(rows, err[order:], rcond=None)[0]
    fitted = np.roots(np.r_[1.0, -coeffs])
    loop = SampledLoop.at(operating_loop(model, params, th, k_i),
                          _controller(integrator=integrator))
    poles = np.linalg.eigvals(loop.closed_loop_matrix())
    dominant = poles[np.abs(poles) > 0.1]
    assert dominant.size == 4
    for z in dominant:
        assert np.min(np.abs(fitted - z)) / abs(z) < 0.05
    t = np.arange(err.size) * settings.sample_time
    linear = np.squeeze(ct.step_response(loop.python_control()[1], T=t).outputs)
    step = math.radians(0.2)
    np.testing.assert_allclose(err, -step * (1 - linear), atol=0.01 * step)


def _controller(**kw):
    from kitune.symbolic import Controller
    return Controller(_RIG_LOOP["sample_time"], _RIG_LOOP["delay"], _RIG_LOOP["valve_tau"],
                      kw.get("integrator"))


def test_rk4_periods_and_cvodes_periods_agree(model, monkeypatch):
    """The sampled loop's periods by RK4 substeps (short periods) and by cvodes (the path of
    long periods, forced here) give the same run to 1e-6 rad."""
    import kitune.tuning.simulate._simulate as sim  # the path switch is private
    params, k_i = preset("bonnaud2015-rig"), 0.12
    settings = SimulationSettings(**_RIG_LOOP)
    _, rk = _small_step(model, params, k_i, settings, step_deg=20.0)
    monkeypatch.setattr(sim, "_MAX_RK_SUBSTEPS", 0)
    _, cv = _small_step(model, params, k_i, settings, step_deg=20.0)
    assert np.max(np.abs(rk.theta - cv.theta)) < 1e-6
    np.testing.assert_allclose(rk.u, cv.u, atol=1e-7)


def test_a_sampled_run_compiled_is_the_interpreted_run_bit_for_bit(monkeypatch, tmp_path):
    """Past ``_COMPILE_AFTER_SUBSTEPS`` a sampled loop's periods and its output between samples
    run as compiled kernels: the same run to the last bit as CasADi's interpreter gives; a new
    model (as in a new process) loads them from the disk cache at its first run."""
    import kitune.tuning.simulate._simulate as sim  # the switch is private
    from kitune.symbolic import build_actuator_model, kernels
    if not kernels.compiler_available():
        pytest.skip("no gcc on the PATH: no sampled run is compiled")
    monkeypatch.setenv("KITUNE_CACHE_DIR", str(tmp_path))
    params, k_i = preset("bonnaud2015-rig"), 0.12
    settings = SimulationSettings(**_RIG_LOOP)

    def run(after):
        monkeypatch.setattr(sim, "_COMPILE_AFTER_SUBSTEPS", after)
        fresh = build_actuator_model.__wrapped__()  # its own memo: nothing compiled yet
        _, res = _small_step(fresh, params, k_i, settings, step_deg=20.0)
        return res, {k[1] for k, v in fresh._cache.items() if k[0] == "sim_kernel"
                     and v["kernel"]}
    interpreted, none = run(math.inf)
    assert none == set() and list(tmp_path.iterdir()) == []
    compiled, native = run(1)
    assert native == {"sim_sampled", "sim_dense"}
    assert {f.name.split("-")[0] for f in tmp_path.iterdir()} == {"ctrl_step", "dense_step"}
    loaded, from_disk = run(math.inf)
    assert from_disk == {"sim_sampled", "sim_dense"}
    for res in (compiled, loaded):
        for name in ("t", "theta", "omega", "u"):
            np.testing.assert_array_equal(getattr(res, name), getattr(interpreted, name))


def test_the_gain_sampling_makes_unsafe_diverges_in_simulation(model):
    """fig6 with its largest inertia at 20 deg, Ts = 100 s: the continuous tuned gain's
    sampled loop has spectral radius 1.10 (tune reports it, test_sampled) and its simulated
    step grows period by period as that radius says, with a warning; the sampled tuning's gain
    (2.888e-1 of it) settles."""
    from kitune.tuning.analysis import operating_loop
    from kitune.tuning.sampled import SampledLoop
    params = apply_overrides(preset("bonnaud2015-fig6"), {"dynamics.inertia": 0.225})
    settings = SimulationSettings(saturation=False, antiwindup=False, sample_time=100.0)
    th = math.radians(20.0)
    k_c = 3.26572e-4
    rho = SampledLoop.at(operating_loop(model, params, th, k_c),
                         _fig6_controller()).spectral_radius()
    assert rho > 1.05
    runs = {}
    for k in (k_c, 0.2888 * k_c):
        runs[k] = simulate_closed_loop(model, params, k, Reference("step", target=th),
                                       duration=8000.0, output_rate=0.01,
                                       theta0=th - math.radians(0.01), settings=settings)
    err = np.abs(runs[k_c].theta - th)       # one output per period
    # once the other modes have died out, the envelope grows by rho per period
    growth = (np.max(err[64:70]) / np.max(err[24:30])) ** (1 / 40)
    assert growth == pytest.approx(rho, rel=0.02)
    assert any("not sampled" in w for w in runs[k_c].warnings)
    settled = np.abs(runs[0.2888 * k_c].theta - th)
    assert settled[-1] < 1e-3 * math.radians(0.01) and not runs[0.2888 * k_c].warnings


def _fig6_controller():
    from kitune.symbolic import Controller
    return Controller(100.0)


@pytest.mark.parametrize("sample_time", [0.0, 0.01])
def test_the_last_sample_continues_the_run_and_runs_repeat(model, sample_time):
    """A duration whose last output time n/rate rounds past the run's end (the co-contraction
    rig's default duration at 20000/duration Hz, as run_scenario picks): the last sample
    continues the trajectory (it once stayed unset, read as θ = 0 or anything), and two
    identical runs give identical arrays."""
    params = apply_overrides(preset("bonnaud2015-rig"),
                             {"pressure.mode": "co-contraction", "pressure.p0_bar": 2.0})
    duration = 30.940783969597184
    rate = 20000.0 / duration
    assert math.floor(duration * rate + 1e-9) / rate > duration  # the case of the bug
    runs = [simulate_closed_loop(model, params, 0.5, Reference("step", target=math.radians(60)),
                                 duration=duration, output_rate=rate,
                                 theta0=math.radians(40),
                                 settings=SimulationSettings(sample_time=sample_time))
            for _ in range(2)]
    a, b = runs
    assert a.t[-1] == duration and np.all(np.diff(a.t) > 0)
    for name in ("theta", "omega", "u"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.isfinite(getattr(a, name)).all(), name
    # the last step is as small as the one before it: the joint has settled at 60 deg
    assert abs(a.theta[-1] - a.theta[-2]) <= 1e-6
    assert math.degrees(a.theta[-1]) == pytest.approx(60.0, abs=0.01)


def test_run_scenario_runs_the_configured_controller(model, tmp_path):
    """A config's [controller] is the loop run_scenario simulates, as `kitune simulate` does
    (it used to run the continuous loop without a word); its notes say which loop."""
    import contextlib
    import io
    import json

    from kitune.reports.cli import main
    from kitune.symbolic import load_config
    path = tmp_path / "rig.toml"
    path.write_text('preset = "bonnaud2015-rig"\n\n[controller]\nsample_time = 0.05\n'
                    'delay = 0.02\n')
    params = load_config(path)
    res = run_scenario(model, params, "step", 0.1, target_deg=60.0, duration=5.0)
    assert res.runs[0].settings.sample_time == 0.05 and res.runs[0].settings.delay == 0.02
    assert "controller sampled at Ts = 0.05 s (euler), delay 0.02 s" in res.notes[-1]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["simulate", "--config", str(path), "--k-i", "0.1", "--target-deg", "60",
                     "--duration", "5", "--json"]) == 0
    run = json.loads(out.getvalue())["runs"][0]
    np.testing.assert_allclose(run["metrics"]["iae_deg_s"], res.runs[0].metrics.iae_deg_s,
                               rtol=1e-12)
    continuous = run_scenario(model, params, "step", 0.1, target_deg=60.0, duration=5.0,
                              settings=SimulationSettings())
    assert continuous.notes[-1].endswith("controller continuous")
