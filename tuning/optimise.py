"""The robust integral gain: safe over a joint range and a load range, with margins."""

import functools
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..symbolic import PARAM_NAMES, InfeasibleError, PhysicalRangeError
from ..symbolic.errors import _fmt
from ..symbolic.statics import check_theta

from .margins import margin_sweep
from .settings import OBJECTIVES, OptimiserSettings, Requirements, TuningDomain

__all__ = ["TuningResult", "choose_integral_gain", "tuning_domain", "verify_gain"]

_UPPER = {"k_gain": "gain_margin", "k_phase": "phase_margin", "k_damping": "damping",
          "k_decay_hi": "decay_rate"}
_LOWER = {"k_damping_lo": "damping", "k_decay_lo": "decay_rate"}
_GRID_NAMES = tuple(_UPPER) + tuple(_LOWER) + (
    "k_max", "k_min", "unstable_for_all", "damping_possible", "decay_possible", "u_eq_gravity",
    "stiffness_eff", "inertia_total")


@dataclass(frozen=True)
class TuningResult:
    """The chosen gain, where it is tightest, and its independent verification.

    Attributes
    ----------
    k_i : float
        The integral gain [1/(rad s)], for the normalised activation u.
    objective : str
        ``"max-gain"`` or ``"max-decay"``.
    requirements : Requirements
        What every operating point meets.
    domain : TuningDomain
        The operating points.
    k_range : tuple of float
        All gains meeting the requirements everywhere: (lowest, highest) [1/(rad s)].
    worst_theta : float
        Angle where the chosen gain is tightest [rad].
    worst_y : float
        Inertia [kg m^2] or payload [kg] there.
    worst_inertia : float
        Total inertia there [kg m^2].
    binding : str
        The active requirement (``gain_margin``, ``phase_margin``, ``damping``,
        ``decay_rate``), or ``"none"`` when max-decay stops inside the admissible range.
    margins_at_worst : dict
        gain_margin, phase_margin_deg, delay_margin_s, damping_min, decay_rate there.
    verified : dict or None
        python-control on an independent grid: grid_points, min_gain_margin,
        min_phase_margin_deg, min_damping, min_decay_rate, all_met; and at_worst.
    settling_time_s_worst : float
        4 / decay rate at the worst point [s].
    converged : bool
        Whether every local refinement converged (else the grid value was kept).
    message : str
        What the search did.
    n_evaluations : int
        Point evaluations of the CasADi model during the search.
    search_time_s : float
        Wall time of the search, verification excluded [s].
    """

    k_i: float
    objective: str
    requirements: Requirements
    domain: TuningDomain
    k_range: tuple
    worst_theta: float
    worst_y: float
    worst_inertia: float
    binding: str
    margins_at_worst: dict
    verified: dict | None
    settling_time_s_worst: float
    converged: bool
    message: str
    n_evaluations: int
    search_time_s: float

    @property
    def worst_theta_deg(self):
        """Angle where the gain is tightest [deg]."""
        return math.degrees(self.worst_theta)


def tuning_domain(params, *, theta_range_deg=None, inertia_max=None, payload_max=None):
    """The domain from the arguments, else from the ``[tuning]`` defaults, checked.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    theta_range_deg : tuple of float, optional
        (lo, hi) joint range [deg], inside the reachable range.
    inertia_max : float, optional
        Largest inertia, >= dynamics.inertia [kg m^2].
    payload_max : float, optional
        Largest tip payload; makes a payload domain [kg].

    Returns
    -------
    TuningDomain
    """
    lo, hi = theta_range_deg or (params.tuning.theta_min_deg, params.tuning.theta_max_deg)
    if not lo < hi:
        raise PhysicalRangeError(f"theta range [{_fmt(lo)}, {_fmt(hi)}] deg is empty or "
                                 f"inverted; give lo < hi")
    th = check_theta("theta range", [lo, hi], params)
    if payload_max is not None:
        if not (math.isfinite(payload_max) and payload_max >= 0):
            raise PhysicalRangeError(f"payload_max={_fmt(payload_max)} kg must be >= 0")
        return TuningDomain(th[0], th[1], "payload", 0.0, float(payload_max))
    i_link = params.dynamics.inertia
    i_max = params.tuning.inertia_max if inertia_max is None else inertia_max
    if not (math.isfinite(i_max) and i_max >= i_link):
        raise PhysicalRangeError(
            f"inertia_max={_fmt(i_max)} kg m^2 is below the link's own inertia "
            f"dynamics.inertia={_fmt(i_link)} kg m^2; the range starts at the link")
    return TuningDomain(th[0], th[1], "inertia", i_link, float(i_max))


class _Problem:
    """The domain, model and parameters of one tuning run, with grid helpers."""

    def __init__(self, model, params, domain, requirements):
        self.model, self.params, self.domain, self.req = model, params, domain, requirements
        self.n_evaluations = 0

    def grid(self, n_theta, n_y):
        d = self.domain
        th = np.linspace(d.theta_lo, d.theta_hi, n_theta)
        y = np.linspace(d.y_lo, d.y_hi, n_y if d.y_hi > d.y_lo else 1)
        T, Y = np.meshgrid(th, y, indexing="ij")
        return th, y, T.ravel(), Y.ravel()

    def evaluate(self, names, theta, y, k_i=1.0):
        theta = np.atleast_1d(theta)
        self.n_evaluations += theta.size
        return self.model.evaluate(names, theta, self.params, k_i=k_i,
                                   vary={self.domain.vary_name: np.broadcast_to(y, theta.shape)},
                                   requirements=self.req.vector())


@functools.cache
def _solver(model, name, vary_name, sign, tol):
    """IPOPT minimising sign·log(q) (or sign·q for signed quantities) over the unit box."""
    s = model.symbols
    z = ca.SX.sym("z", 2)
    n_p = len(PARAM_NAMES)
    P = ca.SX.sym("P", n_p + 4 + 4 + 1)
    theta = P[n_p + 4] + z[0] * (P[n_p + 5] - P[n_p + 4])
    y = P[n_p + 6] + z[1] * (P[n_p + 7] - P[n_p + 6])
    pvec = ca.vertcat(*[y if n == vary_name else P[i] for i, n in enumerate(PARAM_NAMES)])
    expr = ca.substitute([model.expressions[name]], [s["theta"], s["p"], s["req"], s["k_i"]],
                         [theta, pvec, P[n_p:n_p + 4], P[-1]])[0]
    signed = name == "decay_rate"
    f = sign * (expr if signed else ca.log(ca.fmax(expr, 1e-300)))
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": tol, "ipopt.max_iter": 200, "error_on_fail": False}
    return ca.nlpsol(f"worst_{name}", "ipopt", {"x": z, "p": P, "f": f}, opts)


def _local_minima(values, shape, count):
    """Indices of the ``count`` lowest grid local minima (8-neighbourhood, edges included)."""
    v = values.reshape(shape)
    padded = np.pad(v, 1, mode="constant", constant_values=np.inf)
    is_min = np.ones(shape, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                is_min &= v <= padded[1 + di:1 + di + shape[0], 1 + dj:1 + dj + shape[1]]
    idx = np.flatnonzero(is_min.ravel())
    return idx[np.argsort(values[idx])][:count]


def _refine(prob, name, sign, starts, tol, k_i=1.0):
    """Minimise sign·q over the domain from grid starts; returns (value, theta, y, ok)."""
    d = prob.domain
    solver = _solver(prob.model, name, d.vary_name, sign, tol)
    pv = np.r_[prob.params.vector(), prob.req.vector(), d.theta_lo, d.theta_hi, d.y_lo, d.y_hi,
               k_i]
    span_t = d.theta_hi - d.theta_lo
    span_y = d.y_hi - d.y_lo
    best = None
    ok_all = True
    for th0, y0 in starts:
        z0 = [(th0 - d.theta_lo) / span_t, (y0 - d.y_lo) / span_y if span_y > 0 else 0.0]
        res = solver(x0=z0, p=pv, lbx=[0, 0], ubx=[1, 1 if span_y > 0 else 0])
        ok = solver.stats()["success"]
        ok_all &= ok
        prob.n_evaluations += solver.stats().get("iter_count", 0) + 1
        z = np.clip(res["x"].full().ravel(), 0.0, 1.0)
        cands = [z, np.where(z < 1e-6, 0.0, np.where(z > 1 - 1e-6, 1.0, z)), np.array(z0)]
        for zc in cands:
            th, y = d.theta_lo + zc[0] * span_t, d.y_lo + zc[1] * span_y
            val = prob.evaluate(name, th, y, k_i=k_i)[0]
            if best is None or sign * val < sign * best[0]:
                best = (val, th, y)
    return best[0], best[1], best[2], ok_all


def choose_integral_gain(model, params, domain, requirements=Requirements(), *,
                         objective="max-gain", settings=OptimiserSettings(), verify=True):
    """The k_I that meets every requirement at every point of the domain.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        Joint range × inertia (or payload) range, e.g. from ``tuning_domain``.
    requirements : Requirements
        Margins, damping and decay to meet everywhere.
    objective : {"max-gain", "max-decay"}
        The largest admissible gain, or the one maximising the worst-case decay rate.
    settings : OptimiserSettings
        Grid sizes and tolerances.
    verify : bool
        Re-check the result with python-control on an independent dense grid.

    Returns
    -------
    TuningResult

    Raises
    ------
    InfeasibleError
        No gain meets the requirements everywhere; the message names the place, the reason
        and what would work.

    Notes
    -----
    At each point the admissible gains form an interval [k_min, k_max] in closed form
    (``symbolic.closed_loop.gain_bounds``). Each bound is searched on a coarse grid, then
    minimised (upper bounds) or maximised (lower bounds) over the domain by IPOPT on the
    CasADi expressions with exact derivatives, started from the best grid minima, so the
    worst case is found to solver tolerance. max-gain takes the smallest upper bound;
    max-decay maximises the worst-case decay rate over the admissible interval by a golden
    section in log k (the worst case of unimodal functions is unimodal).
    """
    if objective not in OBJECTIVES:
        raise PhysicalRangeError(f"objective={objective!r} is not one of "
                                 f"{', '.join(OBJECTIVES)}")
    t0 = time.perf_counter()
    prob = _Problem(model, params, domain, requirements)
    th, y, T, Y = prob.grid(settings.n_theta, settings.n_y)
    shape = (th.size, y.size)
    g = prob.evaluate(_GRID_NAMES, T, Y)
    _check_feasible(prob, g, T, Y, shape)

    converged = True
    uppers = {}
    overall = g["k_max"].min()
    for name in _UPPER:
        if g[name].min() > 1.5 * overall:
            continue  # far from binding anywhere on the grid
        starts = [(T[i], Y[i]) for i in _local_minima(g[name], shape, settings.n_starts)]
        val, wt, wy, ok = _refine(prob, name, +1, starts, settings.ipopt_tol)
        uppers[name] = (val, wt, wy)
        converged &= ok
    up_name = min(uppers, key=lambda k: uppers[k][0])
    k_hi, hi_theta, hi_y = uppers[up_name]
    k_lo, lo_info = 0.0, None
    for name in _LOWER:
        if g[name].max() <= 0:
            continue
        starts = [(T[i], Y[i]) for i in _local_minima(-g[name], shape, settings.n_starts)]
        val, wt, wy, ok = _refine(prob, name, -1, starts, settings.ipopt_tol)
        converged &= ok
        if val > k_lo:
            k_lo, lo_info = val, (name, wt, wy)
    if k_lo >= k_hi:
        name, wt, wy = lo_info
        raise InfeasibleError(
            f"the requirements conflict: {_LOWER[name]} needs k_I >= {k_lo:.4g} 1/(rad s) at "
            f"{_where(prob, wt, wy)}, but {_UPPER[up_name]} needs k_I <= {k_hi:.4g} at "
            f"{_where(prob, hi_theta, hi_y)}; relax one of them or narrow the domain")

    if objective == "max-gain":
        k_i, worst_theta, worst_y, binding = k_hi, hi_theta, hi_y, _UPPER[up_name]
        message = (f"largest admissible gain; {_UPPER[up_name]} binds at "
                   f"{_where(prob, hi_theta, hi_y)}")
    else:
        k_i, worst_theta, worst_y, ok = _max_decay(prob, T, Y, shape, k_lo, k_hi, settings)
        converged &= ok
        at_edge = math.isclose(k_i, k_hi, rel_tol=1e-6)
        binding = _UPPER[up_name] if at_edge else ("none" if k_i > k_lo * (1 + 1e-6)
                                                   else _LOWER[lo_info[0]])
        message = (f"gain maximising the worst-case decay rate, reached at "
                   f"{_where(prob, worst_theta, worst_y)}")
    search_time = time.perf_counter() - t0

    at = prob.evaluate(["inertia_total"], worst_theta, worst_y)["inertia_total"][0]
    sweep = margin_sweep(model, params, [worst_theta], k_i,
                         **({"payload_mass": worst_y} if domain.kind == "payload"
                            else {"inertia": worst_y}))
    margins = {"gain_margin": float(sweep.gain_margin[0]),
               "phase_margin_deg": float(sweep.phase_margin_deg[0]),
               "delay_margin_s": float(sweep.delay_margin[0]),
               "damping_min": float(sweep.damping_min[0]),
               "decay_rate": float(sweep.decay_rate[0])}
    verified = verify_gain(model, params, domain, requirements, k_i,
                           n_theta=settings.verify_theta, n_y=settings.verify_y,
                           extra=[(worst_theta, worst_y)]) if verify else None
    decay = margins["decay_rate"]
    return TuningResult(
        k_i=float(k_i), objective=objective, requirements=requirements, domain=domain,
        k_range=(float(k_lo), float(k_hi)), worst_theta=float(worst_theta),
        worst_y=float(worst_y), worst_inertia=float(at), binding=binding,
        margins_at_worst=margins, verified=verified,
        settling_time_s_worst=4.0 / decay if decay > 0 else math.inf, converged=converged,
        message=message, n_evaluations=prob.n_evaluations, search_time_s=search_time)


def _where(prob, theta, y):
    d = prob.domain
    load = (f"I = {y:.4g} kg m^2" if d.kind == "inertia" else f"payload {y:.4g} kg")
    return f"theta = {math.degrees(theta):.1f} deg, {load}"


def _max_decay(prob, T, Y, shape, k_lo, k_hi, settings):
    """Golden section in log k of the worst-case (grid) decay, then a refined worst point."""
    lo = math.log(max(k_lo, k_hi * 1e-9))
    hi = math.log(k_hi)

    def worst(logk):
        return prob.evaluate(["decay_rate"], T, Y, k_i=math.exp(logk))["decay_rate"].min()
    ratio = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = worst(c), worst(d)
    for _ in range(settings.golden_iterations):
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = worst(c)
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = worst(d)
    ends = [k for k in (k_lo, k_hi) if k > 0]
    candidates = [min(max(math.exp(x), k_lo), k_hi) for x in (a, b)] + ends
    _, k_i = max((worst(math.log(k)), k) for k in candidates)
    decay = prob.evaluate(["decay_rate"], T, Y, k_i=k_i)["decay_rate"]
    starts = [(T[i], Y[i]) for i in _local_minima(decay, shape, settings.n_starts)]
    _, wt, wy, ok = _refine(prob, "decay_rate", +1, starts, settings.ipopt_tol, k_i=k_i)
    return k_i, wt, wy, ok


def _check_feasible(prob, g, T, Y, shape):
    """Raise InfeasibleError, with the place, reason and a tunable sub-range, if needed."""
    u = g["u_eq_gravity"]
    bad_u = (u > 1) | (u < 0)
    if bad_u.any():
        i = int(np.argmax(np.abs(u - 0.5)))
        side = ("> 1: the biceps at full activation cannot hold the load there" if u[i] > 1
                else "< 0: the triceps alone cannot hold the link there")
        raise InfeasibleError(f"the joint cannot be held at {_where(prob, T[i], Y[i])}: it "
                              f"needs u = {u[i]:.3g} {side}{_tunable(T, Y, ~bad_u, shape, prob)}")
    bad = g["unstable_for_all"] > 0.5
    if bad.any():
        i = int(np.argmin(g["stiffness_eff"]))
        raise InfeasibleError(
            f"no k_I > 0 is stable at {_where(prob, T[i], Y[i])}: gravity exceeds the muscles' "
            f"stiffness (S_eff = {g['stiffness_eff'][i]:.3g} N m/rad)"
            f"{_tunable(T, Y, ~bad, shape, prob)}")
    for flag, what in (("damping_possible", f"damping >= {prob.req.damping_min:g}"),
                       ("decay_possible", f"decay rate >= {prob.req.decay_rate_min:g} 1/s")):
        bad = g[flag] < 0.5
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            best = _best_reachable(prob, T[i], Y[i], flag)
            raise InfeasibleError(f"no k_I gives {what} at {_where(prob, T[i], Y[i])} (the best "
                                  f"any gain reaches there is {best:.3g})"
                                  f"{_tunable(T, Y, ~bad, shape, prob)}")
    bad = g["k_min"] >= g["k_max"]
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InfeasibleError(
            f"at {_where(prob, T[i], Y[i])} the requirements leave no gain: they need "
            f"{g['k_min'][i]:.4g} <= k_I <= {g['k_max'][i]:.4g} 1/(rad s)"
            f"{_tunable(T, Y, ~bad, shape, prob)}")


def _best_reachable(prob, theta, y, flag):
    k_lim = prob.evaluate(["k_lim_gravity"], theta, y)["k_lim_gravity"][0]
    ks = np.geomspace(k_lim * 1e-8, k_lim, 400)
    name = "damping_min" if flag == "damping_possible" else "decay_rate"
    return float(prob.evaluate([name], np.full(ks.size, theta), y, k_i=ks)[name].max())


def _tunable(T, Y, good, shape, prob):
    """'; the range θ >= X can be tuned' style hint from a grid mask of good points."""
    th = T.reshape(shape)[:, 0]
    ys = Y.reshape(shape)[0]
    ok = good.reshape(shape)
    rows = ok.all(axis=1)
    hints = []
    if rows.any():
        if rows[-1]:
            j = th.size - 1
            while j > 0 and rows[j - 1]:
                j -= 1
            if j > 0:
                hints.append(f"the range theta >= {math.degrees(th[j]):.1f} deg can be tuned")
        if rows[0] and not rows.all():
            j = 0
            while j < th.size - 1 and rows[j + 1]:
                j += 1
            hints.append(f"the range theta <= {math.degrees(th[j]):.1f} deg can be tuned")
    cols = ok.all(axis=0)
    if prob.domain.kind == "payload" and cols[0] and not cols.all():
        j = 0
        while j < ys.size - 1 and cols[j + 1]:
            j += 1
        hints.append(f"payloads up to {ys[j]:.3g} kg can be tuned over the whole range")
    return ("; " + "; ".join(hints)) if hints else ""


def verify_gain(model, params, domain, requirements, k_i, *, n_theta=71, n_y=31, extra=()):
    """Re-check a gain with python-control margins on a dense grid of the domain.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        The operating points; the grid includes its corners and edges.
    requirements : Requirements
        What to check.
    k_i : float
        The gain [1/(rad s)].
    n_theta, n_y : int
        Grid size (python-control is called once per point).
    extra : sequence of (theta, y)
        More points to check, e.g. the reported worst case ([rad], [kg m^2] or [kg]).

    Returns
    -------
    dict
        grid_points, min_gain_margin, min_phase_margin_deg, min_damping, min_decay_rate,
        all_met, and at_worst (the same for the first extra point).
    """
    prob = _Problem(model, params, domain, requirements)
    _, _, T, Y = prob.grid(n_theta, n_y)
    T = np.r_[T, [p[0] for p in extra]]
    Y = np.r_[Y, [p[1] for p in extra]]
    kw = {"payload_mass": Y} if domain.kind == "payload" else {"inertia": Y}
    pc = margin_sweep(model, params, T, k_i, method="python-control", **kw)
    n_grid = T.size - len(extra)
    # poles from the AD Jacobian's eigenvalues, independent of the closed-form roots
    jac = model.evaluate("jacobian", T, params, k_i=k_i, vary={domain.vary_name: Y})
    eig = np.linalg.eigvals(jac)
    damping = np.min(-eig.real / np.abs(eig), axis=1)
    decay = -eig.real.max(axis=1)
    r = requirements

    def summary(sl):
        out = {"min_gain_margin": float(pc.gain_margin[sl].min()),
               "min_phase_margin_deg": float(pc.phase_margin_deg[sl].min()),
               "min_damping": float(damping[sl].min()),
               "min_decay_rate": float(decay[sl].min())}
        out["all_met"] = bool(
            out["min_gain_margin"] >= r.gain_margin * (1 - 1e-6)
            and out["min_phase_margin_deg"] >= r.phase_margin_deg - 1e-4
            and out["min_damping"] >= r.damping_min - 1e-6
            and out["min_decay_rate"] >= r.decay_rate_min * (1 - 1e-6)
            and out["min_decay_rate"] > 0)
        return out
    result = {"grid_points": int(n_grid), **summary(slice(0, n_grid))}
    if extra:
        result["at_worst"] = summary(slice(n_grid, n_grid + 1))
    return result
