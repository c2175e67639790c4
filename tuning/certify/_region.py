"""A certified region of attraction of the nonlinear loop around one target angle.

V(x) = (x - x_d)ᵀ P (x - x_d), x = (θ, ω, u), with P from the Lyapunov equation
Aᵀ P + P A = -Q of the AD Jacobian A at the equilibrium x_d = (θ_d, 0, u_eq(θ_d)). In the
coordinates y = Lᵀ (x - x_d) (P = L Lᵀ) the level sets are balls, V = |y|², and
V̇ = 2 yᵀ G(y) with G = Lᵀ F, F the nonlinear right-hand side from the CasADi graph.

The largest certified level c is found by a best-first branch and bound over the cube
|y_i| <= sqrt(c_cap): a box is settled when V̇'s enclosure (ball arithmetic, direct ∩
mean-value form) is negative on it, or when it lies in the inner ball where
V̇ <= 2|y||G(0)| - μ|y|² + M|y|³ < 0 — μ from the linear part's symmetric eigenvalues
(Weyl's bound over its balls), M from the Hessians of G enclosed over the inner cube, G(0)
the equilibrium's rounding — since intervals cannot prove V̇ < 0 arbitrarily close to 0.
The unsettled box with the smallest min |y|² bounds c. c_cap keeps the set inside the
control's range (so the saturation never acts in it) and the reachable joint range.

Every trajectory that starts in {V <= c} stays there and converges to the equilibrium (to
within the inner radius ``equilibrium_radius``, the rounding of u_eq, ~1e-15). The largest
step that provably converges starts at rest at θ0 with u = u_eq(θ0); its V along θ0 is
enclosed piece by piece over the whole step.
"""

import heapq
import itertools
import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...symbolic import InfeasibleError
from ...symbolic.errors import format_value
from ...symbolic.interval import BoxEnclosure, IntervalFunction, flint_arb, interval, upper
from ...symbolic.params import PARAM_NAMES
from ...symbolic.results import GainScale, Result, gain_dict, jsonable
from ...symbolic.statics import reachable_range

__all__ = ["RegionOfAttraction", "region_of_attraction", "boundary_trajectories", "Q_CANDIDATES"]

#: Weights (θ, ω, u) of Q = diag(w / s²) in Aᵀ P + P A = -Q, s the state scales (1 rad, the
#: natural frequency sqrt(a1), the control's range), tried in turn; the one whose certified
#: level set holds the largest step from rest is kept.
Q_CANDIDATES = ((1.0, 1.0, 1.0), (0.1, 1.0, 1.0), (0.01, 1.0, 1.0), (1.0, 1.0, 10.0))


@dataclass(frozen=True)
class RegionOfAttraction(Result):
    """The certified level set of V around one target, and the largest step it proves.

    Attributes
    ----------
    theta_d : float
        Target angle [rad].
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    level : float
        Certified level c: V̇ < 0 on {0 < V <= c} (outside the equilibrium's rounding ball)
        [V's unit: P's scaling of x].
    level_cap : float
        The largest level inside the control's and the joint's range [-].
    limited_by : str
        ``"V-dot"`` (a box where V̇ may be >= 0), ``"saturation"``, ``"joint range"``.
    sampled_level : float
        The smallest V at which a sampled point has V̇ >= 0 (inf if none was found) [-].
    max_step_deg : float
        The largest abs(θ0 - θ_d) such that every rest start within it is in the set [deg].
    start_above_deg, start_below_deg : float
        The largest distance above (below) θ_d of a rest start that provably converges: a
        start θ0 = θ_d + start_above_deg steps *down* to θ_d [deg].
    x_eq : tuple of float
        (θ_d [rad], 0, u_eq [its unit]).
    P, Q : ndarray, shape (3, 3)
        The Lyapunov matrices (x in rad, rad/s and the control's unit).
    q_weights : tuple of float
        The weights of Q that were kept.
    candidates : list of dict
        Per weight tried: its level and step.
    inner_radius : float
        Radius in y of the ball where V̇ < 0 is proven by the Taylor bound [-].
    equilibrium_radius : float
        Radius in y around x_d inside which the bound does not decide (the rounding) [-].
    boxes : int
        Boxes evaluated (all candidates).
    seconds : float
        Wall time [s].
    load : dict
        The inertia [kg m^2] and payload [kg] used.
    gain_scale : GainScale or None
        The gain's unit.
    actuator : dict
        ``identity()`` of the actuator.
    """

    theta_d: float
    k_i: float
    level: float
    level_cap: float
    limited_by: str
    sampled_level: float
    max_step_deg: float
    start_above_deg: float
    start_below_deg: float
    x_eq: tuple
    P: np.ndarray = field(repr=False)
    Q: np.ndarray = field(repr=False)
    q_weights: tuple = (1.0, 1.0, 1.0)
    candidates: list = field(default_factory=list)
    inner_radius: float = 0.0
    equilibrium_radius: float = 0.0
    boxes: int = 0
    seconds: float = 0.0
    load: dict = field(default_factory=dict)
    gain_scale: GainScale | None = None
    actuator: dict = field(default_factory=dict)

    @property
    def theta_d_deg(self):
        """The target [deg]."""
        return math.degrees(self.theta_d)

    def value(self, x):
        """V at states.

        Parameters
        ----------
        x : array_like, shape (3,) or (3, n)
            (θ [rad], ω [rad/s], u [its unit]).

        Returns
        -------
        float or ndarray
        """
        d = np.asarray(x, dtype=float) - np.reshape(self.x_eq, (3,) + (1,) * (np.ndim(x) - 1))
        return np.einsum("i...,ij,j...->...", d, self.P, d)

    def boundary(self, n=8, shrink=0.999):
        """States on the level set's slice u = u_eq, for trajectories from its edge.

        Parameters
        ----------
        n : int
            How many, evenly spaced in angle.
        shrink : float
            Scale of the level (just inside the boundary) [-].

        Returns
        -------
        ndarray, shape (3, n)
        """
        P2 = self.P[:2, :2]
        w, v = np.linalg.eigh(P2)
        phi = 2 * np.pi * np.arange(n) / n
        circle = np.vstack([np.cos(phi), np.sin(phi)])
        d = v @ (circle / np.sqrt(w)[:, None]) * math.sqrt(self.level * shrink)
        return np.vstack([d + np.array(self.x_eq[:2])[:, None], np.full(n, self.x_eq[2])])

    def to_dict(self):
        """The JSON ``region`` object and the Lyapunov matrices."""
        return jsonable({"region": {"level": self.level, "max_step_deg": self.max_step_deg,
                           "theta_d_deg": round(self.theta_d_deg, 10), "k_i": self.k_i,
                           "boxes": self.boxes, "seconds": self.seconds,
                           "start_above_deg": self.start_above_deg,
                           "start_below_deg": self.start_below_deg,
                           "level_cap": self.level_cap, "limited_by": self.limited_by,
                           "sampled_level": self.sampled_level,
                           "inner_radius": self.inner_radius,
                           "equilibrium_radius": self.equilibrium_radius,
                           "u_eq": self.x_eq[2], "P": self.P, "Q": self.Q,
                           "q_weights": list(self.q_weights), "candidates": self.candidates,
                           "load": self.load},
                "actuator": self.actuator, **gain_dict(self.k_i, self.gain_scale),
                "method": "V = (x - x_d)' P (x - x_d), A'P + PA = -Q; V-dot < 0 proven on "
                          "the level set by branch and bound with python-flint ball "
                          "arithmetic on the CasADi graph, a Taylor bound near x_d"})


def _parameters(params, inertia, payload_mass):
    p = params.vector(payload_mass=payload_mass or 0.0)
    if inertia is not None:
        p[PARAM_NAMES.index("inertia")] = params.check_inertia(inertia, "inertia")
    return p


def region_of_attraction(model, params, k_i, theta_d, *, inertia=None, payload_mass=None,
                         q_weights=None, tolerance=0.02, max_boxes=8000, time_limit=20.0):
    """The largest certified level set of V and the step it proves, around θ_d.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_i : float
        The gain [1/(rad s), or bar/(rad s) in co-contraction].
    theta_d : float
        Target angle [rad], where the control can hold the joint.
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].
    q_weights : tuple of float, optional
        (θ, ω, u) weights of Q; default: try ``Q_CANDIDATES`` and keep the best [-].
    tolerance : float
        Stop refining when the certified level is within this fraction of the smallest
        sampled level with V̇ >= 0 [-].
    max_boxes : int
        Boxes per candidate at most.
    time_limit : float
        Seconds per candidate at most [s].

    Returns
    -------
    RegionOfAttraction

    Raises
    ------
    InfeasibleError
        The target cannot be held, or the loop is not stable there.
    MissingDependencyError
        python-flint is not installed.
    """
    flint_arb()
    start = time.perf_counter()
    p = _parameters(params, inertia, payload_mass)
    q = model.evaluate(["u_eq_gravity", "held", "u_min", "u_max", "a1"], theta_d, p, k_i=k_i,
                       check=False)
    if not q["held"]:
        raise InfeasibleError(
            f"theta_d = {format_value(math.degrees(theta_d))} deg cannot be held: it needs "
            f"u = {format_value(q['u_eq_gravity'])}, outside [{format_value(q['u_min'])}, "
            f"{format_value(q['u_max'])}]")
    x_eq = np.array([theta_d, 0.0, float(q["u_eq_gravity"])])
    A = np.asarray(model.functions["jacobian"](theta_d, k_i, p), dtype=float)
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise InfeasibleError(f"the loop is not stable at theta_d = "
                              f"{format_value(math.degrees(theta_d))} deg with this gain: no "
                              f"region of attraction")
    scales = np.array([1.0, math.sqrt(max(float(q["a1"]), 1e-12)),
                       float(q["u_max"] - q["u_min"])])
    theta_max = reachable_range(params).theta_max
    weights = [tuple(q_weights)] if q_weights is not None else list(Q_CANDIDATES)
    runs, boxes = [], 0
    for w in weights:
        run = _certify_level(model, p, k_i, x_eq, A, _lyapunov(A, np.diag(w / scales**2)),
                             (float(q["u_min"]), float(q["u_max"])), theta_max, tolerance,
                             max_boxes, time_limit)
        run["steps"] = _max_steps(model, p, x_eq, run["P"], run["level"], theta_max)
        boxes += run["boxes"]
        runs.append((w, run))
    w, best = max(runs, key=lambda r: min(r[1]["steps"]))
    up, down = best["steps"]
    load = {"inertia": float(p[PARAM_NAMES.index("inertia")]),
            "payload": float(payload_mass or 0.0)}
    return RegionOfAttraction(
        float(theta_d), float(k_i), best["level"], best["cap"], best["limited_by"],
        best["sampled"], min(up, down), up, down, tuple(float(v) for v in x_eq), best["P"],
        best["Q"], tuple(w),
        [{"q_weights": list(wi), "level": r["level"], "max_step_deg": min(r["steps"]),
          "limited_by": r["limited_by"], "boxes": r["boxes"]} for wi, r in runs],
        best["inner"], best["eq_radius"], boxes, time.perf_counter() - start, load,
        params.pressure.gain_scale, params.identity())


def _lyapunov(A, Q):
    """P of Aᵀ P + P A = -Q: Bartels–Stewart (``scipy.linalg.solve_continuous_lyapunov``), or
    the Kronecker system where LAPACK's Sylvester step says it perturbed the Schur form.

    That happens when two poles nearly sum to zero, and P can then be wrong: a joint whose slow
    poles sit at -5e-7 ± 1.8e-6j (stiffness 7e-5 N m/rad against 70 1/s of viscous decay) got
    eigenvalues -1.5e16, -3.9e5 and 103 from it, a residual of 117. There the 9 × 9 system
    (Aᵀ ⊗ I + I ⊗ Aᵀ) vec P = -vec Q, solved by LU with partial pivoting, gives a positive
    definite P with a residual of 3e-11 (P up to 1.9e16). Elsewhere Bartels–Stewart is kept:
    the branch and bound is budget-limited, and which boxes it splits, so the level it reaches,
    moves with P's last digits (fig6 at 20 deg: 3.79 deg proven from scipy's P, 3.42 deg from
    the Kronecker solve's, which differs by 1e-14)."""
    from scipy.linalg import solve_continuous_lyapunov
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*eigenvalue pair whose sum",
                                category=RuntimeWarning)
        try:
            P = solve_continuous_lyapunov(A.T, -Q)
        except RuntimeWarning:
            P = _kronecker_lyapunov(A, Q)
    return (P + P.T) / 2


def _kronecker_lyapunov(A, Q):
    """P of Aᵀ P + P A = -Q from (Aᵀ ⊗ I + I ⊗ Aᵀ) vec P = -vec Q (LU, partial pivoting)."""
    n = len(A)
    eye = np.eye(n)
    return np.linalg.solve(np.kron(A.T, eye) + np.kron(eye, A.T), -Q.ravel()).reshape(n, n)


def _certify_level(model, p, k_i, x_eq, A, P, u_range, theta_max, tolerance, max_boxes,
                   time_limit):
    """Branch and bound on V̇ over the y-cube: the certified level and what limits it."""
    Q = -(A.T @ P + P @ A)
    L = np.linalg.cholesky(P)                 # P = L Lᵀ
    Linv = np.linalg.inv(L)
    # caps: |e_iᵀ (x - x_d)| <= |L⁻¹ e_i| |y| keeps u in its range and θ in the joint's
    caps = {"saturation": (min(x_eq[2] - u_range[0], u_range[1] - x_eq[2])
                           / np.linalg.norm(Linv[:, 2])) ** 2,
            "joint range": (min(x_eq[0], theta_max - x_eq[0])
                            / np.linalg.norm(Linv[:, 0])) ** 2}
    cap_name = min(caps, key=caps.get)
    cap = caps[cap_name]
    # y = Uᵀ Lᵀ (x - x_d): V = |y|², and U turns the axes onto the eigenvectors of the
    # linear part of V̇ (the symmetric part of Lᵀ A L⁻ᵀ), so boxes align with the modes
    J = L.T @ A @ Linv.T
    U = np.linalg.eigh(J + J.T)[1]
    y = ca.SX.sym("y", 3)
    x = ca.DM(x_eq) + ca.DM(Linv.T @ U) @ y
    G = ca.DM(U.T @ L.T) @ model.functions["rhs"](x, x_eq[0], k_i, p, 0.0)
    bound = _VdotBound(y, G)
    inner, eq_radius = bound.inner_ball(math.sqrt(cap))

    def vmin(box):
        return sum(0.0 if lo <= 0 <= hi else min(lo * lo, hi * hi) for lo, hi in box)
    R = math.sqrt(cap)
    counter = itertools.count()
    heap = [(0.0, next(counter), ((-R, R),) * 3, None)]
    sampled, n_boxes, level = math.inf, 0, None
    deadline = time.perf_counter() + time_limit
    while heap:
        v_lo, _, box, hessian = heap[0]
        if v_lo >= cap:
            break
        if v_lo >= sampled * (1 - tolerance) or n_boxes >= max_boxes or \
                time.perf_counter() > deadline:
            level = v_lo
            break
        heapq.heappop(heap)
        if sum(max(lo * lo, hi * hi) for lo, hi in box) < inner * inner:
            continue
        n_boxes += 1
        value, hessian, mid, rest_mid = bound.upper(box, hessian)
        if value < 0:
            continue
        r2 = sum(m * m for m in mid)
        if r2 > eq_radius ** 2 and bound.at_midpoint(mid, rest_mid) >= 0:
            sampled = min(sampled, r2)
        j = int(np.argmax([hi - lo for lo, hi in box]))
        lo, hi = box[j]
        for half in ((lo, (lo + hi) / 2), ((lo + hi) / 2, hi)):
            child = tuple(half if i == j else box[i] for i in range(3))
            child_lo = vmin(child)
            if child_lo < cap:
                heapq.heappush(heap, (child_lo, next(counter), child, hessian))
    limited_by = cap_name if level is None else "V-dot"
    level = cap if level is None else level
    return {"P": P, "Q": Q, "level": float(level) * (1 - 1e-12), "cap": float(cap),
            "limited_by": limited_by, "sampled": float(sampled), "inner": float(inner),
            "eq_radius": float(eq_radius), "boxes": n_boxes}


class _VdotBound:
    """Upper bounds of V̇ = 2 yᵀ G(y) over boxes, with its quadratic part kept exact.

    V̇ = 2 gᵀ y + yᵀ N y + R(y) holds identically for the doubles g ≈ G(0) and
    N ≈ J + Jᵀ (J = ∂G/∂y at 0), R being the rest (O(|y|³), enclosed direct ∩ mean-value).
    With N = -U Λ Uᵀ + E (E enclosed in ball arithmetic), yᵀ N y <= -Σ λ_i min (u_iᵀ y)²
    + ||E|| |y|²: over a box the stiff modes' terms are bounded one by one, which an
    interval evaluation of V̇ as a whole cannot do when the time scales spread widely."""

    def __init__(self, y, G):
        arb = flint_arb()
        self.arb = arb
        vdot = 2 * ca.dot(y, G)
        jac = ca.densify(ca.jacobian(G, y))
        at_zero = IntervalFunction(ca.Function("region_linear", [y], [G, jac]))
        g0, J0 = at_zero([[arb(0)] * 3])
        self.g0_norm = math.sqrt(sum(upper(abs(v)) ** 2 for v in g0))
        g = np.array([float(v.mid()) for v in g0])
        J = np.array([float(v.mid()) for v in J0]).reshape(3, 3, order="F")
        N = J + J.T
        lam, U = np.linalg.eigh(-N)
        residual = [[arb(N[i, j]) + sum((arb(U[i, k]) * arb(lam[k]) * arb(U[j, k])
                                         for k in range(3)), arb(0)) for j in range(3)]
                    for i in range(3)]
        self.e_norm = math.sqrt(sum(upper(abs(v)) ** 2 for row in residual for v in row))
        # -λ_max of J + Jᵀ, proven: Weyl's bound over the balls of J and the residual
        jac_rad = np.array([float(v.rad()) for v in J0]).reshape(3, 3, order="F")
        self.mu = float(lam[0]) - self.e_norm - 2 * float(np.linalg.norm(jac_rad))
        rest = vdot - 2 * ca.dot(ca.DM(g), y) - ca.bilin(ca.DM(N), y, y)
        grad = ca.gradient(rest, y)
        self.rest_point = IntervalFunction(ca.Function("region_rest_point", [y],
                                                       ca.cse([rest, grad])))
        self.rest_hessian = IntervalFunction(
            ca.Function("region_rest_hessian", [y], [ca.cse(ca.densify(ca.hessian(rest, y)[0]))]))
        self.y, self.G = y, G
        # the bound's constants as balls, once (each box's bound reuses them), and V̇'s
        # quadratic part in doubles for its value at a box's midpoint
        self._zero = arb(0)
        self._g, self._N = g, N
        self._g2 = [2 * arb(gi) for gi in g]
        self._modes = [([arb(U[i, k]) for i in range(3)], arb(lam[k])) for k in range(3)]
        self._e = arb(self.e_norm)

    def upper(self, box, hessian=None):
        """A proven upper bound of V̇ over the box, the enclosure of R's Hessian it used, the
        box's midpoint and R there (a float: ``at_midpoint`` makes V̇ of it).

        ``hessian``, an enclosure over a box holding this one (the parent's), is tried first:
        when it already proves V̇ < 0 the box's own is not computed (half the work)."""
        arb, zero = self.arb, self._zero
        mid = [(lo + hi) / 2 for lo, hi in box]
        m = [arb(v) for v in mid]
        X = [arb(lo).union(arb(hi)) for lo, hi in box]
        (rest,), grad = self.rest_point([m])
        # R(m) + ∇R(m)·d + ½ dᵀ H_R(X) d over d ∈ X - m (R's second-order Taylor form, whose
        # overestimate is O(width³) where R itself is O(|y|³)), with V̇'s quadratic part
        d = [Xi - mi for Xi, mi in zip(X, m)]
        total = rest + grad[0] * d[0] + grad[1] * d[1] + grad[2] * d[2]
        g2 = self._g2
        total += g2[0] * X[0] + g2[1] * X[1] + g2[2] * X[2]
        for u, lam in self._modes:
            t = u[0] * X[0] + u[1] * X[1] + u[2] * X[2]
            lo, hi = t.lower(), t.upper()
            if not (lo <= 0 <= hi):
                s = min(abs(lo), abs(hi))
                total -= lam * s * s
        # ||E|| max |y|² over the box, its squares in ball arithmetic (a sum rounded to
        # nearest could fall below it)
        total += self._e * sum((arb(max(-lo, hi)) ** 2 for lo, hi in box), zero)
        squares = [zero.union(di.abs_upper() ** 2) / 2 for di in d]
        products = (d[0] * d[1], d[0] * d[2], d[1] * d[2])

        def bound(H):
            return upper(total + H[0] * squares[0] + H[4] * squares[1] + H[8] * squares[2]
                         + H[3] * products[0] + H[6] * products[1] + H[7] * products[2])
        if hessian is not None:
            value = bound(hessian)
            if value < 0:
                return value, hessian, mid, float(rest.mid())
        hessian = self.rest_hessian([X])[0]
        return bound(hessian), hessian, mid, float(rest.mid())

    def at_midpoint(self, mid, rest_mid):
        """V̇ at a box's midpoint from R there (a float, for the sampled upper bound of the
        level; asked only of the boxes the bound leaves undecided)."""
        y = np.array(mid)
        return rest_mid + 2 * float(self._g @ y) + float(y @ self._N @ y)

    def inner_ball(self, radius):
        """(ρ_in, ρ_eq): V̇ < 0 proven for ρ_eq < |y| < ρ_in by
        V̇ <= 2|y||G(0)| - μ|y|² + M|y|³, M bounding G's Hessians over the cube |y_i| <= ρ."""
        if self.mu <= 0:
            return 0.0, math.inf
        y, G = self.y, self.G
        hess = ca.vertcat(*[ca.vec(ca.densify(ca.hessian(G[i], y)[0])) for i in range(3)])
        hessians = IntervalFunction(ca.Function("region_hessians", [y], [hess]))
        mu, g0 = self.mu, self.g0_norm
        rho, best = radius, (0.0, math.inf)
        for _ in range(6):
            H = hessians([[interval(-rho, rho)] * 3])[0]
            M = math.sqrt(sum(upper(abs(v)) ** 2 for v in H))
            disc = mu * mu - 8 * M * g0
            if not math.isfinite(M) or disc <= 0:
                rho /= 4
                continue
            hi = (mu + math.sqrt(disc)) / (2 * M) if M > 0 else math.inf
            best = max(best, (min(hi, rho), 4 * g0 / mu))  # 4 g0/μ is above the small root
            if hi >= rho:
                break
            rho = hi
        return best[0] * (1 - 1e-9), best[1]


def _max_steps(model, p, x_eq, P, level, theta_max, budget=3000):
    """(up, down) [deg]: the largest steps whose every rest start lies in {V <= level},
    V along θ0 enclosed (direct ∩ mean-value) over pieces of the step, refined where needed;
    a step that cannot be proven within ``budget`` enclosures is shortened."""
    th = ca.SX.sym("th")
    u_eq = model.function(["u_eq_gravity"])(th, 0.0, 0.0, p, np.ones(4))
    d = ca.vertcat(th - x_eq[0], 0.0, u_eq - x_eq[2])
    v_expr = ca.bilin(ca.DM(P), d, d)
    V = ca.Function("v_rest", [th], [v_expr])
    enclosure = BoxEnclosure(ca.vertcat(th), v_expr, "v_rest")
    left = [budget]

    def certified(a, b, depth=0):
        left[0] -= 1
        if left[0] < 0:
            return False
        if upper(enclosure([(min(a, b), max(a, b))]).values[0]) <= level:
            return True
        m = (a + b) / 2
        return depth < 10 and certified(a, m, depth + 1) and certified(m, b, depth + 1)
    steps = []
    for sign, end in ((1, theta_max), (-1, 0.0)):
        span = abs(end - x_eq[0])
        grid = x_eq[0] + sign * np.linspace(0, span, 801)[1:]
        vals = np.asarray(V(grid.reshape(1, -1))).ravel()
        out = np.flatnonzero(vals > level)
        s = span if out.size == 0 else abs(grid[out[0]] - x_eq[0])
        if out.size:
            lo, hi = (0.0 if out[0] == 0 else abs(grid[out[0] - 1] - x_eq[0])), s
            for _ in range(50):
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if float(V(x_eq[0] + sign * mid)) <= level else (lo, mid)
            s = lo * (1 - 1e-3)      # just inside, so the last piece's enclosure can pass
        left[0] = budget
        for _ in range(60):
            edges = x_eq[0] + sign * s * np.linspace(0, 1, 17)
            if all(certified(a, b) for a, b in zip(edges[:-1], edges[1:])):
                break
            s *= 0.9
            left[0] = max(left[0], budget // 4)
        else:
            s = 0.0
        steps.append(math.degrees(s))
    return tuple(steps)


def boundary_trajectories(model, params, region, *, n=8, periods=12.0):
    """Simulated trajectories of the nonlinear loop from the edge of the certified set.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator (the region's load is applied).
    region : RegionOfAttraction
        The certified region.
    n : int
        Starts on the slice u = u_eq of the level set's boundary.
    periods : float
        Run length in units of the slowest time constant [-].

    Returns
    -------
    list of dict
        ``t`` [s] and ``x`` (3, m) per start, and ``converged`` (V at the end below 1e-6 of
        the level).
    """
    from ..simulate import simulate_from_state
    p = _parameters(params, region.load["inertia"], region.load["payload"])
    A = np.asarray(model.functions["jacobian"](region.theta_d, region.k_i, p), dtype=float)
    lam = np.linalg.eigvals(A)
    duration = periods / -float(np.max(lam.real))
    # 40 points per period of the fastest oscillation, so the drawn paths are smooth
    t = np.linspace(0.0, duration, int(np.clip(40 * duration * np.max(np.abs(lam.imag))
                                               / (2 * np.pi), 600, 20_000)))
    runs = []
    sample = _with_load(params, region.load)
    for x0 in region.boundary(n).T:
        x = simulate_from_state(model, sample, region.k_i, region.theta_d, x0, t,
                                payload_mass=region.load["payload"])
        runs.append({"t": t, "x": x,
                     "converged": bool(region.value(x[:, -1]) < 1e-6 * region.level)})
    return runs


def _with_load(params, load):
    from ...symbolic import apply_overrides
    return apply_overrides(params, {"dynamics.inertia": load["inertia"]})
