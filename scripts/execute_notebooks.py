"""Execute the notebooks with their full settings and write the committed ``.ipynb`` files.

    python scripts/execute_notebooks.py [01_quick_start ...] [--quick]

Each ``notebooks/NN_name.py`` (the jupytext source) is converted in memory, executed top to
bottom with nbclient in ``notebooks/`` (``DIFFVEH_NB_QUICK=0``: the full settings, what the
committed files show; ``--quick`` for a look at the quick ones, which ``tests/test_notebooks.py``
then refuses as committed outputs) on a ``python3`` kernel running this interpreter, and
written to ``NN_name.ipynb`` atomically (a temporary file renamed over it, only once the whole
notebook ran without error: a failing cell leaves the committed file as it was). Names not
given run all five. The full settings take about half an hour on a 2-core CPU
(notebooks/README.md gives the times per notebook).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import jupytext
import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
CELL_TIMEOUT_S = 3600


def _kernel_dir(tmp: Path) -> str:
    """A ``python3`` kernel spec running ``sys.executable`` (first on ``JUPYTER_PATH``)."""
    spec = tmp / "kernels" / "python3"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    kernel = {"argv": argv, "display_name": "Python 3 (diffveh)", "language": "python"}
    (spec / "kernel.json").write_text(json.dumps(kernel), encoding="utf-8")
    return str(tmp)


def execute(stem: str) -> float:
    """Run one notebook and write its ``.ipynb``; returns the wall time [s]."""
    nb = jupytext.read(NOTEBOOKS / f"{stem}.py")
    # as jupytext writes a paired .ipynb: without the text representation of the .py
    nb.metadata.get("jupytext", {}).pop("text_representation", None)
    start = time.perf_counter()
    client = NotebookClient(
        nb,
        kernel_name="python3",
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    elapsed = time.perf_counter() - start
    target = NOTEBOOKS / f"{stem}.ipynb"
    fd, tmp = tempfile.mkstemp(dir=NOTEBOOKS, prefix=f".{stem}.", suffix=".ipynb")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            nbformat.write(nb, f)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return elapsed


def main(argv=None) -> int:
    stems = sorted(p.stem for p in NOTEBOOKS.glob("[0-9][0-9]_*.py"))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"notebooks to run (default all: {stems})")
    parser.add_argument("--quick", action="store_true", help="the quick settings instead")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(stems))
    if unknown:
        parser.error(f"unknown notebook {', '.join(unknown)}: expected some of {stems}")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["JUPYTER_PATH"] = _kernel_dir(Path(tmp))
        os.environ["DIFFVEH_NB_QUICK"] = "1" if args.quick else "0"
        rest = os.environ.get("PYTHONPATH", "")  # the notebooks import studies/
        os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + rest if rest else "")
        for stem in args.names or stems:
            print(f"{stem}: running ...", flush=True)
            print(f"{stem}: {execute(stem):.0f} s, written", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
