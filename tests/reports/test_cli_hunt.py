"""``kitune hunt``: the command against the API, its figure and JSON, and bad input."""

import json
import math

import pytest

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, preset

FRICTION = ["dynamics.viscous=0.5", "dynamics.coulomb=0.05", "dynamics.stiction=0.12",
            "dynamics.stribeck_speed=0.02", "biceps.dry_friction=2", "triceps.dry_friction=1"]
SET = [a for kv in FRICTION for a in ("--set", kv)]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_hunt_reports_the_maps_cycle(capsys, model):
    from kitune.tuning.hunting import hunting_point
    code, out, err = run(capsys, "hunt", *SET, "--k-i", "0.6", "--theta-d-deg", "60", "--json")
    assert code == 0 and err == ""
    point = json.loads(out)["points"][0]
    api = hunting_point(model, apply_overrides(preset(), FRICTION), 0.6, math.radians(60))
    assert point["hunts"] is True
    assert point["amplitude_deg"] == pytest.approx(api.amplitude_deg, rel=1e-12)
    assert point["period_s"] == pytest.approx(api.period_s, rel=1e-12)
    assert point["describing_function"]["predicts_cycle"] is False


def test_runs_beyond_their_budget_are_counted_undecided_and_said(capsys, monkeypatch):
    """With a budget of 300 evaluations per run of the map, the 0.6 gain's cycle (found with
    the full budget) is not found, the point counts its undecided stick errors, and the text
    says what 'no' then means; without a budget problem there is no such note."""
    import kitune.tuning.hunting as hunting
    import kitune.tuning.hunting._hunting as budget
    argv = ("hunt", *SET, "--k-i", "0.6", "--theta-d-deg", "60")
    code, out, _ = run(capsys, *argv, "--json")
    full = json.loads(out)["points"][0]
    assert code == 0 and full["hunts"] is True and full["undecided"] == 0
    for module in (budget, hunting):  # the map's budget, and the one the text states
        monkeypatch.setattr(module, "RUN_EVALUATIONS", 300)
    code, out, _ = run(capsys, *argv, "--json")
    tight = json.loads(out)["points"][0]
    assert code == 0 and tight["undecided"] > 0 and tight["hunts"] is False
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "some stick errors of the scan are undecided" in out
    assert "exceeded 300 evaluations" in out


def test_hunt_map_figure_and_json(capsys, tmp_path):
    png, js = tmp_path / "hunt.png", tmp_path / "hunt.json"
    argv = ["hunt", *SET, "--k-i-range", "0.005", "0.6", "--n-gains", "2", "--theta-d-deg",
            "60", "--workers", "1"]
    code, out, _ = run(capsys, *argv, "--out", str(png))
    assert code == 0 and png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert "at 60 deg it hunts at 0.6 of the 2 gains" in out
    code, _, _ = run(capsys, *argv, "--out", str(js))
    data = json.loads(js.read_text())
    assert [p["hunts"] for p in data["points"]] == [False, True]
    assert data["points"][0]["error_band_deg"] > 0 and data["tuned"]["k_i"] > 0


@pytest.mark.parametrize("argv, words", [
    ((), "no dry friction"),
    (tuple(SET) + ("--k-i-range", "1", "0.1"), "--k-i-range"),
    (tuple(SET) + ("--k-i", "0.1", "--k-i-range", "0.1", "1"), "not both"),
    (tuple(SET) + ("--theta-d-deg", "170"), "--theta-d-deg"),
    (tuple(SET) + ("--step-deg", "0"), "--step-deg"),
    (tuple(SET) + ("--set", "controller.sample_time=0.01"), "continuous controller"),
    (tuple(SET) + ("--out", "hunt.txt"), "--out"),
])
def test_hunt_bad_input(capsys, tmp_path, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "hunt", *argv)
    assert code == 2 and out == "" and words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, words", [
    (("--no-hunting",), "need dry friction"),
    (tuple(SET) + ("--no-hunting", "--sample-time", "0.01"), "continuous controller"),
    (tuple(SET) + ("--max-hunting-deg", "0"), "--max-hunting-deg"),
    (tuple(SET) + ("--no-hunting", "--uncertain", "dynamics.viscous=0.4:0.6"), "--uncertain"),
])
def test_tune_no_hunting_bad_input(capsys, argv, words):
    code, out, err = run(capsys, "tune", *argv)
    assert code == 2 and out == "" and words in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("sets, words", [
    (["dynamics.coulomb=0.2", "dynamics.stiction=0.1"], "dynamics.stiction=0.1 N m is below"),
    (["dynamics.coulomb=-0.1"], "dynamics.coulomb=-0.1 N m is outside"),
    (["biceps.dry_friction=-1"], "biceps.dry_friction=-1 N is outside"),
    (["dynamics.coulomb=0.1", "dynamics.stiction=0.2", "dynamics.stribeck_speed=0"],
     "dynamics.stribeck_speed=0 rad/s must be positive"),
    (["dynamics.coulomb=0.1", "dynamics.stiction=0.2"], "dynamics.stribeck_speed is missing"),
    (["dynamics.stiction=0.2"], "needs dynamics.coulomb > 0"),
])
def test_bad_friction_levels(capsys, tmp_path, monkeypatch, sets, words):
    """Stiction below Coulomb, negative levels, a Stribeck speed <= 0: exit 2, named, and no
    output file."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "simulate", *[a for kv in sets for a in ("--set", kv)],
                         "--k-i", "0.1", "--out", "run.csv")
    assert code == 2 and out == "" and words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
