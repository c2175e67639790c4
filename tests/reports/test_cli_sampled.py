"""Every command with a sampled controller (--sample-time, --delay, --valve-tau,
--integrator, or the [controller] section): the numbers against the library and
python-control, the figures' data, and bad input."""

import json
import math

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import build_actuator_model, preset
from kitune.tuning.analysis import operating_loop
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
    (["--integrator", "tustin"], "--sample-time"),
    (["--sample-time", "0.001", "--delay", "2"], "1000 sample times"),
    (["--set", "controller.sample_time=-1"], "controller.sample_time"),
    (["--set", "controller.delay=0.1"], "controller.sample_time"),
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
    # the answer is the gain of the loop as configured; the continuous one sits beside it
    assert data["loop"] == {"kind": "sampled", "sample_time_s": 0.05, "delay_s": 0.1,
                            "valve_tau_s": 0.0, "integrator": "euler"}
    assert data["k_i"] == s["k_i"] and data["binding"] == s["binding"]
    assert data["k_i_bar"] == pytest.approx(4.0 * s["k_i"], rel=1e-15)
    assert data["k_i_continuous"] == s["k_i_continuous"] == data["continuous"]["k_i"]
    # a delay can raise the safe gain here: it moves the phase crossover off the lightly damped
    # resonance, where the continuous loop's GM is set (checked against python-control in
    # tests/tuning/test_sampled.py)
    assert s["k_i"] > 0
    assert s["stable"] and s["min_gain_margin"] >= 2 * (1 - 1e-9)
    assert s["min_phase_margin_deg"] >= 30 - 1e-4 and s["all_met"]
    assert s["sampling"]["delay_s"] == 0.1


def test_tune_loop_is_the_library_answer_the_command_prints(capsys):
    """``tune_loop`` is what ``kitune tune`` prints: its ``k_i`` is the sampled loop's (the
    one ``sampled_gain`` gives from the continuous tuning, which is ``choose_integral_gain``'s)
    and its ``to_dict()`` the JSON, key for key."""
    from kitune.symbolic import Controller
    from kitune.tuning.design import Requirements, choose_integral_gain, tune_loop, \
        tuning_domain
    from kitune.tuning.certify import PROOF_STEP
    from kitune.tuning.sampled import sampled_gain
    model, rig = build_actuator_model(), preset("bonnaud2015-rig")
    req = Requirements.from_params(rig)
    controller = Controller(sample_time=0.05, delay=0.1)
    res = tune_loop(model, rig, tuning_domain, req, controller=controller)
    cont = choose_integral_gain(model, rig, tuning_domain(rig), req)
    direct = sampled_gain(model, rig, tuning_domain(rig), req, cont.k_i, sample_time=0.05,
                          delay=0.1)
    assert res.continuous.k_i == cont.k_i and res.k_i == direct.k_i < cont.k_i * 1.5
    assert res.binding == direct.binding
    code, out, err = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--sample-time", "0.05",
                         "--delay", "0.1", "--json")
    assert code == 0, err
    untimed, data = json.loads(json.dumps(res.to_dict())), json.loads(out)
    for d in (untimed, data):    # the fields that differ between runs: the times
        d["continuous"].pop("search_time_s")
        d["proof"].pop("seconds")
        for r in d["proof"]["requirements"]:
            r.pop("seconds")
    assert {"loop": controller.loop(), **untimed} == data
    # the continuous loop's gain: the optimum a step below, proven
    continuous = tune_loop(model, rig, tuning_domain, req)
    assert continuous.sampled is None and continuous.proven
    assert continuous.k_i == continuous.proof.k_i == cont.k_i * (1 - PROOF_STEP)
    assert continuous.to_dict().keys() == cont.to_dict().keys() | {
        "k_i_sampled_optimum", "proven", "proof"}


def _config(tmp_path, text):
    path = tmp_path / "rig.toml"
    path.write_text('preset = "bonnaud2015-rig"\n\n[controller]\n' + text)
    return str(path)


def test_the_controller_section_is_the_default_and_options_override_it(capsys, tmp_path):
    """[controller] gives margins the same sampled loop as the options; an option wins over
    its key; show writes the section back, and it reads back unchanged."""
    cfg = _config(tmp_path, "sample_time = 0.01\ndelay = 0.02\nvalve_tau = 0.05\n")
    common = ["margins", "--k-i", "0.1255", "--theta-deg", "40", "--json"]
    _, by_config, _ = run(capsys, *common, "--config", cfg)
    _, by_options, _ = run(capsys, *common, "--preset", "bonnaud2015-rig", "--sample-time",
                           "0.01", "--delay", "0.02", "--valve-tau", "0.05")
    a, b = json.loads(by_config), json.loads(by_options)
    assert a["sampling"] == b["sampling"]
    assert a["points"][0]["sampled"] == b["points"][0]["sampled"]
    _, over, _ = run(capsys, *common, "--config", cfg, "--delay", "0")
    assert json.loads(over)["sampling"]["delay_s"] == 0.0
    code, toml, err = run(capsys, "show", "--config", cfg)
    assert code == 0 and "[controller]" in toml and "valve_tau" in toml
    again = tmp_path / "again.toml"
    again.write_text(toml)
    assert run(capsys, "show", "--config", str(again))[1] == toml


def test_tune_delay_margin_requirement(capsys):
    """--delay-margin-min 3 s binds on the rig: every point of the dense verification keeps
    3 s (the tuning grid's points at least that), checked again by margins at the dense
    grid's worst point."""
    code, out, err = run(capsys, "tune", "--preset", "bonnaud2015-rig", "--sample-time", "0.01",
                         "--delay", "0.02", "--delay-margin-min", "3", "--json")
    assert code == 0, err
    s = json.loads(out)["sampled"]
    v = s["verified"]
    assert s["binding"] == "delay_margin" and s["all_met"] and v["all_met"]
    assert v["min_delay_margin_s"] == pytest.approx(3.0, rel=1e-6)
    assert s["min_delay_margin_s"] >= 3.0 * (1 - 1e-6)
    op = operating_loop(build_actuator_model(), preset("bonnaud2015-rig"),
                        math.radians(v["worst_theta_deg"]), s["k_i"],
                        inertia=v["worst_load"])
    m = sampled_margins(SampledLoop(op.a2, op.a1, op.b0, s["k_i"], 0.01, 0.02))
    assert m.delay_margin_s == pytest.approx(3.0, rel=1e-6)
    code, out, err = run(capsys, "tune", "--delay-margin-min", "3")
    assert code == 2 and "--sample-time" in err and out == ""


@pytest.mark.parametrize("view", ["bode", "nyquist", "nichols", "step"])
def test_loop_draws_the_sampled_loop(capsys, tmp_path, view):
    """The four views of the sampled loop are written; the Bode magnitude python-control draws
    is 1 at the exact gain crossover and its frequencies stop at the Nyquist frequency."""
    import matplotlib
    matplotlib.use("Agg")
    out = tmp_path / f"{view}.png"
    code, text, err = run(capsys, "loop", "--preset", "bonnaud2015-rig", "--theta-deg", "30,90",
                          "--k-i", "0.12", "--sample-time", "0.05", "--delay", "0.03",
                          "--valve-tau", "0.02", "--plot", view, "--out", str(out), "--json")
    assert code == 0, err and out.stat().st_size > 10000
    data = json.loads(text)
    if view == "bode":
        from kitune.reports.commands.loop import _plot
        from kitune.symbolic import Controller
        from kitune.tuning.sampled import SampledLoop as SL
        model, params = build_actuator_model(), preset("bonnaud2015-rig")
        controller = Controller(0.05, 0.03, 0.02)
        loops = [operating_loop(model, params, math.radians(t), 0.12) for t in (30, 90)]
        sampled = [sampled_margins(SL.at(op, controller)) for op in loops]
        fig = _plot("bode", loops, None, params, controller, sampled)
        line = fig.axes[0].get_lines()[0]
        w, mag = (line.get_xdata(), line.get_ydata())
        assert w.max() < math.pi / 0.05
        wc = data["points"][0]["sampled"]["gain_crossovers_rad_s"][0]
        assert float(np.interp(math.log(wc), np.log(w), np.log(mag))) == pytest.approx(
            0.0, abs=1e-4)


@pytest.mark.parametrize("delay", [0.03, 0.8])
def test_loop_exports_the_discrete_loop(capsys, tmp_path, delay):
    """--export with --sample-time: num/den in z (dt = Ts) whose response on the unit circle is
    the sampled loop's, and a state space with the same poles in feedback as the closed
    loop's state matrix; with 40 samples of delay too (den then ends in its 40 zeros: z^40)."""
    import control as ct
    out = tmp_path / "loop.json"
    code, _, err = run(capsys, "loop", "--preset", "bonnaud2015-rig", "--theta-deg", "60",
                       "--k-i", "0.12", "--sample-time", "0.02", "--delay", str(delay),
                       "--export", str(out))
    assert code == 0, err
    got = json.loads(out.read_text())
    assert got["dt"] == 0.02 and got["sampling"]["delay_s"] == delay
    if delay == 0.8:
        assert got["den"][-40:] == [0.0] * 40 and got["den"][-41] != 0
    op = operating_loop(build_actuator_model(), preset("bonnaud2015-rig"), math.radians(60),
                        0.12)
    loop = SampledLoop(op.a2, op.a1, op.b0, 0.12, 0.02, delay)
    w = np.array([0.05, 0.5, 5.0, 50.0])
    z = np.exp(1j * w * 0.02)
    np.testing.assert_allclose(np.polyval(got["num"], z) / np.polyval(got["den"], z),
                               loop.frequency_response(w), rtol=1e-8)
    ss = ct.ss(got["A"], got["B"], got["C"], got["D"], 0.02)
    poles = np.sort_complex(ct.poles(ct.feedback(ss, 1)))
    eig = np.linalg.eigvals(loop.closed_loop_matrix())
    for p in poles:
        assert np.min(np.abs(eig - p)) < 1e-9


def test_rootlocus_sampled_crossings_are_on_the_unit_circle(capsys):
    """At each listed unit-circle crossing the sampled closed loop has a pole of modulus 1 at
    e^{±jωTs}; k_cross is where the spectral radius reaches 1."""
    code, out, err = run(capsys, "rootlocus", "--preset", "bonnaud2015-rig", "--theta-deg",
                         "30,100", "--k-i", "0.12", "--sample-time", "0.02", "--delay", "0.03",
                         "--valve-tau", "0.02", "--json")
    assert code == 0, err
    data = json.loads(out)["sampled"]
    model, params = build_actuator_model(), preset("bonnaud2015-rig")
    for a in data["angles"]:
        op = operating_loop(model, params, math.radians(a["theta_deg"]), 1.0)
        loop = SampledLoop(op.a2, op.a1, op.b0, 1.0, 0.02, 0.03, 0.02)
        for c in a["crossings"]:
            eig = np.linalg.eigvals(loop.closed_loop_matrix(c["k_i"]))
            target = np.exp(1j * c["omega_rad_s"] * 0.02)
            assert np.min(np.abs(eig - target)) < 1e-6
        assert loop.spectral_radius(a["k_cross"] * (1 - 1e-6)) < 1
        assert loop.spectral_radius(a["k_cross"] * (1 + 1e-4)) > 1
        for b in a["breakaway"]:     # two poles meet there
            eig = np.linalg.eigvals(loop.closed_loop_matrix(b["k_i"]))
            gap = np.abs(eig[:, None] - eig[None, :]) + np.diag(np.full(eig.size, np.inf))
            assert gap.min() < 1e-4 and np.min(np.abs(eig - b["z"])) < 1e-4


def test_map_theta_k_sampled_limit(capsys):
    """theta-k with --sample-time: just below the drawn limit the sampled loop is stable, just
    above it is not."""
    code, out, err = run(capsys, "map", "--kind", "theta-k", "--sample-time", "10", "--delay",
                         "3", "--n-theta", "5", "--n-y", "4", "--json")
    assert code == 0, err
    from kitune.symbolic import Controller
    from kitune.tuning.maps import sampled_k_cross
    model, params = build_actuator_model(), preset()
    theta = np.radians([30.0, 90.0])
    k_cross = sampled_k_cross(model, params, theta, Controller(10.0, 3.0))
    for th, k in zip(theta, k_cross):
        op = operating_loop(model, params, th, 1.0)
        loop = SampledLoop(op.a2, op.a1, op.b0, 1.0, 10.0, 3.0)
        assert loop.spectral_radius(k * (1 - 1e-5)) < 1 < loop.spectral_radius(k * (1 + 1e-5))
    assert "k_cross_sampled" in json.loads(out)["lines"]


def test_simulate_with_delay_and_valve(capsys):
    """simulate applies the sampled controller's delay and valve: the run differs from the
    undelayed one, its linear step information is the discrete loop's, and the notes say so."""
    base = ["simulate", "--preset", "bonnaud2015-rig", "--k-i", "0.12", "--target-deg", "60",
            "--duration", "10", "--sample-time", "0.02", "--json"]
    code, out, err = run(capsys, *base, "--delay", "0.03", "--valve-tau", "0.02")
    assert code == 0, err
    delayed = json.loads(out)
    _, out, _ = run(capsys, *base)
    plain = json.loads(out)
    assert delayed["runs"][0]["metrics"] != plain["runs"][0]["metrics"]
    assert any("delay 0.03 s, valve lag 0.02 s" in n for n in delayed["notes"])
    assert delayed["runs"][0]["linear"]["settling_time_s"] > 0


def test_fit_takes_the_controllers_sample_time(capsys, tmp_path, model):
    """A reference log of the rig run by a controller sampled at 10 ms: with [controller]
    sample_time = 0.01 in the config, fit simulates that controller without --sample-time and
    recovers the inertia; the preset's continuous controller fits the same log worse."""
    from kitune.tuning.simulate import Reference, SimulationSettings, simulate_closed_loop
    params = preset("bonnaud2015-rig")
    run_ = simulate_closed_loop(model, params, 0.125, Reference("step", math.radians(80)),
                                duration=9.99, output_rate=100.0, theta0=math.radians(30),
                                settings=SimulationSettings(sample_time=0.01, rtol=1e-11,
                                                            atol=1e-13))
    log = tmp_path / "ref.csv"
    log.write_text("t,theta_deg,theta_ref_deg\n" + "".join(
        f"{float(t)!r},{math.degrees(a)!r},{math.degrees(b)!r}\n"
        for t, a, b in zip(run_.t, run_.theta, run_.theta_ref)))
    cfg = _config(tmp_path, "sample_time = 0.01\n")
    argv = ["fit", str(log), "--free", "dynamics.inertia", "--init", "dynamics.inertia=0.06",
            "--k-i", "0.125", "--config", cfg, "--json"]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    got = json.loads(out)
    assert got["estimates"]["dynamics.inertia"]["value"] == pytest.approx(0.045, rel=1e-5)
    continuous = [a if a != cfg else "bonnaud2015-rig" for a in argv]
    continuous[continuous.index("--config")] = "--preset"
    code, out, err = run(capsys, *continuous)
    assert code == 0, err
    assert max(json.loads(out)["rms_deg"]) > 10 * max(got["rms_deg"])


@pytest.mark.parametrize("command", [
    ["simulate", "--k-i", "0.1", "--duration", "2"], ["loop", "--k-i", "0.1"],
    ["rootlocus", "--k-i", "0.1"], ["map", "--kind", "theta-k", "--n-theta", "4", "--n-y", "4"],
    ["tune"], ["report"]])
@pytest.mark.parametrize("argv, needle", [
    (["--sample-time", "-1"], "--sample-time"),
    (["--sample-time", "0.01", "--delay", "-0.1"], "--delay"),
    (["--delay", "0.1"], "--sample-time"),
    (["--sample-time", "0.01", "--valve-tau", "-1"], "--valve-tau"),
])
def test_every_command_refuses_bad_sampling(capsys, tmp_path, command, argv, needle):
    """Exit 2, the option named, nothing on stdout and no file written."""
    out_file = tmp_path / ("r.pdf" if command[0] == "report" else "f.png")
    extra = ["-o", str(out_file)] if command[0] == "report" else (
        ["--plot", "bode", "--out", str(out_file)] if command[0] == "loop" else
        [] if command[0] == "tune" else ["--out", str(out_file)])
    code, out, err = run(capsys, *command, "--preset", "bonnaud2015-rig", *extra, *argv)
    assert code == 2 and out == "" and needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) <= 2
    assert not out_file.exists()


_LOOP_COMMANDS = [
    ["margins", "--k-i", "0.1", "--theta-deg", "40"],
    ["map", "--kind", "theta-k", "--n-theta", "6", "--n-y", "5"],
    ["rootlocus", "--k-i", "0.1", "--theta-deg", "40"],
    ["loop", "--k-i", "0.1", "--theta-deg", "40"],
    ["tune"],
    ["simulate", "--k-i", "0.1", "--duration", "1", "--output-rate", "20"],
]


@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
@pytest.mark.parametrize("argv", _LOOP_COMMANDS, ids=lambda a: a[0])
def test_every_loop_command_says_first_which_loop(capsys, argv, sampled):
    """The first line of the text, and the JSON's ``loop``, name the loop analysed: the
    continuous one, or the sampled one with its Ts, delay, valve lag and integrator."""
    extra = ["--sample-time", "0.02", "--delay", "0.01", "--integrator", "tustin"] if sampled \
        else []
    common = [*argv, "--preset", "bonnaud2015-rig", *extra]
    code, out, err = run(capsys, *common)
    assert code == 0, err
    first = out.splitlines()[0]
    if sampled:
        assert first == "loop: sampled, Ts = 0.02 s (tustin), delay 0.01 s, valve lag 0 s"
    else:
        assert first == "loop: continuous (no sampling, delay or valve lag)"
    code, out, err = run(capsys, *common, "--json")
    loop = json.loads(out)["loop"]
    assert loop == ({"kind": "sampled", "sample_time_s": 0.02, "delay_s": 0.01,
                     "valve_tau_s": 0.0, "integrator": "tustin"} if sampled
                    else {"kind": "continuous"})


def test_certify_says_its_loop_is_the_continuous_one(capsys, tmp_path):
    cfg = _config(tmp_path, "sample_time = 0.01\n")
    code, out, err = run(capsys, "certify", "--config", cfg, "--k-i", "0.05", "--max-boxes",
                         "50")
    assert code == 0, err
    assert out.splitlines()[0] == "loop: continuous (no sampling, delay or valve lag)"


@pytest.mark.parametrize("command", ["tune", "margins", "loop"])
def test_a_valve_lag_beyond_the_loop_is_refused(capsys, command):
    """A valve lag of 1e6 s was tuned ("min PM 0.0079 deg ... all met NO"): a lag, like the
    sample time, must stay within 100 times the loop's slowest time constant."""
    extra = [] if command == "tune" else ["--k-i", "0.1"]
    code, out, err = run(capsys, command, "--preset", "bonnaud2015-rig", "--sample-time", "0.01",
                         "--valve-tau", "1e6", *extra)
    assert code == 2 and out == "", err
    assert ("--valve-tau=1e+06 s is outside 100 times the slowest time constant of the loop"
            in err)
