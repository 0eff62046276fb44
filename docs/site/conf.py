"""Sphinx configuration of the pbc-bond documentation site (built by ``.ci/docs OUTDIR``).

Sphinx with numpydoc and the PyData theme: the docstrings are numpy-style already, autodoc
reads them from the code, and the reference looks like SciPy's and PyBaMM's.  myst-nb reads the
guides (Markdown) and renders the notebooks from their stored outputs (no execution).
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "pbc-bond"
author = "pbc-bond developers"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc", "myst_nb", "pbc_api"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "_ext"]
nb_execution_mode = "off"          # notebooks are rendered from their stored outputs
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_validation_checks: set = set()
html_theme = "pydata_sphinx_theme"
html_title = "pbc-bond"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
