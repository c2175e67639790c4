"""The explorer's page: Panel widgets and Bokeh figures over an ``Explorer``.

The linear views (margins across θ, the numbers at θ_d, Bode, Nyquist, root locus, the
map's lines) are redrawn in the callback of the control that changed, their changes held and
sent as one message; the step response follows in a task of its own, so the page never waits
for it, and a result that is no longer the current state's is dropped. Long jobs (tune, the
report) run in a worker thread with a progress bar.

What keeps a change near 130 ms in the browser (``benchmarks/bench_explore.py``): the map is one
bitmap and the lines that follow the controls are overlays (a moved line repaints no data);
axes that would change width with every value keep fixed ranges (a new width lays the whole
page out again); the inputs skip Panel's 50 ms debounce; and the page's HTML panes send their
stylesheets once at load rather than at the first change.
"""

import asyncio
import functools
import html
import math
import socket
import time

import numpy as np

from ...symbolic import ActuatorError
from ...symbolic.errors import format_value
from ...symbolic.params import PARAMETERS, SCHEMA
from ._state import Explorer

__all__ = ["build_app", "serve_app", "require_panel"]

_STEP_AFTER_S = 0.05  # the simulation starts this long after the linear views are sent
_COLORS = {"unstable": "#f2b8b5", "stable": "#fce8a6", "meets": "#b7e1cd"}
#: The map's colours as RGBA bytes, indexed 0 unstable, 1 stable, 2 meets GM and PM.
_RGBA = np.array([[int(_COLORS[w][i:i + 2], 16) for i in (1, 3, 5)] + [255]
                  for w in ("unstable", "stable", "meets")], dtype=np.uint8)
_CSS = """
.kitune-error { color: #b3261e; font-size: 0.85em; min-height: 1.2em; }
.kitune-note { color: #444; font-size: 0.85em; }
table.kitune-at td { padding: 1px 8px; }
table.kitune-at td.v { text-align: right; font-family: monospace; }
"""


def require_panel():
    """Panel, or the message that says how to install it.

    Raises
    ------
    OptionError
        Panel is not installed.
    """
    try:
        import panel  # noqa: F401
    except ImportError:
        from ...symbolic import OptionError
        raise OptionError("kitune explore needs Panel: pip install 'kitune[explore]'") from None


def _numeric_keys():
    """The schema's numeric parameters with a valid range, for the parameter picker."""
    return [r.key for r in SCHEMA if not r.choices and r.lo is not None
            and not r.key.startswith("controller.")]


def _slider_range(key, value):
    """A slider's ends for a parameter: its valid range where finite, else around the value."""
    lo, hi = PARAMETERS[key].bounds()
    v = abs(value) if value else 1.0
    lo = lo if math.isfinite(lo) and lo > -1e3 * v else -3 * v
    hi = hi if math.isfinite(hi) and hi < 1e3 * v else 3 * v
    if lo <= 0 < value and hi > 10 * value:
        hi = 3 * value
    return float(lo), float(hi)


class _Page:
    """The widgets, the figures and their callbacks for one Explorer."""

    def __init__(self, explorer):
        import panel as pn
        self.pn, self.ex = pn, explorer
        self.version = 0          # the state's changes, for the simulation's results
        self.syncing = False      # widgets set by the page itself: not a user's change
        self.timings = {}
        self._controls()
        self._figures()
        self.refresh_map()
        self.refresh_linear()
        self.schedule_step()
        pn.state.onload(self._held(self._on_load))

    def _on_load(self):
        self._no_delay()
        self._settle_styles()

    def _no_delay(self):
        """TCP_NODELAY on the page's websocket: a Bokeh message goes out as several frames,
        and under Nagle's algorithm a frame can wait for the browser's delayed ACK (about
        12 ms less per change measured). Left as it is where the server's layout differs."""
        ctx = getattr(self.pn.state.curdoc, "session_context", None)
        session = getattr(ctx, "_session", None)
        for conn in getattr(session, "_subscribed_connections", ()):
            set_nodelay = getattr(getattr(conn, "_socket", None), "set_nodelay", None)
            if set_nodelay is not None:
                set_nodelay(True)

    def _settle_styles(self):
        """Panel's HTML panes send their stylesheets again on their first update after the
        page is rendered (new copies of the same sheets), and the browser then lays the whole
        page out again: 250-400 ms on the user's first change. Sent here, as the page loads."""
        doc = self.pn.state.curdoc
        if doc is None:
            return
        with doc.models.freeze():  # one recount of the document's models, not one per pane
            for pane in vars(self).values():
                if isinstance(pane, self.pn.pane.HTML):
                    pane.param.trigger("object")

    # -- controls -----------------------------------------------------------------------
    def _controls(self):
        pn, ex = self.pn, self.ex
        s = ex.settings
        k = s.k_i
        self.k_slider = pn.widgets.FloatSlider(
            label="log10 k_I", start=math.log10(k) - 2, end=math.log10(k) + 2, step=0.01,
            value=math.log10(k), css_classes=["kitune-k-slider"], width=260)
        self.k_input = pn.widgets.FloatInput(label=f"k_I [{ex.gain_unit}]", value=k,
                                             format="0.000000", width=200,
                                             css_classes=["kitune-k"])
        self.k_label = pn.pane.HTML("", css_classes=["kitune-note"])
        self.k_error = pn.pane.HTML("", css_classes=["kitune-error", "kitune-k-error"])
        self.theta_input = pn.widgets.FloatInput(label="target theta_d [deg]",
                                                 value=s.theta_d_deg, width=200,
                                                 css_classes=["kitune-theta"])
        self.theta_error = pn.pane.HTML("", css_classes=["kitune-error"])
        self.payload_input = pn.widgets.FloatInput(label="tip payload [kg]", value=s.payload,
                                                   width=200, css_classes=["kitune-payload"])
        self.payload_error = pn.pane.HTML("", css_classes=["kitune-error"])
        self.ts_input = pn.widgets.FloatInput(label="sample time Ts [s] (empty: continuous)",
                                              value=s.sample_time, width=200,
                                              css_classes=["kitune-ts"])
        self.delay_input = pn.widgets.FloatInput(label="delay [s]", value=s.delay, width=95,
                                                 css_classes=["kitune-delay"])
        self.valve_input = pn.widgets.FloatInput(label="valve lag [s]", value=s.valve_tau,
                                                 width=95, css_classes=["kitune-valve"])
        self.integrator = pn.widgets.Select(label="integrator", options=["euler", "tustin"],
                                            value=s.integrator or "euler", width=95)
        self.loop_error = pn.pane.HTML("", css_classes=["kitune-error"])
        self.key_input = pn.widgets.AutocompleteInput(
            label="parameter (type to search)", options=_numeric_keys(), case_sensitive=False,
            search_strategy="includes", min_characters=1, width=260,
            css_classes=["kitune-key"])
        self.key_value = pn.widgets.FloatInput(label="value", width=120, disabled=True,
                                               css_classes=["kitune-key-value"])
        self.key_slider = pn.widgets.FloatSlider(label="", start=0, end=1, value=0, step=1e-3,
                                                 disabled=True, width=260)
        self.key_note = pn.pane.HTML("", css_classes=["kitune-note"])
        self.key_error = pn.pane.HTML("", css_classes=["kitune-error", "kitune-key-error"])
        self.tune_button = pn.widgets.Button(label="tune", color="primary", width=90,
                                             css_classes=["kitune-tune"])
        self.tune_note = pn.pane.HTML("", css_classes=["kitune-note", "kitune-binding"])
        self.tune_error = pn.pane.HTML("", css_classes=["kitune-error", "kitune-tune-error"])
        self.save_path = pn.widgets.TextInput(label="config file (.toml)",
                                              placeholder="joint.toml", width=200,
                                              css_classes=["kitune-save-path"])
        self.save_button = pn.widgets.Button(label="save config", width=110,
                                             css_classes=["kitune-save"])
        self.report_path = pn.widgets.TextInput(label="report file (.pdf)",
                                                placeholder="report.pdf", width=200,
                                                css_classes=["kitune-report-path"])
        self.report_button = pn.widgets.Button(label="export report", width=110,
                                               css_classes=["kitune-report"])
        self.progress = pn.indicators.Progress(active=False, visible=False, width=260,
                                               css_classes=["kitune-progress"])
        self.file_note = pn.pane.HTML("", css_classes=["kitune-note", "kitune-file-note"])
        self.file_error = pn.pane.HTML("", css_classes=["kitune-error", "kitune-file-error"])
        self.command = pn.widgets.TextAreaInput(label="the commands of this view", height=110,
                                                width=300, css_classes=["kitune-command"])
        self.copy_button = pn.widgets.Button(label="copy command", width=120)
        self.copy_button.js_on_click(args={"area": self.command},
                                     code="navigator.clipboard.writeText(area.value)")
        self.status = pn.pane.HTML("", css_classes=["kitune-note", "kitune-status"])

        # Panel waits 50 ms for more events before it handles a browser's first change; a
        # typed value or a slider's step is one event, and a drag's later events merge while
        # the views are redrawn, so these answer at once.
        for w in (self.k_slider, self.k_input, self.theta_input, self.payload_input,
                  self.ts_input, self.delay_input, self.valve_input, self.integrator,
                  self.key_value, self.key_slider):
            w._debounce = 0
        self.k_slider.param.watch(self._held(self._on_slider), "value")
        self.k_input.param.watch(self._held(self._on_gain), "value")
        self.theta_input.param.watch(self._held(self._on_theta), "value")
        self.payload_input.param.watch(self._held(self._on_payload), "value")
        for w in (self.ts_input, self.delay_input, self.valve_input, self.integrator):
            w.param.watch(self._held(self._on_loop), "value")
        self.key_input.param.watch(self._held(self._on_key), "value")
        self.key_value.param.watch(self._held(self._on_key_value), "value")
        self.key_slider.param.watch(self._held(self._on_key_slider), "value")
        self.tune_button.on_click(self._on_tune)
        self.save_button.on_click(self._on_save)
        self.report_button.on_click(self._on_report)

    # -- figures ------------------------------------------------------------------------
    def _figures(self):
        from bokeh.events import DoubleTap, Tap
        from bokeh.models import ColumnDataSource, Range1d, Span
        from bokeh.plotting import figure
        unit = self.ex.gain_unit
        self.map_fig = figure(title="stability over theta x k_I (click: set theta_d, k_I)",
                              y_axis_type="log", width=520, height=340,
                              x_axis_label="theta [deg]", y_axis_label=f"k_I [{unit}]",
                              tools="tap,pan,wheel_zoom,reset", css_classes=["kitune-map"])
        # One bitmap, not a quad per cell: the grid is uniform in theta and in log k_I, so
        # on the log axis each pixel is exactly a cell, and the figure repaints in ~1 ms
        # (9801 quads took 40-60 ms at every move of the gain line).
        self.map_cells = ColumnDataSource({k: [] for k in ("image", "x", "y", "dw", "dh")})
        self.map_fig.image_rgba(image="image", x="x", y="y", dw="dw", dh="dh",
                                source=self.map_cells)
        self.map_lim = ColumnDataSource({"x": [], "y": []})
        self.map_fig.line("x", "y", source=self.map_lim, color="black", line_width=2)
        # The lines that follow the controls on the overlay layer: moving one repaints
        # neither the figure's data nor its axes.
        self.k_span = Span(location=1.0, dimension="width", line_color="#1a57b5",
                           line_width=2, level="overlay")
        self.tuned_span = Span(location=1.0, dimension="width", line_color="#146c2e",
                               line_dash="dashed", line_width=2, visible=False,
                               level="overlay")
        self.theta_span = Span(location=0.0, dimension="height", line_color="#1a57b5",
                               line_dash="dotted", line_width=2, level="overlay")
        for sp in (self.k_span, self.tuned_span, self.theta_span):
            self.map_fig.add_layout(sp)
        # Bokeh reports a second tap within 300 ms as a double tap, wherever it lands: both
        # set the point.
        for kind in (Tap, DoubleTap):
            self.map_fig.on_event(kind, self._held(self._on_tap))

        def small(title, y_label, **kw):
            f = figure(title=title, width=340, height=170, x_axis_label="theta [deg]",
                       y_axis_label=y_label, tools="pan,wheel_zoom,reset", **kw)
            src = ColumnDataSource({"x": [], "y": [], "req": []})
            f.line("x", "y", source=src, line_width=2)
            f.line("x", "req", source=src, line_color="#b3261e", line_dash="dashed")
            at = Span(location=0.0, dimension="height", line_color="#1a57b5",
                      line_dash="dotted", level="overlay")
            f.add_layout(at)
            return f, src, at
        # The gain margin's log axis spans whole decades, set with the data: a range that
        # followed every k_I changed its tick labels' width, and each change of that width
        # lays the whole page out again (about 60 ms).
        self.gm = small("gain margin across theta (dashed: required)", "GM [-]",
                        y_axis_type="log", y_range=Range1d(0.1, 10.0))
        self.pm = small("phase margin", "PM [deg]")
        self.zeta = small("least damping", "zeta [-]")

        self.bode_mag = figure(title="Bode at theta_d (dashed: sampled)", x_axis_type="log",
                               width=340, x_range=Range1d(1e-2, 1e2),
                               height=170, y_axis_label="|L| [dB]", tools="pan,wheel_zoom,reset")
        self.bode_phase = figure(x_axis_type="log", width=340, height=150,
                                 x_axis_label="omega [rad/s]", y_axis_label="phase [deg]",
                                 x_range=self.bode_mag.x_range, tools="pan,wheel_zoom,reset")
        self.bode = ColumnDataSource({"w": [], "mag": [], "ph": []})
        self.bode_z = ColumnDataSource({"w": [], "mag": [], "ph": []})
        for f, y in ((self.bode_mag, "mag"), (self.bode_phase, "ph")):
            f.line("w", y, source=self.bode, line_width=2)
            f.line("w", y, source=self.bode_z, line_width=2, line_dash="dashed",
                   color="#e36209")
        self.bode_mag.add_layout(Span(location=0.0, dimension="width", line_color="gray"))
        self.bode_phase.add_layout(Span(location=-180.0, dimension="width",
                                        line_color="gray"))
        self.nyq_fig = figure(title="Nyquist at theta_d (zoomed on -1)", width=340,
                              height=320, x_range=Range1d(-2.5, 1.0), y_range=Range1d(-2, 2),
                              x_axis_label="Re L", y_axis_label="Im L",
                              tools="pan,wheel_zoom,reset", match_aspect=True)
        self.nyq = ColumnDataSource({"re": [], "im": []})
        self.nyq_z = ColumnDataSource({"re": [], "im": []})
        self.nyq_fig.line("re", "im", source=self.nyq, line_width=2)
        self.nyq_fig.line("re", "im", source=self.nyq_z, line_width=2, line_dash="dashed",
                          color="#e36209")
        self.nyq_fig.scatter([-1.0], [0.0], marker="cross", size=12, color="#b3261e")
        self.locus_fig = figure(title="root locus at theta_d (x: at k_I)",
                                width=340, height=320, tools="pan,wheel_zoom,reset",
                                x_axis_label="Re", y_axis_label="Im")
        self.locus = ColumnDataSource({"re": [], "im": []})
        self.poles = ColumnDataSource({"re": [], "im": []})
        self.circle = ColumnDataSource({"re": [], "im": []})
        self.locus_fig.scatter("re", "im", source=self.locus, size=2, color="#7a7a7a")
        self.locus_fig.scatter("re", "im", source=self.poles, marker="x", size=12,
                               line_width=3, color="#b3261e")
        self.locus_fig.line("re", "im", source=self.circle, color="gray", line_dash="dashed")
        self.step_fig = figure(title="nonlinear step response to theta_d", width=520,
                               height=260, x_axis_label="t [s]", y_axis_label="theta [deg]",
                               tools="pan,wheel_zoom,reset")
        self.step_src = ColumnDataSource({"t": [], "theta": [], "ref": []})
        self.step_fig.line("t", "theta", source=self.step_src, line_width=2,
                           legend_label="theta")
        self.step_fig.line("t", "ref", source=self.step_src, line_dash="dashed", color="gray",
                           legend_label="theta_ref")
        self.step_fig.legend.location = "bottom_right"
        self.step_note = self.pn.pane.HTML("", css_classes=["kitune-note", "kitune-step"])
        self.at_table = self.pn.pane.HTML("", css_classes=["kitune-at-pane"])
        self.map_key = self.pn.pane.HTML(
            "".join(f"<span style='background:{_COLORS[k]};padding:0 6px'>&nbsp;</span> "
                    f"{text} &nbsp; " for k, text in (
                        ("meets", "meets GM and PM"), ("stable", "stable, below them"),
                        ("unstable", "unstable")))
            + "<br>black: stability limit; blue: k_I and theta_d; green dashed: tuned k_I",
            css_classes=["kitune-note"], width=520)

    # -- refreshes ----------------------------------------------------------------------
    def refresh_map(self):
        m = self.ex.stability_map()
        th, k = m.x.values, m.y.values
        dth = np.diff(th).mean() / 2
        r = np.sqrt(k[1] / k[0])
        req = self.ex.margins_requirements()
        stable = m.fields.get("stable_sampled", m.fields["stable"]) > 0.5
        meets = stable & (m.fields["gain_margin"] >= req["gain_margin"]) & (
            m.fields["phase_margin_deg"] >= req["phase_margin_deg"])
        what = np.where(meets, 2, np.where(stable, 1, 0))
        rgba = _RGBA[what.T]  # rows: k_I upwards; columns: theta
        self.map_cells.data = {"image": [rgba.view(np.uint32)[..., 0]],
                               "x": [th[0] - dth], "y": [k[0] / r],
                               "dw": [th[-1] - th[0] + 2 * dth], "dh": [k[-1] * r - k[0] / r]}
        lim = m.lines.get("k_cross_sampled", m.lines["k_lim_gravity"])
        ok = np.isfinite(lim) & (lim > 0)
        self.map_lim.data = {"x": th[ok], "y": np.clip(lim[ok], k[0] / r, k[-1] * r)}
        self.map_fig.y_range.start, self.map_fig.y_range.end = k[0] / r, k[-1] * r
        self.map_fig.x_range.start, self.map_fig.x_range.end = th[0] - dth, th[-1] + dth

    def refresh_linear(self):
        t0 = time.perf_counter()
        ex = self.ex
        m = ex.margins()
        v = ex.loop_views(m)
        r = ex.resolved
        for (f, src, at), y, level in (
                (self.gm, m["gain_margin"], m["requirements"]["gain_margin"]),
                (self.pm, m["phase_margin_deg"], m["requirements"]["phase_margin_deg"]),
                (self.zeta, m["damping_min"], m["requirements"]["damping_min"])):
            y = np.where(np.isfinite(y), y, np.nan)
            src.data = {"x": m["theta_deg"], "y": y,
                        "req": np.full(y.size, max(float(level), 1e-3) if f is self.gm[0]
                                       else float(level))}
            at.location = math.degrees(r.theta_d)
        self.gm[0].y_range.start, self.gm[0].y_range.end = _decades(
            m["gain_margin"], m["requirements"]["gain_margin"])
        L = v["L"]
        self.bode_mag.x_range.start, self.bode_mag.x_range.end = v["omega"][0], v["omega"][-1]
        self.bode.data = {"w": v["omega"], "mag": 20 * np.log10(np.abs(L)),
                          "ph": np.rad2deg(np.unwrap(np.angle(L)))}
        inside = np.abs(L) < 20
        self.nyq.data = {"re": np.r_[L.real[inside], np.nan, L.real[inside][::-1]],
                         "im": np.r_[L.imag[inside], np.nan, -L.imag[inside][::-1]]}
        if v["sampled_L"] is not None:
            wz, Lz = v["sampled_L"]
            self.bode_z.data = {"w": wz, "mag": 20 * np.log10(np.abs(Lz)),
                                "ph": np.rad2deg(np.unwrap(np.angle(Lz)))}
            inz = np.abs(Lz) < 20
            self.nyq_z.data = {"re": np.r_[Lz.real[inz], np.nan, Lz.real[inz][::-1]],
                               "im": np.r_[Lz.imag[inz], np.nan, -Lz.imag[inz][::-1]]}
        else:
            self.bode_z.data = {"w": [], "mag": [], "ph": []}
            self.nyq_z.data = {"re": [], "im": []}
        loc = np.ravel(v["locus"])
        self.locus.data = {"re": loc.real, "im": loc.imag}
        self.poles.data = {"re": np.real(v["poles"]), "im": np.imag(v["poles"])}
        a = np.linspace(0, 2 * np.pi, 200)
        self.circle.data = ({"re": np.cos(a), "im": np.sin(a)} if v["plane"] == "z"
                            else {"re": [], "im": []})
        self.locus_fig.title.text = f"root locus at theta_d, {v['plane']}-plane (x: at k_I)"
        self.k_span.location = r.k_i
        self.theta_span.location = math.degrees(r.theta_d)
        self.tuned_span.visible = ex.tuned is not None  # a changed joint: not tuned yet
        if ex.tuned is not None:
            self.tuned_span.location = ex.tuned[0]
        self.at_table.object = self._at_html(m["at"])
        self.k_label.object = html.escape(ex.gain_labels())
        self.command.value = "\n".join(ex.command_lines())
        self.timings["linear_ms"] = 1e3 * (time.perf_counter() - t0)
        self._status()

    def _at_html(self, at):
        """The loop at θ_d: each number to 6 digits, its full value in the cell's title."""
        rows = [("gain margin", "gain_margin", "-"), ("phase margin", "phase_margin_deg", "deg"),
                ("delay margin", "delay_margin_s", "s"), ("crossover", "crossover_rad_s",
                                                          "rad/s"),
                ("least damping", "damping_min", "-"), ("decay rate", "decay_rate", "1/s")]
        cells = []
        for label, key, unit in rows:
            value = float(at[key])
            cells.append(f"<tr><td>{label}</td><td class='v' data-key='{key}' "
                         f"title='{value!r}'>{value:.6g}</td><td>{unit}</td></tr>")
        sampled = at.get("sampled")
        if sampled is not None:
            for label, key, unit in rows[:3]:
                value = float(sampled[key])
                cells.append(f"<tr><td>sampled {label}</td><td class='v' "
                             f"data-key='sampled.{key}' title='{value!r}'>{value:.6g}</td>"
                             f"<td>{unit}</td></tr>")
        stable = at["stable"] if sampled is None else at["stable"] and sampled["stable"]
        verdict = "stable" if stable else "UNSTABLE"
        return (f"<b>at theta_d = {at['theta_deg']:.6g} deg: {verdict}</b>"
                f"<table class='kitune-at'>{''.join(cells)}</table>")

    def schedule_step(self):
        """The simulation, after the linear views are on screen."""
        self.version += 1
        version = self.version
        self.step_note.object = "simulating ..."
        self.doc = self.pn.state.curdoc
        if self.doc is None or self.doc.session_context is None:
            self._show_step(version, self._simulate())  # a notebook: now
            return
        self.pn.state.execute(functools.partial(self._step_task, version))

    async def _step_task(self, version):
        # The linear views first: Panel writes their patch from a task of its own (retrying
        # every 10 ms while the socket is busy), and the simulation, a Python thread, would
        # slow that write by competing for the interpreter.
        await asyncio.sleep(_STEP_AFTER_S)
        result = await asyncio.to_thread(self._simulate)
        self._locked(functools.partial(self._show_step, version, result))

    def _locked(self, fn):
        """Run ``fn`` holding the document's lock (it changes Bokeh models)."""
        self.doc.add_next_tick_callback(self._held(fn))

    def _held(self, fn):
        """``fn`` with the document's events held: its changes reach the page as one message,
        so each figure repaints once, not once per changed property."""
        @functools.wraps(fn)
        def run(*args):
            with self.pn.io.hold(self.pn.state.curdoc or self.doc):
                return fn(*args)
        return run

    def _simulate(self):
        t0 = time.perf_counter()
        try:
            res = self.ex.step()
        except ActuatorError as err:
            return err, 0.0
        return res, 1e3 * (time.perf_counter() - t0)

    def _show_step(self, version, result):
        res, ms = result
        if version != self.version:
            return  # the state moved on while it ran
        if isinstance(res, ActuatorError):
            self.step_src.data = {"t": [], "theta": [], "ref": []}
            self.step_note.object = html.escape(str(res))
            return
        run = res.runs[0]
        self.step_src.data = {"t": run.t, "theta": run.theta_deg, "ref": run.theta_ref_deg}
        mt = run.metrics
        parts = [f"rise {_fmt(mt.rise_time_s)} s", f"settling (2 %) {_fmt(mt.settling_time_s)} s",
                 f"overshoot {mt.overshoot_pct:.3g} %",
                 f"steady-state error {mt.steady_state_error_deg:.3g} deg"]
        if mt.stick_slip_cycles is not None:
            parts.append(f"stick-slip cycles {mt.stick_slip_cycles}")
        self.step_note.object = html.escape(", ".join(parts))
        self.timings["step_ms"] = ms
        self._status()

    def _status(self):
        t = self.timings
        self.status.object = (f"linear views {t.get('linear_ms', 0):.0f} ms, simulation "
                              f"{t.get('step_ms', 0):.0f} ms (server side)")

    # -- callbacks ----------------------------------------------------------------------
    def _apply(self, error_pane, **changes):
        """A change through the Explorer: the views redrawn, or the message beside the
        control and the last good state kept."""
        joint = (self.ex.resolved.params.digest, repr(self.ex.resolved.controller),
                 tuple(sorted(self.ex.resolved.loads.items())))
        err = self.ex.update(**changes)
        error_pane.object = html.escape(err or "")
        if err:
            return False
        r = self.ex.resolved
        if (r.params.digest, repr(r.controller), tuple(sorted(r.loads.items()))) != joint:
            self.refresh_map()
        self.refresh_linear()
        self.schedule_step()
        return True

    def _set_widgets(self, **values):
        self.syncing = True
        try:
            for name, value in values.items():
                getattr(self, name).value = value
        finally:
            self.syncing = False

    def _on_slider(self, event):
        if self.syncing:
            return
        k = 10 ** event.new
        if self._apply(self.k_error, k_i=k):
            self._set_widgets(k_input=k)

    def _on_gain(self, event):
        if self.syncing:
            return
        if event.new is None:
            self.k_error.object = "--k-i: give a gain"
            return
        if self._apply(self.k_error, k_i=event.new):
            self._sync_slider(event.new)

    def _sync_slider(self, k):
        v = math.log10(k)
        if not self.k_slider.start <= v <= self.k_slider.end:
            self.k_slider.start, self.k_slider.end = min(self.k_slider.start, v), max(
                self.k_slider.end, v)
        self._set_widgets(k_slider=v)

    def _on_theta(self, event):
        if self.syncing:
            return
        if event.new is None:
            self.theta_error.object = "--theta-deg: give an angle"
            return
        self._apply(self.theta_error, theta_d_deg=event.new)

    def _on_payload(self, event):
        if not self.syncing:
            self._apply(self.payload_error, payload=event.new)

    def _on_loop(self, _event):
        if self.syncing:
            return
        ts = self.ts_input.value
        self._apply(self.loop_error, sample_time=ts,
                    delay=self.delay_input.value, valve_tau=self.valve_input.value,
                    integrator=self.integrator.value if ts is not None else None)

    def _on_key(self, event):
        key = event.new
        if key not in PARAMETERS:
            if key:
                self.key_error.object = html.escape(f"{key}: not a parameter")
            return
        params = self.ex.resolved.params
        section, name = key.split(".")
        value = getattr(getattr(params, section), name, None)
        value = 0.0 if value is None else float(value)
        lo, hi = _slider_range(key, value)
        row = PARAMETERS[key]
        self.syncing = True
        try:
            self.key_slider.start, self.key_slider.end = lo, hi
            self.key_slider.step = (hi - lo) / 500
            self.key_slider.value = min(max(value, lo), hi)
            self.key_slider.label = f"{key} [{row.unit}]"
            self.key_value.value = value
        finally:
            self.syncing = False
        self.key_slider.disabled = self.key_value.disabled = False
        vlo, vhi = row.bounds()
        self.key_note.object = html.escape(
            f"{row.description}; valid {'(' if row.lo_open else '['}{format_value(vlo)}, "
            f"{format_value(vhi)}{')' if row.hi_open else ']'} {row.unit}")
        self.key_error.object = ""

    def _on_key_value(self, event):
        if self.syncing or event.new is None or self.key_input.value not in PARAMETERS:
            return
        if self._apply(self.key_error, set=(self.key_input.value, repr(float(event.new)))):
            v = min(max(event.new, self.key_slider.start), self.key_slider.end)
            self._set_widgets(key_slider=v)

    def _on_key_slider(self, event):
        if self.syncing or self.key_input.value not in PARAMETERS:
            return
        if self._apply(self.key_error, set=(self.key_input.value, repr(float(event.new)))):
            self._set_widgets(key_value=float(event.new))

    def _on_tap(self, event):
        if event.x is None or event.y is None or event.y <= 0:
            return
        theta, k = round(float(event.x), 2), float(f"{event.y:.6g}")
        if self._apply(self.k_error, theta_d_deg=theta, k_i=k):
            self._set_widgets(theta_input=theta, k_input=k)
            self._sync_slider(k)
            self.theta_error.object = ""

    async def _busy(self, what, job, done, error_pane=None):
        """Run ``job`` in a thread with the progress bar on; ``done(result)``, or the message
        in ``error_pane`` (the files' line unless given)."""
        error_pane = error_pane or self.file_error
        self.progress.visible = self.progress.active = True
        self.file_note.object = html.escape(f"{what} ...")
        error_pane.object = ""
        try:
            result = await asyncio.to_thread(job)
        except ActuatorError as err:
            error_pane.object = html.escape(str(err))
            self.file_note.object = ""
        else:
            self._locked(functools.partial(done, result))
        finally:
            self.progress.visible = self.progress.active = False

    async def _on_tune(self, _event):
        def done(_):
            k = self.ex.resolved.k_i
            self._set_widgets(k_input=k)
            self._sync_slider(k)
            self.k_error.object = ""
            self.tune_note.object = html.escape(self.ex.binding_text())
            self.file_note.object = ""
            self.refresh_linear()
            self.schedule_step()
        await self._busy("tuning (kitune tune)", self.ex.tune, done, self.tune_error)

    async def _on_save(self, _event):
        path = (self.save_path.value or "").strip()
        if not path:
            self.file_error.object = "save config: give a file name ending in .toml"
            return

        def done(out):
            self.file_note.object = html.escape(f"wrote {out}")
        await self._busy("saving", lambda: self.ex.save_config(path), done)

    async def _on_report(self, _event):
        path = (self.report_path.value or "").strip()
        if not path:
            self.file_error.object = "export report: give a file name ending in .pdf"
            return

        def done(_result):
            self.file_note.object = html.escape(f"wrote {path} (kitune report)")
        await self._busy("writing the report (kitune report)",
                         lambda: self.ex.export_report(path), done)

    # -- layout -------------------------------------------------------------------------
    def layout(self):
        pn = self.pn
        controls = pn.Column(
            pn.pane.HTML(f"<h2>kitune explore</h2><div class='kitune-note'>"
                         f"{html.escape(self.ex.resolved.params.name)}</div>"),
            self.k_slider, self.k_input, self.k_label, self.k_error,
            self.theta_input, self.theta_error, self.payload_input, self.payload_error,
            pn.pane.HTML("<b>controller</b>"), self.ts_input,
            pn.Row(self.delay_input, self.valve_input, self.integrator), self.loop_error,
            pn.pane.HTML("<b>any parameter</b>"), self.key_input, self.key_value,
            self.key_slider, self.key_note, self.key_error,
            pn.Row(self.tune_button, self.tune_note), self.tune_error, self.save_path,
            self.save_button,
            self.report_path, self.report_button, self.progress, self.file_note,
            self.file_error, self.command, self.copy_button, self.status, width=320)
        views = pn.Column(
            pn.Row(pn.Column(pn.pane.Bokeh(self.map_fig), self.map_key),
                   pn.Column(self.at_table)),
            pn.Row(pn.pane.Bokeh(self.gm[0]), pn.pane.Bokeh(self.pm[0]),
                   pn.pane.Bokeh(self.zeta[0])),
            pn.Row(pn.Column(pn.pane.Bokeh(self.bode_mag), pn.pane.Bokeh(self.bode_phase)),
                   pn.pane.Bokeh(self.nyq_fig), pn.pane.Bokeh(self.locus_fig)),
            pn.Row(pn.pane.Bokeh(self.step_fig), self.step_note))
        return pn.Row(controls, views, stylesheets=[_CSS])


def _decades(values, level):
    """The whole decades around the finite positive ``values`` and ``level``."""
    v = np.asarray(values, dtype=float)
    v = np.r_[v[np.isfinite(v) & (v > 0)], max(float(level), 1e-3)]
    lo, hi = math.floor(math.log10(v.min())), math.ceil(math.log10(v.max()))
    return 10.0 ** lo, 10.0 ** max(hi, lo + 1)


def _fmt(value):
    return "-" if value is None or not math.isfinite(value) else f"{value:.3g}"


def build_app(explorer):
    """The page for an Explorer.

    Parameters
    ----------
    explorer : Explorer

    Returns
    -------
    panel.Row
    """
    require_panel()
    import panel as pn
    pn.extension()
    return _Page(explorer).layout()


def _free_port(host):
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def serve_app(settings, *, port=0, host="127.0.0.1", show=True, threaded=False):
    """Serve a page (and an Explorer) per browser session.

    Parameters
    ----------
    settings : Settings
        The start.
    port : int
        0: a free port.
    host : str
        The address to bind.
    show : bool
        Open the browser.
    threaded : bool
        Serve from a thread and return it (its ``url`` set); else block until Ctrl-C.

    Returns
    -------
    server
    """
    require_panel()
    import panel as pn
    Explorer(settings)  # bad settings fail here, before the server starts
    port = port or _free_port(host)
    url = f"http://{host}:{port}/"
    if not threaded:
        print(f"kitune explore: serving on {url} (Ctrl-C stops)", flush=True)
    server = pn.serve({"/": lambda: build_app(Explorer(settings))}, port=port, address=host,
                      show=show, threaded=threaded, title="kitune explore",
                      websocket_origin=[f"{host}:{port}", f"localhost:{port}"], print=False)
    server.url = url
    return server
