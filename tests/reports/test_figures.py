"""Figures: structure (axes, labels with units, lines) and files for every preset and format."""

import numpy as np
import pytest

from kitune.reports.export import write_figure
from kitune.reports.figures import map_figure, plot_margin_sweep, plot_root_loci, plot_theta_k_map
from kitune.symbolic import preset
from kitune.symbolic.statics import reachable_range
from kitune.tuning.analysis import margin_sweep
from kitune.tuning.analysis import root_locus_sweep
from kitune.tuning.maps import theta_inertia_map, theta_k_map, theta_payload_map

PRESETS = ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"]


def _figures(model, params):
    theta = np.deg2rad(np.linspace(10, min(140.0, reachable_range(params).theta_max_deg), 14))
    kmap = theta_k_map(model, params, theta, np.geomspace(1e-3, 1e4, 30), k_mark=1.0)
    imap = theta_inertia_map(model, params, theta, np.linspace(0.045, 0.2, 8))
    pmap = theta_payload_map(model, params, theta, np.linspace(0, 0.8, 8))
    loci = root_locus_sweep(model, params, theta[[1, 6, -1]], k_i=1.0, n_gains=60)
    sweep = margin_sweep(model, params, theta, 1.0)
    from kitune.reports.figures import plot_dimensioning, plot_stiffness_sweep, plot_torque_family
    from kitune.symbolic.dimensioning import dimensioning_chart
    from kitune.symbolic.statics import stiffness_sweep, torque_family
    return {
        "torque": plot_torque_family(torque_family(params, n=61)).figure,
        "dimensioning": plot_dimensioning(dimensioning_chart(0.25, 140.0), actual=(1.0, 0.14))[0]
        .figure,
        "stiffness": plot_stiffness_sweep(stiffness_sweep(params, theta), k_i=1.0)[0].figure,
        "theta-k": map_figure(kmap),
        "theta-inertia": map_figure(imap),
        "theta-payload": map_figure(pmap),
        "rootlocus": plot_root_loci(loci).figure,
        "margins": plot_margin_sweep(sweep)[0].figure,
    }


@pytest.mark.parametrize("name", PRESETS)
def test_every_figure_writes_png_pdf_svg(model, tmp_path, name):
    """Every figure of every preset is written, and every figure in every format over the
    three presets: the format turns with the preset (the writers do not depend on the joint,
    the figures do; writing each figure three times per preset took two thirds of the time)."""
    formats = (".png", ".pdf", ".svg")
    shift = PRESETS.index(name)
    for j, (label, fig) in enumerate(_figures(model, preset(name)).items()):
        path = tmp_path / f"{label}{formats[(j + shift) % len(formats)]}"
        write_figure(fig, path)
        assert path.stat().st_size > 1000, path


def test_theta_k_map_structure(model, params):
    theta = np.deg2rad(np.linspace(10, 140, 14))
    smap = theta_k_map(model, params, theta, np.geomspace(1e-3, 1e4, 30), k_mark=2.0)
    ax = plot_theta_k_map(smap)
    assert "[deg]" in ax.get_xlabel() and "[1/(rad s)]" in ax.get_ylabel()
    assert ax.get_yscale() == "log"
    labels = [line.get_label() for line in ax.get_lines()]
    assert "k_lim (Routh bound)" in labels and "k_I = 2 1/(rad s)" in labels
    assert "k_lim without gravity" in labels


def test_gain_map_has_two_panels_with_colour_bars(model, params):
    smap = theta_inertia_map(model, params, np.deg2rad(np.linspace(20, 140, 9)),
                             np.linspace(0.045, 0.2, 5))
    fig = map_figure(smap)
    panels = [ax for ax in fig.axes if ax.get_ylabel().startswith("inertia")]
    bars = [ax for ax in fig.axes if "[1/(rad s)]" in ax.get_ylabel()]
    assert len(panels) == 2 and len(bars) == 2
    assert "[kg m²]" in panels[0].get_ylabel()


def test_root_loci_one_line_per_branch_and_angle(model, params):
    sweep = root_locus_sweep(model, params, np.deg2rad([20.0, 80.0]), k_i=1.0, n_gains=40)
    ax = plot_root_loci(sweep)
    # 3 branches per angle, the open-loop poles (x) and the marked poles per angle, the two
    # axis lines
    assert len(ax.get_lines()) == 2 * 3 + 2 + 2 + 2
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    for line, j in zip(crosses, range(2)):  # the open-loop poles: the loci at k = 0
        np.testing.assert_allclose(line.get_xdata(), sweep.loci[j, 0].real)
    assert "[1/s]" in ax.get_xlabel() and "[rad/s]" in ax.get_ylabel()
    assert len(ax.figure.axes) == 2  # the plot and its θ colour bar


def test_margin_sweep_three_panels(model, params):
    sweep = margin_sweep(model, params, np.deg2rad(np.linspace(20, 140, 13)), 1.0)
    axes = plot_margin_sweep(sweep)
    assert [a.get_ylabel() for a in axes] == ["gain margin [dB]", "phase margin [deg]",
                                             "delay margin [s]"]
    gm_line = axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(gm_line, 20 * np.log10(sweep.gain_margin))


def test_simulation_figure(model):
    from kitune.reports.figures import plot_simulation
    from kitune.symbolic import apply_overrides
    from kitune.tuning.simulate import run_scenario
    params = apply_overrides(preset(), ["dynamics.viscous=0.5"])
    res = run_scenario(model, params, "hold", 0.5, duration=15, output_rate=50)
    top, bottom = plot_simulation(res)
    assert top.get_ylabel() == "joint angle θ [deg]" and bottom.get_ylabel() == "activation u [-]"
    assert len(top.get_lines()) == 2 and len(bottom.get_lines()) == 1  # angle + reference; u
    assert bottom.get_xlabel() == "time [s]" and top.get_legend() is not None


def test_static_figures_structure(model, params):
    from kitune.reports.figures import plot_dimensioning, plot_stiffness_sweep, plot_torque_family
    from kitune.symbolic.dimensioning import dimensioning_chart
    from kitune.symbolic.statics import stiffness_sweep, torque_family
    fam = torque_family(params, (1.0, 0.5), n=41)
    ax = plot_torque_family(fam)
    assert ax.get_ylabel() == "muscle torque T [N m]"
    assert len(ax.get_lines()) == 2 * 2 + 1  # curve and equilibrium dot per u, zero line
    axes = plot_dimensioning(dimensioning_chart(0.25, 145.0), actual=(1.0, 0.14))
    assert [a.get_ylabel() for a in axes] == ["insertion b/a [-]", "T_max / (a F_max) [-]",
                                             "θ_ext [deg]"]
    top, bottom = plot_stiffness_sweep(stiffness_sweep(params, np.deg2rad([20.0, 80.0, 140.0])),
                                       k_i=2.0)
    assert bottom.get_yscale() == "log" and "safe k_I = 2 1/(rad s)" in [
        line.get_label() for line in bottom.get_lines()]


def test_certified_steps_say_where_no_step_is_proven(model):
    """A region whose budget proves no level (1 box here; the joint hypothesis drew whose slow
    poles sit at 1e-6 1/s proves none in 4000): the figure says so and why, beside the bars of
    a region that proves a step, rather than leaving a blank chart of '+0°/-0°'."""
    import math

    from kitune.reports.figures import plot_certified_steps
    from kitune.tuning.certify import region_of_attraction
    params = preset("bonnaud2015-fig6")
    proven, empty = (region_of_attraction(model, params, 0.3, math.radians(theta),
                                          q_weights=(1.0, 1.0, 1.0), max_boxes=boxes)
                     for theta, boxes in ((60.0, 400), (80.0, 1)))
    assert proven.start_above_deg > 0 and empty.start_above_deg == empty.start_below_deg == 0
    title = plot_certified_steps([proven, empty]).get_title()
    assert title == ("no step proven at θ_d = 80 deg: dV/dt < 0 was not certified on any "
                     "level set within 1 box")
    assert plot_certified_steps([proven]).get_title() == ""
