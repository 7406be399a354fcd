"""Sphinx configuration: MyST Markdown pages, the API from numpydoc docstrings, the
command-line reference generated from rtplan's own parser (sphinx-argparse)."""

import rtplan

project = "rtplan"
author = "the rtplan developers"
copyright = "2026, the rtplan developers"
version = release = rtplan.__version__

extensions = [
    "myst_parser",              # the pages are Markdown, as the README is
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",                 # the docstrings' Parameters / Returns sections
    "sphinxarg.ext",            # the CLI reference, from rtplan.cli.main.full_parser
]
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_theme_options = {"description": "exact planning and model checking for reminiscence "
                                     "therapy", "fixed_sidebar": True,
                      "page_width": "1240px"}
html_static_path: list[str] = []
numpydoc_show_class_members = False     # members are listed by autodoc's :members:
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"              # the numpydoc sections give the types
nitpicky = False
