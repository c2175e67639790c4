"""``kitune fit``: parameters of the model fitted to logged responses, with their intervals."""

import pathlib

from ...symbolic import OptionError
from ...symbolic.model import build_actuator_model
from ...symbolic.params import fitted_toml
from ..export import FIGURE_SUFFIXES, check_output_path, write_atomic, write_figure, write_json
from ..options import add_gain, add_sampling, controller_from, gain_from, save_path
from ..tables import format_number, format_table

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "fit"
HELP = "fit model parameters to logged responses (CSV): estimates, 95 % intervals, residuals"


def add_arguments(sub):
    """The logs, ``--free``, ``--init``, the controller's gain and period, ``--save``, ``--out``."""
    sub.add_argument("logs", nargs="+", metavar="LOG.csv",
                     help="logged responses: columns t [s], theta_deg, and u (the control "
                     "applied) or theta_ref_deg (the reference; then give --k-i), or a CSV "
                     "of kitune simulate --out (one log per run)")
    sub.add_argument("--free", required=True, metavar="KEY[,KEY...]",
                     help="parameters to fit, by their TOML names, e.g. "
                     "dynamics.viscous,dynamics.inertia; on a joint with dry friction also "
                     "its levels (dynamics.coulomb, dynamics.stiction, ...), fitted on the "
                     "stick-slip simulator from logs that start at rest")
    sub.add_argument("--init", action="append", default=[], metavar="KEY=VALUE",
                     help="start a free parameter here instead of its current value "
                     "(repeatable)")
    add_gain(sub, what="the controller's gain, for logs with theta_ref_deg")
    add_sampling(sub)
    sub.add_argument("--save", metavar="FILE.toml",
                     help="write a config with the fitted values (intervals as comments) "
                     "that reads back with --config; an existing file is not overwritten")
    sub.add_argument("--out", metavar="FILE",
                     help="write the measured and fitted responses (.png .pdf .svg) or the "
                     "fit (.json)")
    sub.add_argument("--tune", action="store_true",
                     help="then tune k_I on the fitted model, robust over the estimates' 95 %% "
                     "intervals, for the loop as configured (as kitune tune --uncertain; "
                     "requirements of [tuning])")


def _init(items):
    out = {}
    for item in items:
        key, _, text = item.partition("=")
        try:
            out[key.strip()] = float(text)
        except ValueError:  # no "=" leaves no number either
            raise OptionError(f"--init {item!r}: expected KEY=NUMBER, e.g. --init "
                              f"dynamics.inertia=0.05") from None
    return out


def run(args, params):
    """Read the logs, fit, and print the estimates with their intervals and correlations."""
    from ...tuning.identify import fit_parameters, read_logs
    free = [k.strip() for k in args.free.split(",") if k.strip()]
    init = _init(args.init)
    save = save_path(args)
    out = None if args.out is None else check_output_path(args.out, FIGURE_SUFFIXES + (".json",))
    logs = [log for path in args.logs for log in read_logs(path)]
    controller = controller_from(args, params)
    if (args.sample_time is not None and all(lg.kind == "u" for lg in logs)
            and not (controller.delay or controller.valve_tau)):
        raise OptionError("--sample-time has no effect on logs of u without a delay or a valve "
                          "lag (the commands are held between samples either way): leave it "
                          "out, or give the rig's --delay and --valve-tau")
    result = fit_parameters(build_actuator_model(), params, logs, free, init=init,
                            k_i=gain_from(args, params), controller=controller)
    data = result.to_dict()
    if save is not None:
        comments = {k: f"fitted ± {e.stderr:.3g} (1 s.e.), 95 % [{e.ci95[0]:.6g}, "
                       f"{e.ci95[1]:.6g}]" for k, e in result.estimates.items()}
        header = [f"kitune fit of {params.name} to {', '.join(lg['name'] for lg in result.logs)}"
                  f" ({result.n_samples} samples); residual RMS "
                  f"{', '.join(f'{r:.3g}' for r in result.rms_deg)} deg"]
        text = fitted_toml(params, {k: e.value for k, e in result.estimates.items()}, comments,
                           header)
        write_atomic(save, lambda tmp: pathlib.Path(tmp).write_text(text, encoding="utf-8"))
        data["saved"] = str(save)
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, data)
        else:
            from ..figures import plot_fit
            write_figure(plot_fit(result)[0].figure, out)
        data["file"] = str(out)
    tuned_text = ""
    if args.tune:
        tuned, tuned_text = _robust(result, controller)
        data["tuning"] = tuned
    rows = [[k, format_number(e.value), format_number(e.stderr),
             f"[{format_number(e.ci95[0])}, {format_number(e.ci95[1])}]", e.unit,
             format_number(e.initial)] for k, e in result.estimates.items()]
    keys = list(result.estimates)
    corr = [[k] + [f"{v:+.3f}" for v in row] for k, row in zip(keys, result.correlation)]
    logs_rows = [[lg["name"], lg["kind"], lg["n_samples"], format_number(lg["duration_s"]),
                  format_number(lg["rms_deg"]), format_number(lg["residuals"]["noise_deg"]),
                  format_number(lg["residuals"]["p_value"]),
                  "yes" if lg["residuals"]["adequate"] else "NO"] for lg in result.logs]
    text = (f"{params.name}: {result.message}, {result.n_samples} samples\n"
            + format_table(["parameter", "estimate", "std. error", "95 % interval", "unit",
                            "start"], rows)
            + "\n\ncorrelation\n" + format_table([""] + keys, corr)
            + "\n\n" + format_table(["log", "kind", "samples", "duration [s]",
                                     "residual RMS [deg]", "noise [deg]", "whiteness p",
                                     "model fits"], logs_rows)
            + "".join(f"\nwarning: {_inadequate(lg)}" for lg in result.logs
                      if not lg["residuals"]["adequate"])
            + "".join(f"\nnote: {lg['name']}: {n}" for lg in result.logs for n in lg["notes"])
            + (f"\n\n{tuned_text}" if tuned_text else "")
            + (f"\nwrote {save}" if save is not None else "")
            + (f"\nwrote {out}" if out is not None else ""))
    return data, text


def _inadequate(log):
    """What a log's residual check says when the model does not describe it."""
    from ...tuning.identify import NOISE_RATIO, WHITENESS_LEVEL
    r = log["residuals"]
    why = []
    if r["p_value"] < WHITENESS_LEVEL:
        why.append(f"its residuals are not white (Ljung-Box Q = {r['ljung_box_q']:.4g} over "
                   f"{r['lags']} lags, p = {r['p_value']:.2g} < {WHITENESS_LEVEL:g})")
    if r["rms_over_noise"] > NOISE_RATIO:
        why.append(f"their RMS is {r['rms_over_noise']:.3g} times the noise the log shows "
                   f"({r['noise_deg']:.3g} deg; at most {NOISE_RATIO:g})")
    return (f"{log['name']}: the model does not describe this log: {' and '.join(why)}; the "
            f"intervals above assume white residuals of the log's noise and are too narrow: "
            f"free the parameters that differ, or check the log")


def _robust(result, controller):
    """The gain robust over the 95 % intervals (each clipped to its valid range) for the loop
    as configured: the sampled loop's too for a sampled controller. Friction levels are not
    part of the linear loop: with only those fitted, the fitted joint's own tuning."""
    from ...symbolic.params import PARAMETERS
    from ...tuning.design import Requirements, UncertainBox, tune_loop, tuning_domain
    from .tune import box_text, loop_tuning_text, proof_text, robust_text, sampled_text
    params = result.params
    box = {k: v for k, v in result.intervals().items() if PARAMETERS[k].uncertain}
    res = tune_loop(build_actuator_model(), params, tuning_domain,
                    Requirements.from_params(params), controller=controller,
                    uncertain=UncertainBox(box) if box else None)
    dry = [k for k in result.estimates if k not in box]
    note = (f"\n{', '.join(dry)}: dry friction, not part of the linear loop's margins; check "
            f"the gain for hunting with kitune hunt" if dry else "")
    if not box:
        return res.to_dict(), loop_tuning_text(res, params.name) + note
    text = robust_text(res.continuous)
    if res.sampled is not None:
        text = (f"{sampled_text(res.sampled, controller, res.continuous.k_i, res.gain_scale)}"
                f"\n{box_text(res.sampled_box, res.continuous.box)}the continuous loop: {text}")
    return res.to_dict(), text + "\n" + proof_text(res, params.name) + note
