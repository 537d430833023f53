"""Sphinx configuration (MyST Markdown, as in SB3's docs)."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

with open(os.path.join(os.path.dirname(__file__), "..", "sb3_kfac", "version.txt")) as file:
    release = file.read().strip()

project = "sb3_kfac"
author = "sb3_kfac developers"
copyright = "2026, sb3_kfac developers"
version = release

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.viewcode", "sphinx.ext.mathjax"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 2  # results.md links its summary to its sections
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "results/*.md"]  # tables that report.py writes for the pages to include
autodoc_member_order = "bysource"
autodoc_typehints = "description"

try:
    import sphinx_rtd_theme  # noqa: F401

    html_theme = "sphinx_rtd_theme"
except ImportError:
    html_theme = "alabaster"
