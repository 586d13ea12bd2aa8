"""Sphinx configuration of pymunkbed's documentation (MyST Markdown, autodoc, sphinx-click).

Build: ``pip install '.[docs]'`` then ``sphinx-build -W -b html docs docs/_build/html``.
The scenario reference is written from the schema at each build (:mod:`pymunkbed.scenario.reference`),
so it cannot drift from what ``load_scenario`` reads.
"""

from __future__ import annotations

from pathlib import Path

import pymunkbed
from pymunkbed.scenario import reference

project = "pymunkbed"
author = "the pymunkbed developers"
copyright = "2026, the pymunkbed developers"
release = version = pymunkbed.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax", "sphinx_click"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]
html_theme = "alabaster"
html_title = f"pymunkbed {release}"
html_static_path: list[str] = []
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False}
# The docstrings cross-reference freely; an unresolved name is not an error of the docs.
nitpicky = False
suppress_warnings = ["myst.xref_missing"]


def _write_reference(app) -> None:
    out = Path(app.srcdir) / "_generated"
    out.mkdir(exist_ok=True)
    text = reference.markdown()
    target = out / "scenario_keys.md"
    if not target.exists() or target.read_text() != text:  # unchanged: Sphinx keeps its cache
        target.write_text(text)


def setup(app):
    app.connect("builder-inited", _write_reference)
