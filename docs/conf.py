"""Sphinx configuration of the jaxdipole documentation site.

    pip install -e '.[docs]' && sphinx-build -W -b html docs docs/_build/html

Sphinx with myst-nb: the pages are the Markdown files of this folder (myst-parser reads
them as they are, so the repository's docs stay readable on their own), the tutorials are
jupytext percent-format scripts in tutorials/ that myst-nb executes at every build (a
tutorial that fails fails the build), and the API reference is one page per name of
``jaxdipole.__all__``, written here from the package before Sphinx reads the sources and
rendered by autodoc from the docstrings. The furo theme.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
# the tutorials' kernels inherit this: their figures are drawn inline into the pages
os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"

from api_pages import write_api_pages  # noqa: E402

import jaxdipole  # noqa: E402

project = "jaxdipole"
author = "the jaxdipole developers"
release = version = jaxdipole.__version__
copyright = "2026, the jaxdipole developers (MIT license)"

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]
# the docstrings are numpydoc (Parameters / Returns); tests/test_api_docs.py checks them
napoleon_google_docstring = False
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
nb_custom_formats = {".py": ["jupytext.reads", {"fmt": "py:percent"}]}
nb_execution_mode = "force"
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

exclude_patterns = ["_build", "_ext", "conf.py", "Thumbs.db", ".DS_Store"]
# pages of the repository that link to files outside this folder (source files, the
# benchmarks' README): their links are checked by tests/test_docs_links.py instead
suppress_warnings = ["myst.xref_missing"]

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_type_aliases = {"ArrayLike": "jax.typing.ArrayLike"}
autodoc_default_options = {"members": True, "undoc-members": False}

html_theme = "furo"
html_title = f"jaxdipole {release}"
html_static_path: list[str] = []

write_api_pages(HERE / "api", jaxdipole)
