"""``kitune range``: the reachable range, which muscle limits it, open-loop equilibria."""

import numpy as np

from ...symbolic.statics import open_loop_equilibria, reachable_range
from ..options import float_list
from ..tables import format_table

__all__ = ["NAME", "HELP"]

NAME = "range"
HELP = "reachable joint range and open-loop equilibria theta_eq(u)"


def add_arguments(sub):
    """``--u LIST``."""
    sub.add_argument("--u", type=float_list, default=None, metavar="LIST",
                     help="controls for the equilibria: activations [-] (default "
                     "0.2,0.4,0.6,0.8,1), or ΔP [bar] in co-contraction (default five across "
                     "its range)")


def run(args, params):
    """The range and the equilibria of the static torque (no gravity)."""
    rr = reachable_range(params)
    lo, hi = params.pressure.control_range
    u = args.u or ([0.2, 0.4, 0.6, 0.8, 1.0] if lo == 0 else np.linspace(lo, hi, 5))
    data = {**rr.to_dict(), **open_loop_equilibria(params, u).to_dict(),
            **open_loop_equilibria(params, u, gravity=True).to_dict()}
    rows = [[a["u"], a["theta_eq_deg"], a["where"], b["theta_eq_deg"], b["where"]]
            for a, b in zip(data["equilibria"], data["equilibria_gravity"])]
    text = (f"{params.name}: reachable range (0, {rr.theta_max_deg:.4g}] deg, limited by the "
            f"{rr.limited_by}\nopen-loop equilibria of the static torque, without gravity (the "
            f"paper's Fig. 4) and with it (mount {params.dynamics.mount_deg:g} deg):\n"
            + format_table([f"{params.pressure.control_name} "
                            f"[{'bar' if params.pressure.cocontraction else '-'}]",
                            "theta_eq [deg]", "where", "with gravity [deg]", "where"],
                           rows))
    return data, text
