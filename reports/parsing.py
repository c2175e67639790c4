"""kitune's argument parser, built from command modules, and its errors said as typed.

``reports.cli`` builds it from every command; the explorer builds one from the commands it runs
(so that neither imports the other).
"""

import argparse
import functools
import re
import sys

from .options import add_common

__all__ = ["build_parser", "as_typed"]

#: A number or a comma-separated list of numbers, negative first: ``-2,0,2``, ``-1e-3``.
_NUMBERS = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*-?(\d+\.?\d*|\.\d+)"
                      r"([eE][-+]?\d+)?)*$")


class _Parser(argparse.ArgumentParser):
    """argparse with a two-line error message and exit code 2, taking a negative number (or a
    list of numbers starting with one: ``--u -2,0,2``) as an option's value."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NUMBERS  # argparse's own matches one number only

    command_names: tuple = ()

    def error(self, message):
        if message.endswith("required: COMMAND"):
            message = f"name a command: {', '.join(self.command_names)}"
        sys.stderr.write(f"{self.prog}: error: {message}\n"
                         f"Try '{self.prog} --help'.\n")
        raise SystemExit(2)


@functools.cache
def build_parser(commands, version):
    """The ``kitune`` parser of these command modules (``NAME``, ``HELP``, ``add_arguments``,
    ``run``, optional ``LOOP``), built once per process for the same commands and version (10
    ms each time; ``parse_args`` leaves it as it was).

    Parameters
    ----------
    commands : tuple of module
        The commands, in help order.
    version : str
        What ``--version`` prints.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _Parser(prog="kitune", description="Analysis and integral-gain tuning of joints "
                     "driven by antagonistic artificial muscles.")
    parser.add_argument("--version", action="version", version=f"kitune {version}")
    parser.command_names = tuple(c.NAME for c in commands)
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                 parser_class=_Parser)
    for command in commands:
        # argparse %-formats a help string (not a description): a plain "95 %" must be escaped
        sub = subs.add_parser(command.NAME, help=command.HELP.replace("%", "%%"),
                              description=command.HELP)
        add_common(sub)
        command.add_arguments(sub)
        sub.set_defaults(run=command.run, loop=getattr(command, "LOOP", None),
                         flags=_flags(sub))
    return parser


def _flags(sub):
    """The command's options by the Python argument each sets: ``{"theta0_deg":
    "--theta0-deg", "overrides": "--set", ...}`` (the longest spelling of each)."""
    return {a.dest: max(a.option_strings, key=len) for a in sub._actions if a.option_strings}


def as_typed(err, args):
    """A library error as the user typed the command: each Python argument the message names
    (``err.arguments``) said as its option (``free`` as ``--free``), and a parameter an option
    set said as that option (``controller.sample_time`` as ``--sample-time``).

    Parameters
    ----------
    err : ActuatorError
        The error.
    args : argparse.Namespace
        The parsed command line (its ``flags``).

    Returns
    -------
    str
    """
    from .options import typed_keys
    text = str(err)
    names = {n: args.flags[n] for n in getattr(err, "arguments", ()) if n in args.flags}
    for name, option in {**names, **typed_keys(args)}.items():
        text = re.sub(rf"(?<![\w.-]){re.escape(name)}(?![\w-])", option, text)
    return text
