"""``kitune map``: stability maps over angle × gain, × inertia or × tip payload."""

import numpy as np

from ...symbolic import ActuatorError, OptionError
from ...symbolic.errors import check_count, check_interval, format_value
from ...symbolic.model import build_actuator_model, check_points
from ...symbolic.statics import check_theta_range, reachable_range
from ..export import FIGURE_SUFFIXES, write_figure, write_json, write_table
from ..options import add_gain, add_load, add_out, add_requirements, add_sampling, \
    controller_from, gain_or_tuned, load_columns, out_path, refuse_unused, \
    requirements_from
from ..tables import format_table

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "map"
HELP = "stability map over angle × gain, × inertia or × tip payload"


def add_arguments(sub):
    """``--kind``, the grid, the gain or load range, requirements, load and ``--out``."""
    from ...tuning.maps import MAP_KINDS
    sub.add_argument("--kind", required=True, choices=MAP_KINDS)
    sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                     help="joint angles [deg] (default 5 to the reachable limit)")
    sub.add_argument("--n-theta", type=int, default=121, help="angles (default 121)")
    sub.add_argument("--n-y", type=int, default=160,
                     help="points on the second axis (default 160)")
    add_gain(sub, what="theta-k: gain to draw (default: what kitune tune gives)")
    sub.add_argument("--k-range", type=float, nargs=2, metavar=("LO", "HI"),
                     help="theta-k: gain range [1/(rad s)] (default 3·max k_lim down seven "
                     "decades)")
    sub.add_argument("--inertia-max", type=float, metavar="I",
                     help="theta-inertia: largest inertia [kg m^2] (default "
                     "tuning.inertia_max, or 5 × dynamics.inertia)")
    sub.add_argument("--payload-max", type=float, metavar="M",
                     help="theta-payload: largest tip load [kg] (default payload.mass_max)")
    add_requirements(sub, extended=False)
    add_load(sub, payload=False)
    add_sampling(sub)
    add_out(sub)


def run(args, params):
    """The map, its summary, and the file."""
    refuse_unused(args, {"--k-i": ("theta-k",), "--k-i-bar": ("theta-k",),
                         "--k-range": ("theta-k",),
                         "--inertia": ("theta-k",), "--inertia-max": ("theta-inertia",),
                         "--payload-max": ("theta-payload",),
                         "--gain-margin": ("theta-inertia", "theta-payload"),
                         "--phase-margin-deg": ("theta-inertia", "theta-payload")},
                  args.kind, "--kind")
    theta_max = reachable_range(params).theta_max_deg
    lo, hi = args.theta_range_deg or (min(5.0, theta_max / 2), theta_max)
    check_theta_range("--theta-range-deg", lo, hi, params)
    n_theta = check_count("--n-theta", args.n_theta, 2)
    n_y = check_count("--n-y", args.n_y, 2)
    check_points(n_theta * n_y, f"--n-theta {n_theta} × --n-y {n_y}")
    out = out_path(args)
    theta = np.deg2rad(np.linspace(lo, hi, n_theta))
    controller = controller_from(args, params)
    smap = {"theta-k": _theta_k, "theta-inertia": _theta_inertia,
            "theta-payload": _theta_payload}[args.kind](args, params, theta, n_y,
                                                        _sampled(args, params, controller,
                                                                 theta))
    if out is not None:
        _write(out, smap)
    summary = smap.to_dict(values=False)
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


def _tuned_gain(args, model, params, controller=None):
    """``--k-i``, or the gain kitune tune recommends with the [tuning] defaults for the loop
    as configured (``gain_or_tuned``), or None when there is none."""
    try:
        return gain_or_tuned(args, model, params, "draw the map", controller, prove=False)[0]
    except ActuatorError:  # no gain to draw: the map is still worth seeing
        return None


def _sampled(args, params, controller, theta):
    """The sampled controller, its Ts checked against the loop at the tuned gain; or None."""
    if not controller.sampled:
        return None
    from ...tuning.analysis import operating_loop
    from ...tuning.sampled import check_sample_time
    model = build_actuator_model()
    k = _tuned_gain(args, model, params)
    if k is not None:
        check_sample_time(controller, [operating_loop(model, params, t, k)
                                       for t in (theta[0], theta[-1])])
    return controller


def _theta_k(args, params, theta, n_y, controller):
    from ...tuning.maps import theta_k_map
    model = build_actuator_model()
    mark = _tuned_gain(args, model, params, controller)
    if args.k_range is None:
        k_lim = model.evaluate("k_lim_gravity", theta, params)
        top = 3 * float(np.max(k_lim)) if np.max(k_lim) > 0 else 1.0
        k_lo, k_hi = top * 1e-7, top
        if mark is not None:  # keep the gain's line in view
            k_lo = min(k_lo, mark / 10)
    else:
        unit = params.pressure.gain_scale.unit
        k_lo, k_hi = check_interval("--k-range", *args.k_range, unit)
        if k_lo <= 0:
            raise OptionError(f"--k-range {format_value(k_lo)} {format_value(k_hi)}: the gains "
                              f"must be positive, 0 < LO < HI in {unit}")
    return theta_k_map(model, params, theta, np.geomspace(k_lo, k_hi, n_y), k_mark=mark,
                       inertia=load_columns(args)["inertia"], controller=controller)


def _theta_inertia(args, params, theta, n_y, controller):
    from ...tuning.maps import theta_inertia_map
    i_link = params.dynamics.inertia
    if args.inertia_max is None:
        i_max = params.inertia_max()[0]
    else:
        i_max = params.check_inertia(args.inertia_max, "--inertia-max")
        if not i_max > i_link:
            raise OptionError(f"--inertia-max={format_value(i_max)} kg m^2 must exceed the "
                              f"link's own inertia dynamics.inertia={format_value(i_link)} "
                              f"kg m^2 for a map")
    req = requirements_from(args, params)
    return theta_inertia_map(build_actuator_model(), params, theta,
                             np.linspace(i_link, i_max, n_y), gain_margin=req.gain_margin,
                             phase_margin_deg=req.phase_margin_deg, controller=controller)


def _theta_payload(args, params, theta, n_y, controller):
    from ...tuning.maps import theta_payload_map
    m_max = params.payload.mass_max if args.payload_max is None else args.payload_max
    if not m_max > 0:
        raise OptionError(f"payload mass range [0, {format_value(m_max)}] kg is empty: set "
                          f"--payload-max or payload.mass_max > 0")
    req = requirements_from(args, params)
    return theta_payload_map(build_actuator_model(), params, theta,
                             np.linspace(0.0, m_max, n_y), gain_margin=req.gain_margin,
                             phase_margin_deg=req.phase_margin_deg, controller=controller)


def _write(out, smap):
    suffix = out.suffix.lower()
    if suffix in FIGURE_SUFFIXES:
        from ..figures import map_figure
        write_figure(map_figure(smap), out)
    elif suffix == ".json":
        write_json(out, smap.to_dict())
    else:
        header, rows = smap.to_rows()
        units = {smap.x.name: smap.x.unit, smap.y.name: smap.y.unit, **smap.units}
        s = smap.settings
        write_table(out, [f"{h} [{units[h]}]" for h in header], rows,
                    command=f"map --kind {smap.kind}",
                    meta={"actuator": s["actuator"]["name"], "digest": s["actuator"]["digest"],
                          **{k: v for k, v in s.items() if k != "actuator"},
                          "method": "closed-form"})
