"""Sphinx configuration of kitune's documentation (``sphinx-build -W -b html docs docs/_build``)."""

project = "kitune"
author = "kitune developers"
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
autodoc_default_options = {"members": True, "imported-members": True}
html_theme = "alabaster"
