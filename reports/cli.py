"""The ``kitune`` command line: parse, compute, print or write; nothing else."""

import argparse
import json
import sys

import numpy as np

from symbolic import ActuatorError, ConfigError, preset_descriptions, resolve_params, to_toml
from symbolic.dimensioning import dimension_insertion
from symbolic.model import POINT_QUANTITIES, build_actuator_model
from symbolic.statics import check_theta, open_loop_equilibria, reachable_range

from .tables import format_number, format_table

__all__ = ["main"]

_MODEL_KEYS = ("length_ab", "shortening", "moment_arm", "eps_biceps", "eps_triceps",
               "force_biceps", "force_triceps", "f", "g", "df", "dg", "torque", "stiffness",
               "u_eq", "u_eq_gravity", "tau_gravity", "stiffness_eff", "k_lim", "k_lim_gravity")


class _Parser(argparse.ArgumentParser):
    """argparse with a two-line error message and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n"
                         f"Try '{self.prog} --help'.\n")
        raise SystemExit(2)


def _float_list(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers, e.g. 20,60,100") from None
    return values


def _common(sub):
    sub.add_argument("--preset", metavar="NAME",
                     help="start from a named preset (default bonnaud2015-fig6; see 'kitune presets')")
    sub.add_argument("--config", metavar="FILE", help="TOML parameter file (see 'kitune show')")
    sub.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="SECTION.KEY=VALUE",
                     help="override one parameter, e.g. --set dynamics.viscous=0.5 (repeatable)")
    sub.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _cmd_presets(args, params):
    items = [{"name": n, "description": d} for n, d in preset_descriptions()]
    text = format_table(["preset", "description"], [[i["name"], i["description"]] for i in items])
    return {"presets": items}, text


def _cmd_show(args, params):
    return params.to_dict(), to_toml(params).rstrip("\n")


def _cmd_model(args, params):
    theta = check_theta("--theta-deg", args.theta_deg, params)
    u = args.u
    if not 0.0 <= u <= 1.0:
        raise ConfigError(f"--u={format_number(u)} is outside the activation range [0, 1]")
    model = build_actuator_model()
    values = model.evaluate(_MODEL_KEYS, theta, params, u=u)
    points = []
    for k in range(theta.size):
        point = {"theta_deg": float(args.theta_deg[k])}
        point.update({key: float(values[key][k]) for key in _MODEL_KEYS})
        points.append(point)
    headers = ["quantity", "unit"] + [f"{format_number(p['theta_deg'])} deg" for p in points]
    rows = [[key, POINT_QUANTITIES[key]] + [p[key] for p in points] for key in _MODEL_KEYS]
    text = (f"{params.name}: model at u = {format_number(u)} (torque and muscle forces); "
            f"k_lim without gravity, k_lim_gravity with it\n" + format_table(headers, rows))
    return {"actuator": params.name, "u": u, "points": points}, text


def _cmd_range(args, params):
    rr = reachable_range(params)
    eq = open_loop_equilibria(params, args.u)
    items = [{"u": float(u), "theta_eq_deg": float(t), "where": w}
             for u, t, w in zip(eq.u, eq.theta_eq_deg, eq.where)]
    text = (f"{params.name}: reachable range (0, {rr.theta_max_deg:.4g}] deg, limited by the "
            f"{rr.limited_by}\nopen-loop equilibria of the static torque (no gravity):\n"
            + format_table(["u [-]", "theta_eq [deg]", "where"],
                           [[i["u"], i["theta_eq_deg"], i["where"]] for i in items]))
    out = {"actuator": params.name, "theta_max_deg": rr.theta_max_deg,
           "limited_by": rr.limited_by, "equilibria": items}
    return out, text


def _cmd_dimension(args, params):
    eps_max = params.biceps.eps_max if args.eps_max is None else args.eps_max
    theta_max_deg = (reachable_range(params).theta_max_deg if args.theta_max_deg is None
                     else args.theta_max_deg)
    l0a = [params.biceps.l0 / params.geometry.a] if args.l0a is None else args.l0a
    dim = dimension_insertion(l0a, eps_max, theta_max_deg)
    rows = [{"l0a": float(a), "ba": float(b), "theta_ext_deg": float(t), "tmax_norm": float(m)}
            for a, b, t, m in zip(dim.l0a, dim.ba, dim.theta_ext_deg, dim.tmax_norm)]
    text = (f"insertion b/a for theta_max = {format_number(theta_max_deg)} deg with the biceps "
            f"fully contracted (eps_max = {format_number(eps_max)})\n"
            + format_table(["l0/a [-]", "b/a [-]", "theta_ext [deg]", "T_max/(a F_max) [-]"],
                           [list(r.values()) for r in rows]))
    out = {"eps_max": eps_max, "theta_max_deg": theta_max_deg, "rows": rows}
    return out, text


_COMMANDS = {
    "presets": (_cmd_presets, "list the named parameter presets"),
    "show": (_cmd_show, "print the resolved parameters as TOML (reads back with --config)"),
    "model": (_cmd_model, "static torque, stiffness and stability bound at given angles"),
    "range": (_cmd_range, "reachable joint range and open-loop equilibria theta_eq(u)"),
    "dimension": (_cmd_dimension, "biceps insertion b/a for a wanted range (paper Fig. 5)"),
}


def _build_parser():
    parser = _Parser(prog="kitune", description="Analysis and integral-gain tuning of joints "
                     "driven by antagonistic artificial muscles.")
    parser.add_argument("--version", action="version", version=f"kitune {_version()}")
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                 parser_class=_Parser)
    for name, (_, help_text) in _COMMANDS.items():
        sub = subs.add_parser(name, help=help_text, description=help_text)
        _common(sub)
        if name == "model":
            sub.add_argument("--theta-deg", type=_float_list, default=[20, 40, 60, 80, 100, 120, 140],
                             metavar="LIST", help="joint angles [deg], comma-separated "
                             "(default 20,40,...,140)")
            sub.add_argument("--u", type=float, default=1.0,
                             help="biceps activation for torque and forces [-] (default 1)")
        elif name == "range":
            sub.add_argument("--u", type=_float_list, default=[0.2, 0.4, 0.6, 0.8, 1.0],
                             metavar="LIST", help="activations [-] for the equilibria "
                             "(default 0.2,0.4,0.6,0.8,1)")
        elif name == "dimension":
            sub.add_argument("--eps-max", type=float, help="maximum contraction ratio [-] "
                             "(default: the biceps' eps_max)")
            sub.add_argument("--theta-max-deg", type=float, help="wanted joint range [deg] "
                             "(default: the actuator's reachable range)")
            sub.add_argument("--l0a", type=_float_list, metavar="LIST",
                             help="biceps l0/a values [-] (default: the actuator's own)")
    return parser


def _version():
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("kitune")
    except PackageNotFoundError:
        return "unknown"


def _dumps(obj):
    return json.dumps(obj, indent=2, allow_nan=False, default=_json_default)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def main(argv=None):
    """Run the command line; returns the exit code (0 ok, 2 bad input, 1 internal error).

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    prog = f"kitune {args.command}"
    handler = _COMMANDS[args.command][0]
    try:
        params = resolve_params(args.preset, args.config, args.overrides)
        obj, text = handler(args, params)
        output = _dumps(obj) if args.json else text
    except ActuatorError as err:
        sys.stderr.write(f"{prog}: error: {err}\n")
        return 2
    except Exception as err:  # an internal error: say so, without a traceback
        sys.stderr.write(f"{prog}: internal error: {type(err).__name__}: {err}\n"
                         f"Please report this with the command that caused it.\n")
        return 1
    sys.stdout.write(output + "\n")
    return 0
