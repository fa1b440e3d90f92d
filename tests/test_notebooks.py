"""Every notebook in notebooks/ executes (nbclient, kernel python3) and is stored output-free.

With ``PLATVIB_EXECUTED_NOTEBOOKS=DIR`` set (``.ci/run`` sets it), a notebook that executes
without an error is also written to DIR with its outputs, and the manual's build
(docs/conf.py) renders that copy instead of executing the same notebook a second time; the
copy carries a hash of the notebook's code so that a stale one is never used.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def test_the_paper_reproduction_notebook_exists():
    assert any(p.name == "01_paper_reproduction.ipynb" for p in NOTEBOOKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: cell {i} has outputs (strip them)"
            assert cell.execution_count is None, f"{path.name}: cell {i} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
@pytest.mark.slow
def test_notebook_executes(path, tmp_path, monkeypatch):
    from nbclient import NotebookClient

    executed = os.environ.get("PLATVIB_EXECUTED_NOTEBOOKS")
    if executed:
        # the inline backend, as the manual's build runs them: the copy has its figures
        monkeypatch.delenv("MPLBACKEND", raising=False)
    else:
        monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    source_hash = hashlib.sha256(path.read_bytes()).hexdigest()
    # run in a scratch directory: whatever a notebook writes stays out of the checkout
    client = NotebookClient(
        nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if out.output_type == "error"
    ]
    assert not errors
    if executed:
        nb.metadata["platvib_source_sha256"] = source_hash
        target = Path(executed)
        target.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, target / path.name)
