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
    assert min(s["k_i"] for s in data["samples"]) == pytest.approx(data["k_i"])
