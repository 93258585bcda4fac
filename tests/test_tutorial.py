"""The notebooks (diagrams/tutorial.ipynb: the paper; diagrams/own_robot.ipynb: a URDF of your own) run end
to end and are kept without outputs."""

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


OWN_ROBOT = Path(__file__).parents[1] / "diagrams" / "own_robot.ipynb"


def test_own_robot_notebook_is_stored_without_outputs():
    code = [c for c in json.loads(OWN_ROBOT.read_text())["cells"] if c["cell_type"] == "code"]
    assert len(code) >= 5 and all(c["outputs"] == [] and c["execution_count"] is None for c in code)


def test_own_robot_notebook_models_and_runs_a_urdf_written_in_it(tmp_path, monkeypatch):
    """The bring-your-own-robot notebook: a URDF written in a cell, its model (AᵀS = 0), a closed loop that
    converges, the plots and the replay inline."""
    monkeypatch.setenv("PYTHONPATH", str(Path(drake_mm.__file__).parents[1]))
    nb = nbformat.read(OWN_ROBOT, as_version=4)
    nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [out for cell in nb.cells for out in cell.get("outputs", [])]
    assert not [o for o in outputs if o["output_type"] == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert "n = 6 coordinates, k = 1 constraint, m = 5 actuators" in text
    assert "A^T S = [[0. 0. 0. 0. 0.]]" in text
    final = float(text.split("final |r~| = ")[1].split()[0])
    assert "status ok" in text and final < 1e-6
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 1
    assert sum("srcdoc" in o.get("data", {}).get("text/html", "") for o in outputs) == 1
    out = tmp_path / "out" / "own_robot"
    assert (out / "my_robot" / "my_robot.urdf").is_file() and (out / "reach" / "replay.html").is_file()
