"""``--help`` of the program and of every command prints its usage and exits 0; a missing or
unknown command is one message that names the commands and a help command that works."""

import contextlib
import io

import pytest

from kitune.reports.cli import COMMAND_NAMES, main


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_program_help_lists_every_command():
    code, out, err = _run(["--help"])
    assert code == 0 and err == "", err
    assert out.startswith("usage: kitune")
    for name in COMMAND_NAMES:
        assert f"\n    {name}" in out, name


@pytest.mark.parametrize("name", COMMAND_NAMES)
def test_command_help(name):
    code, out, err = _run([name, "--help"])
    assert code == 0 and err == "", err
    assert out.startswith(f"usage: kitune {name}")
    assert "--preset" in out and "--json" in out


@pytest.mark.parametrize("argv", [[], ["nosuch"]], ids=["missing", "unknown"])
def test_missing_or_unknown_command(argv):
    code, out, err = _run(argv)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 2, err
    assert "presets" in lines[0] and "report" in lines[0]
    assert lines[1] == "Try 'kitune --help'."
    assert _run(["--help"])[0] == 0  # and the help it points to works


@pytest.mark.parametrize("call, argv, python, typed", [
    (lambda: __import__("kitune").resolve_params(None, None, ["dynamics.nosuch=1"]),
     ["show", "--set", "dynamics.nosuch=1"], "overrides dynamics.nosuch=1: unknown key",
     "--set dynamics.nosuch=1: unknown key"),
    (lambda: __import__("kitune").resolve_params("bonnaud2015-rig", "x.toml"),
     ["show", "--preset", "bonnaud2015-rig", "--config", "x.toml"],
     "give either preset_name or config, not both", "give either --preset or --config, not both"),
    (lambda: _tuning().parse_uncertain(["dynamics.viscous=1"], __import__("kitune").preset()),
     ["tune", "--uncertain", "dynamics.viscous=1"], "uncertain 'dynamics.viscous=1': expected",
     "--uncertain 'dynamics.viscous=1': expected"),
    (lambda: _tuning().tuning_domain(__import__("kitune").preset(), inertia_max=0.2,
                                     payload_max=0.1),
     ["tune", "--inertia-max", "0.2", "--payload-max", "0.1"],
     "give inertia_max or payload_max, not both", "give --inertia-max or --payload-max, not both"),
], ids=["set", "preset-config", "uncertain", "load"])
def test_library_names_its_arguments_the_cli_its_options(call, argv, python, typed):
    """A library error names the Python argument (a Python caller has no --flags); the
    command line says the same message with the option the user typed."""
    from kitune import ActuatorError
    with pytest.raises(ActuatorError) as caught:
        call()
    assert str(caught.value).startswith(python) and "--" not in str(caught.value)
    code, out, err = _run(argv)
    assert code == 2 and out == "" and err.startswith(f"kitune {argv[0]}: error: {typed}"), err


def _tuning():
    from kitune.tuning import design
    return design
