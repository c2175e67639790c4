"""One study of an actuator: everything the report shows, computed once, before any drawing."""

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from ...symbolic import ActuatorError, InfeasibleError
from ...symbolic.dimensioning import dimensioning_chart
from ...symbolic.results import Result
from ...symbolic.statics import reachable_range, stiffness_sweep, torque_family

from ..analysis import margin_sweep, root_locus_sweep
from ..design import OptimiserSettings, Requirements, choose_integral_gain, tuning_domain, \
    verify_gain
from ..maps import theta_inertia_map, theta_k_map, theta_payload_map
from ..simulate import run_scenario
from ._paper import paper_comparison

__all__ = ["Skipped", "Study", "compute_study", "CertificateStudy", "certificate_study",
           "REPORT_CERTIFICATE_BOXES", "REPORT_REGION_BOXES", "SamplingStudy", "sampling_study",
           "SAMPLING_GRID"]


@dataclass(frozen=True)
class Skipped(Result):
    """A part of a study that could not be computed, and why.

    Attributes
    ----------
    reason : str
        The error message, or why the part does not apply.
    """

    reason: str


@dataclass(frozen=True)
class Study(Result):
    """The static model, stability, tuned gain and simulations of one actuator.

    Each part is a result object, or ``Skipped`` with the reason it could not be computed.

    Attributes
    ----------
    params : ActuatorParams
        The actuator.
    requirements : Requirements
        What the gain must meet.
    domain : TuningDomain
        Where it must meet it.
    reach : ReachableRange
        The reachable range.
    tuned : TuningResult or Skipped
        The safe gain, verified.
    routh : TuningResult or Skipped
        The largest gain the Routh bound alone allows, for comparison.
    torque : TorqueFamily
        The paper's Fig. 4.
    chart_deg : float
        The range the dimensioning chart is drawn for [deg].
    dimensioning : Dimensioning
        The paper's Fig. 5.
    stiffness : StiffnessSweep
        The paper's Fig. 6.
    theta_k, theta_inertia, theta_payload : StabilityMap or Skipped
        The stability maps.
    loci : RootLocusSweep
        Root loci across the tuned range.
    margins : MarginSweep or Skipped
        Margins at the safe gain and the largest inertia.
    steps, payloads, hold : ScenarioResult or Skipped
        The paper's experiments, simulated at the safe gain.
    paper : PaperComparison or Skipped
        The paper's claims against this actuator, at the paper's gains (with a pressure
        scale and simulations only).
    certificate : CertificateStudy or Skipped
        The requirements proven over the continuous domain at the safe gain, and the
        certified step size across the range.
    sampling : SamplingStudy or Skipped
        The safe gain of the loop run by a sampled controller, against Ts and against the
        delay.
    proof : ProvenGain or Skipped
        The recommended gain, a fixed step below the sampled optimum, with its requirements
        proven over the continuous domain (``proven_gain``); the safe gain of every other
        part.
    friction : HuntingMap or Skipped
        With dry friction: whether the joint hunts at the safe gain, half and a quarter of
        it, at three angles across the range (``REPORT_HUNTING``).
    """

    params: object
    requirements: Requirements
    domain: object
    reach: object
    tuned: object
    routh: object
    torque: object
    chart_deg: float
    dimensioning: object
    stiffness: object
    theta_k: object
    theta_inertia: object
    theta_payload: object
    loci: object
    margins: object
    steps: object
    payloads: object
    hold: object
    paper: object = None
    certificate: object = None
    sampling: object = None
    proof: object = None
    friction: object = None

    @property
    def k_i(self):
        """The safe gain: the proven one, else the sampled optimum; None when there is none
        [1/(rad s)]."""
        if isinstance(self.tuned, Skipped):
            return None
        return self.tuned.k_i if self.proof is None or isinstance(self.proof, Skipped) \
            else self.proof.k_i

    @property
    def proven(self):
        """``k_i``'s requirements are proven over the continuous domain."""
        return self.proof is not None and not isinstance(self.proof, Skipped)

    def to_dict(self):
        """The summary a report prints: actuator, range, gain, verification, what was skipped.

        Returns
        -------
        dict
        """
        tuned = self.tuned
        out = {"actuator": self.params.identity(), "k_i": self.k_i, "proven": self.proven,
               "infeasible": tuned.reason if isinstance(tuned, Skipped) else None,
               "theta_max_deg": self.reach.theta_max_deg, "limited_by": self.reach.limited_by,
               "requirements": self.requirements.to_dict(), "domain": self.domain.to_dict()}
        if not isinstance(tuned, Skipped):
            out["tuning"] = tuned.to_dict()
            out["k_i_sampled_optimum"] = float(tuned.k_i)
        out["skipped"] = {name: part.reason for name, part in self._parts().items()
                          if isinstance(part, Skipped)}
        return out

    def _parts(self):
        return {name: getattr(self, name) for name in (
            "tuned", "routh", "theta_k", "theta_inertia", "theta_payload", "margins", "steps",
            "payloads", "hold", "paper", "certificate", "sampling", "proof", "friction")}


@dataclass(frozen=True)
class CertificateStudy(Result):
    """What the report's certificate page shows.

    Attributes
    ----------
    certificate : Certificate
        The requirements at the safe gain over θ × load, proven by branch and bound.
    regions : list
        ``RegionOfAttraction`` (or ``Skipped``) at each target angle.
    """

    certificate: object
    regions: list


#: Branch-and-bound budget of the report's certificate page, in boxes (not seconds, so that a
#: report is the same every run): per requirement, and per target angle of the region.
REPORT_CERTIFICATE_BOXES = 2000
#: Output samples of each simulated run on the report's pages (a curve across an A4 figure;
#: the metrics come from each run's own dense grid).
REPORT_OUTPUT_POINTS = 2000
REPORT_REGION_BOXES = 4000
#: Target angles of the report's regions of attraction, across the tuned range.
REPORT_REGION_ANGLES = 4


@dataclass(frozen=True)
class SamplingStudy(Result):
    """The safe gain of the sampled loop against the sample time and the delay.

    Attributes
    ----------
    k_continuous : float
        The continuous loop's safe gain [1/(rad s), or bar/(rad s)].
    sample_times : ndarray
        Ts, logarithmic from 1e-6 to 0.3 of the slowest time constant over the domain [s].
    ratio_ts : ndarray
        The sampled loop's safe gain over ``k_continuous`` at each Ts (no delay) [-].
    binding_ts : list of str
        Which requirement binds at each Ts.
    matters_at : float or None
        The Ts where the safe gain first differs from the continuous one by 1 %, interpolated
        between the grid's points in log Ts [s].
    delay_sample_time : float
        The Ts of the delay curve: the configured one, else the smallest of the grid or a
        40th of the longest delay, whichever is longer [s].
    delays : ndarray
        T_D, from 0 to 0.8 × the continuous delay margin at the worst case (0.3 × the slowest
        time constant where that is infinite; at most ``MAX_DELAY_SAMPLES`` Ts) [s].
    ratio_td : ndarray
        The safe gain over ``k_continuous`` at each delay [-].
    delay_margin_s : float
        The continuous loop's delay margin at the worst case [s].
    delays_capped : bool
        The delays stop at ``MAX_DELAY_SAMPLES`` Ts, short of the longest they would reach
        otherwise (as ``delays`` says).
    configured : SampledTuning or None
        With ``[controller] sample_time`` (or the report's options): the safe gain of that
        loop, on the full 25 × 3 grid.
    grid : tuple of int
        θ × load points of each curve's tuning.
    """

    k_continuous: float
    sample_times: np.ndarray
    ratio_ts: np.ndarray
    binding_ts: list
    matters_at: float | None
    delay_sample_time: float
    delays: np.ndarray
    ratio_td: np.ndarray
    delay_margin_s: float
    delays_capped: bool
    configured: object
    grid: tuple


#: The report's hunting page: the safe gain times these factors, at this many angles across
#: the tuned range.
REPORT_HUNTING = ((0.25, 0.5, 1.0), 3)

#: θ × load points of each tuning on the report's sampling page.
SAMPLING_GRID = (7, 2)

#: The longest delay of the sampling page's delay curve, in samples: the delay line is part
#: of the sampled loop's state.
MAX_DELAY_SAMPLES = 40


def sampling_study(model, params, domain, requirements, tuned, controller=None):
    """The safe gain against Ts and against the delay, and that of the configured loop.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        θ × load.
    requirements : Requirements
        GM and PM (damping and decay are not applied to the sampled loop).
    tuned : TuningResult
        The continuous tuning.
    controller : Controller, optional
        The controller as it runs (default ``params.controller``).

    Returns
    -------
    SamplingStudy
    """
    plan = _SamplingPlan(model, params, domain, requirements, tuned, controller)
    return plan.study(plan.against_ts(), plan.against_delay(), plan.configured())


class _SamplingPlan:
    """``sampling_study`` in three pieces that can be computed apart (in either process of a
    study): the safe gain against Ts, against the delay, and that of the configured loop."""

    def __init__(self, model, params, domain, requirements, tuned, controller=None):
        self.args = model, params, domain, requirements
        self.controller = params.controller if controller is None else controller
        self.k_c, self.worst = tuned.k_i, tuned.margins_at_worst
        slow = (tuned.verified.slowest_settling_time_s / 4 if tuned.verified is not None
                else 1.0 / self.worst.decay_rate)
        if not 0 < slow < math.inf:
            raise InfeasibleError("the tuned loop does not decay everywhere: no time scale "
                                  "for the sample times")
        self.sample_times = np.geomspace(1e-6 * slow, 0.3 * slow, 16)
        delay_margin = self.worst.delay_margin_s
        longest = 0.8 * delay_margin if math.isfinite(delay_margin) else 0.3 * slow
        self.ts_d = (self.controller.sample_time if self.controller.sampled else
                     max(float(self.sample_times[0]), longest / MAX_DELAY_SAMPLES))
        self.capped = MAX_DELAY_SAMPLES * self.ts_d < longest
        self.delays = np.linspace(0.0, min(longest, MAX_DELAY_SAMPLES * self.ts_d), 9)

    def _gain(self, **kw):
        from ..sampled import sampled_gain
        n_theta, n_load = SAMPLING_GRID
        return sampled_gain(*self.args, self.k_c, n_theta=n_theta, n_load=n_load, **kw)

    def against_ts(self):
        """(k_I / k_c, binding requirement) at each of ``sample_times``."""
        runs = [self._gain(sample_time=ts) for ts in self.sample_times]
        return np.array([r.k_i / self.k_c for r in runs]), [r.binding for r in runs]

    def against_delay(self):
        """k_I / k_c at each of ``delays``, sampled at ``ts_d``."""
        return np.array([self._gain(sample_time=self.ts_d, delay=td).k_i / self.k_c
                         for td in self.delays])

    def configured(self):
        """The configured sampled loop's gain, verified; None for a continuous controller."""
        if not self.controller.sampled:
            return None
        from ..sampled import loop_settings, sampled_gain
        return sampled_gain(*self.args, self.k_c, verify=True,
                            **loop_settings(self.controller))

    def study(self, against_ts, ratio_td, configured):
        """The ``SamplingStudy`` of the three pieces."""
        ratio_ts, bindings = against_ts
        off = np.flatnonzero(np.abs(ratio_ts - 1) > 0.01)
        matters = None
        if off.size:   # where |ratio - 1| reaches 1 %, interpolated in log Ts
            j, ts = off[0], self.sample_times
            matters = float(ts[0])
            if j > 0:
                d0, d1 = abs(ratio_ts[j - 1] - 1), abs(ratio_ts[j] - 1)
                frac = (0.01 - d0) / (d1 - d0)
                matters = float(np.exp(np.log(ts[j - 1]) + frac * np.log(ts[j] / ts[j - 1])))
        return SamplingStudy(self.k_c, self.sample_times, ratio_ts, bindings, matters,
                             self.ts_d, self.delays, ratio_td,
                             float(self.worst.delay_margin_s), self.capped, configured,
                             SAMPLING_GRID)


def certificate_study(model, params, domain, requirements, k_i, n_angles=REPORT_REGION_ANGLES,
                      proof=None):
    """The certificate at ``k_i`` and the certified step from rest at a few target angles.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        θ × load.
    requirements : Requirements
        The levels to prove.
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    n_angles : int
        Target angles across the domain for the region of attraction.
    proof : ProvenGain, optional
        The proof of ``k_i``: its certificate is the page's (none is computed).

    Returns
    -------
    CertificateStudy
    """
    cert = proof.certificate if proof is not None else _certificate(model, params, domain,
                                                                    requirements, k_i)
    return CertificateStudy(cert, [_region(model, params, k_i, theta) for theta in
                                   _region_angles(domain, n_angles)])


def _certificate(model, params, domain, requirements, k_i):
    from ..certify import certify, requirement_levels
    return certify(model, params, k_i, domain, requirement_levels(requirements),
                   max_boxes=REPORT_CERTIFICATE_BOXES, time_limit=math.inf)


def _region_angles(domain, n_angles):
    return np.linspace(domain.theta_lo, domain.theta_hi, n_angles)


def _region(model, params, k_i, theta):
    """The certified region of attraction at ``theta``, or ``Skipped`` with the reason."""
    from ..certify import region_of_attraction
    try:
        return region_of_attraction(model, params, k_i, theta, q_weights=(1.0, 1.0, 1.0),
                                    max_boxes=REPORT_REGION_BOXES, time_limit=math.inf)
    except ActuatorError as err:
        return Skipped(f"{np.rad2deg(theta):.4g} deg: {err}")


def _attempt(say, what, compute):
    """``compute()``, or ``Skipped`` with the reason when the inputs do not allow it."""
    try:
        return compute()
    except ActuatorError as err:
        say(f"{what}: not computed ({err})")
        return Skipped(str(err))


def compute_study(model, params, *, requirements=None, simulate=True, progress=None,
                  controller=None, workers=None):
    """Compute everything a report on ``params`` shows.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    requirements : Requirements, optional
        Default: those of ``params.tuning``.
    simulate : bool
        Simulate the paper's experiments at the safe gain.
    progress : callable, optional
        Called with a short text before each step that may take a while, and for each part
        that could not be computed.
    controller : Controller, optional
        The controller as it runs (default ``params.controller``): when sampled, the maps
        draw the sampled loop's limits and the simulations run it at its safe gain.
    workers : int, optional
        Processes: with 2, the parts that follow the tuned gain (maps, margins, simulations,
        regions of attraction, the sampled loop) and the paper's claims are shared with a
        forked second process, which starts on the parts while this one proves the gain
        (at the gain the proof tries first; where it ends at another, they are computed
        again); with 1 everything is computed here. Default 2 on Linux with two cores or
        more when this process runs no other thread, else 1. The study is the same either
        way.

    Returns
    -------
    Study
    """
    from . import PartBatch, default_workers  # the package's: where a caller may set it
    say = progress or (lambda text: None)
    workers = default_workers() if workers is None else workers
    controller = params.controller if controller is None else controller
    req = Requirements.from_params(params) if requirements is None else requirements
    domain = tuning_domain(params)
    rr = reachable_range(params)
    # the paper's claims need no tuned gain: they start first, beside the tuning
    paper = PartBatch([("paper", _paper_part(model, params, simulate))], say,
                      workers if simulate and params.pressure.gain_scale.bar is not None else 1)
    try:
        return _study(say, model, params, req, domain, rr, simulate, controller, workers, paper)
    finally:
        paper.close()  # after an error: the second process stopped


def _study(say, model, params, req, domain, rr, simulate, controller, workers, paper):
    """``compute_study`` from the tuning on, the paper's claims computed in ``paper``."""
    from ..certify import PROOF_STEP
    from . import PartBatch
    say("tuning the integral gain")
    tuned = _attempt(say, "tuning", lambda: _tuned(model, params, domain, req))
    say("static model, dimensioning and stiffness")
    chart_deg = rr.theta_max_deg if rr.limited_by == "biceps" else 145.0
    sweep = stiffness_sweep(params, np.deg2rad(np.linspace(
        max(1.0, 0.01 * rr.theta_max_deg), rr.theta_max_deg, 300)))
    plan = Skipped(_NO_GAIN) if isinstance(tuned, Skipped) else _attempt(
        say, "sampling", lambda: _SamplingPlan(model, params, domain, req, tuned, controller))

    def batch(proof, k_i):
        return PartBatch(_parts(model, params, domain, req, rr, sweep, plan, proof, k_i,
                                simulate, controller, tuned), say, workers)
    if isinstance(tuned, Skipped):
        proof, k_i, parts = Skipped(_NO_GAIN), None, None
    else:
        # on two processes the second one starts on the parts at the gain the proof tries
        # first, a step below the optimum, while this one proves it; they are computed
        # again, here, only where the proof ends at another gain
        guess = tuned.k_i * (1 - PROOF_STEP)
        parts = batch(None, guess) if workers > 1 else None
        say("proving the gain over the continuous domain")
        try:
            proof = _attempt(say, "the proof", lambda: _proof(model, params, domain, req,
                                                               tuned))
        except BaseException:  # the second process stopped (Ctrl-C, or an error)
            if parts is not None:
                parts.close()
            raise
        k_i = tuned.k_i if isinstance(proof, Skipped) else proof.k_i
        if parts is not None and (isinstance(proof, Skipped) or k_i != guess):
            parts.close()
            parts = None
    got = (batch(proof, k_i) if parts is None else parts).results()
    if not isinstance(tuned, Skipped):
        tuned = replace(tuned, verified=got["verification"])
    if k_i is None:
        certificate = Skipped(_NO_GAIN)
    else:
        cert = got["certificate"] if isinstance(proof, Skipped) else proof.certificate
        certificate = cert if isinstance(cert, Skipped) else CertificateStudy(
            cert, [got[f"region {j}"] for j in range(REPORT_REGION_ANGLES)])
    paper = paper.results()["paper"]
    sampling = _sampling(say, plan, got)
    friction = _hunting(say, model, params, domain, k_i, simulate)
    return Study(params, req, domain, rr, tuned, got["routh"], torque_family(params), chart_deg,
                 dimensioning_chart(params.biceps.contraction_max, chart_deg), sweep,
                 got["theta_k"], got["theta_inertia"], got["theta_payload"], got["loci"],
                 got["margins"], got["steps"], got["payloads"], got["hold"], paper,
                 certificate, sampling, proof, friction)


_NO_GAIN = "no k_I meets the requirements (see the summary page)"


#: The parts of the sampling study, in the order of ``_SamplingPlan.study``'s arguments
#: reversed (the configured loop's, the longest, first).
_SAMPLING_PIECES = ("sampling configured", "sampling delays", "sampling")


def _sampling(say, plan, got):
    """The sampling study from its pieces' parts, or ``Skipped`` with the first reason."""
    if not isinstance(plan, _SamplingPlan):
        return plan
    pieces = [got[name] for name in reversed(_SAMPLING_PIECES)]
    for piece in pieces:
        if isinstance(piece, Skipped):
            say(f"sampling: not computed ({piece.reason})")
            return piece
    return plan.study(*pieces)


def _paper_part(model, params, simulate):
    """The paper's claims against the model (a part: a function of the progress callback)."""
    if not simulate:
        return lambda say: Skipped("left out (simulate=False)")
    if params.pressure.gain_scale.bar is None:
        return lambda say: Skipped("left out: no pressure scale (pressure.p_max_bar) for the "
                                   "paper's gains in bar/(rad s)")

    def compare(say):
        say("the paper's claims against the model, at the paper's gains")
        return _attempt(say, "the paper against the model",
                        lambda: paper_comparison(model, params))
    return compare


def _tuned(model, params, domain, req):
    """``choose_integral_gain`` with the dense grid of its verification but not yet
    python-control's cross-check on the tightest points and the worst case, which is a part of
    the study (the ``verification``; in a fresh process it first imports python-control, about
    a second): the sampling plan and the proof need only the gain and the grid's slowest
    decay."""
    tuned = choose_integral_gain(model, params, domain, req, verify=False)
    grid = verify_gain(model, params, domain, req, tuned.k_i,
                       n_points=OptimiserSettings().verify_points, n_python_control=0)
    return replace(tuned, verified=grid)


def _verification(model, params, domain, req, tuned):
    """``verify_gain`` of the tuned gain as ``choose_integral_gain`` runs it."""
    settings = OptimiserSettings()
    return verify_gain(model, params, domain, req, tuned.k_i, n_points=settings.verify_points,
                       n_python_control=settings.cross_check_points,
                       extra=[(tuned.worst_theta, tuned.worst_y)])


def _parts(model, params, domain, req, rr, sweep, plan, proof, k_i, simulate, controller,
           tuned):
    """(name, compute) of the parts that follow the tuned gain, roughly the longest first
    (the second process starts at the front); each compute is a function of the progress
    callback and returns its part or ``Skipped``."""
    def ready(part):
        return lambda say: part
    if k_i is None:
        none = Skipped(_NO_GAIN)
        sims = ("steps", "payloads", "hold")
        return ([(name, ready(none if simulate else Skipped("left out (simulate=False)")))
                 for name in sims]
                + [("margins", ready(none))]
                + [("routh", ready(Skipped("no safe gain to compare with")))]
                + _map_parts(model, params, rr, req, sweep, k_i, controller)
                + [("loci", _loci_part(model, params, domain, k_i))])

    def region(j, theta):
        def compute(say):
            if j == 0:
                say("certifying the gain over the continuous domain, and regions of attraction")
            return _region(model, params, k_i, theta)
        return compute

    parts = _simulation_parts(model, params, k_i, simulate, controller)
    parts += [(f"region {j}", region(j, theta))
              for j, theta in enumerate(_region_angles(domain, REPORT_REGION_ANGLES))]
    if isinstance(proof, Skipped):
        parts += [("certificate", lambda say: _attempt(say, "the certificate", lambda: (
            _certificate(model, params, domain, req, k_i))))]
    if isinstance(plan, _SamplingPlan):
        parts += _sampling_parts(plan)
    parts += _map_parts(model, params, rr, req, sweep, k_i, controller)
    def verification(say):
        say("verifying the gain with python-control")
        return _verification(model, params, domain, req, tuned)
    parts += [("verification", verification)]
    parts += [("routh", lambda say: _attempt(say, "Routh-only gain", lambda: (
        choose_integral_gain(model, params, domain, Requirements(1.0, 0.0), verify=False)))),
              ("margins", lambda say: margin_sweep(model, params, np.linspace(
                  domain.theta_lo, domain.theta_hi, 121), k_i, inertia=domain.y_hi)),
              ("loci", _loci_part(model, params, domain, k_i))]
    return parts


def _sampling_parts(plan):
    """The sampling study's three pieces (``_SamplingPlan``) as parts, each ``Skipped`` with
    the reason when the loop does not allow it (said once, by ``_sampling``)."""
    def piece(name, compute):
        def part(say):
            if name == _SAMPLING_PIECES[0]:
                say("the safe gain against the sample time and the delay")
            try:
                return compute()
            except ActuatorError as err:
                return Skipped(str(err))
        return name, part
    return [piece(name, compute) for name, compute in zip(
        _SAMPLING_PIECES, (plan.configured, plan.against_delay, plan.against_ts))]


def _loci_part(model, params, domain, k_i):
    def loci(say):
        say("root loci and margins")
        return root_locus_sweep(model, params, np.linspace(domain.theta_lo, domain.theta_hi,
                                                           7), k_i=k_i)
    return loci


def _hunting(say, model, params, domain, k_i, simulate):
    """The hunting map of the report's friction page (``REPORT_HUNTING``)."""
    if not params.dry_friction:
        return Skipped("left out: no dry friction")
    if not simulate:
        return Skipped("left out (simulate=False)")
    if k_i is None:
        return Skipped(_NO_GAIN)
    if params.controller.sampled:
        return Skipped("hunting is analysed for the continuous controller only")
    from ..hunting import hunting_map
    factors, n = REPORT_HUNTING
    lo, hi = math.degrees(domain.theta_lo), math.degrees(domain.theta_hi)
    thetas = [round(lo + f * (hi - lo), 1) for f in np.linspace(0.2, 0.9, n)]
    say("whether the joint hunts: the stick-slip return map at three gains and angles")
    return _attempt(say, "hunting", lambda: hunting_map(
        model, params, [k_i * f for f in factors], thetas, tuned_k_i=k_i,
        step_deg=min(10.0, 0.9 * min(thetas)), workers=min(2, os.cpu_count() or 1)))


def _proof(model, params, domain, requirements, tuned):
    """``proven_gain`` a step below the sampled optimum, with the report's box budget."""
    from ..certify import proven_gain, requirement_levels
    return proven_gain(model, params, tuned.k_i, domain, requirement_levels(requirements),
                       k_floor=tuned.k_range[0], max_boxes=REPORT_CERTIFICATE_BOXES,
                       time_limit=math.inf)


def _map_parts(model, params, rr, req, sweep, k_i, controller):
    th = np.deg2rad(np.linspace(min(5.0, rr.theta_max_deg / 2), rr.theta_max_deg, 121))
    k_top = float(np.nanmax(np.where(sweep.k_lim_gravity > 0, sweep.k_lim_gravity, np.nan)))
    k_bottom = k_top * 3e-7 if k_i is None else min(k_top * 3e-7, k_i / 10)

    def theta_k(say):
        say("stability maps")
        return _attempt(say, "theta-k map", lambda: theta_k_map(
            model, params, th, np.geomspace(k_bottom, 3 * k_top, 160), k_mark=k_i,
            controller=controller))
    i_link = params.dynamics.inertia
    i_max = max(params.inertia_max()[0], 1.0001 * i_link)
    parts = [("theta_k", theta_k),
             ("theta_inertia", lambda say: _attempt(say, "theta-inertia map", lambda: (
                 theta_inertia_map(model, params, th, np.linspace(i_link, i_max, 80),
                                   gain_margin=req.gain_margin,
                                   phase_margin_deg=req.phase_margin_deg,
                                   controller=controller))))]
    if params.payload.mass_max > 0:
        parts += [("theta_payload", lambda say: _attempt(say, "theta-payload map", lambda: (
            theta_payload_map(model, params, th, np.linspace(0, params.payload.mass_max, 60),
                              gain_margin=req.gain_margin,
                              phase_margin_deg=req.phase_margin_deg, controller=controller))))]
    else:
        parts += [("theta_payload", lambda say: Skipped("payload.mass_max is 0: no payload "
                                                        "study"))]
    return parts


def _simulation_parts(model, params, k_i, simulate, controller):
    """The paper's experiments simulated at ``k_i``: steps, payloads and tracking, as parts."""
    names = ("steps", "payloads", "hold")
    if not simulate:
        return [(name, lambda say: Skipped("left out (simulate=False)")) for name in names]
    settings = {"output_points": REPORT_OUTPUT_POINTS}
    if controller is not None and controller.sampled:
        from ..simulate import SimulationSettings
        settings["settings"] = SimulationSettings.for_controller(controller)
        start = f"simulating the paper's experiments, sampled at {controller.describe()}"
    else:
        start = "simulating the paper's experiments"

    def steps(say):
        say(start)
        return _attempt(say, "simulated steps", lambda: run_scenario(model, params, "steps",
                                                                      k_i, **settings))
    parts = [("steps", steps),
             ("hold", lambda say: _attempt(say, "simulated tracking", lambda: run_scenario(
                 model, params, "hold", k_i, **settings)))]
    if params.payload.mass_max > 0:
        parts += [("payloads", lambda say: _attempt(say, "simulated payloads", lambda: (
            run_scenario(model, params, "payload", k_i,
                         payloads=np.linspace(0, params.payload.mass_max, 5), **settings))))]
    else:
        parts += [("payloads", lambda say: Skipped("payload.mass_max is 0: no payload runs"))]
    return parts
