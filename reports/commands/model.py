"""``kitune model``: torque, stiffness and the Routh bound at given angles."""

from ...symbolic.statics import point_values
from ..options import add_angles, angles_from
from ..tables import format_number, format_table

__all__ = ["NAME", "HELP"]

NAME = "model"
HELP = "static torque, stiffness and stability bound at given angles"


def add_arguments(sub):
    """``--theta-deg LIST`` and ``--u``."""
    add_angles(sub, tunable=False)
    sub.add_argument("--u", type=float, default=None,
                     help="the control for torque and forces: biceps activation [-] (default "
                     "1), or ΔP [bar] in co-contraction (default its largest)")


def run(args, params):
    """Every quantity of ``MODEL_TABLE`` at each angle."""
    if args.u is not None:
        params.pressure.check_control("--u", args.u)
    values = point_values(params, angles_from(args, params, tunable=False), u=args.u)
    data = values.to_dict()
    headers = ["quantity", "unit"] + [f"{format_number(p['theta_deg'])} deg"
                                      for p in data["points"]]
    rows = [[key, data["units"][key]] + [p[key] for p in data["points"]]
            for key in values.values]
    unit = " bar" if params.pressure.cocontraction else ""
    text = (f"{params.name}: model at {params.pressure.control_name} = "
            f"{format_number(values.u)}{unit} (torque and muscle forces); "
            f"k_lim without gravity, k_lim_gravity with it\n" + format_table(headers, rows))
    return data, text
