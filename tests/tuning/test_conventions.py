"""One convention for every margin (docs/model.md, "Margin conventions"): the PM reported is the
crossover's of smallest magnitude (python-control's rule), the delay margin of an unstable loop
is 0, for the continuous and the sampled loop alike; ``margins`` and ``loop`` report the same
numbers for the same loop."""

import contextlib
import io
import json
import math

import control as ct
import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import Controller, build_actuator_model, preset
from kitune.tuning.analysis import delay_margin, loop_margins_all, margin_sweep, operating_loop, \
    reported_phase_margin
from kitune.tuning.loop import HEADLINE
from kitune.tuning.sampled import SampledLoop, sampled_margins


def _json(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([*argv, "--json"])
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue())


@pytest.mark.parametrize("method", ["python-control", "closed-form"])
@pytest.mark.parametrize("argv", [
    ["--preset", "bonnaud2015-fig6", "--k-i", "3e-4", "--theta-deg", "20,60,100,140"],
    ["--preset", "bonnaud2015-rig", "--k-i", "0.5", "--theta-deg", "30,60,110"],
    ["--preset", "bonnaud2015-rig", "--k-i", "3", "--theta-deg", "40,80"],   # unstable
    ["--preset", "bonnaud2015-rig", "--k-i", "0.1", "--theta-deg", "40,80", "--sample-time",
     "0.05", "--delay", "0.03", "--valve-tau", "0.02"],
], ids=["fig6", "rig", "rig-unstable", "rig-sampled"])
def test_margins_and_loop_give_the_same_numbers(argv, method):
    a = _json("margins", *argv, "--method", method)
    b = _json("loop", *argv, "--method", method)
    assert a["loop"] == b["loop"] and a["k_i"] == b["k_i"]
    for p, q in zip(a["points"], b["points"], strict=True):
        for key in (*HEADLINE, "gain_crossovers_rad_s", "phase_crossovers_rad_s",
                    "stability_margin", "ms"):
            assert p[key] == q[key], key   # identical, not close
        assert p.get("sampled") == q.get("sampled")


@pytest.mark.parametrize("theta_deg", [40.0, 80.0])
@pytest.mark.parametrize("method", ["closed-form", "python-control"])
def test_unstable_continuous_loop_has_no_delay_margin(theta_deg, method):
    """Above the Routh bound: PM < 0 and delay margin 0 from the sweep (either method) and the
    allmargin path; python-control's closed-loop poles confirm the loop is unstable."""
    model, params = build_actuator_model(), preset("bonnaud2015-rig")
    theta = math.radians(theta_deg)
    k = 1.5 * float(model.evaluate("k_lim_gravity", theta, params))
    s = margin_sweep(model, params, [theta], k, method=method)
    assert not s.stable[0] and s.phase_margin_deg[0] < 0 and s.delay_margin[0] == 0.0
    op = operating_loop(model, params, theta, k)
    m = loop_margins_all(op)
    loop = ct.tf([op.k_i * op.b0], [1.0, op.a2, op.a1, 0.0])
    assert np.max(ct.poles(ct.feedback(loop, 1)).real) > 0
    assert not m.stable and m.delay_margin_s == 0.0 and m.phase_margin_deg < 0


# python-control evaluates the discrete loop at its integrator's pole z = 1 on the way
@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning",
                            "ignore:invalid value encountered in divide:RuntimeWarning")
def test_unstable_sampled_loop_has_no_delay_margin_and_reports_python_controls_pm():
    """A sampled loop made unstable by its gain: spectral radius > 1, delay margin 0 (it was a
    positive number before), and the PM python-control's stability_margins picks."""
    model, params = build_actuator_model(), preset("bonnaud2015-rig")
    ts = 0.05
    controller = Controller(sample_time=ts)
    for theta_deg in (40.0, 80.0):
        base = operating_loop(model, params, math.radians(theta_deg), 0.1)
        k = 0.1 * 1.5 * sampled_margins(SampledLoop.at(base, controller)).gain_margin
        op = operating_loop(model, params, math.radians(theta_deg), k)
        m = sampled_margins(SampledLoop.at(op, controller))
        plant = ct.tf([op.b0], [1.0, op.a2, op.a1])
        L = ct.tf([ts * op.k_i], [1.0, -1.0], ts) * ct.c2d(plant, ts, "zoh")
        assert np.max(np.abs(ct.poles(ct.feedback(L, 1)))) > 1 and not m.stable
        assert m.delay_margin_s == 0.0
        gm, pm, *_ = ct.stability_margins(L, method="poly")
        assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)
        assert m.gain_margin == pytest.approx(gm, rel=1e-9) and m.gain_margin < 1


@pytest.mark.parametrize("pms, ws, stable, expected", [
    ([40.0], [2.0], True, math.radians(40.0) / 2.0),
    ([40.0, -10.0], [2.0, 5.0], True, min(math.radians(40) / 2, math.radians(350) / 5)),
    ([40.0, 5.0], [2.0, 5.0], True, math.radians(5.0) / 5.0),
    ([-30.0], [2.0], False, 0.0),
    ([], [], True, math.inf),
])
def test_delay_margin_rule(pms, ws, stable, expected):
    """The rule by hand: each PM taken in (0, 360] deg, the smallest PM/ω; 0 if unstable."""
    assert delay_margin(pms, ws, stable) == pytest.approx(expected, rel=1e-15)


def test_reported_pm_is_the_smallest_in_magnitude():
    assert reported_phase_margin([50.0, -20.0, 30.0]) == -20.0
    assert reported_phase_margin([]) == math.inf
