"""``kitune design``: the joint's geometry, muscles or pressures chosen by IPOPT."""

import math
import pathlib

from ...symbolic import OptionError
from ...symbolic.model import build_actuator_model
from ...symbolic.params import PARAMETERS, fitted_toml
from ..export import FIGURE_SUFFIXES, check_output_path, write_atomic, write_figure, write_json
from ..options import add_domain, add_requirements, domain_from, requirements_from, save_path
from ..tables import format_number, format_table

__all__ = ["NAME", "HELP", "design_text"]

NAME = "design"
HELP = "design the joint: free geometry, muscle or pressure parameters chosen by IPOPT"


def add_arguments(sub):
    """``--free``, ``--bound``, ``--objective``, the constraints, the domain, ``--save``."""
    from ...tuning.joint import DESIGN_KEYS, DESIGN_OBJECTIVES, N_STARTS
    sub.add_argument("--free", required=True, metavar="KEY[,KEY...]",
                     help="the design variables by their TOML names, among "
                     + ", ".join(DESIGN_KEYS))
    sub.add_argument("--bound", action="append", default=[], metavar="KEY=LO:HI",
                     help="a free parameter's bounds in its TOML unit (default the range "
                     "kitune accepts; repeatable)")
    sub.add_argument("--objective", required=True, choices=DESIGN_OBJECTIVES,
                     help="maximise the reachable range, the peak torque (or --at-deg), the "
                     "robust safe gain over the range and load, or the worst-case decay rate")
    sub.add_argument("--at-deg", type=float, metavar="T",
                     help="with --objective torque: the torque at this angle instead of the "
                     "peak [deg]")
    sub.add_argument("--min-reach-deg", type=float, metavar="R",
                     help="the reachable range must be at least R [deg]")
    sub.add_argument("--min-torque", metavar="NM@DEG",
                     help="the torque at DEG, the control at the top of its range, must be at "
                     "least NM, e.g. 43@60")
    sub.add_argument("--hold-payload", type=float, metavar="M",
                     help="the joint must hold a tip payload of M kg over the range")
    add_domain(sub, "it must stay reachable, and the gain objectives are robust over it and "
               "the load")
    add_requirements(sub, extended=True)
    sub.add_argument("--starts", type=int, default=N_STARTS, metavar="N",
                     help=f"IPOPT starts: the current design and a Latin hypercube (default "
                     f"{N_STARTS})")
    sub.add_argument("--save", metavar="FILE.toml",
                     help="write the design as a config that reads back with --config; an "
                     "existing file is not overwritten")
    sub.add_argument("--out", metavar="FILE",
                     help="write the before/after figure (.png .pdf .svg) or the design "
                     "(.json)")


def _min_torque(text):
    if text is None:
        return None
    level, sep, deg = text.partition("@")
    try:
        value = (float(level), float(deg))
    except ValueError:
        value = None
    if not sep or value is None or not all(map(math.isfinite, value)):
        raise OptionError(f"--min-torque {text!r}: expected NM@DEG, e.g. --min-torque 43@60 "
                          f"(43 N m at 60 deg)")
    return value


def run(args, params):
    """Design, verify, and print the before/after table and what limits the design."""
    from ...tuning.joint import design_joint, parse_bounds
    free = [k.strip() for k in args.free.split(",") if k.strip()]
    bounds = parse_bounds(args.bound, free)
    save = save_path(args)
    out = None if args.out is None else check_output_path(args.out,
                                                          FIGURE_SUFFIXES + (".json",))
    if args.starts < 1 or args.starts > 200:
        raise OptionError(f"--starts {args.starts}: allowed 1 to 200")
    domain = domain_from(args, params)
    model = build_actuator_model()
    res = design_joint(model, params, free, objective=args.objective, bounds=bounds,
                       at_deg=args.at_deg, min_reach_deg=args.min_reach_deg,
                       min_torque=_min_torque(args.min_torque), hold_payload=args.hold_payload,
                       domain=domain, requirements=requirements_from(args, params),
                       n_starts=args.starts)
    data = res.to_dict()
    if save is not None:
        comments = {k: f"designed (was {format_number(res.before[k])})" for k in res.free}
        header = [f"kitune design of {params.name}: maximise {res.objective_text} over "
                  f"{', '.join(res.free)}"]
        text = fitted_toml(params, res.after, comments, header)
        write_atomic(save, lambda tmp: pathlib.Path(tmp).write_text(text, encoding="utf-8"))
        data["saved"] = str(save)
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, data)
        else:
            from ..figures import plot_design
            write_figure(plot_design(model, res, params, domain)[0].figure, out)
        data["file"] = str(out)
    text = design_text(res, params.name)
    if save is not None:
        text += f"\nsaved the design to {save} (reads back with --config)"
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def design_text(res, name):
    """The text of ``kitune design`` from a JointDesign.

    Parameters
    ----------
    res : JointDesign
        The result.
    name : str
        The actuator's name.

    Returns
    -------
    str
    """
    head = (f"design of {name}: maximise {res.objective_text} over {', '.join(res.free)} "
            f"(IPOPT on the model's CasADi graph, {res.starts} starts, {res.solved} ended at a "
            f"feasible design)")
    if not res.optimum:
        head += ("\nno IPOPT run improved on a start that meets every constraint: that start "
                 "is the design (its feasible set may be a single point)")
    params = format_table(
        ["parameter", "unit", "before", "after", "bounds"],
        [[k, PARAMETERS[k].unit, res.before[k], res.after[k],
          f"[{format_number(res.bounds[k][0])}, {format_number(res.bounds[k][1])}]"]
         for k in res.free])
    quantities = format_table(
        ["quantity", "unit", "before", "after", "required"],
        [[q["name"], q["unit"], _cell(q["before"]), _cell(q["after"]),
          (q["required"] or "-") + ("" if q["met"] else "  NOT MET")] for q in res.quantities])
    nlp = ""
    if res.objective in ("gain", "decay"):
        nlp = (f"\nthe optimiser's grid value {format_number(res.objective_nlp)} "
               f"{res.objective_unit}; refined by tune on the design's dense grid: "
               f"{format_number(res.objective_after)} {res.objective_unit}")
    return (f"{head}\n{params}\n\n{quantities}{nlp}\nlimited by: "
            + "; ".join(res.limited_by))


def _cell(value):
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float) and math.isnan(value):
        return "unreachable"
    return value
