"""kitune certify, certify --region and tune --certify as a user runs them: JSON, text, bad
input (exit 2, the option named, no file written)."""

import json
import math
import sys

import pytest

from kitune.reports.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_certify_json_has_the_contract_keys(capsys, tmp_path):
    path = tmp_path / "cert.json"
    code, out, err = run(capsys, "certify", "--k-i", "2e-4", "--theta-range-deg", "40", "100",
                         "--gain-margin", "3", "--decay-rate-min", "1e-5", "--out", str(path),
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    assert {"certified", "requirements", "boxes", "seconds"} <= set(data)
    assert data["certified"] is True
    names = [r["name"] for r in data["requirements"]]
    assert names == ["gain_margin", "decay_rate", "phase_margin_deg"]   # PM 30 from [tuning]
    for r in data["requirements"]:
        assert {"name", "certified", "lower_bound", "at", "counterexample"} <= set(r)
        assert r["lower_bound"] >= r["level"] and r["counterexample"] is None
    assert json.loads(path.read_text())["requirements"] == data["requirements"]


def test_certify_text_names_a_counterexample(capsys):
    code, out, _ = run(capsys, "certify", "--k-i", "2e-4", "--theta-range-deg", "40", "100",
                       "--gain-margin", "1e6")
    assert code == 0
    assert "certified: NO" in out and "counterexample (gain margin)" in out
    assert "python-control" in out


def test_certify_defaults_to_the_tuned_gain_and_says_it_is_on_the_edge(capsys):
    code, out, _ = run(capsys, "certify", "--max-boxes", "400", "--time-limit", "5")
    assert code == 0
    assert "from kitune tune" in out and "on the edge (phase margin)" in out


@pytest.mark.parametrize("argv, needle", [
    (["--tolerance", "0"], "--tolerance"),
    (["--max-boxes", "3"], "--max-boxes"),
    (["--time-limit", "-1"], "--time-limit"),
    (["--theta-d-deg", "60"], "--theta-d-deg"),
    (["--region"], "--theta-d-deg"),
    (["--region", "--theta-d-deg", "170"], "--theta-d-deg"),
    (["--region", "--theta-d-deg", "60", "--q-weights", "1", "-1", "1"], "--q-weights"),
    (["--region", "--theta-d-deg", "60", "--inertia-max", "1"], "--inertia-max"),
    (["--out", "x.csv"], "--out"),
    (["--uncertain", "dynamics.viscos=1:2"], "dynamics.viscous"),
    (["--theta-range-deg", "10", "400"], "theta"),
])
def test_certify_bad_input(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "certify", "--k-i", "2e-4", *argv)
    assert code == 2 and out == ""
    assert needle in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_certify_without_flint_exits_2_naming_the_extra(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "flint", None)
    code, out, err = run(capsys, "certify", "--k-i", "2e-4")
    assert code == 2 and "kitune[certify]" in err


def test_region_json_and_figure(capsys, tmp_path):
    code, out, err = run(capsys, "certify", "--region", "--theta-d-deg", "80", "--k-i",
                         "3.2e-4", "--q-weights", "1", "1", "1", "--json")
    assert code == 0, err
    region = json.loads(out)["region"]
    assert {"level", "max_step_deg", "theta_d_deg", "k_i", "boxes", "seconds"} <= set(region)
    assert region["theta_d_deg"] == pytest.approx(80.0) and region["max_step_deg"] > 0
    path = tmp_path / "region.png"
    code, out, _ = run(capsys, "certify", "--region", "--theta-d-deg", "80", "--k-i", "3.2e-4",
                       "--q-weights", "1", "1", "1", "--out", str(path))
    assert code == 0 and path.stat().st_size > 10_000
    assert "largest step that provably converges" in out


def test_tune_certify_reports_how_far_below(capsys):
    code, out, err = run(capsys, "tune", "--theta-range-deg", "60", "100", "--certify",
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    cert = data["certified"]
    assert cert["certified"] is True and cert["k_i"] <= data["k_i"]
    assert cert["below_percent"] == pytest.approx(100 * (1 - cert["k_i"] / data["k_i"]))
    assert 0 <= cert["below_percent"] < 1 and math.isfinite(cert["steps"])
