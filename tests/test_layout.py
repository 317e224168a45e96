"""The package's layout rules (docs/architecture.md): no import cycle, no module over 300 lines."""

from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import partwarp

ROOT = Path(partwarp.__file__).parent
MAX_LINES = 300


def _modules() -> dict[str, Path]:
    modules = {}
    for file in ROOT.rglob("*.py"):
        parts = list(file.relative_to(ROOT.parent).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = file
    return modules


def _imports(module: str, file: Path, known: set[str]) -> set[str]:
    """The partwarp modules ``module`` imports, lazy imports included, with the packages that
    importing them runs (except ``module``'s own packages, which are running already)."""
    names = []
    for node in ast.walk(ast.parse(file.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    deps = set()
    for name in names:
        while name and name not in known:
            name = name.rpartition(".")[0]
        while name and name != module:
            if not module.startswith(name + "."):
                deps.add(name)
            name = name.rpartition(".")[0]
    return deps


def test_the_import_graph_has_no_cycle():
    modules = _modules()
    graph = {m: _imports(m, f, set(modules)) for m, f in modules.items()}
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as err:
        raise AssertionError(f"import cycle: {' -> '.join(err.args[1])}") from None


def test_no_module_is_over_300_lines():
    long = {m: n for m, f in _modules().items() if (n := len(f.read_text().splitlines()))
            > MAX_LINES}
    assert not long, long
