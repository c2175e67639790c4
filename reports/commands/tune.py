"""``kitune tune``: the k_I safe over the joint range and the load range, with margins."""

import math

from ...symbolic import OptionError
from ...symbolic.errors import check_count, check_range
from ...symbolic.model import build_actuator_model
from ...symbolic.results import GainScale, format_gain, gain_dict
from ..options import add_requirements, add_sampling, controller_from, requirements_from
from ..tables import REQUIREMENT_NAMES, format_table

__all__ = ["LOOP", "NAME", "HELP", "loop_tuning_text", "proof_text", "tune_text",
           "robust_text", "sampled_text", "box_text", "hunting_text"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "tune"
HELP = "the k_I safe over the joint range and load range, with margins"


def add_arguments(sub):
    """The domain, the requirements and ``--objective``."""
    from ...tuning.design import OBJECTIVES
    sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                     help="joint range [deg] (default tuning.theta_min_deg, "
                     "tuning.theta_max_deg)")
    sub.add_argument("--inertia-max", type=float, metavar="I",
                     help="largest inertia [kg m^2] (default tuning.inertia_max)")
    sub.add_argument("--payload-max", type=float, metavar="M",
                     help="tune over tip payloads 0..M kg at payload.distance instead")
    add_requirements(sub, extended=True)
    sub.add_argument("--objective", choices=OBJECTIVES, default=OBJECTIVES[0],
                     help="largest safe gain (default) or fastest worst-case decay")
    sub.add_argument("--uncertain", action="append", default=[], metavar="KEY=LO:HI",
                     help="tune over this parameter's interval too, e.g. "
                     "dynamics.viscous=0.4:0.6 (TOML name and unit; repeatable)")
    sub.add_argument("--uncertain-samples", type=int, metavar="N",
                     help="with --uncertain: Latin-hypercube samples inside the box besides its "
                     "corners and centre (default 16)")
    add_sampling(sub)
    sub.add_argument("--delay-margin-min", type=float, metavar="S",
                     help="with --sample-time: the sampled loop's delay margin must be at "
                     "least S [s] everywhere")
    hunting = sub.add_mutually_exclusive_group()
    hunting.add_argument("--no-hunting", action="store_true",
                         help="with dry friction: lower the gain until the joint hunts at none "
                         "of five target angles across the range (the exact return map of "
                         "kitune hunt)")
    hunting.add_argument("--max-hunting-deg", type=float, metavar="A",
                         help="with dry friction: as --no-hunting, allowing hunting up to A "
                         "deg in amplitude")
    proof = sub.add_mutually_exclusive_group()
    proof.add_argument("--no-certify", dest="certify", action="store_false", default=None,
                       help="skip the proof: the gain is the sampled optimum, verified on "
                       "samples, not proven")
    proof.add_argument("--certify", dest="certify", action="store_true",
                       help="require the proof (the default when python-flint is installed): "
                       "an error instead of a gain verified on samples when it is missing or "
                       "no gain is proven")


def run(args, params):
    """The gain for the loop as configured, where it binds, and its verification."""
    from ...tuning.design import parse_uncertain, tune_loop
    controller = controller_from(args, params)
    if args.delay_margin_min is not None and not controller.sampled:
        raise OptionError("--delay-margin-min is a requirement of the sampled loop: give "
                          "--sample-time TS too (or controller.sample_time in the config)")
    if args.uncertain_samples is not None:
        if not args.uncertain:
            raise OptionError("--uncertain-samples is used with --uncertain only; leave it out")
        check_count("--uncertain-samples", args.uncertain_samples, lo=0, hi=10_000)
    box = parse_uncertain(args.uncertain, params) if args.uncertain else None
    hunting = args.no_hunting or args.max_hunting_deg is not None
    if hunting:
        _check_hunting(args, params, controller)
    model = build_actuator_model()
    res = tune_loop(model, params, _domain_of(args),
                    requirements_from(args, params), objective=args.objective,
                    controller=controller, uncertain=box,
                    n_latin=16 if args.uncertain_samples is None else args.uncertain_samples,
                    delay_margin_min=args.delay_margin_min or 0.0, certify=args.certify)
    data, text = res.to_dict(), loop_tuning_text(res, params.name)
    if hunting:
        free = _hunting_free(args, model, params, res)
        data = {**data, **gain_dict(free.k_i, res.gain_scale), "hunting": free.to_dict()}
        check = None
        if free.limited:
            from ...tuning.design import verify_gain
            data["k_i_before_hunting"] = res.k_i
            check = verify_gain(model, params, _domain_of(args)(params),
                                requirements_from(args, params), free.k_i)
            data["hunting"]["verification"] = check.to_dict()
        text = hunting_text(free, res, check) + "\n" + text
    return data, text


def _check_hunting(args, params, controller):
    if not params.dry_friction:
        raise OptionError("--no-hunting and --max-hunting-deg need dry friction in the joint: "
                          "set dynamics.coulomb (with dynamics.stiction and "
                          "dynamics.stribeck_speed) or a muscle's dry_friction")
    if controller.sampled:
        raise OptionError("--no-hunting and --max-hunting-deg analyse the continuous controller "
                          "(the sampled loop with dry friction is not built yet): leave out "
                          "--sample-time and controller.sample_time")
    if args.uncertain:
        raise OptionError("--no-hunting and --max-hunting-deg check the joint as configured, "
                          "not a parameter box: leave out --uncertain")
    if args.max_hunting_deg is not None:
        check_range("--max-hunting-deg", args.max_hunting_deg, 0.0, 90.0, "deg", lo_open=True)


def _hunting_free(args, model, params, res):
    """The largest gain up to the tuned one that does not hunt at five angles of the range."""
    import os
    from ...tuning.hunting import hunting_free_gain
    domain = _domain_of(args)(params)
    lo, hi = math.degrees(domain.theta_lo), math.degrees(domain.theta_hi)
    thetas = [round(lo + f * (hi - lo), 1) for f in (0.1, 0.3, 0.5, 0.7, 0.9)]
    return hunting_free_gain(model, params, res.k_i, thetas,
                             max_amplitude_deg=args.max_hunting_deg or 0.0,
                             k_floor=res.continuous.k_range[0],
                             step_deg=min(10.0, 0.9 * min(thetas)),
                             workers=min(2, os.cpu_count() or 1))


def hunting_text(free, res, check=None):
    """The lines of ``tune --no-hunting``: the gain, and what hunting did to it.

    Parameters
    ----------
    free : HuntingFreeGain
        From ``tuning.hunting.hunting_free_gain``.
    res : LoopTuning
        The tuning it started from.
    check : Verification, optional
        The requirements re-checked at the lowered gain.

    Returns
    -------
    str
    """
    scale = res.gain_scale
    allowed = (f"hunts no wider than {free.max_amplitude_deg:g} deg" if free.max_amplitude_deg
               else "does not hunt")
    angles = ", ".join(f"{t:g}" for t in free.at_gain.theta_d_deg)
    if not free.limited:
        return (f"{format_gain(free.k_i, scale, 6)}: the joint {allowed} at {angles} deg "
                f"(the exact stick-slip return map), so hunting does not lower the gain")
    worst = max(free.at_top.points, key=lambda p: p.amplitude_deg or 0.0)
    return (f"{format_gain(free.k_i, scale, 6)}   (lowered from {format_gain(free.k_top, scale, 6)}"
            f" so that the joint {allowed} at {angles} deg; at "
            f"{format_gain(free.k_top, scale, 4)} it hunts at {worst.theta_d_deg:g} deg with "
            f"{worst.amplitude_deg:.3g} deg, period {worst.period_s:.3g} s)\n"
            f"note: the gain is the largest of {len(free.gains_tried)} tried (steps of x0.7 "
            f"down, then 4 bisections in log k); hunting need not be monotone in k_I. The proof "
            f"below is at {format_gain(free.k_top, scale, 4)}; at the lowered gain the gain "
            f"margin is {free.k_top / free.k_i:.4g} times larger (GM = k_lim/k_I), and every "
            f"requirement is re-checked on {check.grid_points} points: min GM "
            f"{check.min_gain_margin:.4g}, min PM {check.min_phase_margin_deg:.4g} deg, all met "
            f"{'yes' if check.all_met else 'NO'} (verified on samples, not proven)")


def loop_tuning_text(res, name):
    """The text of ``kitune tune`` from a LoopTuning: the configured loop's gain first, then
    its proof (or why there is none).

    Parameters
    ----------
    res : LoopTuning
        The result.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    cont = res.continuous
    text = (robust_text(cont) + "\nat the binding sample:\n" + tune_text(cont.worst, name)
            if hasattr(cont, "box") else tune_text(cont, name))
    scale = res.gain_scale
    if res.sampled is not None:
        text = (f"{format_gain(res.k_i, scale, 6)}   (the sampled loop, {name}; "
                f"{format_gain(cont.k_i, scale, 6)} for the continuous loop, below)\n"
                f"{sampled_text(res.sampled, res.controller, cont.k_i, scale)}\n"
                + (box_text(res.sampled_box, cont.box) if res.sampled_box else "")
                + proof_text(res, name) + "\n"
                f"the continuous loop{' over the box' if hasattr(cont, 'box') else ''}:\n"
                f"{text}")
    elif res.proof is not None:
        text = (f"{format_gain(res.k_i, scale, 6)}   (proven, {name}; "
                f"{res.proof.below_percent:.2g} % below the sampled optimum "
                f"{format_gain(cont.k_i, scale, 6)}, whose tuning follows)\n"
                f"{proof_text(res, name)}\n"
                f"the sampled optimum{' over the box' if hasattr(cont, 'box') else ''}:\n"
                f"{text}")
    else:
        text += "\n" + proof_text(res, name)
    return text


def _dense_text(v):
    """The dense verification of a sampled gain, one line."""
    return (f"verified on {v.grid_points} points (the CasADi closed form, vectorised): min GM "
            f"{v.min_gain_margin:.4g}, min PM {v.min_phase_margin_deg:.4g} deg, min delay "
            f"margin {v.min_delay_margin_s:.4g} s, largest spectral radius "
            f"{v.max_spectral_radius:.4g}, all met {'yes' if v.all_met else 'NO'}; the "
            f"{v.cross_checked} tightest recomputed by scipy's matrix exponential and "
            f"root-finding: GM within {v.max_gain_margin_difference:.1g} relative, PM within "
            f"{v.max_phase_margin_difference_deg:.1g} deg\n")


def proof_text(res, name):
    """What the proof of a LoopTuning proves, with its certificate; or why there is none.

    Parameters
    ----------
    res : LoopTuning
        The result.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    from .certify import certificate_text
    proof = res.proof
    if proof is None:
        return f"note: {res.proof_note}"
    cert = proof.certificate
    levels = ", ".join(f"{REQUIREMENT_NAMES[r.name]} >= {r.level:g}"
                       + ("" if r.unit == "-" else f" {r.unit}") for r in cert.requirements)
    if res.sampled is not None:
        head = (f"{'proven' if cert.certified else 'NOT proven'} at the sampled gain: the "
                f"continuous loop's {levels}; the sampled loop's GM and PM are verified on "
                f"{(res.sampled.verified or res.sampled).grid_points} points, not proven")
    else:
        head = (f"proven: {levels} everywhere in the continuous domain at "
                f"{format_gain(proof.k_i, res.gain_scale, 6)}, {proof.below_percent:.3g} % "
                f"below the sampled optimum (a fixed step of {100 * proof.step:g} %"
                + ("" if proof.how == "step" else
                   ", then the gain the first certificate's counterexample allows"
                   if proof.how == "bound" else ", then larger steps")
                + f"; {proof.certificates} certificate{'s' * (proof.certificates > 1)})")
    return head + "\n" + certificate_text(cert, name)


def box_text(samples, box):
    """The sampled loop over a parameter box: how many samples, which binds, all met.

    Parameters
    ----------
    samples : list of dict
        ``LoopTuning.sampled_box``.
    box : UncertainBox
        The box.

    Returns
    -------
    str
    """
    from ...symbolic.errors import format_value
    j = min(range(len(samples)), key=lambda i: samples[i]["k_i"])
    where = ", ".join(f"{k} = {format_value(samples[j][k])}" for k in box.ranges)
    met = all(s["all_met"] for s in samples)
    return (f"over the box: the smallest of the {len(samples)} samples' sampled gains, binding "
            f"at {where}; every sample's sampled loop meets GM and PM at it: "
            f"{'yes' if met else 'NO'} (smallest GM "
            f"{min(s['min_gain_margin'] for s in samples):.4g}, smallest PM "
            f"{min(s['min_phase_margin_deg'] for s in samples):.4g} deg)\n")


def sampled_text(got, controller, k_i, scale):
    """The sampled loop's tuning against the continuous gain.

    Parameters
    ----------
    got : SampledTuning
        The sampled loop's gain.
    controller : Controller
        The controller it is for.
    k_i : float
        The continuous loop's gain [1/(rad s), or bar/(rad s) in co-contraction].
    scale : GainScale or None
        The gain's unit and pressure scale.

    Returns
    -------
    str
    """
    dm, gm = got.required["delay_margin_min_s"], got.required["gain_margin"]
    return (f"sampled at {controller.describe()}: {format_gain(got.k_i, scale, 6)} "
            f"({got.k_i / k_i:.4g} x the continuous loop's), "
            f"{got.binding.replace('_', ' ')} binding at theta = "
            f"{got.worst_theta_deg:.4g} deg; on the {got.grid_points}-point grid: min GM "
            f"{got.min_gain_margin:.4g}, min PM {got.min_phase_margin_deg:.4g} deg, min delay "
            f"margin {got.min_delay_margin_s:.4g} s"
            + (f" (required {dm:g} s)" if dm else "") + ", stable "
            f"{'yes' if got.stable else 'NO'}, all met {'yes' if got.all_met else 'NO'} ("
            f"{'GM, PM and delay margin' if dm else 'GM and PM'} only: damping and decay are "
            f"not applied to the sampled loop)\n"
            + (_dense_text(got.verified) if got.verified is not None else "")
            + f"the continuous loop's gain {format_gain(k_i, scale, 6)} sampled: min GM "
            f"{got.continuous_min_gain_margin:.4g}, largest spectral radius "
            f"{got.continuous_max_spectral_radius:.4g} ("
            + ("UNSTABLE on the rig: use the sampled gain" if got.continuous_max_spectral_radius
               >= 1 else "stable" if got.continuous_min_gain_margin >= gm else
               "stable, but below the required GM") + ")")


def _domain_of(args):
    from ...tuning.design import tuning_domain
    return lambda p: tuning_domain(p, theta_range_deg=args.theta_range_deg,
                                   inertia_max=args.inertia_max, payload_max=args.payload_max)


def robust_text(res):
    """A few lines for ``kitune tune --uncertain`` (and ``fit --tune``) from a RobustTuning.

    Parameters
    ----------
    res : RobustTuning
        The result.

    Returns
    -------
    str
    """
    from ...symbolic.errors import format_value
    box = ", ".join(f"{k} in [{format_value(lo)}, {format_value(hi)}]"
                    for k, (lo, hi) in res.box.ranges.items())
    where = ", ".join(f"{k} = {format_value(v)}" for k, v in res.binding.items()
                      if k in res.box.ranges)
    return (f"robust over {box}: {format_gain(res.k_i, res.gain_scale, 6)}, the smallest of "
            f"{len(res.samples)} samples (corners, centre, Latin hypercube), binding at "
            f"{where}; every sample meets every requirement at it: "
            f"{'yes' if res.all_met else 'NO'}")


def tune_text(res, name):
    """The human-readable form of a TuningResult.

    Parameters
    ----------
    res : TuningResult
        The result.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    unit = (res.gain_scale or GainScale()).unit
    lines = [f"{format_gain(res.k_i, res.gain_scale, 6)}   ({res.objective}, {name})"]
    req, dom = res.requirements, res.domain
    load = (f"I in [{dom.y_lo:.4g}, {dom.y_hi:.4g}] kg m^2" if dom.kind == "inertia" else
            f"tip payload in [0, {dom.y_hi:.4g}] kg")
    d = dom.to_dict()
    lines.append(f"safe for theta in [{d['theta_min_deg']:.4g}, {d['theta_max_deg']:.4g}] deg "
                 f"and {load}; requirements GM >= {req.gain_margin:g} "
                 f"({req.to_dict()['gain_margin_db']:.3g} dB), PM >= {req.phase_margin_deg:g} "
                 f"deg, damping >= {req.damping_min:g}, decay >= {req.decay_rate_min:g} 1/s")
    lines.append(f"admissible gains everywhere: [{res.k_range[0]:.4g}, {res.k_range[1]:.4g}] "
                 f"{unit}; binding: {res.binding}")
    m = res.margins_at_worst
    where = "worst case" if res.binding != "none" else "slowest decay"
    rows = [[where, "theta", f"{res.worst_theta_deg:.4g}", "deg"],
            ["", "inertia (total)", f"{res.worst_inertia:.4g}", "kg m^2"]]
    if dom.kind == "payload":
        rows.append(["", "payload", f"{res.worst_y:.4g}", "kg"])
    rows += [["margins there", "gain margin", f"{m.gain_margin + 0.0:.4g}", "-"],
             ["", "phase margin", f"{m.phase_margin_deg + 0.0:.4g}", "deg"],
             ["", "delay margin", f"{m.delay_margin_s + 0.0:.4g}", "s"],
             ["", "least damping", f"{m.damping_min + 0.0:.4g}", "-"],
             ["", "decay rate", f"{m.decay_rate + 0.0:.4g}", "1/s"],
             ["", "settling time there", f"{m.settling_time_s:.4g}", "s (4/decay)"]]
    v = res.verified
    if v is not None:
        rows += [[f"verified ({v.grid_points} points,", "min gain margin",
                  f"{v.min_gain_margin:.4g}", "-"],
                 [f"{v.python_control_points} with python-control)", "min phase margin",
                  f"{v.min_phase_margin_deg:.4g}", "deg"],
                 ["", "min damping", f"{v.min_damping:.4g}", "-"],
                 ["", "min decay rate", f"{v.min_decay_rate:.4g}", "1/s"],
                 ["", "settling time, slowest point", f"{v.slowest_settling_time_s:.4g}",
                  "s (4/decay)"],
                 ["", "all requirements met", "yes" if v.all_met else "NO", ""],
                 ["closed form vs", "largest GM difference",
                  f"{v.max_gain_margin_difference:.2g}", "relative"],
                 ["python-control", "largest PM difference",
                  f"{v.max_phase_margin_difference_deg:.2g}", "deg"]]
    lines.append(format_table(["", "quantity", "value", "unit"], rows,
                              align=["<", "<", ">", "<"]))
    if not res.converged:
        lines.append("note: a local refinement did not converge; the grid value was kept")
    lines += [f"note: {n}" for n in res.domain.notes]
    return "\n".join(lines)
