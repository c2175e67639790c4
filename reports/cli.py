"""The ``kitune`` command line: parse, compute, print or write; nothing else."""

import argparse
import json
import math
import sys

import numpy as np

from ..symbolic import ActuatorError, ConfigError, InfeasibleError, preset_descriptions, \
    resolve_params, to_toml
from ..symbolic.dimensioning import dimension_insertion
from ..symbolic.model import POINT_QUANTITIES, build_actuator_model
from ..symbolic.statics import check_theta, open_loop_equilibria, reachable_range

from .export import DATA_SUFFIXES, FIGURE_SUFFIXES, check_output_path, write_figure, \
    write_json, write_table
from .tables import format_number, format_table

__all__ = ["main"]

_MODEL_KEYS = ("length_ab", "shortening", "moment_arm", "eps_biceps", "eps_triceps",
               "force_biceps", "force_triceps", "f", "g", "df", "dg", "torque", "stiffness",
               "u_eq", "u_eq_gravity", "tau_gravity", "stiffness_eff", "k_lim", "k_lim_gravity")


class _Parser(argparse.ArgumentParser):
    """argparse with a two-line error message and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n"
                         f"Try '{self.prog} --help'.\n")
        raise SystemExit(2)


def _float_list(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers, e.g. 20,60,100") from None
    return values


def _common(sub):
    sub.add_argument("--preset", metavar="NAME",
                     help="start from a named preset (default bonnaud2015-fig6; see 'kitune presets')")
    sub.add_argument("--config", metavar="FILE", help="TOML parameter file (see 'kitune show')")
    sub.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="SECTION.KEY=VALUE",
                     help="override one parameter, e.g. --set dynamics.viscous=0.5 (repeatable)")
    sub.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _cmd_presets(args, params):
    items = [{"name": n, "description": d} for n, d in preset_descriptions()]
    text = format_table(["preset", "description"], [[i["name"], i["description"]] for i in items])
    return {"presets": items}, text


def _cmd_show(args, params):
    return params.to_dict(), to_toml(params).rstrip("\n")


def _cmd_model(args, params):
    theta = check_theta("--theta-deg", args.theta_deg, params)
    u = args.u
    if not 0.0 <= u <= 1.0:
        raise ConfigError(f"--u={format_number(u)} is outside the activation range [0, 1]")
    model = build_actuator_model()
    values = model.evaluate(_MODEL_KEYS, theta, params, u=u)
    points = []
    for k in range(theta.size):
        point = {"theta_deg": float(args.theta_deg[k])}
        point.update({key: float(values[key][k]) for key in _MODEL_KEYS})
        points.append(point)
    headers = ["quantity", "unit"] + [f"{format_number(p['theta_deg'])} deg" for p in points]
    rows = [[key, POINT_QUANTITIES[key]] + [p[key] for p in points] for key in _MODEL_KEYS]
    text = (f"{params.name}: model at u = {format_number(u)} (torque and muscle forces); "
            f"k_lim without gravity, k_lim_gravity with it\n" + format_table(headers, rows))
    return {"actuator": params.name, "u": u, "points": points}, text


def _cmd_range(args, params):
    rr = reachable_range(params)
    eq = open_loop_equilibria(params, args.u)
    items = [{"u": float(u), "theta_eq_deg": float(t), "where": w}
             for u, t, w in zip(eq.u, eq.theta_eq_deg, eq.where)]
    text = (f"{params.name}: reachable range (0, {rr.theta_max_deg:.4g}] deg, limited by the "
            f"{rr.limited_by}\nopen-loop equilibria of the static torque (no gravity):\n"
            + format_table(["u [-]", "theta_eq [deg]", "where"],
                           [[i["u"], i["theta_eq_deg"], i["where"]] for i in items]))
    out = {"actuator": params.name, "theta_max_deg": rr.theta_max_deg,
           "limited_by": rr.limited_by, "equilibria": items}
    return out, text


def _cmd_dimension(args, params):
    eps_max = params.biceps.eps_max if args.eps_max is None else args.eps_max
    rr = reachable_range(params)
    if args.theta_max_deg is not None:
        theta_max_deg = args.theta_max_deg
    else:  # the actuator's own range if the biceps sets it, else the paper's 145 deg
        theta_max_deg = rr.theta_max_deg if rr.limited_by == "biceps" else 145.0
    l0a = [params.biceps.l0 / params.geometry.a] if args.l0a is None else args.l0a
    dim = dimension_insertion(l0a, eps_max, theta_max_deg)
    rows = [{"l0a": float(a), "ba": float(b), "theta_ext_deg": float(t), "tmax_norm": float(m)}
            for a, b, t, m in zip(dim.l0a, dim.ba, dim.theta_ext_deg, dim.tmax_norm)]
    text = (f"insertion b/a for theta_max = {format_number(theta_max_deg)} deg with the biceps "
            f"fully contracted (eps_max = {format_number(eps_max)})\n"
            + format_table(["l0/a [-]", "b/a [-]", "theta_ext [deg]", "T_max/(a F_max) [-]"],
                           [list(r.values()) for r in rows]))
    out = {"eps_max": eps_max, "theta_max_deg": theta_max_deg, "rows": rows}
    return out, text


def _k_i(value, option="--k-i"):
    if value is None or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{option}={format_number(value)} 1/(rad s) must be positive "
                          f"(the integral gain, for the normalised activation u)")
    return value


def _range_deg(name, pair, params):
    lo, hi = pair
    if not lo < hi:
        raise ConfigError(f"{name} {format_number(lo)} {format_number(hi)}: the range is empty "
                          f"or inverted; give LO < HI in deg")
    check_theta(name, [lo, hi], params)
    return lo, hi


def _count(name, n, lo=2):
    if n < lo:
        raise ConfigError(f"{name}={n} must be at least {lo}")
    return n


def _load(args, params):
    extra = {}
    if getattr(args, "inertia", None) is not None:
        lo = params.dynamics.inertia
        if not args.inertia >= lo:
            raise ConfigError(f"--inertia={format_number(args.inertia)} kg m^2 is below the link's "
                              f"own inertia dynamics.inertia={format_number(lo)} kg m^2 (a load "
                              f"can only add inertia)")
        extra["inertia"] = args.inertia
    if getattr(args, "payload", None) is not None:
        if not args.payload >= 0:
            raise ConfigError(f"--payload={format_number(args.payload)} kg must be >= 0")
        extra["payload_mass"] = args.payload
    return extra


def _out_path(args, allowed):
    if args.out is None:
        return None
    return check_output_path(args.out, allowed)


def _cmd_margins(args, params):
    from ..tuning.margins import margin_sweep
    k_i = _k_i(args.k_i)
    out = _out_path(args, FIGURE_SUFFIXES + DATA_SUFFIXES)
    theta = check_theta("--theta-deg", args.theta_deg, params)
    sweep = margin_sweep(build_actuator_model(), params, theta, k_i, method=args.method,
                         disk=args.disk, **_load(args, params))
    points = []
    for j, deg in enumerate(args.theta_deg):
        point = {"theta_deg": float(deg), "gain_margin": float(sweep.gain_margin[j]),
                 "phase_margin_deg": float(sweep.phase_margin_deg[j]),
                 "delay_margin_s": float(sweep.delay_margin[j]),
                 "crossover_rad_s": float(sweep.crossover[j]),
                 "poles": [[float(p.real), float(p.imag)] for p in sweep.poles[j]],
                 "damping_min": float(sweep.damping_min[j]),
                 "decay_rate": float(sweep.decay_rate[j]), "stable": bool(sweep.stable[j]),
                 "unstable_for_all": bool(sweep.unstable_for_all[j]),
                 "k_lim": float(sweep.k_lim[j])}
        if sweep.disk_margin is not None:
            point["disk_margin"] = float(sweep.disk_margin[j])
        points.append(point)
    if out is not None:
        _write_margins(out, sweep, points)
    rows = [[p["theta_deg"], p["gain_margin"], 20 * math.log10(p["gain_margin"])
             if p["gain_margin"] > 0 else None, p["phase_margin_deg"], p["delay_margin_s"],
             p["crossover_rad_s"], p["damping_min"], p["decay_rate"],
             "no k_I > 0" if p["unstable_for_all"] else ("yes" if p["stable"] else "NO")]
            for p in points]
    text = (f"{params.name}: loop margins at k_I = {format_number(k_i)} 1/(rad s) "
            f"({sweep.method})\n"
            + format_table(["theta [deg]", "GM [-]", "GM [dB]", "PM [deg]", "delay margin [s]",
                            "crossover [rad/s]", "damping min [-]", "decay [1/s]", "stable"],
                           rows))
    if out is not None:
        text += f"\nwrote {out}"
    result = {"actuator": params.name, "k_i": k_i, "method": sweep.method, "points": points}
    if out is not None:
        result["file"] = str(out)
    return result, text


def _write_margins(out, sweep, points):
    if out.suffix.lower() in FIGURE_SUFFIXES:
        from .figures import plot_margin_sweep
        axes = plot_margin_sweep(sweep)
        write_figure(axes[0].figure, out)
    elif out.suffix.lower() == ".json":
        write_json(out, {"points": points})
    else:
        keys = ["theta_deg", "gain_margin", "phase_margin_deg", "delay_margin_s",
                "crossover_rad_s", "damping_min", "decay_rate", "stable", "unstable_for_all"]
        write_table(out, keys, [[float(p[k]) for k in keys] for p in points])


def _cmd_map(args, params):
    from ..tuning.stability_map import theta_inertia_map, theta_k_map, theta_payload_map
    model = build_actuator_model()
    theta_max = reachable_range(params).theta_max_deg
    lo, hi = args.theta_range_deg or (min(5.0, theta_max / 2), theta_max)
    lo, hi = _range_deg("--theta-range-deg", (lo, hi), params)
    n_theta = _count("--n-theta", args.n_theta)
    n_y = _count("--n-y", args.n_y)
    if n_theta * n_y > 10**7:
        raise ConfigError(f"--n-theta {n_theta} × --n-y {n_y} = {n_theta * n_y:.3g} grid points, "
                          f"more than the limit of 1e7")
    out = _out_path(args, FIGURE_SUFFIXES + DATA_SUFFIXES)
    theta = np.deg2rad(np.linspace(lo, hi, n_theta))
    tuning = params.tuning
    gm = tuning.gain_margin if args.gain_margin is None else args.gain_margin
    pm = tuning.phase_margin_deg if args.phase_margin_deg is None else args.phase_margin_deg
    if args.kind == "theta-k":
        mark = None if args.k_i is None else _k_i(args.k_i)
        if mark is None:  # draw the gain kitune tune gives, when there is one
            from ..tuning.optimise import choose_integral_gain, tuning_domain
            try:
                mark = choose_integral_gain(model, params, tuning_domain(params),
                                            _default_requirements(params), verify=False).k_i
            except ActuatorError:
                mark = None
        if args.k_range is None:
            k_lim = model.evaluate("k_lim_gravity", theta, params)
            top = 3 * float(np.max(k_lim)) if np.max(k_lim) > 0 else 1.0
            k_lo, k_hi = top * 1e-7, top
            if mark is not None:  # keep the gain's line in view
                k_lo = min(k_lo, mark / 10)
        else:
            k_lo, k_hi = args.k_range
            if not 0 < k_lo < k_hi:
                raise ConfigError(f"--k-range {format_number(k_lo)} {format_number(k_hi)}: give "
                                  f"0 < LO < HI in 1/(rad s)")
        smap = theta_k_map(model, params, theta, np.geomspace(k_lo, k_hi, n_y), k_mark=mark,
                           **_load(args, params))
    elif args.kind == "theta-inertia":
        i_link = params.dynamics.inertia
        i_max = args.inertia_max or max(tuning.inertia_max, 5 * i_link)
        if not i_max > i_link:
            raise ConfigError(f"--inertia-max={format_number(i_max)} kg m^2 must exceed the link's "
                              f"own inertia dynamics.inertia={format_number(i_link)} kg m^2")
        smap = theta_inertia_map(model, params, theta, np.linspace(i_link, i_max, n_y),
                                 gain_margin=gm, phase_margin_deg=pm)
    else:
        m_max = params.payload.mass_max if args.payload_max is None else args.payload_max
        if not m_max > 0:
            raise ConfigError(f"payload mass range [0, {format_number(m_max)}] kg is empty: set "
                              f"--payload-max or payload.mass_max > 0")
        smap = theta_payload_map(model, params, theta, np.linspace(0.0, m_max, n_y),
                                 gain_margin=gm, phase_margin_deg=pm)
    if out is not None:
        _write_map(out, smap)
    summary = smap.summary()
    summary["actuator"] = params.name
    if out is not None:
        summary["file"] = str(out)
    rows = [[k, v["unit"], v["min"], v["max"]] for k, v in
            list(summary["fields"].items()) + list(summary["lines"].items())]
    grid = " × ".join(f"{n} {k}" for k, n in summary["grid"].items())
    text = (f"{params.name}: {smap.kind} map on {grid} points\n"
            + format_table(["field", "unit", "min", "max"], rows))
    if out is not None:
        text += f"\nwrote {out}"
    return summary, text


def _write_map(out, smap):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from .figures import map_figure
        write_figure(map_figure(smap), out)
    elif suffix == ".json":
        write_json(out, smap.to_dict())
    else:
        header, rows = smap.to_rows()
        units = {smap.x.name: smap.x.unit, smap.y.name: smap.y.unit, **smap.units}
        write_table(out, [f"{h} [{units[h]}]" for h in header], rows)


def _cmd_rootlocus(args, params):
    from ..tuning.rlocus import root_locus_sweep
    k_i = None if args.k_i is None else _k_i(args.k_i)
    out = _out_path(args, FIGURE_SUFFIXES + DATA_SUFFIXES)
    theta = check_theta("--theta-deg", args.theta_deg, params)
    sweep = root_locus_sweep(build_actuator_model(), params, theta, k_i=k_i, **_load(args, params))
    items = []
    for j, deg in enumerate(args.theta_deg):
        item = {"theta_deg": float(deg), "k_lim": float(sweep.k_lim[j]),
                "k_cross": None if np.isnan(sweep.k_cross[j]) else float(sweep.k_cross[j]),
                "unstable_for_all": bool(sweep.unstable_for_all[j]),
                "n_gains": int(sweep.gains.shape[1])}
        if sweep.marked is not None:
            item["poles_at_k_i"] = [[float(p.real), float(p.imag)] for p in sweep.marked[j]]
        items.append(item)
    if out is not None:
        _write_rootlocus(out, sweep, items)
    rows = [[i["theta_deg"], i["k_lim"], i["k_cross"] if i["k_cross"] is not None else "-",
             "no k_I > 0 is stable" if i["unstable_for_all"] else ""] for i in items]
    text = (f"{params.name}: root loci in k_I; the loci cross the imaginary axis at k_cross\n"
            + format_table(["theta [deg]", "k_lim [1/(rad s)]", "k_cross [1/(rad s)]", "note"],
                           rows, align=[">", ">", ">", "<"]))
    if out is not None:
        text += f"\nwrote {out}"
    result = {"actuator": params.name, "k_i": k_i, "angles": items}
    if out is not None:
        result["file"] = str(out)
    return result, text


def _write_rootlocus(out, sweep, items):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from .figures import plot_root_loci
        write_figure(plot_root_loci(sweep).figure, out)
        return
    n, m, b = sweep.loci.shape
    rows = np.column_stack([
        np.repeat(sweep.theta_deg, m * b), np.repeat(sweep.gains.ravel(), b),
        np.tile(np.arange(b), n * m), sweep.loci.ravel().real, sweep.loci.ravel().imag])
    if suffix == ".json":
        write_json(out, {"angles": items, "columns": ["theta_deg", "k_i", "branch", "re", "im"],
                         "rows": rows.tolist()})
    else:
        write_table(out, ["theta_deg [deg]", "k_i [1/(rad s)]", "branch [-]", "re [1/s]",
                          "im [rad/s]"], rows)


def _cmd_tune(args, params):
    from ..tuning.optimise import choose_integral_gain, tuning_domain
    from ..tuning.settings import Requirements
    t = params.tuning
    req = Requirements(
        gain_margin=t.gain_margin if args.gain_margin is None else args.gain_margin,
        phase_margin_deg=t.phase_margin_deg if args.phase_margin_deg is None
        else args.phase_margin_deg,
        damping_min=t.damping_min if args.damping_min is None else args.damping_min,
        decay_rate_min=t.decay_rate_min if args.decay_rate_min is None else args.decay_rate_min)
    domain = tuning_domain(params, theta_range_deg=args.theta_range_deg,
                           inertia_max=args.inertia_max, payload_max=args.payload_max)
    res = choose_integral_gain(build_actuator_model(), params, domain, req,
                               objective=args.objective)
    out = tune_summary(res, params)
    return out, _tune_text(out, params)


def tune_summary(res, params):
    """The JSON object of ``kitune tune`` for a TuningResult."""
    out = {"actuator": params.name, "k_i": res.k_i, "objective": res.objective,
           "requirements": res.requirements.as_dict(), "domain": res.domain.as_dict(),
           "k_range": list(res.k_range), "worst_theta_deg": res.worst_theta_deg,
           "worst_inertia": res.worst_inertia}
    if res.domain.kind == "payload":
        out["worst_payload"] = res.worst_y
    out.update(binding=res.binding, margins_at_worst=res.margins_at_worst,
               verified=res.verified, settling_time_s_worst=res.settling_time_s_worst,
               converged=res.converged, message=res.message,
               search_time_s=res.search_time_s, n_evaluations=res.n_evaluations)
    if params.controller.p_max_bar is not None:
        out["k_i_bar"] = res.k_i * params.controller.p_max_bar
    return out


def _tune_text(out, params):
    lines = [f"k_I = {out['k_i']:.6g} 1/(rad s)"
             + (f" = {out['k_i_bar']:.6g} bar/(rad s)" if "k_i_bar" in out else "")
             + f"   ({out['objective']}, {params.name})"]
    req = out["requirements"]
    dom = out["domain"]
    load = (f"I in [{dom['inertia_min']:.4g}, {dom['inertia_max']:.4g}] kg m^2"
            if dom["kind"] == "inertia" else
            f"tip payload in [0, {dom['payload_max']:.4g}] kg")
    lines.append(f"safe for theta in [{dom['theta_min_deg']:.4g}, {dom['theta_max_deg']:.4g}] deg "
                 f"and {load}; requirements GM >= {req['gain_margin']:g} "
                 f"({req['gain_margin_db']:.3g} dB), PM >= {req['phase_margin_deg']:g} deg, "
                 f"damping >= {req['damping_min']:g}, decay >= {req['decay_rate_min']:g} 1/s")
    lines.append(f"admissible gains everywhere: [{out['k_range'][0]:.4g}, "
                 f"{out['k_range'][1]:.4g}] 1/(rad s); binding: {out['binding']}")
    m = {k: v + 0.0 for k, v in out["margins_at_worst"].items()}  # no "-0"
    worst = [["worst case", "theta", f"{out['worst_theta_deg']:.4g}", "deg"],
             ["", "inertia (total)", f"{out['worst_inertia']:.4g}", "kg m^2"]]
    if "worst_payload" in out:
        worst.append(["", "payload", f"{out['worst_payload']:.4g}", "kg"])
    worst += [["margins there", "gain margin", f"{m['gain_margin']:.4g}", "-"],
              ["", "phase margin", f"{m['phase_margin_deg']:.4g}", "deg"],
              ["", "delay margin", f"{m['delay_margin_s']:.4g}", "s"],
              ["", "least damping", f"{m['damping_min']:.4g}", "-"],
              ["", "decay rate", f"{m['decay_rate']:.4g}", "1/s"],
              ["", "settling time 4/decay", f"{out['settling_time_s_worst']:.4g}", "s"]]
    v = out["verified"]
    if v is not None:
        worst += [[f"verified ({v['grid_points']} points)", "min gain margin",
                   f"{v['min_gain_margin']:.4g}", "-"],
                  ["python-control", "min phase margin", f"{v['min_phase_margin_deg']:.4g}", "deg"],
                  ["", "min damping", f"{v['min_damping']:.4g}", "-"],
                  ["", "min decay rate", f"{v['min_decay_rate']:.4g}", "1/s"],
                  ["", "all requirements met", "yes" if v["all_met"] else "NO", ""]]
    lines.append(format_table(["", "quantity", "value", "unit"], worst,
                              align=["<", "<", ">", "<"]))
    if not out["converged"]:
        lines.append("note: a local refinement did not converge; the grid value was kept")
    return "\n".join(lines)


def _cmd_simulate(args, params):
    from ..tuning.simulate import SimulationSettings, run_scenario
    out = _out_path(args, FIGURE_SUFFIXES + DATA_SUFFIXES)
    model = build_actuator_model()
    notes = []
    if args.k_i is None:
        from ..tuning.optimise import choose_integral_gain, tuning_domain
        try:
            res = choose_integral_gain(model, params, tuning_domain(params),
                                       _default_requirements(params), verify=False)
        except InfeasibleError as err:
            raise InfeasibleError(f"no --k-i given, and kitune tune finds no gain: {err}; "
                                  f"give --k-i to simulate anyway") from err
        k_i = res.k_i
        notes.append(f"k_I = {k_i:.6g} 1/(rad s) from kitune tune (max-gain, defaults of "
                     f"[tuning]); give --k-i to choose another")
    else:
        k_i = _k_i(args.k_i)
    settings = SimulationSettings(saturation=not args.no_saturation,
                                  antiwindup=not args.no_antiwindup,
                                  dry_friction=args.dry_friction, sample_time=args.sample_time)
    kwargs = dict(theta0_deg=args.theta0_deg, period=args.period, hold_duration=args.hold_duration,
                  hold_start=args.hold_start, duration=args.duration,
                  output_rate=args.output_rate, settings=settings)
    if args.target_deg is not None:
        kwargs["target_deg" if args.scenario == "step" else "payload_target_deg"] = args.target_deg
    if args.payloads is not None:
        kwargs["payloads"] = args.payloads
    if args.low_deg is not None or args.high_deg is not None:
        lo = 40.0 if args.low_deg is None else args.low_deg
        hi = 80.0 if args.high_deg is None else args.high_deg
        if not lo < hi:
            raise ConfigError(f"--low-deg {format_number(lo)} must be below --high-deg "
                              f"{format_number(hi)}")
        kwargs["sines_deg"] = ((lo, hi),)
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration={format_number(args.duration)} s must be positive")
    result = run_scenario(model, params, args.scenario, k_i, **kwargs)
    notes += result.notes
    notes.append("saturation " + ("on" if settings.saturation else "off") + ", anti-windup "
                 + ("on" if settings.antiwindup and settings.saturation else "off")
                 + f", dry friction {settings.dry_friction:g} N m, controller "
                 + (f"sampled every {settings.sample_time:g} s" if settings.sample_time > 0
                    else "continuous"))
    if out is not None:
        _write_simulation(out, result)
    runs = [{"label": r.label, "t": r.t.tolist(), "theta_deg": r.theta_deg.tolist(),
             "theta_ref_deg": r.theta_ref_deg.tolist(), "u": r.u.tolist(), "metrics": r.metrics,
             "theta0_deg": math.degrees(r.theta0), "payload_mass": r.payload_mass}
            for r in result.runs]
    obj = {"actuator": params.name, "scenario": result.scenario, "k_i": k_i, "notes": notes,
           "runs": runs}
    if out is not None:
        obj["file"] = str(out)
    keys = sorted({k for r in result.runs for k in r.metrics})
    rows = [[r.label] + [r.metrics.get(k) for k in keys] for r in result.runs]
    text = (f"{params.name}: {result.scenario} at k_I = {k_i:.6g} 1/(rad s)\n"
            + format_table(["run"] + [_metric_header(k) for k in keys], rows,
                           align=["<"] + [">"] * len(keys))
            + "".join(f"\nnote: {n}" for n in notes)
            + (f"\nwrote {out}" if out is not None else ""))
    return obj, text


def _metric_header(key):
    for suffix, unit in (("_deg_s", "deg s"), ("_deg", "deg"), ("_pct", "%"), ("_s", "s")):
        if key.endswith(suffix):
            return f"{key[:-len(suffix)]} [{unit}]"
    return key


def _default_requirements(params):
    from ..tuning.settings import Requirements
    t = params.tuning
    return Requirements(t.gain_margin, t.phase_margin_deg, t.damping_min, t.decay_rate_min)


def _write_simulation(out, result):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from .figures import plot_simulation
        write_figure(plot_simulation(result)[0].figure, out)
        return
    if suffix == ".json":
        write_json(out, {"scenario": result.scenario, "k_i": result.k_i, "runs": [
            {"label": r.label, "t": r.t.tolist(), "theta_deg": r.theta_deg.tolist(),
             "theta_ref_deg": r.theta_ref_deg.tolist(), "u": r.u.tolist(), "metrics": r.metrics}
            for r in result.runs]})
        return
    rows = np.vstack([np.column_stack([np.full(r.t.size, j), r.t, r.theta_deg, r.theta_ref_deg,
                                       r.u]) for j, r in enumerate(result.runs)])
    write_table(out, ["run [index]", "t [s]", "theta [deg]", "theta_ref [deg]", "u [-]"], rows)


def _cmd_report(args, params):
    import time

    from ..tuning.optimise import tuning_domain

    from .pdf import build_report, write_report
    out = check_output_path(args.output, (".pdf",), option="-o")
    tuning_domain(params)  # refuse a bad [tuning] section before any work
    start = time.perf_counter()

    def progress(text):
        if not args.quiet:
            sys.stderr.write(f"[{time.perf_counter() - start:5.1f} s] {text}\n")
    version = _version()
    pages, summary = build_report(params, version=version, simulate=not args.no_simulation,
                                  progress=progress)
    progress(f"writing {len(pages)} pages")
    write_report(out, pages, title=f"kitune report: {params.name}",
                 subject="Static model, stability, robust integral gain and simulated responses "
                 "of an antagonistic artificial-muscle joint", version=version)
    obj = {"file": str(out), "pages": len(pages), "actuator": params.name, **summary}
    return obj, str(out)


_COMMANDS = {
    "presets": (_cmd_presets, "list the named parameter presets"),
    "show": (_cmd_show, "print the resolved parameters as TOML (reads back with --config)"),
    "model": (_cmd_model, "static torque, stiffness and stability bound at given angles"),
    "range": (_cmd_range, "reachable joint range and open-loop equilibria theta_eq(u)"),
    "dimension": (_cmd_dimension, "biceps insertion b/a for a wanted range (paper Fig. 5)"),
    "margins": (_cmd_margins, "gain, phase and delay margins, poles and damping across angles"),
    "map": (_cmd_map, "stability map over angle × gain, × inertia or × tip payload"),
    "rootlocus": (_cmd_rootlocus, "root loci in k_I across angles"),
    "tune": (_cmd_tune, "the k_I safe over the joint range and load range, with margins"),
    "simulate": (_cmd_simulate, "nonlinear closed-loop runs of the paper's experiments"),
    "report": (_cmd_report, "one PDF from the geometry to the tuned, simulated loop"),
}


def _build_parser():
    parser = _Parser(prog="kitune", description="Analysis and integral-gain tuning of joints "
                     "driven by antagonistic artificial muscles.")
    parser.add_argument("--version", action="version", version=f"kitune {_version()}")
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                 parser_class=_Parser)
    for name, (_, help_text) in _COMMANDS.items():
        sub = subs.add_parser(name, help=help_text, description=help_text)
        _common(sub)
        if name == "model":
            sub.add_argument("--theta-deg", type=_float_list, default=[20, 40, 60, 80, 100, 120, 140],
                             metavar="LIST", help="joint angles [deg], comma-separated "
                             "(default 20,40,...,140)")
            sub.add_argument("--u", type=float, default=1.0,
                             help="biceps activation for torque and forces [-] (default 1)")
        elif name == "range":
            sub.add_argument("--u", type=_float_list, default=[0.2, 0.4, 0.6, 0.8, 1.0],
                             metavar="LIST", help="activations [-] for the equilibria "
                             "(default 0.2,0.4,0.6,0.8,1)")
        elif name == "dimension":
            sub.add_argument("--eps-max", type=float, help="maximum contraction ratio [-] "
                             "(default: the biceps' eps_max)")
            sub.add_argument("--theta-max-deg", type=float, help="wanted joint range [deg] "
                             "(default: the actuator's reachable range)")
            sub.add_argument("--l0a", type=_float_list, metavar="LIST",
                             help="biceps l0/a values [-] (default: the actuator's own)")
        elif name in ("margins", "rootlocus"):
            sub.add_argument("--k-i", type=float, required=name == "margins", metavar="K",
                             help="integral gain [1/(rad s)]" + ("" if name == "margins"
                                                                 else " to mark on the loci"))
            sub.add_argument("--theta-deg", type=_float_list,
                             default=[20, 40, 60, 80, 100, 120, 140], metavar="LIST",
                             help="joint angles [deg] (default 20,40,...,140)")
            _load_options(sub)
            if name == "margins":
                sub.add_argument("--method", choices=["python-control", "closed-form"],
                                 default="python-control",
                                 help="python-control's stability_margins (default) or the "
                                 "vectorised closed form")
                sub.add_argument("--disk", action="store_true",
                                 help="also the disk margin (python-control, slower)")
            _out_option(sub)
        elif name == "map":
            sub.add_argument("--kind", required=True,
                             choices=["theta-k", "theta-inertia", "theta-payload"])
            sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                             help="joint angles [deg] (default 5 to the reachable limit)")
            sub.add_argument("--n-theta", type=int, default=121, help="angles (default 121)")
            sub.add_argument("--n-y", type=int, default=160,
                             help="points on the second axis (default 160)")
            sub.add_argument("--k-i", type=float, metavar="K",
                             help="theta-k: gain to draw [1/(rad s)] (default: what kitune "
                             "tune gives)")
            sub.add_argument("--k-range", type=float, nargs=2, metavar=("LO", "HI"),
                             help="theta-k: gain range [1/(rad s)] (default 3·max k_lim down "
                             "seven decades)")
            sub.add_argument("--inertia-max", type=float, metavar="I",
                             help="theta-inertia: largest inertia [kg m^2] (default "
                             "max(tuning.inertia_max, 5 × dynamics.inertia))")
            sub.add_argument("--payload-max", type=float, metavar="M",
                             help="theta-payload: largest tip load [kg] (default payload.mass_max)")
            _requirement_options(sub, extended=False)
            _load_options(sub, payload=False)
            _out_option(sub)
        elif name == "tune":
            sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                             help="joint range [deg] (default tuning.theta_min_deg, "
                             "tuning.theta_max_deg)")
            sub.add_argument("--inertia-max", type=float, metavar="I",
                             help="largest inertia [kg m^2] (default tuning.inertia_max)")
            sub.add_argument("--payload-max", type=float, metavar="M",
                             help="tune over tip payloads 0..M kg at payload.distance instead")
            _requirement_options(sub, extended=True)
            sub.add_argument("--objective", choices=["max-gain", "max-decay"], default="max-gain",
                             help="largest safe gain (default) or fastest worst-case decay")
        elif name == "simulate":
            sub.add_argument("--k-i", type=float, metavar="K",
                             help="integral gain [1/(rad s)] (default: what kitune tune gives)")
            sub.add_argument("--scenario", choices=["step", "steps", "payload", "sine", "hold"],
                             default="step")
            sub.add_argument("--target-deg", type=float,
                             help="step target [deg] (default 60; payload: 90)")
            sub.add_argument("--theta0-deg", type=float,
                             help="initial angle at rest [deg] (default 5, or the sine's low end)")
            sub.add_argument("--duration", type=float,
                             help="run length [s] (default ten time constants, or 3 periods)")
            sub.add_argument("--output-rate", type=float,
                             help="output samples per second [Hz] (default min(1000, 20000/duration))")
            sub.add_argument("--sample-time", type=float, default=0.0,
                             help="sampled controller period with zero-order hold [s] (0: continuous)")
            sub.add_argument("--dry-friction", type=float, default=0.0,
                             help="Coulomb friction torque [N m]")
            sub.add_argument("--no-saturation", action="store_true", help="do not clamp u to [0, 1]")
            sub.add_argument("--no-antiwindup", action="store_true",
                             help="keep integrating while u is saturated")
            sub.add_argument("--low-deg", type=float, help="sine low end [deg] (default 40)")
            sub.add_argument("--high-deg", type=float, help="sine high end [deg] (default 80)")
            sub.add_argument("--period", type=float, default=5.0, help="sine period [s] (default 5)")
            sub.add_argument("--payloads", type=_float_list, metavar="LIST",
                             help="payload scenario tip loads [kg] (default 0,0.2,0.4,0.6,0.8)")
            sub.add_argument("--hold-start", type=float,
                             help="hold: start of the manual stop [s] (default one period)")
            sub.add_argument("--hold-duration", type=float, default=2.0,
                             help="hold: length of the manual stop [s] (default 2)")
            _out_option(sub)
        elif name == "report":
            sub.add_argument("-o", "--output", default="report.pdf", metavar="FILE.pdf",
                             help="where to write the PDF (default report.pdf)")
            sub.add_argument("--no-simulation", action="store_true",
                             help="leave out the simulated responses")
            sub.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return parser


def _requirement_options(sub, extended):
    options = [("--gain-margin", "G", "gain margin, ratio", "gain_margin"),
               ("--phase-margin-deg", "P", "phase margin [deg]", "phase_margin_deg")]
    if extended:
        options += [("--damping-min", "Z", "damping ratio [-]", "damping_min"),
                    ("--decay-rate-min", "A", "decay rate [1/s]", "decay_rate_min")]
    for flag, metavar, what, key in options:
        sub.add_argument(flag, type=float, metavar=metavar,
                         help=f"required {what} (default tuning.{key})")


def _load_options(sub, payload=True):
    sub.add_argument("--inertia", type=float, metavar="I",
                     help="link inertia instead of dynamics.inertia [kg m^2]")
    if payload:
        sub.add_argument("--payload", type=float, metavar="M",
                         help="tip payload at payload.distance [kg]")


def _out_option(sub):
    sub.add_argument("--out", metavar="FILE",
                     help="write a figure (.png .pdf .svg) or the data (.csv .json)")


def _version():
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("kitune")
    except PackageNotFoundError:
        return "unknown"


def _dumps(obj):
    return json.dumps(obj, indent=2, allow_nan=False, default=_json_default)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def main(argv=None):
    """Run the command line; returns the exit code (0 ok, 2 bad input, 1 internal error).

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    prog = f"kitune {args.command}"
    handler = _COMMANDS[args.command][0]
    try:
        params = resolve_params(args.preset, args.config, args.overrides)
        obj, text = handler(args, params)
        output = _dumps(obj) if args.json else text
    except ActuatorError as err:
        sys.stderr.write(f"{prog}: error: {err}\n")
        return 2
    except Exception as err:  # an internal error: say so, without a traceback
        sys.stderr.write(f"{prog}: internal error: {type(err).__name__}: {err}\n"
                         f"Please report this with the command that caused it.\n")
        return 1
    sys.stdout.write(output + "\n")
    return 0
