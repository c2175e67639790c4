"""``kitune presets``: the named parameter presets and what each assumes."""

from ...symbolic import preset_descriptions
from ..tables import format_table

__all__ = ["NAME", "HELP", "add_arguments", "run"]

NAME = "presets"
HELP = "list the named parameter presets"


def add_arguments(sub):
    """No options beyond the common ones.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """


def run(args, params):
    """The presets as ``{"presets": [{"name", "description"}]}`` and a table.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.
    params : ActuatorParams
        The resolved parameters (unused).

    Returns
    -------
    data : dict
    text : str
    """
    items = [{"name": n, "description": d} for n, d in preset_descriptions()]
    text = format_table(["preset", "description"], [[i["name"], i["description"]] for i in items])
    return {"presets": items}, text
