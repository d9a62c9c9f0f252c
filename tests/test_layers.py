"""The layers point one way: no import cycle between walker's modules, nor between its parts.

Every module of ``walker/`` is read with ``ast`` (nothing is imported). An import counts wherever
it is written, at the top of a module or inside a function (a lazy import is a dependency all
the same: it runs when the function does), except under ``if TYPE_CHECKING:``, which never runs
and only names types for annotations. The parts are the subpackages (``walker.sim``,
``walker.fullbody``, ``walker.control``, ``walker.planning``, ``walker.kinematics``,
``walker.push``: a subpackage and every module in it) and each top-level module on its own
(``walker.scenario``, ``walker.runner``, ...).
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

import walker

PACKAGE_DIR = Path(walker.__file__).parent
# The modules that import MuJoCo, and why: the simulation; the robot model, whose MJCF MuJoCo's
# compiler reads; the renderers of a run's MuJoCo scene (a video, the live viewer, a recording).
MUJOCO_MODULES = {
    "walker.sim",
    "walker.robot_model",
    "walker.video",
    "walker.viewer",
    "walker.rerun_log",
}


def module_names(package_dir: Path) -> dict[str, Path]:
    """Every module of the package at ``package_dir``, by dotted name (a package by its own)."""
    root = package_dir.name
    names = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = (root, *path.relative_to(package_dir).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imported_names(source: str, module: str, is_package: bool) -> set[str]:
    """The dotted names ``source`` imports (``X.a`` for ``from X import a``: the module ``a`` of
    ``X``, or a name in ``X``), anywhere but under ``if TYPE_CHECKING:``; relative imports
    resolved against ``module``."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:  # the ``else:`` of the check does run
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                keep = len(base) - node.level + (1 if is_package else 0)
                prefix = ".".join(base[:keep])
                target = f"{prefix}.{node.module}" if node.module else prefix
            else:
                target = node.module or ""
            found.update(f"{target}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(source))
    return found


def _resolve(name: str, modules: Iterable[str]) -> str | None:
    """The module a dotted name is, or is an attribute of: its longest prefix among ``modules``."""
    known = set(modules)
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in known:
            return candidate
    return None


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    modules = module_names(package_dir)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for imported in imported_names(path.read_text(), name, path.name == "__init__.py"):
            # ``walker.sim.mujoco_backend`` for ``from walker.sim import mujoco_backend``, but
            # ``walker.sim`` for ``from walker.sim import LipmBackend``. A package's __init__,
            # which Python runs on the way to any of its modules, is a dependency only where a
            # name is taken from it: else every module would import ``walker``.
            target = _resolve(imported, modules)
            if target is not None and target != name:
                targets.add(target)
        graph[name] = targets
    return graph


def part_of(module: str, subpackages: Iterable[str]) -> str:
    """The part a module belongs to: its subpackage, else itself."""
    for package in subpackages:
        if module == package or module.startswith(package + "."):
            return package
    return module


def part_graph(graph: Mapping[str, set[str]], subpackages: Iterable[str]) -> dict[str, set[str]]:
    """The import graph between parts (subpackages, top-level modules), without self-edges."""
    parts: dict[str, set[str]] = {}
    for module, targets in graph.items():
        source = part_of(module, subpackages)
        edges = parts.setdefault(source, set())
        edges.update(part_of(t, subpackages) for t in targets)
        edges.discard(source)
    return parts


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node, or with a self-edge (Tarjan's
    algorithm, iterative): each one a cycle of imports, sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1 or node in graph.get(node, ()):
                        found.append(sorted(component))
    return sorted(found)


GRAPH = import_graph(PACKAGE_DIR)
SUBPACKAGES = sorted(
    name for name, path in module_names(PACKAGE_DIR).items()
    if path.name == "__init__.py" and name != PACKAGE_DIR.name
)  # fmt: skip


# -- the cycle finder and the import reader, on what we know the answer for ----------------------
def test_cycle_finder_finds_a_cycle_and_nothing_in_a_chain():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set(), "d": {"a", "c"}}) == []
    assert cycles({"a": {"a"}}) == [["a"]]
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}) == [["a", "b"], ["c", "d"]]


def test_part_graph_joins_a_subpackage_and_finds_a_cycle_through_two_modules():
    graph = {"p.sim.x": {"p.full.y"}, "p.full.z": {"p.sim.w"}, "p.sim.w": set(), "p.full.y": set()}
    assert cycles(graph) == []  # no module cycle ...
    parts = part_graph(graph, ["p.full", "p.sim"])
    assert parts == {"p.sim": {"p.full"}, "p.full": {"p.sim"}}
    assert cycles(parts) == [["p.full", "p.sim"]]  # ... but the parts import each other


def test_imports_inside_functions_count_and_type_checking_ones_do_not():
    source = (
        "from typing import TYPE_CHECKING\n"
        "import walker.errors\n"
        "if TYPE_CHECKING:\n"
        "    from walker.scenario import Scenario\n"
        "def f():\n"
        "    from walker.control.controller import reference_planner\n"
        "    from . import sensing\n"
    )
    names = imported_names(source, "walker.sim.backend", is_package=False)
    modules = ["walker", "walker.errors", "walker.control", "walker.control.controller",
               "walker.sim", "walker.sim.sensing", "walker.scenario"]  # fmt: skip
    resolved = {_resolve(n, modules) for n in names} - {None}
    assert resolved == {"walker.errors", "walker.control.controller", "walker.sim.sensing"}


# -- walker itself -------------------------------------------------------------------------------
def test_every_subpackage_and_the_new_modules_are_read():
    assert {"walker.sim", "walker.fullbody", "walker.control", "walker.planning"} <= set(
        SUBPACKAGES
    )
    assert {"walker.interfaces", "walker.feasibility", "walker.scenario"} <= set(GRAPH)
    assert "walker.control.controller" in GRAPH["walker.feasibility"]  # edges are there


def test_no_import_cycle_between_modules():
    assert cycles(GRAPH) == []


def test_no_import_cycle_between_subpackages_and_top_level_modules():
    assert cycles(part_graph(GRAPH, SUBPACKAGES)) == []


@pytest.mark.parametrize(
    ("importer", "imported"),
    [
        ("walker.sim", "walker.fullbody"),
        ("walker.fullbody", "walker.sim"),
        ("walker.control", "walker.scenario"),
        ("walker.scenario", "walker.control"),
        ("walker.planning", "walker.control"),
    ],
)
def test_a_layer_does_not_import_the_other(importer: str, imported: str):
    assert imported not in part_graph(GRAPH, SUBPACKAGES)[importer]


def test_interfaces_import_only_plain_modules():
    """The neutral module: the interfaces both sides of a layer boundary import."""
    assert GRAPH["walker.interfaces"] <= {"walker.errors"}


def test_only_the_simulation_and_the_renderers_import_mujoco():
    importers = set()
    for name, path in module_names(PACKAGE_DIR).items():
        imported = imported_names(path.read_text(), name, path.name == "__init__.py")
        if any(n == "mujoco" or n.startswith("mujoco.") for n in imported):
            importers.add(part_of(name, SUBPACKAGES))
    assert importers <= MUJOCO_MODULES
    assert "walker.sim" in importers


MAX_CLASS_LINES = 300  # ../STYLE: a class past ~300 lines or a function past ~80 is two concepts
MAX_FUNCTION_LINES = 80


def _oversized(tree: ast.AST) -> list[str]:
    found = []
    for node in ast.walk(tree):
        size = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
        if isinstance(node, ast.ClassDef) and size > MAX_CLASS_LINES:
            found.append(f"class {node.name}: {size} lines")
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and size > MAX_FUNCTION_LINES:
            found.append(f"function {node.name}: {size} lines")
    return found


def test_the_size_check_finds_a_long_function():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    assert _oversized(ast.parse(f"def f():\n{body}\n")) == [
        f"function f: {MAX_FUNCTION_LINES + 1} lines"
    ]


def test_no_class_over_300_lines_and_no_function_over_80():
    found = {
        str(path.relative_to(PACKAGE_DIR)): _oversized(ast.parse(path.read_text()))
        for path in sorted(PACKAGE_DIR.rglob("*.py"))
    }
    assert not {k: v for k, v in found.items() if v}
