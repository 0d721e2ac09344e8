"""The package's layering (README "Layout"): a module imports only its own layer and those
below it, and no two modules import each other in a cycle.

numerics <- model <- driving <- sim <- io <- plot <- optimise <- cli. The test reads every
import statement (also those inside functions; ``if TYPE_CHECKING:`` blocks are exempt, they
never run) with :mod:`ast`, so a violation anywhere in a module fails it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("numerics", "model", "driving", "sim", "io", "plot", "optimise", "cli")
#: Root modules outside the layers: the public API (re-exports) and an entry-point alias.
ROOT_MODULES = {"diffveh"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] == "optimise":
        return LAYERS.index("optimise")
    if parts[0] == "diffveh" and len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return None


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def imports_of(path: Path) -> set[str]:
    """Every diffveh / optimise module ``path`` imports (``from a import b`` counts ``a.b``
    when ``a.b`` is a module, else ``a``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: set[str] = set()

    def visit(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                out.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                for a in child.names:
                    full = f"{child.module}.{a.name}"
                    out.add(full if full in MODULES else child.module)
            visit(child)

    visit(tree)
    return {m for m in out if m.split(".")[0] in {"diffveh", "optimise"}}


FILES = sorted([*(ROOT / "diffveh").rglob("*.py"), *(ROOT / "optimise").rglob("*.py")])
MODULES = {_module_name(p) for p in FILES}
GRAPH = {_module_name(p): imports_of(p) for p in FILES}


def test_every_library_module_has_a_layer():
    unplaced = sorted(m for m in MODULES if _layer(m) is None and m not in ROOT_MODULES)
    assert not unplaced, f"modules outside the layers {LAYERS}: {unplaced}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m not in ROOT_MODULES))
def test_no_import_of_a_higher_layer(module):
    own = _layer(module)
    bad = sorted(
        dep
        for dep in GRAPH[module]
        if dep in ROOT_MODULES or (_layer(dep) is not None and _layer(dep) > own)
    )
    assert not bad, f"{module} (layer {LAYERS[own]}) imports a higher layer: {bad}"


def test_no_import_cycle():
    graph = {m: {d for d in deps if d in GRAPH and d != m} for m, deps in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycle = [*stack[stack.index(d) :], d]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if d not in state:
                dfs(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m)


def test_the_check_sees_a_violation(tmp_path):
    """The checker itself: a model module importing the simulator is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from diffveh.sim import simulate\n")
    deps = imports_of(bad)
    assert "diffveh.sim.simulate" in deps
    assert _layer("diffveh.sim.simulate") > _layer("diffveh.model.tire")


#: "~400 lines": a module up to this length needs no reason.
LONG_MODULE_LINES = 430


@pytest.mark.parametrize("path", FILES, ids=lambda p: _module_name(p))
def test_a_long_module_says_why(path):
    """A library module over ~400 lines states why in its docstring (the issue's rule)."""
    text = path.read_text(encoding="utf-8")
    n = text.count("\n")
    if n <= LONG_MODULE_LINES:
        return
    doc = ast.get_docstring(ast.parse(text)) or ""
    assert "longer than 400 lines" in " ".join(doc.split()), (
        f"{_module_name(path)} has {n} lines and no 'Why this module is longer than 400 lines'"
    )
