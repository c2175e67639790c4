"""The PDF report: A4 pages of figures with captions, a title page, page numbers."""

import datetime
import math
import os
import textwrap
from dataclasses import dataclass

import numpy as np

from ..symbolic import InfeasibleError, build_actuator_model, to_toml
from ..symbolic.dimensioning import dimensioning_chart
from ..symbolic.statics import reachable_range, stiffness_sweep, torque_family

from .export import write_atomic

__all__ = ["ReportPage", "build_report", "write_report", "A4_IN", "SECTIONS"]

A4_IN = (8.27, 11.69)
SECTIONS = ("Summary", "Static torque", "Dimensioning", "Stiffness and stability bound",
            "Stability map: angle and gain", "Stability map: angle and inertia",
            "Stability map: angle and tip payload", "Root loci", "Loop margins",
            "Simulated steps", "Simulated payloads", "Simulated tracking with a manual stop")


@dataclass
class ReportPage:
    """One A4 page: a section title, a figure and its caption.

    Attributes
    ----------
    title : str
        Section title, printed at the top of the page.
    figure : matplotlib.figure.Figure
        The page.
    caption : str
        One to three sentences: what it shows and how to read it.
    """

    title: str
    figure: object
    caption: str


def _page(title, caption, nrows=1, height=0.62, **grid):
    from matplotlib.figure import Figure  # not pyplot: no global registry of open figures
    fig = Figure(figsize=A4_IN)
    fig.text(0.08, 0.955, title, fontsize=14, weight="bold", va="top")
    gs = fig.add_gridspec(nrows, 1, left=0.12, right=0.86, top=0.91, bottom=0.91 - height,
                          hspace=grid.pop("hspace", 0.3), **grid)
    fig.text(0.08, 0.91 - height - 0.05, textwrap.fill(caption, 100), fontsize=9, va="top",
             family="serif")
    return fig, gs


def _report_date():
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        return datetime.datetime.fromtimestamp(int(epoch), datetime.timezone.utc).date()
    return datetime.date.today()


def build_report(params, *, version, simulate=True, progress=None):
    """Compute everything the report shows and draw its pages.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    version : str
        kitune version printed on the title page.
    simulate : bool
        Include the simulated responses.
    progress : callable, optional
        Called with a short text before each step that may take a while.

    Returns
    -------
    pages : list of ReportPage
    summary : dict
        The numbers on the title page (``k_i`` is None if no gain meets the requirements).
    """
    from ..tuning.margins import margin_sweep
    from ..tuning.optimise import choose_integral_gain, tuning_domain
    from ..tuning.rlocus import root_locus_sweep
    from ..tuning.settings import Requirements
    from ..tuning.simulate import run_scenario
    from ..tuning.stability_map import theta_inertia_map, theta_k_map, theta_payload_map

    from . import figures as F

    say = progress or (lambda text: None)
    model = build_actuator_model()
    t = params.tuning
    req = Requirements(t.gain_margin, t.phase_margin_deg, t.damping_min, t.decay_rate_min)
    domain = tuning_domain(params)
    rr = reachable_range(params)
    say("tuning the integral gain and verifying it with python-control")
    try:
        tuned = choose_integral_gain(model, params, domain, req)
        infeasible = None
    except InfeasibleError as err:
        tuned, infeasible = None, str(err)
    k_i = tuned.k_i if tuned is not None else None
    summary = {"k_i": k_i, "infeasible": infeasible, "theta_max_deg": rr.theta_max_deg,
               "limited_by": rr.limited_by}
    routh = None
    if tuned is not None:  # what the Routh bound alone would allow, for the summary's comparison
        routh = choose_integral_gain(model, params, domain, Requirements(1.0, 0.0), verify=False)
    pages = [_title_page(params, version, rr, req, domain, tuned, infeasible, routh)]

    say("static model, dimensioning and stiffness")
    fam = torque_family(params)
    fig, gs = _page(SECTIONS[1], (
        "Muscle torque without gravity for constant activations u (the paper's Fig. 4, for this "
        "geometry). Each dot is the open-loop equilibrium θ_eq(u) where the torque crosses zero; "
        f"the curves end at the reachable limit {rr.theta_max_deg:.1f}° ({rr.limited_by})."))
    F.plot_torque_family(fam, ax=fig.add_subplot(gs[0]))
    pages.append(ReportPage(SECTIONS[1], fig, ""))

    biceps_limits = rr.limited_by == "biceps"
    chart_deg = rr.theta_max_deg if biceps_limits else 145.0
    chart = dimensioning_chart(params.biceps.eps_max, chart_deg)
    actual = (params.biceps.l0 / params.geometry.a, params.geometry.b / params.geometry.a)
    where = (f"this actuator's range {chart_deg:.1f}°" if biceps_limits else
             f"the paper's 145° (this actuator's biceps never fully contracts: its range is "
             f"limited by the {rr.limited_by}, so the star lies off the curve)")
    fig, gs = _page(SECTIONS[2], (
        "How far the biceps must insert along the forearm (b/a) so that the full contraction "
        f"ε_max = {params.biceps.eps_max:g} is reached exactly at {where}, as a function of the "
        "biceps length (the paper's Fig. 5), with the peak torque at u = 1 and the angle where "
        "it occurs. The star is this actuator."), nrows=3)
    F.plot_dimensioning(chart, actual=actual, axes=[fig.add_subplot(gs[i]) for i in range(3)])
    pages.append(ReportPage(SECTIONS[2], fig, ""))

    theta = np.deg2rad(np.linspace(max(1.0, 0.01 * rr.theta_max_deg), rr.theta_max_deg, 300))
    sweep = stiffness_sweep(params, theta)
    fig, gs = _page(SECTIONS[3], (
        "Top: joint stiffness S at the static equilibrium, and S_eff including gravity. Bottom: "
        "the Routh bound k_lim = f_v·S_eff/(I·f) (the paper's Fig. 6): gains below it are stable, "
        "but near it almost undamped. The red line is the safe k_I of the summary page, which "
        "also meets the margin requirements."), nrows=2)
    F.plot_stiffness_sweep(sweep, k_i=k_i, axes=[fig.add_subplot(gs[i]) for i in range(2)])
    pages.append(ReportPage(SECTIONS[3], fig, ""))

    say("stability maps")
    th_map = np.deg2rad(np.linspace(min(5.0, rr.theta_max_deg / 2), rr.theta_max_deg, 121))
    k_lim_top = float(np.nanmax(np.where(sweep.k_lim_gravity > 0, sweep.k_lim_gravity, np.nan)))
    k_bottom = k_lim_top * 3e-7 if k_i is None else min(k_lim_top * 3e-7, k_i / 10)
    kmap = theta_k_map(model, params, th_map, np.geomspace(k_bottom, 3 * k_lim_top, 160),
                       k_mark=k_i)
    fig, gs = _page(SECTIONS[4], (
        "Green: stable, red: unstable, over joint angle and integral gain at the link's own "
        "inertia. The black curve is k_lim; blue contours are phase margins and brown dashed "
        "ones the damping of the least-damped pole; the red line is the safe k_I."))
    F.plot_theta_k_map(kmap, ax=fig.add_subplot(gs[0]))
    pages.append(ReportPage(SECTIONS[4], fig, ""))

    i_link = params.dynamics.inertia
    i_max = max(t.inertia_max, 1.0001 * i_link)
    imap = theta_inertia_map(model, params, th_map, np.linspace(i_link, i_max, 80),
                             gain_margin=req.gain_margin, phase_margin_deg=req.phase_margin_deg)
    fig, gs = _page(SECTIONS[5], (
        f"Top: k_lim over angle and inertia, from the link's own {i_link:g} kg m² to "
        f"{i_max:g} kg m². Bottom: the largest k_I meeting GM ≥ {req.gain_margin:g} and "
        f"PM ≥ {req.phase_margin_deg:g}° at each point; the safe gain is the smallest value over "
        "the tuned part of this map. Red regions: no k_I > 0 is stable."), nrows=2)
    ax = [fig.add_subplot(gs[i]) for i in range(2)]
    F.plot_gain_map(imap, "k_lim_gravity", ax=ax[0])
    F.plot_gain_map(imap, "k_max", ax=ax[1])
    pages.append(ReportPage(SECTIONS[5], fig, ""))

    if params.payload.mass_max > 0:
        pmap = theta_payload_map(model, params, th_map,
                                 np.linspace(0, params.payload.mass_max, 60),
                                 gain_margin=req.gain_margin,
                                 phase_margin_deg=req.phase_margin_deg)
        fig, gs = _page(SECTIONS[6], (
            f"As the previous page, but for a tip payload of 0 to {params.payload.mass_max:g} kg "
            f"at {params.payload.distance:g} m: it adds inertia and gravity torque together."),
            nrows=2)
        ax = [fig.add_subplot(gs[i]) for i in range(2)]
        F.plot_gain_map(pmap, "k_lim_gravity", ax=ax[0])
        F.plot_gain_map(pmap, "k_max", ax=ax[1])
        pages.append(ReportPage(SECTIONS[6], fig, ""))

    say("root loci and margins")
    loci = root_locus_sweep(model, params, np.deg2rad(np.linspace(
        max(t.theta_min_deg, 1.0), min(t.theta_max_deg, rr.theta_max_deg), 7)), k_i=k_i)
    fig, gs = _page(SECTIONS[7], (
        "Closed-loop poles as k_I grows from 0 to 3·k_lim, one colour per angle; the view is "
        "centred on the slow pole pair (the third pole lies near -f_v/I, far left). Circles mark "
        "the poles at the safe k_I; a locus crossing the vertical axis marks k_lim."))
    F.plot_root_loci(loci, ax=fig.add_subplot(gs[0]))
    pages.append(ReportPage(SECTIONS[7], fig, ""))

    if k_i is not None:
        th_m = np.deg2rad(np.linspace(domain.theta_lo * 180 / math.pi,
                                      domain.theta_hi * 180 / math.pi, 121))
        ms = margin_sweep(model, params, th_m, k_i, inertia=domain.y_hi)
        fig, gs = _page(SECTIONS[8], (
            f"Gain, phase and delay margins across the tuned range at the safe k_I and the "
            f"largest inertia {domain.y_hi:g} kg m². The phase margin is lowest where the gain was "
            "bound; the delay margin is the extra loop delay the loop tolerates."), nrows=3)
        F.plot_margin_sweep(ms, axes=[fig.add_subplot(gs[i]) for i in range(3)])
        pages.append(ReportPage(SECTIONS[8], fig, ""))

    if simulate and k_i is not None:
        say("simulating the paper's experiments")
        sims = [
            (SECTIONS[9], run_scenario(model, params, "steps", k_i, targets_deg=_targets(params)),
             "Nonlinear step responses from rest at 5° to the paper's targets, with u clamped "
             "to [0, 1] and anti-windup, at the safe k_I (dashed: reference)."),
        ]
        payload_target = min(90.0, 0.9 * rr.theta_max_deg)
        if params.payload.mass_max > 0:
            loads = np.linspace(0, params.payload.mass_max, 5)
            try:
                sims.append((SECTIONS[10], run_scenario(
                    model, params, "payload", k_i, payloads=loads,
                    payload_target_deg=payload_target),
                    f"Steps to {payload_target:g}° with tip loads of 0 to "
                    f"{params.payload.mass_max:g} kg at the same k_I: heavier loads slow the "
                    "response and lower its damping."))
            except Exception as err:  # a load the muscles cannot hold: say so on the page
                summary.setdefault("notes", []).append(f"payload runs skipped: {err}")
        hold = run_scenario(model, params, "hold", k_i)
        sims.append((SECTIONS[11], hold,
                     "Sine tracking between 40° and 80° (period 5 s); the grey band is a manual "
                     "stop of the link for 2 s at its lowest point, after which it is released. "
                     "With a gain this small the joint may not follow a 5 s period at all."))
        for title, res, caption in sims:
            fig, gs = _page(title, caption + " " + " ".join(n[0].upper() + n[1:] + "."
                                                            for n in res.notes[:3]),
                            nrows=2, height_ratios=[2, 1])
            F.plot_simulation(res, axes=[fig.add_subplot(gs[0]), fig.add_subplot(gs[1])])
            pages.append(ReportPage(title, fig, ""))
    return pages, summary


def _targets(params):
    limit = reachable_range(params).theta_max_deg
    return tuple(v for v in (20.0, 40.0, 60.0, 80.0, 100.0) if v < limit)


def _title_page(params, version, rr, req, domain, tuned, infeasible, routh):
    from matplotlib.figure import Figure
    fig = Figure(figsize=A4_IN)
    fig.text(0.08, 0.955, f"kitune report: {params.name}", fontsize=17, weight="bold", va="top")
    fig.text(0.08, 0.925, f"kitune {version} · {_report_date().isoformat()} · single integral "
             "action on an antagonistic artificial-muscle joint (Bonnaud et al. 2015 model)",
             fontsize=9, va="top")
    lines = ["Summary of results", ""]
    lines.append(f"Reachable range: 0 to {rr.theta_max_deg:.1f} deg, limited by the "
                 f"{rr.limited_by}.")
    lo, hi = math.degrees(domain.theta_lo), math.degrees(domain.theta_hi)
    load = (f"inertias {domain.y_lo:g} to {domain.y_hi:g} kg m^2" if domain.kind == "inertia"
            else f"tip payloads up to {domain.y_hi:g} kg")
    lines.append(f"Tuned for theta_d in [{lo:g}, {hi:g}] deg and {load}; requirements: gain "
                 f"margin >= {req.gain_margin:g} ({20 * math.log10(req.gain_margin):.1f} dB), "
                 f"phase margin >= {req.phase_margin_deg:g} deg, damping >= {req.damping_min:g}, "
                 f"decay rate >= {req.decay_rate_min:g} 1/s.")
    if tuned is None:
        lines.append(f"No k_I meets these requirements: {infeasible}.")
    else:
        m, v = tuned.margins_at_worst, tuned.verified
        kbar = (f" = {tuned.k_i * params.controller.p_max_bar:.4g} bar/(rad s)"
                if params.controller.p_max_bar else "")
        lines.append(f"Safe integral gain: k_I = {tuned.k_i:.4g} 1/(rad s){kbar} (largest gain "
                     f"meeting every requirement everywhere; admissible range "
                     f"[{tuned.k_range[0]:.3g}, {tuned.k_range[1]:.4g}]).")
        lines.append(f"Worst case: theta = {tuned.worst_theta_deg:.1f} deg, inertia "
                     f"{tuned.worst_inertia:.4g} kg m^2; binding requirement: {tuned.binding}. "
                     f"There: GM {m['gain_margin']:.4g}, PM {m['phase_margin_deg']:.3g} deg, "
                     f"delay margin {m['delay_margin_s']:.3g} s, damping {m['damping_min']:.3g}, "
                     f"decay rate {m['decay_rate']:.3g} 1/s.")
        lines.append(f"Verified with python-control on {v['grid_points']} points: min GM "
                     f"{v['min_gain_margin']:.4g}, min PM {v['min_phase_margin_deg']:.4g} deg, "
                     f"min damping {v['min_damping']:.3g}, min decay rate "
                     f"{v['min_decay_rate']:.3g} 1/s; all requirements met: "
                     f"{'yes' if v['all_met'] else 'NO'}.")
        slowest = 4.0 / v["min_decay_rate"] if v["min_decay_rate"] > 0 else math.inf
        lines.append(f"Predicted settling time at the worst case (4 / decay rate): "
                     f"{tuned.settling_time_s_worst:.4g} s; at the slowest verified point of the "
                     f"domain: {slowest:.4g} s.")
        lines.append("")
        lines.append(f"Reading: the Routh bound alone would allow k_I up to {routh.k_i:.4g} "
                     f"1/(rad s) (at {routh.worst_theta_deg:.0f} deg), but there the slow pole "
                     f"pair sits on the imaginary axis and just below it is almost undamped. "
                     f"The requirements lower the gain by a factor of "
                     f"{routh.k_i / tuned.k_i:.3g}; the binding one is {tuned.binding}.")
    text = "\n".join(textwrap.fill(line, 92) if line else "" for line in lines)
    fig.text(0.08, 0.89, text, fontsize=9.5, va="top", family="serif", linespacing=1.4)
    fig.text(0.08, 0.55, "Parameters (SI units; reads back with kitune --config)", fontsize=11,
             weight="bold", va="top")
    toml = "\n".join(line for line in to_toml(params).splitlines() if line.strip())
    fig.text(0.08, 0.525, toml, fontsize=7.2, va="top", family="monospace", linespacing=1.25)
    return ReportPage(SECTIONS[0], fig, "")


def write_report(path, pages, *, title, subject, version):
    """Write the pages as one PDF, numbered, with metadata; atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination .pdf.
    pages : list of ReportPage
        In order.
    title : str
        PDF title.
    subject : str
        PDF subject.
    version : str
        kitune version, for the creator field.
    """
    from matplotlib.backends.backend_pdf import PdfPages
    n = len(pages)
    for k, page in enumerate(pages, 1):
        page.figure.text(0.5, 0.025, f"page {k} of {n}", ha="center", fontsize=8, color="0.3")
        page.figure.text(0.92, 0.025, "kitune", ha="right", fontsize=8, color="0.5")
    meta = {"Title": title, "Subject": subject, "Creator": f"kitune {version}",
            "Author": "kitune"}  # CreationDate: now, or SOURCE_DATE_EPOCH when set

    def write(tmp):
        with PdfPages(tmp, metadata=meta) as pdf:
            for page in pages:
                pdf.savefig(page.figure)
    write_atomic(path, write)
