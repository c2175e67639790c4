"""The command line: output contract, JSON, bad input (exit 2, one message, nothing on stdout)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import load_config, preset
from tests.reports.report_checks import assert_full_disk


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
    code, out, _ = run(capsys, "model", "--theta-deg", "45", "--json", "--set",
                       "dynamics.viscous=2")
    p = preset()
    from kitune.symbolic import apply_overrides
    p = apply_overrides(p, ["dynamics.viscous=2"])
    expected = model.evaluate("k_lim_gravity", np.deg2rad(45.0), p)
    assert json.loads(out)["points"][0]["k_lim_gravity"] == pytest.approx(expected, rel=1e-14)


def test_model_table_has_units(capsys):
    code, out, _ = run(capsys, "model", "--theta-deg", "20,60")
    assert code == 0
    assert "20 deg" in out and "N m/rad" in out and "1/(rad s)" in out


def test_range_json(capsys):
    code, out, _ = run(capsys, "range", "--u", "0.2,0.4", "--json")
    data = json.loads(out)
    assert data["limited_by"] == "biceps"
    assert data["theta_max_deg"] == pytest.approx(144.34, abs=0.01)
    assert [e["u"] for e in data["equilibria"]] == [0.2, 0.4]


@pytest.mark.parametrize("value", ["-2,0,2", "-2, 0, 2", "-2e0,0,2"])
def test_negative_numbers_after_an_option(capsys, value):
    """``--u -2,0,2`` (co-contraction's ΔP in bar) is a value, not an unknown option; the
    equilibria are the ones --u=-2,0,2 gives."""
    rig = ["--preset", "bonnaud2015-rig", "--set", "pressure.mode=co-contraction",
           "--set", "pressure.p0_bar=2"]
    code, out, err = run(capsys, "range", *rig, "--u", value, "--json")
    assert code == 0, err
    code, same, err = run(capsys, "range", *rig, "--u=-2,0,2", "--json")
    assert code == 0 and json.loads(out) == json.loads(same)
    assert [e["u"] for e in json.loads(out)["equilibria"]] == [-2.0, 0.0, 2.0]
    code, out, err = run(capsys, "margins", "--k-i", "-1e-3")
    assert code == 2 and "--k-i=-0.001 1/(rad s) must be positive" in err, err


def test_the_parser_is_built_once_and_a_run_leaves_it_as_it_was(capsys):
    """One parser per process; what a run's options set (``--set`` appends, a preset) does not
    carry over into the next run, which answers as a fresh process does."""
    from kitune.reports.cli import COMMANDS
    from kitune.reports.export import version
    from kitune.reports.parsing import build_parser
    assert build_parser(COMMANDS, version()) is build_parser(COMMANDS, version())
    code, plain, err = run(capsys, "show", "--json")
    assert code == 0, err
    code, changed, err = run(capsys, "show", "--preset", "bonnaud2015-rig", "--set",
                             "dynamics.viscous=0.5", "--json")
    assert code == 0 and json.loads(changed)["dynamics"]["viscous"] == 0.5
    code, again, err = run(capsys, "show", "--json")
    assert code == 0 and again == plain
    res = subprocess.run([sys.executable, "-m", "kitune", "show", "--json"],
                         capture_output=True, text=True, check=True)
    assert json.loads(res.stdout) == json.loads(plain)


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
    pytest.param(["model", "--set", "dynamics.viscous=nan"],
                 r"dynamics\.viscous=nan is not a finite", id="nan"),
    pytest.param(["model", "--set", "dynamics.viscos=1"], r"did you mean 'viscous'",
                 id="unknown-key"),
    pytest.param(["model", "--preset", "bonnaud2015-fig5"], r"did you mean 'bonnaud2015-fig6'",
                 id="preset-typo"),
    pytest.param(["model", "--theta-deg", "150"],
                 r"--theta-deg=150 deg is outside the reachable range \(0, 144\.341\] deg",
                 id="theta-outside"),
    pytest.param(["model", "--theta-deg", "20,,x"], r"not a comma-separated list", id="bad-list"),
    pytest.param(["model", "--u", "2"], r"u=2 is outside the activation range", id="bad-u"),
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
    code = ("import sys; from kitune.reports.cli import main; "
            "rc = main(['model', '--theta-deg', '20']);"
            "heavy = [m for m in ('control', 'matplotlib', 'scipy') if m in sys.modules];"
            "print(rc, heavy, file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stderr.strip() == "0 []"


def test_module_entry_point_runs():
    """``python -m kitune`` runs ``entry`` (as the console script does: test_layering.py):
    main's output and exit code (2 and one line for bad input), the objects frozen for the
    interpreter's exit only."""
    res = subprocess.run([sys.executable, "-m", "kitune", "range", "--json"], capture_output=True,
                         text=True)
    assert res.returncode == 0 and json.loads(res.stdout)["limited_by"] == "biceps"
    res = subprocess.run([sys.executable, "-m", "kitune", "tune", "--sample-time", "-0.01"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == "kitune tune: error: --sample-time=-0.01 s must be positive\n"
    code = ("import gc, sys; from kitune.reports.cli import entry; sys.argv[1:] = ['range'];"
            "before = gc.get_freeze_count(); rc = entry();"
            "print(rc, before, gc.get_freeze_count() > 1000, file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stderr.strip() == "0 0 True"


def test_help_exits_0(capsys):
    for cmd in ("presets", "show", "model", "range", "dimension"):
        assert main([cmd, "--help"]) == 0
        assert "--preset" in capsys.readouterr().out


def test_margins_json_matches_python_control(capsys):
    code, out, _ = run(capsys, "margins", "--k-i", "2", "--theta-deg", "30,90", "--json")
    data = json.loads(out)
    assert code == 0 and data["method"] == "python-control"
    p = data["points"][0]
    assert p["gain_margin"] == pytest.approx(p["k_lim"] / 2, rel=1e-9)
    assert p["delay_margin_s"] == pytest.approx(
        np.deg2rad(p["phase_margin_deg"]) / p["crossover_rad_s"], rel=1e-12)
    poles = [complex(*z) for z in p["poles"]]
    assert len(poles) == 3 and all(z.real < 0 for z in poles) and p["stable"]
    assert p["decay_rate"] == pytest.approx(-max(z.real for z in poles), rel=1e-12)


@pytest.mark.parametrize("suffix", [".png", ".pdf", ".svg", ".csv", ".json"])
def test_map_writes_every_format(capsys, tmp_path, suffix):
    path = tmp_path / f"m{suffix}"
    code, out, err = run(capsys, "map", "--kind", "theta-inertia", "--n-theta", "12", "--n-y", "6",
                         "--out", str(path), "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["file"] == str(path) and summary["grid"] == {"theta_deg": 12, "inertia": 6}
    assert path.stat().st_size > 200
    if suffix == ".csv":
        lines = path.read_text().splitlines()
        meta = [line for line in lines if line.startswith("# ")]
        table = lines[len(meta):]
        # the file says what made it: command, actuator, digest, requirements, method
        assert "# kitune: map --kind theta-inertia" in meta
        assert "# actuator: bonnaud2015-fig6" in meta and "# method: closed-form" in meta
        assert any(line.startswith("# digest: ") for line in meta)
        assert table[0].startswith("theta_deg [deg],inertia [kg m^2],k_lim_gravity [1/(rad s)]")
        assert len(table) == 1 + 12 * 6
        np.loadtxt(path, delimiter=",", comments="#", skiprows=len(meta) + 1)
    if suffix == ".json":
        data = json.loads(path.read_text())
        assert len(data["fields"]["k_max"]["values"]) == 12
        assert data["settings"]["actuator"]["name"] == "bonnaud2015-fig6"


def test_map_kinds_and_rootlocus(capsys, tmp_path):
    for kind in ("theta-k", "theta-payload"):
        code, out, err = run(capsys, "map", "--kind", kind, "--n-theta", "8", "--n-y", "5",
                             "--json")
        assert code == 0, err
        assert json.loads(out)["kind"] == kind
    code, out, err = run(capsys, "rootlocus", "--theta-deg", "40,120", "--k-i", "3", "--json",
                         "--out", str(tmp_path / "rl.csv"))
    items = json.loads(out)["angles"]
    assert code == 0 and all(i["k_cross"] == pytest.approx(i["k_lim"], rel=0.01) for i in items)
    assert (tmp_path / "rl.csv").stat().st_size > 1000


BAD_ANALYSIS = [
    pytest.param(["margins", "--k-i", "0"], r"--k-i=0 1/\(rad s\) must be positive", id="k-zero"),
    pytest.param(["margins", "--k-i", "-1"], r"must be positive", id="k-negative"),
    pytest.param(["margins", "--k-i", "1", "--theta-deg", "150"], r"reachable range", id="theta"),
    pytest.param(["margins", "--k-i", "1", "--inertia", "0.01"], r"inertia=0\.01 kg m\^2 is below",
                 id="inertia"),
    pytest.param(["map", "--kind", "theta-q"], r"invalid choice: 'theta-q'", id="kind"),
    pytest.param(["map", "--kind", "theta-k", "--theta-range-deg", "90", "30"],
                 r"empty or inverted", id="inverted"),
    pytest.param(["map", "--kind", "theta-k", "--theta-range-deg", "30", "30"],
                 r"empty or inverted", id="empty"),
    pytest.param(["map", "--kind", "theta-k", "--theta-range-deg", "30", "170"],
                 r"reachable range", id="outside"),
    pytest.param(["map", "--kind", "theta-k", "--n-theta", "5000", "--n-y", "5000"],
                 r"more than the limit of 1e7", id="too-large"),
    pytest.param(["map", "--kind", "theta-inertia", "--inertia-max", "0.02"],
                 r"below the link's own inertia", id="inertia-max"),
    # an explicit 0 is a value, not "use the default" (it once was silently replaced)
    pytest.param(["map", "--kind", "theta-inertia", "--inertia-max", "0"],
                 r"--inertia-max=0 kg m\^2 must be positive", id="inertia-max-zero"),
    pytest.param(["rootlocus", "--k-i", "nan"], r"--k-i=nan is not a finite number", id="k-nan"),
]


@pytest.mark.parametrize("argv, match", BAD_ANALYSIS)
def test_bad_analysis_input(capsys, tmp_path, argv, match):
    import re
    out_file = tmp_path / "never.png"
    code, out, err = run(capsys, *argv, "--out", str(out_file))
    assert code == 2 and out == "" and re.search(match, err), err
    assert not out_file.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("target, match", [
    ("missing-dir/m.png", r"does not exist"), ("m.txt", r"unknown file type '\.txt'"),
])
def test_bad_output_path(capsys, tmp_path, target, match):
    import re
    code, out, err = run(capsys, "map", "--kind", "theta-k", "--out", str(tmp_path / target))
    assert code == 2 and out == "" and re.search(match, err)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("target", ["/proc/kitune-map.png", "/sys/kitune-map.png"])
def test_unwritable_folder(capsys, target):
    code, out, err = run(capsys, "map", "--kind", "theta-k", "--out", target)
    assert code == 2 and out == "" and "is not writable" in err, err


def test_existing_output_survives_a_failure(capsys, tmp_path, monkeypatch):
    from kitune.reports import figures
    path = tmp_path / "map.png"
    precious = b"\x89PNG\r\n\x1a\n precious: a map kitune wrote, tEXt Software\x00kitune"
    path.write_bytes(precious)

    def broken(*a, **k):
        raise RuntimeError("drawing failed")
    monkeypatch.setattr(figures, "map_figure", broken)
    code, out, err = run(capsys, "map", "--kind", "theta-k", "--n-theta", "5", "--n-y", "5",
                         "--out", str(path))
    assert code == 1 and "internal error" in err
    assert path.read_bytes() == precious and [p.name for p in tmp_path.iterdir()] == ["map.png"]


def test_tune_json_contract(capsys):
    code, out, err = run(capsys, "tune", "--json", "--set", "pressure.p_max_bar=4")
    assert code == 0, err
    data = json.loads(out)
    for key in ("k_i", "objective", "requirements", "domain", "worst_theta_deg", "worst_inertia",
                "binding", "margins_at_worst", "verified", "settling_time_s_worst", "k_i_bar"):
        assert key in data, key
    assert set(data["margins_at_worst"]) == {"gain_margin", "phase_margin_deg", "delay_margin_s",
                                             "damping_min", "decay_rate", "units"}
    assert {"grid_points", "min_gain_margin", "min_phase_margin_deg", "min_damping",
            "min_decay_rate", "all_met"} <= set(data["verified"])
    assert data["k_i_bar"] == pytest.approx(4 * data["k_i"])
    assert data["verified"]["all_met"] and data["binding"] == "phase_margin"


def test_tune_payload_reports_worst_payload(capsys):
    code, out, err = run(capsys, "tune", "--json", "--payload-max", "0.4", "--theta-range-deg",
                         "30", "120")
    assert code == 0, err
    data = json.loads(out)
    assert data["domain"]["kind"] == "payload" and 0 <= data["worst_payload"] <= 0.4


def test_tune_human_output_starts_with_the_loop_then_the_gain(capsys):
    code, out, _ = run(capsys, "tune")
    first, second = out.splitlines()[:2]
    assert code == 0 and first == "loop: continuous (no sampling, delay or valve lag)"
    assert second.startswith("k_I = ") and "all requirements met" in out


@pytest.mark.parametrize("argv, match", [
    (["--theta-range-deg", "120", "30"], r"empty or inverted"),
    (["--theta-range-deg", "30", "170"], r"reachable range"),
    (["--inertia-max", "0.01"], r"below the link's own inertia"),
    (["--inertia-max", "0"], r"--inertia-max=0 kg m\^2 must be positive"),
    (["--gain-margin", "-1"], r"--gain-margin=-1 is outside"),
    (["--phase-margin-deg", "95"], r"--phase-margin-deg=95 deg is outside"),
    (["--objective", "quick"], r"invalid choice: 'quick'"),
    (["--set", "dynamics.mount_deg=90", "--set", "dynamics.mass=3", "--theta-range-deg", "20",
      "140"], r"no k_I > 0 is stable at theta = 20\.0 deg.*can be tuned"),
])
def test_tune_bad_input(capsys, argv, match):
    import re
    code, out, err = run(capsys, "tune", *argv)
    assert code == 2 and out == "" and re.search(match, err), err


def test_simulate_json_contract_and_default_gain(capsys):
    code, out, err = run(capsys, "simulate", "--json", "--duration", "5", "--output-rate", "10")
    assert code == 0, err
    data = json.loads(out)
    assert data["scenario"] == "step" and any("from kitune tune" in n for n in data["notes"])
    code2, out2, _ = run(capsys, "tune", "--json")
    assert data["k_i"] == pytest.approx(json.loads(out2)["k_i"], rel=1e-12)
    r = data["runs"][0]
    assert set(r) >= {"label", "t", "theta_deg", "theta_ref_deg", "u", "metrics"}
    assert len(r["t"]) == 51 and r["theta_deg"][0] == pytest.approx(5.0)


@pytest.mark.parametrize("suffix", [".png", ".csv", ".json"])
def test_simulate_writes_files(capsys, tmp_path, suffix):
    path = tmp_path / f"s{suffix}"
    code, out, err = run(capsys, "simulate", "--scenario", "steps", "--k-i", "0.3", "--set",
                         "dynamics.viscous=0.5", "--duration", "4", "--output-rate", "50",
                         "--out", str(path))
    assert code == 0, err
    assert path.stat().st_size > 500 and "overshoot [%]" in out


@pytest.mark.parametrize("argv, match", [
    (["--k-i", "0"], r"--k-i=0 1/\(rad s\) must be positive"),
    (["--k-i", "1", "--duration", "-1"], r"--duration=-1 s must be positive"),
    (["--k-i", "1", "--target-deg", "170"],
     r"--target-deg=170 deg is outside the reachable range"),
    (["--k-i", "1", "--duration", "100000", "--output-rate", "1000"], r"more than the limit"),
    (["--k-i", "1", "--duration", "1", "--sample-time", "2"], r"longer than the run"),
    (["--k-i", "1", "--duration", "1e7", "--sample-time", "0.01"],
     r"1e\+09 controller samples \(about 59\.6 GiB of states\).*shorten --duration or "
     r"lengthen --sample-time"),
    (["--k-i", "1", "--scenario", "sine", "--low-deg", "80", "--high-deg", "40"], r"below"),
])
def test_simulate_bad_input(capsys, tmp_path, argv, match):
    import re
    path = tmp_path / "never.png"
    code, out, err = run(capsys, "simulate", *argv, "--out", str(path))
    assert code == 2 and out == "" and re.search(match, err), err
    assert not path.exists()


@pytest.mark.parametrize("argv, producer", [
    (["model", "--theta-deg", "30,90"], "point_values"),
    (["range"], "reachable_range"),
    (["margins", "--k-i", "1e-3", "--theta-deg", "30,90"], "margin_sweep"),
    (["rootlocus", "--theta-deg", "30", "--k-i", "1"], "root_locus_sweep"),
    (["simulate", "--k-i", "1e-3", "--duration", "2", "--output-rate", "10"], "run_scenario"),
])
def test_json_names_its_actuator_and_inputs(capsys, argv, producer):
    """The JSON of a command comes from its result's to_dict: it names the actuator (name and
    parameter digest) and the units, whatever the command."""
    code, out, err = run(capsys, *argv, "--json", "--set", "dynamics.viscous=50")
    assert code == 0, err
    data = json.loads(out)
    params = load_config_like("dynamics.viscous=50")
    assert data["actuator"] == {"name": "bonnaud2015-fig6", "digest": params.digest}, producer
    assert data["actuator"]["digest"] != preset().digest  # the override changes the digest
    assert ("units" in data or "units" in data.get("points", [{}])[0]
            or producer == "reachable_range")


def load_config_like(override):
    from kitune.symbolic import apply_overrides
    return apply_overrides(preset(), [override])


def test_a_full_disk_is_a_clear_message_and_touches_nothing(capsys, tmp_path, monkeypatch):
    """ENOSPC while writing: exit 2 naming the file, the old file unchanged, no temporary (the
    report's case is tests/reports/test_pdf.py's, on the study it shares)."""
    target = tmp_path / "m.csv"
    assert_full_disk(capsys, monkeypatch, ["margins", "--k-i", "1e-3", "--theta-deg", "30",
                                           "--out", str(target)],
                     target, b"# kitune: margins\nan older result")


def _foreign(path):
    """A file of the suffix's format that another program wrote."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    suffix = path.suffix
    if suffix in (".png", ".pdf", ".svg"):
        fig = plt.figure()
        fig.savefig(path)
        plt.close(fig)
    elif suffix == ".mat":
        from scipy.io import savemat
        savemat(path, {"x": np.ones(2)})
    else:
        path.write_text({".csv": "t,theta\n0,1\n", ".json": '{"k_i": 1}\n',
                         ".toml": 'name = "mine"\n'}[suffix])


@pytest.mark.parametrize("suffix", [".png", ".pdf", ".svg", ".csv", ".json", ".mat"])
def test_one_rule_for_every_output(capsys, tmp_path, suffix):
    """A result file replaces an existing one only when kitune wrote it: a second run over its
    own file succeeds; a file another program wrote, of the same format, is refused before any
    work, named, and left as it was."""
    argv = (["loop", "--k-i", "1e-3", "--theta-deg", "40", "--export"] if suffix == ".mat" else
            ["margins", "--k-i", "1e-3", "--theta-deg", "40", "--out"])
    ours = tmp_path / f"ours{suffix}"
    for _ in range(2):
        code, _, err = run(capsys, *argv, str(ours))
        assert code == 0, err
    theirs = tmp_path / f"theirs{suffix}"
    _foreign(theirs)
    before = theirs.read_bytes()
    code, out, err = run(capsys, *argv, str(theirs))
    assert code == 2 and out == "", err
    assert f"{theirs}: the file exists and kitune did not write it" in err
    assert theirs.read_bytes() == before


def test_a_config_is_never_written_over(capsys, tmp_path):
    """--save writes a config only to a new file, even over a config kitune wrote (it may hold
    the user's edits)."""
    from kitune.symbolic import to_toml
    path = tmp_path / "fitted.toml"
    path.write_text(to_toml(preset()))
    log = tmp_path / "log.csv"
    log.write_text("t,theta_deg,u\n0,60,0.5\n0.1,60.1,0.5\n")
    before = path.read_bytes()
    code, out, err = run(capsys, "fit", str(log), "--free", "dynamics.viscous", "--save",
                         str(path))
    assert code == 2 and "kitune never writes over a config" in err and out == ""
    assert path.read_bytes() == before
