"""Every crossover of the loop, against python-control and the loop's own frequency response;
the `kitune loop` views and exports."""

import json
import math

import control as ct
import numpy as np
import pytest
from scipy.io import loadmat

from kitune.reports.cli import main
from kitune.symbolic import Controller, apply_overrides, preset
from kitune.tuning.analysis import OperatingLoop, loop_margins_all, operating_loop


def _op(a2, a1, b0, k_i=1.0):
    loop = ct.tf([k_i * b0], [1.0, a2, a1, 0.0])
    return OperatingLoop(0.5, k_i, a2, a1, k_i * b0, b0, loop, ct.feedback(loop, 1))


@pytest.mark.parametrize("name, overrides, theta_deg, k_i", [
    ("bonnaud2015-fig6", {}, 40.0, 3.3e-4),
    ("bonnaud2015-rig", {}, 20.0, 0.125),
    ("bonnaud2015-fig6", {"dynamics.viscous": 0.5}, 60.0, 0.3),
])
def test_crossovers_and_margins_against_python_control(model, name, overrides, theta_deg, k_i):
    op = operating_loop(model, apply_overrides(preset(name), overrides), math.radians(theta_deg),
                        k_i)
    m = loop_margins_all(op)
    for w in m.gain_crossovers_rad_s:
        assert abs(ct.evalfr(op.loop, 1j * w)) == pytest.approx(1.0, abs=1e-8)
    for w in m.phase_crossovers_rad_s:
        assert math.degrees(np.angle(-ct.evalfr(op.loop, 1j * w))) == pytest.approx(0.0, abs=1e-8)
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(op.loop)
    assert m.gain_margin == pytest.approx(gm, rel=1e-10)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-8)
    assert m.stability_margin == pytest.approx(sm, rel=1e-7)
    assert m.ms == pytest.approx(1 / sm, rel=1e-7) and m.stable


def test_every_crossover_of_a_resonant_loop():
    """A lightly damped pair lifts |L| above 1 again: three gain crossovers, all listed, as
    python-control's stability_margins(returnall=True) finds them; the loop is unstable."""
    op = _op(0.5, 100.0, 100.0)
    m = loop_margins_all(op)
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(op.loop, returnall=True)
    assert len(m.gain_crossovers_rad_s) == 3
    np.testing.assert_allclose(m.gain_crossovers_rad_s, np.sort(wgc), rtol=1e-6)
    np.testing.assert_allclose(m.phase_crossovers_rad_s, wpc[wpc > 0], rtol=1e-8)
    assert m.phase_margin_deg == pytest.approx(min(pm), abs=1e-6)
    assert not m.stable and m.gain_margin < 1


def test_the_loop_command(tmp_path, capsys):
    argv = ["loop", "--preset", "bonnaud2015-rig", "--theta-deg", "20,60", "--k-i", "0.125"]
    assert main([*argv, "--json", "--export", str(tmp_path / "l.json")]) == 0
    data = json.loads(capsys.readouterr().out)
    p = data["points"][0]
    assert p["theta_deg"] == 20.0 and set(p) >= {"gain_crossovers_rad_s",
                                                "phase_crossovers_rad_s", "stability_margin",
                                                "ms", "num", "den"}
    # every angle is exported, each the loop whose crossover the command lists there
    loops = json.loads((tmp_path / "l.json").read_text())["loops"]
    assert [e["theta_deg"] for e in loops] == pytest.approx([20.0, 60.0])
    for exported, p in zip(loops, data["points"]):
        loop = ct.tf(exported["num"], exported["den"])
        ss = ct.ss(np.array(exported["A"]), np.array(exported["B"]), np.array(exported["C"]),
                   np.array(exported["D"]))
        w = p["gain_crossovers_rad_s"][0]
        assert abs(ct.evalfr(loop, 1j * w)) == pytest.approx(1.0, abs=1e-8)
        assert abs(ct.evalfr(ss, 1j * w)) == pytest.approx(1.0, abs=1e-8)
        assert exported["dt"] is None
    # a MATLAB file holds one angle: refused for two, before anything is written
    capsys.readouterr()
    assert main([*argv, "--export", str(tmp_path / "l.mat")]) == 2
    assert "give one with --theta-deg (got 2)" in capsys.readouterr().err
    assert not (tmp_path / "l.mat").exists()
    one = [a if a != "20,60" else "20" for a in argv]
    assert main([*one, "--export", str(tmp_path / "one.json")]) == 0
    assert main([*one, "--export", str(tmp_path / "l.mat")]) == 0
    exported = json.loads((tmp_path / "one.json").read_text())
    assert exported["num"] == loops[0]["num"] and exported["theta_deg"] == pytest.approx(20.0)
    mat = loadmat(tmp_path / "l.mat")
    np.testing.assert_allclose(mat["den"].ravel(), exported["den"], rtol=1e-15)
    capsys.readouterr()
    for view in ("bode", "nyquist", "nichols", "step"):
        assert main([*argv, "--plot", view, "--out", str(tmp_path / f"{view}.png")]) == 0
        assert (tmp_path / f"{view}.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main([*argv, "--plot", "bodee", "--out", str(tmp_path / "x.png")]) == 2
    assert "did you mean 'bode'" in capsys.readouterr().err
    assert main([*argv, "--plot", "bode"]) == 2
    assert not (tmp_path / "x.png").exists()


def test_the_bode_plot_crosses_one_at_the_listed_crossover(model):
    """The plotted magnitude, read back from the figure, is 1 (0 dB) at the gain crossover."""
    from kitune.reports.commands.loop import _plot
    params = preset("bonnaud2015-rig")
    op = operating_loop(model, params, math.radians(60), 0.125)
    m = loop_margins_all(op)
    fig = _plot("bode", [op], [m], params, Controller(), None)
    line = fig.axes[0].get_lines()[0]
    w, mag = line.get_xdata(), line.get_ydata()
    w_gc = m.gain_crossovers_rad_s[0]
    assert np.interp(math.log(w_gc), np.log(w), np.log(mag)) == pytest.approx(0.0, abs=1e-4)


def test_margins_lists_every_crossover_and_ms(model, capsys, tmp_path):
    """kitune margins, allmargin-style: the crossovers, sm and Ms per point are those of
    python-control's stability_margins(returnall=True) on the same loop; the CSV has sm, Ms."""
    argv = ["margins", "--preset", "bonnaud2015-rig", "--k-i", "0.125", "--theta-deg", "20,80"]
    assert main([*argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    params = preset("bonnaud2015-rig")
    for p in data["points"]:
        op = operating_loop(model, params, math.radians(p["theta_deg"]), 0.125)
        gm, pm, sm, wpc, wgc, wms = ct.stability_margins(op.loop, returnall=True)
        np.testing.assert_allclose(p["gain_crossovers_rad_s"], np.sort(wgc), rtol=1e-7)
        np.testing.assert_allclose(p["phase_crossovers_rad_s"], wpc[wpc > 0], rtol=1e-7)
        assert p["stability_margin"] == pytest.approx(min(sm), rel=1e-6)
        assert p["ms"] == pytest.approx(1 / min(sm), rel=1e-6)
    assert main([*argv, "--out", str(tmp_path / "m.csv")]) == 0
    header = [ln for ln in (tmp_path / "m.csv").read_text().splitlines()
              if not ln.startswith("#")][0]
    assert header.endswith("stability_margin [-],ms [-]")


def test_simulate_shows_the_linear_step_information_beside_the_nonlinear(model, capsys):
    """For a small step the linearised loop predicts the nonlinear settling time (within 5 %);
    the numbers are python-control's step_info of the loop at the target."""
    assert main(["simulate", "--preset", "bonnaud2015-rig", "--k-i", "0.125", "--scenario",
                 "step", "--theta0-deg", "59", "--target-deg", "60", "--duration", "40",
                 "--json"]) == 0
    run = json.loads(capsys.readouterr().out)["runs"][0]
    linear, nonlinear = run["linear"], run["metrics"]
    assert linear["settling_time_s"] == pytest.approx(nonlinear["settling_time_s"], rel=0.05)
    op = operating_loop(model, preset("bonnaud2015-rig"), math.radians(60), 0.125)
    info = ct.step_info(op.closed_loop, T=np.linspace(0, 40, 4001))
    assert linear["settling_time_s"] == pytest.approx(info["SettlingTime"], rel=1e-12)
    assert linear["rise_time_s"] == pytest.approx(info["RiseTime"], rel=1e-12)
