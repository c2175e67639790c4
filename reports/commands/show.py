"""``kitune show``: the resolved parameters as TOML, which reads back with ``--config``."""

from ...symbolic import to_toml

__all__ = ["NAME", "HELP"]

NAME = "show"
HELP = "print the resolved parameters as TOML (reads back with --config)"


def add_arguments(sub):
    """No options beyond the common ones."""


def run(args, params):
    """The parameters as nested dicts and as TOML."""
    return params.to_dict(), to_toml(params).rstrip("\n")
