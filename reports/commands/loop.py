"""``kitune loop``: the loop at an operating point as a control engineer looks at it."""

import math

import numpy as np

from ...symbolic import OptionError
from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ..export import FIGURE_SUFFIXES, WRITER, check_output_path, version, write_atomic, \
    write_figure, write_json
from ..options import add_angles, add_gain, add_load, add_sampling, controller_from, \
    gain_or_tuned, load_columns
from ..tables import format_number, format_table

__all__ = ["LOOP", "NAME", "HELP", "PLOTS"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "loop"
HELP = "the loop at given angles: Bode, Nyquist, Nichols or step plots, every crossover, export"
#: The views ``--plot`` draws, with python-control's own plotting.
PLOTS = ("bode", "nyquist", "nichols", "step")
#: The most samples a sampled step view simulates.
_MAX_STEP_SAMPLES = 1_000_000


def add_arguments(sub):
    """``--theta-deg``, the gain, the load, ``--method``, ``--plot`` with ``--out``,
    ``--export``."""
    from .margins import add_method
    add_angles(sub, tunable=True)
    add_gain(sub, what="integral gain (default: what kitune tune gives)")
    add_load(sub)
    add_method(sub)
    add_sampling(sub)
    sub.add_argument("--plot", metavar="VIEW",
                     help=f"draw the loop: {' | '.join(PLOTS)} (with --out; angles overlaid)")
    sub.add_argument("--out", metavar="FILE", help="the plot's file (.png .pdf .svg)")
    sub.add_argument("--export", metavar="FILE",
                     help="the loop as a transfer function and a state-space model: .json "
                     "(every angle; one angle: its fields at the top), or .mat for MATLAB (one "
                     "angle); the sampled loop in z with --sample-time")


def _check(args):
    if args.plot is not None and args.plot not in PLOTS:
        from ...symbolic.errors import did_you_mean
        raise OptionError(f"--plot {args.plot!r} is not one of {', '.join(PLOTS)}"
                          f"{did_you_mean(args.plot, PLOTS)}")
    if (args.plot is None) != (args.out is None):
        raise OptionError("--plot and --out go together: --plot VIEW --out FILE")
    out = None if args.out is None else check_output_path(args.out, FIGURE_SUFFIXES)
    export = None if args.export is None else check_output_path(args.export, (".json", ".mat"),
                                                                "--export")
    return out, export


def run(args, params):
    """Every crossover and the stability margin at each angle; the plot and the export."""
    from .margins import analysed
    out, export = _check(args)
    model = build_actuator_model()
    k_i, notes = gain_or_tuned(args, model, params, "draw the loop",
                               controller_from(args, params), prove=False)
    loads = load_columns(args)
    res = analysed(args, params, k_i, method=args.method)
    loops, margins, controller, sampled = res.loops, res.every, res.controller, res.sampled
    # the headline margins are the sweep's, as `kitune margins` gives them
    data = res.to_dict(models=True)
    data["notes"] = notes + data["notes"]
    points = data["points"]
    if export is not None:
        _export(export, model, loops, params, k_i, loads, controller)
        data["export"] = str(export)
    if out is not None:
        write_figure(_plot(args.plot, loops, margins, params, controller, sampled), out)
        data["file"] = str(out)
    rows = [[format_number(p["theta_deg"]),
             ", ".join(format_number(w) for w in m.gain_crossovers_rad_s) or "-",
             ", ".join(format_number(w) for w in m.phase_crossovers_rad_s) or "-",
             format_number(p["gain_margin"]), format_number(p["phase_margin_deg"]),
             format_number(p["delay_margin_s"]), format_number(m.stability_margin),
             format_number(m.ms), "yes" if p["stable"] else "NO"]
            for p, m in zip(points, margins)]
    text = (f"{params.name}: the loop L(s) = k_I f/(I s^3 + f_v s^2 + S_eff s) at "
            f"{format_gain(k_i, params.pressure.gain_scale, 6)}\n"
            + format_table(["theta [deg]", "gain crossovers [rad/s]",
                            "phase crossovers [rad/s]", "GM [-]", "PM [deg]",
                            "delay margin [s]", "sm [-]", "Ms [-]", "stable"], rows))
    if sampled is not None:
        text += (f"\nsampled at {controller.describe()} (zero-order hold, exact; crossovers "
                 f"below the Nyquist frequency {math.pi / controller.sample_time:.4g} rad/s):\n"
                 + format_table(["theta [deg]", "gain crossovers [rad/s]",
                                 "phase crossovers [rad/s]", "GM [-]", "PM [deg]",
                                 "delay margin [s]", "sm [-]", "Ms [-]",
                                 "spectral radius [-]", "stable"],
                                [[format_number(p["theta_deg"]),
                                  ", ".join(format_number(w) for w in sm.gain_crossovers_rad_s)
                                  or "-",
                                  ", ".join(format_number(w) for w in sm.phase_crossovers_rad_s)
                                  or "-", format_number(sm.gain_margin),
                                  format_number(sm.phase_margin_deg),
                                  format_number(sm.delay_margin_s),
                                  format_number(sm.stability_margin), format_number(sm.ms),
                                  format_number(sm.spectral_radius),
                                  "yes" if sm.stable else "NO"]
                                 for p, sm in zip(points, sampled)]))
    text += ("".join(f"\nnote: {n}" for n in notes)
             + (f"\nwrote {export}" if export is not None else "")
             + (f"\nwrote {out}" if out is not None else ""))
    return data, text


def _export(path, model, loops, params, k_i, loads, controller):
    """The loops as models: a JSON file with every angle (one angle: its fields at the top),
    or a MATLAB file with one."""
    head = {"actuator": params.identity(), "k_i": k_i,
            "k_i_unit": params.pressure.gain_scale.unit, **{k: v for k, v in loads.items()}}
    if path.suffix.lower() == ".json":
        every = [_models(model, op, params, k_i, loads, controller) for op in loops]
        write_json(path, {**head, **every[0]} if len(every) == 1 else {**head, "loops": every})
        return
    if len(loops) > 1:
        raise OptionError(f"--export {path}: a MATLAB file holds the loop at one angle; give "
                          f"one with --theta-deg (got {len(loops)}), or export .json for "
                          f"every angle")
    from scipy.io import savemat
    content = {**head, **_models(model, loops[0], params, k_i, loads, controller)}
    mat = {k: (np.array(v, dtype=float) if isinstance(v, list) else v) for k, v in content.items()
           if k not in ("actuator", "dt", "sampling") and v is not None}
    mat.update(written_by=f"{WRITER} {version()}", actuator=params.name, digest=params.digest,
               dt=np.array([]) if content["dt"] is None else content["dt"])
    if controller.sampled:
        mat.update({k: v for k, v in controller.summary().items()})
    write_atomic(path, lambda tmp: savemat(tmp, mat))


def _models(model, op, params, k_i, loads, controller):
    """The loop at one angle: ``theta_deg``, ``num``, ``den``, ``dt``, ``A``-``D`` (and the
    sampling)."""
    from ...tuning.analysis import lti as _lti
    content = {"theta_deg": math.degrees(op.theta)}
    if controller.sampled:
        from ...tuning.sampled import SampledLoop, sampled_polynomials
        models = _lti.loop_models(SampledLoop.at(op, controller).python_control()[0])
        # num and den from the closed form, without the rounding of a state-space conversion
        polys = sampled_polynomials(model, params, [op.theta], k_i, controller, **loads)
        num = list(np.trim_zeros(polys.num[0], "f"))
        models.update(num=[float(v) for v in num], den=[float(v) for v in polys.den[0]])
        content.update(sampling=controller.summary(), **models)
    else:
        content.update(_lti.loop_models(op.loop))
    return content


def _plot(view, loops, margins, params, controller, sampled):
    from ...tuning.analysis import lti as _lti
    labels = [f"θ = {math.degrees(op.theta):g}°" for op in loops]
    every = sampled if sampled is not None else margins
    # the frequencies around every crossover, so that the margins python-control marks are
    # the loop's own (its default range can miss a crossover at low frequency)
    marks = [w for m in every for w in m.gain_crossovers_rad_s + m.phase_crossovers_rad_s]
    omega = np.geomspace(min(marks) / 30, max(marks) * 30, 2000) if marks else None
    if sampled is not None:
        from ...tuning.sampled import SampledLoop
        systems = [SampledLoop.at(op, controller).python_control() for op in loops]
        nyquist = math.pi / controller.sample_time
        if omega is not None:
            omega = omega[omega < nyquist * (1 - 1e-6)]
    else:
        systems = [(op.loop, op.closed_loop) for op in loops]
    if view == "step":
        fig = _step_figure(loops, labels, [t for _, t in systems], controller)
    else:
        import matplotlib.pyplot as plt
        plt.figure()  # python-control draws into the current figure: a fresh one
        fig = _lti.plot_loops(view, [lp for lp, _ in systems], labels, omega)
        if view == "bode" and sampled is not None:
            _mark_sampled(fig, sampled)
    fig.set_size_inches(7.5, 5.5)
    gain = format_gain(loops[0].k_i, params.pressure.gain_scale, 4)
    where = f"\nsampled at {controller.describe()}" if sampled is not None else ""
    fig.suptitle(f"{params.name}: {view} at {gain}{where}", fontsize=9)
    return fig


def _mark_sampled(fig, sampled):
    """The sampled loop's exact crossovers on python-control's Bode axes, with the margins."""
    mag, phase = fig.axes[0], fig.axes[1]
    for i, sm in enumerate(sampled):
        colour = f"C{i}"
        for w in sm.gain_crossovers_rad_s:
            for ax in (mag, phase):
                ax.axvline(w, color=colour, ls=":", lw=0.9)
        for w in sm.phase_crossovers_rad_s:
            for ax in (mag, phase):
                ax.axvline(w, color=colour, ls="--", lw=0.9)
    mag.text(0.02, 0.04, "\n".join(f"GM {sm.gain_margin:.3g} at {sm.phase_crossover_rad_s:.3g} "
                                    f"rad/s (--), PM {sm.phase_margin_deg:.3g}° (:)"
                                    for sm in sampled),
             transform=mag.transAxes, fontsize=7, va="bottom",
             bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.9})


def _step_figure(loops, labels, closed, controller):
    import matplotlib.pyplot as plt
    from ...tuning.analysis import lti as _lti
    decays = [-max(p.real for p in _lti.closed_loop_poles(op.loop)) for op in loops]
    end = max(10.0 / d if d > 0 else 100.0 for d in decays)
    if controller.sampled:
        ts = controller.sample_time
        count = int(math.ceil(end / ts)) + 1
        if count > _MAX_STEP_SAMPLES:
            raise OptionError(f"--plot step: the sampled step view would take {count} samples "
                              f"of Ts = {ts:g} s to show {end:.4g} s; at most "
                              f"{_MAX_STEP_SAMPLES}: draw the continuous loop, or a longer "
                              f"sample time")
        t = np.arange(count) * ts
    else:
        t = np.linspace(0, end, 2000)
    fig, ax = plt.subplots(layout="constrained")
    for system, label in zip(closed, labels):
        y, info = _lti.step_with_info(system, t)
        ax.plot(t, y, drawstyle="steps-post" if controller.sampled else "default",
                label=f"{label}: overshoot {info['Overshoot']:.2g} %, settling "
                f"{info['SettlingTime']:.3g} s")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("θ / θ_d step, linearised closed loop [-]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
