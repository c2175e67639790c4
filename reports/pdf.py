"""The PDF report: A4 pages of figures with captions, a title page, page numbers."""

import datetime
import functools
import json
import math
import os
import pathlib
import tempfile
import textwrap

from ..symbolic import PRESETS, to_toml
from ..symbolic.results import format_gain
from ..tuning.studies import Skipped

from .export import write_atomic

__all__ = ["ReportPage", "build_report", "write_report", "A4_IN", "SECTIONS"]

A4_IN = (8.27, 11.69)
SECTIONS = ("Summary", "Static torque", "Dimensioning", "Stiffness and stability bound",
            "Stability map: angle and gain", "Stability map: angle and inertia",
            "Stability map: angle and tip payload", "Root loci", "Loop margins",
            "Simulated steps", "Simulated payloads", "Simulated tracking with a manual stop",
            "The paper against the model", "The paper's experiments at its gains",
            "Certificate", "The loop on a digital controller",
            "Dry friction: stick-slip and hunting")


class ReportPage:
    """One A4 page: a section title and the figure that is the page, drawn when it is first
    asked for (``write_report`` draws each page in the process that writes it).

    Parameters
    ----------
    title : str
        Section title, printed at the top of the page.
    draw : callable
        Makes the figure (no arguments; a ``matplotlib.figure.Figure``).

    Attributes
    ----------
    title : str
        As given.
    """

    def __init__(self, title, draw):
        self.title, self._draw, self._figure = title, draw, None

    @property
    def figure(self):
        """The page (``matplotlib.figure.Figure``), drawn on first use."""
        if self._figure is None:
            self._figure = self._draw()
        return self._figure


def _page(title, caption, nrows=1, height=0.62, **grid):
    from matplotlib.figure import Figure  # not pyplot: no global registry of open figures
    fig = Figure(figsize=A4_IN)
    fig.text(0.08, 0.955, title, fontsize=14, weight="bold", va="top")
    gs = fig.add_gridspec(nrows, 1, left=0.12, right=0.86, top=0.91, bottom=0.91 - height,
                          hspace=grid.pop("hspace", 0.3), **grid)
    fig.text(0.08, 0.91 - height - 0.05, textwrap.fill(caption, 100), fontsize=9, va="top",
             family="serif")
    return fig, gs


def _not_drawn(draw, titles_reasons):
    """The page of ``draw`` with the sections that could not be made said at its foot (the
    page before them: a page of their own would be an empty one)."""
    fig = draw()
    text = "\n".join(textwrap.fill(f"Not in this report: {title}. This page could not be made: "
                                   f"{reason}", 110) for title, reason in titles_reasons)
    fig.text(0.08, 0.05, text, fontsize=8, va="bottom", family="serif", color="0.25")
    return fig


def _report_date():
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        return datetime.datetime.fromtimestamp(int(epoch), datetime.timezone.utc).date()
    return datetime.date.today()


def build_report(study, *, version, progress=None):
    """The pages of a report from a computed study, each drawn when its figure is first asked
    for (``write_report`` draws every page in the process that writes it).

    Parameters
    ----------
    study : Study
        From ``kitune.tuning.studies.compute_study``.
    version : str
        kitune version printed on the title page.
    progress : callable, optional
        Called with a short text for each page that says it could not be made.

    Returns
    -------
    list of ReportPage
    """
    say = progress or (lambda text: None)
    drafts = [(SECTIONS[0], functools.partial(_title_page, study, version))]
    missing = {}  # page index -> the sections after it that are not drawn
    for title, part, pages in _sections(study):
        if isinstance(part, Skipped):
            if part.reason.startswith("left out"):
                continue  # asked for: --no-simulation
            say(f"page '{title}': {part.reason}")
            missing.setdefault(len(drafts) - 1, []).append((title, part.reason))
        else:
            drafts += [(title, draw) for draw in pages(part)]
    for index, sections in missing.items():
        title, draw = drafts[index]
        drafts[index] = (title, functools.partial(_not_drawn, draw, sections))
    return [ReportPage(title, draw) for title, draw in drafts]


def _one(draw):
    """A section of one page: its drawing functions from its part (``draw(part)`` makes the
    figure)."""
    return lambda part: [functools.partial(draw, part)]


def _sections(study):
    """(title, part, pages) for every section after the title page: ``pages(part)`` gives the
    functions that draw its pages (no arguments, each a figure)."""
    return [(SECTIONS[1], study.torque, _one(lambda part: _torque_page(study))),
            (SECTIONS[2], study.dimensioning, _one(lambda part: _dimensioning_page(study))),
            (SECTIONS[3], study.stiffness, _one(lambda part: _stiffness_page(study))),
            (SECTIONS[4], study.theta_k, _one(_theta_k_page)),
            (SECTIONS[5], study.theta_inertia, _one(lambda part: _gain_map_page(
                SECTIONS[5], part, _inertia_caption(study)))),
            (SECTIONS[6], study.theta_payload, _one(lambda part: _gain_map_page(
                SECTIONS[6], part, _payload_caption(study)))),
            (SECTIONS[7], study.loci, _one(_loci_page)),
            (SECTIONS[8], study.margins, _one(lambda part: _margins_page(study, part))),
            (SECTIONS[9], study.steps, _one(lambda part: _simulation_page(SECTIONS[9], part, (
                "Nonlinear step responses from rest to the paper's targets, with u "
                "clamped to its range and anti-windup, at the safe k_I (dashed: reference).")))),
            (SECTIONS[10], study.payloads, _one(lambda part: _simulation_page(
                SECTIONS[10], part, (
                    f"Steps with tip loads of 0 to {study.params.payload.mass_max:g} kg at the "
                    "same k_I: heavier loads slow the response and lower its damping.")))),
            (SECTIONS[11], study.hold, _one(lambda part: _simulation_page(SECTIONS[11], part, (
                "Sine tracking between 40° and 80° (period 5 s); the grey band is a manual "
                "stop of the link for 2 s, one period in (the reference at its lowest; the link "
                "is held wherever it is then), after which it is released. "
                "With a gain this small the joint may not follow a 5 s period at all.")))),
            (SECTIONS[12], study.paper, _paper_table_pages),
            (SECTIONS[13], study.paper, _one(_paper_runs_page)),
            (SECTIONS[14], study.certificate, _one(_certificate_page)),
            (SECTIONS[15], study.sampling, _one(lambda part: _sampling_page(study, part))),
            (SECTIONS[16], study.friction, _one(lambda part: _friction_page(study, part)))]


def _torque_page(study):
    from . import figures as F
    rr = study.reach
    fig, gs = _page(SECTIONS[1], (
        "Muscle torque without gravity for constant activations u (the paper's Fig. 4, for this "
        "geometry). Each dot is the open-loop equilibrium θ_eq(u) where the torque crosses zero; "
        f"the curves end at the reachable limit {rr.theta_max_deg:.1f}° ({rr.limited_by})."))
    F.plot_torque_family(study.torque, ax=fig.add_subplot(gs[0]))
    return fig


def _dimensioning_page(study):
    from . import figures as F
    params, rr = study.params, study.reach
    actual = (params.biceps.l0 / params.geometry.a, params.geometry.b / params.geometry.a)
    where = (f"this actuator's range {study.chart_deg:.1f}°" if rr.limited_by == "biceps" else
             f"the paper's 145° (this actuator's biceps never fully contracts: its range is "
             f"limited by the {rr.limited_by}, so the star lies off the curve)")
    fig, gs = _page(SECTIONS[2], (
        "How far the biceps must insert along the forearm (b/a) so that the full contraction "
        f"ε_max = {params.biceps.contraction_max:.3g} is reached exactly at {where}, as a "
        "function of the "
        "biceps length (the paper's Fig. 5), with the peak torque at u = 1 and the angle where "
        "it occurs. The star is this actuator."), nrows=3)
    F.plot_dimensioning(study.dimensioning, actual=actual,
                        axes=[fig.add_subplot(gs[i]) for i in range(3)])
    return fig


def _stiffness_page(study):
    from . import figures as F
    fig, gs = _page(SECTIONS[3], (
        "Top: joint stiffness S at the static equilibrium, and S_eff including gravity. Bottom: "
        "the Routh bound k_lim = f_v·S_eff/(I·f) (the paper's Fig. 6): gains below it are stable, "
        "but near it almost undamped. The red line is the safe k_I of the summary page, which "
        "also meets the margin requirements."), nrows=2)
    F.plot_stiffness_sweep(study.stiffness, k_i=study.k_i,
                           axes=[fig.add_subplot(gs[i]) for i in range(2)])
    return fig


def _theta_k_page(kmap):
    from . import figures as F
    fig, gs = _page(SECTIONS[4], (
        "Green: stable, red: unstable, over joint angle and integral gain at the link's own "
        "inertia. The black curve is k_lim; blue contours are phase margins and brown dashed "
        "ones the damping of the least-damped pole; the red line is the safe k_I."))
    F.plot_theta_k_map(kmap, ax=fig.add_subplot(gs[0]))
    return fig


def _inertia_caption(study):
    req, i_link = study.requirements, study.params.dynamics.inertia
    i_max = study.theta_inertia.y.values[-1]
    return (f"Top: k_lim over angle and inertia, from the link's own {i_link:g} kg m² to "
            f"{i_max:g} kg m². Bottom: the largest k_I meeting GM ≥ {req.gain_margin:g} and "
            f"PM ≥ {req.phase_margin_deg:g}° at each point; the safe gain is the smallest value "
            "over the tuned part of this map. Red regions: no k_I > 0 is stable.")


def _payload_caption(study):
    pl = study.params.payload
    return (f"As the previous page, but for a tip payload of 0 to {pl.mass_max:g} kg at "
            f"{pl.distance:g} m: it adds inertia and gravity torque together.")


def _gain_map_page(title, smap, caption):
    from . import figures as F
    fig, gs = _page(title, caption, nrows=2)
    F.plot_gain_map(smap, "k_lim_gravity", ax=fig.add_subplot(gs[0]))
    F.plot_gain_map(smap, "k_max", ax=fig.add_subplot(gs[1]))
    return fig


def _loci_page(loci):
    from . import figures as F
    fig, gs = _page(SECTIONS[7], (
        "Closed-loop poles as k_I grows from 0 to 3·k_lim, one colour per angle; the view is "
        "centred on the slow pole pair (the third pole lies near -f_v/I, far left). Circles mark "
        "the poles at the safe k_I; a locus crossing the vertical axis marks k_lim."))
    F.plot_root_loci(loci, ax=fig.add_subplot(gs[0]))
    return fig


def _margins_page(study, sweep):
    from . import figures as F
    fig, gs = _page(SECTIONS[8], (
        f"Gain, phase and delay margins across the tuned range at the safe k_I and the largest "
        f"inertia {study.domain.y_hi:g} kg m². The phase margin is lowest where the gain was "
        "bound; the delay margin is the extra loop delay the loop tolerates."), nrows=3)
    F.plot_margin_sweep(sweep, axes=[fig.add_subplot(gs[i]) for i in range(3)])
    return fig


def _simulation_page(title, result, caption):
    from . import figures as F
    st = result.runs[0].settings if result.runs else None
    if st is not None and st.sample_time > 0:
        caption += (f" The controller is sampled as configured: Ts = {st.sample_time:g} s "
                    f"({st.integrator}), delay {st.delay:g} s, valve lag {st.valve_tau:g} s, at "
                    f"the sampled loop's safe gain (last page).")
    fig, gs = _page(title, caption + " " + " ".join(n[0].upper() + n[1:] + "."
                                                    for n in result.notes[:3] + result.warnings),
                    nrows=2, height_ratios=[2, 1])
    F.plot_simulation(result, axes=[fig.add_subplot(gs[0]), fig.add_subplot(gs[1])])
    return fig


#: Columns of the paper-against-model table: (heading, left edge, characters per line).
_PAPER_COLUMNS = (("the paper", 0.06, 44), ("kitune", 0.355, 40), ("agrees", 0.625, 7),
                  ("to agree, one parameter at a time", 0.685, 43))


def _paper_table_pages(comparison):
    """The claims as a table over as many pages as it needs: the rows laid out here, each
    page's function drawing its own."""
    rows = []
    for c in comparison.claims:
        fix = ([f"(solving: {c.proxy})"] + c.to_agree_text()) if not c.agrees and c.proxy else []
        cells = [c.paper, f"{c.kitune}. Tolerance: {c.tolerance}.", "yes" if c.agrees else "NO",
                 fix]
        rows.append([sum((textwrap.wrap(t, width) for t in (cell if isinstance(cell, list)
                                                           else [cell])), [])
                     for cell, (_, _, width) in zip(cells, _PAPER_COLUMNS)])
    intro = textwrap.fill(
        "Each claim of Bonnaud et al. 2015 set against this actuator's model, the "
        "experiments replayed by the nonlinear simulation at the paper's gains (next page). "
        "For each disagreement: the factor on one parameter (or group) that makes the "
        "model meet the claim's linear proxy, or, where none in [0.001, 1000] does, how "
        "close it gets — a sensitivity, not a fit. " + " ".join(
            n[0].upper() + n[1:] + "." for n in comparison.notes), 118)
    step, pages, y = 0.0112, [], 0.0   # pages: (the header's y, [(y, row)])
    for row in rows:
        height = step * max(len(cell) for cell in row) + 0.012
        if not pages or y - height < 0.05:
            y = 0.925 if pages else 0.925 - 0.0125 * (intro.count("\n") + 1) - 0.01
            pages.append((y, []))
            y -= 0.018
        pages[-1][1].append((y, row))
        y -= height
    return [functools.partial(_paper_table_page, j, head, placed, intro if j == 0 else None)
            for j, (head, placed) in enumerate(pages)]


def _paper_table_page(j, head, placed, intro):
    """Page ``j`` of the claims table: its column headings at ``head``, its rows (y, cells)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=A4_IN)
    fig.text(0.08, 0.955, SECTIONS[12] + (" (continued)" if j else ""), fontsize=14,
             weight="bold", va="top")
    if intro is not None:
        fig.text(0.06, 0.925, intro, fontsize=7.5, va="top", family="serif")
    for heading, x, _ in _PAPER_COLUMNS:
        fig.text(x, head, heading, fontsize=8, weight="bold", va="top")
    for y, row in placed:
        fig.add_artist(_rule(fig, y + 0.004))
        for cell, (_, x, _) in zip(row, _PAPER_COLUMNS):
            bold = cell == ["NO"]
            fig.text(x, y, "\n".join(cell), fontsize=6.8, va="top", family="serif",
                     linespacing=1.2, weight="bold" if bold else "normal",
                     color="#b00000" if bold else "black")
    return fig


def _rule(fig, y):
    from matplotlib.lines import Line2D
    return Line2D([0.06, 0.96], [y, y], transform=fig.transFigure, color="0.6", lw=0.5)


def _paper_runs_page(comparison):
    from . import figures as F
    fig, gs = _page(SECTIONS[13], (
        "The paper's experiments on the model at the paper's gains (in bar/(rad s), converted "
        "with this actuator's pressure scale): steps to 20-100° at 0.005, 90° steps with tip "
        "loads 0-0.8 kg at 0.005 and at 0.004, and the 40-80° sine of period 5 s at 0.025 "
        "with a 2 s manual stop (grey). Dashed: the references. What the table calls agreeing "
        "or not is read off these runs."), nrows=2, height=0.7, hspace=0.35)
    sub = gs[0].subgridspec(1, 2, wspace=0.3), gs[1].subgridspec(1, 2, wspace=0.3)
    axes = [fig.add_subplot(sub[i][0, j]) for i in range(2) for j in range(2)]
    F.plot_paper_runs(comparison, axes=axes)
    return fig


def _certificate_page(part):
    from . import figures as F
    cert = part.certificate
    box = ", ".join(f"{k} in [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in cert.box.items())
    fig, gs = _page(SECTIONS[14], (
        f"Top: the requirements at the safe gain proven over the continuous box {box} by "
        f"branch and bound with rigorous ball arithmetic (python-flint) on kitune's CasADi "
        f"graph ({cert.boxes} boxes); 'proven' is a lower bound that "
        f"holds everywhere in the box, 'sampled' the smallest value found at box centres. The "
        f"gain is the one kitune tune recommends, a fixed step of 0.1 % below the sampled "
        f"optimum (which sits on its binding requirement's edge, where no proof can close). "
        f"Bottom: "
        f"around each target θ_d, the largest step from rest whose convergence is proven by a "
        f"Lyapunov level set V = (x - x_d)' P (x - x_d) <= c on which dV/dt < 0 is certified "
        f"for the nonlinear loop (kitune certify --region draws one; the set stays inside the "
        f"control's range, so saturation never acts in it)."), nrows=2, height=0.6,
        height_ratios=[1, 2])
    ax = fig.add_subplot(gs[0])
    ax.axis("off")
    from .tables import REQUIREMENT_NAMES
    rows = [[f"{REQUIREMENT_NAMES[r.name]} [{r.unit}]", f"{r.level:.4g}", r.status,
             f"{r.lower_bound:.6g}", f"{r.sampled_min:.6g}",
             f"{100 * r.gap:.2g} %" if math.isfinite(r.gap) else "-"]
            for r in cert.requirements]
    table = ax.table(cellText=rows, colLabels=["requirement", "level", "status", "proven",
                                               "sampled", "gap"], loc="center",
                     colWidths=[0.28, 0.1, 0.14, 0.16, 0.16, 0.16])
    table.auto_set_font_size(False)
    table.set_fontsize(8.5)
    table.scale(1, 1.4)
    F.plot_certified_steps(part.regions, ax=fig.add_subplot(gs[1]))
    return fig


def _sampling_page(study, part):
    from . import figures as F
    from ..symbolic.results import format_gain
    scale = study.params.pressure.gain_scale
    configured = part.configured
    where = ("" if part.matters_at is None else
             f" The safe gain moves by more than 1 % from Ts ≈ {part.matters_at:.3g} s on.")
    capped = ("" if not part.delays_capped else
              f" The delays stop at {part.delays[-1] / part.delay_sample_time:.0f} samples "
              f"({part.delays[-1]:.3g} s; each sample of delay is a state of the sampled "
              f"loop)" + (f", short of the continuous loop's delay margin at the worst case, "
                          f"{part.delay_margin_s:.3g} s." if math.isfinite(part.delay_margin_s)
                          else "."))
    conf = ""
    if configured is not None:
        c = configured
        conf = (f" The configured controller (Ts = {c.sampling['sample_time_s']:g} s, "
                f"{c.sampling['integrator']}, delay {c.sampling['delay_s']:g} s, valve lag "
                f"{c.sampling['valve_tau_s']:g} s) needs {format_gain(c.k_i, scale, 4)} "
                f"({c.k_i / part.k_continuous:.4g} × the continuous gain; "
                f"{c.binding.replace('_', ' ')} binds at "
                f"θ = {c.worst_theta_deg:.3g}°; all met on {c.grid_points} points: "
                f"{'yes' if c.all_met else 'NO'}); the simulated pages run that loop at that "
                f"gain.")
    fig, gs = _page(SECTIONS[15], (
        f"The integral controller as a computer runs it: u[n+1] = u[n] + Ts k_I e[n] behind a "
        f"zero-order hold, the plant discretised exactly (kitune tune --sample-time). Top: the "
        f"largest gain meeting GM ≥ {study.requirements.gain_margin:g} and PM ≥ "
        f"{study.requirements.phase_margin_deg:g}° on the sampled loop at every point of a "
        f"{part.grid[0]} × {part.grid[1]} θ × load grid, over the continuous loop's "
        f"{format_gain(part.k_continuous, scale, 4)}, against Ts (damping and decay are not "
        f"applied).{where} Bottom: the same against a transport delay in the control path "
        f"(exact, no Padé), at Ts = {part.delay_sample_time:.3g} s; a delay adds phase lag "
        f"where the loop crosses over, and can also move the phase crossover off a lightly "
        f"damped resonance.{capped}{conf}"), nrows=2, height=0.58)
    F.plot_sampling_gain(part, axes=[fig.add_subplot(gs[0]), fig.add_subplot(gs[1])])
    return fig


def _friction_page(study, part):
    from . import figures as F
    from ..symbolic.results import format_gain
    scale = part.gain_scale
    at_safe = [p for p in part.points if p.k_i == part.tuned_k_i]
    hunting = [p for p in at_safe if p.hunts]
    said = ("At the safe gain the joint hunts at "
            + ", ".join(f"{p.theta_d_deg:g}° (amplitude {p.amplitude_deg:.3g}°, period "
                        f"{p.period_s:.3g} s)" for p in hunting) + "."
            if hunting else "At the safe gain the joint does not hunt at these angles; a "
            f"{at_safe[0].step_deg:g}° step ends within "
            + ", ".join(f"{p.error_band_deg:.3g}° at {p.theta_d_deg:g}°" for p in at_safe
                        if p.error_band_deg is not None) + ".")
    disagree = sum(p.linear_stable and p.hunts != p.describing_function.predicts_cycle
                   for p in part.points)
    undecided = [p for p in part.points if p.undecided]
    if undecided:
        from ..tuning.hunting import RUN_EVALUATIONS
        said += (f" At {len(undecided)} of the {len(part.points)} points some scanned stick "
                 f"errors are undecided: their runs of the map exceeded {RUN_EVALUATIONS} "
                 f"evaluations (slips creeping onto the target for hours), and 'no hunting' "
                 f"there is about the others.")
    fig, gs = _page(SECTIONS[16], (
        f"{part.friction[0].upper() + part.friction[1:]}: Karnopp's model with a Stribeck "
        f"curve, integrated exactly (events where ω reaches 0 and where the applied torque "
        f"reaches the stiction level; the simulated pages stick and slip too). Whether integral "
        f"action makes the joint hunt, at {format_gain(part.tuned_k_i, scale, 4)} (the safe "
        f"gain), half and a quarter of it: the attracting limit cycles of the exact "
        f"stick-to-stick return map (fixed points of P², stable where |dP²/dθ| < 1), their "
        f"amplitude in colour; circles: no hunting. {said} The describing function of the "
        f"friction, which ignores sticking, disagrees with the map at {disagree} of "
        f"{len(part.points)} points: below the Routh bound it never predicts a cycle "
        f"(kitune hunt)."), height=0.5)
    F.plot_hunting(None, study.params, part, axes=fig.add_subplot(gs[0]), k_lim=False,
                   title=False)
    return fig


def _title_page(study, version):
    from matplotlib.figure import Figure
    params = study.params
    fig = Figure(figsize=A4_IN)
    # a config's name is its path: the title names the file, the path may be long
    name = pathlib.Path(params.name).name if params.name not in PRESETS else params.name
    name = name if len(name) <= 48 else name[:45] + "..."
    fig.text(0.08, 0.955, f"kitune report: {name}", fontsize=17, weight="bold", va="top")
    fig.text(0.08, 0.925, f"kitune {version} · {_report_date().isoformat()} · single integral "
             "action on an antagonistic artificial-muscle joint (Bonnaud et al. 2015)",
             fontsize=9, va="top")
    text = "\n".join(textwrap.fill(line, 92) if line else "" for line in _summary_lines(study))
    fig.text(0.08, 0.89, text, fontsize=9.5, va="top", family="serif", linespacing=1.4)
    # the listing starts below the summary, whatever its length, and shrinks to end above
    # the footer (heights in figure fractions: points / the page's height in points)
    page_pt = A4_IN[1] * 72
    top = 0.89 - (text.count("\n") + 1) * 9.5 * 1.4 / page_pt - 0.02
    fig.text(0.08, top, "Parameters (SI units; reads back with kitune --config)", fontsize=11,
             weight="bold", va="top")
    lines = [line for line in to_toml(params, describe=False).splitlines() if line.strip()]
    lines[0] = f"name = {json.dumps(name)}"  # the file's name, as the title says it
    room = top - 0.03 - 0.06
    columns = [lines]
    if room * page_pt / (len(lines) * 1.25) < 6.0:  # two columns, split at a section
        starts = [j for j, line in enumerate(lines) if line.startswith("[")] or [0]
        cut = min(starts, key=lambda j: abs(j - len(lines) / 2)) or len(lines) // 2
        columns = [lines[:cut], lines[cut:]]
    # as tall as the page allows, and no wider than a column (a monospace glyph is 0.6 em)
    width_pt = (0.84 if len(columns) == 1 else 0.41) * A4_IN[0] * 72
    size = min(7.2, room * page_pt / (max(len(c) for c in columns) * 1.25),
               width_pt / (0.6 * max(len(line) for line in lines)))
    for x, column in zip((0.08, 0.51), columns):
        fig.text(x, top - 0.03, "\n".join(column), fontsize=size, va="top",
                 family="monospace", linespacing=1.25)
    return fig


def _summary_lines(study):
    rr, req, domain, tuned = study.reach, study.requirements, study.domain, study.tuned
    lines = ["Summary of results", "",
             f"Reachable range: 0 to {rr.theta_max_deg:.1f} deg, limited by the {rr.limited_by}."]
    lo, hi = math.degrees(domain.theta_lo), math.degrees(domain.theta_hi)
    load = (f"inertias {domain.y_lo:g} to {domain.y_hi:g} kg m^2" if domain.kind == "inertia"
            else f"tip payloads up to {domain.y_hi:g} kg")
    lines.append(f"Tuned for theta_d in [{lo:g}, {hi:g}] deg and {load}; requirements: gain "
                 f"margin >= {req.gain_margin:g} ({20 * math.log10(req.gain_margin):.1f} dB), "
                 f"phase margin >= {req.phase_margin_deg:g} deg, damping >= {req.damping_min:g}, "
                 f"decay rate >= {req.decay_rate_min:g} 1/s.")
    lines += [f"Note: {n}." for n in domain.notes]
    if isinstance(tuned, Skipped):
        return lines + [f"No k_I meets these requirements: {tuned.reason}."]
    m, v = tuned.margins_at_worst, tuned.verified
    configured = getattr(study.sampling, "configured", None)
    if configured is not None:  # the answer is the gain of the loop as it runs
        c = configured.sampling
        lines.append(f"Safe integral gain for the loop as configured (sampled at Ts = "
                     f"{c['sample_time_s']:g} s, {c['integrator']}, delay {c['delay_s']:g} s, "
                     f"valve lag {c['valve_tau_s']:g} s): "
                     f"{format_gain(configured.k_i, tuned.gain_scale)} (GM and PM on "
                     f"{configured.grid_points} points; the last page). The continuous loop's, "
                     f"for comparison, below.")
    optimum = (f"the sampled optimum {format_gain(tuned.k_i, tuned.gain_scale)} (largest "
               f"gain meeting every requirement on the grid; admissible range "
               f"[{tuned.k_range[0]:.3g}, {tuned.k_range[1]:.4g}])")
    if study.proven:
        proof = study.proof
        lines.append(f"Safe integral gain{' of the continuous loop' if configured else ''}: "
                     f"{format_gain(proof.k_i, tuned.gain_scale)}, proven: every requirement "
                     f"holds everywhere in the continuous domain (the certificate page), "
                     f"{proof.below_percent:.2g} % below {optimum}.")
    else:
        lines.append(f"Safe integral gain{' of the continuous loop' if configured else ''}: "
                     f"{optimum[len('the sampled optimum '):]}; verified on samples, not "
                     f"proven ({study.proof.reason}).")
    lines.append(f"Worst case: theta = {tuned.worst_theta_deg:.1f} deg, inertia "
                 f"{tuned.worst_inertia:.4g} kg m^2; binding requirement: {tuned.binding}. "
                 f"There: GM {m.gain_margin:.4g}, PM {m.phase_margin_deg:.3g} deg, "
                 f"delay margin {m.delay_margin_s:.3g} s, damping {m.damping_min:.3g}, "
                 f"decay rate {m.decay_rate:.3g} 1/s.")
    lines.append(f"Verified on {v.grid_points} points of the domain (closed-form margins, "
                 f"poles from the AD Jacobian), {v.python_control_points} of them, the tightest, "
                 f"also with python-control (largest differences: GM "
                 f"{v.max_gain_margin_difference:.1g} "
                 f"relative, PM {v.max_phase_margin_difference_deg:.1g} deg): min GM "
                 f"{v.min_gain_margin:.4g}, min PM {v.min_phase_margin_deg:.4g} deg, "
                 f"min damping {v.min_damping:.3g}, min decay rate "
                 f"{v.min_decay_rate:.3g} 1/s; all requirements met: "
                 f"{'yes' if v.all_met else 'NO'}.")
    lines.append(f"Predicted settling time at the worst case (4 / decay rate): "
                 f"{tuned.settling_time_s_worst:.4g} s; at the slowest verified point of the "
                 f"domain: {v.slowest_settling_time_s:.4g} s.")
    routh = study.routh
    if not isinstance(routh, Skipped):
        lines += ["", f"Reading: the Routh bound alone would allow gains up to "
                      f"{format_gain(routh.k_i, routh.gain_scale)} (at "
                      f"{routh.worst_theta_deg:.0f} deg), but there the slow pole "
                      f"pair sits on the imaginary axis and just below it is almost undamped. "
                      f"The requirements lower the gain by a factor of "
                      f"{routh.k_i / tuned.k_i:.3g}; the binding one is {tuned.binding}."]
    return lines


#: Seconds a section's page takes to draw and write on one process (the least of three runs
#: on each preset, and on the default one with dry friction; a page of another section counts
#: as ``_DRAW_DEFAULT``): what ``write_report`` balances between its two processes.
_DRAW_SECONDS = dict(zip(SECTIONS, (0.21, 0.10, 0.16, 0.21, 0.26, 0.40, 0.40, 0.15, 0.16, 0.16,
                                    0.16, 0.16, 0.24, 0.35, 0.19, 0.30, 0.25), strict=True))
_DRAW_DEFAULT = 0.2


def _halves(pages):
    """The pages' indices in two halves of about equal drawing time: the longest page first,
    each to the half with less time so far (the first on a tie); each half in page order. It
    depends on the titles only, so the split, and the file, are the same on one process or
    two."""
    time, halves = [0.0, 0.0], [[], []]
    for k in sorted(range(len(pages)),
                    key=lambda k: -_DRAW_SECONDS.get(pages[k].title, _DRAW_DEFAULT)):
        j = 0 if time[0] <= time[1] else 1
        time[j] += _DRAW_SECONDS.get(pages[k].title, _DRAW_DEFAULT)
        halves[j].append(k)
    return [sorted(half) for half in halves if half]


def write_report(path, pages, *, title, subject, version, workers=None):
    """Write the pages as one PDF, numbered, with metadata; atomically.

    The pages are drawn into two files, halves of about equal drawing time (``_halves``), each
    by a process of its own where ``workers`` allows two, and joined (``pdfjoin.join_pdfs``):
    the file is the same byte for byte on one process or two.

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
    workers : int, optional
        1 or 2 processes; default ``kitune.tuning.studies.default_workers()`` (2 on Linux with
        two cores when this process runs no other thread).
    """
    from matplotlib.backends.backend_pdf import PdfPages

    from ..tuning.studies import PartBatch, default_workers
    from .pdfjoin import join_pdfs
    n = len(pages)
    meta = {"Title": title, "Subject": subject, "Creator": f"kitune {version}",
            "Author": "kitune"}  # CreationDate: now, or SOURCE_DATE_EPOCH when set
    halves = [[(k + 1, pages[k]) for k in half] for half in _halves(pages)]
    where = {k: (j, i) for j, half in enumerate(halves) for i, (k, _) in enumerate(half)}

    def write(tmp):
        folder = tempfile.TemporaryDirectory(prefix=".kitune-pages-",
                                             dir=os.path.dirname(tmp) or ".")
        with folder:
            files = [os.path.join(folder.name, f"{j}.pdf") for j in range(len(halves))]

            def draw(j):
                def part(say):
                    with PdfPages(files[j], metadata=meta) as pdf:
                        for k, page in halves[j]:  # drawn here, in the process that writes it
                            fig = page.figure
                            fig.text(0.5, 0.025, f"page {k} of {n}", ha="center", fontsize=8,
                                     color="0.3")
                            fig.text(0.92, 0.025, "kitune", ha="right", fontsize=8,
                                     color="0.5")
                            pdf.savefig(fig)
                return f"pages {j}", part
            # the second process takes the second half (the list's front), this one the first
            PartBatch([draw(j) for j in reversed(range(len(halves)))], lambda text: None,
                      default_workers() if workers is None else workers).results()
            joined = join_pdfs([pathlib.Path(f).read_bytes() for f in files],
                               [where[k] for k in range(1, n + 1)])
        pathlib.Path(tmp).write_bytes(joined)
    write_atomic(path, write)
