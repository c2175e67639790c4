"""kitune sweep: the vectorised batches against a direct loop over kitune calls, serial = local
processes = a two-worker Dask LocalCluster, a worker killed during a run, an interrupted run
resumed, and bad input (exit 2, one message, nothing written)."""

import json
import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, preset
from kitune.symbolic.statics import reachable_range
from kitune.tuning.design import Requirements, tuning_domain
from kitune.tuning.sweep import BATCH_SIZE, N_THETA, plan_sweep, run_sweep

VARY = {"geometry.b": "normal(0.07,0.002)", "dynamics.viscous": "uniform(0.3,0.8)"}
K_I = 0.12


@pytest.fixture(scope="module")
def rig():
    params = preset("bonnaud2015-rig")
    return params, tuning_domain(params), Requirements()


@pytest.fixture(scope="module")
def serial(rig):
    params, domain, req = rig
    plan = plan_sweep(params, VARY, samples=3 * BATCH_SIZE, seed=7, k_i=K_I)
    return plan, run_sweep(params, plan, domain, req)


def test_the_batches_are_a_direct_loop_over_kitune_calls(model, rig, serial):
    """60 samples recomputed one by one (their parameter set through apply_overrides, the
    reach by reachable_range, the margins by model.evaluate on the same grid): equal to 1e-12;
    the yield and rank correlations of those columns are the sweep's."""
    params, domain, req = rig
    plan, res = serial
    theta = np.linspace(domain.theta_lo, domain.theta_hi, N_THETA)
    picks = np.linspace(0, plan.n - 1, 60).astype(int)
    for i in picks:
        p = apply_overrides(params, dict(zip(plan.keys, map(float, plan.table[i]))))
        rr = reachable_range(p)
        assert res.columns["reach_deg"][i] == pytest.approx(rr.theta_max_deg, abs=1e-10)
        gm, pm = math.inf, math.inf
        for y in (domain.y_lo, domain.y_hi):
            v = model.evaluate(["gain_margin", "phase_margin_deg"], theta, p, k_i=K_I,
                                     vary={domain.vary_name: y}, check=False)
            gm, pm = min(gm, float(np.min(v["gain_margin"]))), \
                min(pm, float(np.min(v["phase_margin_deg"])))
        assert res.columns["gain_margin_min"][i] == pytest.approx(gm, rel=1e-12)
        assert res.columns["phase_margin_deg_min"][i] == pytest.approx(pm, rel=1e-12)
        meets = (rr.theta_max >= domain.theta_hi and gm >= req.gain_margin
                 and pm >= req.phase_margin_deg)
        assert bool(res.columns["meets"][i]) == meets
    assert res.summary["yield"] == pytest.approx(float(np.mean(res.columns["meets"])))
    lo, hi = res.summary["yield_ci95"]
    assert lo < res.summary["yield"] < hi
    rho = spearmanr(res.columns["geometry.b"], res.columns["reach_deg"]).statistic
    row = next(r for r in res.summary["sensitivity"]
               if r["quantity"] == "reach_deg" and r["parameter"] == "geometry.b")
    assert row["rank_correlation"] == pytest.approx(rho, abs=1e-12)
    # the reach depends on b alone: b explains it (the binned estimate, 20 bins), viscosity not
    assert row["sobol_first"] > 0.9
    assert next(r for r in res.summary["sensitivity"] if r["quantity"] == "reach_deg" and
                r["parameter"] == "dynamics.viscous")["sobol_first"] < 0.05


def test_a_sampled_controller_sweeps_the_sampled_loop(model, rig):
    """With a sampled controller (Ts 10 ms, delay 10 ms, valve 20 ms) two samples recomputed
    one by one: the smallest GM and PM over the 41 x 2 points by sampled_margins (scipy's
    matrix exponential and root-finding, point by point) within 1e-7, and the gain equal to
    sampled_gain's on the same grid to 1e-12."""
    from kitune.symbolic import Controller
    from kitune.tuning.analysis import operating_loop
    from kitune.tuning.sampled import SampledLoop, loop_settings, sampled_gain, sampled_margins
    params, domain, req = rig
    controller = Controller(0.01, 0.01, 0.02)
    settings = loop_settings(controller)
    plan = plan_sweep(params, {"geometry.b": "uniform(0.066,0.07)"}, samples=2, seed=2,
                      k_i=K_I, controller=controller)
    res = run_sweep(params, plan, domain, req)
    theta = np.linspace(domain.theta_lo, domain.theta_hi, N_THETA)
    for i in range(plan.n):
        p = apply_overrides(params, {"geometry.b": float(plan.table[i, 0])})
        gm = pm = math.inf
        for y in (domain.y_lo, domain.y_hi):
            for th in theta:
                op = operating_loop(model, p, th, K_I, inertia=y)
                m = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, K_I, **settings))
                gm = min(gm, m.gain_margin)
                pm = min(pm, min(m.phase_margins_deg, default=math.inf))
        assert res.columns["gain_margin_min"][i] == pytest.approx(gm, rel=1e-7)
        assert res.columns["phase_margin_deg_min"][i] == pytest.approx(pm, abs=1e-7)
        tuned = sampled_gain(model, p, domain, req, K_I, n_theta=N_THETA, n_load=2, **settings)
        assert res.columns["gain"][i] == pytest.approx(tuned.k_i, rel=1e-12)


def test_the_same_seed_gives_the_same_results_on_processes_and_dask(rig, serial):
    """Two local processes and a two-worker Dask LocalCluster return the serial run's every
    number, exactly."""
    params, domain, req = rig
    plan, base = serial
    for kw in ({"workers": 2}, {"dask": "local:2"}):
        res = run_sweep(params, plan, domain, req, **kw)
        assert set(res.columns) == set(base.columns)
        for key, values in base.columns.items():
            np.testing.assert_array_equal(res.columns[key], values, err_msg=f"{kw} {key}")


def test_a_worker_killed_during_the_run_loses_no_sample(rig, serial, tmp_path):
    """A LocalCluster of two workers, one killed as the first of three batches is written: Dask
    reruns its work elsewhere, and every sample is present exactly once, with the serial run's
    values."""
    import os
    import signal

    from distributed import Client, LocalCluster
    params, domain, req = rig
    plan, ref = serial
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        killed = []

        pids = client.run(os.getpid)

        def kill_one(text):
            if not killed:   # SIGKILL one worker's process: its nanny starts a new one
                worker = sorted(pids)[0]
                killed.append(worker)
                os.kill(pids[worker], signal.SIGKILL)
        res = run_sweep(params, plan, domain, req, dask=client,
                        out=tmp_path / "killed.parquet", progress=kill_one)
    assert killed
    np.testing.assert_array_equal(res.columns["sample"], np.arange(plan.n))
    for key, values in ref.columns.items():
        np.testing.assert_array_equal(res.columns[key], values)


def test_an_interrupted_run_resumes_without_recomputing(rig, serial, tmp_path):
    """A run stopped after two of its three batches leaves them on disk; --resume computes the
    third only, and the results are the uninterrupted run's."""
    params, domain, req = rig
    plan, ref = serial
    out = tmp_path / "run.csv"
    seen = []

    def stop_after_two(text):
        seen.append(text)
        if len(seen) == 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_sweep(params, plan, domain, req, out=out, progress=stop_after_two)
    assert len(list(out.glob("batch-*.csv"))) == 2
    res = run_sweep(params, plan, domain, req, out=out, resume=True)
    assert (res.computed, res.resumed) == (1, 2)
    for key, values in ref.columns.items():
        np.testing.assert_allclose(res.columns[key], values, rtol=1e-15, atol=0)


def test_a_design_grid_is_a_factorial_with_exact_sobol_indices(rig):
    """grid(lo,hi,n) crossed with the draws: every grid level appears once per draw, and the
    first-order index of a grid parameter is computed over its levels."""
    params, domain, req = rig
    plan = plan_sweep(params, {"geometry.b": "grid(0.066,0.074,5)",
                               "dynamics.viscous": "uniform(0.3,0.8)"}, samples=200, k_i=K_I)
    assert plan.n == 1000
    b = plan.table[:, plan.keys.index("geometry.b")]
    assert sorted(set(np.round(b, 12))) == list(np.round(np.linspace(0.066, 0.074, 5), 12))
    res = run_sweep(params, plan, domain, req)
    row = next(r for r in res.summary["sensitivity"]
               if r["quantity"] == "reach_deg" and r["parameter"] == "geometry.b")
    assert row["sobol_first"] == pytest.approx(1.0, abs=1e-12)  # the reach is b's alone


def test_the_distributions_have_the_moments_they_name(rig):
    """20 000 draws: a lognormal(mean, sd) of the value itself and a fit's multivariate normal
    (estimates, standard errors, correlation) have those moments, within 4 standard errors of
    each estimate of them."""
    params, _, _ = rig
    n = 20_000
    fit = {"keys": ["dynamics.viscous", "dynamics.inertia"],
           "estimates": {"dynamics.viscous": {"value": 0.5, "stderr": 0.02},
                         "dynamics.inertia": {"value": 0.05, "stderr": 0.002}},
           "correlation": [[1.0, -0.6], [-0.6, 1.0]]}
    plan = plan_sweep(params, {"geometry.b": "lognormal(0.07,0.003)"}, samples=n, seed=11,
                      from_fit=fit, k_i=K_I, compute=("reach",))
    assert plan.keys == ("dynamics.viscous", "dynamics.inertia", "geometry.b")
    b = plan.table[:, 2]
    assert abs(b.mean() - 0.07) < 4 * 0.003 / math.sqrt(n)
    assert abs(b.std() - 0.003) < 4 * 0.003 / math.sqrt(2 * n) * 1.5   # lognormal kurtosis
    v, i = plan.table[:, 0], plan.table[:, 1]
    assert abs(v.mean() - 0.5) < 4 * 0.02 / math.sqrt(n)
    assert abs(i.std() - 0.002) < 4 * 0.002 / math.sqrt(2 * n)
    assert abs(np.corrcoef(v, i)[0, 1] + 0.6) < 4 * (1 - 0.36) / math.sqrt(n)


def test_certified_is_certify_at_the_gain(model, rig):
    """compute=certified proves each sample with certify: a small gain is proven for all
    three joints; at 3.5 times the rig's tuned gain (GM 2 violated) none is."""
    params, domain, req = rig
    for k, expected in ((0.02, True), (0.45, False)):
        plan = plan_sweep(params, {"geometry.b": "uniform(0.068,0.072)"}, samples=3, seed=1,
                          k_i=k, compute=("reach", "certified"))
        res = run_sweep(params, plan, domain, req)
        assert list(res.columns["certified"]) == [expected] * 3
        assert res.summary["certified_fraction"] == float(expected)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_command_writes_parquet_and_json(capsys, tmp_path):
    import pyarrow.parquet as pq
    out, figure = tmp_path / "s.parquet", tmp_path / "s.png"
    code, text, err = run(capsys, "sweep", "--preset", "bonnaud2015-rig", "--vary",
                          "geometry.b=normal(0.07,0.002)", "--samples", "1500", "--k-i", "0.12",
                          "--out", str(out), "--figure", str(figure), "--json")
    assert code == 0, err
    data = json.loads(text)
    assert data["samples"] == 1500 and data["batches_computed"] == 2
    assert 0 <= data["yield_ci95"][0] <= data["yield"] <= data["yield_ci95"][1] <= 1
    tables = [pq.read_table(f) for f in sorted(out.glob("batch-*.parquet"))]
    assert sum(t.num_rows for t in tables) == 1500
    assert {"sample", "geometry.b", "reach_deg", "gain", "gain_margin_min", "meets"} <= set(
        tables[0].column_names)
    assert figure.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, match", [
    (["--vary", "geometry.q=uniform(0,1)"], "geometry.q"),
    (["--vary", "biceps.law=uniform(0,1)"], "vary biceps.law"),
    (["--vary", "geometry.b=normal(0.07)"], "expected uniform(lo,hi)"),
    (["--vary", "geometry.b=normal(0.07,0.05)"], "samples have"),
    (["--vary", "geometry.b=uniform(0.06,0.08)", "--dask", "tcp://127.0.0.1:9"],
     "no scheduler answers"),
    (["--vary", "geometry.b=uniform(0.06,0.08)", "--compute", "reach,speed"], "compute"),
    (["--vary", "geometry.b=uniform(0.06,0.08)", "--resume"], "--resume"),
])
def test_bad_input_is_one_message_and_exit_2(capsys, tmp_path, monkeypatch, argv, match):
    from kitune.tuning.sweep import _sweep
    # nothing listens on port 9: the same message after half a second of retries as after 5
    monkeypatch.setattr(_sweep, "SCHEDULER_TIMEOUT_S", 0.5)
    out = tmp_path / "bad.parquet"
    extra = [] if "--resume" in argv else ["--out", str(out)]
    code, _, err = run(capsys, "sweep", "--preset", "bonnaud2015-rig", "--samples", "100",
                       "--k-i", "0.12", *argv, *extra)
    assert code == 2 and match in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_an_existing_folder_is_not_written_over(capsys, tmp_path):
    out = tmp_path / "mine.csv"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, _, err = run(capsys, "sweep", "--preset", "bonnaud2015-rig", "--samples", "10",
                       "--k-i", "0.12", "--vary", "geometry.b=uniform(0.06,0.08)", "--out",
                       str(out))
    assert code == 2 and "--resume" in err
    assert [f.name for f in out.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("module, argv", [("pyarrow", ["--out", "x.parquet"]),
                                          ("distributed", ["--dask", "local:2"])])
def test_a_missing_extra_is_named(capsys, tmp_path, monkeypatch, module, argv):
    """Without pyarrow (Parquet) or distributed (--dask): one message naming kitune[scale]."""
    import sys
    monkeypatch.setitem(sys.modules, module, None)   # import now raises ImportError
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "sweep", "--preset", "bonnaud2015-rig", "--samples", "10",
                       "--k-i", "0.12", "--vary", "geometry.b=uniform(0.06,0.08)", *argv)
    assert code == 2 and "pip install 'kitune[scale]'" in err, err
    assert list(tmp_path.iterdir()) == []

