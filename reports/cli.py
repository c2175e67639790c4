"""The ``kitune`` command line: parse, dispatch to a command, print or write; nothing else."""

import argparse
import json
import re
import sys
import warnings

from ..symbolic import ActuatorError, ConvergenceWarning, resolve_params

from .commands import COMMANDS
from .export import version
from .options import add_common

__all__ = ["main", "COMMAND_NAMES"]

#: Every command's name, in help order.
COMMAND_NAMES = tuple(c.NAME for c in COMMANDS)


#: A number or a comma-separated list of numbers, negative first: ``-2,0,2``, ``-1e-3``.
_NUMBERS = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*-?(\d+\.?\d*|\.\d+)"
                      r"([eE][-+]?\d+)?)*$")


class _Parser(argparse.ArgumentParser):
    """argparse with a two-line error message and exit code 2, taking a negative number (or a
    list of numbers starting with one: ``--u -2,0,2``) as an option's value."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NUMBERS  # argparse's own matches one number only

    def error(self, message):
        if message.endswith("required: COMMAND"):
            message = f"name a command: {', '.join(COMMAND_NAMES)}"
        sys.stderr.write(f"{self.prog}: error: {message}\n"
                         f"Try '{self.prog} --help'.\n")
        raise SystemExit(2)


def _build_parser():
    parser = _Parser(prog="kitune", description="Analysis and integral-gain tuning of joints "
                     "driven by antagonistic artificial muscles.")
    parser.add_argument("--version", action="version", version=f"kitune {version()}")
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                 parser_class=_Parser)
    for command in COMMANDS:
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


def _as_typed(err, args):
    """A library error as the user typed the command: each Python argument the message names
    (``err.arguments``) said as its option (``free`` as ``--free``), and a parameter an option
    set said as that option (``controller.sample_time`` as ``--sample-time``)."""
    from .options import typed_keys
    text = str(err)
    names = {n: args.flags[n] for n in getattr(err, "arguments", ()) if n in args.flags}
    for name, option in {**names, **typed_keys(args)}.items():
        text = re.sub(rf"(?<![\w.-]){re.escape(name)}(?![\w-])", option, text)
    return text


def _with_loop(args, params, data, text):
    """The command's output with the loop it analysed first: the configured one (the
    ``[controller]`` section under the sampling options) or, for a command of the continuous
    loop only, the continuous one."""
    from ..symbolic import Controller
    from .options import controller_from
    controller = controller_from(args, params) if args.loop == "configured" else Controller()
    return {"loop": controller.loop(), **data}, f"{controller.loop_line()}\n{text}"


def main(argv=None):
    """Run the command line; returns the exit code (0 ok, 2 bad input, 1 internal error).

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    prog = f"kitune {args.command}"
    try:
        with warnings.catch_warnings(record=True) as caught:  # said as one line each, below
            warnings.simplefilter("always", ConvergenceWarning)
            params = resolve_params(args.preset_name, args.config, args.overrides)
            data, text = args.run(args, params)
            if args.loop:  # say which loop was analysed, first
                data, text = _with_loop(args, params, data, text)
        output = json.dumps(data, indent=2, allow_nan=False) if args.json else text
    except ActuatorError as err:
        sys.stderr.write(f"{prog}: error: {_as_typed(err, args)}\n")
        return 2
    except Exception as err:  # an internal error: say so, without a traceback
        sys.stderr.write(f"{prog}: internal error: {type(err).__name__}: {err}\n"
                         f"Please report this with the command that caused it.\n")
        return 1
    for w in caught:
        sys.stderr.write(f"{prog}: warning: {w.message}\n")
    sys.stdout.write(output + "\n")
    return 0
