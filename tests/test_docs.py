"""The documentation is what the code says: each command's page (under docs/commands/) has its
options exactly as ``--help`` prints them and the fields its example's JSON output has, and the
parameter table is the schema's. (The site itself is built by ``sphinx-build -W`` in .ci/run;
tests/test_readme.py checks that the README names every command.)"""

import pathlib
import sys

import pytest

from kitune.reports.cli import COMMAND_NAMES

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"
sys.path.insert(0, str(DOCS))
import generate  # noqa: E402  (docs/generate.py writes the pages)


def test_every_command_has_a_page():
    assert set(generate.COMMANDS) == set(COMMAND_NAMES)
    index = (DOCS / "commands" / "index.md").read_text()
    for name in COMMAND_NAMES:
        assert f"\n{name}\n" in index, name


@pytest.mark.parametrize("name", COMMAND_NAMES)
def test_command_page_matches_help_and_output(name):
    """The committed page is what docs/generate.py writes now: the --help text and the JSON
    fields of a fresh run of the example (regenerate with ``python docs/generate.py``)."""
    page = (DOCS / "commands" / f"{name}.md").read_text()
    assert page == generate.page(name)
    for section in ("## Example", "## Output", "## Options"):
        assert section in page
    assert generate.help_text(name) in page


def test_parameter_table_is_the_schema():
    assert (DOCS / "parameters.md").read_text() == generate.parameters_page()
