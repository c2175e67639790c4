"""Benchmark: kitune sweep's 10^4 samples of margins and reach, serial against two local
processes and against a two-worker Dask LocalCluster (target: >= 1.7x on a 2-core machine),
and the per-sample cost against a loop calling kitune once per sample.

The Dask figure is given twice: with the cluster's start (what ``--dask local:2`` costs) and
on a cluster already running (what a long sweep sees). Run:
``python benchmarks/bench_sweep.py [--samples N]``.
"""

import argparse
import time

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    n = parser.parse_args().samples
    from kitune.symbolic import apply_overrides, build_actuator_model, preset
    from kitune.symbolic.statics import reachable_range
    from kitune.tuning.design import Requirements, tuning_domain
    from kitune.tuning.sweep import N_THETA, plan_sweep, run_sweep
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements()
    plan = plan_sweep(params, {"geometry.b": "normal(0.07,0.002)",
                               "dynamics.viscous": "uniform(0.3,0.8)"}, samples=n, seed=0,
                      k_i=0.12, compute=("reach", "margins"))
    # warm: the model built, and the batches' kernel compiled into the disk cache (the first
    # sweep in a fresh cache compiles it after 0.5 s interpreted)
    run_sweep(params, plan, domain, req)

    def timed(**kw):
        t0 = time.perf_counter()
        res = run_sweep(params, plan, domain, req, **kw)
        return time.perf_counter() - t0, res
    serial, ref = timed()
    procs, res = timed(workers=2)
    assert all(np.array_equal(ref.columns[k], res.columns[k]) for k in ref.columns)
    dask_cold, res = timed(dask="local:2")
    assert all(np.array_equal(ref.columns[k], res.columns[k]) for k in ref.columns)
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        timed(dask=client)   # the workers import kitune and build the model once
        dask_warm, res = timed(dask=client)
    model = build_actuator_model()
    theta = np.linspace(domain.theta_lo, domain.theta_hi, N_THETA)
    m = 200
    t0 = time.perf_counter()
    for row in plan.table[:m]:
        p = apply_overrides(params, dict(zip(plan.keys, map(float, row))))
        reachable_range(p)
        for y in (domain.y_lo, domain.y_hi):
            model.evaluate(["gain_margin", "phase_margin_deg", "damping_min", "decay_rate"],
                           theta, p, k_i=0.12, vary={domain.vary_name: y}, check=False)
    loop = (time.perf_counter() - t0) / m
    target = 1.7
    for name, t in (("two local processes", procs), ("Dask LocalCluster, with its start",
                                                     dask_cold),
                    ("Dask LocalCluster, running", dask_warm)):
        ratio = serial / t
        print(f"{n} samples: serial {serial:.2f} s, {name} {t:.2f} s: {ratio:.2f}x (target >= "
              f"{target}x: {'met' if ratio >= target else 'NOT met'})")
    print(f"per sample: sweep {1e6 * serial / n:.0f} us serial; a loop calling kitune once per "
          f"sample (apply_overrides, reachable_range, model.evaluate) {1e6 * loop:.0f} us: "
          f"{loop / (serial / n):.0f}x")


if __name__ == "__main__":
    main()
