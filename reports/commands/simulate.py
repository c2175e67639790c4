"""``kitune simulate``: nonlinear closed-loop runs of the paper's experiments."""


import numpy as np

from ...symbolic import OptionError
from ...symbolic.errors import format_value
from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ..export import FIGURE_SUFFIXES, write_figure, write_json, write_table
from ..options import add_gain, add_out, add_sampling, controller_from, float_list, \
    gain_or_tuned, out_path, refuse_unused
from ..tables import format_table

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "simulate"
HELP = "nonlinear closed-loop runs of the paper's experiments"


def add_arguments(sub):
    """The gain, the scenario and its settings, and ``--out``."""
    from ...tuning.simulate import SCENARIOS
    add_gain(sub, what="integral gain (default: what kitune tune gives)")
    sub.add_argument("--scenario", choices=SCENARIOS, default="step")
    sub.add_argument("--target-deg", type=float_list, metavar="LIST",
                     help="step target [deg] (step: one, default 60; steps: a list, default the "
                     "paper's 20,...,100 inside the tunable range; payload: one, default 90)")
    sub.add_argument("--theta0-deg", type=float,
                     help="initial angle at rest [deg] (default 5, or the sine's low end)")
    sub.add_argument("--duration", type=float,
                     help="run length [s] (default ten time constants, or 3 periods)")
    sub.add_argument("--output-rate", type=float,
                     help="output samples per second [Hz] (default min(1000, 20000/duration))")
    add_sampling(sub)
    sub.add_argument("--no-saturation", action="store_true",
                     help="do not clamp the control to its range ([0, 1] for u)")
    sub.add_argument("--no-antiwindup", action="store_true",
                     help="keep integrating while u is saturated")
    sub.add_argument("--low-deg", type=float, help="sine low end [deg] (default 40)")
    sub.add_argument("--high-deg", type=float, help="sine high end [deg] (default 80)")
    sub.add_argument("--period", type=float, help="sine period [s] (default 5)")
    sub.add_argument("--payloads", type=float_list, metavar="LIST",
                     help="payload scenario tip loads [kg] (default 0,0.2,0.4,0.6,0.8)")
    sub.add_argument("--hold-start", type=float,
                     help="hold: start of the manual stop [s] (default one period)")
    sub.add_argument("--hold-duration", type=float,
                     help="hold: length of the manual stop [s] (default 2)")
    add_out(sub)


def run(args, params):
    """The scenario's runs, their metrics, and the file."""
    from ...tuning.simulate import SimulationSettings, linear_step_info, run_scenario
    tracking = ("sine", "hold")
    refuse_unused(args, {"--low-deg": tracking, "--high-deg": tracking, "--period": tracking,
                         "--payloads": ("payload",), "--hold-start": ("hold",),
                         "--hold-duration": ("hold",)},
                  args.scenario, "--scenario")
    out = out_path(args)
    model = build_actuator_model()
    controller = controller_from(args, params)
    k_i, notes = gain_or_tuned(args, model, params, "simulate", controller,
                               prove=False)
    settings = SimulationSettings.for_controller(controller, saturation=not args.no_saturation,
                                                 antiwindup=not args.no_antiwindup)
    result = run_scenario(model, params, args.scenario, k_i, settings=settings,
                          **_scenario_options(args))
    notes += result.notes
    if out is not None:
        _write(out, result)
    data = {**result.to_dict(), "notes": notes}
    if out is not None:
        data["file"] = str(out)
    metrics = [r.metrics.to_dict() for r in result.runs]
    if result.runs and result.runs[0].reference.kind == "step":
        # the linearised closed loop's step information beside the nonlinear metrics
        for run, m, entry in zip(result.runs, metrics, data["runs"]):
            linear = linear_step_info(model, params, run)
            entry["linear"] = linear
            m.update({f"linear_{k}": v for k, v in linear.items() if k != "peak"})
    keys = [k for k in metrics[0] if any(m[k] is not None for m in metrics)]
    rows = [[r.label] + [m[k] for k in keys] for r, m in zip(result.runs, metrics)]
    text = (f"{params.name}: {result.scenario} at {format_gain(k_i, result.gain_scale, 6)}\n"
            + format_table(["run"] + [_metric_header(k) for k in keys], rows,
                           align=["<"] + [">"] * len(keys))
            + "".join(f"\nwarning: {w}" for w in result.warnings)
            + "".join(f"\nnote: {n}" for n in notes)
            + (f"\nwrote {out}" if out is not None else ""))
    return data, text


def _scenario_options(args):
    kwargs = dict(theta0_deg=args.theta0_deg, period=5.0 if args.period is None else args.period,
                  hold_duration=2.0 if args.hold_duration is None else args.hold_duration,
                  hold_start=args.hold_start, duration=args.duration,
                  output_rate=args.output_rate)
    if args.target_deg is not None:
        kwargs.update(_targets(args.scenario, args.target_deg))
    if args.payloads is not None:
        kwargs["payloads"] = args.payloads
    if args.low_deg is not None or args.high_deg is not None:
        lo = 40.0 if args.low_deg is None else args.low_deg
        hi = 80.0 if args.high_deg is None else args.high_deg
        if not lo < hi:
            raise OptionError(f"--low-deg {format_value(lo)} must be below --high-deg "
                              f"{format_value(hi)}")
        kwargs["sines_deg"] = ((lo, hi),)
    if args.duration is not None and not args.duration > 0:
        raise OptionError(f"--duration={format_value(args.duration)} s must be positive")
    return kwargs


def _targets(scenario, targets):
    """``--target-deg`` as the keyword its scenario takes."""
    if scenario == "steps":
        return {"targets_deg": targets}
    if scenario in ("sine", "hold"):
        raise OptionError(f"--target-deg is for the step scenarios; --scenario {scenario} "
                          f"tracks a sine: give --low-deg and --high-deg")
    if len(targets) != 1:
        raise OptionError(f"--target-deg takes one angle for --scenario {scenario}, got "
                          f"{len(targets)}; --scenario steps takes a list")
    return {"target_deg" if scenario == "step" else "payload_target_deg": targets[0]}


def _metric_header(key):
    for suffix, unit in (("_deg_s", "deg s"), ("_deg", "deg"), ("_pct", "%"), ("_s", "s")):
        if key.endswith(suffix):
            return f"{key[:-len(suffix)]} [{unit}]"
    return key


def _write(out, result):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from ..figures import plot_simulation
        write_figure(plot_simulation(result)[0].figure, out)
    elif suffix == ".json":
        write_json(out, result.to_dict())
    else:
        sampled = result.runs[0].command is not None
        rows = np.vstack([np.column_stack([np.full(r.t.size, j), r.t, r.theta_deg,
                                           r.theta_ref_deg, r.u]
                                          + ([r.command] if sampled else []))
                          for j, r in enumerate(result.runs)])
        units = result.to_dict(series=False)["units"]
        # sampled: u acts on the muscles (after the delay and the valve), the command is what
        # the controller sent at the last sample, what a rig logs and `kitune fit` reads as u
        write_table(out, ["run [index]", "t [s]", "theta [deg]", "theta_ref [deg]",
                          f"u [{units['u']}]"] + ([f"command [{units['u']}]"] if sampled
                                                  else []),
                    rows, command=f"simulate --scenario {result.scenario}",
                    meta={"actuator": result.actuator["name"],
                          "digest": result.actuator["digest"],
                          f"k_i [{units['k_i']}]": result.k_i, "method": "cvodes" if
                          result.runs[0].settings.sample_time == 0 else
                          "sampled (RK4, or cvodes for long periods)",
                          "runs": [r.label for r in result.runs]})
