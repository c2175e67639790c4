"""``kitune tune``: the k_I safe over the joint range and the load range, with margins."""

from ...symbolic import OptionError
from ...symbolic.errors import check_count, check_range
from ...symbolic.model import build_actuator_model
from ...symbolic.results import GainScale, format_gain, gain_dict
from ..options import add_requirements, add_sampling, check_sample_time, controller_from, \
    requirements_from
from ..tables import format_table

__all__ = ["LOOP", "NAME", "HELP", "tune_text", "robust_text", "robust_run"]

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
    sub.add_argument("--certify", action="store_true",
                     help="then the largest gain whose requirements are proven over the "
                     "continuous box (kitune certify), by bisection from the tuned one")


def run(args, params):
    """The tuned gain, where it binds, and its verification."""
    from ...tuning.design import choose_integral_gain
    model, req = build_actuator_model(), requirements_from(args, params)
    controller = controller_from(args, params)
    if args.delay_margin_min is not None:
        if not controller.sampled:
            raise OptionError("--delay-margin-min is a requirement of the sampled loop: give "
                              "--sample-time TS too (or controller.sample_time in the config)")
        check_range("--delay-margin-min", args.delay_margin_min, 0.0, None, "s")
    if args.uncertain_samples is not None:
        if not args.uncertain:
            raise OptionError("--uncertain-samples is used with --uncertain only; leave it out")
        check_count("--uncertain-samples", args.uncertain_samples, lo=0, hi=10_000)
    if args.uncertain:
        from ...tuning.design import parse_uncertain
        box = parse_uncertain(args.uncertain, params)
        data, text = robust_run(model, params, box, args, req)
        k_i, k_floor = data["k_i"], data["tuning_at_binding"]["k_range"][0]
    else:
        box = None
        res = choose_integral_gain(model, params, _domain_of(args)(params), req,
                                   objective=args.objective)
        data, text = res.to_dict(), tune_text(res, params.name)
        k_i, k_floor = res.k_i, res.k_range[0]
    if controller.sampled:  # the answer is the gain of the loop as it runs
        sampled, more = _sampled(model, params, args, controller, req, k_i)
        scale = params.pressure.gain_scale
        data = {**gain_dict(sampled["k_i"], scale), "binding": sampled["binding"],
                "sampled": sampled, "k_i_continuous": k_i, "continuous": data}
        text = (f"{format_gain(sampled['k_i'], scale, 6)}   (the sampled loop, {params.name}; "
                f"{format_gain(k_i, scale, 6)} for the continuous loop, below)\n{more}\n\n"
                f"the continuous loop{' over the box' if args.uncertain else ''}:\n{text}")
    if args.certify:
        data["certified"], more = _certified(model, params, args, req, box, k_i, k_floor)
        text += "\n" + more
    return data, text


def _sampled(model, params, args, controller, req, k_i):
    """``--sample-time``: the largest gain meeting GM and PM on the sampled loop."""
    from ...tuning.analysis import operating_loop
    from ...tuning.sampled import loop_settings, sampled_gain, slowest_time_constant
    domain = _domain_of(args)(params)
    ends = [operating_loop(model, params, t, k_i, **({"inertia": domain.y_hi}
                                                      if domain.kind == "inertia" else
                                                      {"payload_mass": domain.y_hi}))
            for t in (domain.theta_lo, domain.theta_hi)]
    check_sample_time(args, controller, slowest_time_constant(ends))
    dm = args.delay_margin_min or 0.0
    got = sampled_gain(model, params, domain, req, k_i, delay_margin_min=dm,
                       **loop_settings(controller))
    scale = params.pressure.gain_scale
    text = (f"sampled at {controller.describe()}: {format_gain(got.k_i, scale, 6)} "
            f"({got.k_i / k_i:.4g} x the continuous loop's), "
            f"{got.binding.replace('_', ' ')} binding at theta = "
            f"{got.worst_theta_deg:.4g} deg; on the {got.grid_points}-point grid: min GM "
            f"{got.min_gain_margin:.4g}, min PM {got.min_phase_margin_deg:.4g} deg, min delay "
            f"margin {got.min_delay_margin_s:.4g} s"
            + (f" (required {dm:g} s)" if dm else "") + ", stable "
            f"{'yes' if got.stable else 'NO'}, all met {'yes' if got.all_met else 'NO'} ("
            f"{'GM, PM and delay margin' if dm else 'GM and PM'} only: damping and decay are "
            f"not applied to the sampled loop)\n"
            f"the continuous loop's gain {format_gain(k_i, scale, 6)} sampled: min GM "
            f"{got.continuous_min_gain_margin:.4g}, largest spectral radius "
            f"{got.continuous_max_spectral_radius:.4g} ("
            + ("UNSTABLE on the rig: use the sampled gain" if got.continuous_max_spectral_radius
               >= 1 else "stable" if got.continuous_min_gain_margin >= req.gain_margin else
               "stable, but below the required GM") + ")")
    return got.to_dict(), text


def _certified(model, params, args, req, box, k_i, k_floor):
    """``--certify``: the largest certified gain below the tuned one, as JSON and text."""
    from ...tuning.certify import certified_gain, requirement_levels
    from .certify import certificate_text
    got = certified_gain(model, params, k_i, _domain_of(args)(params), requirement_levels(req),
                         uncertain=box, k_floor=k_floor)
    scale = params.pressure.gain_scale
    text = (f"certified: {format_gain(got.k_i, scale, 6)}, {got.below_percent:.3g} % below the "
            f"tuned {format_gain(got.k_i_tuned, scale, 6)} ({got.steps} certificates, "
            f"bisection to 1e-4)\n" + certificate_text(got.certificate, params.name))
    return {**got.certificate.to_dict(), "k_i_tuned": got.k_i_tuned,
            "below_percent": got.below_percent, "steps": got.steps}, text


def _domain_of(args):
    from ...tuning.design import tuning_domain
    return lambda p: tuning_domain(p, theta_range_deg=args.theta_range_deg,
                                   inertia_max=args.inertia_max, payload_max=args.payload_max)


def robust_run(model, params, box, args, req):
    """The gain over a parameter box, as ``kitune tune --uncertain`` prints it.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The nominal actuator.
    box : UncertainBox
        The uncertain parameters.
    args : argparse.Namespace
        The domain options and ``--objective``.
    req : Requirements
        What the gain must meet.

    Returns
    -------
    data, text
        The JSON object and the text: the robust gain, then the binding sample's tuning.
    """
    from ...tuning.design import robust_gain
    n = 16 if getattr(args, "uncertain_samples", None) is None else args.uncertain_samples
    res = robust_gain(model, params, box, _domain_of(args), req, objective=args.objective,
                      n_latin=n)
    return res.to_dict(), (robust_text(res) + "\nat the binding sample:\n"
                           + tune_text(res.worst, params.name))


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
