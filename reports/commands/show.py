"""``kitune show``: the resolved parameters as TOML, which reads back with ``--config``."""

from ...symbolic import to_toml

__all__ = ["NAME", "HELP", "add_arguments", "run"]

NAME = "show"
HELP = "print the resolved parameters as TOML (reads back with --config)"


def add_arguments(sub):
    """No options beyond the common ones.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """


def run(args, params):
    """The parameters as nested dicts and as TOML.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.
    params : ActuatorParams
        The resolved parameters.

    Returns
    -------
    data : dict
    text : str
    """
    return params.to_dict(), to_toml(params).rstrip("\n")
