"""The ``kitune`` command line: parse, dispatch to a command, print or write; nothing else."""

import gc
import json
import sys
import warnings

from ..symbolic import ActuatorError, ConvergenceWarning, resolve_params

from .commands import COMMANDS as _LIBRARY_COMMANDS
from .explore import command as _explore
from .export import version
from .parsing import as_typed, build_parser

#: Every command, in help order: the library's, then the explorer (a server).
COMMANDS = (*_LIBRARY_COMMANDS, _explore)

__all__ = ["main", "entry", "COMMAND_NAMES"]

#: Every command's name, in help order.
COMMAND_NAMES = tuple(c.NAME for c in COMMANDS)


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
    parser = build_parser(COMMANDS, version())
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
        sys.stderr.write(f"{prog}: error: {as_typed(err, args)}\n")
        return 2
    except Exception as err:  # an internal error: say so, without a traceback
        sys.stderr.write(f"{prog}: internal error: {type(err).__name__}: {err}\n"
                         f"Please report this with the command that caused it.\n")
        return 1
    for w in caught:
        sys.stderr.write(f"{prog}: warning: {w.message}\n")
    sys.stdout.write(output + "\n")
    return 0


def entry():
    """The ``kitune`` program (its console script, and ``python -m kitune``): ``main()``, then
    every object frozen (``gc.freeze``) for the interpreter's exit.

    The exit then skips the collections that would walk every object the command made and
    imported (a report's ~200 000) while the modules are torn down: 0.4 s of a report's exit
    before, 0.07 s after, measured. Finalizers registered with ``atexit`` or
    ``weakref.finalize`` still run, and the standard streams are flushed as before; objects in
    reference cycles are left to the operating system with the process. (``main`` itself
    freezes nothing: the tests and notebooks that call it keep collecting.)

    Returns
    -------
    int
        The exit code.
    """
    code = main()
    gc.freeze()
    return code
