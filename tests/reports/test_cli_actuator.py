"""Every command on an actuator that is not a preset: defaults that fit it, outputs that tell
the whole truth, options never silently ignored."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, build_actuator_model, preset
from kitune.symbolic.statics import reachable_range, tunable_range

SHORT = ["--set", "geometry.a=0.4", "--set", "biceps.l0=0.4"]      # reach 120 deg
HEAVY = ["--set", "dynamics.mount_deg=90", "--set", "dynamics.mass=3"]  # held from 74 deg


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_issue_example_tunes_with_a_note(capsys):
    code, out, err = run(capsys, "tune", *SHORT)
    assert code == 0, err
    assert "note: tuning.theta_max_deg=140 deg (from the preset) is outside" in out
    params = apply_overrides(preset(), ["geometry.a=0.4", "biceps.l0=0.4"])
    hi = math.floor(tunable_range(params).theta_hi_deg * 10) / 10
    assert f"safe for theta in [20, {hi:.4g}] deg" in out


def test_a_value_the_user_wrote_is_not_moved(capsys):
    code, out, err = run(capsys, "tune", *SHORT, "--set", "tuning.theta_max_deg=130")
    assert code == 2 and out == ""
    assert "tuning.theta_max_deg=130 deg is outside the reachable range (0, 120] deg" in err


@pytest.mark.parametrize("command", [["model"], ["margins", "--k-i", "1e-3"], ["rootlocus"]])
def test_default_angles_fit_the_actuator(capsys, command):
    code, out, err = run(capsys, *command, *SHORT, "--json")
    assert code == 0, err
    data = json.loads(out)
    angles = [p["theta_deg"] for p in data.get("points", data.get("angles"))]
    assert angles == [20.0, 40.0, 60.0, 80.0, 100.0, 120.0][:len(angles)] and angles[-1] <= 120


def test_margins_and_rootlocus_default_to_where_a_gain_can_be_tuned(capsys):
    code, out, err = run(capsys, "margins", "--k-i", "1e-3", *HEAVY, "--json")
    assert code == 0, err
    angles = [p["theta_deg"] for p in json.loads(out)["points"]]
    assert angles == [80.0, 100.0, 120.0, 140.0]


def test_a_bad_value_is_named_not_the_defaults(capsys):
    code, _, err = run(capsys, "model", "--u", "1.5", *SHORT)
    assert code == 2 and err.startswith("kitune model: error: --u=1.5 is outside")


def test_disk_margin_in_table_and_csv_and_refused_in_closed_form(capsys, tmp_path):
    path = tmp_path / "m.csv"
    code, out, _ = run(capsys, "margins", "--k-i", "1e-3", "--theta-deg", "30,60", "--disk",
                       "--out", str(path))
    assert code == 0 and "disk margin [-]" in out
    lines = path.read_text().splitlines()
    meta = sum(line.startswith("#") for line in lines)
    assert lines[meta].endswith("disk_margin [-]")
    rows = np.loadtxt(path, delimiter=",", skiprows=meta + 1)
    assert np.all((rows[:, -1] > 0) & np.isfinite(rows[:, -1]))
    code, out, err = run(capsys, "margins", "--k-i", "1e-3", "--disk", "--method", "closed-form")
    assert code == 2 and ("python-control alone computes the disk-based margins: give --method "
                          "python-control with --disk") in err


@pytest.mark.parametrize("method", ["python-control", "closed-form"])
def test_no_phase_crossover_is_an_infinite_margin_with_a_note(capsys, method):
    code, out, err = run(capsys, "margins", "--k-i", "1e-3", "--theta-deg", "20,100", *HEAVY,
                         "--method", method, "--json")
    assert code == 0, err
    data = json.loads(out)
    low, high = data["points"]
    assert low["gain_margin"] is None and low["unstable_for_all"] and not low["stable"]
    assert high["gain_margin"] > 1 and high["stable"]
    assert any("never crosses -180 deg" in n for n in data["notes"])
    code, out, _ = run(capsys, "margins", "--k-i", "1e3", "--theta-deg", "100")
    row = [line for line in out.splitlines() if line.strip().startswith("100 ")][0]
    assert code == 0 and row.split()[-1] == "unstable" and "below 1" in out


def test_json_has_no_inf_or_nan(capsys):
    code, out, err = run(capsys, "tune", "--gain-margin", "1", "--phase-margin-deg", "0",
                         "--json")
    assert code == 0, err
    json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))


def test_inertia_and_payload_ranges_together_are_refused(capsys):
    code, out, err = run(capsys, "tune", "--inertia-max", "0.3", "--payload-max", "0.4")
    assert code == 2 and "not both" in err


@pytest.mark.parametrize("argv, match", [
    (["map", "--kind", "theta-inertia", "--k-i", "1"], "--k-i is not used by --kind theta-inertia"),
    (["map", "--kind", "theta-k", "--payload-max", "1"], "--payload-max is not used"),
    (["simulate", "--low-deg", "30"], "--low-deg is not used by --scenario step"),
    (["simulate", "--scenario", "sine", "--payloads", "0.2"], "--payloads is not used"),
    (["simulate", "--scenario", "sine", "--target-deg", "30"], "--target-deg is for the step"),
    (["simulate", "--target-deg", "30,40"], "--target-deg takes one angle"),
])
def test_options_are_never_silently_ignored(capsys, argv, match):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and match in err, err


def test_range_gives_the_equilibria_with_gravity(capsys):
    code, out, err = run(capsys, "range", *HEAVY, "--u", "0.6,1", "--json")
    assert code == 0, err
    data = json.loads(out)
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    model = build_actuator_model()
    theta_max = reachable_range(params).theta_max
    for item in data["equilibria_gravity"]:
        def net(th, u=item["u"]):
            v = model.evaluate(["torque", "tau_gravity"], th, params, u=u)
            return float(v["torque"] + v["tau_gravity"])
        if item["where"] == "interior":  # the root where net torque falls through zero
            grid = np.linspace(theta_max / 500, theta_max, 500)
            vals = np.array([net(t) for t in grid])
            j = np.flatnonzero((vals[:-1] > 0) & (vals[1:] <= 0))[0]
            root = brentq(net, grid[j], grid[j + 1], xtol=1e-14)
            assert item["theta_eq_deg"] == pytest.approx(math.degrees(root), abs=1e-9)
    assert data["equilibria"] != data["equilibria_gravity"]


def test_dimension_defaults_to_the_reach(capsys):
    code, out, err = run(capsys, "dimension", *SHORT, "--json")
    assert code == 0, err
    assert json.loads(out)["theta_max_deg"] == pytest.approx(120.0, abs=1e-6)


def test_presets_wrap_to_the_terminal(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "70")
    code, out, _ = run(capsys, "presets")
    assert code == 0 and max(len(line) for line in out.splitlines()) <= 69


def test_show_and_its_json_agree_on_the_sections(capsys):
    _, text, _ = run(capsys, "show")
    _, out, _ = run(capsys, "show", "--json")
    sections = [line.strip("[]") for line in text.splitlines() if line.startswith("[")]
    assert sections == [k for k in json.loads(out) if k != "name"]


def test_the_tunable_hint_is_the_true_edge(capsys):
    code, _, err = run(capsys, "tune", *HEAVY, "--theta-range-deg", "20", "140")
    assert code == 2
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    edge = tunable_range(params).theta_lo_deg   # an independent bisection of the same edge
    assert f"the range theta >= {math.ceil(edge * 10) / 10:.1f} deg can be tuned" in err


def test_the_payload_hint_is_within_one_percent(capsys):
    code, _, err = run(capsys, "tune", "--payload-max", "3", "--set", "dynamics.mount_deg=90",
                       "--theta-range-deg", "100", "140")
    assert code == 2
    said = float(err.split("payloads up to ")[1].split(" kg")[0])
    params = apply_overrides(preset(), ["dynamics.mount_deg=90"])
    model = build_actuator_model()
    theta = np.deg2rad(np.linspace(100, 140, 801))

    def ok(m):
        v = model.evaluate(["unstable_for_all", "u_eq_gravity"], theta, params,
                           vary={"payload_mass": np.full(theta.size, m)})
        return bool(np.all(~v["unstable_for_all"] & (v["u_eq_gravity"] >= 0)
                           & (v["u_eq_gravity"] <= 1)))
    masses = np.linspace(0, 3, 3001)  # 1 g steps: a brute-force scan, not a bisection
    largest = masses[np.flatnonzero([ok(m) for m in masses])[-1]]
    assert said == pytest.approx(largest, rel=1e-2)


def test_tune_reports_the_slowest_settling_time(capsys):
    code, out, err = run(capsys, "tune", "--json")
    data = json.loads(out)
    assert data["settling_time_s_slowest"] == pytest.approx(
        4 / data["verified"]["min_decay_rate"], rel=1e-12)
    assert data["settling_time_s_slowest"] >= data["settling_time_s_worst"]
    _, text, _ = run(capsys, "tune")
    assert "settling time, slowest point" in text and "settling time there" in text


@pytest.mark.parametrize("extra", [[], ["--set", "dynamics.viscous=0.5"]], ids=["paper", "light"])
def test_max_decay_worst_case_is_the_binding_point(capsys, extra):
    code, out, err = run(capsys, "tune", "--objective", "max-decay", "--json", *extra)
    assert code == 0, err
    data = json.loads(out)
    m = data["margins_at_worst"]
    if data["binding"] == "phase_margin":
        assert m["phase_margin_deg"] == pytest.approx(30.0, abs=1e-3)
    elif data["binding"] == "gain_margin":
        assert m["gain_margin"] == pytest.approx(2.0, rel=1e-3)
    else:
        assert data["binding"] == "none"
        assert m["decay_rate"] == pytest.approx(data["verified"]["min_decay_rate"], rel=1e-3)


def test_simulation_starts_where_the_joint_can_be_held(capsys):
    code, out, err = run(capsys, "simulate", "--k-i", "1e-3", *HEAVY, "--target-deg", "100",
                         "--duration", "5", "--output-rate", "10", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["runs"][0]["theta0_deg"] == pytest.approx(74.0)
    assert "the lowest angle from 5 deg where the joint can be held" in data["notes"][0]


def test_step_targets_are_filtered_to_the_tunable_range(capsys):
    code, out, err = run(capsys, "simulate", "--k-i", "1e-3", "--scenario", "steps", *HEAVY,
                         "--duration", "5", "--output-rate", "10", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert [r["label"] for r in data["runs"]] == ["step to 80 deg", "step to 100 deg"]
    assert any("20, 40, 60 deg lie outside" in n for n in data["notes"])


@pytest.mark.parametrize("argv, match", [
    (["model", "--set", "geometry.a=1e308"], r"geometry\.a=1e\+308 m is outside the range"),
    (["model", "--set", "geometry.a=1e200"], r"geometry\.a=1e\+200 m is outside the range"),
    (["margins", "--k-i", "1e300"], r"--k-i=1e\+300 1/\(rad s\) is outside the range"),
    (["tune", "--set", "dynamics.viscous=1e300"], r"dynamics\.viscous=1e\+300 N m s/rad is"),
    (["margins", "--k-i", "1", "--set", "dynamics.inertia=1e-300"], r"dynamics\.inertia=1e-300"),
    (["margins", "--k-i", "1e100"], r"--k-i=1e\+100"),
    (["margins", "--k-i", "1", "--set", "dynamics.viscous=1e-300"], r"dynamics\.viscous=1e-300"),
])
def test_what_once_was_an_internal_error_is_a_message(capsys, argv, match):
    """The inputs the issue lists: exit 2, one line naming the parameter and its range."""
    import re
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert re.search(match, err) and ("[" in err or "(" in err), err


def test_saved_json_names_gain_actuator_method_and_units(capsys, tmp_path):
    path = tmp_path / "m.json"
    code, _, err = run(capsys, "margins", "--k-i", "2e-3", "--theta-deg", "40", "--out",
                       str(path), "--set", "dynamics.viscous=80")
    assert code == 0, err
    data = json.loads(path.read_text())
    assert data["k_i"] == 2e-3 and data["method"] == "python-control"
    assert data["actuator"]["name"] == "bonnaud2015-fig6" and len(data["actuator"]["digest"]) == 12
    assert data["units"]["phase_margin_deg"] == "deg"


def test_a_page_that_cannot_be_made_says_why(capsys, tmp_path):
    """Tip loads the muscles cannot hold: the payload runs cannot start, and the report says
    so at the foot of the page before (not on an empty page of its own) and on stderr."""
    from pypdf import PdfReader
    path = tmp_path / "r.pdf"
    code, out, err = run(capsys, "report", "-o", str(path), "--set", "payload.mass_max=50",
                         "--set", "dynamics.mount_deg=90")
    assert code == 0, err
    pages = [p.extract_text() for p in PdfReader(str(path)).pages]
    notes = [t for t in pages if "Not in this report: Simulated payloads. This page could not "
             "be made" in t.replace("\n", " ")]
    assert len(notes) == 1 and not notes[0].startswith("Simulated payloads")
    assert all(len(t.split()) > 30 for t in pages)  # no page with a title and a sentence only
    assert "page 'Simulated payloads'" in err


def test_a_run_that_leaves_the_range_or_runs_too_long_is_flagged(capsys):
    code, out, err = run(capsys, "simulate", "--k-i", "1e-3", "--duration", "20000",
                         "--output-rate", "0.1", "--set", "dynamics.viscous=0.5", "--json")
    assert code == 0, err
    assert any("over 100 times the slowest linear time constant" in w
               for w in json.loads(out)["warnings"])
    code, out, err = run(capsys, "simulate", "--k-i", "3", "--no-saturation", "--theta0-deg",
                         "30", "--target-deg", "140", "--duration", "30", "--set",
                         "dynamics.viscous=0.2", "--json")
    assert code == 0, err
    data = json.loads(out)
    if data["runs"][0]["metrics"]["left_range_at_s"] is not None:
        assert any("left the reachable range" in w for w in data["warnings"])


def test_gains_in_bar_per_radian_second(capsys, tmp_path):
    """--k-i-bar is the number a pressure controller takes: k_I = k_I,bar / P_max, and every
    output gives both."""
    bar = ["--set", "pressure.p_max_bar=4"]
    code, out, err = run(capsys, "margins", "--k-i-bar", "0.004", "--theta-deg", "30,60", *bar,
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["k_i"] == pytest.approx(0.001) and data["k_i_bar"] == pytest.approx(0.004)
    assert data["k_i_unit"] == "1/(rad s)"
    _, same, _ = run(capsys, "margins", "--k-i", "0.001", "--theta-deg", "30,60", *bar, "--json")
    assert json.loads(same)["points"] == data["points"]
    code, text, _ = run(capsys, "simulate", "--k-i-bar", "0.005", *bar, "--duration", "2",
                        "--output-rate", "10")
    assert code == 0 and "k_I = 0.00125 1/(rad s) = 0.005 bar/(rad s)" in text
    code, out, err = run(capsys, "rootlocus", "--k-i-bar", "0.004", "--theta-deg", "40", *bar,
                         "--json")
    assert code == 0 and json.loads(out)["k_i_bar"] == pytest.approx(0.004)
    code, out, err = run(capsys, "margins", "--k-i-bar", "0.004")
    assert code == 2 and "--k-i-bar needs a pressure scale" in err
    code, out, err = run(capsys, "margins", "--k-i", "1", "--k-i-bar", "2", *bar)
    assert code == 2 and "not allowed with argument" in err


def test_a_cocontraction_drive_from_the_command_line(capsys, tmp_path):
    """A config in co-contraction: the control is ΔP in bar, so the gain is in bar/(rad s)
    (k_i_bar = k_i), the simulation keeps ΔP inside ±min(P0, P_max - P0), and the tuned gain
    equals the antagonistic rig's in bar/(rad s) at P0 = P_max/2 (the same pressures)."""
    cfg = tmp_path / "co.toml"
    cfg.write_text('preset = "bonnaud2015-rig"\n[pressure]\nmode = "co-contraction"\n'
                   'p0_bar = 2.0\n')
    code, out, err = run(capsys, "tune", "--config", str(cfg), "--json")
    assert code == 0, err
    co = json.loads(out)
    assert co["k_i_unit"] == "bar/(rad s)" and co["k_i_bar"] == co["k_i"]
    code, out, err = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--json")
    assert json.loads(out)["k_i_bar"] == pytest.approx(co["k_i"], rel=1e-6)
    code, out, err = run(capsys, "margins", "--config", str(cfg), "--k-i-bar", "0.3",
                         "--theta-deg", "40", "--json")
    assert code == 0 and json.loads(out)["k_i"] == pytest.approx(0.3)
    assert json.loads(out)["units"]["k_i"] == "bar/(rad s)"
    # at P0 = 0.5 bar, 110 deg needs more than ΔP = +0.5 bar: the control saturates there
    code, out, err = run(capsys, "simulate", "--config", str(cfg), "--set",
                         "pressure.p0_bar=0.5", "--k-i", "0.5", "--scenario", "step",
                         "--target-deg", "110", "--theta0-deg", "5", "--duration", "30",
                         "--output-rate", "50", "--json")
    assert code == 0, err
    data = json.loads(out)
    u = np.array(data["runs"][0]["u"])
    assert u.max() == pytest.approx(0.5, abs=1e-12) and u.min() >= -0.5 - 1e-12
    assert data["units"]["u"] == "bar"
    assert any("110 deg cannot be held: it needs ΔP = " in w for w in data["warnings"])
    co_rig = apply_overrides(preset("bonnaud2015-rig"), {"pressure.mode": "co-contraction",
                                                         "pressure.p0_bar": 0.5})
    u_eq = build_actuator_model().evaluate("u_eq_gravity", math.radians(110), co_rig)
    assert u_eq > 0.5 and data["runs"][0]["theta_deg"][-1] < 110 - 1
    cfg.write_text('preset = "bonnaud2015-rig"\n[pressure]\nmode = "co-contraction"\n'
                   'p0_bar = 5.0\n')
    code, out, err = run(capsys, "tune", "--config", str(cfg))
    assert code == 2 and out == ""
    assert "pressure.p0_bar=5 bar is outside the range between 0 and pressure.p_max_bar" in err


def test_the_paper_command(capsys, tmp_path):
    """kitune paper: the table on the rig, its JSON, a figure; refused without a pressure
    scale and for a data format it does not write."""
    code, out, err = run(capsys, "paper", "--preset", "bonnaud2015-rig", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["of"] == 12 and data["agreeing"] == 3
    reach = next(c for c in data["claims"] if c["key"] == "reach")
    assert reach["agrees"] and abs(reach["values"]["reach_deg"] - 120.0) < 1e-6
    code, text, err = run(capsys, "paper", "--preset", "bonnaud2015-rig", "--out",
                          str(tmp_path / "paper.png"))
    assert code == 0 and "3 of 12 agree" in text and (tmp_path / "paper.png").stat().st_size
    code, out, err = run(capsys, "paper")
    assert code == 2 and out == "" and "needs a pressure scale, pressure.p_max_bar" in err
    code, out, err = run(capsys, "paper", "--preset", "bonnaud2015-rig", "--out",
                         str(tmp_path / "paper.csv"))
    assert code == 2 and not (tmp_path / "paper.csv").exists()


def test_every_gain_label_is_the_actuators_gain_unit(capsys, model):
    """In co-contraction the control is ΔP in bar: a result's ``units`` (MarginSweep's once
    said 1/(rad s) while its JSON said bar/(rad s)), the paper's k_lim claim and the messages
    name bar/(rad s) for kitune's own gains."""
    import numpy as np
    from kitune.symbolic import apply_overrides, preset
    from kitune.tuning.analysis import margin_sweep
    rig = apply_overrides(preset("bonnaud2015-rig"),
                          {"pressure.mode": "co-contraction", "pressure.p0_bar": 2.0})
    sweep = margin_sweep(model, rig, np.deg2rad([60.0]), 0.5)
    assert sweep.units["k_i"] == sweep.to_dict()["units"]["k_i"] == "bar/(rad s)"
    assert sweep.units["k_lim"] == "bar/(rad s)"
    co = ["--preset", "bonnaud2015-rig", "--set", "pressure.mode=co-contraction",
          "--set", "pressure.p0_bar=2"]
    code, out, err = run(capsys, "paper", *co, "--json")
    assert code == 0, err
    claim = next(c for c in json.loads(out)["claims"] if c["key"] == "k_lim")
    assert "bar/(rad s) over" in claim["kitune"] and "1/(rad s) over" not in claim["kitune"]
    code, out, err = run(capsys, "simulate", *co, "--k-i", "1e6")
    assert code == 2 and "stable at k_i=1e+06 bar/(rad s); give --theta0-deg" in err, err
