"""The import graph of planner/, service/ and controller/ has no cycle, and arrows point one way.

Read from the source with ``ast`` (every import, at module level or inside a
function), so a lazy import cannot hide a cycle.
"""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("planner", "service", "controller")
# one worker parses the import graph (module fixture), not each of the two
pytestmark = pytest.mark.xdist_group("planner-module-graph")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Project modules that module ``name`` imports (a package's own __init__ excluded)."""
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        for t in targets:
            while t and t not in known:  # `import a.b.c` of a non-module attribute
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, set(mods)) for name, path in mods.items()}


def test_the_graph_is_read_from_the_source(graph):
    """The reader finds the arrows we know are there (it cannot pass by reading nothing)."""
    assert "planner.force_problem" in graph["planner.backends.base"]
    assert "planner.backends" in graph["planner.diagnosis"]
    assert "planner.backends.closed_form" in graph["planner.backends"]
    assert any(m.startswith("planner") for m in graph["service.errors"])


def test_import_graph_has_no_cycle(graph):
    try:
        list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        pytest.fail(f"import cycle: {' -> '.join(exc.args[1])}")


def test_arrows_point_one_way_between_packages(graph):
    """service -> planner, controller -> planner; the planner imports neither."""
    for mod, deps in graph.items():
        top = mod.split(".")[0]
        for dep in deps:
            other = dep.split(".")[0]
            if top == "planner":
                assert other == "planner", f"{mod} imports {dep}"
            if top == "controller":
                assert other != "service", f"{mod} imports {dep}"


def test_backends_never_import_the_allocation_api(graph):
    """Build, then solve: backends see the problem and solution types, not the API above them."""
    for mod, deps in graph.items():
        if mod.startswith("planner.backends"):
            assert not deps & {"planner.allocation", "planner.diagnosis", "planner.planning",
                               "planner.comparison"}, (mod, deps)
