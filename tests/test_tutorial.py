"""The tutorial notebook (docs/tutorial.ipynb) runs from top to bottom in a fresh kernel, and it
is committed without outputs (what a reader opens is what the code makes now)."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"


def test_the_notebook_is_committed_without_outputs():
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def test_the_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "tutorial: 12 geometries" in text            # the run's summary line
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(figures) == 2                              # the two figures were drawn
    tables = [o for o in outputs if "text/html" in o.get("data", {})]
    assert len(tables) >= 3                               # pandas and DuckDB answers
