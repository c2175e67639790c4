"""The command line: output contract, JSON, bad input (exit 2, one message, nothing on stdout)."""

import json
import subprocess
import sys

import pytest

from reports.cli import main
from symbolic import load_config, preset


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_presets_json(capsys):
    code, out, _ = run(capsys, "presets", "--json")
    names = [p["name"] for p in json.loads(out)["presets"]]
    assert code == 0 and "bonnaud2015-fig6" in names


def test_model_json_has_the_contract_keys(capsys):
    code, out, err = run(capsys, "model", "--theta-deg", "20,60,100", "--json")
    assert code == 0 and err == ""
    points = json.loads(out)["points"]
    assert [p["theta_deg"] for p in points] == [20.0, 60.0, 100.0]
    keys = {"theta_deg", "length_ab", "shortening", "moment_arm", "eps_biceps", "eps_triceps",
            "f", "g", "df", "dg", "torque", "stiffness", "u_eq", "u_eq_gravity", "tau_gravity",
            "stiffness_eff", "k_lim", "k_lim_gravity"}
    assert keys <= set(points[0])


def test_model_values_match_the_api(capsys, model):
    import numpy as np
    code, out, _ = run(capsys, "model", "--theta-deg", "45", "--json", "--set", "dynamics.viscous=2")
    p = preset()
    from symbolic import apply_overrides
    p = apply_overrides(p, ["dynamics.viscous=2"])
    expected = model.evaluate("k_lim_gravity", np.deg2rad(45.0), p)[0]
    assert json.loads(out)["points"][0]["k_lim_gravity"] == pytest.approx(expected, rel=1e-14)


def test_model_table_has_units(capsys):
    code, out, _ = run(capsys, "model", "--theta-deg", "20,60")
    assert code == 0
    assert "20 deg" in out and "N m/rad" in out and "1/(rad s)" in out


def test_range_json(capsys):
    code, out, _ = run(capsys, "range", "--u", "0.2,0.4", "--json")
    data = json.loads(out)
    assert data["limited_by"] == "biceps" and data["theta_max_deg"] == pytest.approx(144.34, abs=0.01)
    assert [e["u"] for e in data["equilibria"]] == [0.2, 0.4]


def test_dimension_json(capsys):
    code, out, _ = run(capsys, "dimension", "--eps-max", "0.25", "--theta-max-deg", "145",
                       "--l0a", "0.8,1.0", "--json")
    rows = json.loads(out)["rows"]
    assert code == 0 and rows[1]["ba"] == pytest.approx(0.1394, abs=1e-4)


def test_show_round_trips_through_config(capsys, tmp_path):
    code, out, _ = run(capsys, "show", "--preset", "bonnaud2015-rig", "--set", "geometry.b=0.065")
    path = tmp_path / "shown.toml"
    path.write_text(out)
    code2, out2, _ = run(capsys, "show", "--config", str(path))
    assert code == code2 == 0 and out2 == out
    loaded = load_config(path)
    assert loaded.geometry.b == 0.065 and loaded.triceps.l0 == 0.33


BAD = [
    pytest.param(["model", "--set", "geometry.b=-0.07"], r"geometry\.b=-0\.07 m must be positive",
                 id="negative-length"),
    pytest.param(["model", "--set", "biceps.eps_max=1"], r"biceps\.eps_max=1 is outside .*\(0, 1\)",
                 id="eps-max"),
    pytest.param(["model", "--set", "dynamics.viscous=nan"], r"dynamics\.viscous=nan is not a finite",
                 id="nan"),
    pytest.param(["model", "--set", "dynamics.viscos=1"], r"did you mean 'viscous'", id="unknown-key"),
    pytest.param(["model", "--preset", "bonnaud2015-fig5"], r"did you mean 'bonnaud2015-fig6'",
                 id="preset-typo"),
    pytest.param(["model", "--theta-deg", "150"],
                 r"--theta-deg=150 deg is outside the reachable range \(0, 144\.341\] deg",
                 id="theta-outside"),
    pytest.param(["model", "--theta-deg", "20,,x"], r"not a comma-separated list", id="bad-list"),
    pytest.param(["model", "--u", "2"], r"--u=2 is outside the activation range", id="bad-u"),
    pytest.param(["range", "--u", "0.5,1.5"], r"u\[1\]=1\.5 is outside", id="range-u"),
    pytest.param(["dimension", "--l0a", "1.5"], r"l0a=1\.5 exceeds 1 \+ b/a", id="dimension"),
    pytest.param(["model", "--config", "/nonexistent/x.toml"], r"cannot read the file",
                 id="missing-config"),
    pytest.param(["model", "--preset", "bonnaud2015-fig6", "--config", "x.toml"], r"not both",
                 id="both"),
]


@pytest.mark.parametrize("argv, match", BAD)
def test_bad_input_exits_2_with_one_message(capsys, argv, match):
    import re
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert re.search(match, err), err
    assert len(err.strip().splitlines()) <= 2 and "Traceback" not in err


def test_bad_config_file_exits_2(capsys, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('preset = "bonnaud2015-fig6"\n[geometry]\nbb = 1\n')
    code, out, err = run(capsys, "model", "--config", str(path))
    assert code == 2 and out == "" and "unknown key geometry.bb; did you mean 'b'" in err


def test_console_script_entry_and_model_import_weight():
    # `kitune model` must not import python-control or matplotlib
    code = ("import sys; from reports.cli import main; rc = main(['model', '--theta-deg', '20']);"
            "heavy = [m for m in ('control', 'matplotlib', 'scipy') if m in sys.modules];"
            "print(rc, heavy, file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stderr.strip() == "0 []"


def test_module_entry_point_runs():
    res = subprocess.run([sys.executable, "-m", "reports", "range", "--json"], capture_output=True,
                         text=True)
    assert res.returncode == 0 and json.loads(res.stdout)["limited_by"] == "biceps"


def test_help_exits_0(capsys):
    for cmd in ("presets", "show", "model", "range", "dimension"):
        assert main([cmd, "--help"]) == 0
        assert "--preset" in capsys.readouterr().out
