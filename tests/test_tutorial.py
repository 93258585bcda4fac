"""diagrams/tutorial.ipynb runs end to end (issue 14, item 4), and is kept without outputs."""

import json
from pathlib import Path

import nbclient
import nbformat

import drake_mm

NOTEBOOK = Path(__file__).parents[1] / "diagrams" / "tutorial.ipynb"


def test_notebook_is_stored_without_outputs():
    raw = json.loads(NOTEBOOK.read_text())
    code = [c for c in raw["cells"] if c["cell_type"] == "code"]
    assert len(code) >= 8
    assert all(c["outputs"] == [] and c["execution_count"] is None for c in code)


def test_notebook_runs_end_to_end(tmp_path, monkeypatch):
    # The kernel imports the drake_mm under test (a checkout or the installed wheel), as this process does.
    monkeypatch.setenv("PYTHONPATH", str(Path(drake_mm.__file__).parents[1]))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()   # raises CellExecutionError on the first failing cell
    text, images, pages = [], 0, 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out["output_type"] != "error", out
            text.append(out.get("text", ""))
            data = out.get("data", {})
            images += "image/png" in data
            pages += "srcdoc" in data.get("text/html", "")
    text = "".join(text)
    assert "S(q), configuration kinematic model" in text and "M[2,2]" in text   # the closed form
    assert "A^T S = [[0. 0. 0. 0.]]" in text and "|B - J S| = 0.0" in text
    assert "status ok" in text and "K0 = [64.0, 64.0, 64.0]: ok" in text
    assert images >= 3 and pages == 1
    out = tmp_path / "out" / "tutorial"
    assert (out / "paper" / "replay.html").exists() and (out / "compare" / "overview.png").exists()
    assert (out / "sweep" / "results.csv").exists()
