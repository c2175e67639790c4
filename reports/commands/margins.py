"""``kitune margins``: gain, phase and delay margins, poles and damping across angles."""

import math

from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ..export import FIGURE_SUFFIXES, write_figure, write_json, write_table
from ..options import add_angles, add_gain, add_load, add_out, add_sampling, angles_from, \
    controller_from, gain_from, load_columns, out_path
from ..tables import format_table

__all__ = ["LOOP", "NAME", "HELP", "add_method", "analysed"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "margins"
HELP = "gain, phase and delay margins, poles and damping across angles"
#: The columns of ``--out F.csv``.
_CSV = ("theta_deg", "gain_margin", "phase_margin_deg", "delay_margin_s", "crossover_rad_s",
        "damping_min", "decay_rate", "stable", "unstable_for_all")


def add_arguments(sub):
    """``--k-i``, ``--theta-deg``, the load, ``--method``, ``--disk`` and ``--out``."""
    add_gain(sub, required=True)
    add_angles(sub, tunable=True)
    add_load(sub)
    add_method(sub)
    sub.add_argument("--disk", action="store_true",
                     help="also the disk margin (python-control, slower)")
    add_sampling(sub)
    add_out(sub)


def add_method(sub):
    """``--method``: how the headline margins are computed (``margins`` and ``loop`` alike).

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """
    from ...tuning.analysis import METHODS
    sub.add_argument("--method", choices=METHODS, default=METHODS[0],
                     help="python-control's stability_margins (default) or the vectorised "
                     "closed form")


def analysed(args, params, k_i, **options):
    """The loop as configured at the command's angles and load (``loop_analysis``), the
    sample time checked against the loop's slowest time constant.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (angles, load, those of ``add_sampling``).
    params : ActuatorParams
        The actuator (its ``[controller]``).
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    **options
        ``method`` and ``disk`` of ``loop_analysis``.

    Returns
    -------
    LoopAnalysis
    """
    from ...tuning.loop import loop_analysis
    return loop_analysis(build_actuator_model(), params, angles_from(args, params, tunable=True),
                         k_i, controller_from(args, params), **options, **load_columns(args))


def run(args, params):
    """The margin sweep at the given angles, printed, and written to ``--out``."""
    k_i = gain_from(args, params)
    out = out_path(args)
    res = analysed(args, params, k_i, method=args.method, disk=args.disk)
    sweep, every, controller, sampled = res.sweep, res.every, res.controller, res.sampled
    data = res.to_dict()  # with every crossover, python-control's sm and Ms = 1/sm
    if out is not None:
        _write(out, sweep, data, every)
        data["file"] = str(out)
    rows = [[p["theta_deg"], p["gain_margin"], 20 * math.log10(p["gain_margin"]),
             p["phase_margin_deg"], p["delay_margin_s"], p["crossover_rad_s"], p["damping_min"],
             p["decay_rate"], m.stability_margin, m.ms, len(m.gain_crossovers_rad_s),
             "no k_I > 0" if p["unstable_for_all"] else ("yes" if p["stable"] else "unstable")]
            + ([p["disk_margin"]] if sweep.disk_margin is not None else [])
            for p, m in zip(sweep.rows(), every)]
    text = (f"{params.name}: loop margins at {format_gain(k_i, sweep.gain_scale, 6)} "
            f"({sweep.method})\n"
            + format_table(["theta [deg]", "GM [-]", "GM [dB]", "PM [deg]", "delay margin [s]",
                            "crossover [rad/s]", "damping min [-]", "decay [1/s]", "sm [-]",
                            "Ms [-]", "gain crossovers", "stable"]
                           + (["disk margin [-]"] if sweep.disk_margin is not None else []),
                           rows)
            + "".join(f"\nnote: {n}" for n in data["notes"])
            + "\nnote: every gain and phase crossover frequency is in --json and kitune loop")
    if sampled is not None:
        text += (f"\nsampled at {controller.describe()} (zero-order hold, exact):\n"
                 + format_table(["theta [deg]", "GM [-]", "PM [deg]", "delay margin [s]",
                                 "sm [-]", "Ms [-]", "gain crossovers", "spectral radius [-]",
                                 "stable"],
                                [[p["theta_deg"], sm.gain_margin, sm.phase_margin_deg,
                                  sm.delay_margin_s, sm.stability_margin, sm.ms,
                                  len(sm.gain_crossovers_rad_s), sm.spectral_radius,
                                  "yes" if sm.stable else "UNSTABLE"]
                                 for p, sm in zip(sweep.rows(), sampled)]))
    if out is not None:
        text += f"\nwrote {out}"
    return data, text


def _write(out, sweep, data, every):
    if out.suffix.lower() in FIGURE_SUFFIXES:
        from ..figures import plot_margin_sweep
        write_figure(plot_margin_sweep(sweep)[0].figure, out)
    elif out.suffix.lower() == ".json":
        write_json(out, data)
    else:
        disk = ("disk_margin",) if sweep.disk_margin is not None else ()
        units = {**data["units"], "stable": "-", "unstable_for_all": "-", "disk_margin": "-"}
        write_table(out, [f"{k} [{units[k]}]" for k in _CSV + ("stability_margin", "ms") + disk],
                    [[float(p[k]) for k in _CSV] + [m.stability_margin, m.ms]
                     + [float(p[k]) for k in disk] for p, m in zip(sweep.rows(), every)],
                    command="margins",
                    meta={"actuator": data["actuator"]["name"],
                          "digest": data["actuator"]["digest"],
                          f"k_i [{data['k_i_unit']}]": data["k_i"],
                          "method": data["method"]})
