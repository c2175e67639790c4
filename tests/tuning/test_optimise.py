"""The robust gain: against dense and brute-force searches, monotone, explained when infeasible."""

import math
import re

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings

from kitune.symbolic import InfeasibleError, OptionError, PhysicalRangeError, apply_overrides, \
    preset
from kitune.symbolic.statics import reachable_range, tunable_range
from kitune.tuning.analysis import margin_sweep
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.design import OptimiserSettings, Requirements
from tests.strategies import actuators

FAST = OptimiserSettings(verify_points=1000, cross_check_points=50)


def _dense_k_lim(model, params, domain, n=400):
    th = np.linspace(domain.theta_lo, domain.theta_hi, n)
    y = np.linspace(domain.y_lo, domain.y_hi, 60)
    T, Y = np.meshgrid(th, y, indexing="ij")
    return model.evaluate("k_lim_gravity", T.ravel(), params,
                          vary={domain.vary_name: Y.ravel()}).min()


@pytest.mark.parametrize("name", ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"])
@pytest.mark.parametrize("G", [1.0, 2.0, 4.0])
def test_gain_margin_only_is_min_k_lim_over_g(model, name, G):
    params = preset(name)
    domain = tuning_domain(params)
    res = choose_integral_gain(model, params, domain, Requirements(G, 0.0), verify=False)
    dense = _dense_k_lim(model, params, domain)
    # the minimum lies on the domain boundary: the dense grid includes it exactly
    assert res.k_i == pytest.approx(dense / G, rel=1e-9)
    assert res.binding == "gain_margin"


def test_paper_reading_g1_is_min_k_lim(model, params):
    domain = tuning_domain(params, inertia_max=params.dynamics.inertia)
    res = choose_integral_gain(model, params, domain, Requirements(1.0, 0.0), verify=False)
    theta = np.linspace(domain.theta_lo, domain.theta_hi, 2001)
    assert res.k_i == pytest.approx(model.evaluate("k_lim_gravity", theta, params).min(),
                                    rel=1e-12)
    assert res.worst_theta_deg == pytest.approx(20.0)  # Fig. 6: smallest at low angles


def _pc_k_max_all(points, G, P):
    """Per point (a2, a1, b0) of ``points``: the largest k with python-control GM >= G and
    PM >= P, by bisection in log k from (1e-8 k_lim, k_lim) to a relative 1e-8 (independent
    route), where that can be the smallest over the points; inf elsewhere. Every bisection is
    first taken to a relative 1e-2, and only those that can still hold the smallest value
    (their lower end below every upper end) are taken on: their results are those of the full
    bisections (the same steps, continued), and no other point can end below them."""
    def ok(k, a2, a1, b0):
        gm, pm, *_ = ct.stability_margins(ct.tf([k * b0], [1, a2, a1, 0]))
        return gm >= G and pm >= P

    def bisect(bracket, point, width):
        lo, hi = bracket
        while hi - lo > width:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(math.exp(mid), *point) else (lo, mid)
        return lo, hi
    brackets = []
    for a2, a1, b0 in points:
        k_lim = a2 * a1 / b0
        lo = math.log(1e-8 * k_lim)
        assert ok(math.exp(lo), a2, a1, b0)
        brackets.append(bisect((lo, math.log(k_lim)), (a2, a1, b0), 1e-2))
    top = min(hi for _, hi in brackets)
    return [math.exp(bisect(b, p, 1e-8)[0]) if b[0] <= top else math.inf
            for b, p in zip(brackets, points)]


@pytest.mark.parametrize("overrides", [[], ["dynamics.viscous=0.5"]], ids=["paper", "light"])
def test_phase_margin_case_against_brute_force(model, overrides):
    params = apply_overrides(preset(), overrides)
    domain = tuning_domain(params, theta_range_deg=(20, 140), inertia_max=0.225)
    req = Requirements(2.0, 30.0)
    res = choose_integral_gain(model, params, domain, req, verify=False)
    th = np.linspace(domain.theta_lo, domain.theta_hi, 25)
    I = np.linspace(domain.y_lo, domain.y_hi, 7)
    points = []
    for t in th:
        for i in I:
            v = model.evaluate(["coeffs", "b0"], t, params, vary={"inertia": i})
            a2, a1, _ = v["coeffs"][:, 0]
            points.append((a2, a1, v["b0"]))
    brute = min(_pc_k_max_all(points, 2.0, 30.0))
    assert res.k_i == pytest.approx(brute, rel=1e-3)
    assert res.k_i <= brute * (1 + 1e-6)  # the search never reports a gain above the grid's


def test_result_meets_requirements_on_a_denser_grid(model, params):
    domain = tuning_domain(params, inertia_max=0.225)
    req = Requirements(2.0, 30.0, 0.1, 0.0)
    res = choose_integral_gain(model, params, domain, req, verify=False)
    s = OptimiserSettings()
    n_t, n_y = 10 * s.n_theta + 3, s.n_y * 3 + 2  # > 10x the search grid's points
    th = np.linspace(domain.theta_lo, domain.theta_hi, n_t)
    I = np.linspace(domain.y_lo, domain.y_hi, n_y)
    T, Y = np.meshgrid(th, I, indexing="ij")
    sweep = margin_sweep(model, params, T.ravel(), res.k_i, inertia=Y.ravel())
    assert T.size >= 10 * s.n_theta * s.n_y
    assert sweep.gain_margin.min() >= 2.0 * (1 - 1e-9)
    assert sweep.phase_margin_deg.min() >= 30.0 - 1e-6
    assert sweep.damping_min.min() >= 0.1 - 1e-9 and sweep.stable.all()


def test_verification_is_dense_and_met(model, params):
    domain = tuning_domain(params)
    res = choose_integral_gain(model, params, domain, Requirements(2.0, 30.0))
    v = res.verified
    assert v.grid_points >= 10_000 and v.python_control_points >= 200
    assert v.all_met and v.at_worst.all_met
    assert v.max_gain_margin_difference < 1e-9 and v.max_phase_margin_difference_deg < 1e-6
    assert v.min_phase_margin_deg == pytest.approx(30.0, abs=1e-6)  # tight somewhere
    assert res.settling_time_s_worst == pytest.approx(4 / res.margins_at_worst.decay_rate)


def _k(model, params, **kw):
    req = kw.pop("req", Requirements(2.0, 30.0))
    return choose_integral_gain(model, params, tuning_domain(params, **kw), req,
                                verify=False).k_i


@pytest.mark.parametrize("overrides", [[], ["dynamics.viscous=0.5"]], ids=["paper", "light"])
def test_monotonicity(model, overrides):
    params = apply_overrides(preset(), overrides)
    base = _k(model, params, theta_range_deg=(40, 120), inertia_max=0.1)
    assert _k(model, params, theta_range_deg=(40, 120), inertia_max=0.2) <= base * (1 + 1e-9)
    assert _k(model, params, theta_range_deg=(30, 130), inertia_max=0.1) <= base * (1 + 1e-9)
    assert _k(model, params, theta_range_deg=(40, 120), inertia_max=0.1,
              req=Requirements(3.0, 30.0)) <= base * (1 + 1e-9)
    assert _k(model, params, theta_range_deg=(40, 120), inertia_max=0.1,
              req=Requirements(2.0, 45.0)) <= base * (1 + 1e-9)
    small = _k(model, params, theta_range_deg=(40, 120), payload_max=0.2)
    assert _k(model, params, theta_range_deg=(40, 120), payload_max=0.4) <= small * (1 + 1e-9)


@pytest.mark.parametrize("overrides", [[], ["dynamics.viscous=2"]], ids=["paper", "light"])
def test_max_decay_beats_max_gain_on_worst_decay(model, overrides):
    params = apply_overrides(preset(), overrides)
    domain = tuning_domain(params, inertia_max=0.1)
    req = Requirements(2.0, 20.0, 0.2)
    gain = choose_integral_gain(model, params, domain, req, verify=False)
    decay = choose_integral_gain(model, params, domain, req, objective="max-decay",
                                 settings=FAST)
    th = np.linspace(domain.theta_lo, domain.theta_hi, 121)
    I = np.linspace(domain.y_lo, domain.y_hi, 9)
    T, Y = np.meshgrid(th, I, indexing="ij")

    def worst(k):
        return margin_sweep(model, params, T.ravel(), k, inertia=Y.ravel()).decay_rate.min()
    assert worst(decay.k_i) >= worst(gain.k_i) * (1 - 1e-6)
    assert decay.verified.all_met
    assert decay.k_range[0] <= decay.k_i <= decay.k_range[1]


_POINT = re.compile(r"theta = ([-\d.]+) deg, (?:I = ([\d.e+-]+) kg m\^2|payload ([\d.e+-]+) kg)")


def _no_gain_works_at(model, params, domain, req, points):
    """Brute force over k: no gain meets the requirements at all the named points."""
    cols = []
    for th_deg, y in points:
        vary = {domain.vary_name: y}
        v = model.evaluate(["coeffs", "b0", "u_eq_gravity", "k_lim_gravity"],
                           math.radians(th_deg), params, vary=vary)
        if not 0 <= v["u_eq_gravity"] <= 1:
            return True  # the joint cannot even be held there
        cols.append(v)
    scale = max(abs(c["k_lim_gravity"]) for c in cols)
    for k in np.geomspace(scale * 1e-12, scale * 2, 300):
        if all(_meets(c, k, req) for c in cols):
            return False
    return True


def _meets(v, k, req):
    """The requirements at one point: the poles' first, python-control's margins only where
    those hold."""
    a2, a1, _ = v["coeffs"][:, 0]
    p = np.roots([1, a2, a1, k * v["b0"]])
    if not (p.real.max() < 0 and np.min(-p.real / np.abs(p)) >= req.damping_min
            and -p.real.max() >= req.decay_rate_min):
        return False
    gm, pm, *_ = ct.stability_margins(ct.tf([k * v["b0"]], [1, a2, a1, 0]))
    return gm >= req.gain_margin and pm >= req.phase_margin_deg


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(actuators())
def test_random_actuators_verify_or_explain_truthfully(model, params):
    req = Requirements(2.0, 20.0, 0.05)
    theta_hi = 0.9 * reachable_range(params).theta_max_deg
    assume(theta_hi > 15.0)  # a range to tune over; hypothesis draws another actuator otherwise
    domain = tuning_domain(params, theta_range_deg=(15.0, theta_hi),
                           payload_max=params.payload.mass_max)
    try:
        res = choose_integral_gain(model, params, domain, req, settings=FAST)
    except InfeasibleError as err:
        points = [(float(m[0]), float(m[1] or m[2])) for m in _POINT.findall(str(err))]
        assert points, str(err)
        # the message gives the angle to 0.1 deg: somewhere within that rounding no gain works
        # (at a boundary of the feasible range the rounded angle itself may still be tunable)
        assert any(_no_gain_works_at(model, params, domain, req,
                                     [(th + d, y) for th, y in points])
                   for d in (0.0, -0.05, 0.05)), str(err)
        return
    assert res.verified.all_met, res


def test_infeasible_gravity_message(model):
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    with pytest.raises(InfeasibleError, match=r"no k_I > 0 is stable at theta = 20\.0 deg.*"
                                              r"S_eff = -[\d.]+ N m/rad.*theta >= [\d.]+ deg can"):
        choose_integral_gain(model, params, tuning_domain(params, theta_range_deg=(20, 140)),
                             verify=False)


def test_default_range_is_fitted_to_the_actuator_with_a_note(model):
    """The preset's 20-140 deg where gravity beats the muscles below 74 deg: the default
    range (which the user never wrote) starts where a gain can be tuned, and says so."""
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    domain = tuning_domain(params)
    lo = tunable_range(params).theta_lo_deg
    assert math.degrees(domain.theta_lo) == pytest.approx(math.ceil(lo * 10) / 10)
    assert math.degrees(domain.theta_hi) == pytest.approx(140.0)
    assert any("tuning.theta_min_deg=20 deg (from the preset)" in n for n in domain.notes)
    res = choose_integral_gain(model, params, domain, verify=False)
    assert res.k_i > 0
    # a value the user wrote is kept as written, and then explained if it cannot be tuned
    written = apply_overrides(params, ["tuning.theta_min_deg=20"])
    assert math.degrees(tuning_domain(written).theta_lo) == pytest.approx(20.0)
    with pytest.raises(InfeasibleError, match=r"no k_I > 0 is stable at theta = 20\.0 deg"):
        choose_integral_gain(model, written, tuning_domain(written), verify=False)


@pytest.mark.parametrize("kwargs, match", [
    (dict(theta_range_deg=(100, 20)), r"empty or inverted"),
    (dict(theta_range_deg=(20, 170)), r"outside the reachable range"),
    (dict(inertia_max=0.01), r"below the link's own inertia"),
    (dict(payload_max=-1.0), r"payload_max=-1 kg is outside"),
])
def test_bad_domains(params, kwargs, match):
    with pytest.raises(PhysicalRangeError, match=match):
        tuning_domain(params, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(gain_margin=-2.0), r"gain_margin=-2 is outside"),
    (dict(phase_margin_deg=90.0), r"phase_margin_deg=90 deg is outside .*\[0, 90\)"),
    (dict(phase_margin_deg=-5.0), r"phase_margin_deg=-5 deg"),
    (dict(damping_min=1.0), r"damping_min=1 is outside"),
])
def test_bad_requirements(kwargs, match):
    with pytest.raises(PhysicalRangeError, match=match):
        Requirements(**kwargs)


def test_unknown_objective(model, params):
    with pytest.raises(OptionError, match=r"objective='fast' is not one of"):
        choose_integral_gain(model, params, tuning_domain(params), objective="fast")


def test_verification_of_a_one_inertia_domain_is_as_dense(model, params):
    """A fixed inertia makes a 1-D domain: the grid puts all its points on the angle axis."""
    domain = tuning_domain(params, inertia_max=params.dynamics.inertia)
    res = choose_integral_gain(model, params, domain, Requirements(2.0, 30.0))
    v = res.verified
    assert v.grid_points >= 10_000 and v.python_control_points >= 200 and v.all_met
    # the python-control margins of the tightest points agree with the closed form
    assert v.max_phase_margin_difference_deg < 1e-6 and v.max_gain_margin_difference < 1e-9
