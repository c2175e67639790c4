"""Identification: round trips from kitune's simulator and from an independent integrator,
coverage of the intervals over seeds, undetermined parameters, and every bad input."""

import json
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kitune.reports.cli import main
from kitune.symbolic import Controller, DataError, FitError, OptionError, apply_overrides, \
    load_config, preset
from kitune.tuning.identify import Log, fit_parameters, read_log
from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop

TRUTH = {"dynamics.inertia": 0.045, "biceps.viscous": 100.0}
START = {"dynamics.inertia": 0.06, "biceps.viscous": 60.0}
K_I = 0.125  # 0.5 bar/(rad s) on the rig: its tuned gain


def _runs(model, params, *, sample_time, gravity=True, duration=19.99):
    """A step and a sine of the rig (20 s at 100 Hz), noise-free, as kitune simulates them."""
    if not gravity:
        params = apply_overrides(params, {"dynamics.gravity": 0.0})
    refs = [Reference("step", math.radians(80)),
            Reference("sine", low=math.radians(30), high=math.radians(90), period=5.0)]
    settings = SimulationSettings(sample_time=sample_time, rtol=1e-11, atol=1e-13)
    return params, [simulate_closed_loop(model, params, K_I, ref, duration=duration,
                                         output_rate=100.0, theta0=math.radians(30),
                                         settings=settings) for ref in refs]


def _logs(runs, kind, noise_deg=0.0, rng=None):
    out = []
    for j, run in enumerate(runs):
        theta = run.theta + (np.deg2rad(rng.normal(0, noise_deg, run.t.size)) if noise_deg
                             else 0.0)
        if kind == "u":
            out.append(Log(f"run{j}", run.t, theta, u=run.u))
        else:
            out.append(Log(f"run{j}", run.t, theta, theta_ref=run.theta_ref))
    return out


@pytest.mark.parametrize("sample_time, kind, gravity", [
    (0.01, "u", True), (0.0, "reference", True), (0.01, "reference", False)])
def test_noise_free_logs_give_the_true_values(model, sample_time, kind, gravity):
    """Noise-free logs of kitune's simulator: the truth to 1e-6 relative (what remains is the
    simulator's own RK4 error, ~5e-7, for the sampled controller)."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=sample_time,
                         gravity=gravity)
    res = fit_parameters(model, params, _logs(runs, kind), list(TRUTH), init=START,
                         k_i=K_I if kind == "reference" else None,
                         controller=Controller(sample_time=sample_time or None))
    for key, value in TRUTH.items():
        assert res.estimates[key].value == pytest.approx(value, rel=1e-6)
    assert res.converged and max(res.rms_deg) < 1e-6


def test_intervals_cover_the_truth_over_seeds(model):
    """40 seeds of the step and the sine (5 s at 100 Hz each), noise of 0.05, 0.2 and 0.5 deg
    in turn: the truth lies within 3 standard
    errors in at least 95 % of the fits, and the reported standard errors agree with the
    spread of the estimates over the seeds of one noise level within a factor of 2. The fits
    start at the truth: what is tested is the intervals about the optimum the noise moves it
    to (the fit from a far start is the noise-free tests' and the independent integrator's)."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01, duration=4.99)
    noises = (0.05, 0.2, 0.5)
    inside, by_noise = 0, {n: {k: ([], []) for k in TRUTH} for n in noises}
    for seed in range(40):
        noise = noises[seed % 3]
        res = fit_parameters(model, params, _logs(runs, "u", noise, np.random.default_rng(seed)),
                             list(TRUTH), init=TRUTH)
        ok = True
        for key, value in TRUTH.items():
            e = res.estimates[key]
            ok &= abs(e.value - value) <= 3 * e.stderr
            by_noise[noise][key][0].append(e.value)
            by_noise[noise][key][1].append(e.stderr)
        inside += ok
    assert inside >= 38, inside
    for noise in noises:
        for key in TRUTH:
            values, errors = by_noise[noise][key]
            ratio = np.std(values, ddof=1) / np.mean(errors)
            assert 0.5 <= ratio <= 2.0, (noise, key, ratio)


def _paper_rhs(params):
    """The linear-law joint retyped in numpy from docs/model.md (eq. 1-5 and gravity)."""
    g, b_, t_, d = params.geometry, params.biceps, params.triceps, params.dynamics

    def torque(theta, u):
        length = np.sqrt(g.a**2 + g.b**2 + 2 * g.a * g.b * np.cos(theta))
        arm = g.a * g.b * np.sin(theta) / length
        eps_b = (g.a + g.b - length) / b_.l0
        eps_t = t_.eps_max - g.r * theta / t_.l0
        f_b = u * b_.f_max * (1 - eps_b / b_.eps_max)
        f_t = (1 - u) * t_.f_max * (1 - eps_t / t_.eps_max)
        return arm * f_b - g.r * f_t - d.mass * d.l_g * d.gravity * np.sin(theta)

    def rhs(_, x, u):
        return [x[1], (torque(x[0], u) - d.viscous * x[1]) / d.inertia]
    return rhs


def test_a_log_of_an_independent_integrator(model):
    """A log made by scipy's solve_ivp on the joint's equations retyped in numpy, under a
    piecewise-constant u: fitted as well (noise-free: to 1e-6; with 0.1 deg of noise: within
    3 standard errors)."""
    params = apply_overrides(preset(), {"dynamics.viscous": 0.5})
    rhs = _paper_rhs(params)
    rng = np.random.default_rng(7)
    t = np.arange(1500) * 0.01
    u = np.repeat(rng.uniform(0.08, 0.3, 15), 100)
    x = [math.radians(60.0), 0.0]
    theta = [x[0]]
    for k in range(t.size - 1):
        sol = solve_ivp(rhs, (t[k], t[k + 1]), x, args=(u[k],), method="DOP853", rtol=1e-12,
                        atol=1e-14)
        x = sol.y[:, -1]
        theta.append(x[0])
    theta = np.array(theta)
    truth = {"dynamics.inertia": 0.045, "dynamics.viscous": 0.5}
    start = {"dynamics.inertia": 0.03, "dynamics.viscous": 0.8}
    exact = fit_parameters(model, params, [Log("ivp", t, theta, u=u)], list(truth), init=start)
    for key, value in truth.items():
        assert exact.estimates[key].value == pytest.approx(value, rel=1e-6)
    noisy = theta + np.deg2rad(np.random.default_rng(8).normal(0, 0.1, t.size))
    res = fit_parameters(model, params, [Log("ivp", t, noisy, u=u)], list(truth), init=start)
    for key, value in truth.items():
        assert abs(res.estimates[key].value - value) <= 3 * res.estimates[key].stderr


def test_an_inertia_the_log_cannot_see_is_reported(model):
    """With the paper's f_v = 100 the inertia only sets a 0.5 ms pole: a log at 40 Hz does not
    see it, and the fit says so instead of printing a number (10 s of it: its standard error
    would be 4 times the inertia; 50 s still give twice)."""
    params = preset("bonnaud2015-fig6")
    run = simulate_closed_loop(model, params, 2e-3, Reference("step", math.radians(60)),
                               duration=10.0, output_rate=40.0, theta0=math.radians(40),
                               settings=SimulationSettings(sample_time=0.025))
    theta = run.theta + np.deg2rad(np.random.default_rng(0).normal(0, 0.1, run.t.size))
    with pytest.raises(FitError, match=r"hardly depend on dynamics\.inertia"):
        fit_parameters(model, params, [Log("slow", run.t, theta, u=run.u)],
                       ["dynamics.inertia", "dynamics.viscous"])


def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def _simulator_interval(model, n_sub, mode, x, t0, h, P, drive):
    """One fit interval as the simulator steps it (``plant_flow``, ``loop_flow``), numerically:
    the independent route to the fit kernel's states and, by differences, its Jacobian."""
    from kitune.tuning.simulate import SETTINGS_COLUMNS, closed_loop_dynamics, loop_flow, \
        plant_flow
    before, now, frac, tau = drive
    if mode.startswith("command"):
        flow = plant_flow(model, "-valve" in mode, n_sub)
        if mode.endswith("-split"):
            x = flow(x, before, frac * h, tau, P)
            return flow(x, now, (1 - frac) * h, tau, P).full().ravel()
        return flow(x, now, h, tau, P).full().ravel()
    if mode == "reference-sampled":
        xs, ts, Ps, *_, windup, err, _ = closed_loop_dynamics(model)
        k_i = Ps[Ps.shape[0] - len(SETTINGS_COLUMNS) + SETTINGS_COLUMNS.index("k_i")]
        update = ca.Function("update", [xs, ts, Ps], [ca.if_else(windup, 0, k_i * err)])
        y = plant_flow(model, False, n_sub)(x, x[2], h, 0.0, P).full().ravel()
        return np.r_[y[:2], x[2] + h * float(update(x, t0, P))]
    return loop_flow(model, n_sub)(x, t0, h, P).full().ravel()


@pytest.mark.parametrize("mode", ["reference", "reference-sampled", "command", "command-valve",
                                  "command-split", "command-valve-split"])
def test_the_fit_intervals_are_the_simulators_steps_with_their_derivatives(model, mode):
    """The fit's interval (states and Jacobian integrated together): its states are the
    simulator's step bit for bit, its Jacobian in (x[:nx], q) the step's central differences
    (relative 1e-6); compiled, it is the interpreted one bit for bit."""
    from kitune.tuning.identify._fit import _interval, _kernel, _selection, _state_count
    from kitune.tuning.simulate import SETTINGS_COLUMNS
    params = apply_overrides(preset("bonnaud2015-rig"), {"dynamics.viscous": 0.5})
    keys = ["dynamics.inertia", "biceps.viscous"]
    sel, keep = _selection(keys)
    pfix, start = params.vector(), np.array([0.05, 80.0])
    rng = np.random.default_rng(3)
    cols = np.zeros(len(SETTINGS_COLUMNS))
    cols[[SETTINGS_COLUMNS.index(k) for k in ("k_i", "ref_a", "ref_period", "saturation")]] = \
        (K_I, 1.2, 1.0, 1.0)
    fn, nx = _interval(model, 4, mode, 2), _state_count(mode)

    def route(x, q):
        P = np.r_[pfix * keep + sel @ (q * start), cols]
        return _simulator_interval(model, 4, mode, x, 0.3, 0.01, P, drive)
    for _ in range(3):
        x = np.r_[rng.uniform(0.6, 1.4), rng.normal(0, 1), rng.uniform(0.15, 0.3)]
        q = rng.uniform(0.8, 1.2, 2)
        drive = np.r_[rng.uniform(0.15, 0.3, 2), 0.3 if "split" in mode else 0.0, 0.02]
        args = (x, 0.3, 0.01, q, pfix, start, sel, keep, cols, drive)
        xn, J = (v.full() for v in fn(*args))
        np.testing.assert_array_equal(xn.ravel(), route(x, q))
        z = np.r_[x[:nx], q]
        fd = np.empty((3, nx + 2))
        for j in range(nx + 2):
            dz = np.zeros(nx + 2)
            dz[j] = 1e-6 * max(1.0, abs(z[j]))
            hi, lo = z + dz, z - dz
            fd[:, j] = (route(np.r_[hi[:nx], x[nx:]], hi[nx:])
                        - route(np.r_[lo[:nx], x[nx:]], lo[nx:])) / (2 * dz[j])
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    compiled = _kernel(model, 2, 4, mode)
    for got, want in zip(compiled(*args), fn(*args)):
        np.testing.assert_array_equal(got.full(), want.full())


@pytest.mark.parametrize("header, rows, match", [
    ("t,theta_deg,u", [(0, 10, 0.1), (0.01, 10.1, 0.1), (0.01, 10.2, 0.1)],
     r"t must increase strictly; sample 3 \(t = 0\.01 s\)"),
    ("t,theta_deg,u", [(0, 10, 0.1), (0.01, "", 0.1)], r"line 3, column theta_deg is empty"),
    ("t,theta_deg,u", [(0, 10, 0.1), (0.01, "nan", 0.1)], r"line 3, column theta_deg is nan"),
    ("t,theta_deg,u", [(0, 10, 0.1), (0.01, "1o", 0.1)], r"line 3, column theta_deg: '1o' is not"),
    ("t,theta,u", [(0, 10, 0.1)], r"column 'theta_deg' is missing: kitune fit reads t \[s\], "
                                  r"theta_deg .*\(header: t, theta, u\); did you mean 'theta'"),
    ("t,angle,u", [(0, 10, 0.1)], r"\(header: t, angle, u\)$"),
    ("t,theta_deg", [(0, 10)], r"give the applied control 'u' or the reference"),
])
def test_bad_logs(tmp_path, header, rows, match):
    with pytest.raises(DataError, match=match):
        read_log(_write(tmp_path / "log.csv", header, rows))


def test_what_kitune_simulate_writes_kitune_fit_reads(model, tmp_path, capsys):
    """kitune simulate --out's CSV is a log: a sampled loop's (its controller's command as
    the held control) gives back the inertia it was simulated with, to the CSV's 10 digits
    (2e-5); a continuous loop's five steps, as five logs of the reference (its u is not held
    between samples) with the controller, to 1e-6; read_log refuses a file of several runs."""
    base = ["--preset", "bonnaud2015-rig", "--set", "dynamics.inertia=0.06", "--k-i", "0.12",
            "--duration", "6"]
    sampled = ["--sample-time", "0.01", "--delay", "0.01"]
    one, five = tmp_path / "one.csv", tmp_path / "five.csv"
    assert main(["simulate", *base, *sampled, "--output-rate", "100", "--out", str(one)]) == 0
    assert main(["simulate", *base, "--scenario", "steps", "--output-rate", "50", "--out",
                 str(five)]) == 0
    capsys.readouterr()
    fit = ["fit", "--preset", "bonnaud2015-rig", "--free", "dynamics.inertia", "--json"]
    assert main([*fit, str(one), *sampled]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["estimates"]["dynamics.inertia"]["value"] == pytest.approx(0.06, rel=2e-5)
    assert data["logs"][0]["kind"] == "u"
    assert "the controller's command read as u" in data["logs"][0]["notes"][0]
    assert main([*fit, str(five), "--k-i", "0.12"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["estimates"]["dynamics.inertia"]["value"] == pytest.approx(0.06, rel=1e-6)
    assert [lg["name"] for lg in data["logs"]] == [f"{five} (run {k})" for k in range(5)]
    assert all(lg["kind"] == "reference" for lg in data["logs"])
    with pytest.raises(DataError, match=r"5 runs \(the run column\)"):
        read_log(five)
    empty = tmp_path / "empty.csv"   # kitune's header, no samples
    empty.write_text("run [index],t [s],theta [deg],theta_ref [deg],u [-]\n")
    with pytest.raises(DataError, match=r"empty.csv: a log needs at least 2 samples, got 0"):
        read_log(empty)


def test_bad_fits(model, tmp_path):
    params = preset("bonnaud2015-rig")
    t = np.arange(100) * 0.01
    flat = Log("flat", t, np.full(t.size, 0.5), u=np.full(t.size, 0.2))
    moving = Log("moving", t, 0.5 + 0.1 * np.sin(t), u=0.2 + 0.01 * t)
    with pytest.raises(DataError, match=r"flat: no excitation"):
        fit_parameters(model, params, [flat], ["dynamics.inertia"])
    with pytest.raises(DataError, match=r"100 samples for 11 free parameters"):
        fit_parameters(model, params, [moving], ["dynamics.inertia", "dynamics.viscous",
                                                 "dynamics.mass", "dynamics.l_g", "geometry.a",
                                                 "geometry.b", "geometry.r", "biceps.l0",
                                                 "triceps.l0", "biceps.r0", "triceps.r0"])
    with pytest.raises(OptionError, match=r"'dynamics.inertai' is not a parameter kitune can "
                                          r"fit; did you mean 'dynamics.inertia'"):
        fit_parameters(model, params, [moving], ["dynamics.inertai"])
    with pytest.raises(OptionError, match=r"dynamics\.mass: its start 0 kg is at a bound"):
        fit_parameters(model, apply_overrides(params, {"dynamics.mass": 0.0}), [moving],
                       ["dynamics.mass"])
    with pytest.raises(OptionError, match=r"free biceps\.f_max: this actuator does not use"):
        fit_parameters(model, params, [moving], ["biceps.f_max"])
    ref = Log("ref", t, 0.5 + 0.1 * np.sin(t), theta_ref=np.full(t.size, 0.6))
    with pytest.raises(OptionError, match=r"give its gain with k_i"):
        fit_parameters(model, params, [ref], ["dynamics.inertia"])
    with pytest.raises(DataError, match=r"log at least every"):
        fit_parameters(model, preset("bonnaud2015-fig6"),
                       [Log("coarse", t * 20, moving.theta, u=moving.u)], ["dynamics.inertia"])


def test_the_fit_command(model, tmp_path, capsys):
    """kitune fit from CSV files: JSON as the issue gives it, a figure, a config that reads
    back with the fitted values, and no overwriting of an existing file."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01)
    rng = np.random.default_rng(1)
    paths = []
    for j, run in enumerate(runs):
        noisy = np.rad2deg(run.theta) + rng.normal(0, 0.1, run.t.size)
        paths.append(_write(tmp_path / f"log{j}.csv", "t,theta_deg,u,comment",
                            [(a, b, c, 0) for a, b, c in zip(run.t, noisy, run.u)]))
    saved = tmp_path / "fitted.toml"
    argv = ["fit", *map(str, paths), "--preset", "bonnaud2015-rig", "--free",
            "dynamics.inertia,biceps.viscous", "--init", "dynamics.inertia=0.06", "--save",
            str(saved), "--out", str(tmp_path / "fit.png"), "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    est = data["estimates"]["dynamics.inertia"]
    assert set(est) >= {"value", "stderr", "ci95", "unit"} and est["unit"] == "kg m^2"
    assert est["ci95"][0] < 0.045 < est["ci95"][1]
    assert data["n_samples"] == 4000 and len(data["rms_deg"]) == 2 and data["converged"]
    assert abs(data["rms_deg"][0] - 0.1) < 0.01
    assert data["logs"][0]["notes"] == ["columns ignored: comment"]
    assert np.allclose(np.diag(data["correlation"]), 1.0)
    back = load_config(saved)
    assert back.dynamics.inertia == est["value"]
    assert back.biceps.viscous == data["estimates"]["biceps.viscous"]["value"]
    # nothing else changed: with the two values set back, it is the preset itself
    assert apply_overrides(back, TRUTH).digest == params.digest
    assert "fitted ± " in saved.read_text() and (tmp_path / "fit.png").stat().st_size > 0
    before = saved.read_text()
    assert main(argv[:-5] + ["--save", str(saved)]) == 2
    assert "kitune never writes over a config" in capsys.readouterr().err
    assert saved.read_text() == before


def test_fit_then_tune_over_the_intervals(model, tmp_path, capsys):
    """kitune fit --tune: the robust gain over the estimates' 95 % intervals, no larger than
    the gain tuned on the fitted values alone."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01, duration=9.99)
    rng = np.random.default_rng(2)
    path = _write(tmp_path / "log.csv", "t,theta_deg,u",
                  [(a, b, c) for a, b, c in zip(runs[0].t, np.rad2deg(runs[0].theta)
                                                 + rng.normal(0, 0.2, runs[0].t.size),
                                                 runs[0].u)])
    assert main(["fit", str(path), "--preset", "bonnaud2015-rig", "--free",
                 "dynamics.inertia,biceps.viscous", "--tune", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    box = data["tuning"]["uncertain"]
    for key, est in data["estimates"].items():
        assert box[key] == pytest.approx(est["ci95"])
    fitted = apply_overrides(params, {k: e["value"] for k, e in data["estimates"].items()})
    from kitune.tuning.design import choose_integral_gain, tuning_domain
    from kitune.tuning.design import Requirements
    alone = choose_integral_gain(model, fitted, tuning_domain(fitted),
                                 Requirements.from_params(fitted), verify=False).k_i
    assert data["tuning"]["k_i"] <= alone * (1 + 1e-9) and data["tuning"]["all_met"]


@pytest.mark.parametrize("integrator", ["euler", "tustin"])
def test_round_trip_of_a_sampled_loop_with_delay_and_valve_lag(model, integrator):
    """Logs of the commands a sampled controller sent (Ts 10 ms, a delay of 1.5 periods, a
    20 ms valve lag), as kitune simulate runs the loop: the fit, which applies the commands
    through the same delay and lag with the simulator's own plant, returns the truth to 1e-6
    relative, noise-free."""
    loop = {"sample_time": 0.01, "delay": 0.015, "valve_tau": 0.02, "integrator": integrator}
    params = preset("bonnaud2015-rig")
    settings = SimulationSettings(**loop, rtol=1e-11, atol=1e-13)
    refs = [Reference("step", math.radians(80)),
            Reference("sine", low=math.radians(30), high=math.radians(90), period=5.0)]
    runs = [simulate_closed_loop(model, params, K_I, ref, duration=9.99, output_rate=100.0,
                                 theta0=math.radians(30), settings=settings) for ref in refs]
    assert all(run.command is not None and not np.allclose(run.command, run.u) for run in runs)
    logs = [Log(f"run{j}", run.t, run.theta, u=run.command) for j, run in enumerate(runs)]
    res = fit_parameters(model, params, logs, list(TRUTH), init=START,
                         controller=Controller(**loop))
    for key, value in TRUTH.items():
        assert res.estimates[key].value == pytest.approx(value, rel=1e-6)
    assert res.converged and max(res.rms_deg) < 1e-5
    assert res.to_dict()["loop"] == {"kind": "sampled", "sample_time_s": 0.01, "delay_s": 0.015,
                                     "valve_tau_s": 0.02, "integrator": integrator}
    # without the delay and the lag the same logs are not fitted as well: they matter
    plain = fit_parameters(model, params, logs, list(TRUTH), init=START,
                           controller=Controller(sample_time=0.01))
    assert max(plain.rms_deg) > 100 * max(res.rms_deg)


def test_a_fit_knows_when_the_model_does_not_describe_the_logs(model, tmp_path, capsys):
    """Freeing the inertia alone while the muscle damping is 40 % off: the residuals are far
    from white (Ljung-Box) and the fit says so, in its result, its JSON and its text; with
    both parameters free, on the same logs and on two more seeds, the residuals are white and
    of the logs' own noise (estimated from θ alone, against the 0.2 deg added)."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01, duration=9.99)
    logs = _logs(runs, "u", 0.2, np.random.default_rng(1))
    wrong = fit_parameters(model, apply_overrides(params, {"biceps.viscous": 60.0}), logs,
                           ["dynamics.inertia"])
    assert not wrong.adequate and wrong.to_dict()["adequate"] is False
    for lg in wrong.logs:
        assert lg["residuals"]["p_value"] < 1e-10 and not lg["residuals"]["adequate"]
    for seed in (1, 2, 3):
        right = fit_parameters(model, params, _logs(runs, "u", 0.2, np.random.default_rng(seed)),
                               list(TRUTH), init=START)
        assert right.adequate, right.logs
        for lg in right.logs:
            assert lg["residuals"]["noise_deg"] == pytest.approx(0.2, rel=0.15)
            assert lg["residuals"]["rms_over_noise"] == pytest.approx(1.0, abs=0.2)
    path = _write(tmp_path / "log.csv", "t,theta_deg,u",
                  zip(logs[0].t, np.rad2deg(logs[0].theta), logs[0].u))
    argv = ["fit", str(path), "--preset", "bonnaud2015-rig", "--set", "biceps.viscous=60",
            "--free", "dynamics.inertia"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["adequate"] is False
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"warning: {path}: the model does not describe this log: its residuals are not " \
        f"white" in out and "are too narrow" in out


@pytest.mark.parametrize("column, values, match", [
    ("theta_deg", lambda th, u: np.deg2rad(th), r"theta_deg stays within \+-pi .* in radians"),
    ("theta_deg", lambda th, u: th + 200.0, r"theta_deg runs from .* outside the reachable range"),
    ("u", lambda th, u: u * 4e5, r"u runs from .* outside the control's range \[0, 1\] - "
     r"\(a pressure\? u is the normalised control"),
])
def test_logs_in_the_wrong_unit_are_refused_by_name(model, tmp_path, capsys, column, values,
                                                    match):
    """A log whose θ is in radians, or whose u is a pressure in Pa, is refused before any
    fitting, naming the column (it ended in LinAlgError)."""
    import re
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01, duration=2.0)
    run = runs[0]
    th, u = np.rad2deg(run.theta), run.u
    cols = {"theta_deg": th, "u": u}
    cols[column] = values(th, u)
    path = _write(tmp_path / "log.csv", "t,theta_deg,u", zip(run.t, cols["theta_deg"],
                                                              cols["u"]))
    assert main(["fit", str(path), "--preset", "bonnaud2015-rig", "--free",
                 "dynamics.inertia"]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    with pytest.raises(DataError, match=match):
        fit_parameters(model, params, [read_log(path)], ["dynamics.inertia"])


def test_options_a_log_of_u_does_not_use_are_refused(model, tmp_path, capsys):
    """--k-i (the gain of a simulated controller) and --sample-time without a delay or valve
    lag do nothing to a log of u: refused, not ignored."""
    params, runs = _runs(model, preset("bonnaud2015-rig"), sample_time=0.01, duration=2.0)
    run = runs[0]
    path = _write(tmp_path / "log.csv", "t,theta_deg,u",
                  zip(run.t, np.rad2deg(run.theta), run.u))
    base = ["fit", str(path), "--preset", "bonnaud2015-rig", "--free", "dynamics.inertia"]
    assert main([*base, "--k-i", "0.1"]) == 2
    assert "--k-i is the gain of a simulated controller" in capsys.readouterr().err
    assert main([*base, "--sample-time", "0.01"]) == 2
    assert "--sample-time has no effect on logs of u" in capsys.readouterr().err
    assert main([*base, "--sample-time", "0.01", "--delay", "0.01"]) == 0
