"""The notebooks in ``notebooks/``: jupytext percent scripts, paired with their executed copies.

Each notebook is written as ``notebooks/NN_name.py`` (jupytext percent format, the source) and
committed beside it as ``NN_name.ipynb``, executed with the full settings
(``python scripts/execute_notebooks.py``), so that it reads with the real answer on a code
host (notebooks/README.md).

* Fast checks of the committed files: every notebook has both files; the ``.ipynb`` holds the
  same cells as its ``.py`` (paired and not stale: ``jupytext --sync``); it was executed top to
  bottom with the full settings (a committed quick run fails), carries no error output and
  embeds its figures, stays small
  enough to read on a code host, and ends with its summary rendered from the results (a
  "What the numbers say" section whose text is a code cell's Markdown output). The quick switch
  ``DIFFVEH_NB_QUICK`` of the first code cell selects the full settings with ``0`` and rejects
  anything but ``0`` and ``1``.
* One slow test per notebook converts its ``.py`` in memory (jupytext) and executes it with
  nbclient in the quick mode (``DIFFVEH_NB_QUICK=1``), failing on any cell error; the committed
  files are never rewritten. Each takes up to a few minutes; they are skipped locally unless
  ``DIFFVEH_SLOW=1`` and run in CI (``CI=true``). The same with the full settings
  (``DIFFVEH_NB_QUICK=0``) is in the release tier (``DIFFVEH_SLOW=all``).

The kernel is this interpreter: a ``python3`` kernel spec pointing at ``sys.executable`` is
written to a temporary ``JUPYTER_PATH`` (searched before the user's and the system's kernel
folders), so a ``python3`` kernel registered elsewhere, e.g. for another Python without
diffveh, cannot be picked up by mistake. The notebooks import ``studies`` (the repository's
study scripts, not part of the installed package), so the kernel gets the repository root on
its ``PYTHONPATH``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK_DIR = ROOT / "notebooks"
STEMS = [
    "01_quick_start",
    "02_tyre_and_vehicle",
    "03_thesis_cases",
    "04_gradients",
    "05_setup_vs_skill",
]
#: Largest committed notebook [bytes] (outputs included).
MAX_BYTES = 1_500_000
#: Per-cell time limit of the executed notebooks [s].
CELL_TIMEOUT_S = 900
#: The heading of the closing section, whose numbers a code cell renders ("What the numbers
#: say", "What the gradients say").
SUMMARY_HEADING = re.compile(r"## What the \w+ say\n")


def _script(stem: str):
    """The notebook as jupytext reads its ``.py`` (no outputs)."""
    return jupytext.read(NOTEBOOK_DIR / f"{stem}.py")


def _committed(stem: str):
    return nbformat.read(NOTEBOOK_DIR / f"{stem}.ipynb", as_version=4)


def _code(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _text(outputs) -> str:
    return "".join(o.get("text", "") for o in outputs)


def _summary_cell(nb):
    """The code cell after the closing section's heading (its summary), checked to exist."""
    idx = [
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "markdown" and SUMMARY_HEADING.match(c.source)
    ]
    assert len(idx) == 1, f"{len(idx)} 'What the ... say' sections"
    cell = nb.cells[idx[0] + 1]
    assert cell.cell_type == "code", "the summary section does not start with a code cell"
    return cell


def _check_executed(stem: str, nb) -> None:
    """Executed top to bottom without errors, figures embedded, summary rendered."""
    code = _code(nb)
    assert code, f"{stem}: no code cells"
    assert all(c.execution_count for c in code), f"{stem}: a code cell was not executed"
    outputs = [o for c in code for o in c.outputs]
    errors = [o for o in outputs if o.output_type == "error"]
    assert not errors, f"{stem}: error output {errors[0].ename}: {errors[0].evalue}"
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{stem}: no figure"
    summary = _summary_cell(nb)
    rendered = "".join(o.get("data", {}).get("text/markdown", "") for o in summary.outputs)
    assert rendered.lstrip().startswith("* "), f"{stem}: no summary rendered"


def test_every_notebook_is_listed():
    assert sorted(p.stem for p in NOTEBOOK_DIR.glob("*.ipynb")) == STEMS
    assert sorted(p.stem for p in NOTEBOOK_DIR.glob("*.py")) == STEMS


@pytest.mark.parametrize("stem", STEMS)
def test_ipynb_is_paired_with_its_script(stem):
    """The committed ``.ipynb`` has exactly the ``.py``'s cells (``jupytext --sync`` is clean)."""
    script, nb = _script(stem), _committed(stem)
    assert nb.metadata["jupytext"]["formats"] == "ipynb,py:percent"
    assert script.metadata["jupytext"]["formats"] == "ipynb,py:percent"
    want = [(c.cell_type, c.source) for c in script.cells]
    have = [(c.cell_type, c.source) for c in nb.cells]
    stale = [i for i, (a, b) in enumerate(zip(want, have, strict=False)) if a != b]
    assert len(want) == len(have), f"{stem}: {len(have)} cells in the .ipynb, {len(want)} in .py"
    assert not stale, f"{stem}: cell {stale[0]} differs (run `jupytext --sync notebooks/*.py`)"


@pytest.mark.parametrize("stem", STEMS)
def test_committed_notebook_carries_its_outputs(stem):
    path = NOTEBOOK_DIR / f"{stem}.ipynb"
    assert path.stat().st_size < MAX_BYTES, f"{stem}: {path.stat().st_size} bytes"
    nb = _committed(stem)
    nbformat.validate(nb)
    code = _code(nb)
    counts = [c.execution_count for c in code]
    assert counts == list(range(1, len(code) + 1)), f"{stem}: not executed top to bottom"
    _check_executed(stem, nb)
    # the committed outputs are the real answer, not the quick run CI executes
    assert _text(code[0].outputs).strip() == "full settings", (
        f"{stem}: the committed outputs came from the quick settings; run "
        f"`python scripts/execute_notebooks.py {stem}`"
    )
    assert nb.cells[0].cell_type == "markdown" and nb.cells[-1].cell_type == "markdown"


def test_quick_switch():
    """The first code cell of every notebook: ``0`` selects the full settings, ``1`` and unset
    the quick ones, anything else is refused (one interpreter runs all five cells)."""
    cells = {}
    for stem in STEMS:  # the cell without its IPython magics (``%matplotlib inline``)
        lines = _code(_script(stem))[0].source.splitlines()
        cells[stem] = "\n".join(line for line in lines if not line.startswith("%"))
    program = """
import contextlib, io, json, os, sys
cells, out = json.loads(sys.stdin.read()), {}
for stem, src in cells.items():
    for value in (None, "1", "0", "yes"):
        if value is None:
            os.environ.pop("DIFFVEH_NB_QUICK", None)
        else:
            os.environ["DIFFVEH_NB_QUICK"] = value
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):
                exec(compile(src, stem, "exec"), {})
            out[f"{stem} {value}"] = buf.getvalue().strip()
        except ValueError as e:
            out[f"{stem} {value}"] = f"ValueError: {e}"
print(json.dumps(out))
"""
    env = dict(os.environ, PYTHONPATH=_pythonpath())
    run = subprocess.run(
        [sys.executable, "-c", program],
        input=json.dumps(cells),
        capture_output=True,
        text=True,
        cwd=NOTEBOOK_DIR,
        env=env,
        timeout=300,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    for stem in STEMS:
        assert out[f"{stem} None"] == "quick settings", stem
        assert out[f"{stem} 1"] == "quick settings", stem
        assert out[f"{stem} 0"] == "full settings", stem
        assert out[f"{stem} yes"].startswith("ValueError: DIFFVEH_NB_QUICK must be 0 or 1"), stem


def _pythonpath() -> str:
    """``PYTHONPATH`` with the repository root first (the notebooks import ``studies``)."""
    rest = os.environ.get("PYTHONPATH", "")
    return str(ROOT) + (os.pathsep + rest if rest else "")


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
    monkeypatch.setenv("PYTHONPATH", _pythonpath())
    return "python3"


@pytest.mark.parametrize(
    "quick",
    [
        pytest.param("1", id="quick", marks=pytest.mark.slow),  # the ci tier
        pytest.param("0", id="full", marks=pytest.mark.release),  # the release tier
    ],
)
@pytest.mark.parametrize("stem", STEMS)
def test_notebook_executes(stem, quick, this_interpreter_kernel, monkeypatch):
    monkeypatch.setenv("DIFFVEH_NB_QUICK", quick)
    nb = _script(stem)
    # an extra last cell reports which interpreter the kernel ran
    nb.cells.append(nbformat.v4.new_code_cell("import sys\n\nprint(sys.executable)"))
    client = NotebookClient(
        nb,
        kernel_name=this_interpreter_kernel,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    _check_executed(stem, nb)
    code = _code(nb)
    # the kernel was this interpreter, and the notebook chose the settings asked for
    assert _text(code[0].outputs).strip() == ("quick settings" if quick == "1" else "full settings")
    ran = _text(code[-1].outputs).strip()
    assert Path(ran) == Path(sys.executable), ran
