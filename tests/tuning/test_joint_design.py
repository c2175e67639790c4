"""The joint design optimiser against brute-force scans (1-D and 2-D), the paper's Fig. 5
rule, the reach expressions of the graph against reach_limits, and the command as a user runs
it (save reads back, bad input exits 2 with one message and writes nothing)."""

import json
import math

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, preset
from kitune.symbolic.dimensioning import dimension_insertion
from kitune.symbolic.geometry import reach_limits
from kitune.symbolic.statics import reachable_range
from kitune.tuning.design import Requirements, choose_integral_gain, tuning_domain
from kitune.tuning.joint import design_joint


def _peak_torque(model, params, n=20001):
    """The largest torque at the top of the control range over the reach, on a scan of n
    angles (its own error about T''·h²/8: 1e-7 N m for 20 001 angles on fig6)."""
    theta = np.linspace(0.0, reachable_range(params).theta_max, n)
    return float(np.max(model.evaluate("torque", theta, params,
                                       u=params.pressure.control_range[1])))


def _fig5_joint():
    params = preset("bonnaud2015-fig6")
    return apply_overrides(params, {"biceps.l0": params.geometry.a, "biceps.eps_max": 0.25})


def test_the_graphs_reach_is_reach_limits(model):
    """The reach expressions in the CasADi graph (the design's) equal the closed form in
    floats over random offsets and lengths, to 1e-12 rad."""
    rng = np.random.default_rng(3)
    base = preset("bonnaud2015-rig")
    for _ in range(200):
        b = rng.uniform(0.02, 0.12)
        h_a, h_b = rng.uniform(-0.02, 0.03), rng.uniform(0.0, min(0.03, 0.9 * b))
        try:
            params = apply_overrides(base, {"geometry.b": b, "geometry.h_a": h_a,
                                            "geometry.h_b": h_b})
        except Exception:   # an invalid offset pair: not a joint
            continue
        v = model.evaluate(["reach_biceps", "reach_triceps", "reach"], 0.1, params)
        theta_b, theta_t = reach_limits(params)
        assert float(v["reach_biceps"]) == pytest.approx(theta_b, abs=1e-12)
        assert float(v["reach_triceps"]) == pytest.approx(theta_t, abs=1e-12)
        assert float(v["reach"]) == pytest.approx(reachable_range(params).theta_max, abs=1e-12)


def test_the_fig5_rule_and_a_1d_brute_force_scan(model):
    """At l0/a = 1, eps_max = 0.25, the largest peak torque over b/a with a reach of at least
    145 deg is at the b/a the paper's Fig. 5 chart gives (dimension_insertion: 0.1394), and a
    scan of 901 b/a values finds no feasible one with more torque."""
    params = _fig5_joint()
    a = params.geometry.a
    res = design_joint(model, params, ["geometry.b"], objective="torque", min_reach_deg=145,
                       bounds={"geometry.b": (0.05 * a, 0.5 * a)})
    ratio = res.after["geometry.b"] / a
    assert ratio == pytest.approx(float(dimension_insertion([1.0], 0.25, 145.0).ba[0]),
                                  rel=1e-6)
    assert ratio == pytest.approx(0.139, abs=5e-4)
    assert res.limited_by == ["reach >= 145 deg (the biceps' full contraction)"]
    assert res.optimum and res.solved == 8
    best = -math.inf
    for ba in np.linspace(0.05, 0.5, 901):
        p = apply_overrides(params, {"geometry.b": ba * a})
        if reachable_range(p).theta_max_deg >= 145:
            best = max(best, _peak_torque(model, p))
    assert res.objective_after >= best * (1 - 1e-9)
    fine = _peak_torque(model, res.params, n=400001)
    assert res.objective_after >= fine * (1 - 1e-12)
    assert res.objective_after == pytest.approx(fine, rel=1e-9)


def test_a_2d_design_beats_a_brute_force_grid(model):
    """The rig's insertion b and forearm offset h_b for the largest peak torque with a reach
    of at least 115 deg: no point of a 31 x 31 grid that meets the reach has more torque, and
    the design meets it."""
    params = preset("bonnaud2015-rig")
    bounds = {"geometry.b": (0.04, 0.1), "geometry.h_b": (0.0, 0.03)}
    res = design_joint(model, params, list(bounds), objective="torque", min_reach_deg=115,
                       bounds=bounds)
    assert reachable_range(res.params).theta_max_deg >= 115 * (1 - 1e-9)
    best = -math.inf
    for b in np.linspace(*bounds["geometry.b"], 31):
        for h_b in np.linspace(*bounds["geometry.h_b"], 31):
            p = apply_overrides(params, {"geometry.b": b, "geometry.h_b": h_b})
            if reachable_range(p).theta_max_deg >= 115:
                best = max(best, _peak_torque(model, p, n=4001))
    assert res.objective_after >= best * (1 - 1e-6)


def test_the_largest_reach_holding_a_payload_and_what_limits_it(model):
    """The rig's insertion b for the largest reach while holding 1 kg over 20-90 deg: no b of
    a 601-point scan that holds the payload (u_eq within the control range at 2001 angles)
    reaches further, and the design says what limits it (the biceps' full contraction meeting
    its shortest length)."""
    params = preset("bonnaud2015-rig")
    domain = tuning_domain(params, theta_range_deg=(20, 90))
    bounds = {"geometry.b": (0.03, 0.12)}
    res = design_joint(model, params, ["geometry.b"], objective="reach", hold_payload=1.0,
                       domain=domain, bounds=bounds)
    theta = np.linspace(domain.theta_lo, domain.theta_hi, 2001)

    def holds(p):
        return reachable_range(p).theta_max >= domain.theta_hi and bool(
            np.all(model.evaluate("held", theta, p, vary={"payload_mass": 1.0})))
    assert holds(res.params)
    best = max(reachable_range(p).theta_max_deg
               for p in (apply_overrides(params, {"geometry.b": b})
                         for b in np.linspace(*bounds["geometry.b"], 601)) if holds(p))
    assert res.objective_after >= best - 1e-9
    assert res.objective_after == pytest.approx(res.objective_nlp, abs=1e-7)
    assert res.limited_by == ["reach <= the biceps' full contraction",
                              "reach <= the biceps' shortest length, where its moment arm ends"]


def test_cutting_planes_add_the_angles_a_coarse_grid_misses(model, monkeypatch):
    """The rig's pulley radius for the best worst-case decay binds inside the range (near 83
    deg). On a grid of 3 angles (20, 68, 116.5 deg) without cutting planes the optimiser
    overrates the decay by 8 % and picks another radius; with them (the dense check's missed
    angles added) it finds the 25-angle design's radius, and its decay is the one measured on
    the dense grid to 2e-4."""
    import kitune.tuning.joint._design as design   # the grid and the rounds are private
    params = preset("bonnaud2015-rig")
    kwargs = {"objective": "decay", "domain": tuning_domain(params),
              "bounds": {"geometry.r": (0.005, 0.05)}}
    fine = design_joint(model, params, ["geometry.r"], **kwargs)
    monkeypatch.setattr(design, "N_GRID", 3)
    coarse = design_joint(model, params, ["geometry.r"], **kwargs)
    assert coarse.after["geometry.r"] == pytest.approx(fine.after["geometry.r"], rel=1e-6)
    assert coarse.objective_nlp == pytest.approx(coarse.objective_after, rel=2e-4)
    monkeypatch.setattr(design, "_ROUNDS", 1)
    blind = design_joint(model, params, ["geometry.r"], **kwargs)
    assert blind.objective_nlp > 1.05 * blind.objective_after
    assert blind.objective_after < coarse.objective_after


def test_a_feasible_start_is_kept_when_no_run_improves_on_it(model):
    """Co-contraction at p0 = 2 bar of a 4 bar range: the widest control range, which the rig
    needs to hold its link at the range's top (116.5 deg), so p0 = 2 is the only feasible rest
    pressure. The design is the current one, not "infeasible"."""
    params = apply_overrides(preset("bonnaud2015-rig"), {"pressure.mode": "co-contraction",
                                                          "pressure.p0_bar": 2.0})
    res = design_joint(model, params, ["pressure.p0_bar"], objective="gain",
                       bounds={"pressure.p0_bar": (1.0, 3.5)}, domain=tuning_domain(params))
    assert res.after["pressure.p0_bar"] == pytest.approx(2.0, abs=1e-6)
    assert res.objective_after == pytest.approx(res.objective_before, rel=1e-9)
    assert not res.optimum and res.solved == 0


def test_the_gain_design_beats_tune_on_a_scan(model):
    """The rig's pulley radius r for the largest robust safe gain: the design's gain (tune on
    its dense grid) is at least the best of tune over the radii of 25 across the bounds that
    keep the required range reachable."""
    params = preset("bonnaud2015-rig")
    domain, req = tuning_domain(params), Requirements()
    bounds = {"geometry.r": (0.005, 0.05)}
    res = design_joint(model, params, ["geometry.r"], objective="gain", bounds=bounds,
                       domain=domain, requirements=req)
    joints = [apply_overrides(params, {"geometry.r": r})
              for r in np.linspace(*bounds["geometry.r"], 25)]
    scan = [choose_integral_gain(model, p, domain, req, verify=False).k_i for p in joints
            if reachable_range(p).theta_max >= domain.theta_hi]   # the range stays reachable
    assert res.objective_after >= max(scan) * (1 - 1e-6)
    # the NLP's grid value is an upper bound of the refined gain (its grid has fewer points)
    assert res.objective_nlp >= res.objective_after * (1 - 1e-9)


def test_the_decay_design_is_verified_on_a_dense_grid(model):
    """The worst-case decay rate the design reports is the decay of the refined gain on a
    dense grid, at least the start's, and within 1 % of the optimiser's own grid value."""
    params = preset("bonnaud2015-rig")
    res = design_joint(model, params, ["geometry.r"], objective="decay",
                       bounds={"geometry.r": (0.005, 0.05)}, domain=tuning_domain(params))
    assert res.objective_after > res.objective_before
    assert res.objective_after == pytest.approx(res.objective_nlp, rel=1e-2)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_command_saves_a_design_that_reads_back(capsys, tmp_path):
    save, out = tmp_path / "design.toml", tmp_path / "design.json"
    code, text, err = run(capsys, "design", "--preset", "bonnaud2015-rig", "--free",
                          "geometry.r", "--bound", "geometry.r=0.01:0.04", "--objective", "gain",
                          "--save", str(save), "--out", str(out))
    assert code == 0, err
    assert "limited by:" in text and "refined by tune" in text
    data = json.loads(out.read_text())
    r = data["parameters"][0]["after"]
    code, shown, err = run(capsys, "show", "--config", str(save), "--json")
    assert code == 0, err
    assert json.loads(shown)["geometry"]["r"] == pytest.approx(r, rel=1e-12)
    figure = tmp_path / "design.png"
    code, _, err = run(capsys, "design", "--preset", "bonnaud2015-rig", "--free", "geometry.r",
                       "--bound", "geometry.r=0.01:0.04", "--objective", "gain", "--out",
                       str(figure))
    assert code == 0, err
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = save.read_text()
    code, _, err = run(capsys, "design", "--preset", "bonnaud2015-rig", "--free", "geometry.r",
                       "--objective", "reach", "--save", str(save))
    assert code == 2 and "never writes over a config" in err
    assert save.read_text() == before


@pytest.mark.parametrize("argv, match", [
    (["--free", "geometry.q", "--objective", "reach"], "geometry.q"),
    (["--free", "dynamics.inertia", "--objective", "reach"], "not a design parameter"),
    (["--free", "geometry.b", "--bound", "geometry.b=-1:0.1", "--objective", "reach"],
     "geometry.b"),
    (["--free", "geometry.b", "--bound", "geometry.r=0.01:0.02", "--objective", "reach"],
     "not a free parameter"),
    (["--free", "geometry.b", "--objective", "torque", "--min-torque", "43at60"],
     "expected NM@DEG"),
    (["--free", "geometry.b", "--bound", "geometry.b=0.06:0.1", "--objective", "torque",
      "--min-reach-deg", "170"], "no design meets"),
    (["--free", "biceps.f_max", "--objective", "torque"], "biceps.law"),
])
def test_bad_input_is_one_message_and_exit_2(capsys, tmp_path, argv, match):
    save = tmp_path / "d.toml"
    code, out, err = run(capsys, "design", "--preset", "bonnaud2015-rig", *argv, "--save",
                         str(save))
    assert code == 2 and match in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not save.exists()
