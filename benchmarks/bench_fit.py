"""Benchmark: fitting f_v and I from 3 logs of 2000 samples, against scipy.

The default preset with f_v = 0.5 N m s/rad (a lightly damped joint whose inertia shows in the
response); three logs of 20 s at 100 Hz under a held, piecewise-constant activation, made by
scipy's DOP853 on the equations retyped in numpy, with 0.1 deg of noise. kitune fits
(dynamics.viscous, dynamics.inertia) by multiple shooting with its compiled kernel (targets
of issue 22: <= 1 s warm, the median of three runs, <= 2 s for the first run of a new kernel
structure, which also compiles it: run it with an empty ``KITUNE_CACHE_DIR`` to see that); the
baseline is ``scipy.optimize.least_squares`` over ``solve_ivp`` simulations of the same
equations (RK45, rtol 1e-8, the log's intervals one by one, so the held input is exact), from
the same start, to the same estimates (target: kitune at least 5x faster).
Run: ``python benchmarks/bench_fit.py``.
"""

import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from kitune.symbolic import apply_overrides, build_actuator_model, preset
from kitune.tuning.identify import Log, fit_parameters


def joint(params):
    """θ̈ of the linear-law joint (docs/model.md eq. 1-5, gravity), in numpy."""
    g, b_, t_, d = params.geometry, params.biceps, params.triceps, params.dynamics

    def accel(theta, omega, u, inertia, viscous):
        length = math.sqrt(g.a**2 + g.b**2 + 2 * g.a * g.b * math.cos(theta))
        arm = g.a * g.b * math.sin(theta) / length
        eps_b = (g.a + g.b - length) / b_.l0
        eps_t = t_.eps_max - g.r * theta / t_.l0
        torque = (arm * u * b_.f_max * (1 - eps_b / b_.eps_max)
                  - g.r * (1 - u) * t_.f_max * (1 - eps_t / t_.eps_max)
                  - d.mass * d.l_g * d.gravity * math.sin(theta))
        return (torque - viscous * omega) / inertia
    return accel


def simulate(accel, t, u, x0, inertia, viscous, method, rtol):
    x, out = list(x0), [x0[0]]
    for k in range(t.size - 1):
        sol = solve_ivp(lambda _, s, k=k: [s[1], accel(s[0], s[1], u[k], inertia, viscous)],
                        (t[k], t[k + 1]), x, method=method, rtol=rtol, atol=rtol * 1e-3)
        x = sol.y[:, -1]
        out.append(x[0])
    return np.array(out)


def main():
    params = apply_overrides(preset(), {"dynamics.viscous": 0.5})
    accel = joint(params)
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 0.01
    logs = []
    for j in range(3):
        u = np.repeat(rng.uniform(0.08, 0.3, 20), 100)
        theta = simulate(accel, t, u, [math.radians(50 + 10 * j), 0.0], 0.045, 0.5, "DOP853",
                         1e-12)
        logs.append(Log(f"log{j}", t, theta + np.deg2rad(rng.normal(0, 0.1, t.size)), u=u))
    free = ["dynamics.viscous", "dynamics.inertia"]
    start = {"dynamics.viscous": 0.8, "dynamics.inertia": 0.03}
    model = build_actuator_model()
    t0 = time.perf_counter()
    fit_parameters(model, params, logs, free, init=start)
    first = time.perf_counter() - t0
    warm = []
    for _ in range(3):  # the median of three: these machines are noisy
        t0 = time.perf_counter()
        res = fit_parameters(model, params, logs, free, init=start)
        warm.append(time.perf_counter() - t0)
    ours = sorted(warm)[1]
    est = [res.estimates[k].value for k in free]

    def residuals(z):
        viscous, inertia = z
        return np.concatenate([
            np.rad2deg(lg.theta - simulate(accel, lg.t, lg.u, [lg.theta[0], 0.0], inertia,
                                           viscous, "RK45", 1e-8)) for lg in logs])
    t0 = time.perf_counter()
    ls = least_squares(residuals, [start[k] for k in free], x_scale=[0.5, 0.045],
                       xtol=1e-8, ftol=1e-10)
    scipy_time = time.perf_counter() - t0
    print("fit of f_v and I, 3 logs of 2000 samples (noise 0.1 deg)")
    print(f"  kitune fit: {ours:.3f} s, the median of 3 (target <= 1 s warm: ratio {ours:.2f}); "
          f"first run, "
          f"compiling its kernel: {first:.2f} s (target <= 2 s cold: ratio {first / 2:.2f}); "
          f"estimates {est[0]:.6g} N m s/rad, {est[1]:.6g} kg m^2 "
          f"(± {res.estimates[free[0]].stderr:.2g}, ± {res.estimates[free[1]].stderr:.2g})")
    print(f"  scipy least_squares over solve_ivp: {scipy_time:.2f} s, {ls.nfev} simulations; "
          f"estimates {ls.x[0]:.6g}, {ls.x[1]:.6g} (the initial angular speed fixed at 0, "
          f"kitune fits it)")
    print(f"  ratio scipy/kitune: {scipy_time / ours:.1f}  (target >= 5)")


if __name__ == "__main__":
    main()
