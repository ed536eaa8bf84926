"""examples/quickstart.ipynb runs headless: its code cells executed in order, in one namespace,
from the repository root, as a Jupyter kernel would (no Jupyter needed)."""

import json
import os
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "quickstart.ipynb"


@pytest.mark.slow
def test_quickstart_notebook_runs(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    notebook = json.loads(NOTEBOOK.read_text(encoding="utf-8"))
    assert notebook["nbformat"] == 4
    cells = ["".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code"]
    assert len(cells) >= 3
    # from a copy of the layout the notebook expects: the scenarios, results under tmp_path
    (tmp_path / "scenarios").symlink_to(NOTEBOOK.parent.parent / "scenarios")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__main__"}
    for source in cells:
        exec(compile(source, str(NOTEBOOK), "exec"), namespace)  # noqa: S102 - the notebook is ours
    assert isinstance(namespace["fig"], Figure) and len(namespace["fig"].axes) == 2
    assert namespace["run"].status == "completed"
    assert [r.status for r in namespace["study"].records] == ["completed", "completed"]
    assert (tmp_path / "results" / "quickstart" / "comparison" / "report.html").is_file()
    assert os.path.samefile(namespace["REPO"], tmp_path)
