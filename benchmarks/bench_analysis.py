"""Benchmark: linear analysis speed, each figure against a baseline measured in the same run.

1. margins at 10^4 angles: kitune's closed-form CasADi path vs a loop over python-control's
   ``stability_margins`` (target: >= 100x faster, identical values to 1e-6);
2. a 1000 x 1000 theta-inertia map of k_lim: kitune vs a sympy-lambdified numpy evaluation of
   the same formula on the same grid (target: no slower, and under 1 s);
3. ``kitune margins`` for 200 angles, end to end, next to ``python -c "import control"``.

Run: ``python benchmarks/bench_analysis.py [--n-angles 10000]``.
"""

import argparse
import subprocess
import sys
import time

import control as ct
import numpy as np
import sympy as sp

from kitune.symbolic import PARAM_NAMES, build_actuator_model, preset
from kitune.tuning.analysis import margin_sweep


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def lambdified_k_lim_gravity():
    """k_lim with gravity, f_v S_eff / (I f), from docs/model.md in sympy, lambdified to numpy."""
    th = sp.Symbol("theta")
    names = ("a b r l0_b f_max_b eps_max_b l0_t f_max_t eps_max_t inertia viscous mass l_g "
             "gravity mount").split()
    a, b, r, l0b, fb, eb, l0t, ft, et, inertia, fv, M, lg, grav, phi = sp.symbols(names)
    L = sp.sqrt(a**2 + b**2 + 2 * a * b * sp.cos(th))
    d = a * b * sp.sin(th) / L
    f = fb * d * (1 - (a + b - L) / (l0b * eb)) + ft * r**2 * th / (l0t * et)
    g = -ft * r**2 * th / (l0t * et)
    tau = -M * lg * grav * sp.sin(th + phi)
    df = sp.diff(f, th)
    s_eff = df * g / f - sp.diff(g, th) + df * tau / f - sp.diff(tau, th)
    fn = sp.lambdify([th] + list(sp.symbols(names)), fv * s_eff / (inertia * f), "numpy",
                     cse=True)
    return fn, names


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-angles", type=int, default=10**4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    model = build_actuator_model()
    params = preset()

    # 1. margins at many angles
    theta = np.linspace(np.deg2rad(5.0), np.deg2rad(144.0), args.n_angles)
    k_i = 1.0
    t_cf, cf = best_of(lambda: margin_sweep(model, params, theta, k_i), args.repeat)
    coeffs = model.evaluate(["coeffs", "b0"], theta, params)

    def loop():
        out = np.empty((theta.size, 2))
        for j in range(theta.size):
            a2, a1, _ = coeffs["coeffs"][j, :, 0]
            gm, pm, _, _, wgc, _ = ct.stability_margins(
                ct.tf([k_i * coeffs["b0"][j]], [1.0, a2, a1, 0.0]))
            out[j] = pm, wgc
        return out
    t_pc, pc = best_of(loop, 1)
    err = max(np.max(np.abs(cf.phase_margin_deg - pc[:, 0]) / np.abs(pc[:, 0])),
              np.max(np.abs(cf.crossover - pc[:, 1]) / pc[:, 1]))
    print(f"1. margins at {theta.size} angles: closed form {t_cf * 1e3:.1f} ms, python-control "
          f"loop {t_pc:.2f} s; speed-up {t_pc / t_cf:.0f}x (target >= 100); "
          f"max relative difference {err:.1e} (target <= 1e-6)")

    # 2. 1000 x 1000 theta-inertia map of k_lim (gravity on)
    th_grid = np.deg2rad(np.linspace(20.0, 140.0, 1000))
    i_grid = np.linspace(params.dynamics.inertia, 5 * params.dynamics.inertia, 1000)
    T, II = (np.ascontiguousarray(v.ravel()) for v in np.meshgrid(th_grid, i_grid, indexing="ij"))
    model.evaluate("k_lim_gravity", T, params, vary={"inertia": II})  # compile once
    t_k, k_map = best_of(lambda: model.evaluate("k_lim_gravity", T, params, vary={"inertia": II}),
                         args.repeat)
    fn, names = lambdified_k_lim_gravity()
    p = dict(zip(PARAM_NAMES, params.vector()))
    values = [p[n] for n in names]
    at = names.index("inertia")
    t_n, n_map = best_of(lambda: fn(T, *values[:at], II, *values[at + 1:]), args.repeat)
    err = np.max(np.abs(k_map - n_map) / np.abs(n_map))
    print(f"2. 1000x1000 theta-inertia k_lim map: kitune {t_k:.3f} s, lambdified numpy "
          f"{t_n:.3f} s; ratio {t_k / t_n:.2f} (target <= 1, and < 1 s); max relative "
          f"difference {err:.1e}")

    # 3. the command end to end
    angles = ",".join(f"{v:.3f}" for v in np.linspace(20, 140, 200))
    cmd = [sys.executable, "-m", "kitune", "margins", "--k-i", "1", "--theta-deg", angles,
           "--json"]
    t_cmd, _ = best_of(lambda: subprocess.run(cmd, check=True, capture_output=True), 3)
    t_imp, _ = best_of(lambda: subprocess.run([sys.executable, "-c", "import control"],
                                              check=True), 3)
    print(f"3. kitune margins, 200 angles: {t_cmd:.2f} s; python -c 'import control': "
          f"{t_imp:.2f} s; the rest {t_cmd - t_imp:.2f} s")


if __name__ == "__main__":
    main()
