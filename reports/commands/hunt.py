"""``kitune hunt``: whether integral action and stiction make the joint hunt, from the exact
stick-to-stick return map."""

import os

import numpy as np

from ...symbolic import OptionError
from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ...symbolic.statics import tunable_range
from ..export import FIGURE_SUFFIXES, check_output_path, write_figure, write_json
from ..options import add_gain, float_list, gain_from, gain_or_tuned
from ..tables import format_table

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = "continuous"  # the first output line says which loop (reports.cli)
NAME = "hunt"
HELP = "whether the joint hunts (a stick-slip limit cycle) at each target angle and gain"


def add_arguments(sub):
    """The gain or a gain range, the target angles, the step, ``--out``."""
    add_gain(sub, what="integral gain (default: what kitune tune gives)")
    sub.add_argument("--k-i-range", nargs=2, type=float, metavar=("LO", "HI"),
                     help="a map over gains from LO to HI, log-spaced (in --k-i's unit)")
    sub.add_argument("--n-gains", type=int, default=7, metavar="N",
                     help="gains of --k-i-range (default 7)")
    sub.add_argument("--theta-d-deg", type=float_list, metavar="LIST",
                     help="target angles [deg] (default five across the tunable range)")
    sub.add_argument("--step-deg", type=float, default=10.0,
                     help="the step onto each target whose final error band is reported "
                     "where the loop does not hunt, and the largest stick error scanned for "
                     "cycles [deg] (default 10)")
    sub.add_argument("--workers", type=int, metavar="N",
                     help="processes for a map (default: the cores, at most the points)")
    sub.add_argument("--out", metavar="FILE",
                     help="write the map figure (.png .pdf .svg) or the result (.json)")


def _gains(args, model, params):
    """The gains to analyse, and the tuned gain to mark with its notes."""
    if args.k_i_range is not None:
        if args.k_i is not None or args.k_i_bar is not None:
            raise OptionError("give --k-i or --k-i-range, not both")
        lo, hi = args.k_i_range
        if not 0 < lo < hi:
            raise OptionError(f"--k-i-range {lo:g} {hi:g}: need 0 < LO < HI "
                              f"[{params.pressure.gain_scale.unit}]")
        if not 1 <= args.n_gains <= 50:
            raise OptionError(f"--n-gains {args.n_gains}: allowed 1 to 50")
        tuned, notes = gain_or_tuned(args, model, params, "mark", prove=False)
        return list(np.geomspace(lo, hi, args.n_gains)), tuned, notes
    given = gain_from(args, params)
    tuned, notes = gain_or_tuned(args, model, params, "analyse", prove=False)
    return [tuned], (None if given is not None else tuned), notes


def _angles(args, params):
    tr = tunable_range(params)
    if args.theta_d_deg is None:
        return list(np.round(np.linspace(tr.theta_lo_deg + 0.2 * (tr.theta_hi_deg
                                                                  - tr.theta_lo_deg),
                                         tr.theta_hi_deg - 0.1 * (tr.theta_hi_deg
                                                                  - tr.theta_lo_deg), 5), 1))
    for th in args.theta_d_deg:
        if not tr.theta_lo_deg <= th <= tr.theta_hi_deg:
            raise OptionError(f"--theta-d-deg {th:g} deg is outside the angles where this "
                              f"actuator can be tuned ({tr.theta_lo_deg:.1f} to "
                              f"{tr.theta_hi_deg:.1f} deg)")
        if th - args.step_deg <= 0:
            raise OptionError(f"--theta-d-deg {th:g} deg: the step of --step-deg "
                              f"{args.step_deg:g} deg onto it would start below 0 deg")
    return list(args.theta_d_deg)


def run(args, params):
    """The hunting map (or table), and the file."""
    from ...tuning.hunting import hunting_map
    from ...symbolic.errors import check_range
    if not params.dry_friction:
        raise OptionError("the joint has no dry friction to hunt with: set dynamics.coulomb "
                          "(with dynamics.stiction and dynamics.stribeck_speed for a stiction "
                          "peak) or a muscle's dry_friction, e.g. --set dynamics.coulomb=0.05")
    if params.controller.sampled:
        raise OptionError("kitune hunt analyses the continuous controller (the sampled loop "
                          "with dry friction is not built yet): leave controller.sample_time "
                          "unset")
    check_range("--step-deg", args.step_deg, 0.0, 90.0, "deg", lo_open=True)
    out = None if args.out is None else check_output_path(args.out,
                                                         FIGURE_SUFFIXES + (".json",))
    if args.workers is not None and not 1 <= args.workers <= 64:
        raise OptionError(f"--workers {args.workers}: allowed 1 to 64")
    model = build_actuator_model()
    thetas = _angles(args, params)
    gains, tuned, notes = _gains(args, model, params)
    n = len(gains) * len(thetas)
    workers = args.workers or min(os.cpu_count() or 1, n)
    res = hunting_map(model, params, gains, thetas, tuned_k_i=tuned, step_deg=args.step_deg,
                      workers=workers)
    data = {**res.to_dict(), "notes": notes}
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, data)
        else:
            from ..figures import plot_hunting
            write_figure(plot_hunting(model, params, res)[0].figure, out)
        data["file"] = str(out)
    return data, _text(params, res, notes, out)


def _text(params, res, notes, out):
    from ...tuning.hunting import RUN_EVALUATIONS
    scale = res.gain_scale
    rows = []
    for p in res.points:
        df = p.describing_function
        rows.append([format_gain(p.k_i, scale, 4), f"{p.theta_d_deg:g}",
                     "yes" if p.hunts else ("no" if p.linear_stable else "unstable"),
                     "-" if p.amplitude_deg is None else f"{p.amplitude_deg:.4g}",
                     "-" if p.period_s is None else f"{p.period_s:.4g}",
                     "-" if p.error_band_deg is None else f"{p.error_band_deg:.4g}",
                     str(sum(not c.stable for c in p.cycles)),
                     (f"{df.amplitude_deg:.3g} deg, {df.period_s:.3g} s" if df.predicts_cycle
                      else "no cycle")])
    lines = [f"{params.name}: hunting under integral action, {res.friction}",
             format_table(["k_I", "theta_d [deg]", "hunts", "amplitude [deg]", "period [s]",
                           "error band [deg]", "unstable cycles", "describing function"],
                          rows, align=["<", ">", "<", ">", ">", ">", ">", "<"])]
    hunting = res.hunting_gains()
    if len(res.k_i) > 1:
        for th, ks in hunting.items():
            lines.append(f"at {th:g} deg it hunts at "
                         + (", ".join(f"{k:.4g}" for k in ks) if ks else "none")
                         + f" of the {len(res.k_i)} gains [{scale.unit}]")
    disagree = [p for p in res.points
                if p.linear_stable and p.hunts != p.describing_function.predicts_cycle]
    if disagree:
        lines.append(f"note: the describing function disagrees with the exact map at "
                     f"{len(disagree)} of {len(res.points)} points: "
                     + disagree[0].describing_function.reason)
    undecided = [p for p in res.points if p.undecided]
    if undecided:
        lines.append(
            f"note: at {len(undecided)} of {len(res.points)} points some stick errors of the "
            f"scan are undecided (" + ", ".join(f"{p.undecided} at {p.theta_d_deg:g} deg, k_I "
                                                f"{p.k_i:.4g}" for p in undecided[:3])
            + (", ..." if len(undecided) > 3 else "") + f"): their runs of the map exceeded "
            f"{RUN_EVALUATIONS} evaluations (a slip creeping onto the target for hours), so "
            f"'no' there means no cycle through the other stick errors")
    p0 = res.points[0]
    lines.append(f"note: cycles are fixed points of the exact stick-to-stick map, scanned over "
                 f"stick errors from 0.001 to {p0.scan_deg:g} deg below each target; the "
                 f"error band is the largest error over the last tenth of a "
                 f"{p0.step_deg:g} deg step onto the target lasting ten linear time constants "
                 f"(5 to 3600 s); unstable: k_I above the Routh bound there, the loop diverges")
    lines += [f"note: {n}" for n in notes]
    if out is not None:
        lines.append(f"wrote {out}")
    return "\n".join(lines)
