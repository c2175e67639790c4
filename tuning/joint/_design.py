"""The joint's own design: geometry, muscles and pressures chosen by IPOPT on kitune's graph.

The free parameters (TOML names, each scaled to [0, 1] over its bounds) move entries of the
parameter vector of the model's CasADi graph, so every quantity below is an expression of
them with exact AD derivatives:

- the reachable range, min(θ_b, θ_t, π) (``symbolic.geometry.reach_expressions``), as an
  epigraph: ρ <= θ_b, ρ <= θ_t;
- the peak torque at the top of the control range, with its angle a variable below the reach
  (or the torque at a given angle);
- the robust safe gain over the required range and load: one variable t below each grid
  point's closed-form upper bounds (GM, PM, and damping and decay when required) and above its
  lower bounds, refined on the final design by ``choose_integral_gain`` on its dense grid;
- the worst-case decay rate α with the gain k a variable: at every grid point the cubic in
  s + α is Hurwitz (a2 - 3α >= 0, c0 = k b0 - α(α² - a2 α + a1) >= 0 and
  (a2 - 3α)(3α² - 2 a2 α + a1) >= c0), with k within the margins' bounds.

Constraints: a minimum reach, a torque at an angle (the control at the top of its range), a
payload held over the range (u_eq within the control range at every grid angle), the range
inside the reach for the gain objectives, and every parameter's own range; the result must be
a valid actuator (``apply_overrides``). Several starts (the initial design and a Latin
hypercube); the best feasible one is kept and verified by the independent routes
(``reachable_range``, a dense torque scan, ``choose_integral_gain``).
"""

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...symbolic import ActuatorError, InfeasibleError, OptionError, apply_overrides
from ...symbolic.errors import format_value
from ...symbolic.params import PARAM_NAMES, PARAMETERS, parameter, parse_key_range
from ...symbolic.results import Result
from ...symbolic.statics import reachable_range

__all__ = ["DESIGN_KEYS", "DESIGN_OBJECTIVES", "N_STARTS", "JointDesign", "design_joint",
           "parse_bounds"]

#: The parameters a design can move: the insertion geometry, each muscle's size and law
#: parameters, and the pressures.
DESIGN_KEYS = ("geometry.a", "geometry.b", "geometry.r", "geometry.h_a", "geometry.h_b",
               *(f"{m}.{k}" for m in ("biceps", "triceps")
                 for k in ("l0", "r0", "alpha0_deg", "k_end", "f_max", "eps_max")),
               "pressure.p0_bar", "pressure.p_max_bar")
#: What a design maximises.
DESIGN_OBJECTIVES = ("reach", "torque", "gain", "decay")
#: IPOPT starts: the initial design and a Latin hypercube in the bounds.
N_STARTS = 8
#: Angles of the grid over the required range (the gain, decay and payload constraints).
N_GRID = 25
#: Cutting-plane rounds: the grid, then the dense grid's missed angles added to it.
_ROUNDS = 4
#: Angles of the dense check of each round, and how many missed angles a round adds.
_DENSE = 801
_MISSED = 4
#: A constraint is active (it limits the design) within this relative slack.
_ACTIVE = 1e-5
#: IPOPT statuses that end a start at an optimum.
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: A start's constraints may be violated by this much (scaled) and count as met.
_FEASIBLE = 1e-10

_OBJECTIVE_TEXT = {"reach": "the reachable range", "torque": "the peak torque",
                   "gain": "the robust safe gain", "decay": "the worst-case decay rate"}


@dataclass(frozen=True)
class JointDesign(Result):
    """A designed joint: the free parameters before and after, every objective and constraint,
    and what limits the design.

    Attributes
    ----------
    objective : str
        One of ``DESIGN_OBJECTIVES``.
    objective_text : str
        What was maximised, in words (with the angle for a torque at ``at_deg``).
    free : tuple of str
        The free parameters' TOML names.
    bounds : dict
        Key -> (low, high) [TOML units].
    before, after : dict
        Key -> value [TOML units].
    quantities : list of dict
        ``name``, ``unit``, ``before``, ``after``, ``required`` (text, or None), ``met``: the
        objective and every constraint, by the independent routes.
    objective_before, objective_after : float
        The objective by its independent route [``objective_unit``].
    objective_nlp : float
        The NLP's own value at the optimum (the gain objectives on their grid: at least the
        refined value) [``objective_unit``].
    objective_unit : str
        Its unit.
    limited_by : list of str
        The bounds and constraints active at the optimum.
    starts : int
        IPOPT starts.
    solved : int
        IPOPT runs that ended at a feasible, valid design.
    optimum : bool
        Whether the design is where an IPOPT run converged; False: a start that meets every
        constraint and that no run improved on (a feasible set of one point, say).
    params : ActuatorParams
        The designed actuator (not in ``to_dict``).
    """

    objective: str
    objective_text: str
    free: tuple
    bounds: dict
    before: dict
    after: dict
    quantities: list
    objective_before: float
    objective_after: float
    objective_nlp: float
    objective_unit: str
    limited_by: list
    starts: int
    solved: int
    optimum: bool
    params: object = field(repr=False, default=None)

    def to_dict(self):
        """Plain data, units beside the values.

        Returns
        -------
        dict
        """
        return {"objective": self.objective, "objective_text": self.objective_text,
                "free": list(self.free),
                "parameters": [{"key": k, "unit": PARAMETERS[k].unit, "before": self.before[k],
                                "after": self.after[k], "bound_lo": self.bounds[k][0],
                                "bound_hi": self.bounds[k][1]} for k in self.free],
                "quantities": self.quantities,
                "objective_before": self.objective_before,
                "objective_after": self.objective_after, "objective_nlp": self.objective_nlp,
                "objective_unit": self.objective_unit, "limited_by": list(self.limited_by),
                "starts": self.starts, "solved": self.solved, "optimum": self.optimum}


def parse_bounds(items, free):
    """``KEY=LO:HI`` items as {key: (lo, hi)}, each a free key, inside its schema range.

    Parameters
    ----------
    items : sequence of str
        The ``--bound`` items [TOML units].
    free : sequence of str
        The free keys.

    Returns
    -------
    dict
    """
    out = {}
    for item in items:
        key, lo, hi = parse_key_range(item, "bound", "geometry.b=0.01:0.05")
        if key not in free:
            raise OptionError(f"bound {key}: not a free parameter (free: {', '.join(free)}); "
                              f"add it to free, or leave the bound out", arguments=("bound",))
        row = PARAMETERS[key]
        if key in out:
            raise OptionError(f"bound {key} is given twice", arguments=("bound",))
        row.check(lo, f"bound {key} low")
        row.check(hi, f"bound {key} high")
        out[key] = (lo, hi)
    return out


def _check_free(params, free):
    if not free:
        raise OptionError("free: give at least one parameter to design, e.g. geometry.b",
                          arguments=("free",))
    for key in free:
        row = parameter(key, option="free")
        if key not in DESIGN_KEYS:
            raise OptionError(f"free {key}: not a design parameter; a design moves "
                              f"{', '.join(DESIGN_KEYS)}", arguments=("free",))
        if row.used_by in ("linear", "mckibben") and getattr(params, row.section).law != \
                row.used_by:
            raise OptionError(f"free {key}: not used by {row.section}.law = "
                              f"\"{getattr(params, row.section).law}\"", arguments=("free",))
        if row.used_by == "co-contraction" and not params.pressure.cocontraction:
            raise OptionError(f"free {key}: used by pressure.mode = \"co-contraction\" only",
                              arguments=("free",))
    if len(set(free)) < len(free):
        raise OptionError(f"free: a parameter is named twice ({', '.join(free)})",
                          arguments=("free",))


def _default_bounds(params, key):
    """The schema's range, closed inside open ends, and finite."""
    row = PARAMETERS[key]
    current = _value(params, key)
    lo = row.lo if row.lo is not None else current - 10 * abs(current) - 1
    hi = row.hi if row.hi is not None else current + 10 * abs(current) + 1
    span = hi - lo
    return (lo + 1e-9 * span if row.lo_open else lo, hi - 1e-9 * span if row.hi_open else hi)


def _value(params, key):
    row = PARAMETERS[key]
    return float(getattr(getattr(params, row.section), row.name))


class _Graph:
    """The quantities as expressions of the scaled free variables x."""

    def __init__(self, model, params, free, bounds):
        self.free = free
        self.x = ca.SX.sym("x", len(free))
        self.lo = np.array([bounds[k][0] for k in free])
        self.hi = np.array([bounds[k][1] for k in free])
        p = ca.SX(ca.DM(params.vector()))
        for j, key in enumerate(free):
            row = PARAMETERS[key]
            p[PARAM_NAMES.index(row.slot)] = (self.lo[j] + self.x[j] * (self.hi[j] - self.lo[j])) \
                * row.factor
        self.p = p
        self.f = model.function(["torque", "u_max", "u_min", "u_eq_gravity", "eps_biceps",
                                 "eps_max_biceps", "biceps_shortest", "reach_triceps", "a2",
                                 "a1", "b0", "k_gain", "k_phase", "k_damping", "k_decay_hi",
                                 "k_min"])

    def at(self, theta, p=None, k_i=1.0, req=(1.0, 0.0, 0.0, 0.0)):
        """The quantities at an angle, as a dict of SX."""
        out = self.f(theta, 0.0, k_i, self.p if p is None else p, ca.DM(req))
        names = self.f.name_out()
        return dict(zip(names, out))

    def with_slot(self, slot, value):
        p = ca.SX(self.p)
        p[PARAM_NAMES.index(slot)] = value
        return p

    def torque_top(self, theta):
        q = self.at(theta)
        return self.f(theta, q["u_max"], 1.0, self.p, ca.DM([1.0, 0, 0, 0]))[0]

    def values_of(self, x):
        return {k: float(self.lo[j] + x[j] * (self.hi[j] - self.lo[j]))
                for j, k in enumerate(self.free)}


class _Problem:
    """The NLP: variables (x, extra), objective to minimise, constraints with labels."""

    def __init__(self):
        self.extra, self.extra_lo, self.extra_hi, self.extra_start = [], [], [], []
        self.extra_scale = []
        self.rows = []   # (label, expression, lower, upper, scale)

    def var(self, name, lo, hi, start, scale=1.0):
        """A variable besides the free parameters, in units of ``scale``."""
        v = ca.SX.sym(name)
        self.extra.append(v)
        self.extra_lo.append(lo)
        self.extra_hi.append(hi)
        self.extra_start.append(start)
        self.extra_scale.append(scale)
        return v

    def at_least(self, label, expression, level, scale):
        self.rows.append((label, expression, level, math.inf, scale))

    def at_most(self, label, expression, level, scale):
        self.rows.append((label, expression, -math.inf, level, scale))


def _grid(domain):
    theta = np.linspace(domain.theta_lo, domain.theta_hi, N_GRID)
    loads = [domain.y_lo] if domain.y_hi <= domain.y_lo else [domain.y_lo, domain.y_hi]
    return theta, loads


def _reference_gain(model, params, domain, requirements):
    """The initial design's grid bound (a scale for the gain variables)."""
    theta, loads = _grid(domain)
    ks = [np.min(model.evaluate("k_max", theta, params, vary={domain.vary_name: y},
                                requirements=requirements.vector())) for y in loads]
    k = float(min(ks))
    return k if k > 0 and math.isfinite(k) else 1.0


def design_joint(model, params, free, *, objective, bounds=None, at_deg=None,
                 min_reach_deg=None, min_torque=None, hold_payload=None, domain=None,
                 requirements=None, n_starts=N_STARTS, seed=0):
    """The joint that maximises an objective subject to the constraints, by IPOPT.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The initial design (every parameter not free stays as it is).
    free : sequence of str
        The design variables, TOML names from ``DESIGN_KEYS``.
    objective : str
        ``"reach"``, ``"torque"`` (the peak, or at ``at_deg``), ``"gain"`` (the robust safe
        gain over ``domain``) or ``"decay"`` (the best worst-case decay rate there).
    bounds : dict, optional
        Key -> (low, high) [TOML units]; default the schema's range.
    at_deg : float, optional
        With ``objective="torque"``: the torque at this angle instead of the peak [deg].
    min_reach_deg : float, optional
        The reach must be at least this [deg].
    min_torque : tuple of float, optional
        (T [N m], angle [deg]): the torque at that angle, the control at the top of its range,
        at least T.
    hold_payload : float, optional
        A tip payload [kg] the joint must hold over the domain's angles.
    domain : TuningDomain
        The required range and load (the gain objectives; the range must stay reachable).
    requirements : Requirements
        GM, PM, damping and decay for the gain objectives.
    n_starts : int
        IPOPT starts (the initial design first).
    seed : int
        Of the Latin hypercube of the other starts.

    Returns
    -------
    JointDesign

    Raises
    ------
    OptionError
        A key that is not a design parameter, a bad bound.
    InfeasibleError
        No start ends at a design meeting every constraint (the message names the constraint
        furthest from met, and the best value reached).
    """
    from ..design import Requirements
    if objective not in DESIGN_OBJECTIVES:
        raise OptionError(f"objective {objective!r}: one of {', '.join(DESIGN_OBJECTIVES)}",
                          arguments=("objective",))
    free = tuple(free)
    _check_free(params, free)
    requirements = requirements or Requirements()
    given = dict(bounds or {})
    bounds = {k: given.get(k) or _default_bounds(params, k) for k in free}
    if at_deg is not None and objective != "torque":
        raise OptionError("at_deg: the angle of the torque objective; give objective torque, "
                          "or leave it out", arguments=("at_deg",))
    if objective in ("gain", "decay") and domain is None:
        raise OptionError("domain: the gain objectives need the required range and load",
                          arguments=("domain",))
    graph = _Graph(model, params, free, bounds)
    x0 = np.clip([(_value(params, k) - bounds[k][0]) / (bounds[k][1] - bounds[k][0])
                  for k in free], 0.0, 1.0)
    starts = [x0] + list(_latin(len(free), n_starts - 1, seed))
    n_starts = len(starts)
    angles = None if domain is None else np.linspace(domain.theta_lo, domain.theta_hi, N_GRID)
    for _ in range(_ROUNDS):   # cutting planes: the grid's angles, then where it missed
        prob, ref = _formulate(graph, objective, at_deg, min_reach_deg, min_torque,
                               hold_payload, domain, requirements, model, params, angles)
        best, solved, worst_violation, lbg, ubg = _solve(graph, prob, starts, params)
        if best is None:
            _infeasible(prob, worst_violation, free)
        missed = _missed_angles(model, best[4], objective, hold_payload, domain, requirements,
                                best[1][len(free):] * np.array(prob.extra_scale))
        if angles is None or not missed.size:
            break
        angles = np.union1d(angles, missed)
        starts = [best[1][:len(free)], x0]
    f, z, g, values, designed, optimum = best
    return _result(model, params, designed, graph, prob, objective, at_deg, min_reach_deg,
                   min_torque, hold_payload, domain, requirements, bounds, values, z, g, lbg,
                   ubg, -f * ref, n_starts, solved, optimum)


def _solve(graph, prob, starts, params):
    """IPOPT from every start: the best start that meets every constraint and is a valid
    actuator (objective, z, g, values, params), how many did, and the least violated of
    the others."""
    n = len(graph.free)
    best, solved, worst_violation = None, 0, None
    solver, lbg, ubg = _solver(graph, prob)
    lbx = np.r_[np.zeros(n), prob.extra_lo]
    ubx = np.r_[np.ones(n), prob.extra_hi]
    for xs in starts:
        z0 = np.r_[xs, prob.extra_start]
        res = solver(x0=z0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        converged = solver.stats()["return_status"] in _CONVERGED
        # the start itself is a candidate too: a feasible start is never lost to a run
        # that did not converge (a feasible set of one point, say)
        for z, from_ipopt in ((np.clip(res["x"].full().ravel(), lbx, ubx), True), (z0, False)):
            g = prob.g_function(z).full().ravel()
            violation = np.maximum(lbg - g, 0) + np.maximum(g - ubg, 0)
            worst = int(np.argmax(violation)) if violation.size else None
            if worst is not None and violation[worst] > _FEASIBLE:
                if worst_violation is None or violation[worst] < worst_violation[0]:
                    worst_violation = (violation[worst], worst, g[worst])
                continue
            if from_ipopt and not converged:
                continue
            values = graph.values_of(z[:n])
            try:
                designed = apply_overrides(params, values)
            except ActuatorError:
                continue
            solved += from_ipopt
            f = float(prob.f_function(z))
            if best is None or f < best[0] - 1e-12 * abs(best[0]):
                best = (f, z, g, values, designed, from_ipopt)
    return best, solved, worst_violation, lbg, ubg


def _missed_angles(model, designed, objective, hold_payload, domain, requirements, extra):
    """Angles of a dense grid where the design breaks a grid constraint between the grid's
    own angles (the load not held, the gain above a bound, the decay below its level): the
    worst few, to add to the grid."""
    if domain is None:
        return np.array([])
    theta = np.linspace(domain.theta_lo, domain.theta_hi, _DENSE)
    loads = _grid(domain)[1]
    slack = np.full(theta.size, np.inf)
    if hold_payload is not None:
        held = model.evaluate("held", theta, designed, vary={"payload_mass": hold_payload},
                              check=False)
        slack = np.minimum(slack, np.where(held, np.inf, -1.0))
    if objective in ("gain", "decay"):
        k = float(extra[0])
        for y in loads:
            v = model.evaluate(["held", "k_max", "decay_rate"], theta, designed, k_i=k,
                               vary={domain.vary_name: y},
                               requirements=requirements.vector(), check=False)
            slack = np.minimum(slack, np.where(v["held"], v["k_max"] / k - 1, -1.0))
            if objective == "decay":
                slack = np.minimum(slack, v["decay_rate"] / max(float(extra[1]), 1e-300) - 1)
    bad = np.flatnonzero(slack < -1e-9)
    return theta[bad[np.argsort(slack[bad])][:_MISSED]]


def _latin(n, count, seed):
    rng = np.random.default_rng(seed)
    if count <= 0:
        return []
    cut = (np.arange(count)[:, None] + rng.random((count, n))) / count
    for j in range(n):
        cut[:, j] = cut[rng.permutation(count), j]
    return list(cut)


def _formulate(graph, objective, at_deg, min_reach_deg, min_torque, hold_payload, domain,
               requirements, model, params, angles):
    """The NLP of one design problem, and the objective's reference scale."""
    prob = _Problem()
    _validity_rows(graph, prob, params)
    rr = reachable_range(params)
    theta_scan = np.linspace(1e-3, rr.theta_max, 400)
    torque0 = np.asarray(model.evaluate("torque", theta_scan, params,
                                        u=params.pressure.control_range[1])).ravel()
    ref = 1.0
    if objective == "reach":
        rho = prob.var("reach", 0.0, math.pi, rr.theta_max)
        _reachable(graph, prob, "reach", rho, at_most=True)
        prob.objective, ref = -rho / math.pi, math.pi
    elif objective == "torque":
        ref = max(float(np.max(np.abs(torque0))), 1e-9)
        if at_deg is None:
            at = prob.var("theta_peak", 0.0, math.pi, float(theta_scan[np.argmax(torque0)]))
            label = "the peak torque's angle"
        else:
            at, label = math.radians(at_deg), f"{format_value(at_deg)} deg"
        _reachable(graph, prob, label, at)
        prob.objective = -graph.torque_top(at) / ref
    if min_reach_deg is not None:
        _reachable(graph, prob, f"reach >= {format_value(min_reach_deg)} deg",
                   math.radians(min_reach_deg))
    if min_torque is not None:
        level, deg = min_torque
        at = math.radians(deg)
        prob.at_least(f"torque at {format_value(deg)} deg >= {format_value(level)} N m",
                      graph.torque_top(at), level, max(abs(level), 1e-9))
        _reachable(graph, prob, f"{format_value(deg)} deg reachable", at)
    if domain is not None and (objective in ("gain", "decay") or hold_payload is not None):
        _reachable(graph, prob, f"the range's {format_value(math.degrees(domain.theta_hi))} "
                   f"deg reachable", domain.theta_hi)
    if hold_payload is not None:
        p_m = graph.with_slot("payload_mass", float(hold_payload))
        for th in angles:
            q = graph.at(th, p=p_m)
            where = f"{format_value(hold_payload)} kg held at {math.degrees(th):.4g} deg"
            prob.at_least(f"{where} (u_eq >= u_min)", q["u_eq_gravity"] - q["u_min"], 0.0, 1.0)
            prob.at_most(f"{where} (u_eq <= u_max)", q["u_eq_gravity"] - q["u_max"], 0.0, 1.0)
    if objective in ("gain", "decay"):
        ref = _reference_gain(model, params, domain, requirements)
        _gain_rows(graph, prob, objective, domain, requirements, ref, model, params, angles)
        if objective == "decay":
            ref = prob.decay_ref
    return prob, ref


def _reachable(graph, prob, label, angle, at_most=False):
    """angle <= θ_b and angle <= θ_t as smooth constraints: the biceps not fully contracted
    there (ε_b(angle) <= ε_max,b) and not past its shortest length (angle <= π - ψ), the
    triceps not fully stretched (angle <= θ_t). ``at_most``: the labels say that the angle
    (a variable) is limited, not required."""
    q = graph.at(angle)
    for limit, expression in (
            ("the biceps' full contraction", q["eps_biceps"] - q["eps_max_biceps"]),
            ("the biceps' shortest length, where its moment arm ends",
             angle - q["biceps_shortest"]),
            ("the triceps' full stretch", angle - q["reach_triceps"])):
        prob.at_most(f"{label} <= {limit}" if at_most else f"{label} ({limit})", expression,
                     0.0, 1.0)


def _validity_rows(graph, prob, params):
    """The parameters' rules across sections (``ActuatorParams``' checks) that the free
    parameters can break: the hooks' offsets inside their links and the biceps line in front
    of the joint, the biceps fitting between its hooks, the rest pressure inside the range."""
    e = {n: graph.p[PARAM_NAMES.index(n)] for n in ("a", "b", "h_a", "h_b", "l0_b", "p0",
                                                     "p_max")}
    moved = {PARAMETERS[k].slot for k in graph.free}
    if moved & {"a", "b", "h_a", "h_b"}:
        for h, ell in (("h_a", "a"), ("h_b", "b")):
            prob.at_least(f"|geometry.{h}| < geometry.{ell}", e[ell] - e[h], 1e-9, 1.0)
            prob.at_least(f"|geometry.{h}| < geometry.{ell}", e[ell] + e[h], 1e-9, 1.0)
        if moved & {"h_a", "h_b"}:   # without offsets the line passes through the joint
            prob.at_least("the biceps line in front of the joint (a h_b + b h_a >= 0)",
                          e["a"] * e["h_b"] + e["b"] * e["h_a"], 0.0, 1.0)
    if moved & {"a", "b", "l0_b"}:
        prob.at_least("biceps.l0 <= geometry.a + geometry.b", e["a"] + e["b"] - e["l0_b"], 0.0,
                      1.0)
    if moved & {"p0", "p_max"} and params.pressure.cocontraction:
        prob.at_least("pressure.p0_bar <= pressure.p_max_bar", (e["p_max"] - e["p0"]) / 1e5,
                      0.0, 1.0)


def _gain_rows(graph, prob, objective, domain, requirements, k_ref, model, params, angles):
    """The robust gain's epigraph (t below every grid point's bounds), or the decay's."""
    req = requirements.vector()
    theta, loads = angles, _grid(domain)[1]
    k = prob.var("gain", 0.0, 1e6, 1.0, k_ref) * k_ref   # the start's own grid gain
    if objective == "gain":
        prob.objective = -k / k_ref
    else:
        a20 = float(np.min(model.evaluate("a2", theta, params,
                                          vary={domain.vary_name: loads[-1]})))
        alpha_ref = max(a20 / 3, 1e-9)
        alpha = prob.var("decay", 0.0, 1e6, 0.0, alpha_ref) * alpha_ref
        prob.objective, prob.decay_ref = -alpha / alpha_ref, alpha_ref
    uppers = [("GM", "k_gain"), ("PM", "k_phase")]
    if requirements.damping_min > 0:
        uppers.append(("damping", "k_damping"))
    if requirements.decay_rate_min > 0:
        uppers.append(("decay", "k_decay_hi"))
    for y in loads:
        p_y = graph.with_slot(domain.vary_name, float(y))
        for th in theta:
            q = graph.at(th, p=p_y, req=req)
            where = f"at {math.degrees(th):.4g} deg, {domain.vary_name} {format_value(y)}"
            # the loop's equilibrium exists: the load held there (as tune requires)
            prob.at_least(f"held {where} (u_eq >= u_min)", q["u_eq_gravity"] - q["u_min"],
                          0.0, 1.0)
            prob.at_most(f"held {where} (u_eq <= u_max)", q["u_eq_gravity"] - q["u_max"],
                         0.0, 1.0)
            for name, bound in uppers:
                prob.at_least(f"{name} {where}", q[bound] - k, 0.0, k_ref)
            if requirements.damping_min > 0 or requirements.decay_rate_min > 0:
                prob.at_least(f"lower bound {where}", k - q["k_min"], 0.0, k_ref)
            if objective == "decay":
                a2, a1, b0 = q["a2"], q["a1"], q["b0"]
                c2 = a2 - 3 * alpha
                c1 = 3 * alpha**2 - 2 * a2 * alpha + a1
                c0 = k * b0 - alpha * (alpha**2 - a2 * alpha + a1)
                scale = max(float(k_ref) * 1.0, 1e-12)
                prob.at_least(f"decay {where} (a2 > 3 alpha)", c2, 0.0, alpha_ref)
                prob.at_least(f"decay {where} (the shifted cubic's c0 > 0)", c0 / b0, 0.0,
                              scale)
                prob.at_least(f"decay {where} (c2 c1 > c0)", (c2 * c1 - c0) / b0, 0.0, scale)


def _solver(graph, prob):
    z = ca.vertcat(graph.x, *prob.extra)
    g = ca.vertcat(*[r[1] / r[4] for r in prob.rows]) if prob.rows else ca.SX(0, 1)
    lbg = np.array([r[2] / r[4] for r in prob.rows])
    ubg = np.array([r[3] / r[4] for r in prob.rows])
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-11, "ipopt.max_iter": 500,
            "ipopt.bound_relax_factor": 0.0}   # the constraints met, not relaxed by 1e-8
    solver = ca.nlpsol("design", "ipopt", {"x": z, "f": prob.objective, "g": g}, opts)
    prob.g_function = ca.Function("g", [z], [g])
    prob.f_function = ca.Function("f", [z], [prob.objective])
    return solver, lbg, ubg


def _infeasible(prob, worst, free):
    if worst is None:
        raise InfeasibleError(f"no start ended at an optimum that is a valid actuator (free "
                              f"{', '.join(free)} inside their bounds): IPOPT did not converge, "
                              f"or the design breaks a rule of the parameters; try other "
                              f"bounds or more starts")
    _, j, g_j = worst
    label, _, lower, upper, scale = prob.rows[j]
    level = lower if math.isfinite(lower) else upper
    raise InfeasibleError(f"no design meets {label}: the best start reached "
                          f"{format_value(g_j * scale)} against the level "
                          f"{format_value(level)} (free {', '.join(free)} inside their bounds)")


def _result(model, params, designed, graph, prob, objective, at_deg, min_reach_deg, min_torque,
            hold_payload, domain, requirements, bounds, values, z, g, lbg, ubg, nlp, n_starts,
            solved, optimum):
    free = graph.free
    before = {k: _value(params, k) for k in free}
    after = {k: values[k] for k in free}
    rows = []
    measures = _measures(model, objective, at_deg, domain, requirements)
    unit_gain = params.pressure.gain_scale.unit
    units = {"reach": "deg", "torque": "N m", "gain": unit_gain, "decay": "1/s"}
    b_val = measures(params)
    a_val = measures(designed)
    for name, unit in (("reach", "deg"), ("peak torque", "N m")):
        rows.append({"name": name, "unit": unit, "before": b_val[name], "after": a_val[name],
                     "required": None, "met": True})
    if at_deg is not None:
        rows.append({"name": f"torque at {format_value(at_deg)} deg", "unit": "N m",
                     "before": b_val["at"], "after": a_val["at"], "required": None,
                     "met": True})
    if min_reach_deg is not None:
        rows[0].update(required=f">= {format_value(min_reach_deg)}",
                       met=bool(a_val["reach"] >= min_reach_deg * (1 - 1e-9)))
    if min_torque is not None:
        level, deg = min_torque
        t_b, t_a = (_torque_at(model, p, deg) for p in (params, designed))
        rows.append({"name": f"torque at {format_value(deg)} deg", "unit": "N m",
                     "before": t_b, "after": t_a, "required": f">= {format_value(level)}",
                     "met": bool(t_a >= level * (1 - 1e-9))})
    if hold_payload is not None:
        h_b, h_a = (_holds(model, p, hold_payload, domain) for p in (params, designed))
        rows.append({"name": f"holds {format_value(hold_payload)} kg over the range",
                     "unit": "-", "before": h_b, "after": h_a, "required": "yes",
                     "met": bool(h_a)})
    if objective in ("gain", "decay"):
        rows.append({"name": "robust safe gain", "unit": unit_gain, "before": b_val["gain"],
                     "after": a_val["gain"], "required": None, "met": True})
    if objective == "decay":
        rows.append({"name": "worst-case decay rate", "unit": "1/s", "before": b_val["decay"],
                     "after": a_val["decay"], "required": None, "met": True})
    key = {"reach": "reach", "torque": "at" if at_deg is not None else "peak torque",
           "gain": "gain", "decay": "decay"}[objective]
    text = (f"the torque at {format_value(at_deg)} deg" if at_deg is not None
            else _OBJECTIVE_TEXT[objective])
    if objective == "reach":
        nlp = math.degrees(nlp)
    return JointDesign(objective, text, free, bounds, before, after, rows, float(b_val[key]),
                       float(a_val[key]), float(nlp), units[objective],
                       _limits(prob, graph, z, g, lbg, ubg, bounds), n_starts, solved,
                       optimum, designed)


def _measures(model, objective, at_deg, domain, requirements):
    """The design's quantities by the independent routes: ``reachable_range``, a dense torque
    scan at the top of the control range, ``choose_integral_gain``."""
    from ..design import choose_integral_gain

    def measure(p):
        rr = reachable_range(p)
        out = {"reach": rr.theta_max_deg, "peak torque": _peak(model, p, rr.theta_max)}
        if at_deg is not None:
            out["at"] = _torque_at(model, p, at_deg)
        if objective in ("gain", "decay"):
            try:
                tuned = choose_integral_gain(model, p, domain, requirements, verify=False,
                                             objective="max-decay" if objective == "decay"
                                             else "max-gain")
            except ActuatorError:
                out["gain"], out["decay"] = 0.0, 0.0
            else:
                out["gain"] = tuned.k_i
                out["decay"] = _worst_decay(model, p, domain, tuned.k_i)
        return out
    return measure


def _peak(model, params, theta_max):
    """The largest torque at the top of the control range over [0, θ_max]: a scan, then a
    bounded search between the neighbours of its best point."""
    from scipy.optimize import minimize_scalar
    u = params.pressure.control_range[1]
    theta = np.linspace(0.0, theta_max, 4001)
    torque = np.asarray(model.evaluate("torque", theta, params, u=u)).ravel()
    i = int(np.argmax(torque))
    lo, hi = theta[max(i - 1, 0)], theta[min(i + 1, theta.size - 1)]
    found = minimize_scalar(lambda t: -float(model.evaluate("torque", t, params, u=u)),
                            bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return max(float(torque[i]), -float(found.fun))


def _worst_decay(model, params, domain, k_i):
    theta = np.linspace(domain.theta_lo, domain.theta_hi, 2001)
    loads = np.linspace(domain.y_lo, domain.y_hi, 5 if domain.y_hi > domain.y_lo else 1)
    return float(min(np.min(model.evaluate("decay_rate", theta, params, k_i=k_i,
                                           vary={domain.vary_name: y})) for y in loads))


def _torque_at(model, params, deg):
    theta = math.radians(deg)
    if theta > reachable_range(params).theta_max:
        return math.nan
    return float(model.evaluate("torque", theta, params, u=params.pressure.control_range[1]))


def _holds(model, params, mass, domain):
    theta = np.linspace(domain.theta_lo, domain.theta_hi, 2001)
    if domain.theta_hi > reachable_range(params).theta_max:
        return False
    return bool(np.all(model.evaluate("held", theta, params, vary={"payload_mass": mass})))


def _limits(prob, graph, z, g, lbg, ubg, bounds):
    out = []
    for j, key in enumerate(graph.free):
        unit = PARAMETERS[key].unit
        if z[j] <= 1e-6:
            out.append(f"{key} at its lower bound {format_value(bounds[key][0])} {unit}")
        elif z[j] >= 1 - 1e-6:
            out.append(f"{key} at its upper bound {format_value(bounds[key][1])} {unit}")
    for (label, *_), gj, lo, hi in zip(prob.rows, g, lbg, ubg):
        if (math.isfinite(lo) and gj - lo <= _ACTIVE * max(1.0, abs(lo))) or \
                (math.isfinite(hi) and hi - gj <= _ACTIVE * max(1.0, abs(hi))):
            out.append(label)
    if not out:
        out.append("nothing at a bound: an interior optimum")
    return out
