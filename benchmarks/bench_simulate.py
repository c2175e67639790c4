"""Benchmark: a 10 s step with 1 kHz output, kitune's cvodes run vs scipy's solve_ivp (LSODA).

Same equations (scipy's right-hand side calls the same CasADi-generated model function), same
tolerances (rtol 1e-9, atol 1e-11). Prints both times and the ratio (target: kitune at least
as fast, and under 0.2 s). Run: ``python benchmarks/bench_simulate.py``.
"""

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from kitune.symbolic import apply_overrides, build_actuator_model, preset
from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop


def main():
    model = build_actuator_model()
    params = apply_overrides(preset(), ["dynamics.viscous=0.5"])
    k_i, target, th0 = 0.3, math.radians(70), math.radians(5)
    settings = SimulationSettings(saturation=False, antiwindup=False)
    ref = Reference("step", target=target)
    kw = dict(duration=10.0, output_rate=1000.0, theta0=th0, settings=settings)
    simulate_closed_loop(model, params, k_i, ref, **kw)  # warm up
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        run = simulate_closed_loop(model, params, k_i, ref, **kw)
        times.append(time.perf_counter() - t0)
    t_k = min(times)

    rhs_fn = model.functions["rhs"]
    p = params.vector()

    def rhs(t, x):
        return rhs_fn(x, target, k_i, p, 0.0).full().ravel()
    x0 = [th0, 0.0, run.u[0]]
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, 10), x0, method="LSODA", t_eval=run.t, rtol=settings.rtol,
                    atol=settings.atol)
    t_s = time.perf_counter() - t0
    err = np.max(np.abs(sol.y[0] - run.theta))
    print(f"kitune cvodes: {t_k:.3f} s for {run.t.size} samples (target < 0.2 s)")
    print(f"scipy solve_ivp LSODA: {t_s:.3f} s; max |theta difference| {err:.1e} rad")
    print(f"ratio kitune / scipy: {t_k / t_s:.3f} (target <= 1)")


if __name__ == "__main__":
    main()
