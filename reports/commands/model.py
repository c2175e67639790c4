"""``kitune model``: torque, stiffness and the Routh bound at given angles."""

from ...symbolic.errors import check_range
from ...symbolic.model import POINT_QUANTITIES
from ...symbolic.statics import point_values
from ..options import add_angles, angles_from
from ..tables import format_number, format_table

__all__ = ["NAME", "HELP"]

NAME = "model"
HELP = "static torque, stiffness and stability bound at given angles"


def add_arguments(sub):
    """``--theta-deg LIST`` and ``--u``."""
    add_angles(sub, tunable=False)
    sub.add_argument("--u", type=float, default=1.0,
                     help="biceps activation for torque and forces [-] (default 1)")


def run(args, params):
    """Every quantity of ``MODEL_TABLE`` at each angle."""
    check_range("--u", args.u, 0.0, 1.0, "", what="the activation range")
    values = point_values(params, angles_from(args, params, tunable=False), u=args.u)
    data = values.to_dict()
    headers = ["quantity", "unit"] + [f"{format_number(p['theta_deg'])} deg"
                                      for p in data["points"]]
    rows = [[key, POINT_QUANTITIES[key]] + [p[key] for p in data["points"]]
            for key in values.values]
    text = (f"{params.name}: model at u = {format_number(values.u)} (torque and muscle forces); "
            f"k_lim without gravity, k_lim_gravity with it\n" + format_table(headers, rows))
    return data, text
