"""Benchmark: the sampled loop's margins and tuning, against python-control in the same run.

On the rig preset (Ts = 10 ms, 15 ms of delay, a 20 ms valve lag) at 25 angles:
``kitune.tuning.sampled.sampled_margins`` (every crossover, exact, δ-form) against
python-control's ``c2d`` + ``stability_margins(method="poly")`` on the same discrete loop
(integer delay only: 20 ms), and ``sampled_gain`` (the safe gain on a 25 × 3 grid, bounds in
closed form) against the continuous ``choose_integral_gain`` (verified) on the same domain;
then the sampled gain verified on the dense grid (``verify=True``: >= 10^4 points, the tightest
recomputed by ``sampled_margins``) against the same continuous tuning with its verification
(10^4 points, python-control on the tightest). Printed: seconds and ratios, and the largest
GM difference between the two margin routes.
Run: ``python benchmarks/bench_sampled.py``.
"""

import math
import time
import warnings

import control as ct
import numpy as np

from kitune.symbolic import build_actuator_model, preset
from kitune.tuning.analysis import operating_loop
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.sampled import SampledLoop, sampled_gain, sampled_margins
from kitune.tuning.design import Requirements


def main():
    model = build_actuator_model()
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements.from_params(params)
    k = 0.125
    ops = [operating_loop(model, params, th, k)
           for th in np.linspace(domain.theta_lo, domain.theta_hi, 25)]
    ts, delay = 0.01, 0.02
    t0 = time.perf_counter()
    ours = [sampled_margins(SampledLoop(op.a2, op.a1, op.b0, k, ts, delay)) for op in ops]
    ours_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    theirs = []
    warnings.simplefilter("ignore", RuntimeWarning)   # python-control's polyval near z = 1
    for op in ops:
        L = (ct.tf([ts * k], [1.0, -1.0], ts) * ct.c2d(ct.tf([op.b0], [1.0, op.a2, op.a1]), ts)
             * ct.tf([1.0], [1.0] + [0.0] * round(delay / ts), ts))
        theirs.append(ct.stability_margins(L, method="poly"))
    theirs_s = time.perf_counter() - t0
    gm_diff = max(abs(m.gain_margin / t[0] - 1) for m, t in zip(ours, theirs))
    print(f"sampled margins at {len(ops)} angles: kitune {ours_s:.3f} s, python-control "
          f"(c2d + stability_margins poly) {theirs_s:.3f} s, ratio {ours_s / theirs_s:.2f}; "
          f"largest GM difference {gm_diff:.2g} relative")
    choose_integral_gain(model, params, domain, req, verify=False)  # warm the graph
    t0 = time.perf_counter()
    cont = choose_integral_gain(model, params, domain, req)
    cont_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    got = sampled_gain(model, params, domain, req, cont.k_i, sample_time=ts, delay=0.015,
                       valve_tau=0.02)
    samp_s = time.perf_counter() - t0
    print(f"safe gain: continuous (verified) {cont.k_i:.6g} in {cont_s:.3f} s; sampled "
          f"(Ts {ts:g} s, delay 0.015 s, valve 0.02 s, {got.grid_points} points) "
          f"{got.k_i:.6g} in {samp_s:.3f} s, ratio {samp_s / cont_s:.2f}; all met: "
          f"{got.all_met}, binding {got.binding} at {got.worst_theta_deg:.4g} deg")
    assert math.isfinite(got.k_i) and got.all_met
    # issue 22: the sampled gain verified as densely as the continuous one, in its budget
    t0 = time.perf_counter()
    dense = sampled_gain(model, params, domain, req, cont.k_i, sample_time=ts, delay=0.015,
                         valve_tau=0.02, verify=True)
    dense_s = time.perf_counter() - t0
    v = dense.verified
    print(f"sampled gain verified densely: {dense.k_i:.6g} in {dense_s:.3f} s "
          f"({v.grid_points} points, the {v.cross_checked} tightest recomputed by "
          f"sampled_margins: GM within {v.max_gain_margin_difference:.2g} relative, PM within "
          f"{v.max_phase_margin_difference_deg:.2g} deg), against the continuous gain "
          f"verified ({cont.verified.grid_points} points, python-control on "
          f"{cont.verified.python_control_points}) in "
          f"{cont_s:.3f} s: ratio {dense_s / cont_s:.2f} (the budget issue 22 sets is "
          f"tune --sample-time's, bench_commands.py)")
    assert dense.all_met and v.grid_points >= 10_000


if __name__ == "__main__":
    main()
