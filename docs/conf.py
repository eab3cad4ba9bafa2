"""Sphinx configuration of sb3-dcpu's documentation (``sphinx-build -W -b html docs docs/_build``)."""

project = "sb3-dcpu"
author = "sb3-dcpu developers"
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the signatures' unions and forward references, in the parameter lists instead
# Links from the pages to the repository's files (tests, benchmarks) leave the documentation tree.
suppress_warnings = ["myst.xref_missing"]
html_theme = "alabaster"
