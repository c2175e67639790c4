"""Benchmark: certifying GM and the decay rate over θ × inertia on the default preset.

The default preset (bonnaud2015-fig6) at its tuned gain, over θ ∈ [20, 140]° × I ∈ [I, 5I]:
``kitune.tuning.certify.certify`` proves GM >= 2 and a decay rate >= 90 % of the sampled
minimum, refining each bound to within 0.1 % of the sampled minimum (target: <= 5 s in all).
Printed: boxes, seconds and the certified gap per requirement, and the time against a baseline
measured in the same run: the same domain sampled on a 241 × 41 grid by the closed form
(model.evaluate), which proves nothing between its points.
Run: ``python benchmarks/bench_certify.py``.
"""

import time

import numpy as np

from kitune.symbolic import build_actuator_model, preset
from kitune.tuning.certify import certify
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.design import Requirements


def main():
    model = build_actuator_model()
    params = preset("bonnaud2015-fig6")
    domain = tuning_domain(params)
    k = choose_integral_gain(model, params, domain, Requirements.from_params(params),
                             verify=False).k_i
    th = np.linspace(domain.theta_lo, domain.theta_hi, 241)
    t0 = time.perf_counter()
    decay = []
    for inertia in np.linspace(domain.y_lo, domain.y_hi, 41):
        decay.append(model.evaluate("decay_rate", th, params, k_i=k,
                                    vary={"inertia": np.full(th.size, inertia)}).min())
    grid_s = time.perf_counter() - t0
    levels = {"gain_margin": 2.0, "decay_rate": 0.9 * min(decay)}
    certify(model, params, k, domain, {"gain_margin": 1.0}, max_boxes=20)  # warm the graph
    t0 = time.perf_counter()
    cert = certify(model, params, k, domain, levels)
    seconds = time.perf_counter() - t0
    print(f"certify GM >= 2 and decay >= {levels['decay_rate']:.4g} 1/s over theta in "
          f"[20, 140] deg x I in [{domain.y_lo:g}, {domain.y_hi:g}] kg m^2 at k_I = {k:.6g}")
    for r in cert.requirements:
        print(f"  {r.name:12s} {r.status:10s} proven >= {r.lower_bound:.6g}, sampled min "
              f"{r.sampled_min:.6g}, gap {100 * r.gap:.3f} %, {r.boxes} boxes, "
              f"{r.seconds:.2f} s")
    print(f"total {seconds:.2f} s (target <= 5 s: {'met' if seconds <= 5 else 'NOT met'}); "
          f"baseline, the 241 x 41 closed-form grid: {grid_s:.3f} s, ratio "
          f"{seconds / grid_s:.0f}x for a proof instead of samples")


if __name__ == "__main__":
    main()
