"""Runs every notebook in notebooks/ with nbclient in short mode (DRAKE_GRASP_TEST_MODE=1), and checks the
committed notebooks are what ``notebooks/make_notebooks.py`` writes (outputs cleared).

The kernel is this interpreter (a kernelspec written to a temporary JUPYTER_PATH), so the test works in a fresh
venv with ipykernel from the ``test`` extra and ignores any user-level "python3" kernelspec. A first cell turns
DeprecationWarnings raised from notebook code, drake_grasp or pydrake into errors.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))  # conftest.py marks every test here notebook and slow
KERNEL = "drake-grasp-test"
WARNINGS_CELL = """\
import warnings
for _module in ("__main__", "drake_grasp", "pydrake"):
    warnings.filterwarnings("error", category=DeprecationWarning, module=_module)
import matplotlib
matplotlib.use("Agg")"""


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "drake_grasp test",
        "language": "python",
    }))
    return root


def test_notebooks_exist():
    names = {p.name for p in NOTEBOOKS}
    assert len(NOTEBOOKS) >= 4, names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{path.name}: clear the outputs"


def test_committed_notebooks_equal_the_generator(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_notebooks", NOTEBOOK_DIR / "make_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    written = module.main(tmp_path)
    assert sorted(p.name for p in written) == [p.name for p in NOTEBOOKS]
    for path in written:
        assert path.read_text() == (NOTEBOOK_DIR / path.name).read_text(), (
            f"{path.name} differs from what make_notebooks.py writes: run python notebooks/make_notebooks.py")


def test_notebooks_use_the_public_api_only():
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
        assert "_objects" not in code and "._" not in code.replace("__", ""), path.name
        for line in code.splitlines():
            if line.startswith(("from drake_grasp", "import drake_grasp")):
                assert " _" not in line and "._" not in line, (path.name, line)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, kernel_env, tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_env))
    monkeypatch.setenv("DRAKE_GRASP_TEST_MODE", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    nb.cells.insert(0, nbformat.v4.new_code_cell(WARNINGS_CELL))
    nb.cells[0].id = "test-warnings"
    client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=300,
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
