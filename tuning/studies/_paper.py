"""The paper's claims set against the model: one row per claim, with what kitune finds, whether
it agrees, and for each disagreement the factor on a parameter that would make the model agree.

The claims are Bonnaud et al. 2015's (docs/model.md, "What the paper shows"): the static
figures (Fig. 4-6, the reach) and the rig's experiments at the gains the paper used, in
bar/(rad s). The experiments are replayed by the nonlinear simulation; the sensitivities solve
a linear proxy of each claim (a settling time 4/decay rate, a damping ratio, a tracking gain
|T(jω)|, or the static quantity itself) for one parameter at a time — a sensitivity, not a fit.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ...symbolic import ActuatorError, apply_overrides, preset
from ...symbolic.dimensioning import dimension_insertion
from ...symbolic.results import GainScale, Result, format_gain
from ...symbolic.statics import reachable_range, tunable_range
from ..simulate import PAPER_PAYLOADS, PAPER_SINES_DEG, PAPER_TARGETS_DEG, \
    SimulationSettings, run_scenario

__all__ = ["PAPER_GAINS_BAR", "Sensitivity", "PaperClaim", "PaperComparison", "paper_comparison"]

#: The gains of the paper's experiments [bar/(rad s)]: steps and loads, the lower gain of
#: Fig. 8.c, and the sine tracking and manual stop.
PAPER_GAINS_BAR = {"steps": 0.005, "lower": 0.004, "sine": 0.025}
#: Factors tried on a parameter, both ways from 1.
FACTOR_RANGE = (1e-3, 1e3)
#: Above this overshoot a step response is called oscillating [%].
OSCILLATING_PCT = 5.0
_PAPER_TORQUE = 35.0      # Fig. 4: N m at u = 1
_PAPER_RATIO = 0.14       # b/a of the rig
_PAPER_REACH = (145.0, 120.0)


@dataclass(frozen=True)
class Sensitivity(Result):
    """The factor on one parameter (or a group scaled together) that makes a claim's proxy
    meet its target, the others as they are.

    Attributes
    ----------
    parameter : str
        ``"k_I"``, or TOML names joined by ``" & "``.
    factor : float or None
        The factor nearest 1 that meets the target; None if none in ``FACTOR_RANGE`` does [-].
    value : str
        The parameter's value after the factor (empty if none).
    closest : float or None
        Without such a factor: the proxy's value closest to the target over the range [the
        proxy's unit].
    closest_factor : float or None
        Where it is [-].
    """

    parameter: str
    factor: float | None
    value: str = ""
    closest: float | None = None
    closest_factor: float | None = None

    def describe(self, unit=""):
        """The factor in words: ``"×14 (biceps.viscous = 1.4e+03)"`` or what came closest.

        Parameters
        ----------
        unit : str
            The proxy's unit, after the closest value (e.g. ``" s"``).

        Returns
        -------
        str
        """
        if self.factor is not None:
            return f"{self.parameter} ×{self.factor:.3g} ({self.value})"
        if self.closest is None:
            return f"{self.parameter}: no factor in [{FACTOR_RANGE[0]:g}, {FACTOR_RANGE[1]:g}]"
        return (f"{self.parameter}: none; closest {_num(self.closest)}{unit} at "
                f"×{self.closest_factor:.3g}")


@dataclass(frozen=True)
class PaperClaim(Result):
    """One claim of the paper against the model.

    Attributes
    ----------
    key : str
        Short name (``"torque"``, ``"steps_time"``, ...).
    paper : str
        The claim, in words.
    kitune : str
        What kitune finds on this actuator, in words with the numbers.
    agrees : bool
        Whether the model agrees within the stated tolerance.
    tolerance : str
        What counts as agreeing.
    values : dict
        The numbers behind ``kitune``.
    proxy : str
        What the sensitivities solve for (empty when the claim agrees).
    to_agree : tuple of Sensitivity
        One factor per candidate parameter (empty when the claim agrees).
    proxy_unit : str
        The proxy's unit.
    """

    key: str
    paper: str
    kitune: str
    agrees: bool
    tolerance: str
    values: dict
    proxy: str = ""
    to_agree: tuple = ()
    proxy_unit: str = ""

    def to_agree_text(self):
        """The sensitivities in words, one per candidate."""
        return [s.describe(self.proxy_unit) for s in self.to_agree]


@dataclass(frozen=True)
class PaperComparison(Result):
    """The paper's claims set against one actuator's model.

    Attributes
    ----------
    actuator : dict
        ``ActuatorParams.identity()``.
    claims : tuple of PaperClaim
        One per claim, in the paper's order.
    runs : dict of str to ScenarioResult
        The simulated experiments at the paper's gains (``steps``, ``loads``, ``lower``,
        ``sine``, ``hold``).
    notes : tuple of str
        What was assumed.
    gain_scale : GainScale
        The gain's unit and pressure scale.
    """

    actuator: dict
    claims: tuple
    runs: dict = field(repr=False)
    notes: tuple = ()
    gain_scale: GainScale | None = None

    def to_dict(self):
        """The claims and notes, and the runs' metrics (not their time series).

        Returns
        -------
        dict
        """
        return {"actuator": self.actuator, "claims": [c.to_dict() for c in self.claims],
                "agreeing": sum(c.agrees for c in self.claims), "of": len(self.claims),
                "runs": {k: r.to_dict(series=False) for k, r in self.runs.items()},
                "notes": list(self.notes),
                "gain_scale": None if self.gain_scale is None else self.gain_scale.to_dict()}


def paper_comparison(model, params):
    """Set the paper's claims against an actuator with a pressure scale.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator; ``pressure.p_max_bar`` is needed, for the paper's gains in bar/(rad s).

    Returns
    -------
    PaperComparison

    Raises
    ------
    ActuatorError
        Without a pressure scale.
    """
    scale = params.pressure.gain_scale
    if scale.bar is None:
        raise ActuatorError("the paper's gains are in bar/(rad s): comparing with the paper "
                            "needs a pressure scale, pressure.p_max_bar")
    gains = {k: v / scale.bar for k, v in PAPER_GAINS_BAR.items()}
    ctx = _Context(model, params, gains)
    sine = _sine(ctx)
    claims = (_torque(ctx), _ratio(ctx), _reach(ctx), _k_lim(ctx), *_steps(ctx), *_loads(ctx),
              _lower(ctx), sine, _stop(ctx, sine.agrees), *_friction(ctx))
    notes = (f"the paper's gains {', '.join(f'{v:g}' for v in PAPER_GAINS_BAR.values())} "
             f"bar/(rad s) are {', '.join(f'{v:.4g}' for v in gains.values())} {scale.unit} "
             f"here", *ctx.notes,
             f"sensitivities: one parameter (or group) scaled at a time by a factor in "
             f"[{FACTOR_RANGE[0]:g}, {FACTOR_RANGE[1]:g}], the factor nearest 1 that meets the "
             f"claim's linear proxy; none means no factor in that range does")
    return PaperComparison(params.identity(), claims, ctx.runs, notes, scale)


class _Context:
    """The actuator, its gains and the simulated runs, shared by the claims."""

    def __init__(self, model, params, gains):
        self.model, self.params, self.gains = model, params, gains
        self.runs, self.notes = {}, []
        if params.controller.sampled:
            self.notes.append(f"the runs use the continuous controller the paper analyses, not "
                              f"the configured one ({params.controller.describe()})")
        tr = tunable_range(params)
        self.lo, self.hi = tr.theta_lo_deg, tr.theta_hi_deg

    def run(self, key, scenario, gain, **kwargs):
        if key not in self.runs:
            # the continuous controller the paper analyses, whatever [controller] says
            result = run_scenario(self.model, self.params, scenario, self.gains[gain],
                                  settings=SimulationSettings(), **kwargs)
            self.runs[key] = result
            self.notes += [f"{key}: {n}" for n in result.notes if "left out" in n or "moved" in n]
            starts = sorted({f"{math.degrees(r.theta0):.3g}°" for r in result.runs})
            self.notes.append(f"{key} runs start at rest at {', '.join(starts)}")
        return self.runs[key]

    def evaluate(self, names, theta_deg, vary, k_i, payload=0.0):
        """Quantities at angles × factors: ``vary`` columns and ``k_i`` per factor."""
        theta = np.deg2rad(np.atleast_1d(np.asarray(theta_deg, dtype=float)))
        n = max([np.size(k_i)] + [np.size(v) for v in vary.values()])
        cols = {k: np.repeat(np.broadcast_to(v, n), theta.size) for k, v in vary.items()}
        cols["payload_mass"] = np.full(n * theta.size, payload)
        k = np.repeat(np.broadcast_to(k_i, n), theta.size)
        out = self.model.evaluate(names, np.tile(theta, n), self.params, k_i=k, vary=cols,
                                  check=False)
        return {name: v.reshape(n, theta.size, *v.shape[1:]) for name, v in out.items()}


def _value(params, key):
    section, name = key.split(".")
    return getattr(getattr(params, section), name)


def _sensitivities(ctx, proxy, target, candidates, gain=None):
    """For each candidate, the factor nearest 1 with proxy(vary, k_i) = target.

    ``proxy`` maps the ``vary`` columns (TOML names -> values per factor) and the gains per
    factor to one value per factor; ``"k_I"`` scales ``ctx.gains[gain]``.
    """
    xs = np.geomspace(*FACTOR_RANGE, 97)
    out = []
    for keys in candidates:
        base = {k: _value(ctx.params, k) for k in keys if k != "k_I"}
        k0 = ctx.gains[gain] if gain else 1.0

        def gap(x, keys=keys, base=base, k0=k0):
            x = np.atleast_1d(x)
            vary = {k: b * x for k, b in base.items()}
            k_i = k0 * x if "k_I" in keys else np.full(x.size, k0)
            with np.errstate(all="ignore"):
                return proxy(vary, k_i) - target
        g = gap(xs)
        sign = np.sign(g)
        cross = np.flatnonzero(np.isfinite(g[:-1]) & np.isfinite(g[1:])
                               & (sign[:-1] * sign[1:] < 0))
        name = " & ".join(keys)
        if cross.size == 0:
            finite = np.flatnonzero(np.isfinite(g))
            if finite.size == 0:
                out.append(Sensitivity(name, None))
                continue
            j = finite[np.argmin(np.abs(g[finite]))]
            lo, hi = math.log(xs[max(j - 1, 0)]), math.log(xs[min(j + 1, xs.size - 1)])
            best = minimize_scalar(lambda lx: abs(float(gap(math.exp(lx))[0])), bounds=(lo, hi),
                                   method="bounded", options={"xatol": 1e-8})
            lx = best.x if np.isfinite(best.fun) and best.fun <= abs(g[j]) else math.log(xs[j])
            x = math.exp(lx)
            out.append(Sensitivity(name, None, "", float(gap(x)[0] + target), x))
            continue
        j = cross[np.argmin(np.abs(np.log(xs[cross]) + np.log(xs[cross + 1])))]
        x = math.exp(brentq(lambda lx: float(gap(math.exp(lx))[0]), math.log(xs[j]),
                            math.log(xs[j + 1]), xtol=1e-10))
        out.append(Sensitivity(name, x, _after(ctx, keys, x, gain)))
    return tuple(out)


def _after(ctx, keys, x, gain):
    if keys == ("k_I",):
        return format_gain(ctx.gains[gain] * x, ctx.params.pressure.gain_scale, 3)
    return ", ".join(f"{k} = {_value(ctx.params, k) * x:.3g}" for k in keys)


def _claim(key, paper, kitune, agrees, tolerance, values, proxy="", sens=(), unit=""):
    return PaperClaim(key, paper, kitune, bool(agrees), tolerance, values,
                      proxy if not agrees else "", tuple(sens) if not agrees else (),
                      unit if not agrees else "")


def _force_keys(params):
    return tuple(f"{m}.{'r0' if getattr(params, m).law == 'mckibben' else 'f_max'}"
                 for m in ("biceps", "triceps"))


def _damping_keys(params):
    keys = tuple(f"{m}.viscous" for m in ("biceps", "triceps") if getattr(params, m).viscous > 0)
    return (keys,) if keys else ()


def _torque(ctx):
    theta = np.linspace(max(ctx.lo, 1.0), reachable_range(ctx.params).theta_max_deg, 121)

    def peak(vary, k_i):
        u = ctx.params.pressure.control_range[1]
        th = np.deg2rad(theta)
        n = np.size(k_i)
        cols = {k: np.repeat(v, th.size) for k, v in vary.items()}
        t = ctx.model.evaluate("torque", np.tile(th, n), ctx.params, u=u, vary=cols, check=False)
        return t.reshape(n, th.size).max(axis=1)
    t_max = float(peak({}, np.ones(1))[0])
    ok = abs(t_max / _PAPER_TORQUE - 1) <= 0.3
    return _claim(
        "torque", f"Fig. 4: static torque up to about {_PAPER_TORQUE:g} N m at full biceps "
        f"activation (Fig. 4's b = 0.05 m)",
        f"largest torque at the control's top {t_max:.3g} N m", ok, "within 30 %",
        {"torque_max_nm": t_max}, f"largest torque = {_PAPER_TORQUE:g} N m",
        _sensitivities(ctx, peak, _PAPER_TORQUE, [_force_keys(ctx.params)]), " N m")


def _ratio(ctx):
    g = ctx.params.geometry
    ba = g.b / g.a
    l0a = ctx.params.biceps.l0 / g.a
    chart = dimension_insertion([l0a], ctx.params.biceps.contraction_max, _PAPER_REACH[0])
    ok = abs(ba - _PAPER_RATIO) <= 0.01
    return _claim(
        "ratio", f"Fig. 5 and the rig: b/a ≈ {_PAPER_RATIO:g} at l0/a ≈ 1 (Fig. 5's optimum "
        f"≈ 0.13 for 145°)",
        f"b/a = {ba:.3g} at l0/a = {l0a:.3g}; Fig. 5's chart gives b/a = {chart.ba[0]:.3g} "
        f"there for {_PAPER_REACH[0]:g}°", ok, "within 0.01",
        {"b_over_a": ba, "l0_over_a": l0a, "chart_b_over_a": float(chart.ba[0])},
        f"b/a = {_PAPER_RATIO:g}",
        (Sensitivity("geometry.b", _PAPER_RATIO / ba, f"geometry.b = {_PAPER_RATIO * g.a:.3g}"),))


def _reach(ctx):
    p = ctx.params
    reach = reachable_range(p).theta_max_deg
    flat = apply_overrides(p, {"geometry.h_a": 0.0, "geometry.h_b": 0.0})
    plain = reachable_range(flat).theta_max_deg
    ok = abs(reach - _PAPER_REACH[1]) <= 2.0
    offsets = p.geometry.h_a != 0 or p.geometry.h_b != 0

    def reach_of(keys):
        def proxy(vary, k_i):
            out = []
            for j in range(np.size(k_i)):
                try:
                    q = apply_overrides(p, {k: float(v[j]) for k, v in vary.items()})
                    out.append(reachable_range(q).theta_max_deg)
                except ActuatorError:
                    out.append(np.nan)
            return np.array(out)
        return proxy
    sens = ()
    if not ok:
        cands = [("geometry.h_a", "geometry.h_b")] if offsets else []
        sens = sum((_sensitivities(ctx, reach_of(keys), _PAPER_REACH[1], [keys])
                    for keys in cands + [("biceps.l0",)]), ())
    return _claim(
        "reach", f"reach: {_PAPER_REACH[0]:g}° modelled without offsets, ≈ {_PAPER_REACH[1]:g}° "
        f"measured on the rig (blamed on the attachment parts)",
        f"reach {reach:.4g}°" + (f" with the offsets, {plain:.4g}° without them" if offsets
                                 else " (no offsets)"), ok, "within 2° of the measured reach",
        {"reach_deg": reach, "reach_without_offsets_deg": plain},
        f"reach = {_PAPER_REACH[1]:g}°", sens, "°")


def _k_lim(ctx):
    theta = np.linspace(max(20.0, ctx.lo), min(140.0, ctx.hi), 61)

    def bottom(vary, k_i):
        return ctx.evaluate(["k_lim"], theta, vary, k_i)["k_lim"].min(axis=1)
    v = ctx.evaluate(["k_lim"], theta, {}, np.ones(1))["k_lim"][0]
    paper_theta = np.linspace(20.0, 140.0, 61)
    ref = ctx.model.evaluate("k_lim", np.deg2rad(paper_theta), preset("bonnaud2015-fig6"))
    k_lo, at = float(v.min()), float(theta[np.argmin(v)])
    ref_lo = float(ref.min())
    low_end = at <= theta[0] + 0.25 * (theta[-1] - theta[0])
    ok = 0.5 <= k_lo / ref_lo <= 2.0 and low_end
    return _claim(
        "k_lim", f"Fig. 6 (the paper's model, f_v = 100): k_lim smallest at low angles, "
        f"{ref_lo:.3g} 1/(rad s) at {paper_theta[np.argmin(ref)]:g}° (kitune's "
        f"bonnaud2015-fig6)",
        f"k_lim {k_lo:.3g} to {float(v.max()):.3g} {ctx.params.pressure.gain_scale.unit} over "
        f"{theta[0]:.3g}-"
        f"{theta[-1]:.3g}°, smallest at {at:.3g}°", ok,
        "smallest k_lim within a factor 2 of the paper model's, in the lowest quarter of the "
        "range",
        {"k_lim_min": k_lo, "k_lim_max": float(v.max()), "k_lim_min_at_deg": at,
         "paper_model_k_lim_min": ref_lo},
        f"smallest k_lim = {ref_lo:.3g} 1/(rad s)",
        _sensitivities(ctx, bottom, ref_lo,
                       [("dynamics.viscous",), *_damping_keys(ctx.params),
                        ("dynamics.inertia",)]), " 1/(rad s)")


def _settling(ctx, theta_deg, payload=0.0):
    """Linear settling-time proxy: the slowest 4/decay over the angles."""
    def proxy(vary, k_i):
        d = ctx.evaluate(["decay_rate"], theta_deg, vary, k_i, payload)["decay_rate"]
        return 4.0 / d.min(axis=1)
    return proxy


def _overshoot(ctx, theta_deg, payload=0.0):
    """Linear step overshoot [%], the largest over the angles: the cubic's step response
    y(t) = 1 + Σ a0 exp(p_i t) / (p_i Π_{j≠i} (p_i - p_j)) on 2000 points up to 10/decay."""
    def proxy(vary, k_i):
        v = ctx.evaluate(["poles_re", "poles_im", "coeffs", "decay_rate"], theta_deg, vary,
                         k_i, payload)
        p = v["poles_re"][..., 0] + 1j * v["poles_im"][..., 0]        # (n, angles, 3)
        a0 = v["coeffs"][..., 2, 0]
        others = np.stack([(p[..., i, None] - np.delete(p, i, axis=-1)).prod(axis=-1)
                           for i in range(3)], axis=-1)
        res = a0[..., None] / (p * others)
        decay = v["decay_rate"]
        tau = np.linspace(0.0, 1.0, 2000) * 10.0 / np.where(decay > 0, decay, np.nan)[..., None]
        y = 1 + np.real((res[..., None, :] * np.exp(p[..., None, :] * tau[..., None])).sum(-1))
        over = 100 * np.maximum(np.nanmax(y, axis=-1) - 1, 0.0)
        return np.where(decay > 0, over, np.nan).max(axis=1)
    return proxy


def _speed_candidates(ctx):
    return [("k_I",), _force_keys(ctx.params), ("dynamics.inertia",),
            *_damping_keys(ctx.params), ("dynamics.viscous",)]


def _steps(ctx):
    res = ctx.run("steps", "steps", "steps")
    targets = [float(r.theta_ref[-1]) for r in res.runs]
    deg = np.rad2deg(targets)
    settle = [r.metrics.settling_time_s for r in res.runs]
    over = [r.metrics.overshoot_pct for r in res.runs]
    slowest = max(math.inf if s is None else s for s in settle)
    ok_time = slowest <= 2.0
    low = int(np.argmin(deg))
    others = [o for j, o in enumerate(over) if j != low]
    ok_over = max(others, default=0.0) <= 5.0 and over[low] > max(others, default=0.0)
    gain = f"{PAPER_GAINS_BAR['steps']:g} bar/(rad s)"
    values = {"targets_deg": deg.tolist(), "settling_time_s": settle, "overshoot_pct": over}
    time = _claim(
        "steps_time", f"Fig. 7: steps to {_targets(PAPER_TARGETS_DEG)} at {gain}: response "
        f"time about 1 s",
        f"2 % settling {_span(settle)} s (rise {_span([r.metrics.rise_time_s for r in res.runs])}"
        f" s) for steps to {_targets(deg)}", ok_time, "every step settled within 2 s", values,
        "slowest linear settling time 4/decay over the targets = 1 s",
        _sensitivities(ctx, _settling(ctx, deg), 1.0, _speed_candidates(ctx), "steps"), " s")
    overshoot = _claim(
        "steps_overshoot", f"Fig. 7: overshoot at most 5 % except for the {min(deg):g}° step "
        f"(closer to instability at low angles)",
        f"overshoot {_span(over, '.2g')} %; at {deg[low]:g}°: {over[low]:.2g} %", ok_over,
        f"others <= 5 % and the {deg[low]:g}° step's larger", values,
        f"linear step overshoot at {deg[low]:g}° = 5 %",
        _sensitivities(ctx, _overshoot(ctx, [deg[low]]), 5.0,
                       [("k_I",), ("dynamics.inertia",), *_damping_keys(ctx.params)], "steps"),
        " %")
    return time, overshoot


def _band(run):
    """A step run's final error band: the friction metric, else the mean final error [deg]."""
    m = run.metrics
    return abs(m.steady_state_error_deg) if m.error_band_deg is None else m.error_band_deg


def _friction(ctx):
    """The paper's dry-friction claims: the ±0.3° steady-state band at the step gain, and the
    larger steady-state error of a lower gain on larger steps."""
    from ..simulate import friction_description
    steps = ctx.run("steps", "steps", "steps")
    lower = ctx.run("steps_lower", "steps", "lower")
    deg = [round(math.degrees(float(r.theta_ref[-1])), 6) for r in steps.runs]
    band, band_low = [_band(r) for r in steps.runs], [_band(r) for r in lower.runs]
    friction = friction_description(ctx.params)
    without = "" if ctx.params.dry_friction else (
        "; without dry friction in the model (set [dynamics] coulomb, stiction, "
        "stribeck_speed or a muscle's dry_friction) integral action takes every error to 0, "
        "and these are transients not yet over")
    largest = int(np.argmax(deg))
    values = {"targets_deg": deg, "error_band_deg": band, "error_band_lower_deg": band_low}
    steady = _claim(
        "steady_band", f"§V: despite the muscles' dry friction, integral action keeps the "
        f"steady-state error within ±0.3° at {PAPER_GAINS_BAR['steps']:g} bar/(rad s)",
        f"final error band {_span(band)} deg over the steps to {_targets(deg)} ({friction})"
        + without, bool(ctx.params.dry_friction) and max(band) <= 0.3,
        "dry friction modelled, and every step's band within 0.3 deg", values)
    larger = _claim(
        "lower_gain_error", f"§V: a lower gain ({PAPER_GAINS_BAR['lower']:g} bar/(rad s)) "
        f"can leave higher steady-state errors for larger steps, due to dry friction",
        f"at the {deg[largest]:g}° step: band {band_low[largest]:.3g} deg at the lower gain, "
        f"{band[largest]:.3g} deg at {PAPER_GAINS_BAR['steps']:g} bar/(rad s)" + without,
        bool(ctx.params.dry_friction) and band_low[largest] > band[largest],
        "dry friction modelled, and the largest step's band wider at the lower gain", values)
    return steady, larger


def _payload_target(ctx):
    return min(90.0, ctx.hi)


def _loads(ctx):
    res = ctx.run("loads", "payload", "steps", payload_target_deg=_payload_target(ctx))
    target = _payload_target(ctx)
    masses = [float(m) for m in PAPER_PAYLOADS]
    settle = [r.metrics.settling_time_s for r in res.runs]
    over = [r.metrics.overshoot_pct for r in res.runs]
    decay = [float(ctx.evaluate(["decay_rate"], [target], {}, np.array([ctx.gains["steps"]]),
                                m)["decay_rate"][0, 0]) for m in masses]
    base = settle[0] if settle[0] is not None else math.inf
    close = [s is not None and abs(s / base - 1) <= 0.2 and o <= 5 for s, o in zip(settle, over)]
    stable = all(r.metrics.left_range_at_s is None for r in res.runs) and all(
        d > 0 for d in decay)
    osc = [o > OSCILLATING_PCT for o in over]
    light = [j for j, m in enumerate(masses) if 0 < m <= 0.4]
    heavy = [j for j, m in enumerate(masses) if m > 0.4]
    ok = all(close[j] for j in light) and all(osc[j] for j in heavy) and stable
    return (_claim(
        "loads", f"Fig. 8.b: {target:g}° steps at {PAPER_GAINS_BAR['steps']:g} bar/(rad s) with "
        f"tip loads 0.2-0.8 kg: close to no load for 0.2 and 0.4 kg, oscillating but stable "
        f"above",
        f"settling {_span(settle)} s for {_span(masses, 'g')} kg, overshoot {_span(over, '.2g')} "
        f"%; " + ("stable" if stable else "not stable") + " with every load", ok,
        f"0.2-0.4 kg within 20 % of no load (and <= 5 % overshoot); heavier loads overshoot "
        f"> {OSCILLATING_PCT:g} %; all stable",
        {"payload_kg": masses, "settling_time_s": settle, "overshoot_pct": over},
        f"linear step overshoot with {masses[-1]:g} kg at {target:g}° = {OSCILLATING_PCT:g} %",
        _sensitivities(ctx, _overshoot(ctx, [target], masses[-1]), OSCILLATING_PCT,
                       [("k_I",), ("dynamics.inertia",), *_damping_keys(ctx.params)],
                       "steps"), " %"),)


def _lower(ctx):
    target = _payload_target(ctx)
    res = ctx.run("lower", "payload", "lower", payload_target_deg=target)
    settle = [r.metrics.settling_time_s for r in res.runs]
    over = [r.metrics.overshoot_pct for r in res.runs]
    slowest = max(math.inf if s is None else s for s in settle)
    ok = all(5.0 <= o <= 15.0 for o in over) and slowest <= 4.0
    return _claim(
        "lower_gain", f"Fig. 8.c: at {PAPER_GAINS_BAR['lower']:g} bar/(rad s), overshoot about "
        f"10 % with every load and a response time of about 2 s",
        f"overshoot {_span(over, '.2g')} %, settling {_span(settle)} s", ok,
        "overshoot 5-15 % and settled within 4 s for every load",
        {"settling_time_s": settle, "overshoot_pct": over},
        f"linear settling time 4/decay at {target:g}° without load = 2 s",
        _sensitivities(ctx, _settling(ctx, [target]), 2.0, _speed_candidates(ctx), "lower"),
        " s")


def _tracking_gain(ctx, theta_deg, omega):
    """|T(jω)| of the linear closed loop, the worst over the angles."""
    def proxy(vary, k_i):
        c = ctx.evaluate(["coeffs"], theta_deg, vary, k_i)["coeffs"][..., 0]
        s = 1j * omega
        a2, a1, a0 = c[..., 0], c[..., 1], c[..., 2]
        return np.abs(a0 / (s**3 + a2 * s**2 + a1 * s + a0)).min(axis=1)
    return proxy


def _sine(ctx):
    res = ctx.run("sine", "sine", "sine")
    period = 5.0
    amps, worst = [], []
    for r in res.runs:
        lo_, hi_ = np.rad2deg(r.reference.low), np.rad2deg(r.reference.high)
        amps.append((lo_, hi_))
        worst.append(r.metrics.max_error_deg / ((hi_ - lo_) / 2))
    ok = max(worst) <= 0.2
    mids = sorted({(a + b) / 2 for a, b in amps})
    return _claim(
        "sine", f"Fig. 9: sine tracking {_sines(PAPER_SINES_DEG)}, period {period:g} s, at "
        f"{PAPER_GAINS_BAR['sine']:g} bar/(rad s), the largest error at the changes of direction",
        f"largest error after the first period {_span([r.metrics.max_error_deg for r in res.runs])}"
        f" deg for {_sines(amps)}: {_span([100 * w for w in worst], '.3g')} % of the amplitude",
        ok, "largest error at most 20 % of the amplitude",
        {"sines_deg": amps, "max_error_deg": [r.metrics.max_error_deg for r in res.runs],
         "error_over_amplitude": worst},
        f"closed-loop gain |T(jω)| at ω = 2π/{period:g} s, worst at {_targets(mids)} = 0.9",
        _sensitivities(ctx, _tracking_gain(ctx, mids, 2 * math.pi / period), 0.9,
                       _speed_candidates(ctx), "sine"))


def _stop(ctx, tracked):
    res = ctx.run("hold", "hold", "sine")
    m = res.runs[0].metrics
    back = m.return_time_s
    ok = tracked and back is not None and back <= 5.0
    lo_, hi_ = (np.rad2deg(res.runs[0].reference.low), np.rad2deg(res.runs[0].reference.high))
    period = 5.0
    return _claim(
        "manual_stop", "Fig. 9: the link stopped by hand for about 2 s at its low point comes "
        "back to the trajectory relatively quickly, without excessive oscillations",
        ("back within 2° of the reference " + (f"{back:.3g} s after the release" if back is not
                                                None else "never during the run"))
        + f"; largest error after the release {m.max_error_after_release_deg:.3g} deg",
        ok, "the sine tracked (the row above) and back within 2° within 5 s of the release",
        {"return_time_s": back, "max_error_after_release_deg": m.max_error_after_release_deg},
        f"closed-loop gain |T(jω)| at ω = 2π/{period:g} s at {(lo_ + hi_) / 2:g}° = 0.9",
        _sensitivities(ctx, _tracking_gain(ctx, [(lo_ + hi_) / 2], 2 * math.pi / period), 0.9,
                       _speed_candidates(ctx), "sine"))


def _num(value, fmt=".3g"):
    """A number for a sentence: whole numbers from 1000 up, ``fmt`` below."""
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:{fmt}}"


def _span(values, fmt=".3g"):
    """``"lo-hi"`` of the values (one number if they print alike); None entries are runs that
    did not settle."""
    vals = [v for v in values if v is not None]
    if not vals:
        return "none settled"
    lo, hi = _num(min(vals), fmt), _num(max(vals), fmt)
    return (lo if lo == hi else f"{lo}-{hi}") + (" (some not settled)" if len(vals) < len(values)
                                                 else "")


def _targets(values):
    return ", ".join(f"{v:g}°" for v in values)


def _sines(pairs):
    return " and ".join(f"{a:g}-{b:g}°" for a, b in pairs)
