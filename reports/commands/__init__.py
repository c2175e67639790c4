"""The ``kitune`` commands, one module each: ``NAME``, ``HELP``, ``add_arguments``, ``run``.

``run(args, params)`` returns ``(data, text)``: the JSON object (from the result's
``to_dict()``) and the human-readable text, both made from the same result object.
"""

from . import dimension, margins, maps, model, presets, reachable, report, rootlocus, \
    show, simulate, tune

__all__ = ["COMMANDS"]

#: The commands in the order ``kitune --help`` lists them.
COMMANDS = (presets, show, model, reachable, dimension, margins, maps, rootlocus, tune, simulate,
            report)
