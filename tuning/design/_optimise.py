"""The robust integral gain: safe over a joint range and a load range, with margins."""

import functools
import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...symbolic import PARAM_NAMES, ConvergenceWarning, InfeasibleError
from ...symbolic import OptionError
from ...symbolic.errors import check_choice, check_range, format_value
from ...symbolic.results import GainScale, Result, gain_dict, jsonable
from ...symbolic.statics import check_theta, check_theta_range, tunable_range

from ..analysis import margin_sweep
from ._settings import OBJECTIVES, OptimiserSettings, Requirements, TuningDomain

__all__ = ["PointMargins", "Verification", "TuningResult", "choose_integral_gain",
           "tuning_domain", "verify_gain"]

_UPPER = {"k_gain": "gain_margin", "k_phase": "phase_margin", "k_damping": "damping",
          "k_decay_hi": "decay_rate"}
_LOWER = {"k_damping_lo": "damping", "k_decay_lo": "decay_rate"}
_GRID_NAMES = tuple(_UPPER) + tuple(_LOWER) + (
    "k_max", "k_min", "unstable_for_all", "damping_possible", "decay_possible", "u_eq_gravity",
    "held", "stiffness_eff", "inertia_total")


@dataclass(frozen=True)
class PointMargins(Result):
    """Margins, damping and decay of the loop at one operating point.

    Attributes
    ----------
    gain_margin : float
        Gain margin, a ratio [-].
    phase_margin_deg : float
        Phase margin [deg].
    delay_margin_s : float
        Extra loop delay tolerated [s].
    damping_min : float
        Damping ratio of the least-damped pole [-].
    decay_rate : float
        -max Re(pole) [1/s].
    """

    gain_margin: float
    phase_margin_deg: float
    delay_margin_s: float
    damping_min: float
    decay_rate: float

    _UNITS = {"gain_margin": "-", "phase_margin_deg": "deg", "delay_margin_s": "s",
             "damping_min": "-", "decay_rate": "1/s"}

    @property
    def settling_time_s(self):
        """4 / decay rate, the 2 % settling time of the slowest pole; inf if not decaying [s]."""
        return 4.0 / self.decay_rate if self.decay_rate > 0 else math.inf


@dataclass(frozen=True)
class Verification(Result):
    """A gain re-checked on a dense grid of the domain, and cross-checked with python-control.

    Attributes
    ----------
    grid_points : int
        Points of the dense grid (closed-form margins, AD-Jacobian poles).
    python_control_points : int
        Points where python-control's ``stability_margins`` was run as well: the corners, the
        reported worst point and the dense grid's worst points for every requirement.
    min_gain_margin : float
        Smallest gain margin, over both [-].
    min_phase_margin_deg : float
        Smallest phase margin, over both [deg].
    min_damping : float
        Smallest damping ratio [-].
    min_decay_rate : float
        Smallest decay rate [1/s].
    all_met : bool
        Whether every requirement holds at every point.
    max_gain_margin_difference : float
        Largest relative difference between the closed-form and python-control gain
        margins at the cross-check points [-].
    max_phase_margin_difference_deg : float
        Largest difference between the two phase margins there [deg].
    at_worst : Verification or None
        The same at the reported worst point alone.
    """

    grid_points: int
    python_control_points: int
    min_gain_margin: float
    min_phase_margin_deg: float
    min_damping: float
    min_decay_rate: float
    all_met: bool
    max_gain_margin_difference: float = 0.0
    max_phase_margin_difference_deg: float = 0.0
    at_worst: "Verification | None" = None

    _UNITS = {"min_gain_margin": "-", "min_phase_margin_deg": "deg", "min_damping": "-",
             "min_decay_rate": "1/s", "max_gain_margin_difference": "-",
             "max_phase_margin_difference_deg": "deg"}

    @property
    def slowest_settling_time_s(self):
        """4 / the smallest decay rate: the slowest settling anywhere on the grid [s]."""
        return 4.0 / self.min_decay_rate if self.min_decay_rate > 0 else math.inf


@dataclass(frozen=True)
class TuningResult(Result):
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
    margins_at_worst : PointMargins
        The loop at the worst point.
    verified : Verification or None
        python-control on an independent grid, and at the worst point.
    converged : bool
        Whether every local refinement converged (else the grid value was kept).
    message : str
        What the search did.
    n_evaluations : int
        Point evaluations of the CasADi model during the search.
    search_time_s : float
        Wall time of the search, verification excluded [s].
    actuator : dict
        ``ActuatorParams.identity()`` of the actuator tuned.
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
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
    margins_at_worst: PointMargins
    verified: Verification | None
    converged: bool
    message: str
    n_evaluations: int
    search_time_s: float
    actuator: dict = field(default_factory=dict)
    gain_scale: GainScale | None = None

    @property
    def k_i_bar(self):
        """The gain in bar/(rad s), or None without a pressure scale [bar/(rad s)]."""
        return gain_dict(self.k_i, self.gain_scale).get("k_i_bar")

    @property
    def worst_theta_deg(self):
        """Angle where the gain is tightest [deg]."""
        return math.degrees(self.worst_theta)

    @property
    def settling_time_s_worst(self):
        """4 / decay rate at the worst point [s]."""
        return self.margins_at_worst.settling_time_s

    def to_dict(self):
        """What ``kitune tune --json`` prints: the gain, where and why, and its verification.

        Returns
        -------
        dict
        """
        out = {"actuator": self.actuator, **gain_dict(self.k_i, self.gain_scale),
               "objective": self.objective, "requirements": self.requirements.to_dict(),
               "domain": self.domain.to_dict(), "k_range": list(self.k_range),
               "worst_theta_deg": self.worst_theta_deg, "worst_inertia": self.worst_inertia}
        if self.domain.kind == "payload":
            out["worst_payload"] = self.worst_y
        out.update(binding=self.binding, margins_at_worst=self.margins_at_worst.to_dict(),
                   verified=None if self.verified is None else self.verified.to_dict(),
                   settling_time_s_worst=self.settling_time_s_worst,
                   settling_time_s_slowest=(None if self.verified is None else
                                            self.verified.slowest_settling_time_s),
                   converged=self.converged,
                   message=self.message, search_time_s=self.search_time_s,
                   n_evaluations=self.n_evaluations)
        return jsonable(out)


def tuning_domain(params, *, theta_range_deg=None, inertia_max=None, payload_max=None):
    """The domain from the arguments, else from the ``[tuning]`` defaults, checked.

    A default the user did not write (a preset's 20-140 deg on an actuator that reaches 120
    deg, a preset's inertia_max below a heavier link) is fitted to the actuator, and the
    domain's ``notes`` say what was used instead; a value the user wrote is used as written.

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
    if inertia_max is not None and payload_max is not None:
        raise OptionError("give inertia_max or payload_max, not both: a payload adds its own "
                          "inertia m l_p^2 and gravity torque",
                          arguments=("inertia_max", "payload_max"))
    notes = []
    if theta_range_deg is None:
        th_lo, th_hi = _default_theta_range(params, payload_max or 0.0, notes)
    else:
        th_lo, th_hi = check_theta_range("theta range", *theta_range_deg, params)
    if payload_max is not None:
        payload_max = check_range("payload_max", payload_max, 0.0, None, "kg")
        return TuningDomain(th_lo, th_hi, "payload", 0.0, payload_max, tuple(notes))
    if inertia_max is None:
        i_max, note = params.inertia_max()
        i_max = params.check_inertia(i_max, "tuning.inertia_max")
        notes += [note] if note else []
    else:
        i_max = params.check_inertia(inertia_max, "inertia_max")
    return TuningDomain(th_lo, th_hi, "inertia", params.dynamics.inertia, i_max, tuple(notes))


def _default_theta_range(params, payload_mass, notes):
    """``[tuning]``'s range [rad], the ends the user did not write fitted to where the
    actuator can be tuned (to 0.1 deg), with a note for each end moved."""
    t = params.tuning
    ranges = [tunable_range(params)]
    if payload_mass > 0:
        ranges.append(tunable_range(params, payload_mass=payload_mass))
    fit_lo = math.ceil(max(r.theta_lo_deg for r in ranges) * 10) / 10
    fit_hi = math.floor(min(r.theta_hi_deg for r in ranges) * 10) / 10
    if fit_lo >= fit_hi:
        raise InfeasibleError(f"no k_I can be tuned on this actuator: the joint can be held and "
                              f"stabilised only between {ranges[-1].theta_lo_deg:.2f} and "
                              f"{ranges[-1].theta_hi_deg:.2f} deg ({ranges[0].below} below)")
    written = {key for key in ("theta_min_deg", "theta_max_deg")
               if f"tuning.{key}" in params.explicit}
    if not written and not (fit_lo < t.theta_max_deg and t.theta_min_deg < fit_hi):
        notes.append(f"the preset's range {format_value(t.theta_min_deg)}-"
                     f"{format_value(t.theta_max_deg)} deg lies outside the angles where this "
                     f"actuator can be tuned: using all of them, {format_value(fit_lo)}-"
                     f"{format_value(fit_hi)} deg")
        return check_theta_range("the tunable range", fit_lo, fit_hi, params)
    ends = {}
    for key, value, fitted, why in (
            ("theta_min_deg", t.theta_min_deg, max(t.theta_min_deg, fit_lo), ranges[0].below),
            ("theta_max_deg", t.theta_max_deg, min(t.theta_max_deg, fit_hi), ranges[0].above)):
        ends[key] = value
        if fitted != value and key not in written:
            ends[key] = fitted
            notes.append(f"tuning.{key}={format_value(value)} deg (from the preset) is outside "
                         f"the angles where this actuator can be tuned ({why} beyond "
                         f"{format_value(fitted)} deg): using {format_value(fitted)} deg")
    for key in ends:
        check_theta(f"tuning.{key}", ends[key], params)
    return check_theta_range("tuning.theta_min_deg .. tuning.theta_max_deg",
                             ends["theta_min_deg"], ends["theta_max_deg"], params)


class _Problem:
    """The domain, model and parameters of one tuning run, with grid helpers."""

    def __init__(self, model, params, domain, requirements):
        self.model, self.params, self.domain, self.req = model, params, domain, requirements
        self.unit = params.pressure.gain_scale.unit  # of every gain in a message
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


#: IPOPT statuses that mean the bound is found: solved, or no step can improve it further.
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level",
              "Search_Direction_Becomes_Too_Small")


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
            "ipopt.tol": tol, "ipopt.max_iter": 200, "error_on_fail": False,
            "show_eval_warnings": False}  # a failed refinement is a ConvergenceWarning
    return ca.nlpsol(f"worst_{name}", "ipopt", {"x": z, "p": P, "f": f}, opts)


def _local_minima(values, shape, count):
    """Indices of the ``count`` lowest grid local minima (8-neighbourhood, edges included)."""
    from scipy.ndimage import minimum_filter  # scipy loads when a tuning runs, not with kitune
    v = values.reshape(shape)
    is_min = v <= minimum_filter(v, size=3, mode="constant", cval=np.inf)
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
        ok = solver.stats()["return_status"] in _CONVERGED
        ok_all &= ok
        prob.n_evaluations += solver.stats().get("iter_count", 0) + 1
        z = np.clip(res["x"].full().ravel(), 0.0, 1.0)
        cands = [z, np.where(z < 1e-6, 0.0, np.where(z > 1 - 1e-6, 1.0, z)), np.array(z0)]
        for zc in cands:
            th, y = d.theta_lo + zc[0] * span_t, d.y_lo + zc[1] * span_y
            val = prob.evaluate(name, th, y, k_i=k_i)[0]
            if best is None or sign * val < sign * best[0]:
                best = (val, th, y)
    if not ok_all:
        warnings.warn(f"IPOPT did not converge refining {name} from every start "
                      f"({solver.stats()['return_status']}); the best point found, or the grid "
                      f"value, is kept", ConvergenceWarning, stacklevel=3)
    return best[0], best[1], best[2], ok_all


def _upper_bound(prob, g, T, Y, shape, settings):
    """The smallest upper bound over the domain: (name, value, theta, y, converged)."""
    uppers, converged = {}, True
    overall = g["k_max"].min()
    for name in _UPPER:
        if g[name].min() > 1.5 * overall:
            continue  # far from binding anywhere on the grid
        starts = [(T[i], Y[i]) for i in _local_minima(g[name], shape, settings.n_starts)]
        val, wt, wy, ok = _refine(prob, name, +1, starts, settings.ipopt_tol)
        uppers[name] = (val, wt, wy)
        converged &= ok
    name = min(uppers, key=lambda k: uppers[k][0])
    return (name, *uppers[name], converged)


def _lower_bound(prob, g, T, Y, shape, settings):
    """The largest lower bound: (value, (name, theta, y) or None, converged)."""
    k_lo, info, converged = 0.0, None, True
    for name in _LOWER:
        if g[name].max() <= 0:
            continue
        starts = [(T[i], Y[i]) for i in _local_minima(-g[name], shape, settings.n_starts)]
        val, wt, wy, ok = _refine(prob, name, -1, starts, settings.ipopt_tol)
        converged &= ok
        if val > k_lo:
            k_lo, info = val, (name, wt, wy)
    return k_lo, info, converged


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

    Warns
    -----
    ConvergenceWarning
        When a local refinement does not converge (the result says ``converged=False``).

    Notes
    -----
    At each point the admissible gains form an interval [k_min, k_max] in closed form
    (``kitune.symbolic.closed_loop.gain_bounds``). Each bound is searched on a coarse grid,
    then minimised (upper bounds) or maximised (lower bounds) over the domain by IPOPT on the
    CasADi expressions with exact derivatives, started from the best grid minima, so the
    worst case is found to solver tolerance. max-gain takes the smallest upper bound;
    max-decay maximises the worst-case decay rate over the admissible interval with a bounded
    scalar search in log k (the worst case of unimodal functions is unimodal).
    """
    check_choice("objective", objective, OBJECTIVES)
    t0 = time.perf_counter()
    prob = _Problem(model, params, domain, requirements)
    th, y, T, Y = prob.grid(settings.n_theta, settings.n_y)
    shape = (th.size, y.size)
    g = prob.evaluate(_GRID_NAMES, T, Y)
    _check_feasible(prob, g, T, Y, shape)
    up_name, k_hi, hi_theta, hi_y, converged = _upper_bound(prob, g, T, Y, shape, settings)
    k_lo, lo_info, ok = _lower_bound(prob, g, T, Y, shape, settings)
    converged &= ok
    if k_hi <= 0:     # the refinement found a point beyond the grid's where no gain works
        raise InfeasibleError(
            f"no k_I > 0 meets {_UPPER[up_name]} at {_where(prob, hi_theta, hi_y)} (it needs "
            f"k_I <= {k_hi:.4g} {prob.unit}); narrow the domain or relax the requirement")
    if k_lo >= k_hi:
        name, wt, wy = lo_info
        raise InfeasibleError(
            f"the requirements conflict: {_LOWER[name]} needs k_I >= {k_lo:.4g} {prob.unit} at "
            f"{_where(prob, wt, wy)}, but {_UPPER[up_name]} needs k_I <= {k_hi:.4g} at "
            f"{_where(prob, hi_theta, hi_y)}; relax one of them or narrow the domain")
    if objective == "max-gain":
        k_i, worst_theta, worst_y, binding = k_hi, hi_theta, hi_y, _UPPER[up_name]
        message = (f"largest admissible gain; {_UPPER[up_name]} binds at "
                   f"{_where(prob, hi_theta, hi_y)}")
    else:
        k_i, worst_theta, worst_y, ok = _max_decay(prob, T, Y, shape, k_lo, k_hi, settings)
        converged &= ok
        if math.isclose(k_i, k_hi, rel_tol=1e-6):  # the decay peaks beyond the upper bound
            binding, worst_theta, worst_y = _UPPER[up_name], hi_theta, hi_y
        elif lo_info is not None and k_i <= k_lo * (1 + 1e-6):
            binding, worst_theta, worst_y = _LOWER[lo_info[0]], lo_info[1], lo_info[2]
        else:  # inside the admissible range: no requirement binds, the slowest point does
            binding = "none"
        message = ("gain maximising the worst-case decay rate; "
                   + (f"{binding} binds at " if binding != "none" else "slowest decay at ")
                   + _where(prob, worst_theta, worst_y))
    search_time = time.perf_counter() - t0
    verified = verify_gain(model, params, domain, requirements, k_i,
                           n_points=settings.verify_points,
                           n_python_control=settings.cross_check_points,
                           extra=[(worst_theta, worst_y)]) if verify else None
    return TuningResult(
        k_i=float(k_i), objective=objective, requirements=requirements, domain=domain,
        k_range=(float(k_lo), float(k_hi)), worst_theta=float(worst_theta),
        worst_y=float(worst_y), worst_inertia=float(prob.evaluate(
            ["inertia_total"], worst_theta, worst_y)["inertia_total"][0]),
        binding=binding, margins_at_worst=_margins_at(prob, worst_theta, worst_y, k_i),
        verified=verified, converged=converged, message=message,
        n_evaluations=prob.n_evaluations, search_time_s=search_time,
        actuator=params.identity(), gain_scale=params.pressure.gain_scale)


def _margins_at(prob, theta, y, k_i):
    d = prob.domain
    sweep = margin_sweep(prob.model, prob.params, [theta], k_i,
                         **({"payload_mass": y} if d.kind == "payload" else {"inertia": y}))
    return PointMargins(float(sweep.gain_margin[0]), float(sweep.phase_margin_deg[0]),
                        float(sweep.delay_margin[0]), float(sweep.damping_min[0]),
                        float(sweep.decay_rate[0]))


def _where(prob, theta, y):
    d = prob.domain
    load = (f"I = {y:.4g} kg m^2" if d.kind == "inertia" else f"payload {y:.4g} kg")
    return f"theta = {math.degrees(theta):.1f} deg, {load}"


def _max_decay(prob, T, Y, shape, k_lo, k_hi, settings):
    """Bounded scalar search in log k of the worst-case (grid) decay, then a refined worst
    point."""
    lo = math.log(max(k_lo, k_hi * 1e-9))
    hi = math.log(k_hi)

    from scipy.optimize import minimize_scalar

    def worst(logk):
        return prob.evaluate(["decay_rate"], T, Y, k_i=math.exp(logk))["decay_rate"].min()
    res = minimize_scalar(lambda x: -worst(x), bounds=(lo, hi), method="bounded",
                          options={"xatol": settings.log_gain_tol})
    ends = [k for k in (k_lo, k_hi) if k > 0]
    candidates = [min(max(math.exp(res.x), k_lo), k_hi)] + ends
    _, k_i = max((worst(math.log(k)), k) for k in candidates)
    decay = prob.evaluate(["decay_rate"], T, Y, k_i=k_i)["decay_rate"]
    starts = [(T[i], Y[i]) for i in _local_minima(decay, shape, settings.n_starts)]
    _, wt, wy, ok = _refine(prob, "decay_rate", +1, starts, settings.ipopt_tol, k_i=k_i)
    return k_i, wt, wy, ok and bool(res.success)


#: What each feasibility check needs of the model, and when a point passes it.
_CONDITIONS = {
    "held": (("held",), lambda v: v["held"]),
    "stable": (("unstable_for_all",), lambda v: ~v["unstable_for_all"]),
    "damping": (("damping_possible",), lambda v: v["damping_possible"]),
    "decay": (("decay_possible",), lambda v: v["decay_possible"]),
    "interval": (("k_min", "k_max"), lambda v: v["k_min"] < v["k_max"]),
}


def _passes(prob, condition, theta, y):
    names, test = _CONDITIONS[condition]
    return test(prob.evaluate(names, theta, y))


def _check_feasible(prob, g, T, Y, shape):
    """Raise InfeasibleError, with the place, reason and a tunable sub-range, if needed."""
    u = g["u_eq_gravity"]
    bad = ~_CONDITIONS["held"][1](g)
    if bad.any():
        pressure = prob.params.pressure
        lo, hi = pressure.control_range
        i = int(np.argmax(np.abs(u - (lo + hi) / 2)))
        side = (f"> {hi:g}: the biceps at its highest pressure cannot hold the load there"
                if u[i] > hi else
                f"< {lo:g}: the triceps at its highest pressure cannot hold the link there")
        unit = " bar" if pressure.cocontraction else ""
        raise InfeasibleError(f"the joint cannot be held at {_where(prob, T[i], Y[i])}: it "
                              f"needs {pressure.control_name} = {u[i]:.3g}{unit} {side}"
                              f"{_tunable(prob, 'held', T, Y, ~bad, shape)}")
    bad = g["unstable_for_all"]
    if bad.any():
        i = int(np.argmin(g["stiffness_eff"]))
        raise InfeasibleError(
            f"no k_I > 0 is stable at {_where(prob, T[i], Y[i])}: gravity exceeds the muscles' "
            f"stiffness (S_eff = {g['stiffness_eff'][i]:.3g} N m/rad)"
            f"{_tunable(prob, 'stable', T, Y, ~bad, shape)}")
    for condition, flag, what in (
            ("damping", "damping_possible", f"damping >= {prob.req.damping_min:g}"),
            ("decay", "decay_possible", f"decay rate >= {prob.req.decay_rate_min:g} 1/s")):
        bad = ~g[flag]
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            best = _best_reachable(prob, T[i], Y[i], flag)
            raise InfeasibleError(f"no k_I gives {what} at {_where(prob, T[i], Y[i])} (the best "
                                  f"any gain reaches there is {best:.3g})"
                                  f"{_tunable(prob, condition, T, Y, ~bad, shape)}")
    bad = g["k_min"] >= g["k_max"]
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InfeasibleError(
            f"at {_where(prob, T[i], Y[i])} the requirements leave no gain: they need "
            f"{g['k_min'][i]:.4g} <= k_I <= {g['k_max'][i]:.4g} {prob.unit}"
            f"{_tunable(prob, 'interval', T, Y, ~bad, shape)}")


def _best_reachable(prob, theta, y, flag):
    k_lim = prob.evaluate(["k_lim_gravity"], theta, y)["k_lim_gravity"][0]
    ks = np.geomspace(k_lim * 1e-8, k_lim, 400)
    name = "damping_min" if flag == "damping_possible" else "decay_rate"
    return float(prob.evaluate([name], np.full(ks.size, theta), y, k_i=ks)[name].max())


def _bisect_edge(passes, good, bad, steps=40):
    """The edge between a passing and a failing value of one scalar, by bisection."""
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if passes(mid) else (good, mid)
    return good


def _tunable(prob, condition, T, Y, good, shape):
    """'; the range θ >= X can be tuned' style hints, X the condition's true edge (bisection
    on the closed form, to well under 0.1 deg and 1 % of a payload), from the grid mask."""
    th = T.reshape(shape)[:, 0]
    ys = Y.reshape(shape)[0]
    ok = good.reshape(shape)
    rows = ok.all(axis=1)

    def all_y(theta):
        return bool(_passes(prob, condition, np.full(ys.size, theta), ys).all())
    hints = []
    if rows.any() and rows[-1]:
        j = th.size - 1
        while j > 0 and rows[j - 1]:
            j -= 1
        if j > 0:
            edge = _bisect_edge(all_y, th[j], th[j - 1])
            hints.append(f"the range theta >= {math.ceil(math.degrees(edge) * 10) / 10:.1f} deg "
                         f"can be tuned")
    if rows.any() and rows[0] and not rows.all():
        j = 0
        while j < th.size - 1 and rows[j + 1]:
            j += 1
        edge = _bisect_edge(all_y, th[j], th[j + 1])
        hints.append(f"the range theta <= {math.floor(math.degrees(edge) * 10) / 10:.1f} deg "
                     f"can be tuned")
    cols = ok.all(axis=0)
    if prob.domain.kind == "payload" and cols[0] and not cols.all():
        j = 0
        while j < ys.size - 1 and cols[j + 1]:
            j += 1
        fine = np.linspace(prob.domain.theta_lo, prob.domain.theta_hi, 401)

        def all_theta(mass):
            return bool(_passes(prob, condition, fine, np.full(fine.size, mass)).all())
        edge = _bisect_edge(all_theta, ys[j], ys[j + 1])
        hints.append(f"payloads up to {edge:.3g} kg can be tuned over the whole range")
    return ("; " + "; ".join(hints)) if hints else ""


def verify_gain(model, params, domain, requirements, k_i, *, n_points=10_000,
                n_python_control=200, extra=()):
    """Re-check a gain on a dense grid of the domain, and with python-control where it is
    tightest.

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
    n_points : int
        At least this many grid points for the closed-form margins and the AD-Jacobian poles
        (all of them on the angle axis when the domain has one inertia or payload).
    n_python_control : int
        Points also checked with python-control's ``stability_margins``: the corners, the
        extra points, and the grid's lowest points of every margin (0, without extra points:
        the grid only).
    extra : sequence of (theta, y)
        More points to check, e.g. the reported worst case ([rad], [kg m^2] or [kg]).

    Returns
    -------
    Verification
        Over the grid, with ``at_worst`` for the first extra point.
    """
    prob = _Problem(model, params, domain, requirements)
    if domain.y_hi > domain.y_lo:
        n_y = max(2, int(math.ceil(math.sqrt(n_points / 4))))
        n_theta = int(math.ceil(n_points / n_y))
    else:
        n_theta, n_y = n_points, 1
    _, _, T, Y = prob.grid(n_theta, n_y)
    T = np.r_[T, [p[0] for p in extra]]
    Y = np.r_[Y, [p[1] for p in extra]]
    n_grid = T.size - len(extra)
    vary = {domain.vary_name: Y}
    cf = model.evaluate(["gain_margin", "phase_margin_deg", "jacobian"], T, params, k_i=k_i,
                        vary=vary)
    # poles from the AD Jacobian's eigenvalues, independent of the closed-form roots
    eig = np.linalg.eigvals(cf["jacobian"])
    damping = np.min(-eig.real / np.abs(eig), axis=1)
    decay = -eig.real.max(axis=1)
    pick = _cross_check_points(cf, damping, decay, n_grid, (n_theta, n_y), n_python_control)
    pc_gm = pc_pm = np.empty(0)   # n_python_control 0 and no extra points: the grid only
    if pick.size:
        kw = {"payload_mass": Y[pick]} if domain.kind == "payload" else {"inertia": Y[pick]}
        pc = margin_sweep(model, params, T[pick], k_i, method="python-control", **kw)
        pc_gm, pc_pm = pc.gain_margin, pc.phase_margin_deg
    gm, pm = cf["gain_margin"].copy(), cf["phase_margin_deg"].copy()
    both_inf = np.isinf(pc_gm) & np.isinf(gm[pick])
    gm_diff = np.where(both_inf, 0.0, np.abs(np.where(both_inf, 0.0, pc_gm - gm[pick]))
                       / np.maximum(np.abs(np.where(both_inf, 1.0, pc_gm)), 1e-300))
    pm_diff = np.abs(pc_pm - pm[pick])
    gm[pick] = np.minimum(gm[pick], pc_gm)
    pm[pick] = np.minimum(pm[pick], pc_pm)
    r = requirements

    def summary(sl, at_worst=None):
        inside = (pick >= sl.start) & (pick < sl.stop)
        g_min, p_min = float(gm[sl].min()), float(pm[sl].min())
        zeta, alpha = float(damping[sl].min()), float(decay[sl].min())
        met = (g_min >= r.gain_margin * (1 - 1e-6) and p_min >= r.phase_margin_deg - 1e-4
               and zeta >= r.damping_min - 1e-6 and alpha >= r.decay_rate_min * (1 - 1e-6)
               and alpha > 0)
        return Verification(sl.stop - sl.start, int(inside.sum()), g_min, p_min, zeta, alpha,
                            bool(met), float(np.max(gm_diff[inside], initial=0.0)),
                            float(np.max(pm_diff[inside], initial=0.0)), at_worst)
    worst = summary(slice(n_grid, n_grid + 1)) if extra else None
    return summary(slice(0, n_grid), worst)


def _cross_check_points(cf, damping, decay, n_grid, shape, count):
    """Indices for python-control: the extra points, then ``count`` grid points (all of them if
    the grid is smaller): its corners, the lowest points of each margin, evenly spread ones."""
    n_theta, n_y = shape
    count = min(count, n_grid)
    grid = dict.fromkeys([0, n_y - 1, (n_theta - 1) * n_y, n_theta * n_y - 1])
    per = max(1, count // 8)
    for values in (cf["gain_margin"], cf["phase_margin_deg"], damping, decay):
        for i in np.argsort(values[:n_grid], kind="stable")[:per]:
            grid.setdefault(int(i))
    for i in np.linspace(0, n_grid - 1, 2 * count).astype(int):
        if len(grid) >= count:
            break
        grid.setdefault(int(i))
    return np.array(list(grid)[:count] + list(range(n_grid, cf["gain_margin"].size)), dtype=int)
