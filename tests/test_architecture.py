"""The package's layering: its import graph (every import, also those inside functions) has no cycle,
ground truth imports no dataset adapter, and each CLI command module is argument parsing plus library
calls (no command imports another)."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import bimapper

PACKAGE = Path(bimapper.__file__).parent
ADAPTERS = ("bimapper.synthetic", "bimapper.nuscenes", "bimapper.cam2bev")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _imports(path: Path) -> set[str]:
    """Modules of the package that ``path`` imports (``from a.b import c`` is ``a.b.c`` when that is a module)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                full = f"{node.module}.{a.name}"
                out.add(full if _is_module(full) else node.module)
    return {m for m in out if m == "bimapper" or m.startswith("bimapper.")}


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if dep == node:
                continue
            if state.get(dep) == 1:
                return [*stack[stack.index(dep) :], dep]
            if dep not in state and (found := visit(dep)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_import_graph_has_no_cycle():
    graph = _graph()
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_ground_truth_imports_no_dataset_adapter():
    graph = _graph()
    bad = {
        m: sorted(d for d in deps if d.startswith(ADAPTERS)) for m, deps in graph.items() if m.startswith("bimapper.gt")
    }
    assert not any(bad.values()), bad


def test_dataset_adapters_depend_only_on_their_devkits_and_the_core():
    graph = _graph()
    for adapter in ADAPTERS:
        others = tuple(a for a in ADAPTERS if a != adapter) + ("bimapper.engine", "bimapper.cli", "bimapper.gt")
        for module, deps in graph.items():
            if module == adapter or module.startswith(adapter + "."):
                if adapter == "bimapper.synthetic" and module.startswith("bimapper.synthetic.export"):
                    continue  # the exporters write the other formats, so they know them
                bad = sorted(d for d in deps if d.startswith(others))
                assert not bad, f"{module} imports {bad}"


def test_commands_do_not_import_each_other():
    graph = _graph()
    for module, deps in graph.items():
        if module.startswith("bimapper.cli.commands.") and not module.endswith(".common"):
            others = sorted(d for d in deps if d.startswith("bimapper.cli.commands.") and not d.endswith(".common"))
            assert not others, f"{module} imports {others}"
            assert "bimapper.cli.app" not in deps, module
