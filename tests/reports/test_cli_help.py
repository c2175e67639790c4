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
