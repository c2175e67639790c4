"""Benchmark: the robust-gain search against a brute-force python-control grid search.

Default preset, GM >= 2 and PM >= 30 deg over [20, 140] deg × [I_link, 5 I_link]. Prints the
search time (imports and verification excluded; target <= 0.5 s) and its ratio to a brute
force that bisects python-control's margins at every point of a grid (each point to 1e-5
relative) and refines the grid until two successive grids agree to 1e-4 (target >= 20x).
Then the command as a user runs it: ``kitune tune`` end to end (verification included) against
``python -c "import casadi, control, numpy"``, the imports it cannot avoid (target: at most
1 s more). Run: ``python benchmarks/bench_tune.py``.
"""

import subprocess
import sys
import time

import control as ct
import numpy as np

from kitune.symbolic import build_actuator_model, preset
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.design import Requirements


def brute_force(model, params, domain, G, P, n_theta, n_y):
    th = np.linspace(domain.theta_lo, domain.theta_hi, n_theta)
    I = np.linspace(domain.y_lo, domain.y_hi, n_y)
    best = np.inf
    for t in th:
        for i in I:
            v = model.evaluate(["coeffs", "b0"], t, params, vary={"inertia": i})
            a2, a1, _ = v["coeffs"][:, 0]
            b0 = v["b0"]
            lo, hi = 0.0, a2 * a1 / b0
            while hi - lo > 1e-5 * hi:
                mid = 0.5 * (lo + hi)
                gm, pm, *_ = ct.stability_margins(ct.tf([mid * b0], [1, a2, a1, 0]))
                lo, hi = (mid, hi) if (gm >= G and pm >= P) else (lo, mid)
            best = min(best, lo)
    return best


def main():
    model = build_actuator_model()
    params = preset()
    domain = tuning_domain(params, theta_range_deg=(20, 140),
                           inertia_max=5 * params.dynamics.inertia)
    req = Requirements(2.0, 30.0)
    t0 = time.perf_counter()
    res = choose_integral_gain(model, params, domain, req, verify=False)
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = choose_integral_gain(model, params, domain, req, verify=False)
        times.append(time.perf_counter() - t0)
    t_search = min(times)
    print(f"kitune search: {t_search:.3f} s (first call, building the IPOPT solvers: "
          f"{t_first:.3f} s); k_I = {res.k_i:.8g}; target <= 0.5 s")
    # brute force, as one would run it without knowing where the worst case lies: refine the
    # grid until two successive grids agree to 1e-4 (the only way it can know its accuracy)
    total, previous = 0.0, None
    for n in (3, 5, 9, 17, 33, 65):
        n_y = max(2, n // 4 + 1)
        t0 = time.perf_counter()
        k_bf = brute_force(model, params, domain, 2.0, 30.0, n, n_y)
        t_bf = time.perf_counter() - t0
        total += t_bf
        rel = abs(k_bf - res.k_i) / res.k_i
        print(f"brute force {n} x {n_y} grid: {t_bf:.2f} s, k_I = {k_bf:.8g}, relative "
              f"difference to kitune {rel:.1e}")
        if previous is not None and abs(k_bf - previous) <= 1e-4 * k_bf:
            break
        previous = k_bf
    print(f"brute force until converged to 1e-4: {total:.2f} s; ratio brute force / kitune: "
          f"{total / t_search:.0f}x (target >= 20)")
    print(f"(the cheapest single grid that happens to be within 1e-4, because this domain's "
          f"worst case is a corner: ratio {t_bf / t_search:.0f}x for the last grid alone)")
    t_cmd = _wall([sys.executable, "-m", "kitune", "tune"])
    t_imp = _wall([sys.executable, "-c", "import casadi, control, numpy"])
    print(f"kitune tune: {t_cmd:.2f} s; import casadi, control, numpy: {t_imp:.2f} s; beyond "
          f"the imports {t_cmd - t_imp:.2f} s (target <= 1 s); ratio {t_cmd / t_imp:.2f}")


def _wall(cmd, repeat=3):
    """Best of ``repeat`` wall times of a command [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


if __name__ == "__main__":
    main()
