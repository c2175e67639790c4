"""kitune certify, certify --region and tune's proof as a user runs them: JSON, text, bad
input (exit 2, the option named, no file written)."""

import json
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
    """The text's counterexample line is the JSON's point and value (a ratio: no unit)."""
    argv = ("certify", "--k-i", "2e-4", "--theta-range-deg", "40", "100", "--gain-margin", "1e6")
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert "certified: NO" in out
    code, js, _ = run(capsys, *argv, "--json")
    c = json.loads(js)["requirements"][0]["counterexample"]
    line = next(x for x in out.splitlines() if x.startswith("counterexample (gain margin)"))
    assert line.startswith(f"counterexample (gain margin): at theta_deg = {c['theta_deg']:g}, "
                           f"inertia = {c['inertia']:g} the margin is {c['value']:.6g} "
                           f"(python-control: {c['python_control']:.6g}), below 1e+06 by more "
                           f"than its evaluation's error bound"), line


def test_certify_defaults_to_the_recommended_gain_and_proves_it(capsys):
    code, out, err = run(capsys, "certify", "--json")
    assert code == 0, err
    data = json.loads(out)
    code, out, err = run(capsys, "tune", "--json")
    tuned = json.loads(out)
    # the gain tune recommends, its proof the answer: certified, each requirement stopped once
    # proven (not refined)
    assert data["k_i"] == tuned["k_i"] == tuned["proof"]["k_i"] and tuned["proven"] is True
    assert data["certified"] is True and data["refined"] is False
    assert all(r["status"] == "certified" for r in data["requirements"])
    assert any("from kitune tune" in n for n in data["notes"])


def test_certify_refines_only_when_asked(capsys):
    argv = ["certify", "--k-i", "2e-4", "--theta-range-deg", "40", "100", "--json"]
    code, out, _ = run(capsys, *argv)
    quick = json.loads(out)
    code, out, _ = run(capsys, *argv, "--tolerance", "0.001")
    tight = json.loads(out)
    assert quick["refined"] is False and tight["refined"] is True
    for q, t in zip(quick["requirements"], tight["requirements"]):
        assert q["status"] == t["status"] == "certified"
        assert t["gap"] <= 1e-3 and t["boxes"] >= q["boxes"]
        assert q["lower_bound"] >= q["level"] and t["lower_bound"] >= q["level"]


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


def test_tune_proves_its_gain_by_default(capsys):
    code, out, err = run(capsys, "tune", "--theta-range-deg", "60", "100", "--json")
    assert code == 0, err
    data = json.loads(out)
    proof = data["proof"]
    assert data["proven"] is True and proof["certified"] is True
    assert data["k_i"] == proof["k_i"] == pytest.approx(
        data["k_i_sampled_optimum"] * (1 - proof["step_percent"] / 100), rel=1e-12)
    assert proof["step_percent"] <= 0.1 and proof["certificates"] == 1
    assert {r["name"] for r in proof["requirements"]} == {"gain_margin", "phase_margin_deg"}
    for r in proof["requirements"]:
        assert r["status"] == "certified" and r["lower_bound"] >= r["level"]
    code, out, _ = run(capsys, "tune", "--theta-range-deg", "60", "100")
    assert "(proven, bonnaud2015-fig6" in out.splitlines()[1]
    assert "proven: gain margin >= 2, phase margin >= 30 deg everywhere" in out


def test_tune_without_the_proof_says_so(capsys, monkeypatch):
    code, out, err = run(capsys, "tune", "--theta-range-deg", "60", "100", "--no-certify",
                         "--json")
    data = json.loads(out)
    assert code == 0 and data["proven"] is False and "not asked for" in data["proof"]["note"]
    code, out, err = run(capsys, "tune", "--theta-range-deg", "60", "100", "--json")
    assert data["k_i"] == json.loads(out)["k_i_sampled_optimum"]    # the sampled optimum
    monkeypatch.setitem(sys.modules, "flint", None)     # python-flint missing
    code, out, err = run(capsys, "tune", "--theta-range-deg", "60", "100")
    assert code == 0 and "verified on samples, not proven" in out and "kitune[certify]" in out
    code, out, err = run(capsys, "tune", "--certify")   # required: an error, exit 2
    assert code == 2 and "kitune[certify]" in err and out == ""


def test_tune_with_a_sampled_controller_says_what_is_proven(capsys):
    code, out, err = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--sample-time", "0.01",
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["proof"]["k_i"] == data["k_i"] == data["sampled"]["k_i"]
    assert data["proven"] is data["proof"]["certified"] is True
    assert "sampled loop's GM and PM are verified on its grid, not proven" in \
        data["proof"]["covers"]


def test_commands_without_a_gain_run_the_one_tune_recommends(capsys):
    """simulate and loop without --k-i take the gain tune recommends and proves (0.1 % below
    its sampled optimum), without proving it again."""
    code, out, _ = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--json")
    tuned = json.loads(out)
    assert code == 0 and tuned["proof"]["how"] == "step"
    for argv in (["simulate", "--duration", "2"], ["loop", "--theta-deg", "60"]):
        code, out, err = run(capsys, *argv, "--preset", "bonnaud2015-rig", "--json")
        assert code == 0, err
        data = json.loads(out)
        assert data["k_i"] == tuned["k_i"]
        assert any("from kitune tune" in n for n in data["notes"])
