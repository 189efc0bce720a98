"""The notebooks run end to end with a tiny budget (parameters injected papermill-style after the parameters cell)."""

import os

import pytest

nbformat = pytest.importorskip("nbformat", reason="the notebook tests need nbformat: pip install nbclient nbformat ipykernel")
nbclient = pytest.importorskip("nbclient", reason="the notebook tests need nbclient: pip install nbclient nbformat ipykernel")
pytest.importorskip("ipykernel", reason="the notebook tests need a Python kernel: pip install ipykernel")

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "notebooks")
TINY = {"BUDGET": 640, "N_ENVS": 8, "NUM_THREADS": 1}


def execute(name, folder, **parameters):
    """Run ``notebooks/<name>`` in ``folder`` with ``parameters`` set in a cell after its ``parameters`` cell."""
    nb = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
    tagged = [i for i, cell in enumerate(nb.cells) if "parameters" in cell.metadata.get("tags", [])]
    first_code = next(i for i, cell in enumerate(nb.cells) if cell.cell_type == "code")
    assert tagged == [first_code], f"{name}: the first code cell, and only it, must be tagged 'parameters'"
    defined = {line.split("=")[0].strip() for line in nb.cells[first_code].source.splitlines() if "=" in line}
    assert {"BUDGET", "LOG_FOLDER"} <= defined and set(parameters) <= defined, f"{name} defines {sorted(defined)}"
    source = "\n".join(f"{key} = {value!r}" for key, value in parameters.items())
    injected = nbformat.v4.new_code_cell(source, metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(first_code + 1, injected)
    # the kernel starts with one thread per library, as the tests do (the machine's cores are shared)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(folder)}})
    client.execute(env=env)  # raises CellExecutionError, with the cell and its traceback, where a cell fails
    errors = [out for cell in nb.cells for out in cell.get("outputs", []) if out.output_type == "error"]
    assert not errors, errors
    return nb


def images(nb, mime):
    return [out for cell in nb.cells for out in cell.get("outputs", []) if mime in out.get("data", {})]


def test_quickstart_trains_evaluates_and_plots(tmp_path):
    parameters = {**TINY, "LOG_FOLDER": "logs", "EVAL_FREQ": 320, "EVAL_EPISODES": 4}
    nb = execute("quickstart.ipynb", tmp_path, **parameters)
    run = tmp_path / "logs" / "bepal" / "pp_1"
    assert (run / "pp.zip").is_file() and (run / "evaluations.npz").is_file()
    assert (tmp_path / "curves.png").stat().st_size > 0 and (tmp_path / "curves.pdf").is_file()
    assert (tmp_path / "pp.gif").read_bytes()[:6] == b"GIF89a"
    assert len(images(nb, "image/png")) == 1 and len(images(nb, "image/gif")) == 1
    text = "".join(out.get("text", "") for cell in nb.cells for out in cell.get("outputs", []))
    assert "steps to capture:" in text and "over 4 episodes" in text


def test_beliefs_draws_and_correlates(tmp_path):
    nb = execute("beliefs.ipynb", tmp_path, **TINY, LOG_FOLDER="logs", N_EPISODES=4, OUTPUT="pictures")
    assert (tmp_path / "logs" / "bepal" / "pp_1" / "pp.zip").is_file()
    pictures = tmp_path / "pictures"
    assert (pictures / "beliefs.gif").read_bytes()[:6] == b"GIF89a" and (pictures / "step_000.png").is_file()
    assert (pictures / "scatter.png").stat().st_size > 0 and len((pictures / "scatter.csv").read_text().splitlines()) == 5
    assert len(images(nb, "image/png")) == 2  # a step of Figure 4 and the scatter plot, inline
