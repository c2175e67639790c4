"""The gain over a box of uncertain parameters: against tuning each corner on its own, and
checked at points of the box it never sampled."""

import json

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, preset
from kitune.tuning.design import choose_integral_gain, tuning_domain, verify_gain
from kitune.tuning.design import parse_uncertain, robust_gain
from kitune.tuning.design import Requirements


def test_the_robust_gain_is_the_worst_corner_and_holds_inside(model):
    rig = preset("bonnaud2015-rig")
    box = parse_uncertain(["biceps.viscous=80:120", "dynamics.viscous=0.005:0.05"], rig)
    req = Requirements.from_params(rig)
    res = robust_gain(model, rig, box, tuning_domain, req)
    corners = [choose_integral_gain(model, apply_overrides(rig, c), tuning_domain(
        apply_overrides(rig, c)), req, verify=False).k_i for c in box.corners()]
    nominal = choose_integral_gain(model, rig, tuning_domain(rig), req, verify=False).k_i
    assert res.k_i == pytest.approx(min(corners), rel=1e-9) and res.k_i <= nominal
    assert res.all_met and len(res.samples) == 4 + 1 + 16
    rng = np.random.default_rng(123)   # points the search never saw
    for _ in range(6):
        values = {k: rng.uniform(lo, hi) for k, (lo, hi) in box.ranges.items()}
        sample = apply_overrides(rig, values)
        assert verify_gain(model, sample, tuning_domain(sample), req, res.k_i,
                           n_python_control=10).all_met


@pytest.mark.parametrize("item, match", [
    ("dynamics.viscous=0.4", "expected KEY=LO:HI"),
    ("dynamics.visc=1:2", "did you mean 'dynamics.viscous'"),
    ("dynamics.viscous=2:1", "need LO < HI"),
    ("dynamics.viscous=-1:2", "at -1: dynamics.viscous=-1 N m s/rad must be positive"),
])
def test_bad_uncertain_options(capsys, item, match):
    assert main(["tune", "--uncertain", item]) == 2
    out, err = capsys.readouterr()
    assert out == "" and match in err


def test_tune_uncertain_json(capsys):
    assert main(["tune", "--preset", "bonnaud2015-rig", "--uncertain",
                 "dynamics.inertia=0.04:0.05", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["uncertain"] == {"dynamics.inertia": [0.04, 0.05]}
    assert data["k_i_bar"] == pytest.approx(4 * data["k_i"]) and data["all_met"]
    assert set(data["binding"]) == {"dynamics.inertia"}
    # the gain is proven over the box too, a step below the smallest sample's gain
    assert min(s["k_i"] for s in data["samples"]) == pytest.approx(data["k_i_sampled_optimum"])
    assert data["proven"] and data["proof"]["box"]["inertia"][0] == pytest.approx(0.04)
    assert data["k_i"] == pytest.approx(data["k_i_sampled_optimum"] * (1 - 1e-3), rel=1e-12)


def test_the_sampled_gain_over_a_box_holds_at_every_corner(model):
    """With a sampled controller the answer over a box is the sampled loop's, robust too: the
    smallest of each sample's own sampled gain (sampled_gain on that sample), at which every
    corner's sampled loop keeps GM >= 2 and PM >= 30 deg (sampled_check) — the nominal
    sampled gain does not (its GM at the low-damping corner is below 2)."""
    from kitune.symbolic import Controller
    from kitune.tuning.design import tune_loop
    from kitune.tuning.sampled import sampled_check, sampled_gain
    rig = preset("bonnaud2015-rig")
    box = parse_uncertain(["dynamics.viscous=0.005:0.02"], rig)
    req = Requirements.from_params(rig)
    controller = Controller(sample_time=0.05)
    res = tune_loop(model, rig, tuning_domain, req, controller=controller, uncertain=box,
                    n_latin=2)
    own = [sampled_gain(model, apply_overrides(rig, c), tuning_domain(apply_overrides(rig, c)),
                        req, res.continuous.k_i, sample_time=0.05).k_i
           for c in box.corners() + [box.centre()] + box.latin(2)]
    assert res.k_i == pytest.approx(min(own), rel=1e-12)
    for corner in box.corners():
        p = apply_overrides(rig, corner)
        check = sampled_check(model, p, tuning_domain(p), req, res.k_i, sample_time=0.05)
        assert check["all_met"] and check["min_gain_margin"] >= 2 * (1 - 1e-9), corner
    nominal = tune_loop(model, rig, tuning_domain, req, controller=controller).k_i
    low = apply_overrides(rig, {"dynamics.viscous": 0.005})
    at_nominal = sampled_check(model, low, tuning_domain(low), req, nominal, sample_time=0.05)
    assert nominal > res.k_i and at_nominal["min_gain_margin"] < 2
    data = res.to_dict()
    assert data["k_i"] == res.k_i and data["sampled"]["box"]["all_met"]
    assert len(data["sampled"]["box"]["samples"]) == 2 + 1 + 2
