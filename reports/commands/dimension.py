"""``kitune dimension``: biceps insertion b/a for a wanted range (the paper's Fig. 5)."""

from ...symbolic.dimensioning import dimension_insertion
from ...symbolic.statics import reachable_range
from ..options import float_list
from ..tables import format_number, format_table

__all__ = ["NAME", "HELP"]

NAME = "dimension"
HELP = "biceps insertion b/a for a wanted range (paper Fig. 5)"


def add_arguments(sub):
    """``--eps-max``, ``--theta-max-deg`` and ``--l0a LIST``."""
    sub.add_argument("--eps-max", type=float, help="maximum contraction ratio [-] "
                     "(default: the biceps' eps_max)")
    sub.add_argument("--theta-max-deg", type=float, help="wanted joint range [deg] "
                     "(default: the actuator's reachable range, or the paper's 145 where the "
                     "links fold first)")
    sub.add_argument("--l0a", type=float_list, metavar="LIST",
                     help="biceps l0/a values [-] (default: the actuator's own)")


def run(args, params):
    """b/a, θ_ext and the peak torque for each l0/a."""
    eps_max = params.biceps.contraction_max if args.eps_max is None else args.eps_max
    theta_max_deg, note = args.theta_max_deg, ""
    if theta_max_deg is None:  # the actuator's own reach, unless the links fold first
        rr = reachable_range(params)
        theta_max_deg = rr.theta_max_deg
        if rr.limited_by == "geometry":
            theta_max_deg = 145.0
            note = ("\nnote: this actuator reaches 180 deg (its biceps never fully contracts "
                    "before the links fold): using the paper's 145 deg")
    l0a = [params.biceps.l0 / params.geometry.a] if args.l0a is None else args.l0a
    data = dimension_insertion(l0a, eps_max, theta_max_deg).to_dict()
    text = (f"insertion b/a for theta_max = {format_number(theta_max_deg)} deg with the biceps "
            f"fully contracted (eps_max = {format_number(eps_max)})\n"
            + format_table(["l0/a [-]", "b/a [-]", "theta_ext [deg]", "T_max/(a F_max) [-]"],
                           [list(r.values()) for r in data["rows"]]) + note)
    return data, text
