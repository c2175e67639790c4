"""Benchmark: stiffness and k_lim at 10^6 random (θ, parameter) points, kitune vs sympy/numpy.

Prints the ratio kitune / lambdified numpy (target <= 1.0), once for the paper's model and once
for the physical rig (McKibben law on both muscles, attachment offsets, muscles in parallel and
muscle damping on, against lambdified numpy of the same formulas), and the wall time of
``kitune model --theta-deg 20,60,100`` over that of ``python -c "import casadi"`` (target <= 3).
Run: ``python benchmarks/bench_model.py [--n 1000000]``.
"""

import argparse
import subprocess
import sys
import time

import numpy as np
import sympy as sp

from kitune.symbolic import PARAM_NAMES, build_actuator_model, preset


def random_points(n, rng):
    """Random valid (θ, parameter-row) pairs around the default preset."""
    base = preset().vector()
    P = np.tile(base, (n, 1))
    col = {name: k for k, name in enumerate(PARAM_NAMES)}
    for name in ("a", "b", "r", "f_max_b", "f_max_t", "inertia", "viscous", "mass", "l_g"):
        P[:, col[name]] *= rng.uniform(0.7, 1.3, n)
    P[:, col["l0_b"]] = np.minimum(P[:, col["a"]], P[:, col["a"]] + P[:, col["b"]])
    P[:, col["l0_t"]] *= rng.uniform(0.6, 1.0, n)
    a, b, l0, eps = (P[:, col[k]] for k in ("a", "b", "l0_b", "eps_max_b"))
    cos_max = ((a + b - l0 * eps) ** 2 - a**2 - b**2) / (2 * a * b)
    theta_max = np.arccos(np.clip(cos_max, -1.0, 1.0))  # biceps fully contracted
    theta = rng.uniform(0.05, 0.95, n) * theta_max
    return theta, np.ascontiguousarray(P)


def sympy_lambdified():
    """Stiffness and k_lim (no gravity) written from docs/model.md in sympy, lambdified to numpy."""
    th = sp.Symbol("theta")
    a, b, r, l0b, fb, eb, l0t, ft, et, inertia, fv = sp.symbols(
        "a b r l0_b f_max_b eps_max_b l0_t f_max_t eps_max_t inertia viscous")
    L = sp.sqrt(a**2 + b**2 + 2 * a * b * sp.cos(th))
    d = a * b * sp.sin(th) / L
    f = fb * d * (1 - (a + b - L) / (l0b * eb)) + ft * r**2 * th / (l0t * et)
    g = -ft * r**2 * th / (l0t * et)
    S = sp.diff(f, th) * g / f - sp.diff(g, th)
    k_lim = fv * S / (inertia * f)
    args = [th, a, b, r, l0b, fb, eb, l0t, ft, et, inertia, fv]
    fn = sp.lambdify(args, [S, k_lim], "numpy", cse=True)
    index = [PARAM_NAMES.index(str(s)) for s in args[1:]]
    return lambda theta, P: fn(theta, *(P[:, k] for k in index))


def rig_points(n, rng):
    """Random (θ, parameter-row) pairs around the physical rig, inside its reach."""
    P = np.tile(preset("bonnaud2015-rig").vector(), (n, 1))
    col = {name: k for k, name in enumerate(PARAM_NAMES)}
    for name in ("r0_b", "r0_t", "p_max", "inertia", "viscous_b", "viscous_t", "h_a", "h_b"):
        P[:, col[name]] *= rng.uniform(0.8, 1.2, n)
    theta = rng.uniform(0.05, 0.95, n) * np.deg2rad(110.0)
    return theta, np.ascontiguousarray(P)


def sympy_rig_lambdified():
    """The same two quantities with the McKibben law, offsets, counts and muscle damping,
    written from docs/model.md in sympy, lambdified to numpy."""
    th, u = sp.Symbol("theta"), sp.Symbol("u")
    names = ("a b r l0_b l0_t eps_max_t inertia viscous h_a h_b count_b count_t viscous_b "
             "viscous_t r0_b alpha0_b k_end_b r0_t alpha0_t k_end_t p_max").split()
    (a, b, r, l0b, l0t, et, inertia, fv, ha, hb, nb, nt, cb, ct, r0b, a0b, kb, r0t, a0t, kt,
     pmax) = sp.symbols(names)
    L = sp.sqrt(a**2 + b**2 + ha**2 + hb**2 + 2 * (a * b - ha * hb) * sp.cos(th)
                - 2 * (a * hb + b * ha) * sp.sin(th))
    d = (a * b * sp.sin(th) + (a * hb + b * ha) * sp.cos(th) - ha * hb * sp.sin(th)) / L
    eps_b = (sp.sqrt((a + b)**2 + (hb - ha)**2) - L) / l0b
    eps_t = et - r * th / l0t

    def mck(pressure, eps, r0, a0, k):
        return sp.pi * r0**2 * pressure * (3 / sp.tan(a0)**2 * (1 - k * eps)**2
                                           - 1 / sp.sin(a0)**2)
    T = (d * nb * mck(u * pmax, eps_b, r0b, a0b, kb)
         - r * nt * mck((1 - u) * pmax, eps_t, r0t, a0t, kt))
    f, g = sp.diff(T, u), T.subs(u, 0)
    S = sp.diff(f, th) * g / f - sp.diff(g, th)
    k_lim = (fv + cb * d**2 + ct * r**2) * S / (inertia * f)
    fn = sp.lambdify([th] + list(sp.symbols(names)), [S, k_lim], "numpy", cse=True)
    index = [PARAM_NAMES.index(n) for n in names]
    return lambda theta, P: fn(theta, *(P[:, k] for k in index))


def compare(title, model, lamb, theta, P, repeat):
    """Time kitune and numpy on the same points; print the ratio and the difference."""
    t0 = time.perf_counter()
    model.evaluate(["stiffness", "k_lim"], theta, P)
    t_first = time.perf_counter() - t0
    t_k, out_k = best_of(lambda: model.evaluate(["stiffness", "k_lim"], theta, P), repeat)
    t_i, _ = best_of(lambda: model.evaluate(["stiffness", "k_lim"], theta, P, jit=False),
                     repeat)
    t_n, out_n = best_of(lambda: lamb(theta, P), repeat)
    err = max(np.max(np.abs(out_k["stiffness"] - out_n[0]) / np.abs(out_n[0])),
              np.max(np.abs(out_k["k_lim"] - out_n[1]) / np.abs(out_n[1])))
    print(f"{title}: {theta.size} points")
    print(f"  kitune evaluate (stiffness, k_lim): {t_k:.3f} s (first call, with the one-off C "
          f"compilation: {t_first:.3f} s; interpreted, jit=False: {t_i:.3f} s)")
    print(f"  sympy-lambdified numpy (cse=True):  {t_n:.3f} s; max relative difference "
          f"{err:.2e}")
    print(f"  ratio kitune/numpy: {t_k / t_n:.2f}  (target <= 1.0); first call "
          f"{t_first / t_n:.2f}, interpreted {t_i / t_n:.2f}")


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def wall(cmd, repeat=5):
    return best_of(lambda: subprocess.run(cmd, check=True, capture_output=True), repeat)[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10**6)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    theta, P = random_points(args.n, rng)
    model = build_actuator_model()
    lamb = sympy_lambdified()

    compare("the paper's model", model, lamb, theta, P, args.repeat)
    theta_r, P_r = rig_points(args.n, rng)
    compare("the physical rig (McKibben, offsets, counts, muscle damping)", model,
            sympy_rig_lambdified(), theta_r, P_r, args.repeat)

    t_cli = wall([sys.executable, "-m", "kitune", "model", "--theta-deg", "20,60,100"])
    t_ca = wall([sys.executable, "-c", "import casadi"])
    print(f"kitune model --theta-deg 20,60,100: {t_cli:.3f} s; import casadi: {t_ca:.3f} s")
    print(f"ratio: {t_cli / t_ca:.2f}  (target <= 3)")


if __name__ == "__main__":
    main()
