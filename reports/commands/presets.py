"""``kitune presets``: the named parameter presets and what each assumes."""

from ...symbolic import preset_descriptions
from ..tables import format_table

__all__ = ["NAME", "HELP"]

NAME = "presets"
HELP = "list the named parameter presets"


def add_arguments(sub):
    """No options beyond the common ones."""


def run(args, params):
    """The presets as ``{"presets": [{"name", "description"}]}`` and a table."""
    items = [{"name": n, "description": d} for n, d in preset_descriptions()]
    text = format_table(["preset", "description"], [[i["name"], i["description"]] for i in items])
    return {"presets": items}, text
