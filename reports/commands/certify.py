"""``kitune certify``: requirements proven over the continuous box, or a region of attraction."""

import math

from ...symbolic import InfeasibleError, OptionError
from ...symbolic.errors import check_count, check_range, format_value
from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ..export import FIGURE_SUFFIXES, check_output_path, write_figure, write_json
from ..options import add_gain, add_requirements, gain_from, gain_or_tuned, requirements_from
from ..tables import REQUIREMENT_NAMES, format_table

__all__ = ["LOOP", "NAME", "HELP", "certificate_text", "region_text", "add_budget", "budget_from"]

LOOP = "continuous"  # its certificates are of the continuous loop
NAME = "certify"
HELP = "prove the requirements over the whole joint and load range (or a region of attraction)"
_REGION_ONLY = ("--theta-d-deg", "--q-weights", "--inertia", "--payload")


def add_budget(sub):
    """``--tolerance``, ``--max-boxes`` and ``--time-limit`` of the branch and bound.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """
    sub.add_argument("--tolerance", type=float, metavar="T",
                     help="refine each proven bound until it is within this fraction of the "
                     "sampled minimum (e.g. 0.001); by default a requirement stops as soon as "
                     "it is proven or disproven")
    sub.add_argument("--max-boxes", type=int, metavar="N",
                     help="boxes per requirement at most (default 20000; with --region, per "
                     "Q weighting, default 8000)")
    sub.add_argument("--time-limit", type=float, default=60.0, metavar="S",
                     help="seconds per requirement at most (default 60)")


def budget_from(args, max_boxes=20_000):
    """The checked budget options as ``certify`` keywords.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (those of ``add_budget``).
    max_boxes : int
        The default of ``--max-boxes``.

    Returns
    -------
    dict
        ``tolerance``, ``tight`` (refine to it: ``--tolerance`` was given), ``max_boxes``,
        ``time_limit``.
    """
    if args.tolerance is not None:
        check_range("--tolerance", args.tolerance, 0.0, 0.5, "", lo_open=True)
    boxes = max_boxes if args.max_boxes is None else args.max_boxes
    return {"tolerance": 1e-3 if args.tolerance is None else args.tolerance,
            "tight": args.tolerance is not None,
            "max_boxes": check_count("--max-boxes", boxes, 10, 10_000_000),
            "time_limit": check_range("--time-limit", args.time_limit, 0.0, 86_400.0, "s",
                                      lo_open=True)}


def add_arguments(sub):
    """The gain, the box, the requirements, the budget; ``--region`` and its options."""
    add_gain(sub, what="integral gain (default: what kitune tune gives)")
    sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                     help="joint range [deg] (default tuning.theta_min_deg, "
                     "tuning.theta_max_deg)")
    sub.add_argument("--inertia-max", type=float, metavar="I",
                     help="largest inertia [kg m^2] (default tuning.inertia_max)")
    sub.add_argument("--payload-max", type=float, metavar="M",
                     help="certify over tip payloads 0..M kg at payload.distance instead")
    sub.add_argument("--uncertain", action="append", default=[], metavar="KEY=LO:HI",
                     help="certify over this parameter's interval too, e.g. "
                     "dynamics.viscous=0.4:0.6 (TOML name and unit; repeatable)")
    add_requirements(sub, extended=True)
    add_budget(sub)
    sub.add_argument("--region", action="store_true",
                     help="a Lyapunov region of attraction around --theta-d-deg instead")
    sub.add_argument("--theta-d-deg", type=float, metavar="T",
                     help="the target angle of --region [deg]")
    sub.add_argument("--q-weights", type=float, nargs=3, metavar=("WT", "WW", "WU"),
                     help="--region: weights of Q on theta, omega, u (default: try a few and "
                     "keep the largest certified step)")
    sub.add_argument("--inertia", type=float, metavar="I",
                     help="--region: link inertia instead of dynamics.inertia [kg m^2]")
    sub.add_argument("--payload", type=float, metavar="M",
                     help="--region: tip payload at payload.distance [kg]")
    sub.add_argument("--out", metavar="FILE",
                     help="write the result as .json, or with --region its figure "
                     "(.png .pdf .svg)")


def run(args, params):
    """The certificate (or the region), printed, and written to ``--out``."""
    if args.region:
        return _region(args, params)
    _refuse(args, _REGION_ONLY, "only with --region")
    from ...tuning.certify import certify, requirement_levels
    from ...tuning.design import tuning_domain
    from ...tuning.design import parse_uncertain
    out = None if args.out is None else check_output_path(args.out, (".json",))
    budget = budget_from(args)
    model = build_actuator_model()
    box = parse_uncertain(args.uncertain, params) if args.uncertain else None

    def domain_of(p):
        return tuning_domain(p, theta_range_deg=args.theta_range_deg,
                             inertia_max=args.inertia_max, payload_max=args.payload_max)
    domain = domain_of(params)
    requirements = requirements_from(args, params)
    k_i = gain_from(args, params)
    if k_i is None:   # the gain tune recommends: its proof is the answer
        cert, notes = _recommended(model, params, domain_of, requirements, box, budget)
    else:
        cert, notes = certify(model, params, k_i, domain, requirement_levels(requirements),
                              uncertain=box, **budget), []
    data = cert.to_dict()
    data["notes"] = notes + list(domain.notes) + _continuous_only(params)
    if out is not None:
        write_json(out, data)
        data["file"] = str(out)
    text = certificate_text(cert, params.name) + "".join(f"\nnote: {n}" for n in data["notes"])
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def _recommended(model, params, domain_of, requirements, box, budget):
    """The certificate of the gain ``kitune tune`` recommends over this domain, box and
    requirements (its proof; refined to ``--tolerance`` when given), and a note."""
    from ...tuning.certify import certify, requirement_levels
    from ...tuning.design import tune_loop
    options = {"max_boxes": budget["max_boxes"], "time_limit": budget["time_limit"]}
    try:
        res = tune_loop(model, params, domain_of, requirements, uncertain=box, certify=True,
                        verify=False, **options)
    except InfeasibleError as err:
        raise InfeasibleError(f"no --k-i given, and kitune tune proves no gain: {err}; give "
                              f"--k-i to certify one anyway") from err
    proof = res.proof
    cert = proof.certificate
    if budget["tight"]:
        cert = certify(model, params, proof.k_i, domain_of(params),
                       requirement_levels(requirements), uncertain=box, **budget)
    return cert, [f"{format_gain(proof.k_i, params.pressure.gain_scale, 6)} from kitune tune "
                  f"(the gain it recommends, {proof.below_percent:.3g} % below its sampled "
                  f"optimum {format_gain(proof.k_i_optimum, params.pressure.gain_scale, 6)}); "
                  f"give --k-i to certify another"]


def _continuous_only(params):
    """A note when the config describes a sampled controller: certificates are continuous."""
    if not params.controller.sampled:
        return []
    return [f"the certificate is of the continuous loop; the sampled controller of "
            f"[controller] ({params.controller.describe()}) is analysed by margins, tune and "
            f"loop with the sample time, not certified"]


def certificate_text(cert, name):
    """The human-readable form of a Certificate.

    Parameters
    ----------
    cert : Certificate
        The certificate.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    from ...tuning.certify import EDGE
    box = " x ".join(f"{k} in [{format_value(lo)}, {format_value(hi)}]"
                     for k, (lo, hi) in cert.box.items())
    rows = [[f"{REQUIREMENT_NAMES[r.name]} [{r.unit}]", r.level, r.status, r.lower_bound,
             r.sampled_min, f"{100 * r.gap:.3g} %" if math.isfinite(r.gap) else "-", r.boxes,
             f"{r.seconds:.2f}"] for r in cert.requirements]
    lines = [f"{name}: certificate at {format_gain(cert.k_i, cert.gain_scale, 6)} over {box}",
             format_table(["requirement", "level", "status", "proven lower bound",
                           "sampled min", "gap", "boxes", "s"], rows),
             f"certified: {'yes' if cert.certified else 'NO'} ({cert.boxes} boxes, "
             f"{cert.seconds:.2f} s)"]
    for r in cert.requirements:
        c = r.counterexample
        where = "" if c is None else ", ".join(
            f"{k} = {format_value(v)}" for k, v in c.items()
            if k not in ("python_control", "stable", "value", "evaluation_error"))
        if r.status == "edge":
            point = (f"at {where} the margin is {_valued(c['value'], r.unit)} "
                     f"(python-control: {format_value(c['python_control'])}), below "
                     f"{format_value(r.level)} by no more than its evaluation's error bound "
                     f"{c['evaluation_error']:.2g}" if c is not None else
                     f"the smallest sampled margin {_valued(r.sampled_min, r.unit)} is "
                     f"within {EDGE:g} of {format_value(r.level)}")
            lines.append(f"on the edge ({REQUIREMENT_NAMES[r.name]}): {point}, and the proven "
                         f"bound is {format_value(r.lower_bound)}: the gain sits on the "
                         f"requirement's edge, where neither a proof nor a counterexample can "
                         f"close; kitune tune gives a proven gain a step below")
        elif c is not None:
            lines.append(f"counterexample ({REQUIREMENT_NAMES[r.name]}): at {where} the "
                         f"margin is {_valued(c['value'], r.unit)} (python-control: "
                         f"{format_value(c['python_control'])}), below {format_value(r.level)} "
                         f"by more than its evaluation's error bound "
                         f"{c['evaluation_error']:.2g}")
        elif r.status == "undecided":
            lines.append(f"undecided ({REQUIREMENT_NAMES[r.name]}): the budget ran out with the "
                         f"proven bound {format_value(r.lower_bound)} below "
                         f"{format_value(r.level)} and no point below or near it (smallest "
                         f"sampled {format_value(r.sampled_min)}); raise --max-boxes or "
                         f"--time-limit")
    return "\n".join(lines)


def _valued(value, unit):
    """A margin with its unit, none for a ratio (``-``)."""
    return format_value(value) if unit == "-" else f"{format_value(value)} {unit}"


def _refuse(args, flags, where):
    for flag in flags:
        if getattr(args, flag.lstrip("-").replace("-", "_")) not in (None, []):
            raise OptionError(f"{flag} is used {where}; leave it out")


def _region(args, params):
    from ...tuning.certify import region_of_attraction
    if args.theta_d_deg is None:
        raise OptionError("--region needs --theta-d-deg T: the target angle [deg]")
    _refuse(args, ("--theta-range-deg", "--inertia-max", "--payload-max", "--uncertain"),
            "not with --region (a region is for one load: --inertia or --payload)")
    if args.q_weights is not None:
        for w in args.q_weights:
            check_range("--q-weights", w, 0.0, 1e12, "", lo_open=True)
    from ...symbolic.statics import check_theta
    theta_d = float(check_theta("--theta-d-deg", args.theta_d_deg, params)[0])
    out = None if args.out is None else check_output_path(args.out,
                                                          FIGURE_SUFFIXES + (".json",))
    budget = budget_from(args, max_boxes=8000)
    model = build_actuator_model()
    k_i, notes = gain_or_tuned(args, model, params, "certify its region")
    region = region_of_attraction(
        model, params, k_i, theta_d, inertia=args.inertia, payload_mass=args.payload,
        q_weights=args.q_weights, max_boxes=budget["max_boxes"],
        time_limit=budget["time_limit"])
    data = {**region.to_dict(), "notes": notes + _continuous_only(params)}
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, data)
        else:
            from ...tuning.certify import boundary_trajectories
            from ..figures import plot_region
            write_figure(plot_region(region, boundary_trajectories(model, params, region))
                         .figure, out)
        data["file"] = str(out)
    text = region_text(region, params.name) + "".join(f"\nnote: {n}" for n in data["notes"])
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def region_text(region, name):
    """The human-readable form of a RegionOfAttraction.

    Parameters
    ----------
    region : RegionOfAttraction
        The region.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    rows = [[", ".join(f"{w:g}" for w in c["q_weights"]), c["level"], c["max_step_deg"],
             c["limited_by"], c["boxes"]]
            for c in region.candidates]
    return "\n".join([
        f"{name}: region of attraction around theta_d = {format_value(region.theta_d_deg)} deg "
        f"at {format_gain(region.k_i, region.gain_scale, 6)}",
        f"certified: V = (x - x_d)' P (x - x_d) decreases on {{V <= {region.level:.6g}}} "
        f"(limited by {region.limited_by}; the control's range and the joint's allow "
        f"{region.level_cap:.6g}; smallest sampled level with dV/dt >= 0: "
        f"{region.sampled_level:.6g})",
        f"largest step that provably converges, from rest: {region.max_step_deg:.4g} deg "
        f"(starts {region.start_above_deg:.4g} above, {region.start_below_deg:.4g} below)",
        format_table(["Q weights (theta, omega, u)", "level", "step [deg]", "limited by",
                      "boxes"], rows),
        f"{region.boxes} boxes, {region.seconds:.2f} s; inside a ball of radius "
        f"{region.equilibrium_radius:.2g} (in V's units) about x_d the rounding of u_eq "
        f"leaves dV/dt undecided"])
