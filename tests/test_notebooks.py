"""The tutorials in docs/tutorials/ run: each notebook is executed top to bottom by nbclient in a
kernel of this interpreter (its kernel spec written for the test, so no Jupyter set-up is needed),
and every committed notebook is stored without outputs or execution counts."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TUTORIALS = ROOT / "docs" / "tutorials"
NOTEBOOKS = sorted(TUTORIALS.glob("*.ipynb"))
# every notebook runs in the default suite, so CI executes them all (kernel CPU: the first hour
# about 7 s, the two that train about 20 s each, the study's reading about 13 s); a notebook put
# here runs only under -m slow
SLOW: set[str] = set()
TIMEOUT_S = 300  # per cell: a cell that hangs fails instead of stalling the suite
CPU_LIMIT_S = 60  # "under a minute": the kernel's CPU time, which the load of the machine leaves alone
CPU_CELL = (
    "import resource\n"
    "print(sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)"
    " for f in ('ru_utime', 'ru_stime')))"
)


def _params():
    return [
        pytest.param(path, id=path.stem, marks=[pytest.mark.slow] if path.name in SLOW else [])
        for path in NOTEBOOKS
    ]


@pytest.fixture(scope="module")
def kernel_dirs(tmp_path_factory) -> Path:
    """A kernel spec naming this interpreter (the venv's python), whatever Jupyter has installed."""
    folder = tmp_path_factory.mktemp("kernels")
    spec = folder / "hybrid-test"
    spec.mkdir()
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "hybrid (tests)", "language": "python"}), encoding="utf-8"
    )
    return folder


def test_the_tutorials_are_there():
    assert {path.name for path in NOTEBOOKS} >= {
        "01-first-hour.ipynb",
        "02-train-and-validate.ipynb",
        "03-bring-your-own-policy.ipynb",
        "04-reading-the-study.ipynb",
    }


@pytest.mark.parametrize("path", _params())
def test_notebook_runs(path: Path, kernel_dirs: Path, monkeypatch):
    nbclient = pytest.importorskip("nbclient", reason="the dev extra's nbclient runs the notebooks")
    pytest.importorskip("ipykernel", reason="the dev extra's ipykernel is the notebooks' kernel")
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # the kernel inherits it: one thread on shared cores
    notebook = nbformat.read(path, as_version=4)
    manager = KernelManager(
        kernel_name="hybrid-test", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernel_dirs)])
    )
    client = nbclient.NotebookClient(
        notebook, km=manager, timeout=TIMEOUT_S, resources={"metadata": {"path": str(path.parent)}}
    )
    # a last cell, the test's own: the kernel's CPU seconds (its threads and children included)
    notebook.cells.append(nbformat.v4.new_code_cell(CPU_CELL))
    client.execute()  # a failing cell raises CellExecutionError with its traceback
    errors = [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if output.get("output_type") == "error"
    ]
    assert not errors
    assert all(cell.execution_count for cell in notebook.cells if cell.cell_type == "code" and cell.source)
    seconds = float(notebook.cells[-1].outputs[0]["text"])
    assert seconds < CPU_LIMIT_S, f"{path.name} took {seconds:.0f} s of CPU"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_notebooks_have_no_outputs(path: Path):
    import nbformat

    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for number, cell in enumerate(notebook.cells, 1):
        if cell.cell_type != "code":
            continue
        assert cell.get("outputs") == [], f"{path.name}, cell {number}: clear its outputs before committing"
        assert cell.get("execution_count") is None, f"{path.name}, cell {number}: clear its execution count"


def test_every_notebook_is_linked_from_the_docs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    index = (TUTORIALS / "README.md").read_text(encoding="utf-8")
    assert "docs/tutorials/" in readme
    for path in NOTEBOOKS:
        assert path.name in index, f"docs/tutorials/README.md does not link {path.name}"
