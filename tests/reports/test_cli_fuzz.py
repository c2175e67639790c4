"""Every command, driven with random valid and invalid parameter sets, exits 0 or 2 with at
most one short message, and never with an internal error or a leaked warning."""

import contextlib
import os
import io

from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from kitune.reports.cli import main
from kitune.symbolic import apply_overrides, preset
from kitune.symbolic.params import SCHEMA
from tests.strategies import actuators

COMMANDS = [
    ["presets"], ["show"], ["model"], ["range"], ["dimension"],
    ["margins", "--k-i", "1e-3", "--method", "closed-form"], ["margins", "--k-i", "0.5"],
    ["map", "--kind", "theta-k", "--n-theta", "6", "--n-y", "5"],
    ["map", "--kind", "theta-inertia", "--n-theta", "6", "--n-y", "5"],
    ["rootlocus"], ["tune"],
    ["simulate", "--k-i", "1e-3", "--duration", "2", "--output-rate", "20"],
    ["certify", "--k-i", "1e-3", "--max-boxes", "200", "--time-limit", "2"],
    ["certify", "--region", "--theta-d-deg", "60", "--k-i", "1e-3", "--max-boxes", "200",
     "--q-weights", "1", "1", "1"],
    # the sampled loop: a delay of one and a half periods and a valve lag
    ["margins", "--k-i", "1e-3", "--sample-time", "0.02", "--delay", "0.03", "--valve-tau",
     "0.02"],
    ["loop", "--k-i", "1e-3", "--theta-deg", "40,80", "--sample-time", "0.05"],
    ["rootlocus", "--k-i", "1e-3", "--sample-time", "0.05", "--integrator", "tustin"],
    ["simulate", "--k-i", "1e-3", "--duration", "2", "--output-rate", "20", "--sample-time",
     "0.02", "--delay", "0.03", "--valve-tau", "0.02"],
    ["design", "--free", "geometry.b", "--objective", "torque", "--starts", "2"],
    ["design", "--free", "geometry.r", "--objective", "gain", "--starts", "2"],
    ["sweep", "--k-i", "1e-3", "--samples", "50", "--workers", "1", "--vary",
     "dynamics.viscous=uniform(0.5,1.5)"],
]
#: Every number a config can set, from the schema.
_NUMBERS = [row for row in SCHEMA if row.toml and not row.choices]


def _overrides_of(params):
    """Every parameter but the tuning defaults, as ``--set`` overrides."""
    return [f"{section}.{key}={value!r}" for section, values in params.to_dict().items()
            if section not in ("name", "tuning") for key, value in values.items()]


@st.composite
def _bad_override(draw):
    row = draw(st.sampled_from(_NUMBERS))
    lo, hi = row.lo if row.lo is not None else 0.0, row.hi if row.hi is not None else 1.0
    value = draw(st.sampled_from([-1.0, 0.0, 1e-300, 1e300, float("inf"), lo, hi, hi * 10,
                                  lo / 10 if lo else -1e-9]))
    return f"{row.key}={value!r}"


@settings(max_examples=int(os.environ.get("KITUNE_FUZZ", 60)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(COMMANDS), actuators(), st.lists(_bad_override(), max_size=2))
def test_every_command_exits_0_or_2_with_one_message(command, params, bad):
    argv = list(command)
    for item in _overrides_of(params) + bad:
        argv += ["--set", item]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    event(f"{command[0]} exit {code}")
    message = err.getvalue()
    assert code in (0, 2), (argv, message)
    assert "Traceback" not in message and "internal error" not in message, message
    if code == 2:
        assert message.strip() and len(message.strip().splitlines()) <= 2, message
        assert out.getvalue() == ""


DEFAULT_COMMANDS = [["model"], ["range"], ["dimension"], ["margins", "--k-i", "1e-3"],
                    ["rootlocus"], ["map", "--kind", "theta-k", "--n-theta", "6", "--n-y", "5"],
                    ["map", "--kind", "theta-inertia", "--n-theta", "6", "--n-y", "5"], ["tune"],
                    ["simulate", "--duration", "2", "--output-rate", "20"],
                    ["simulate", "--scenario", "sine", "--duration", "2", "--output-rate", "20"]]
# what a command may say instead of an answer, on an actuator where no gain can be tuned
_NO_GAIN = ("no k_I", "cannot be held", "can be held and stabilised", "the requirements",
            "no angle", "kitune tune finds no gain")


_SHORT = apply_overrides(preset(), {"geometry.a": 0.4, "biceps.l0": 0.4})     # reach 120 deg
_MOUNT_90 = apply_overrides(preset(), {"dynamics.mount_deg": 90.0, "dynamics.mass": 3.0})
_PHYSICAL = apply_overrides(preset(), {"pressure.p_max_bar": 4.0, "biceps.law": "mckibben",
                                       "biceps.r0": 0.008, "biceps.alpha0_deg": 23.0,
                                       "geometry.h_a": 0.02, "geometry.h_b": 0.015,
                                       "triceps.count": 2, "biceps.viscous": 100.0})
_COCONTRACTION = apply_overrides(_PHYSICAL, {"pressure.mode": "co-contraction",
                                             "pressure.p0_bar": 1.5})


@settings(max_examples=int(os.environ.get("KITUNE_FUZZ", 40)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(DEFAULT_COMMANDS), actuators())
@example(["tune"], _SHORT)
@example(["model"], _SHORT)
@example(["simulate", "--scenario", "steps", "--duration", "2", "--output-rate", "20"], _SHORT)
@example(["tune"], _MOUNT_90)
@example(["tune"], _PHYSICAL)
@example(["margins", "--k-i", "1e-3"], _PHYSICAL)
@example(["simulate", "--duration", "2", "--output-rate", "20"], _PHYSICAL)
@example(["rootlocus"], _MOUNT_90)
@example(["tune"], _COCONTRACTION)
@example(["range"], _COCONTRACTION)
@example(["model"], _COCONTRACTION)
@example(["simulate", "--scenario", "steps", "--duration", "2", "--output-rate", "20"],
         _COCONTRACTION)
@example(["simulate", "--duration", "2", "--output-rate", "20"], _MOUNT_90)
@example(["simulate", "--scenario", "sine", "--duration", "2", "--output-rate", "20"], _MOUNT_90)
def test_every_command_runs_with_its_defaults_on_random_actuators(command, params):
    """Random valid actuators (reach below 140 deg, mounts up to 90 deg): every command's
    defaults fit the actuator; only where no gain exists may it refuse, and then it says so."""
    argv = list(command)
    for item in _overrides_of(params):
        argv += ["--set", item]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    message = err.getvalue()
    assert code == 0 or (code == 2 and any(s in message for s in _NO_GAIN)), (argv, message)


def _comparable(data):
    """A command's JSON without what names the source (the actuator's digest, the notes that
    say where a value came from) or times the run."""
    if isinstance(data, dict):
        return {k: _comparable(v) for k, v in data.items()
                if k not in ("actuator", "notes", "search_time_s", "seconds")}
    if isinstance(data, list):
        return [_comparable(v) for v in data]
    return data


def _json_of(argv):
    import json
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([*argv, "--json"])
    return code, (json.loads(out.getvalue()) if code == 0 else None), err.getvalue()


@settings(max_examples=int(os.environ.get("KITUNE_FUZZ", 12)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.sampled_from(DEFAULT_COMMANDS), actuators())
@example(["tune"], _SHORT)
@example(["tune"], _COCONTRACTION)
@example(["tune"], apply_overrides(preset("bonnaud2015-rig"), {"dynamics.inertia": 0.3}))
@example(["range"], preset("bonnaud2015-rig"))
def test_what_show_writes_reads_back_to_the_same_answers(tmp_path_factory, command, params):
    """Round trip as a property: the config `kitune show` writes for a random valid actuator
    (given as --set overrides) reads back with --config, and every command with its defaults
    gives the same exit code and the same JSON from the file as from the overrides — never a
    refusal of a value kitune wrote itself (the rig's 20-140 deg range was)."""
    sets = [a for item in _overrides_of(params) for a in ("--set", item)]
    code, shown, err = 0, io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(shown), contextlib.redirect_stderr(err):
        code = main(["show", *sets])
    assert code == 0, err.getvalue()
    path = tmp_path_factory.mktemp("show") / "joint.toml"
    path.write_text(shown.getvalue())
    direct = _json_of([*command, *sets])
    back = _json_of([*command, "--config", str(path)])
    assert back[0] == direct[0], (command, direct[2], back[2])
    if direct[0] == 0:
        assert _comparable(back[1]) == _comparable(direct[1]), command
