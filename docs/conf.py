"""Sphinx configuration of the platvib manual.

Build: ``pip install -e ".[docs]" && sphinx-build -W --keep-going -b html docs docs/_build/html``.
Nothing is fetched at build time (no intersphinx inventories, no CDN assets); the notebooks
are executed during the build (myst-nb) and a notebook that raises fails it.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS / "_ext"))

# The notebooks' kernels inherit this process's environment: with MPLBACKEND=Agg (as CI and
# the tests set it) a figure is drawn but never shown, and the pages would have no plots.
# Unset, the kernel uses its inline backend, and this process (headless) matplotlib's Agg.
os.environ.pop("MPLBACKEND", None)
# ... and import platvib from the tree being documented, installed or not
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
)

import platvib  # noqa: E402

project = "platvib"
author = "the platvib authors"
copyright = "the platvib authors"
version = release = platvib.__version__

extensions = [
    "myst_nb",  # Markdown pages (MyST) and the notebooks, executed at build time
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # Google-style docstrings
    "apiref",  # docs/_ext/apiref.py: one API page per public module, found by walking the package
    "cliref",  # docs/_ext/cliref.py: the command-line reference from the argparse parsers
    "docstrings",  # docs/_ext/docstrings.py: the house style of docstrings (bars, constants)
]

exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints", "README.md"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# --- the notebooks: notebooks/*.ipynb are copied beside the pages and executed ------------
# They are stored without outputs (tests/test_notebooks.py); every build executes each one
# afresh, in a scratch directory (whatever it writes stays out of the checkout), and a cell
# that raises, or one that runs past the timeout, fails the build. The one exception: with
# PLATVIB_EXECUTED_NOTEBOOKS set (CI), a copy the test suite executed from the same notebook
# (same hash, no error) is rendered as it is, so CI runs each notebook once, not twice.
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_in_temp = True
nb_execution_show_tb = True
nb_merge_streams = True


def _executed_copy(source: Path) -> bytes | None:
    """The test suite's executed copy of ``source`` (``PLATVIB_EXECUTED_NOTEBOOKS``), if it
    was made from this very notebook, marked so that myst-nb renders it without executing."""
    folder = os.environ.get("PLATVIB_EXECUTED_NOTEBOOKS")
    if not folder or not (Path(folder) / source.name).is_file():
        return None
    import nbformat

    nb = nbformat.read(Path(folder) / source.name, as_version=4)
    if nb.metadata.get("platvib_source_sha256") != hashlib.sha256(source.read_bytes()).hexdigest():
        return None
    if any(o.output_type == "error" for c in nb.cells if c.cell_type == "code" for o in c.outputs):
        return None
    nb.metadata["mystnb"] = {"execution_mode": "off"}
    return nbformat.writes(nb).encode()


def _copy_notebooks(app) -> None:
    target = DOCS / "notebooks"
    target.mkdir(exist_ok=True)
    sources = sorted((ROOT / "notebooks").glob("*.ipynb"))
    names = {p.name for p in sources}
    for stale in target.glob("*.ipynb"):
        if stale.name not in names:
            stale.unlink()
    for source in sources:
        copy = target / source.name
        content = _executed_copy(source) or source.read_bytes()
        if not copy.exists() or copy.read_bytes() != content:
            copy.write_bytes(content)


# flags are written --name: no "smart" en dashes (or curly quotes) in the help text and pages
smartquotes = False

# --- Markdown ---------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# --- the API reference --------------------------------------------------------------------
autodoc_default_options = {"show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# --- HTML ---------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"platvib {release}"
html_static_path: list[str] = []


def setup(app):
    app.connect("builder-inited", _copy_notebooks)
