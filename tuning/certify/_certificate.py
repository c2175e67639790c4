"""Certified requirements: bounds proven over the continuous θ × load × parameter box.

The loop's closed-loop polynomial is s³ + a2 s² + a1 s + a0 with a2 = f_v/I, a1 = S_eff/I and
a0 = k_I f/I, all SX expressions of θ, the load and the parameters in kitune's CasADi graph.
``certify`` encloses them over boxes with the interval evaluator (``symbolic.interval``: ball
arithmetic, direct ∩ mean-value form with the AD Jacobian) and runs a best-first branch and
bound per requirement: the box with the smallest rigorous lower bound of the margin is split
until the lower bound reaches the requirement and the sampled minimum (at box centres) within
the tolerance, or a box centre violates it (a counterexample, checked with python-control).

Each requirement is a polynomial condition on the coefficients:

- gain margin ≥ G: a2, a1, a0 > 0 and a2·a1/a0 ≥ G (stability is G = 1), the ratio enclosed
  directly from the graph of k_lim/k_I;
- decay rate ≥ α: Routh–Hurwitz of the cubic shifted by s → s - α;
- damping ≥ ζ: the cubic rotated by e^{-jγ}, γ = asin ζ, has its roots in the left half-plane
  exactly when the roots of the original lie in the sector abs(arg(-s)) < acos ζ; the rotated
  cubic q has complex coefficients, so q·q̄ (real, degree 6) is tested by Liénard–Chipart;
- phase margin ≥ P: with an extra lag e^{-jφ} the loop has a root at s = jω, ω > 0, only
  where a0 cos φ = a2 ω² and a0 sin φ = ω (a1 - ω²), i.e. where
  Φ(φ) = a1 - (a0/a2) cos φ - sin φ sqrt(a0 a2 / cos φ) vanishes; Φ(0) > 0 is the Routh
  condition, and PM is the first zero of Φ, so PM ≥ P when Φ > 0 on [0, P], which is proven
  by marching over φ with interval pieces.

The lower bounds of the last three are found per box by bisection on the level over the
coefficients' enclosures (each condition is tested for every coefficient in them): sound, with
an overestimate that shrinks linearly with the box.
"""

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from ...symbolic import apply_overrides
from ...symbolic.interval import BoxEnclosure, flint_arb, interval, lower, meet
from ...symbolic.params import PARAMETERS
from ...symbolic.results import GainScale, Result, gain_dict, jsonable

__all__ = ["REQUIREMENTS", "RequirementCertificate", "Certificate", "certify",
           "requirement_levels", "point_margins", "point_margin", "evaluation_error",
           "EVALUATION_ULPS", "EDGE"]

#: The requirements a certificate can prove: name -> (unit, what it is).
REQUIREMENTS = {
    "gain_margin": ("-", "gain margin a2 a1 / a0 (stability: 1)"),
    "decay_rate": ("1/s", "decay rate -max Re(pole)"),
    "damping": ("-", "damping ratio of the least-damped pole"),
    "phase_margin_deg": ("deg", "phase margin"),
}
_LEVEL_STEPS = 24      # bisection steps of the decay rate's fallback (2^-24 of the span)


def requirement_levels(requirements):
    """The levels to certify from ``Requirements``: the gain margin always, the others > 0.

    Parameters
    ----------
    requirements : Requirements
        Gain margin [-], phase margin [deg], damping [-], decay rate [1/s].

    Returns
    -------
    dict of str to float
    """
    levels = {"gain_margin": requirements.gain_margin}
    for name, value in (("decay_rate", requirements.decay_rate_min),
                        ("damping", requirements.damping_min),
                        ("phase_margin_deg", requirements.phase_margin_deg)):
        if value > 0:
            levels[name] = float(value)
    return levels


def point_margins(a2, a1, a0):
    """The four margins of s³ + a2 s² + a1 s + a0 at a point, in closed form.

    Parameters
    ----------
    a2, a1, a0 : float
        Monic coefficients [1/s, 1/s², 1/s³].

    Returns
    -------
    dict of str to float
        ``gain_margin`` (0 when a coefficient is not positive) [-], ``decay_rate`` [1/s],
        ``damping`` [-], ``phase_margin_deg`` (the smallest atan2(a1 - ω², a2 ω) over the
        gain crossovers; -90 without positive coefficients) [deg].
    """
    return {name: point_margin(a2, a1, a0, name) for name in REQUIREMENTS}


def point_margin(a2, a1, a0, name):
    """One of ``point_margins`` (a key of ``REQUIREMENTS``), computing only what it needs.

    Parameters
    ----------
    a2, a1, a0 : float
        Monic coefficients [1/s, 1/s², 1/s³].
    name : str
        The margin.

    Returns
    -------
    float
        [its unit].
    """
    positive = a2 > 0 and a1 > 0 and a0 > 0
    if name == "gain_margin":
        return a2 * a1 / a0 if positive else 0.0
    if name == "phase_margin_deg":
        if not positive:
            return -90.0
        w = np.roots([1.0, a2**2 - 2 * a1, a1**2, -a0**2])
        w = np.real(w[(np.abs(w.imag) <= 1e-9 * np.abs(w)) & (w.real > 0)])
        return float(np.degrees(np.min(np.arctan2(a1 - w, a2 * np.sqrt(w))))) if w.size \
            else -90.0
    roots = np.roots([1.0, a2, a1, a0])
    if name == "decay_rate":
        return float(-np.max(roots.real))
    mag = np.abs(roots)
    return float(np.min(np.where(mag > 0, -roots.real / np.where(mag > 0, mag, 1.0), 1.0)))


class _Margins(dict):
    """A point's margins, each computed when first read."""

    def __init__(self, coefficients):
        super().__init__()
        self.coefficients = coefficients

    def __missing__(self, name):
        value = self[name] = point_margin(*self.coefficients, name)
        return value


@dataclass(frozen=True)
class _Dim:
    key: str          # name in the output: theta_deg, inertia, payload or a TOML key
    entry: str        # the PARAM_NAMES entry (theta: "theta")
    lo: float         # SI
    hi: float
    to_user: float    # SI -> the user's unit
    unit: str


def _dims(domain, uncertain):
    """The box's dimensions: θ, the load, and each uncertain parameter. Over an inertia domain
    the loop depends on the total inertia only, so an uncertain link inertia widens the load
    dimension to its lowest value instead of adding one (the union of each sample's domain)."""
    ranges = dict(uncertain.ranges) if uncertain else {}
    dims = [_Dim("theta_deg", "theta", domain.theta_lo, domain.theta_hi, 180 / math.pi, "deg")]
    if domain.kind == "inertia":
        link = ranges.pop("dynamics.inertia", (domain.y_lo, domain.y_hi))[0]
        dims.append(_Dim("inertia", "inertia", min(domain.y_lo, link), domain.y_hi, 1.0,
                         "kg m^2"))
    else:
        dims.append(_Dim("payload", "payload_mass", domain.y_lo, domain.y_hi, 1.0, "kg"))
    for key, (lo, hi) in ranges.items():
        row = PARAMETERS[key]
        dims.append(_Dim(key, row.slot, lo * row.factor, hi * row.factor, 1 / row.factor,
                         row.unit))
    return dims


def _user_box(dims, box):
    return {d.key: [lo * d.to_user, hi * d.to_user] for d, (lo, hi) in zip(dims, box)}


def _user_point(dims, x):
    return {d.key: float(v * d.to_user) for d, v in zip(dims, x)}


@dataclass(frozen=True)
class RequirementCertificate(Result):
    """The outcome of one requirement's branch and bound.

    Attributes
    ----------
    name : str
        A key of ``REQUIREMENTS``.
    level : float
        The required value [its unit].
    certified : bool
        Proven to hold everywhere in the box.
    status : str
        ``"certified"``, ``"violated"`` (a counterexample, below the level by more than its
        evaluation's error bound), ``"edge"`` (the smallest sampled margin within ``EDGE`` of
        the level, or below it by no more than that bound, and the bound within the tolerance
        below it: the gain sits on the requirement's edge, where no proof can close) or
        ``"undecided"`` (the budget ran out with the lower bound below the level and no point
        near it).
    lower_bound : float
        Proven lower bound of the margin over the box [its unit].
    sampled_min : float
        The smallest margin at the boxes' centres [its unit].
    gap : float
        (sampled_min - lower_bound) / abs(sampled_min) [-].
    at : dict
        The box where the lower bound is reached, per coordinate [low, high] [user units].
    counterexample : dict or None
        Where it fails, or (``"edge"``) where it is within rounding of the level: the
        coordinates, the margin in closed form and from python-control, and the evaluation's
        error bound.
    boxes : int
        Boxes evaluated.
    seconds : float
        Time spent [s].
    unit : str
        The margin's unit.
    """

    name: str
    level: float
    certified: bool
    status: str
    lower_bound: float
    sampled_min: float
    gap: float
    at: dict
    counterexample: dict | None
    boxes: int
    seconds: float
    unit: str


@dataclass(frozen=True)
class Certificate(Result):
    """Every requirement's certificate over one box.

    Attributes
    ----------
    certified : bool
        Every requirement is certified.
    requirements : list of RequirementCertificate
        One per requirement.
    boxes : int
        Boxes evaluated in all.
    seconds : float
        Wall time [s].
    k_i : float
        The gain [1/(rad s), or bar/(rad s) in co-contraction].
    box : dict
        The box: coordinate -> [low, high] [user units].
    tolerance : float
        The relative gap the refinement aims for [-].
    gain_scale : GainScale or None
        The gain's unit and pressure scale.
    actuator : dict
        ``identity()`` of the actuator.
    refined : bool
        Each certified bound was refined to ``tolerance``; False: each requirement stopped
        once proven or disproven.
    """

    certified: bool
    requirements: list
    boxes: int
    seconds: float
    k_i: float
    box: dict
    tolerance: float
    gain_scale: GainScale | None = None
    actuator: dict = field(default_factory=dict)
    refined: bool = True

    def to_dict(self):
        """The JSON object of ``kitune certify``."""
        return jsonable({"actuator": self.actuator, **gain_dict(self.k_i, self.gain_scale),
                "certified": self.certified, "box": self.box, "tolerance": self.tolerance,
                "refined": self.refined,
                "requirements": [r.to_dict() for r in self.requirements],
                "boxes": self.boxes, "seconds": self.seconds,
                "method": "branch and bound over the box; python-flint ball arithmetic on the "
                          "CasADi graph (direct and mean-value forms); counterexamples checked "
                          "with python-control"})


def _box_quantities(model, params, k_i, dims, x):
    """a2, a1, a0, k_lim,grav, I, f_v, S_eff and f at x (the box's coordinates, SX or
    numbers), from the model's cached Function."""
    fn = model.function(["a2", "a1", "a0", "k_lim_gravity", "inertia_total", "viscous_total",
                         "stiffness_eff", "f"], [d.entry for d in dims[1:]])
    return fn(x[0], 0.0, k_i, params.vector(), np.ones(4), x[1:])


def _coefficient_graph(model, params, k_i, dims):
    """The box's quantities: the monic a2, a1, a0, the gain margin k_lim/k_I, and the
    loop's own coefficients I, f_v, S_eff, k_I f (I s³ + f_v s² + S_eff s + k_I f, of which
    the monic ones are the ratios to I: each depends on the inertia alone where the monic
    ones all do)."""
    x = ca.SX.sym("x", len(dims))
    a2, a1, a0, k_lim, inertia, f_v, stiffness, f = _box_quantities(model, params, k_i, dims,
                                                                    x)
    return BoxEnclosure(x, ca.vertcat(a2, a1, a0, k_lim / k_i, inertia, f_v, stiffness,
                                      k_i * f), "certify_coefficients")


class _Node:
    __slots__ = ("box", "enclosed", "values", "jac", "point", "margins", "flat", "moves")

    def __init__(self, box, enclosure):
        self.box = box
        self.flat = {}   # requirement -> coordinates its bound is monotone in: not split
        self.moves = {}  # requirement -> how much each coordinate moves its margin
        self.enclosed = enclosure(box)
        self.values, self.jac, self.point = (self.enclosed.values, self.enclosed.jacobian,
                                             self.enclosed.mid)
        y = np.asarray(enclosure.point(self.point), dtype=float).ravel()
        self.margins = _Margins(tuple(float(v) for v in y[:3]))


def _positive(*balls):
    return all(b.is_finite() and b > 0 for b in balls)


def _signs(gradients):
    """Coordinate -> -1 or +1 where every ball of its gradients is of one sign (the quantity
    is monotone in it over the box), from per-quantity lists of gradient balls."""
    signs = {}
    for j, balls in enumerate(zip(*gradients)):
        if all(b < 0 for b in balls):
            signs[j] = -1
        elif all(b > 0 for b in balls):
            signs[j] = 1
    return signs


def _on_face(node, signs, make, name):
    """The node of the face where a requirement's margin, monotone in the coordinates
    ``signs`` over the node's box, is smallest, or None when the box is already flat in them;
    the coordinates are marked not to be split for it (their width no longer matters)."""
    signs = {j: s for j, s in signs.items() if node.box[j][1] > node.box[j][0]}
    if not signs:
        return None
    node.flat[name] = frozenset(signs)
    return make(tuple(((hi, hi) if signs[j] < 0 else (lo, lo)) if j in signs else (lo, hi)
                      for j, (lo, hi) in enumerate(node.box)))


def _gain_margin_bound(node, level, make):
    """lower(a2 a1 / a0) with the coefficients positive; over the face where it is smallest
    when monotone in a coordinate (the sign of its gradient's enclosure)."""
    a2, a1, a0, gm = node.values[:4]
    if not _positive(a2, a1, a0):
        return -math.inf
    face = _on_face(node, _signs([node.jac[3]]), make, "gain_margin")
    return lower(gm) if face is None else max(lower(gm), _gain_margin_bound(face, level, make))


def _krawczyk(coeffs, z, real):
    """A ball holding exactly one root of c3 s³ + c2 s² + c1 s + c0 for every coefficient
    in the balls ``coeffs`` (c3, c2, c1, c0), near the approximate root z; None when the test
    fails.

    For a box Z about z and Y = 1/p'(z), K = z - Y p(z) + (1 - Y p'(Z)) (Z - z) ⊂ int Z proves
    one root in Z (p' over the convex Z holds every slope). A real root's box is symmetric
    about the real axis, so its one root is real; a complex root's must stay off the axis."""
    from flint import acb
    c3, c2, c1, c0 = coeffs
    arb = type(c2)
    zb = acb(z.real, z.imag)
    dp = (3 * float(c3.mid()) * z + 2 * float(c2.mid())) * z + float(c1.mid())
    if dp == 0:
        return None
    y = acb(1 / dp)
    shift = y * (((c3 * zb + c2) * zb + c1) * zb + c0)
    r = 2 * float(abs(shift).abs_upper()) + 1e-15 * abs(z) + 1e-300
    for _ in range(6):
        box = acb(arb(z.real, r), arb(z.imag, r))
        k = zb - shift + (1 - y * ((3 * c3 * box + 2 * c2) * box + c1)) * (box - zb)
        if box.contains_interior(k):
            return k if real or k.imag > 0 else None
        r *= 4
    return None


def _cubic_roots(coeffs, centre, jacobian, offsets):
    """Each root of the cubics c3 s³ + c2 s² + c1 s + c0 over a box enclosed, a complex pair
    once (Im > 0); None when they cannot be separated (a double root, too wide a box).

    ``coeffs`` hold (c3, c2, c1, c0) over the box, ``centre`` at its midpoint, ``jacobian``
    their derivatives per coordinate over it, ``offsets`` X_j - m_j (see ``_root``)."""
    if not all(v.is_finite() for v in coeffs) or not coeffs[0] > 0:
        return None
    found = []
    for z in np.roots([float(v.mid()) for v in centre]):
        if z.imag < 0:
            continue
        real = abs(z.imag) <= 1e-12 * abs(z)
        root = _root(coeffs, centre, jacobian, offsets,
                     complex(z.real, 0.0) if real else complex(z), real)
        if root is None:
            return None
        found.append(root)
    if sum(1 if r.real else 2 for r in found) != 3:
        return None
    for p, q in itertools.combinations(found, 2):
        if p.ball.overlaps(q.ball):
            return None
    return found


def _root(coeffs, centre, jacobian, offsets, z, real):
    """The one root near z of the cubics over a box, or None. Two enclosures are met:
    Krawczyk's over the coefficients' balls, and the mean-value form
    λ(X) ⊂ λ(m) + Σ_j ∂λ/∂x_j(X)·(X_j - m_j) with
    ∂λ/∂x_j = -(λ³ ∂c3 + λ² ∂c2 + λ ∂c1 + ∂c0)/p'(λ) over that enclosure, which keeps the
    coefficients' joint dependence on the box."""
    k, k_centre = _krawczyk(coeffs, z, real), _krawczyk(centre, z, real)
    if k is None or k_centre is None:
        return None
    slope = (3 * coeffs[0] * k + 2 * coeffs[1]) * k + coeffs[2]
    mv, grads = k_centre, []
    for j, d in enumerate(offsets):
        grad = -(((k * jacobian[0][j] + jacobian[1][j]) * k + jacobian[2][j]) * k
                 + jacobian[3][j])
        grads.append(grad / slope)
        mv += grads[-1] * d
    return _Root(type(k)(meet(k.real, mv.real), meet(k.imag, mv.imag)), real, k_centre, grads)


def _positive_roots(coeffs, centre, jacobian, offsets):
    """The positive real roots of the cubics over a box, enclosed; None when they cannot be.

    With c3, c2, c1 > 0 > c0 over the box the signs change once, so by Descartes' rule there
    is exactly one: only it is enclosed. Otherwise every root is (``_cubic_roots``)."""
    c3, c2, c1, c0 = coeffs
    if _positive(c3, c2, c1) and _positive(-c0):
        z = [r.real for r in np.roots([float(v.mid()) for v in centre])
             if abs(r.imag) <= 1e-12 * abs(r) and r.real > 0]
        root = _root(coeffs, centre, jacobian, offsets, complex(max(z), 0.0), True) \
            if z else None
        return None if root is None else [root]
    roots = _cubic_roots(coeffs, centre, jacobian, offsets)
    return None if roots is None else [r for r in roots if r.real and not r.ball.real < 0]


def _monic(values):
    """(1, c2, c1, c0): a monic cubic's coefficients as ``_cubic_roots`` takes them."""
    return [type(values[0])(1), *values]


def _root_enclosures(node):
    """The closed-loop poles over the node's box (see ``_cubic_roots``)."""
    enc = node.enclosed
    constant = [type(enc.values[0])(0)] * len(enc.offsets)     # the leading 1's gradient
    return _cubic_roots(_monic(enc.values[:3]), _monic(enc.centre[:3]),
                        [constant, *enc.jacobian[:3]], enc.offsets)


class _Root(NamedTuple):
    ball: object      # acb: the root over the box
    real: bool
    centre: object    # acb: the root at the box's midpoint
    grads: list       # acb per coordinate: ∂λ/∂x_j over the box


def _pair_factor(node):
    """p(s) = (s - r)(s² + b s + d) over the box, with r the root farthest from the other
    two (Krawczyk), d = -a0/r and b = (d - a1)/r (met with b = a2 + r, d = a1 + r b): for a
    pair too close to separate (near a double root). Returns balls (r, b, d), or None."""
    enc = node.enclosed
    coeffs, centre = enc.values[:3], enc.centre[:3]
    if not all(v.is_finite() for v in coeffs):
        return None
    z = np.roots([1.0] + [float(v.mid()) for v in centre])
    gaps = [min(abs(z[i] - z[j]) for j in range(3) if j != i) for i in range(3)]
    far = z[int(np.argmax(gaps))]
    if abs(far.imag) > 1e-12 * abs(far):
        return None
    k = _krawczyk(_monic(coeffs), complex(far.real, 0.0), True)
    if k is None:
        return None
    r = k.real
    a2, a1, a0 = coeffs
    d = -a0 / r                      # the forms without cancellation when |r| >> the pair
    b = meet((d - a1) / r, a2 + r)
    return r, b, meet(d, a1 + r * b)


def _decay_bound(node, level, make):
    roots = _root_enclosures(node)
    if roots is not None:
        return min(lower(-r.ball.real) for r in roots)
    # near a double root: the Routh test of the cubic shifted by s -> s - α, smooth there,
    # bisected on α
    a2, a1, a0, _ = node.values[:4]
    arb = type(a2)

    def holds(alpha):
        al = arb(alpha)
        b2 = a2 - 3 * al
        b1 = a1 - 2 * al * a2 + 3 * al * al
        b0 = a0 - al * a1 + al * al * a2 - al * al * al
        return _positive(b2, b1, b0, b2 * b1 - b0)
    top = node.margins["decay_rate"]
    lo = min(level, top) - abs(top) - 1e-12
    if not holds(lo):
        return -math.inf
    hi = top
    for _ in range(_LEVEL_STEPS):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def _root_damping(root, offsets):
    """Lower bound of ζ = -u/abs(λ) (λ = u + jv) over the box: direct ∩ mean-value form, with
    ∂ζ/∂u = -v²/abs(λ)³ and ∂ζ/∂v = u v/abs(λ)³ over the root's enclosure."""
    u, v = root.ball.real, root.ball.imag
    if root.real:
        return 1.0 if u < 0 else -math.inf
    mod2 = u * u + v * v
    direct = -u / mod2.sqrt()
    cu, cv = root.centre.real, root.centre.imag
    mv = -cu / (cu * cu + cv * cv).sqrt()
    cube = mod2 * mod2.sqrt()
    du, dv = -v * v / cube, u * v / cube
    for g, d in zip(root.grads, offsets):
        mv += (du * g.real + dv * g.imag) * d
    return lower(meet(direct, mv))


def _damping_bound(node, level, make):
    roots = _root_enclosures(node)
    if roots is not None:
        return min(_root_damping(r, node.enclosed.offsets) for r in roots)
    factor = _pair_factor(node)
    if factor is None:
        return -math.inf
    r, b, d = factor      # the pair's damping: min(1, b / (2 sqrt d)) when b, d > 0
    if not (r < 0 and _positive(b, d)):
        return -math.inf
    return min(1.0, lower(b / (2 * d.sqrt())))


def _crossover_phase(node):
    """Lower bound of the phase margin from every gain crossover, and the gradients' balls of
    each crossover's phase per coordinate; None when the crossovers cannot be enclosed.

    In the loop's own coefficients (I s³ + f_v s² + S s + k_I f) the crossovers are the
    positive roots w = ω² of the cubic h(w) = I² w³ + (f_v² - 2 S I) w² + S² w - (k_I f)²
    (enclosed as ``_cubic_roots`` does, with ∂h's coefficients by the chain rule); at each,
    180° + ∠L = atan2(S - I w, f_v √w), enclosed directly and in the mean-value form. The
    inertia enters only the terms in I, small where the loop is slow against its
    mechanics, so a box wide in the load stays tight (the monic coefficients all scale as
    1/I)."""
    enc = node.enclosed
    (n3, n2, n1, n0), (m3, m2, m1, m0) = enc.values[4:], enc.centre[4:]
    J3, J2, J1, J0 = enc.jacobian[4:]
    coeffs = [n3 * n3, n2 * n2 - 2 * n1 * n3, n1 * n1, -(n0 * n0)]
    centre = [m3 * m3, m2 * m2 - 2 * m1 * m3, m1 * m1, -(m0 * m0)]
    jac = [[2 * n3 * g3 for g3 in J3],
           [2 * n2 * g2 - 2 * (n1 * g3 + n3 * g1) for g3, g2, g1 in zip(J3, J2, J1)],
           [2 * n1 * g1 for g1 in J1], [-2 * n0 * g0 for g0 in J0]]
    roots = _positive_roots(coeffs, centre, jac, enc.offsets)
    if roots is None:
        return None
    bounds, gradients = [], []
    for r in roots:
        w, wc = r.ball.real, r.centre.real
        if not w > 0 or not wc > 0:
            return None
        y, x = n1 - n3 * w, n2 * w.sqrt()
        direct = type(w).atan2(y, x)
        mv = type(w).atan2(m1 - m3 * wc, m2 * wc.sqrt())
        den = x * x + y * y
        grads = []
        for j, d in enumerate(enc.offsets):
            dw = r.grads[j].real
            dy = J1[j] - J3[j] * w - n3 * dw
            dx = w.sqrt() * J2[j] + n2 * dw / (2 * w.sqrt())
            grads.append((x * dy - y * dx) / den)
            mv += grads[-1] * d
        bounds.append(math.degrees(lower(meet(direct, mv))) * (1 - 1e-15))
        gradients.append(grads)
    return (min(bounds), gradients) if bounds else None


def _phase_bound(node, level, make):
    """The phase margin's lower bound over the node's box (see ``_crossover_phase``): over
    the face where every crossover's phase is smallest when they are all monotone in a
    coordinate, since the crossovers are the same smooth branches over the whole box."""
    a2, a1, a0, _ = node.values[:4]
    if not (_positive(a2, a1, a0) and _positive(a2 * a1 - a0)):
        return -math.inf
    found = _crossover_phase(node)
    if found is not None:
        bound, gradients = found
        node.moves["phase_margin_deg"] = [
            max(float(g[j].abs_upper()) for g in gradients) * (hi - lo)
            for j, (lo, hi) in enumerate(node.box)]
        face = _on_face(node, _signs(gradients), make, "phase_margin_deg")
        return bound if face is None else max(bound, _phase_bound(face, level, make))
    # a crossover about to split in two (h has a double root): march over the lag φ instead,
    # proving Φ(φ) > 0 piece by piece
    top = math.radians(node.margins["phase_margin_deg"])
    if top <= 0:
        return 0.0
    ratio, prod = a0 / a2, a0 * a2
    phi, step = 0.0, top / 8
    while phi < top and step > 1e-7 * top:
        end = min(phi + step, top)
        piece = interval(phi, end)
        c = piece.cos()
        if _positive(c) and _positive(a1 - ratio * c - piece.sin() * (prod / c).sqrt()):
            phi, step = end, step * 2
        else:
            step /= 2
    return math.degrees(phi) * (1 - 1e-15)


_BOUNDS = {"gain_margin": (_gain_margin_bound, 3), "decay_rate": (_decay_bound, None),
           "damping": (_damping_bound, None), "phase_margin_deg": (_phase_bound, None)}


def _split(node, row, name):
    """Halve the box across the coordinate that moves the margin most (its gradient's bound
    times the width where the bound has one, else the coefficients' relative change), of those
    the requirement's bound is not monotone in (all of them when it is monotone in every
    one)."""
    flat = node.flat.get(name, frozenset())
    if all(j in flat or hi == lo for j, (lo, hi) in enumerate(node.box)):
        flat = frozenset()
    moves = node.moves.get(name)
    scores = []
    for j, (lo, hi) in enumerate(node.box):
        width = 0.0 if j in flat else hi - lo
        if moves is not None:
            s = moves[j]
        else:
            s = 0.0
            for i in ([row] if row is not None else range(3)):
                mid = abs(float(node.values[i].mid())) or 1.0
                s += float(node.jac[i][j].abs_upper()) * width / mid
        scores.append(s if width > 0 else -1.0)
    j = int(np.argmax(scores))
    lo, hi = node.box[j]
    mid = (lo + hi) / 2
    left, right = list(node.box), list(node.box)
    left[j], right[j] = (lo, mid), (mid, hi)
    return tuple(left), tuple(right)


def _counterexample(model, params, k_i, dims, x, name):
    """The margin at x from python-control, with the coordinates in user units."""
    from ..analysis import lti as _lti
    from ..analysis import operating_loop
    values = {d.key: float(v * d.to_user) for d, v in zip(dims[2:], x[2:])}
    sample = apply_overrides(params, values) if values else params
    load = {"inertia": x[1]} if dims[1].entry == "inertia" else {"payload_mass": x[1]}
    op = operating_loop(model, sample, x[0], k_i, **load)
    gm, pm, _, _ = _lti.loop_margins(op.loop)
    poles = _lti.closed_loop_poles(op.loop)
    mag = np.abs(poles)
    value = {"gain_margin": gm,
             "decay_rate": float(-np.max(poles.real)),
             "damping": float(np.min(-poles.real / np.where(mag > 0, mag, 1.0))),
             "phase_margin_deg": pm}[name]
    return {**_user_point(dims, x), "python_control": float(value),
            "stable": bool(np.max(poles.real) < 0)}


#: A point's margin is below its level beyond doubt only by more than this many units in the
#: last place of the larger of the two (and more than the closed form and python-control
#: disagree there): within it, the gain is on the requirement's edge, not violated.
EVALUATION_ULPS = 64
#: A sampled minimum within this relative distance of the level (the accuracy to which a gain
#: is tuned onto its binding requirement) puts the gain on the requirement's edge [-].
EDGE = 1e-9


def evaluation_error(closed_form, python_control, level):
    """The error bound of a margin evaluated at one point: how far apart its two independent
    evaluations are, and at least ``EVALUATION_ULPS`` units in the last place.

    Parameters
    ----------
    closed_form, python_control : float
        The margin from kitune's closed form and from python-control [its unit].
    level : float
        The requirement's level [its unit].

    Returns
    -------
    float
        [the margin's unit].
    """
    scale = max(abs(level), abs(closed_form), abs(python_control), 1e-300)
    return max(abs(closed_form - python_control), EVALUATION_ULPS * np.spacing(scale))


def _branch_and_bound(make, root_box, name, level, confirm, tolerance, max_boxes, deadline,
                      tight):
    """Best-first branch and bound: (status, lower bound, sampled min, its point, the tightest
    node, boxes, counterexample). A box centre below the level is a counterexample only when
    python-control agrees (``confirm``) and both are below it by more than the evaluation's
    error bound. A sampled minimum within ``EDGE`` of the level (or below it by no more than
    that bound) is on the edge: once the bound is within ``tolerance`` of the level, or at the
    end of the budget, the answer is "edge", not "undecided" (a proof cannot close there)."""
    bound, row = _BOUNDS[name]
    counter = itertools.count()
    root = make(root_box)
    heap = [(bound(root, level, make), next(counter), root)]
    best, best_at, boxes, checked, edge = root.margins[name], root.point, 1, None, None
    # the box's corners too, where a tuned gain usually binds (box centres only approach them)
    for corner in itertools.islice(itertools.product(*root_box), 2 ** 8):
        node = make(tuple((v, v) for v in corner))
        boxes += 1
        if node.margins[name] < best:
            best, best_at = node.margins[name], node.point
    while True:
        lb, _, node = heap[0]
        if best < level and checked is not best_at:
            checked, found = best_at, confirm(best_at)
            value = found["python_control"]
            err = evaluation_error(best, value, level)
            found["evaluation_error"] = float(err)
            if value < level - err and best < level - err:
                return "violated", lb, best, best_at, node, boxes, found
            if value < level:
                edge = found
        done = lb >= level and (not tight or best - lb <= tolerance * abs(best))
        if done:
            return "certified", lb, best, best_at, node, boxes, None
        on_edge = edge is not None or abs(best - level) <= EDGE * abs(level)
        if on_edge and lb >= level - tolerance * abs(level):
            return "edge", lb, best, best_at, node, boxes, edge
        if boxes >= max_boxes or time.perf_counter() > deadline:
            status = "certified" if lb >= level else "edge" if on_edge else "undecided"
            return status, lb, best, best_at, node, boxes, edge if status == "edge" else None
        heapq.heappop(heap)
        for child_box in _split(node, row, name):
            child = make(child_box)
            boxes += 1
            value = child.margins[name]
            if value < best:
                best, best_at = value, child.point
            heapq.heappush(heap, (bound(child, level, make), next(counter), child))


class _Cache:
    """Nodes by box, shared by the requirements' searches (their splits often coincide)."""

    def __init__(self, enclosure):
        self.enclosure, self.nodes = enclosure, {}

    def __call__(self, box):
        node = self.nodes.get(box)
        if node is None:
            node = self.nodes[box] = _Node(box, self.enclosure)
        return node


def certify(model, params, k_i, domain, levels, *, uncertain=None, tolerance=1e-3,
            max_boxes=20_000, time_limit=60.0, tight=True):
    """Prove requirements over the continuous box θ × load × uncertain parameters.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator (the nominal values of the parameters not in ``uncertain``).
    k_i : float
        The gain [1/(rad s), or bar/(rad s) in co-contraction].
    domain : TuningDomain
        θ range and inertia or payload range.
    levels : mapping of str to float
        Requirement name (``REQUIREMENTS``) -> level [its unit]; see ``requirement_levels``.
    uncertain : UncertainBox, optional
        Intervals of further parameters [TOML units].
    tolerance : float
        Relative gap between the proven bound and the sampled minimum to refine to [-].
    max_boxes : int
        Boxes per requirement at most.
    time_limit : float
        Seconds per requirement at most [s].
    tight : bool
        Refine a certified requirement until the gap is within ``tolerance``; ``False`` stops
        as soon as the bound reaches the level.

    Returns
    -------
    Certificate

    Raises
    ------
    MissingDependencyError
        python-flint is not installed.
    """
    flint_arb()
    start = time.perf_counter()
    dims = _dims(domain, uncertain)
    enclosure = _coefficient_graph(model, params, k_i, dims)
    root = tuple((d.lo, d.hi) for d in dims)
    cache = _Cache(enclosure)
    results, total = [], 0
    for name, level in levels.items():
        if name not in REQUIREMENTS:
            raise KeyError(name)
        t0 = time.perf_counter()
        status, lb, best, best_at, node, boxes, counter = _branch_and_bound(
            cache, root, name, float(level),
            lambda x, name=name: _counterexample(model, params, k_i, dims, x, name),
            tolerance, max_boxes, t0 + time_limit, tight)
        total += boxes
        if counter is not None:
            counter["value"] = float(best)
        gap = (best - lb) / abs(best) if math.isfinite(lb) and best != 0 else math.inf
        results.append(RequirementCertificate(
            name, float(level), status == "certified", status, float(lb), float(best),
            float(gap), _user_box(dims, node.box), counter, boxes,
            time.perf_counter() - t0, REQUIREMENTS[name][0]))
    return Certificate(all(r.certified for r in results), results, total,
                       time.perf_counter() - start, float(k_i), _user_box(dims, root),
                       float(tolerance), params.pressure.gain_scale, params.identity(), tight)
