"""The fit of dry friction (docs/model.md, "Identification with dry friction"): logs of an
independent event-driven integration and of kitune's sampled loop give the friction levels
back, noisy logs' intervals cover them, and the logs it cannot simulate are refused."""

import json
import math

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import Controller, apply_overrides, preset
from kitune.tuning.identify import Log, fit_parameters
from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop

from .test_friction import FRICTION, _retyped_stick_slip
from .test_simulate import LIGHT

RIG_FRICTION = ["dynamics.coulomb=0.05", "dynamics.stiction=0.1", "dynamics.stribeck_speed=0.02"]


def test_a_log_of_the_retyped_stick_slip_integration(model):
    """A step of the paper's joint with Coulomb, stiction, Stribeck and the muscles' friction,
    integrated by the test's own event-driven DOP853 route (8 break-aways in 8 s): the fit
    returns the joint's Coulomb level and the biceps' friction to 1e-6 relative."""
    params = apply_overrides(preset(), LIGHT + FRICTION)
    k_i, target, th0 = 0.15, math.radians(60), math.radians(45)
    t = np.arange(0, 801) * 0.01
    u0 = float(simulate_closed_loop(model, params, k_i, Reference("step", target=target),
                                    duration=0.01, theta0=th0).u[0])
    theta, stuck = _retyped_stick_slip(params, k_i, target, [th0, 0.0, u0], t[-1], t)
    assert stuck.shape[0] >= 4
    log = Log("retyped", t, theta, theta_ref=np.full(t.size, target))
    start = apply_overrides(params, ["dynamics.coulomb=0.04", "biceps.dry_friction=1.6"])
    res = fit_parameters(model, start, [log], ["dynamics.coulomb", "biceps.dry_friction"],
                         k_i=k_i)
    assert res.estimates["dynamics.coulomb"].value == pytest.approx(0.05, rel=1e-6)
    assert res.estimates["biceps.dry_friction"].value == pytest.approx(2.0, rel=1e-6)
    assert res.converged and max(res.rms_deg) < 1e-5


def _rig_logs(model, k_i, duration=3.0):
    """A step up and a step down of the rig with friction under a sampled controller (Ts
    10 ms), the commands logged, as kitune simulate runs the loop."""
    params = apply_overrides(preset("bonnaud2015-rig"), RIG_FRICTION)
    settings = SimulationSettings(sample_time=0.01, rtol=1e-10, atol=1e-12)
    runs = [simulate_closed_loop(model, params, k_i, Reference("step", math.radians(b)),
                                 duration=duration, output_rate=100.0, theta0=math.radians(a),
                                 settings=settings) for a, b in ((30, 60), (60, 35))]
    return params, runs


def test_commands_of_a_hunting_sampled_loop_give_the_friction_levels(model):
    """Logs of the commands of a loop that hunts (k_I four times the tuned gain): noise-free,
    the Coulomb and stiction levels to 1e-6 relative; with 0.02 deg of noise (started from
    there), 95 % intervals that hold the truth and residuals the check calls white."""
    params, runs = _rig_logs(model, 0.5, duration=2.5)
    assert all(len(run.stick_slip.breakaways) >= 2 for run in runs)
    keys = ["dynamics.coulomb", "dynamics.stiction"]
    start = apply_overrides(params, ["dynamics.coulomb=0.04", "dynamics.stiction=0.12"])
    rng = np.random.default_rng(3)
    for noise in (0.0, 0.02):
        logs = [Log(f"step{j}", run.t, run.theta + np.deg2rad(rng.normal(0, noise, run.t.size)),
                    u=run.command) for j, run in enumerate(runs)]
        res = fit_parameters(model, start, logs, keys, controller=Controller(sample_time=0.01))
        assert res.converged
        for key, truth in zip(keys, (0.05, 0.1)):
            est = res.estimates[key]
            if noise == 0.0:
                assert est.value == pytest.approx(truth, rel=1e-6)
                start = res.params
            else:
                assert est.ci95[0] < truth < est.ci95[1]
                assert 0 < est.stderr < 0.05 * truth
        if noise:
            assert res.adequate and max(res.rms_deg) == pytest.approx(noise, rel=0.15)


def test_the_last_stage_stops_at_a_fraction_of_the_standard_errors():
    """The last stage's xtol from the stage before's Gauss-Newton standard errors, against
    s² diag((JᵀJ)⁻¹) computed directly: 1e-4 of the smallest over |x|, never below the floor
    nor above the shorter stages' 1e-8, and the floor where J leaves an unknown undetermined
    or there are no more residuals than unknowns."""
    from scipy.optimize import OptimizeResult
    from kitune.tuning.identify._friction import _START_TOLERANCES, _last_xtol
    rng = np.random.default_rng(5)
    jac = rng.normal(size=(400, 4)) * [30.0, 2.0, 500.0, 80.0]
    x = np.array([1.02, 0.97, 0.61, 1.05])
    cost = 0.5 * 400 * 0.02**2   # residuals of 0.02 deg rms
    sigma = np.sqrt(2 * cost / (400 - 4) * np.diag(np.linalg.inv(jac.T @ jac)))
    expected = 1e-4 * sigma.min() / np.linalg.norm(x)
    assert 1e-12 < expected < _START_TOLERANCES[0]
    assert _last_xtol(OptimizeResult(jac=jac, cost=cost, x=x), 1e-12) == pytest.approx(
        expected, rel=1e-9)
    # residuals of 2 deg: capped at 1e-8; of 1e-9 deg (noise-free): the floor
    assert _last_xtol(OptimizeResult(jac=jac, cost=0.5 * 400 * 2.0**2, x=x), 1e-12) == 1e-8
    assert _last_xtol(OptimizeResult(jac=jac, cost=0.5 * 400 * 1e-18, x=x), 1e-12) == 1e-12
    flat = jac.copy()
    flat[:, 3] = flat[:, 2] * 2.0   # two unknowns the residuals cannot tell apart
    assert _last_xtol(OptimizeResult(jac=flat, cost=1.0, x=x), 1e-12) == 1e-12
    assert _last_xtol(OptimizeResult(jac=jac[:4], cost=1.0, x=x), 1e-12) == 1e-12


def test_the_difference_jacobian_is_scipys_dense_one():
    """The fit's Jacobian, the logs' starts perturbed together, against least_squares' own
    2-point one (scipy's dense forward differences at the same relative step): the same
    numbers bit for bit, in the same memory order, from three evaluations instead of four
    (the two logs' starts share one), the residuals at the point taken from the last
    evaluation, and at a bound the step turned inwards as scipy turns it."""
    from scipy.optimize._numdiff import approx_derivative
    from kitune.tuning.identify._friction import _DIFF_STEP, _differenced, _structure
    a, calls = np.random.default_rng(7).normal(size=(2, 5, 2)), []

    def residuals(x):   # two "logs" of 5 rows: both read the two parameters, each its start
        calls.append(x.copy())
        return np.concatenate([np.sin(a[i] @ x[:2]) * x[2 + i] ** 3 + np.exp(x[:2].sum())
                               for i in range(2)])
    bounds = (np.array([0.5, 0.2, -np.inf, -np.inf]), np.array([1.5, 1.0, np.inf, np.inf]))
    fun, jac = _differenced(residuals, _structure(2, np.cumsum([2, 1, 1]), [5, 5]), bounds)
    for x in (np.array([1.02, 0.6, 0.61, -1.05]), np.array([1.2, 1.0, -0.3, 2.0])):
        f0 = fun(x)
        calls.clear()
        got = jac(x)
        assert len(calls) == 3
        dense = approx_derivative(residuals, x, method="2-point", rel_step=_DIFF_STEP, f0=f0,
                                  bounds=bounds)
        assert np.array_equal(got, dense) and got.flags.f_contiguous == dense.flags.f_contiguous
    stepped = [c for c in calls[:3] if c[1] != 1.0]   # the second at its upper bound 1.0
    assert len(stepped) == 1 and stepped[0][1] < 1.0


def test_the_fit_command_with_friction(model, tmp_path, capsys):
    """kitune fit on a joint with friction: the estimates from CSV files, the method named,
    --tune on the fitted joint (friction is not in the linear margins: said), and a reference
    log of a sampled controller refused (exit 2) with what to log instead."""
    params, runs = _rig_logs(model, 0.125, duration=2.0)
    paths = []
    for j, run in enumerate(runs):
        path = tmp_path / f"log{j}.csv"
        rows = "\n".join(f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in
                         zip(run.t, np.rad2deg(run.theta), run.command))
        path.write_text("t,theta_deg,u\n" + rows + "\n", encoding="utf-8")
        paths.append(str(path))
    base = ["fit", *paths, "--preset", "bonnaud2015-rig", "--sample-time", "0.01"]
    sets = [f"--set={s}" for s in RIG_FRICTION]
    argv = ["fit", *paths, "--preset", "bonnaud2015-rig", *sets, "--free",
            "dynamics.coulomb", "--init", "dynamics.coulomb=0.045", "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["estimates"]["dynamics.coulomb"]["value"] == pytest.approx(0.05, rel=1e-6)
    assert "stick-slip simulator" in data["message"]
    assert main(argv[:-1] + ["--tune"]) == 0
    out = capsys.readouterr().out
    assert "dynamics.coulomb: dry friction, not part of the linear loop's margins" in out
    ref = tmp_path / "ref.csv"
    ref.write_text("t,theta_deg,theta_ref_deg\n" + "\n".join(
        f"{a:.17g},{b:.17g},60" for a, b in zip(runs[0].t, np.rad2deg(runs[0].theta))) + "\n")
    assert main([*base[:1], str(ref), *base[-4:], *sets, "--free", "dynamics.coulomb",
                 "--k-i", "0.125"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "log the commands u" in err and "Traceback" not in err
    assert params.dry_friction
