"""The paper against the model: the claims' numbers and the sensitivities, checked by other
routes (the factor applied with apply_overrides, python-control's step_info and frequency
response on the same cubic)."""

import json
import math

import control
import numpy as np
import pytest

from kitune.symbolic import ActuatorError, apply_overrides, preset
from kitune.symbolic.statics import tunable_range
from kitune.tuning.studies import PAPER_GAINS_BAR, paper_comparison


@pytest.fixture(scope="module")
def rig_comparison(model):
    return paper_comparison(model, preset("bonnaud2015-rig"))


def _claim(comparison, key):
    return next(c for c in comparison.claims if c.key == key)


def _factor(claim, parameter):
    return next(s for s in claim.to_agree if s.parameter == parameter).factor


def _loop(model, params, theta_deg, k_i, payload=0.0):
    """T(s) = k f / (I s^3 + f_v s^2 + S_eff s + k f) from the model's coefficients."""
    c = model.evaluate("coeffs", math.radians(theta_deg), params, k_i=k_i,
                       vary={"payload_mass": payload})[:, 0]
    return control.tf([c[2]], [1.0, c[0], c[1], c[2]])


def test_the_static_claims_on_the_rig(rig_comparison, model):
    torque, ratio, reach = (_claim(rig_comparison, k) for k in ("torque", "ratio", "reach"))
    rig = preset("bonnaud2015-rig")
    theta = np.deg2rad(np.linspace(1, 120, 2000))
    assert torque.values["torque_max_nm"] == pytest.approx(
        model.evaluate("torque", theta, rig, u=1.0).max(), rel=1e-3)
    assert ratio.agrees and ratio.values["b_over_a"] == pytest.approx(0.14)
    assert reach.agrees and reach.values["reach_deg"] == pytest.approx(120.0, abs=1e-6)
    assert reach.values["reach_without_offsets_deg"] == pytest.approx(144.3, abs=0.1)


def test_the_k_lim_sensitivity_applied_by_another_route(rig_comparison, model):
    """The factor on dynamics.viscous, put into the parameters with apply_overrides, makes the
    smallest k_lim over the range the paper model's own."""
    claim = _claim(rig_comparison, "k_lim")
    assert not claim.agrees
    rig = preset("bonnaud2015-rig")
    target = claim.values["paper_model_k_lim_min"]
    fig6 = preset("bonnaud2015-fig6")
    assert target == pytest.approx(model.evaluate(
        "k_lim", np.deg2rad(np.linspace(20, 140, 61)), fig6).min(), rel=1e-12)
    x = _factor(claim, "dynamics.viscous")
    scaled = apply_overrides(rig, {"dynamics.viscous": rig.dynamics.viscous * x})
    tr = tunable_range(rig)
    theta = np.deg2rad(np.linspace(max(20.0, tr.theta_lo_deg), min(140.0, tr.theta_hi_deg), 61))
    assert model.evaluate("k_lim", theta, scaled).min() == pytest.approx(target, rel=1e-6)


def test_the_overshoot_sensitivity_against_python_control(rig_comparison, model):
    """At the factor on k_I the claim reports, python-control's step_info of the same cubic,
    on a fine grid, overshoots by the claim's 5 % (the proxy samples the response at 2000
    points over ten time constants: its peak is within 0.001 % of the true one here; the
    default grid of step_info is coarser and reads 4.97 %)."""
    claim = _claim(rig_comparison, "steps_overshoot")
    rig = preset("bonnaud2015-rig")
    k = PAPER_GAINS_BAR["steps"] / 4.0 * _factor(claim, "k_I")
    loop = _loop(model, rig, 20.0, k)
    decay = -max(p.real for p in loop.poles())
    info = control.step_info(loop, T=np.linspace(0.0, 10.0 / decay, 200_001))
    assert info["Overshoot"] == pytest.approx(5.0, abs=0.002)


def test_the_tracking_sensitivity_against_python_control(rig_comparison, model):
    """|T(jω)| at ω = 2π/5 s is 0.9 at the factor on k_I the sine claim reports, and tiny at
    the paper's own gain (the joint does not follow)."""
    claim = _claim(rig_comparison, "sine")
    rig = preset("bonnaud2015-rig")
    w = 2 * math.pi / 5.0
    k0 = PAPER_GAINS_BAR["sine"] / 4.0
    gain = abs(control.evalfr(_loop(model, rig, 60.0, k0 * _factor(claim, "k_I")), 1j * w))
    assert gain == pytest.approx(0.9, rel=1e-6)
    assert abs(control.evalfr(_loop(model, rig, 60.0, k0), 1j * w)) < 0.05
    assert not claim.agrees and max(claim.values["error_over_amplitude"]) > 1


def test_the_experiments_are_the_simulations_at_the_papers_gains(rig_comparison):
    """The runs are at the paper's gains in bar/(rad s); the step claim reads their metrics."""
    runs = rig_comparison.runs
    assert runs["steps"].to_dict(series=False)["k_i_bar"] == pytest.approx(0.005)
    assert runs["lower"].to_dict(series=False)["k_i_bar"] == pytest.approx(0.004)
    assert runs["sine"].to_dict(series=False)["k_i_bar"] == pytest.approx(0.025)
    steps = _claim(rig_comparison, "steps_time")
    assert steps.values["settling_time_s"] == [r.metrics.settling_time_s
                                               for r in runs["steps"].runs]
    assert not steps.agrees and min(steps.values["settling_time_s"]) > 100
    # no gain makes the linear settling 1 s: the closest is reported with its factor
    best = next(s for s in steps.to_agree if s.parameter == "k_I")
    assert best.factor is None and best.closest > 1.0 and best.closest_factor > 1


def test_the_closest_any_gain_gets_is_the_minimum_of_a_fine_scan(rig_comparison, model):
    """The settling proxy's closest value over k_I is the minimum, over a fine scan of gains
    done here, of the slowest 4/decay among the five targets."""
    best = next(s for s in _claim(rig_comparison, "steps_time").to_agree
                if s.parameter == "k_I")
    rig = preset("bonnaud2015-rig")
    factors = np.geomspace(1.0, 1e3, 20001)
    slowest = np.zeros(factors.size)
    for deg in (20.0, 40.0, 60.0, 80.0, 100.0):
        v = model.evaluate(["decay_rate", "stable"], np.full(factors.size, math.radians(deg)),
                           rig, k_i=PAPER_GAINS_BAR["steps"] / 4.0 * factors)
        slowest = np.maximum(slowest, np.where(v["stable"], 4.0 / v["decay_rate"], np.inf))
    j = int(np.argmin(slowest))
    assert best.closest == pytest.approx(slowest[j], rel=1e-4)
    assert best.closest_factor == pytest.approx(factors[j], rel=1e-3)


def test_a_claim_set_against_itself_agrees(model):
    """The paper's own model with a pressure scale: its k_lim claim is its own."""
    fig6 = apply_overrides(preset("bonnaud2015-fig6"), {"pressure.p_max_bar": 4.0})
    claim = _claim(paper_comparison(model, fig6), "k_lim")
    assert claim.agrees and claim.to_agree == () and claim.proxy == ""


def test_the_comparison_needs_a_pressure_scale(model):
    with pytest.raises(ActuatorError, match=r"needs a pressure scale, pressure\.p_max_bar"):
        paper_comparison(model, preset())


def test_the_comparison_as_json(rig_comparison):
    data = json.loads(json.dumps(rig_comparison.to_dict()))
    assert data["of"] == len(data["claims"]) == 12
    assert data["agreeing"] == sum(c["agrees"] for c in data["claims"]) == 3
    assert {c["key"] for c in data["claims"]} >= {"torque", "reach", "steps_time", "sine"}
    assert data["gain_scale"] == {"unit": "1/(rad s)", "bar": 4.0}


def test_the_paper_dry_friction_claims(model):
    """The ±0.3° band and "a lower gain, a larger error on larger steps": with dry friction the
    bands are the step runs' own (each checked against a run of its own), and the claims can
    agree; without friction they cannot, and say why."""
    import math
    from kitune.symbolic import apply_overrides, preset
    from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop
    from kitune.tuning.studies._paper import PAPER_GAINS_BAR, _Context, _friction
    base = apply_overrides(preset(), ["dynamics.viscous=0.5", "pressure.p_max_bar=4"])
    friction = apply_overrides(base, ["dynamics.coulomb=0.05", "dynamics.stiction=0.12",
                                      "dynamics.stribeck_speed=0.02"])
    gains = {k: v / 4 for k, v in PAPER_GAINS_BAR.items()}
    ctx = _Context(model, friction, gains)
    steady, larger = _friction(ctx)
    assert steady.agrees and larger.agrees
    bands = larger.values["error_band_lower_deg"]
    assert bands[-1] > larger.values["error_band_deg"][-1] > 0
    run = ctx.runs["steps_lower"].runs[-1]
    again = simulate_closed_loop(model, friction, gains["lower"],
                                 Reference("step", target=math.radians(100)),
                                 duration=run.t[-1], output_rate=1.0, theta0=run.theta0,
                                 settings=SimulationSettings())
    assert again.metrics.error_band_deg == pytest.approx(bands[-1], rel=1e-6)
    steady, larger = _friction(_Context(model, base, gains))
    assert not steady.agrees and not larger.agrees
    assert "without dry friction" in steady.kitune
