"""Sphinx configuration of the pendubot documentation (``make docs`` -> ``build/docs/``).

Why Sphinx: the docstrings are numpydoc, which Sphinx renders natively through the numpydoc
extension (the format's reference implementation, kept by the NumPy developers); MyST lets the
task pages be Markdown.  The theme, furo, ships its fonts and scripts with the package, so the
built site loads nothing from the network (``tests/test_docs.py`` checks that).
"""

from __future__ import annotations

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
# The package is imported from this tree even when it is not installed (e.g. a fresh clone).
sys.path.insert(0, str(ROOT / "src"))

import pendubot  # noqa: E402

project = "pendubot"
author = "the pendubot developers"
copyright = "the pendubot developers"  # noqa: A001 (Sphinx's name)
version = release = pendubot.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]
templates_path: list[str] = []

# MyST: heading anchors so that pages can link to a section (e.g. corrections.md#correction-2).
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence", "deflist"]

# autodoc / numpydoc: members in source order; numpydoc renders the Parameters/Returns sections.
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # the numpydoc sections carry the types, with shapes and units
autodoc_default_options = {"members": True}
numpydoc_show_class_members = False  # autodoc lists the members; no duplicate autosummary tables
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "furo"
html_title = f"pendubot {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
