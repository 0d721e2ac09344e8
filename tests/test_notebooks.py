"""The notebooks in ``notebooks/``: committed with their outputs, and executable top to bottom.

* Fast checks of the committed files: every notebook is there, every code cell has been
  executed in order and carries no error output, figures are embedded, and the file stays
  small enough to read on a code host.
* One slow test per notebook executes it with nbclient *in memory* (the committed file, with
  its outputs, is not touched) with the small settings (``DIFFVEH_NB_SMALL=1``) and fails on
  any cell error. Each takes up to about three minutes; they are skipped locally unless
  ``DIFFVEH_SLOW=1`` and run in CI (``CI=true``).

The kernel is this interpreter: a ``python3`` kernel spec pointing at ``sys.executable`` is
written to a temporary ``JUPYTER_PATH`` (searched before the user's and the system's kernel
folders), so a ``python3`` kernel registered elsewhere, e.g. for another Python without
diffveh, cannot be picked up by mistake.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = [
    "01_quick_start.ipynb",
    "02_tyre_and_vehicle.ipynb",
    "03_thesis_cases.ipynb",
    "04_gradients.ipynb",
    "05_setup_vs_skill.ipynb",
]
#: Largest committed notebook [bytes] (outputs included).
MAX_BYTES = 1_500_000
#: Per-cell time limit of the executed notebooks [s].
CELL_TIMEOUT_S = 900


def _read(name: str):
    return nbformat.read(NOTEBOOK_DIR / name, as_version=4)


def test_every_notebook_is_listed():
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == NOTEBOOKS


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_committed_notebook_carries_its_outputs(name):
    path = NOTEBOOK_DIR / name
    assert path.stat().st_size < MAX_BYTES, f"{name}: {path.stat().st_size} bytes"
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{name}: no code cells"
    counts = [c.execution_count for c in code]
    assert counts == list(range(1, len(code) + 1)), f"{name}: not executed top to bottom"
    outputs = [o for c in code for o in c.outputs]
    errors = [o for o in outputs if o.output_type == "error"]
    assert not errors, f"{name}: error output {errors[0].ename}: {errors[0].evalue}"
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{name}: no figure"
    assert nb.cells[0].cell_type == "markdown" and nb.cells[-1].cell_type == "markdown"
    assert "(to be written" not in nb.cells[-1].source, f"{name}: summary missing"


@pytest.fixture
def this_interpreter_kernel(tmp_path, monkeypatch):
    """A ``python3`` kernel spec that runs ``sys.executable`` (see the module docstring)."""
    spec_dir = tmp_path / "kernels" / "python3"
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (test interpreter)",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    return "python3"


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes(name, this_interpreter_kernel, monkeypatch):
    monkeypatch.setenv("DIFFVEH_NB_SMALL", "1")
    nb = _read(name)
    # an extra last cell reports which interpreter the kernel ran
    nb.cells.append(nbformat.v4.new_code_cell("import sys\n\nprint(sys.executable)"))
    client = NotebookClient(
        nb,
        kernel_name=this_interpreter_kernel,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{name}: no figure"
    # the kernel was this interpreter, and the notebook chose its small settings
    assert "small settings" in "".join(o.get("text", "") for o in code[0].outputs)
    ran = "".join(o.get("text", "") for o in code[-1].outputs).strip()
    assert Path(ran) == Path(sys.executable), ran
