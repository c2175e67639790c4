"""The recommended gain, proven: a fixed small step below the sampled optimum, one certificate
there, and a second at a gain read off the first's counterexample or bound when it fails."""

import math
from dataclasses import dataclass

import numpy as np

from ...symbolic import InfeasibleError
from ...symbolic.errors import check_range, format_value
from ...symbolic.results import Result

from ._certificate import Certificate, _box_quantities, _dims, certify, point_margins

__all__ = ["PROOF_STEP", "ProvenGain", "proven_gain"]

#: How far below the sampled optimum the proven gain is taken: 0.1 % [-]. The optimum sits on
#: its binding requirement, where no proof can close; this step leaves the proof a margin.
PROOF_STEP = 1e-3

#: The steps below the optimum tried, in order, when the first two certificates fail (a
#: search, not a bisection) [-].
_FALLBACK_STEPS = (1e-2, 1e-1, 0.5, 0.9, 0.99)


@dataclass(frozen=True)
class ProvenGain(Result):
    """The largest gain a fixed step below the sampled optimum whose requirements are proven.

    Attributes
    ----------
    k_i : float
        The proven gain [1/(rad s), or bar/(rad s) in co-contraction].
    k_i_optimum : float
        The sampled optimum it is taken below [same unit].
    step : float
        The fixed step of the first attempt, ``PROOF_STEP`` [-].
    below_percent : float
        How far below the optimum ``k_i`` is [%].
    certificate : Certificate
        The certificate at ``k_i``.
    certificates : int
        Certificates computed (1 when the first succeeds).
    how : str
        ``"step"`` (the first certificate, ``step`` below the optimum), ``"bound"`` (the second,
        at the gain the first one's counterexample or bound allows) or ``"search"`` (a later
        step of ``_FALLBACK_STEPS``).
    """

    k_i: float
    k_i_optimum: float
    step: float
    below_percent: float
    certificate: Certificate
    certificates: int
    how: str

    def to_dict(self):
        """The certificate's JSON with the optimum, the step and the attempts."""
        return {**self.certificate.to_dict(), "k_i_optimum": self.k_i_optimum,
                "step_percent": 100 * self.step, "below_percent": self.below_percent,
                "certificates": self.certificates, "how": self.how}


def proven_gain(model, params, k_optimum, domain, levels, *, uncertain=None, k_floor=None,
                step=PROOF_STEP, **options):
    """The recommended gain with its requirements proven over the continuous domain.

    One certificate at ``k_optimum·(1 - step)``. When it fails, the gain of a second is read
    off the first: below a counterexample, the gain at which that point meets the level (in
    closed form for the gain margin, which scales as 1/k_I; by bisection on the point's
    closed-form margin otherwise); without one, for the gain margin the proven bound scaled
    (GM(k) ≥ GM_lower·k1/k everywhere), else ten steps below. Only when that fails too are
    larger steps tried (``_FALLBACK_STEPS``), each one certificate.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_optimum : float
        The sampled optimum (``choose_integral_gain``'s gain) [1/(rad s), or bar/(rad s)].
    domain : TuningDomain
        θ × load.
    levels : mapping of str to float
        The requirements (``requirement_levels``) [their units].
    uncertain : UncertainBox, optional
        Further parameter intervals [TOML units].
    k_floor : float, optional
        Do not go below this gain (the tuning's smallest admissible gain) [same unit].
    step : float
        The first attempt's step below the optimum, in (0, 0.001] [-].
    **options
        Passed to ``certify`` (``max_boxes``, ``time_limit``); each certificate stops once
        every requirement is proven or disproven.

    Returns
    -------
    ProvenGain

    Raises
    ------
    InfeasibleError
        No gain down to ``k_floor`` (or 1 % of ``k_optimum``) is proven.
    MissingDependencyError
        python-flint is not installed.
    """
    step = check_range("step", step, 0.0, PROOF_STEP, "", lo_open=True)
    floor = 1e-2 * k_optimum if k_floor is None else max(k_floor, 1e-2 * k_optimum)

    def run(k):
        return certify(model, params, k, domain, levels, uncertain=uncertain, tight=False,
                       **options)

    def proven(k, cert, count, how):
        return ProvenGain(float(k), float(k_optimum), step, 100 * (1 - k / k_optimum), cert,
                          count, how)
    k1 = k_optimum * (1 - step)
    first = run(k1)
    if first.certified:
        return proven(k1, first, 1, "step")
    k2 = min(k1 * (1 - 10 * step), *(_allowed_gain(model, params, domain, uncertain, k1, r, step)
                                      for r in first.requirements if not r.certified))
    count, cert = 1, first
    if k2 >= floor:
        cert = run(k2)
        count += 1
        if cert.certified:
            return proven(k2, cert, count, "bound")
    for drop in _FALLBACK_STEPS:
        k = k_optimum * (1 - drop)
        if k >= k2:
            continue
        if k < floor:
            break
        cert = run(k)
        count += 1
        if cert.certified:
            return proven(k, cert, count, "search")
    failing = next(r for r in cert.requirements if not r.certified)
    raise InfeasibleError(
        f"no gain between {format_value(floor)} and {format_value(k1)} is proven "
        f"({count} certificates): at {format_value(cert.k_i)} the {failing.name} is "
        f"{failing.status} (proven lower bound {format_value(failing.lower_bound)}, required "
        f"{format_value(failing.level)})")


def _allowed_gain(model, params, domain, uncertain, k1, req, step):
    """The gain a failed requirement of the certificate at k1 allows, a step below: that of its
    counterexample's point, or for the gain margin its proven bound scaled; else inf."""
    point = req.counterexample
    if point is None:
        if req.name == "gain_margin" and req.lower_bound > 0:
            return k1 * req.lower_bound / req.level * (1 - step)
        return math.inf
    dims = _dims(domain, uncertain)
    x = np.array([point[d.key] / d.to_user for d in dims])
    a2, a1, a0 = (float(v) for v in _box_quantities(model, params, k1, dims, x)[:3])
    return _point_limit(a2, a1, a0, k1, req.name, req.level) * (1 - step)


def _point_limit(a2, a1, a0, k1, name, level):
    """The largest gain at or below k1 at which one point's margin meets the level: a0 scales
    with the gain; the gain margin in closed form, the others by bisection in log k."""
    if name == "gain_margin":
        return k1 * point_margins(a2, a1, a0)["gain_margin"] / level

    def met(k):
        return point_margins(a2, a1, a0 * k / k1)[name] >= level
    lo, hi = math.log(1e-6 * k1), math.log(k1)
    if met(k1):
        return k1
    if not met(math.exp(lo)):
        return 0.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if met(math.exp(mid)) else (lo, mid)
    return math.exp(lo)
