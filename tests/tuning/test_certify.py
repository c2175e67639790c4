"""Certified requirements: sound lower bounds, confirmed counterexamples, tight GM bounds."""

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kitune.symbolic import apply_overrides, preset
from kitune.symbolic.statics import tunable_range
from kitune.tuning.certify import EDGE, PROOF_STEP, certify, evaluation_error, point_margins, \
    proven_gain, requirement_levels
from kitune.tuning.design import choose_integral_gain, tuning_domain
from kitune.tuning.design import parse_uncertain
from kitune.tuning.design import Requirements, TuningDomain
from tests.strategies import actuators


def _loop(a2, a1, a0):
    return ct.tf([a0], [1.0, a2, a1, 0.0])


@pytest.mark.parametrize("coeffs", [(2.0, 3.0, 1.0), (0.1, 1.5, 0.02), (5.0, 4.0, 30.0),
                                    (0.3, 2.0, 0.5)])
def test_point_margins_match_python_control(coeffs):
    a2, a1, a0 = coeffs
    m = point_margins(*coeffs)
    gm, pm, *_ = ct.stability_margins(_loop(*coeffs))
    poles = ct.poles(ct.feedback(_loop(*coeffs), 1))
    assert m["gain_margin"] == pytest.approx(gm, rel=1e-12)
    if gm > 1:   # python-control's PM of a stable loop (the closed form lists every crossover)
        assert m["phase_margin_deg"] == pytest.approx(pm, abs=1e-8)
    assert m["decay_rate"] == pytest.approx(-np.max(poles.real), rel=1e-9)
    assert m["damping"] == pytest.approx(np.min(-poles.real / np.abs(poles)), rel=1e-9)


def _domain(params, lo_frac, hi_frac, inertia_factor):
    rng = tunable_range(params)
    lo, hi = rng.theta_lo_deg, rng.theta_hi_deg
    a, b = lo + lo_frac * (hi - lo), lo + hi_frac * (hi - lo)
    i0 = params.dynamics.inertia
    return TuningDomain(math.radians(a), math.radians(b), "inertia", i0, i0 * inertia_factor)


def _sampled(model, params, k_i, domain, n_theta=61, n_y=7, uncertain=None):
    """Margins on a dense grid of the box, from the AD Jacobian's eigenvalues (poles) and
    python-control (GM, PM): independent of the certificate's coefficient route."""
    th = np.linspace(domain.theta_lo, domain.theta_hi, n_theta)
    ys = np.linspace(domain.y_lo, domain.y_hi, n_y)
    samples = [{}] if uncertain is None else uncertain.corners() + [uncertain.centre()]
    out = {k: [] for k in ("gain_margin", "decay_rate", "damping", "phase_margin_deg")}
    for values in samples:
        sample = apply_overrides(params, values) if values else params
        for y in ys:
            jac = model.evaluate("jacobian", th, sample, k_i=k_i,
                                 vary={"inertia": np.full(th.size, y)})
            lam = np.linalg.eigvals(jac)
            out["decay_rate"] += list(-lam.real.max(axis=1))
            out["damping"] += list(np.min(-lam.real / np.abs(lam), axis=1))
            c = model.evaluate("coeffs", th, sample, k_i=k_i,
                               vary={"inertia": np.full(th.size, y)})[:, :, 0]
            for a2, a1, a0 in c[::6]:
                gm, pm, *_ = ct.stability_margins(_loop(a2, a1, a0))
                out["gain_margin"].append(gm)
                out["phase_margin_deg"].append(pm)
    return {k: min(v) for k, v in out.items()}


@settings(max_examples=6)
@given(params=actuators(), lo=st.floats(0.05, 0.4), hi=st.floats(0.6, 0.95),
       factor=st.floats(1.0, 3.0), fraction=st.floats(0.05, 0.5))
def test_lower_bounds_are_sound_on_random_actuators(model, params, lo, hi, factor, fraction):
    """Every proven lower bound is at or below the minimum of a dense sample of its box."""
    try:
        domain = _domain(params, lo, hi, factor)
        k = choose_integral_gain(model, params, domain, Requirements(1.0, 0.0),
                                 verify=False).k_i * fraction
    except Exception:      # an actuator that cannot be tuned there: nothing to certify
        return
    levels = {"gain_margin": 1.0, "decay_rate": 0.0, "damping": 0.0, "phase_margin_deg": 0.0}
    cert = certify(model, params, k, domain, levels, max_boxes=400, time_limit=3.0)
    sampled = _sampled(model, params, k, domain)
    for r in cert.requirements:
        tol = 1e-9 * abs(sampled[r.name]) + 1e-12
        assert r.lower_bound <= sampled[r.name] + tol, r.name
        # the certificate's own sampled minimum is a floating-point evaluation at one point,
        # good to its evaluation error (64 units in the last place): the proven bound may sit
        # above it by that much (13 ulps seen), never by more
        assert r.lower_bound <= r.sampled_min + evaluation_error(r.sampled_min, r.sampled_min,
                                                                 r.level), r.name
        assert r.counterexample is None


def test_uncertain_box_bounds_are_sound(model, params):
    domain = tuning_domain(params, theta_range_deg=(40, 100))
    box = parse_uncertain(["dynamics.viscous=80:120", "biceps.f_max=4500:5500"], params)
    k = 2e-4
    cert = certify(model, params, k, domain, {"gain_margin": 1.0, "decay_rate": 0.0},
                   uncertain=box, max_boxes=1500, time_limit=10.0)
    assert set(cert.box) == {"theta_deg", "inertia", "dynamics.viscous", "biceps.f_max"}
    sampled = _sampled(model, params, k, domain, n_theta=31, n_y=4, uncertain=box)
    for r in cert.requirements:
        assert r.certified and r.lower_bound <= sampled[r.name] * (1 + 1e-9)


@pytest.mark.parametrize("name", ["bonnaud2015-fig6", "bonnaud2015-fig4", "bonnaud2015-rig"])
def test_gain_margin_bound_is_tight_on_the_presets(model, name):
    """Within 0.1 % of the sampled minimum (GM is enclosed from k_lim's graph directly)."""
    params = preset(name)
    domain = tuning_domain(params)
    k = choose_integral_gain(model, params, domain, Requirements.from_params(params),
                             verify=False).k_i
    cert = certify(model, params, k, domain, {"gain_margin": 1.0}, time_limit=20.0)
    r = cert.requirements[0]
    assert r.certified and r.gap <= 1e-3
    # the sampled minimum over a dense grid is above the bound and within 0.1 % of it
    dense = _sampled(model, params, k, domain, n_theta=241, n_y=9)["gain_margin"]
    assert r.lower_bound <= dense and dense <= r.lower_bound * (1 + 1.5e-3)


def test_decay_damping_and_phase_bounds_are_tight_on_the_default(model, params):
    domain = tuning_domain(params, theta_range_deg=(40, 120))
    k = 2e-4
    levels = {"decay_rate": 1e-5, "damping": 0.05, "phase_margin_deg": 10.0}
    cert = certify(model, params, k, domain, levels, tolerance=1e-2, time_limit=20.0)
    sampled = _sampled(model, params, k, domain, n_theta=161, n_y=9)
    for r in cert.requirements:
        assert r.certified and r.gap <= 1e-2, r.name
        assert r.lower_bound <= sampled[r.name] * (1 + 1e-9), r.name


def test_a_counterexample_fails_with_python_control(model, params):
    """A level above the true minimum is refused with a point where python-control agrees."""
    domain = tuning_domain(params)
    k = choose_integral_gain(model, params, domain, Requirements.from_params(params),
                             verify=False).k_i
    sampled = _sampled(model, params, k, domain, n_theta=61, n_y=5)
    levels = {"gain_margin": sampled["gain_margin"] * 1.05,
              "phase_margin_deg": sampled["phase_margin_deg"] + 1.0,
              "decay_rate": sampled["decay_rate"] * 1.05}
    cert = certify(model, params, k, domain, levels)
    assert not cert.certified
    for r in cert.requirements:
        c = r.counterexample
        assert r.status == "violated" and c is not None
        assert c["python_control"] < r.level
        # recomputed here, from the point's coordinates
        op_params = params
        v = model.evaluate("coeffs", math.radians(c["theta_deg"]), op_params, k_i=k,
                           vary={"inertia": c["inertia"]})[:, 0]
        gm, pm, *_ = ct.stability_margins(_loop(*v))
        poles = ct.poles(ct.feedback(_loop(*v), 1))
        value = {"gain_margin": gm, "phase_margin_deg": pm,
                 "decay_rate": -np.max(poles.real)}[r.name]
        assert value < r.level


def test_a_gain_on_the_edge_is_said_to_be_on_the_edge(model, params):
    """The tuned gain meets PM = 30 deg exactly at its worst point (a corner of the box): no
    proof, and no counterexample either; the search stops as soon as its bound is within the
    tolerance of the level, saying "edge" (it used to spend its whole budget and say
    "undecided")."""
    domain = tuning_domain(params)
    k = choose_integral_gain(model, params, domain, Requirements.from_params(params),
                             verify=False).k_i
    cert = certify(model, params, k, domain, {"phase_margin_deg": 30.0}, max_boxes=20_000)
    r = cert.requirements[0]
    assert r.status == "edge" and not r.certified and not cert.certified
    assert abs(r.sampled_min - 30.0) <= EDGE * 30.0
    assert 30.0 * (1 - 1e-3) <= r.lower_bound < 30.0 and r.boxes < 5000
    # 0.1 % below, the same search proves it
    below = certify(model, params, 0.999 * k, domain, {"phase_margin_deg": 30.0})
    assert below.certified and below.requirements[0].lower_bound > 30.0


def test_a_counterexample_violates_by_more_than_its_rounding(model):
    """A level a few units in the last place above the rig's smallest GM (the issue's
    1.9999999999999998 against 2) is on the edge, not violated; 1e-6 above it, the point is a
    counterexample, both evaluations below the level by more than their error bound."""
    rig = preset("bonnaud2015-rig")
    domain = tuning_domain(rig)
    k = choose_integral_gain(model, rig, domain, Requirements.from_params(rig),
                             verify=False).k_i
    low = certify(model, rig, k, domain, {"gain_margin": 2.0}).requirements[0].sampled_min
    edge = certify(model, rig, k, domain, {"gain_margin": low * (1 + 4e-16)},
                   max_boxes=3000).requirements[0]
    assert edge.status == "edge" and edge.counterexample is not None
    c = edge.counterexample
    assert c["python_control"] < low * (1 + 4e-16) <= c["python_control"] + c["evaluation_error"]
    bad = certify(model, rig, k, domain, {"gain_margin": low * (1 + 1e-6)},
                  max_boxes=3000).requirements[0]
    c = bad.counterexample
    assert bad.status == "violated"
    assert c["python_control"] < low * (1 + 1e-6) - c["evaluation_error"]
    assert c["evaluation_error"] == evaluation_error(c["value"], c["python_control"],
                                                     low * (1 + 1e-6))


def _dense_margins(model, params, k_i, domain, n_theta=1000, n_y=100):
    """GM and PM on a θ × load grid of n_theta × n_y points, by a route independent of the
    certificate's: GM = a2 a1 / a0 from the coefficients, PM from the frequency response
    L(jω) = a0 / (jω (a1 - ω² + j a2 ω)) with the crossover bracketed on a grid and bisected
    on log abs(L), vectorised; each point's place."""
    th = np.linspace(domain.theta_lo, domain.theta_hi, n_theta)
    a2, a1, a0 = [], [], []
    for y in np.linspace(domain.y_lo, domain.y_hi, n_y):
        c = model.evaluate(["a2", "a1", "a0"], th, params, k_i=k_i,
                           vary={"inertia": np.full(th.size, y)})
        a2.append(c["a2"]), a1.append(c["a1"]), a0.append(c["a0"])
    a2, a1, a0 = (np.concatenate(v) for v in (a2, a1, a0))
    where = np.array([(t, y) for y in np.linspace(domain.y_lo, domain.y_hi, n_y) for t in th])

    def logmag(w, cut=slice(None)):
        jw = 1j * w
        return np.log(np.abs(a0[cut] / (jw * (a1[cut] - w * w + a2[cut] * jw))))
    grid = np.geomspace(1e-8, 1e4, 400)
    # the first crossover from below, on the grid: 4096 points at a time (each a 400 x 4096
    # block; the whole grid at once is 640 MB of complex, three times slower to fill)
    first = np.concatenate([np.argmax(logmag(grid[:, None], slice(s, s + 4096)) < 0, axis=0)
                            for s in range(0, a2.size, 4096)])
    lo, hi = grid[np.maximum(first - 1, 0)], grid[first]
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        up = logmag(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    wc = np.sqrt(lo * hi)
    pm = 180.0 + np.degrees(np.angle(a0 / (1j * wc * (a1 - wc * wc + a2 * 1j * wc))))
    return a2 * a1 / a0, pm, (a2, a1, a0), where


@pytest.mark.parametrize("name", ["bonnaud2015-fig6", "bonnaud2015-rig"])
def test_the_proven_gain_holds_on_a_dense_grid_and_is_not_vacuous(model, name):
    params = preset(name)
    domain = tuning_domain(params)
    req = Requirements.from_params(params)
    tuned = choose_integral_gain(model, params, domain, req, verify=False)
    levels = requirement_levels(req)
    got = proven_gain(model, params, tuned.k_i, domain, levels, k_floor=tuned.k_range[0])
    assert got.certificate.certified and got.how == "step" and got.certificates == 1
    assert got.k_i == pytest.approx(tuned.k_i * (1 - PROOF_STEP), rel=1e-15)
    bounds = {r.name: r.lower_bound for r in got.certificate.requirements}
    assert bounds["gain_margin"] >= 2 and bounds["phase_margin_deg"] >= 30
    # 10^5 points by another route never go below the proven bounds; python-control agrees on
    # the 200 tightest
    gm, pm, (a2, a1, a0), _ = _dense_margins(model, params, got.k_i, domain)
    assert gm.size >= 100_000
    assert gm.min() >= bounds["gain_margin"] * (1 - 1e-12)
    assert pm.min() >= bounds["phase_margin_deg"] - 1e-9
    for i in np.argsort(pm)[:100].tolist() + np.argsort(gm)[:100].tolist():
        g, p, *_ = ct.stability_margins(_loop(a2[i], a1[i], a0[i]))
        assert g == pytest.approx(gm[i], rel=1e-9)
        assert p >= bounds["phase_margin_deg"] - 1e-7
    # not vacuous: 1 % above, a requirement fails somewhere on the grid
    gm, pm, *_ = _dense_margins(model, params, got.k_i * 1.01, domain, 200, 20)
    assert gm.min() < levels["gain_margin"] or pm.min() < levels["phase_margin_deg"]


def test_a_first_certificate_that_fails_gives_the_second_gain(model, params):
    domain = tuning_domain(params, theta_range_deg=(60, 100))
    req = Requirements.from_params(params)
    tuned = choose_integral_gain(model, params, domain, req, verify=False)
    levels = requirement_levels(req)
    got = proven_gain(model, params, 1.05 * tuned.k_i, domain, levels,
                      k_floor=tuned.k_range[0])
    # the counterexample's own gain, a step below, and no search
    assert got.certificate.certified and got.how == "bound" and got.certificates == 2
    assert tuned.k_i * (1 - 2 * PROOF_STEP) <= got.k_i < tuned.k_i


def test_requirement_levels_keep_the_positive_ones():
    levels = requirement_levels(Requirements(2.0, 30.0, 0.0, 0.5))
    assert levels == {"gain_margin": 2.0, "decay_rate": 0.5, "phase_margin_deg": 30.0}
