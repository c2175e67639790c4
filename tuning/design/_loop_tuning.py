"""The gain for the loop as configured: the continuous tuning (robust over a parameter box when
one is given), the sampled loop's gain when the controller is sampled, and its proof: the
requirements proven over the continuous domain at the gain recommended."""

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...symbolic import InfeasibleError, OptionError, apply_overrides
from ...symbolic.errors import check_range, format_value
from ...symbolic.interval import MissingDependencyError
from ...symbolic.params import Controller
from ...symbolic.results import GainScale, Result, gain_dict

from ._optimise import TuningResult, choose_integral_gain
from ._robust import RobustTuning, robust_gain
from ._settings import Requirements

if TYPE_CHECKING:  # loaded when used: the sampled loop and certificates are not always asked for
    from ..certify import ProvenGain
    from ..sampled import SampledTuning

__all__ = ["LoopTuning", "tune_loop"]


@dataclass(frozen=True)
class LoopTuning(Result):
    """The answer to "which gain do I use": the gain of the loop as configured, with the
    continuous loop's beside it.

    Attributes
    ----------
    controller : Controller
        The controller the gain is for (``Controller()``: continuous).
    continuous : TuningResult or RobustTuning
        The continuous loop's tuning (over the parameter box when one was given).
    sampled : SampledTuning or None
        The sampled loop's gain, for a sampled controller.
    proof : ProvenGain or None
        The proof: for the continuous loop the gain a fixed step below the sampled optimum
        whose requirements are proven over the continuous domain (``proven_gain``), for a
        sampled controller the continuous loop's requirements certified at the sampled gain;
        None when not asked for or not found (``proof_note`` says why).
    proof_note : str or None
        Why there is no proof, or what it leaves out.
    gain_scale : GainScale or None
        The gain's unit and pressure scale.
    sampled_box : list of dict or None
        With a parameter box and a sampled controller: per sample of the box its values, its
        own sampled gain (``k_i``) and the sampled loop's margins at ``k_i`` (the smallest of
        them, so that the answer holds at every sample); ``sampled`` is the binding sample's.
    """

    controller: Controller
    continuous: TuningResult | RobustTuning
    sampled: "SampledTuning | None" = None
    proof: "ProvenGain | None" = None
    gain_scale: GainScale | None = None
    sampled_box: list | None = None
    proof_note: str | None = None

    @property
    def k_i(self) -> float:
        """The gain for the loop as configured [1/(rad s), or bar/(rad s) in co-contraction]:
        the sampled loop's for a sampled controller, else the continuous loop's proven gain
        (its sampled optimum when there is no proof)."""
        if self.sampled is not None:
            return float(self.sampled.k_i)
        return float((self.proof or self.continuous).k_i)

    @property
    def proven(self) -> bool:
        """The requirements are proven at ``k_i`` (for a sampled controller: the continuous
        loop's)."""
        return self.proof is not None and self.proof.certificate.certified

    @property
    def binding(self):
        """What limits ``k_i``: the sampled loop's binding requirement, or the continuous
        tuning's (a requirement's name, or the binding sample of a box)."""
        return (self.sampled or self.continuous).binding

    def to_dict(self):
        """``kitune tune --json``: the continuous tuning's fields with the proven gain at the
        top (``k_i``; the optimum as ``k_i_sampled_optimum``); for a sampled controller the
        sampled gain at the top (``k_i``, ``binding``, ``sampled``) and the continuous tuning
        as ``continuous`` with its gain as ``k_i_continuous``; and ``proven`` with ``proof``
        (the certificate, what it covers, or why there is none)."""
        data = self.continuous.to_dict()
        if self.sampled is None and self.proof is not None:
            data = {**data, **gain_dict(self.k_i, self.gain_scale),
                    "k_i_sampled_optimum": float(self.continuous.k_i)}
        if self.sampled is not None:
            sampled = self.sampled.to_dict()
            if self.sampled_box is not None:
                sampled["box"] = {"samples": self.sampled_box,
                                  "all_met": all(s["all_met"] for s in self.sampled_box)}
            data = {**gain_dict(self.k_i, self.gain_scale), "binding": self.sampled.binding,
                    "sampled": sampled,
                    "k_i_continuous": float(self.continuous.k_i), "continuous": data}
        data["proven"] = self.proven
        data["proof"] = {**(self.proof.to_dict() if self.proof is not None else {}),
                         "covers": self.proof_covers}
        if self.proof_note is not None:
            data["proof"]["note"] = self.proof_note
        return data

    @property
    def proof_covers(self) -> str:
        """What the proof is of, in words."""
        if self.proof is None:
            return "nothing: the gain is verified on samples, not proven"
        where = "at the sampled loop's gain" if self.sampled is not None else \
            f"{100 * self.proof.step:g} % below the sampled optimum"
        return (f"the continuous loop's requirements over the continuous domain {where}"
                + ("; the sampled loop's GM and PM are verified on its grid, not proven"
                   if self.sampled is not None else ""))


def tune_loop(model, params, domain_of, requirements=Requirements(), *, objective="max-gain",
              controller=None, uncertain=None, n_latin=16, delay_margin_min=0.0,
              certify=None, verify=True, **budget):
    """The k_I for the loop as configured: safe over the domain (and a parameter box), for
    the continuous loop and, with a sampled controller, for the loop as it runs.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain_of : callable
        ``domain_of(params) -> TuningDomain``: θ × load for an actuator (each sample of a box
        has its own reach).
    requirements : Requirements
        What the gain must meet.
    objective : str
        ``"max-gain"`` or ``"max-decay"``.
    controller : Controller, optional
        The controller as it runs; default the continuous one.
    uncertain : UncertainBox, optional
        Parameter intervals to be robust over (``robust_gain``: sampled, not proven).
    n_latin : int
        With ``uncertain``: Latin-hypercube samples besides the corners and the centre.
    delay_margin_min : float
        With a sampled controller: the smallest delay margin of the sampled loop [s].
    certify : bool, optional
        Prove the gain over the continuous domain (``proven_gain``; for a sampled controller
        the continuous loop's requirements at the sampled gain): None (default) when
        python-flint is installed, noting it when not or when no gain is proven; True to
        require the proof (its errors raised); False to skip it.
    verify : bool
        Verify the continuous gain on a dense grid and with python-control
        (``choose_integral_gain``; the gain is the same without).
    **budget
        ``max_boxes`` and ``time_limit`` of each certificate.

    Returns
    -------
    LoopTuning

    Raises
    ------
    InfeasibleError
        No gain meets the requirements (for a sampled controller: on its grid); with
        ``certify=True``, no gain is proven.
    MissingDependencyError
        ``certify=True`` without python-flint.
    OptionError, PhysicalRangeError
        ``delay_margin_min`` without a sampled controller, a sample time too long for the
        loop.
    """
    controller = controller or Controller()
    delay_margin_min = check_range("delay_margin_min", delay_margin_min, 0.0, None, "s")
    if delay_margin_min and not controller.sampled:
        raise OptionError("delay_margin_min is a requirement of the sampled loop: it needs "
                          "controller.sample_time", arguments=("delay_margin_min",))
    if uncertain is not None:
        continuous = robust_gain(model, params, uncertain, domain_of, requirements,
                                 objective=objective, n_latin=n_latin)
        k_floor = continuous.worst.k_range[0]
    else:
        continuous = choose_integral_gain(model, params, domain_of(params), requirements,
                                          objective=objective, verify=verify)
        k_floor = continuous.k_range[0]
    sampled = box = None
    if controller.sampled and uncertain is None:
        sampled = _sampled(model, params, domain_of(params), requirements, continuous.k_i,
                           controller, delay_margin_min)
    elif controller.sampled:
        sampled, box = _robust_sampled(model, params, continuous, domain_of, requirements,
                                       controller, delay_margin_min)
    proof, note = None, None
    if certify is not False:
        try:
            proof = _proof(model, params, domain_of(params), requirements, continuous.k_i,
                           sampled, uncertain, k_floor, budget)
        except (InfeasibleError, MissingDependencyError) as err:
            if certify:
                raise
            note = f"verified on samples, not proven: {err}"
    else:
        note = "verified on samples, not proven: the proof was not asked for"
    return LoopTuning(controller, continuous, sampled, proof, params.pressure.gain_scale,
                      box, note)


def _proof(model, params, domain, requirements, k_optimum, sampled, uncertain, k_floor,
           budget):
    """The continuous loop's proof: a step below its optimum, or at the sampled gain."""
    from ..certify import ProvenGain, certify, proven_gain, requirement_levels
    levels = requirement_levels(requirements)
    if sampled is None:
        return proven_gain(model, params, k_optimum, domain, levels, uncertain=uncertain,
                           k_floor=k_floor, **budget)
    cert = certify(model, params, sampled.k_i, domain, levels, uncertain=uncertain,
                   tight=False, **budget)
    return ProvenGain(sampled.k_i, sampled.k_i, 0.0, 0.0, cert, 1, "configured")


def _robust_sampled(model, params, robust, domain_of, requirements, controller,
                    delay_margin_min):
    """The sampled loop's gain over the box: each sample of the continuous robust tuning tuned
    for the sampled loop, the smallest gain taken and checked at every sample."""
    from ..sampled import loop_settings, sampled_check
    keys = list(robust.box.ranges)
    samples = [(values, apply_overrides(params, values)) for values in
               ({k: s[k] for k in keys} for s in robust.samples)]
    tuned = []
    for values, sample in samples:
        try:
            tuned.append(_sampled(model, sample, domain_of(sample), requirements, robust.k_i,
                                  controller, delay_margin_min, verify=False))
        except InfeasibleError as err:
            where = ", ".join(f"{k} = {format_value(v)}" for k, v in values.items())
            raise InfeasibleError(f"at {where}: {err}") from err
    j = min(range(len(tuned)), key=lambda i: tuned[i].k_i)
    k_i = tuned[j].k_i
    box = [{**values, "k_i": got.k_i,
            **sampled_check(model, sample, domain_of(sample), requirements, k_i,
                            delay_margin_min=delay_margin_min, **loop_settings(controller))}
           for (values, sample), got in zip(samples, tuned)]
    return tuned[j], box


def _sampled(model, params, domain, requirements, k_i, controller, delay_margin_min,
             verify=True):
    """The sampled loop's largest gain meeting GM, PM (and the delay margin), its sample time
    first checked against the continuous loop at the domain's ends; verified on the dense
    grid unless ``verify`` is False (each sample of a box, checked together after)."""
    from ..analysis import operating_loop
    from ..sampled import check_sample_time, loop_settings, sampled_gain
    load = {"inertia" if domain.kind == "inertia" else "payload_mass": domain.y_hi}
    check_sample_time(controller, [operating_loop(model, params, t, k_i, **load)
                                   for t in (domain.theta_lo, domain.theta_hi)])
    got = sampled_gain(model, params, domain, requirements, k_i, verify=verify,
                       delay_margin_min=delay_margin_min, **loop_settings(controller))
    if not got.all_met:  # never a gain that fails where it was checked
        # the minima of the grid that failed: the dense one where it was checked
        checked = got.verified if got.verified is not None else got
        stable = (checked.max_spectral_radius < 1 if got.verified is not None
                  else got.stable)
        raise InfeasibleError(
            f"no gain found for the sampled loop ({controller.describe()}) meets GM >= "
            f"{format_value(requirements.gain_margin)} and PM >= "
            f"{format_value(requirements.phase_margin_deg)} deg"
            + (f" and a delay margin >= {format_value(delay_margin_min)} s"
               if delay_margin_min else "")
            + f" on the {checked.grid_points}-point grid: at its best, "
            f"{format_value(got.k_i)} {params.pressure.gain_scale.unit}, min GM "
            f"{checked.min_gain_margin:.4g}, min PM {checked.min_phase_margin_deg:.4g} deg"
            + ("" if stable else ", unstable at some point")
            + "; shorten the sample time, the delay or the valve lag, or relax the "
            "requirements")
    return got
