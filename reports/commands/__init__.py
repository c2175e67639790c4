"""The ``kitune`` commands, one module each, declaring its options beside its handler.

Each module has ``NAME`` and ``HELP`` (the command and its one-line help) and two functions:

- ``add_arguments(sub)`` adds the command's own options to its ``argparse`` parser (the
  dispatcher adds ``--preset``, ``--config``, ``--set`` and ``--json`` to every command);
- ``run(args, params)`` takes the parsed options and the resolved ``ActuatorParams`` and
  returns ``(data, text)``: the JSON object, from the result's ``to_dict()``, and the
  human-readable text, both made from the same result object.
"""

from . import certify, design, dimension, fit, hunt, loop, margins, maps, model, paper, \
    presets, reachable, report, rootlocus, show, simulate, sweep, tune

__all__ = ["COMMANDS"]

#: The commands in the order ``kitune --help`` lists them.
COMMANDS = (presets, show, model, reachable, dimension, design, margins, maps, rootlocus, loop,
            tune, certify, simulate, hunt, sweep, fit, paper, report)
