"""``kitune range``: the reachable range, which muscle limits it, open-loop equilibria."""

from ...symbolic.statics import open_loop_equilibria, reachable_range
from ..options import float_list
from ..tables import format_table

__all__ = ["NAME", "HELP"]

NAME = "range"
HELP = "reachable joint range and open-loop equilibria theta_eq(u)"


def add_arguments(sub):
    """``--u LIST``."""
    sub.add_argument("--u", type=float_list, default=[0.2, 0.4, 0.6, 0.8, 1.0], metavar="LIST",
                     help="activations [-] for the equilibria (default 0.2,0.4,0.6,0.8,1)")


def run(args, params):
    """The range and the equilibria of the static torque (no gravity)."""
    rr = reachable_range(params)
    data = {**rr.to_dict(), **open_loop_equilibria(params, args.u).to_dict()}
    text = (f"{params.name}: reachable range (0, {rr.theta_max_deg:.4g}] deg, limited by the "
            f"{rr.limited_by}\nopen-loop equilibria of the static torque (no gravity):\n"
            + format_table(["u [-]", "theta_eq [deg]", "where"],
                           [[i["u"], i["theta_eq_deg"], i["where"]] for i in data["equilibria"]]))
    return data, text
