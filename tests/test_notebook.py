"""docs/notebook.ipynb, the Python API's tour, runs from top to bottom on this checkout's milrig
(nbclient, a fresh kernel of this interpreter), and its committed outputs are those of a run."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "docs" / "notebook.ipynb"
SRC = str(Path(__import__("milrig").__file__).resolve().parents[1])


def test_the_notebook_runs_and_shows_what_it_says(tmp_path, monkeypatch):
    committed = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in committed.cells if c.cell_type == "code"]
    assert all(c.outputs or c.source.startswith("%matplotlib") for c in code), \
        "commit the notebook executed (its outputs shown on GitHub)"
    # the kernel imports the milrig this test imports (not another installed one)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [SRC, *filter(None, [os.environ.get("PYTHONPATH")])]))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(nb, kernel_name="python3", timeout=600,
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = sum("image/png" in o.get("data", {}) for o in outputs)
    assert pngs >= 3, "the figures are drawn inline"
    html = "".join(o.get("data", {}).get("text/html", "") for o in outputs)
    assert "RunResult" in html and "IdentifyResult" in html and "rms_total" in html
    text = "".join(o.get("text", "") for o in outputs)
    assert "did you mean 'sim.duration'?" in text
    assert "two_step_better" in text
