"""examples/quickstart.ipynb, executed as Jupyter executes it: nbclient, a real IPython kernel
(ipykernel), every cell in order, from an empty folder that is not the checkout. The wheel's
own run of it (the notebook against an installed package) is in tests/e2e/test_wheel.py."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "quickstart.ipynb"


def execute_notebook(cwd: Path, *, kernel_name: str = "python3", timeout: float = 600) -> nbformat.NotebookNode:
    """Run every cell of the quickstart notebook in a fresh kernel with ``cwd`` as its folder;
    the executed notebook (outputs filled in). A cell that raises fails with its traceback."""
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        notebook, timeout=timeout, kernel_name=kernel_name, resources={"metadata": {"path": str(cwd)}}
    )
    client.execute()
    return notebook


def outputs_text(notebook: nbformat.NotebookNode) -> str:
    parts = []
    for cell in notebook.cells:
        for output in cell.get("outputs", []):
            parts.append(output.get("text", ""))
            parts.append(output.get("data", {}).get("text/plain", ""))
    return "\n".join(parts)


@pytest.mark.slow
def test_quickstart_notebook_runs_in_a_jupyter_kernel(tmp_path):
    notebook = execute_notebook(tmp_path)
    text = outputs_text(notebook)
    assert "RunRecord(scenario='paper-s1', status='completed', rows=5001, in memory)" in text
    assert any("image/png" in o.get("data", {}) for c in notebook.cells for o in c.get("outputs", []))
    assert "rmse_e_theta" in text and "lqr" in text
    # the one folder it writes is the one it asks for, in its own folder
    assert sorted(os.listdir(tmp_path)) == ["results"]
    assert (tmp_path / "results" / "quickstart-lqr" / "timeseries.csv").is_file()
