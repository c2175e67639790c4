"""``kitune presets``: the named parameter presets and what each assumes."""

import shutil
import textwrap

from ...symbolic import preset_descriptions

__all__ = ["NAME", "HELP"]

NAME = "presets"
HELP = "list the named parameter presets"


def add_arguments(sub):
    """No options beyond the common ones."""


def run(args, params):
    """The presets as ``{"presets": [{"name", "description"}]}``; as text, each description
    wrapped to the terminal's width beside its name."""
    items = [{"name": n, "description": d} for n, d in preset_descriptions()]
    indent = max(len(i["name"]) for i in items) + 2
    width = max(60, shutil.get_terminal_size().columns - 1)
    text = "\n\n".join(textwrap.fill(i["description"], width,
                                     initial_indent=i["name"].ljust(indent),
                                     subsequent_indent=" " * indent) for i in items)
    return {"presets": items}, text
