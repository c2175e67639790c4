"""Figures drawn from tuning results: maps, root loci and margin sweeps (matplotlib)."""

import textwrap

import numpy as np

from ..symbolic.results import GainScale, format_gain

__all__ = ["plot_theta_k_map", "plot_gain_map", "plot_root_loci", "plot_sampled_root_loci",
           "plot_margin_sweep", "plot_sampling_gain",
           "plot_simulation", "plot_paper_runs", "plot_fit", "plot_torque_family",
           "plot_dimensioning",
           "plot_stiffness_sweep", "plot_region", "plot_certified_steps", "map_figure",
           "new_figure", "A4_WIDTH_IN", "plot_design", "plot_sweep", "plot_hunting"]

A4_WIDTH_IN = 7.5  # printable width of an A4 page with margins [in]


def new_figure(height_in=4.2, ncols=1, nrows=1, **kwargs):
    """A figure sized for an A4 page, with its axes.

    Parameters
    ----------
    height_in : float
        Height [in].
    ncols, nrows : int
        Subplot grid.
    **kwargs
        Passed to ``matplotlib.pyplot.subplots``.

    Returns
    -------
    fig, axes
    """
    import matplotlib.pyplot as plt
    return plt.subplots(nrows, ncols, figsize=(A4_WIDTH_IN, height_in), layout="constrained",
                        **kwargs)


def _axes(ax):
    if ax is None:
        _, ax = new_figure()
    return ax


def _label_apart(ax, families, ylim, log, *, gap=0.045):
    """One label per contour level, all at one angle, chosen where most levels lie at least
    ``gap`` of the axis apart and inside it (nearest the middle among equals); the levels too
    close to another there are left unlabelled (matplotlib's own placement piles the labels up
    where contours crowd, as they do along k_lim). ``families``: (contour set, format)."""
    def scale(y):
        return np.log10(y) if log else float(y)
    lo, hi = scale(ylim[0]), scale(ylim[1])
    segs = [(cs, level, np.vstack(sg)) for cs, _ in families
            for level, sg in zip(cs.levels, cs.allsegs) if sum(len(p) for p in sg)]
    if not segs:
        return
    xs = np.concatenate([s[:, 0] for *_, s in segs])
    middle, best, best_score = 0.5 * (xs.min() + xs.max()), [], None
    for x in np.linspace(np.quantile(xs, 0.05), np.quantile(xs, 0.95), 61):
        spots = []
        for cs, level, s in segs:
            i = int(np.argmin(np.abs(s[:, 0] - x)))
            y = scale(s[i, 1])
            if abs(s[i, 0] - x) < 0.01 * np.ptp(xs) + 1e-12 and \
                    lo + gap * (hi - lo) <= y <= hi - gap * (hi - lo):
                spots.append((y, id(cs), level, (float(s[i, 0]), float(s[i, 1]))))
        kept = []
        for spot in sorted(spots):
            if not kept or spot[0] - kept[-1][0] >= gap * (hi - lo):
                kept.append(spot)
        score = (len(kept), -abs(x - middle))
        if best_score is None or score > best_score:
            best, best_score = kept, score
    for cs, fmt in families:
        mine = [s for s in best if s[1] == id(cs)]
        if mine:
            ax.clabel(cs, levels=[s[2] for s in mine], manual=[s[3] for s in mine], fmt=fmt,
                      fontsize=7, inline=False)


def plot_theta_k_map(smap, *, ax=None):
    """θ × k_I map: stable region shaded, k_lim boundary, PM and damping contours, k_I line.

    Parameters
    ----------
    smap : StabilityMap
        A ``theta-k`` map.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    th, k = smap.x.values, smap.y.values
    T, K = np.meshgrid(th, k, indexing="ij")
    stable = np.asarray(smap.fields["stable"], dtype=float)
    ax.contourf(T, K, stable, levels=[0.5, 1.5], colors=["#cfe8cf"], antialiased=False)
    ax.contourf(T, K, stable, levels=[-0.5, 0.5], colors=["#f4d0d0"], antialiased=False)
    pm = np.where(stable > 0.5, smap.fields["phase_margin_deg"], np.nan)
    pm_levels, zeta_levels = [5, 15, 30, 45, 60], [0.05, 0.2, 0.5]
    cs = ax.contour(T, K, pm, levels=pm_levels, colors="#1f4e9c", linewidths=0.9)
    zeta = np.where(stable > 0.5, smap.fields["damping_min"], np.nan)
    cz = ax.contour(T, K, zeta, levels=zeta_levels, colors="#8a4f00", linewidths=0.9,
                    linestyles="dashed")
    _label_apart(ax, [(cs, lambda v: f"PM {v:g}°"), (cz, lambda v: f"ζ {v:g}")],
                 (k.min(), k.max()), smap.y.log)
    # the families in the legend: where contours crowd, not every one can carry its label
    ax.plot([], [], color="#1f4e9c", lw=0.9,
            label=f"PM {', '.join(f'{v:g}' for v in pm_levels)}° (from k_lim down)")
    ax.plot([], [], color="#8a4f00", lw=0.9, ls="--",
            label=f"damping ζ {', '.join(f'{v:g}' for v in zeta_levels)}")
    ax.plot(th, smap.lines["k_lim_gravity"], color="k", lw=1.6, label="k_lim (Routh bound)")
    if smap.settings.get("gravity", 0) > 0:
        ax.plot(th, smap.lines["k_lim"], color="k", lw=1.0, ls=":", label="k_lim without gravity")
    sampling = smap.settings.get("sampling")
    if sampling:
        ax.plot(th, smap.lines["k_cross_sampled"], color="#6a00a8", lw=1.6, ls="--",
                label=f"sampled loop's limit (Ts = {sampling['sample_time_s']:g} s, delay "
                f"{sampling['delay_s']:g} s, valve {sampling['valve_tau_s']:g} s)")
    k_i = smap.settings.get("k_i")
    if k_i:
        ax.axhline(k_i, color="#c00000", lw=1.4,
                   label=format_gain(k_i, smap.settings.get("gain_scale")))
    if smap.y.log:
        ax.set_yscale("log")
    ax.set_ylim(k.min(), k.max())
    ax.set_xlabel(smap.x.label)
    ax.set_ylabel(smap.y.label)
    ax.set_title("Stability over joint angle and gain (green: stable, red: unstable)",
                 fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    return ax


def _log_colorbar_ticks(cb):
    """Ticks at 1, 2 and 5 of each decade, plainly labelled, and no labels on the minor ones
    (matplotlib labels those on a colour bar spanning less than a decade, and they collide)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    axis = cb.ax.yaxis
    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
    axis.set_minor_formatter(NullFormatter())


def plot_gain_map(smap, field="k_max", *, ax=None):
    """θ × inertia (or payload) map of a gain field, on a log colour scale.

    Parameters
    ----------
    smap : StabilityMap
        A ``theta-inertia`` or ``theta-payload`` map.
    field : str
        ``"k_max"``, ``"k_lim_gravity"``, ``"k_lim"`` or ``"k_max_no_gravity"``.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.colors import LogNorm
    ax = _axes(ax)
    th, y = smap.x.values, smap.y.values
    T, Y = np.meshgrid(th, y, indexing="ij")
    values = np.asarray(smap.fields[field], dtype=float)
    unstable = np.asarray(smap.fields["unstable_for_all"], dtype=bool)
    shown = np.where(unstable | (values <= 0), np.nan, values)
    finite = shown[np.isfinite(shown)]
    if finite.size:
        norm = LogNorm(vmin=finite.min(), vmax=finite.max())
        mesh = ax.pcolormesh(T, Y, shown, norm=norm, cmap="viridis", shading="auto",
                             rasterized=True)
        cb = ax.figure.colorbar(mesh, ax=ax)
        cb.set_label(f"{_FIELD_LABELS[field]} [{smap.units[field]}]")
        _log_colorbar_ticks(cb)
        levels = np.geomspace(finite.min(), finite.max(), 6)[1:-1]
        cs = ax.contour(T, Y, shown, levels=levels, colors="w", linewidths=0.7)
        ax.clabel(cs, fmt=lambda v: f"{v:.3g}", fontsize=7)
    if unstable.any():
        ax.contourf(T, Y, unstable.astype(float), levels=[0.5, 1.5], colors=["#d62728"],
                    alpha=0.6)
    ax.set_xlabel(smap.x.label)
    ax.set_ylabel(smap.y.label)
    if smap.y.log:
        ax.set_yscale("log")
    title = _FIELD_LABELS[field]
    if field.startswith("k_max"):
        title += (f" (GM ≥ {smap.settings['gain_margin']:g}, "
                  f"PM ≥ {smap.settings['phase_margin_deg']:g}°)")
    ax.set_title(title, fontsize=10)
    return ax


#: Samples drawn of a long simulated run, at most (a curve across an A4 panel).
PLOT_POINTS = 2000

_FIELD_LABELS = {
    "k_max": "largest k_I meeting the requirements",
    "k_max_no_gravity": "largest k_I meeting the requirements, no gravity",
    "k_lim_gravity": "Routh bound k_lim",
    "k_lim": "Routh bound k_lim without gravity",
}


def map_figure(smap):
    """The standard figure of a map: one panel for θ × k_I, two for inertia or payload maps.

    Parameters
    ----------
    smap : StabilityMap
        Any map.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if smap.kind == "theta-k":
        fig, ax = new_figure(4.6)
        plot_theta_k_map(smap, ax=ax)
        return fig
    sampling = smap.settings.get("sampling")
    fig, axes = new_figure(9.0 if sampling else 6.4, nrows=3 if sampling else 2, sharex=True)
    plot_gain_map(smap, "k_lim_gravity", ax=axes[0])
    plot_gain_map(smap, "k_max", ax=axes[1])
    for ax in axes[:-1]:
        ax.set_xlabel("")
    if sampling:
        ax, th = axes[2], smap.x.values
        unit = smap.units["k_max_over_theta"]
        ax.plot(th, smap.lines["k_max_over_theta"], color="k", lw=1.4,
                label="continuous: GM and PM at every load")
        ax.plot(th, smap.lines["k_gm_sampled_over_theta"], color="#6a00a8", lw=1.4, ls="--",
                label=f"sampled (Ts = {sampling['sample_time_s']:g} s, delay "
                f"{sampling['delay_s']:g} s, valve {sampling['valve_tau_s']:g} s): GM only")
        ax.plot(th, smap.lines["k_cross_sampled_over_theta"], color="#6a00a8", lw=0.9, ls=":",
                label="sampled stability limit")
        ax.set_yscale("log")
        ax.set_ylabel(f"k_I [{unit}]")
        ax.set_xlabel(smap.x.label)
        ax.set_title("The largest gain at every load", fontsize=10)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return fig


def plot_root_loci(sweep, *, ax=None):
    """Root loci across θ, coloured by angle, with the poles at k_I marked.

    The view is centred on the slow pole pair; the fast real pole (near -f_v/I) lies far
    to the left and is left out of the frame when it would flatten the picture.

    Parameters
    ----------
    sweep : RootLocusSweep
        From ``tuning.rlocus.root_locus_sweep``.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib as mpl
    ax = _axes(ax)
    deg = sweep.theta_deg
    norm = mpl.colors.Normalize(vmin=deg.min(), vmax=deg.max() if deg.max() > deg.min()
                                else deg.min() + 1)
    cmap = mpl.colormaps["plasma"]
    order = np.argsort(np.abs(sweep.loci), axis=2)
    slow = np.take_along_axis(sweep.loci, order[:, :, :2], axis=2)
    for j in range(deg.size):
        color = cmap(norm(deg[j]))
        for b in range(3):
            ax.plot(sweep.loci[j, :, b].real, sweep.loci[j, :, b].imag, color=color, lw=1.0)
        ax.plot(sweep.loci[j, 0].real, sweep.loci[j, 0].imag, "x", ms=5, color=color)
        if sweep.marked is not None:
            ax.plot(sweep.marked[j].real, sweep.marked[j].imag, "o", ms=4, mfc="none",
                    color=color)
    re, im = slow.real, slow.imag
    span_re = max(np.abs(re).max(), 1e-9)
    span_im = max(np.abs(im).max(), 1e-9)
    ax.set_xlim(-1.1 * span_re, 0.4 * span_re)
    ax.set_ylim(-1.1 * span_im, 1.1 * span_im)
    ax.axvline(0, color="0.3", lw=0.8)
    ax.axhline(0, color="0.8", lw=0.6)
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = ax.figure.colorbar(sm, ax=ax)
    cb.set_label("joint angle θ_d [deg]")
    ax.set_xlabel("Re(s) [1/s]")
    ax.set_ylabel("Im(s) [rad/s]")
    title = "Root loci in k_I from 0 to 3·k_lim"
    if sweep.k_i is not None:
        title += f"; circles: poles at {format_gain(sweep.k_i, sweep.gain_scale)}"
    ax.set_title(title, fontsize=10)
    return ax


def plot_sampled_root_loci(sweep, *, axes=None, gain_scale=None):
    """Root loci of the sampled loop in the z-plane, coloured by angle: the unit disc, and
    the slow poles near z = 1 enlarged.

    Parameters
    ----------
    sweep : SampledRootLocus
        From ``tuning.sampled.sampled_root_locus``.
    axes : sequence of 2 matplotlib.axes.Axes, optional
        Where to draw.
    gain_scale : GainScale, optional
        How the marked gain reads.

    Returns
    -------
    sequence of matplotlib.axes.Axes
    """
    import matplotlib as mpl
    if axes is None:
        _, axes = new_figure(4.0, ncols=2)
    deg = sweep.theta_deg
    norm = mpl.colors.Normalize(vmin=deg.min(), vmax=deg.max() if deg.max() > deg.min()
                                else deg.min() + 1)
    cmap = mpl.colormaps["plasma"]
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    for ax in axes:
        ax.plot(circle.real, circle.imag, color="0.3", lw=0.8)
        for j in range(deg.size):
            color = cmap(norm(deg[j]))
            lc = sweep.loci[j]
            for b in range(lc.shape[1]):
                ax.plot(lc[:, b].real, lc[:, b].imag, color=color, lw=1.0)
            ax.plot(lc[0].real, lc[0].imag, "x", ms=5, color=color)
            if sweep.marked is not None:
                ax.plot(sweep.marked[j].real, sweep.marked[j].imag, "o", ms=4, mfc="none",
                        color=color)
            for k, w in sweep.crossings[j]:
                if k <= sweep.gains[j][-1]:           # the crossings the loci reach
                    z = np.exp(1j * w * sweep.sampling["sample_time_s"])
                    ax.plot([z.real, z.real], [z.imag, -z.imag], "d", ms=4, color=color)
        ax.axhline(0, color="0.8", lw=0.6)
        ax.set_xlabel("Re(z) [-]")
        ax.set_aspect("equal", adjustable="box")
    axes[0].set_xlim(-1.25, 1.25)
    axes[0].set_ylim(-1.25, 1.25)
    axes[0].set_ylabel("Im(z) [-]")
    # the slowest poles: at each angle, that of the marked gain (or where the loci leave the
    # unit circle) nearest z = 1, and the poles near it
    poles = (sweep.marked if sweep.marked is not None else
             np.array([lc[np.searchsorted(g, kc)] for lc, g, kc in
                       zip(sweep.loci, sweep.gains, sweep.k_cross)]))
    gap = np.min(np.abs(poles - 1), axis=1)
    near = poles[np.abs(poles - 1) <= 4 * np.max(gap)]
    span = max(1.5 * np.max(np.abs(near - 1)), 1e-9)
    axes[1].set_xlim(1 - span, 1 + 0.6 * span)
    axes[1].set_ylim(-span, span)
    axes[1].set_title("the slowest poles, near z = 1", fontsize=9)
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = axes[1].figure.colorbar(sm, ax=list(axes))
    cb.set_label("joint angle θ_d [deg]")
    s = sweep.sampling
    title = (f"Sampled root loci in k_I from 0 to 3·k_cross (Ts = {s['sample_time_s']:g} s, "
             f"delay {s['delay_s']:g} s, valve {s['valve_tau_s']:g} s, {s['integrator']})\n"
             f"× open loop, ◆ unit-circle crossings")
    if sweep.k_i is not None:
        title += f", circles: poles at {format_gain(sweep.k_i, gain_scale)}"
    axes[0].figure.suptitle(title, fontsize=9)
    return axes


def plot_sampling_gain(study, *, axes=None):
    """The sampled loop's safe gain over the continuous one, against Ts and against the
    delay (with the continuous loop's delay margin, unless the delays stop short of it at
    their cap in samples).

    Parameters
    ----------
    study : SamplingStudy
        From ``tuning.study.sampling_study``.
    axes : sequence of 2 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    sequence of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(6.0, nrows=2)
    ax = axes[0]
    ts, ratio = study.sample_times, study.ratio_ts
    ax.semilogx(ts, ratio, color="k", lw=1.2)
    for binding, marker in (("gain_margin", "o"), ("phase_margin", "s")):
        pick = [b == binding for b in study.binding_ts]
        ax.semilogx(ts[pick], ratio[pick], marker, ms=5, mfc="white", color="k",
                    label=f"{binding.replace('_', ' ')} binds")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.axhspan(0.99, 1.01, color="#cfe8cf", alpha=0.6, label="within 1 % of continuous")
    if study.matters_at is not None:
        ax.axvline(study.matters_at, color="#c00000", lw=1.0, ls="--",
                   label=f"sampling matters from Ts ≈ {study.matters_at:.3g} s")
    if study.configured is not None:
        c = study.configured
        ax.plot([c.sampling["sample_time_s"]], [c.k_i / study.k_continuous], "*", ms=11,
                color="#6a00a8", label=f"configured: {c.sampling['sample_time_s']:g} s, "
                f"delay {c.sampling['delay_s']:g} s, valve {c.sampling['valve_tau_s']:g} s")
    ax.set_xlabel("sample time Ts [s] (zero-order hold, no delay)")
    ax.set_ylabel("safe k_I sampled / continuous [-]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    ax = axes[1]
    ax.plot(study.delays, study.ratio_td, "o-", color="k", ms=4, mfc="white")
    ax.axhline(1.0, color="0.5", lw=0.8)
    if np.isfinite(study.delay_margin_s) and not study.delays_capped:
        ax.axvline(study.delay_margin_s, color="#c00000", lw=1.0, ls="--",
                   label=f"continuous delay margin at the worst case: "
                   f"{study.delay_margin_s:.3g} s")
    ax.set_xlabel(f"transport delay T_D [s] (Ts = {study.delay_sample_time:.3g} s)")
    ax.set_ylabel("safe k_I sampled / continuous [-]")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return axes


def plot_margin_sweep(sweep, *, axes=None):
    """Gain margin [dB], phase margin [deg] and delay margin [s] across θ.

    Parameters
    ----------
    sweep : MarginSweep
        From ``tuning.margins.margin_sweep``.
    axes : sequence of 3 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(6.0, nrows=3, sharex=True)
    deg = sweep.theta_deg
    bad = sweep.unstable_for_all | ~sweep.stable
    with np.errstate(divide="ignore"):
        gm_db = 20 * np.log10(np.where(sweep.gain_margin > 0, sweep.gain_margin, np.nan))
    series = [(gm_db, "gain margin [dB]", 0.0), (sweep.phase_margin_deg, "phase margin [deg]", 0.0),
              (sweep.delay_margin, "delay margin [s]", None)]
    for ax, (y, label, ref) in zip(axes, series):
        ax.plot(deg, y, color="#1f4e9c", lw=1.4)
        if ref is not None:
            ax.axhline(ref, color="0.4", lw=0.8)
        if bad.any():
            ax.plot(deg[bad], np.where(np.isfinite(y[bad]), y[bad], 0.0), "x", color="#c00000",
                    ms=4, label="unstable")
            ax.legend(fontsize=8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("joint angle θ_d [deg]")
    k = np.unique(sweep.k_i)
    gain = (format_gain(k[0], sweep.gain_scale) if k.size == 1 else
            f"k_I = {', '.join(f'{v:.4g}' for v in k[:3])} 1/(rad s)")
    axes[0].set_title(f"Loop margins across the joint range at {gain}", fontsize=10)
    return list(axes)


def plot_simulation(result, *, axes=None):
    """Angle and reference on top, activation u below; one colour per run, legend.

    Parameters
    ----------
    result : ScenarioResult
        From ``tuning.simulate.run_scenario``.
    axes : sequence of 2 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(5.2, nrows=2, sharex=True, height_ratios=[2, 1])
    top, bottom = axes
    t_max = max(r.t[-1] for r in result.runs)
    scale, unit = (60.0, "min") if t_max > 600 else (1.0, "s")
    for j, run in enumerate(result.runs):
        color = f"C{j % 10}"
        t = run.t / scale
        top.plot(t, run.theta_deg, color=color, lw=1.3, label=run.label)
        top.plot(t, run.theta_ref_deg, color=color, lw=0.9, ls="--")
        bottom.plot(t, run.u, color=color, lw=1.1)
        if run.hold is not None:
            for ax in axes:
                ax.axvspan(run.hold[0] / scale, (run.hold[0] + run.hold[1]) / scale,
                           color="0.85", zorder=0)
    top.set_ylabel("joint angle θ [deg]")
    top.legend(fontsize=8, loc="best", ncol=2)
    top.set_title(f"{result.scenario}: {format_gain(result.k_i, result.gain_scale)}; dashed: "
                  f"reference",
                  fontsize=10)
    bottom.set_ylabel("ΔP [bar]" if (result.gain_scale or GainScale()).unit == "bar/(rad s)"
                      else "activation u [-]")
    bottom.set_xlabel(f"time [{unit}]")
    for ax in axes:
        ax.grid(alpha=0.3)
    return list(axes)


def plot_paper_runs(comparison, *, axes=None):
    """The paper's experiments replayed at its gains: steps, loads, the lower gain, and the
    sine with the manual stop; one panel each, the angle against time.

    Parameters
    ----------
    comparison : PaperComparison
        From ``tuning.paper.paper_comparison``.
    axes : sequence of 4 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, grid = new_figure(6.5, nrows=2, ncols=2)
        axes = list(np.ravel(grid))
    panels = (("steps", "Fig. 7: steps"), ("loads", "Fig. 8.b: tip loads"),
              ("lower", "Fig. 8.c: lower gain"), ("hold", "Fig. 9: sine, manual stop"))
    for ax, (key, title) in zip(axes, panels):
        result = comparison.runs[key]
        t_max = max(r.t[-1] for r in result.runs)
        scale, unit = (60.0, "min") if t_max > 600 else (1.0, "s")
        for j, run in enumerate(result.runs):
            # every k-th sample and the last: at most PLOT_POINTS per curve, finer than the
            # panel's width (the runs have 20001 samples; the metrics use all of them)
            k = max(1, -(-run.t.size // PLOT_POINTS))
            at = np.r_[np.arange(0, run.t.size - 1, k), run.t.size - 1]
            t = run.t[at] / scale
            ax.plot(t, run.theta_deg[at], color=f"C{j % 10}", lw=1.1, label=run.label)
            ax.plot(t, run.theta_ref_deg[at], color=f"C{j % 10}", lw=0.7, ls="--")
            if run.hold is not None:
                ax.axvspan(run.hold[0] / scale, (run.hold[0] + run.hold[1]) / scale,
                           color="0.85", zorder=0)
        ax.set_title(f"{title}\n{format_gain(result.k_i, result.gain_scale, 3)}", fontsize=8)
        ax.set_xlabel(f"time [{unit}]", fontsize=8)
        ax.set_ylabel("θ [deg]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="best")
        ax.grid(alpha=0.3)
    return list(axes)


def plot_fit(result, *, axes=None):
    """Measured and fitted angle per log, with the residuals below each.

    Parameters
    ----------
    result : FitResult
        From ``tuning.identify.fit_parameters``.
    axes : sequence of matplotlib.axes.Axes, optional
        Two per log (angle, residual), in that order.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    n = len(result.fitted)
    if axes is None:
        _, grid = new_figure(2.6 * n + 0.6, nrows=2 * n, height_ratios=[2, 1] * n)
        axes = list(np.ravel(grid))
    fits = ", ".join(f"{k} = {e.value:.4g} ± {e.stderr:.2g} {e.unit}"
                     for k, e in result.estimates.items())
    for j, ((t, measured, fitted), log) in enumerate(zip(result.fitted, result.logs)):
        top, bottom = axes[2 * j], axes[2 * j + 1]
        top.plot(t, np.rad2deg(measured), ".", ms=2, color="0.55", label="measured")
        top.plot(t, np.rad2deg(fitted), color="C0", lw=1.2, label="fitted model")
        top.set_ylabel("θ [deg]")
        top.set_title(f"{log['name']}: residual RMS {log['rms_deg']:.3g} deg", fontsize=9)
        top.legend(fontsize=7, loc="best")
        bottom.plot(t, np.rad2deg(measured - fitted), color="C3", lw=0.8)
        bottom.axhline(0, color="0.4", lw=0.6)
        bottom.set_ylabel("residual [deg]", fontsize=8)
        bottom.set_xlabel("time [s]")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    axes[0].figure.suptitle(fits, fontsize=8)
    return list(axes)


def plot_design(model, design, before, domain=None, *, axes=None):
    """A joint design before and after: the torque family (the control at 100, 75, 50 and 25 %
    of its range, the top thick), and the Routh bound k_lim (with the robust safe gain, for
    the gain objectives) against θ.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    design : JointDesign
        From ``tuning.joint.design_joint``; its ``params`` is the design after.
    before : ActuatorParams
        The design it started from.
    domain : TuningDomain, optional
        The required range, shaded.
    axes : sequence of matplotlib.axes.Axes, optional
        Two: torque, then gains.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    from ..symbolic.statics import reachable_range
    if axes is None:
        _, axes = new_figure(5.6, nrows=2)
    top, bottom = axes
    gains = {row["name"]: row for row in design.quantities}.get("robust safe gain")
    for params, label, style in ((before, "before", "--"), (design.params, "after", "-")):
        rr = reachable_range(params)
        theta = np.linspace(1e-3, rr.theta_max, 600)
        lo, hi = params.pressure.control_range
        for j, frac in enumerate((1.0, 0.75, 0.5, 0.25)):   # the family, the top first
            torque = np.asarray(model.evaluate("torque", theta, params,
                                               u=lo + frac * (hi - lo))).ravel()
            top.plot(np.rad2deg(theta), torque, style,
                     color="C0" if label == "after" else "0.45", lw=1.5 if j == 0 else 0.7,
                     label=(f"{label}: reach {rr.theta_max_deg:.4g} deg" if j == 0 else None))
        k_lim = np.asarray(model.evaluate("k_lim", theta, params)).ravel()
        bottom.semilogy(np.rad2deg(theta), k_lim, style,
                        color="C1" if label == "after" else "0.45", label=f"k_lim, {label}")
        if gains is not None:
            bottom.axhline(gains[label], ls=style, color="C2" if label == "after" else "0.6",
                           lw=1.0, label=f"robust safe gain, {label}: {gains[label]:.4g}")
    for ax in axes:
        if domain is not None:
            ax.axvspan(np.rad2deg(domain.theta_lo), np.rad2deg(domain.theta_hi), color="0.93",
                       zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_xlabel("θ [deg]")
    top.set_ylabel("torque [N m]")
    bottom.set_ylabel(f"gain [{before.pressure.gain_scale.unit}]")
    top.set_title(f"design: maximise {design.objective_text} ({', '.join(design.free)}); "
                  f"torque at 100, 75, 50, 25 % of the control", fontsize=9)
    return list(axes)


def plot_sweep(result, *, axes=None):
    """A sweep: per quantity its histogram, and the quantity against the varied parameter of
    largest rank correlation with it (the samples that meet the requirements in colour).

    Parameters
    ----------
    result : SweepResult
        From ``tuning.sweep.run_sweep``.
    axes : array of matplotlib.axes.Axes, optional
        Two per quantity (histogram, scatter), one row each.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    names = list(result.summary["quantities"])
    if axes is None:
        _, grid = new_figure(2.0 * max(len(names), 1) + 0.4, ncols=2, nrows=max(len(names), 1),
                             squeeze=False)
        axes = np.ravel(grid)
    cols = result.columns
    meets = cols.get("meets")
    for j, name in enumerate(names):
        hist, scatter = axes[2 * j], axes[2 * j + 1]
        y = np.asarray(cols[name], dtype=float)
        hist.hist(y[np.isfinite(y)], bins=40, color="C0", alpha=0.8)
        hist.set_xlabel(name, fontsize=8)
        hist.set_ylabel("joints", fontsize=8)
        rows = [r for r in result.summary["sensitivity"] if r["quantity"] == name]
        if rows:
            top = max(rows, key=lambda r: abs(r["rank_correlation"]))
            x = np.asarray(cols[top["parameter"]], dtype=float)
            colour = np.where(meets, "C2", "C3") if meets is not None else "C0"
            scatter.scatter(x, y, s=3, c=colour, alpha=0.5, lw=0)
            scatter.set_xlabel(f"{top['parameter']} (rank correlation "
                               f"{top['rank_correlation']:.2f})", fontsize=8)
            scatter.set_ylabel(name, fontsize=8)
        for ax in (hist, scatter):
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    title = f"{result.plan.n} joints"
    if "yield" in result.summary:
        title += (f": yield {100 * result.summary['yield']:.1f} % (green: meets every "
                  f"requirement)")
    axes[0].figure.suptitle(title, fontsize=9)
    return list(axes)


def plot_torque_family(family, *, ax=None):
    """Static torque T(θ, u) for several activations, equilibria marked (paper Fig. 4).

    Parameters
    ----------
    family : TorqueFamily
        From ``symbolic.statics.torque_family``.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    deg = np.rad2deg(family.theta)
    in_bar = (family.gain_scale or GainScale()).unit == "bar/(rad s)"
    for j, u in enumerate(family.u):
        ax.plot(deg, family.torque[j], color=f"C{j}", lw=1.4,
                label=f"ΔP = {u:g} bar" if in_bar else f"u = {u:g}")
        th_eq = family.equilibria.theta_eq_deg[j]
        if family.equilibria.where[j] != "full-extension":
            ax.plot(th_eq, 0.0, "o", color=f"C{j}", ms=5)
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set_xlabel("joint angle θ [deg]")
    ax.set_ylabel("muscle torque T [N m]")
    ax.set_title(f"Static torque for constant {'ΔP' if in_bar else 'activations'}; dots: "
                 f"open-loop equilibria",
                 fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_dimensioning(chart, *, actual=None, axes=None):
    """b/a, T_max/(a F_max) and θ_ext versus l0/a (paper Fig. 5), the actual design marked.

    Parameters
    ----------
    chart : Dimensioning
        From ``symbolic.dimensioning.dimensioning_chart``.
    actual : tuple of float, optional
        (l0/a, b/a) of the actual geometry [-].
    axes : sequence of 3 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(6.0, nrows=3, sharex=True)
    series = [(chart.ba, "insertion b/a [-]"), (chart.tmax_norm, "T_max / (a F_max) [-]"),
              (chart.theta_ext_deg, "θ_ext [deg]")]
    for ax, (y, label) in zip(axes, series):
        ax.plot(chart.l0a, y, color="#1f4e9c", lw=1.4)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if actual is not None:
        axes[0].plot(*actual, "*", color="#c00000", ms=11, label="this actuator")
        axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("biceps length l0 / a [-]")
    axes[0].set_title(f"Dimensioning for θ_max = {np.rad2deg(chart.theta_max):.4g}° with "
                      f"ε_max = {chart.eps_max:g}", fontsize=10)
    return list(axes)


def _positive(values):
    """Values with the non-positive ones hidden (nan), for a log axis."""
    return np.where(values > 0, values, np.nan)


def plot_stiffness_sweep(sweep, *, k_i=None, axes=None):
    """Stiffness and the Routh bound k_lim across θ, with and without gravity (paper Fig. 6).

    Parameters
    ----------
    sweep : StiffnessSweep
        From ``symbolic.statics.stiffness_sweep``.
    k_i : float, optional
        The safe gain, drawn as a line [``sweep.gain_scale.unit``].
    axes : sequence of 2 matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(5.5, nrows=2, sharex=True)
    deg = np.rad2deg(sweep.theta)
    top, bottom = axes
    top.plot(deg, sweep.stiffness, color="#1f4e9c", lw=1.4, label="S, no gravity")
    top.plot(deg, sweep.stiffness_eff, color="#8a4f00", lw=1.4, ls="--",
             label=f"S_eff, gravity {sweep.gravity:g} m/s²")
    top.axhline(0, color="0.4", lw=0.8)
    top.set_ylabel("stiffness [N m/rad]")
    top.legend(fontsize=8)
    bottom.plot(deg, _positive(sweep.k_lim), color="#1f4e9c", lw=1.4, label="k_lim, no gravity")
    bottom.plot(deg, _positive(sweep.k_lim_gravity), color="#8a4f00", lw=1.4, ls="--",
                label="k_lim with gravity")
    if k_i is not None:
        bottom.axhline(k_i, color="#c00000", lw=1.4,
                       label="safe " + format_gain(k_i, sweep.gain_scale, 3))
    bottom.set_yscale("log")
    bottom.set_ylabel(f"k_lim [{(sweep.gain_scale or GainScale()).unit}]")
    bottom.set_xlabel("joint angle θ_d [deg]")
    bottom.legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return list(axes)


def plot_region(region, trajectories=(), *, ax=None):
    """The certified level set in the (θ, ω) plane with trajectories from its edge.

    Parameters
    ----------
    region : RegionOfAttraction
        From ``tuning.region.region_of_attraction``.
    trajectories : sequence of dict
        ``x`` (3, m) per run, from ``tuning.region.boundary_trajectories``.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    th_d = region.theta_d_deg
    edge = region.boundary(240, shrink=1.0)
    # the set's shadow on (θ, ω): z' (P⁻¹[:2, :2])⁻¹ z <= c
    S = np.linalg.inv(region.P)[:2, :2]
    w, v = np.linalg.eigh(S)
    phi = np.linspace(0, 2 * np.pi, 241)
    shadow = v @ (np.vstack([np.cos(phi), np.sin(phi)]) * np.sqrt(w * region.level)[:, None])
    ax.fill(np.rad2deg(shadow[0]) + th_d, np.rad2deg(shadow[1]), color="#dbe9f6",
            label="V ≤ c, projected")
    ax.plot(np.rad2deg(edge[0]), np.rad2deg(edge[1]), color="C0", lw=1.4,
            label=f"V = c at u = u_eq (c = {region.level:.3g})")
    for j, run in enumerate(trajectories):
        x = run["x"]
        ax.plot(np.rad2deg(x[0]), np.rad2deg(x[1]), color="C3", lw=0.8,
                label="trajectories from the edge" if j == 0 else None)
        ax.plot(np.rad2deg(x[0, 0]), np.rad2deg(x[1, 0]), "o", color="C3", ms=3)
    ax.plot([th_d - region.start_below_deg, th_d + region.start_above_deg], [0, 0], color="k",
            lw=3, solid_capstyle="butt",
            label=f"certified steps from rest: {region.max_step_deg:.3g} deg")
    ax.plot([th_d], [0], "+", color="k", ms=10)
    ax.set_xlabel("θ [deg]")
    ax.set_ylabel("ω [deg/s]")
    ax.set_title(f"region of attraction at θ_d = {th_d:.4g} deg, "
                 f"{format_gain(region.k_i, region.gain_scale, 4)}", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return ax


def plot_certified_steps(regions, *, ax=None):
    """The largest step from rest with proven convergence, up and down, across θ_d.

    Parameters
    ----------
    regions : sequence of RegionOfAttraction or Skipped
        One per target angle.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    done = [r for r in regions if hasattr(r, "theta_d")]
    th = np.array([r.theta_d_deg for r in done])
    up = np.array([r.start_above_deg for r in done])
    down = np.array([r.start_below_deg for r in done])
    width = 0.5 * (np.min(np.diff(th)) if th.size > 1 else 10.0)
    ax.bar(th, up, width, color="C0", label="start above θ_d (θ0 > θ_d)")
    ax.bar(th, -down, width, color="C1", label="start below θ_d (θ0 < θ_d)")
    for t, u, d in zip(th, up, down):
        ax.annotate(f"+{u:.3g}°", (t, u), ha="center", va="bottom", fontsize=7)
        ax.annotate(f"-{d:.3g}°", (t, -d), ha="center", va="top", fontsize=7)
    ax.axhline(0, color="0.3", lw=0.8)
    skipped = [r.reason for r in regions if not hasattr(r, "theta_d")]
    notes = ["not certified: " + "; ".join(skipped)] if skipped else []
    empty = [r for r in done if r.start_above_deg == 0 and r.start_below_deg == 0]
    if empty:
        where = ", ".join(f"{r.theta_d_deg:.3g}" for r in empty)
        boxes = max(r.boxes for r in empty)
        notes.append(f"no step proven at θ_d = {where} deg: dV/dt < 0 was not certified on any "
                     f"level set within {boxes} box{'es' if boxes != 1 else ''}")
    if notes:
        ax.set_title("\n".join(notes), fontsize=7)
    ax.set_xlabel("target θ_d [deg]")
    ax.set_ylabel("certified step from rest θ0 - θ_d [deg]")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    ax.margins(y=0.15)
    return ax


def plot_hunting(model, params, result, *, axes=None, k_lim=True, title=True):
    """The hunting map: the attracting limit cycle's amplitude over target angle and gain
    (blank where the loop does not hunt), with the Routh bound k_lim and the tuned gain.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator analysed.
    result : HuntingMap
        From ``tuning.hunting.hunting_map``.
    axes : matplotlib.axes.Axes, optional
        Where to draw.
    k_lim : bool
        Draw the Routh bound (needs ``model``).
    title : bool
        Title it with the actuator and its friction.

    Returns
    -------
    list of matplotlib.axes.Axes
    """
    if axes is None:
        _, axes = new_figure(4.2)
    ax = axes
    th = np.asarray(result.theta_d_deg)
    k = np.asarray(result.k_i)
    amp = np.ma.masked_equal(result.amplitudes(), 0.0)

    def edges(v, log):
        v = np.log(v) if log else v
        if v.size == 1:
            mid = np.array([v[0] - 0.5, v[0] + 0.5]) if not log else v[0] + np.array([-0.2, 0.2])
        else:
            inner = (v[1:] + v[:-1]) / 2
            mid = np.r_[2 * v[0] - inner[0], inner, 2 * v[-1] - inner[-1]]
        return np.exp(mid) if log else mid
    top = float(amp.max()) if amp.count() else 1.0   # no point hunts: a scale from 0 anyway
    mesh = ax.pcolormesh(edges(th, False), edges(k, True), amp, cmap="magma_r", shading="flat",
                         vmin=0.0, vmax=top)
    ax.figure.colorbar(mesh, ax=ax, label="hunting amplitude [deg]")
    for point in result.points:
        if not point.hunts:
            ax.plot(point.theta_d_deg, point.k_i, "o" if point.linear_stable else "x", ms=4,
                    mfc="none", mec="C2" if point.linear_stable else "C3")
    if k_lim:
        theta = np.linspace(th.min(), th.max(), 200)
        ax.semilogy(theta, np.asarray(model.evaluate("k_lim_gravity", np.deg2rad(theta),
                                                     params)).ravel(), "C0-", lw=1.2,
                    label="Routh bound k_lim")
    if result.tuned_k_i is not None:
        ax.axhline(result.tuned_k_i, color="C3", ls="--", lw=1.2,
                   label=f"tuned k_I = {result.tuned_k_i:.4g}")
    ax.plot([], [], "o", ms=4, mfc="none", mec="C2", label="no hunting")
    ax.plot([], [], "x", ms=4, mec="C3", label="unstable (above k_lim)")
    ax.set_yscale("log")
    ax.set_ylim(edges(k, True)[0], edges(k, True)[-1] * 1.5)
    ax.set_xlabel("target θ_d [deg]")
    ax.set_ylabel(f"k_I [{result.gain_scale.unit}]")
    if title:
        ax.set_title(f"{params.name}: stick-slip hunting (exact return map)\n"
                     + "\n".join(textwrap.wrap(result.friction, 110)), fontsize=7)
    ax.legend(fontsize=7, loc="lower right")
    return [ax]
