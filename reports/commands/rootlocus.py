"""``kitune rootlocus``: root loci in k_I across angles, and where they cross the axis."""

from ...symbolic.model import build_actuator_model
from ..export import FIGURE_SUFFIXES, write_figure, write_json, write_table
from ..options import add_angles, add_gain, add_load, add_out, angles_from, gain_from, \
    load_columns, out_path
from ..tables import format_number, format_table

__all__ = ["NAME", "HELP"]

NAME = "rootlocus"
HELP = "root loci in k_I across angles"


def add_arguments(sub):
    """``--k-i`` (to mark), ``--theta-deg``, the load and ``--out``."""
    add_gain(sub, what="integral gain to mark on the loci")
    add_angles(sub, tunable=True)
    add_load(sub)
    add_out(sub)


def run(args, params):
    """The loci at each angle, their axis crossing, and the file."""
    from ...tuning.rlocus import root_locus_sweep
    k_i = gain_from(args, params)
    out = out_path(args)
    theta = angles_from(args, params, tunable=True)
    sweep = root_locus_sweep(build_actuator_model(), params, theta, k_i=k_i,
                             **load_columns(args))
    data = sweep.to_dict()
    if out is not None:
        _write(out, sweep)
        data["file"] = str(out)
    rows = [[i["theta_deg"], i["k_lim"], i["k_cross"] if i["k_cross"] is not None else "-",
             "; ".join(f"k {format_number(b['k_i'])} at s = {format_number(b['s'])}"
                       for b in i["breakaway"]) or "-",
             "no k_I > 0 is stable" if i["unstable_for_all"] else ""] for i in data["angles"]]
    unit = data["k_i_unit"]
    text = (f"{params.name}: root loci in k_I; the loci cross the imaginary axis at k_cross\n"
            + format_table(["theta [deg]", f"k_lim [{unit}]", f"k_cross [{unit}]",
                            "break-away / break-in [k, 1/s]", "note"],
                           rows, align=[">", ">", ">", "<", "<"]))
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def _write(out, sweep):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from ..figures import plot_root_loci
        write_figure(plot_root_loci(sweep).figure, out)
    elif suffix == ".json":
        write_json(out, sweep.to_dict(loci=True))
    else:
        unit = sweep.to_dict()["k_i_unit"]
        write_table(out, ["theta_deg [deg]", f"k_i [{unit}]", "branch [-]", "re [1/s]",
                          "im [rad/s]"], sweep.locus_rows(),
                    meta={"kitune": "rootlocus", "actuator": sweep.actuator["name"],
                          "digest": sweep.actuator["digest"],
                          f"k_i marked [{unit}]": sweep.k_i, "method": "python-control"})
