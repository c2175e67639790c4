"""``kitune rootlocus``: root loci in k_I across angles, and where they cross the axis."""

from ...symbolic.model import build_actuator_model
from ..export import FIGURE_SUFFIXES, write_figure, write_json, write_table
from ..options import add_angles, add_gain, add_load, add_out, add_sampling, angles_from, \
    controller_from, gain_from, load_columns, out_path
from ..tables import format_number, format_table

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "rootlocus"
HELP = "root loci in k_I across angles"


def add_arguments(sub):
    """``--k-i`` (to mark), ``--theta-deg``, the load and ``--out``."""
    add_gain(sub, what="integral gain to mark on the loci")
    add_angles(sub, tunable=True)
    add_load(sub)
    add_sampling(sub)
    add_out(sub)


def run(args, params):
    """The loci at each angle, their axis crossing, and the file."""
    from ...tuning.analysis import root_locus_sweep
    k_i = gain_from(args, params)
    out = out_path(args)
    theta = angles_from(args, params, tunable=True)
    model = build_actuator_model()
    sweep = root_locus_sweep(model, params, theta, k_i=k_i, **load_columns(args))
    data = sweep.to_dict()
    sampled = _sampled(args, params, model, theta, k_i)
    if sampled is not None:
        data["sampled"] = sampled.to_dict()
    if out is not None:
        _write(out, sweep, sampled)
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
    if sampled is not None:
        text += (f"\nsampled at {sampled_text(sampled)}: the loci in z leave the unit circle "
                 f"at k_cross\n"
                 + format_table(["theta [deg]", f"k_cross [{unit}]",
                                 "unit-circle crossings [k, rad/s]",
                                 "break-away / break-in [k, z]"],
                                [[a["theta_deg"], a["k_cross"],
                                  "; ".join(f"k {format_number(c['k_i'])} at "
                                            f"{format_number(c['omega_rad_s'])}"
                                            for c in a["crossings"]) or "-",
                                  "; ".join(f"k {format_number(b['k_i'])} at z = "
                                            f"{format_number(b['z'])}"
                                            for b in a["breakaway"]) or "-"]
                                 for a in data["sampled"]["angles"]],
                                align=[">", ">", "<", "<"]))
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def sampled_text(sweep):
    """``Ts = 0.01 s (euler), delay 0 s, valve lag 0 s`` of a sampled sweep.

    Parameters
    ----------
    sweep : SampledRootLocus
        The sweep.

    Returns
    -------
    str
    """
    s = sweep.sampling
    return (f"Ts = {s['sample_time_s']:g} s ({s['integrator']}), delay {s['delay_s']:g} s, "
            f"valve lag {s['valve_tau_s']:g} s")


def _sampled(args, params, model, theta, k_i):
    """The sampled loci, or None for the continuous controller."""
    from ...tuning.analysis import operating_loop
    from ...tuning.sampled import check_sample_time, sampled_root_locus
    controller = controller_from(args, params)
    if not controller.sampled:
        return None
    loops = [operating_loop(model, params, th, k_i or 1.0, **load_columns(args))
             for th in theta]
    check_sample_time(controller, loops)
    return sampled_root_locus(loops, controller, k_i=k_i)


def _write(out, sweep, sampled):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        if sampled is not None:
            from ..figures import plot_sampled_root_loci
            write_figure(plot_sampled_root_loci(sampled, gain_scale=sweep.gain_scale)[0].figure,
                         out)
        else:
            from ..figures import plot_root_loci
            write_figure(plot_root_loci(sweep).figure, out)
    elif suffix == ".json":
        write_json(out, {**sweep.to_dict(loci=True),
                         **({"sampled": {**sampled.to_dict(), "columns": ["theta_deg", "k_i",
                                                                          "branch", "re", "im"],
                                         "rows": sampled.locus_rows()}}
                            if sampled is not None else {})})
    elif sampled is not None:
        unit = sweep.to_dict()["k_i_unit"]
        write_table(out, ["theta_deg [deg]", f"k_i [{unit}]", "branch [-]", "re(z) [-]",
                          "im(z) [-]"], sampled.locus_rows(),
                    command="rootlocus",
                    meta={"actuator": sweep.actuator["name"], "digest": sweep.actuator["digest"],
                          f"k_i marked [{unit}]": sweep.k_i, "method": "sampled, eigenvalues",
                          "sampling": sampled_text(sampled)})
    else:
        unit = sweep.to_dict()["k_i_unit"]
        write_table(out, ["theta_deg [deg]", f"k_i [{unit}]", "branch [-]", "re [1/s]",
                          "im [rad/s]"], sweep.locus_rows(),
                    command="rootlocus",
                    meta={"actuator": sweep.actuator["name"], "digest": sweep.actuator["digest"],
                          f"k_i marked [{unit}]": sweep.k_i, "method": "python-control"})
