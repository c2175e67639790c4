"""kitune margins --sample-time: the sampled loop's margins per angle, and its bad input."""

import json
import math

import pytest

from kitune.reports.cli import main
from kitune.symbolic import build_actuator_model, preset
from kitune.tuning.margins import operating_loop
from kitune.tuning.sampled import SampledLoop, sampled_margins


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_margins_json_has_the_sampled_loop(capsys):
    code, out, err = run(capsys, "margins", "--preset", "bonnaud2015-rig", "--k-i", "0.1255",
                         "--theta-deg", "40,80", "--sample-time", "0.01", "--delay", "0.02",
                         "--valve-tau", "0.05", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["sampling"] == {"sample_time_s": 0.01, "delay_s": 0.02, "valve_tau_s": 0.05,
                                "integrator": "euler"}
    op = operating_loop(build_actuator_model(), preset("bonnaud2015-rig"), math.radians(40),
                        0.1255)
    direct = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, 0.1255, 0.01, 0.02, 0.05))
    got = data["points"][0]["sampled"]
    assert got["gain_margin"] == pytest.approx(direct.gain_margin, rel=1e-12)
    assert got["phase_margin_deg"] == pytest.approx(direct.phase_margin_deg, rel=1e-12)
    assert got["stable"] is True and got["spectral_radius"] < 1


@pytest.mark.parametrize("argv, needle", [
    (["--sample-time", "0"], "--sample-time"),
    (["--sample-time", "0.01", "--delay", "-0.1"], "--delay"),
    (["--sample-time", "0.01", "--valve-tau", "-1"], "--valve-tau"),
    (["--delay", "0.1"], "--sample-time"),
    (["--sample-time", "1e9"], "100 times the slowest time constant"),
    (["--sample-time", "0.01", "--integrator", "rk4"], "--integrator"),
])
def test_margins_sampling_bad_input(capsys, argv, needle):
    code, out, err = run(capsys, "margins", "--k-i", "3e-4", *argv)
    assert code == 2 and out == "" and needle in err and "Traceback" not in err


def test_tune_reports_the_sampled_gain(capsys):
    code, out, err = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--sample-time", "0.05",
                         "--delay", "0.1", "--json")
    assert code == 0, err
    data = json.loads(out)
    s = data["sampled"]
    # a delay can raise the safe gain here: it moves the phase crossover off the lightly damped
    # resonance, where the continuous loop's GM is set (checked against python-control in
    # tests/tuning/test_sampled.py)
    assert s["k_i_continuous"] == data["k_i"] and s["k_i"] > 0
    assert s["stable"] and s["min_gain_margin"] >= 2 * (1 - 1e-9)
    assert s["min_phase_margin_deg"] >= 30 - 1e-4 and s["all_met"]
    assert s["sampling"]["delay_s"] == 0.1
