"""The rooms of ``pushgrasp`` import only downwards, and no modules import each other.

Floors, top to bottom (docs/CONTRACTS.md): ``bench`` -> ``apps`` -> ``distributed`` ->
``learning`` -> ``workcell`` -> ``control``, ``perception`` -> ``hal``, ``kinematics`` -> the
shared ``workspace``, ``atomic``, ``conf``. A room may import its own modules, any room on a lower
floor, and a room beside it on the same floor in one direction only. The graph is read from the
source with ``ast`` (every ``import`` statement, the ones inside functions too), so a lazy import
cannot hide an arrow. Imports under ``if TYPE_CHECKING:`` count for the floors and for cycles
too: two modules that need each other's types share a Protocol or a lower module instead
(``hal.interfaces``; in ``hal/sim`` the devices and the scene annotate ``physics.SimPhysics``,
not the ``world`` that builds them). Only the library boundaries (no torch in ``hal/sim``, no
mujoco in ``learning``) follow the imports that run.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pushgrasp"

FLOORS: list[tuple[str, ...]] = [
    ("bench",),
    ("apps", "envs"),  # envs builds its cell with apps.build
    ("distributed",),
    ("learning",),
    ("workcell",),
    ("control", "perception"),
    ("hal", "kinematics"),
    ("workspace", "atomic", "conf", "models", ""),  # "" is the package's own __init__
]
FLOOR = {room: level for level, rooms in enumerate(FLOORS) for room in rooms}


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def imports_of(path: Path, modules: set[str],
               package_dir: Path = PACKAGE) -> list[tuple[str, int, bool]]:
    """(imported pushgrasp module, line, type-only) for every import statement in ``path``."""
    name = module_name(path, package_dir)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]

    def known(dotted: str) -> str:  # the module a dotted name lives in
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted

    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, type_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.body:
                    visit_one(sub, True)
                for sub in child.orelse:
                    visit_one(sub, type_only)
            else:
                visit_one(child, type_only)

    def visit_one(node: ast.AST, type_only: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "pushgrasp":
                    found.append((known(alias.name), node.lineno, type_only))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] == "pushgrasp":
                for alias in node.names:  # `from pkg import submodule` imports the submodule
                    sub = f"{source}.{alias.name}"
                    found.append((sub if sub in modules else known(source), node.lineno,
                                  type_only))
        visit(node, type_only)

    visit(ast.parse(path.read_text(), str(path)), False)
    return found


def import_graph() -> dict[str, list[tuple[str, int, bool]]]:
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    modules = set(files)
    return {m: [e for e in imports_of(p, modules) if e[0] != m] for m, p in files.items()}


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def upward_imports(graph: dict[str, list[tuple[str, int, bool]]]) -> list[str]:
    """Every arrow from a room to a room on a higher floor, as 'a.py:line imports b'."""
    bad = []
    for module, edges in graph.items():
        for target, line, _ in edges:
            src, dst = room(module), room(target)
            if src != dst and FLOOR[dst] < FLOOR[src]:
                bad.append(f"{module}:{line} imports {target} ({dst} is above {src})")
    return bad


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            connect(v)
    return found


GRAPH = import_graph()


def test_every_room_has_a_floor():
    unknown = sorted({room(m) for m in GRAPH} - set(FLOOR))
    assert not unknown, f"rooms without a floor in FLOORS: {unknown}"


def test_rooms_import_only_downwards():
    assert upward_imports(GRAPH) == []


def test_rooms_beside_each_other_import_one_way():
    rooms: dict[str, set[str]] = {}
    for module, edges in GRAPH.items():
        for target, _, _ in edges:
            if room(module) != room(target):
                rooms.setdefault(room(module), set()).add(room(target))
    assert cycles(rooms) == []


def module_cycles(graph: dict[str, list[tuple[str, int, bool]]]) -> list[list[str]]:
    """Modules that import each other, type-only imports included."""
    return cycles({m: {t for t, _, _ in edges} for m, edges in graph.items()})


def test_no_modules_import_each_other():
    """Not even for types: an import under ``if TYPE_CHECKING:`` is an arrow of the graph."""
    assert module_cycles(GRAPH) == []


def test_no_room_imports_the_benchmarks():
    users = [f"{m}:{line}" for m, edges in GRAPH.items() if room(m) != "bench"
             for t, line, _ in edges if room(t) == "bench"]
    assert users == []


def _reaches(start: str, graph: dict[str, list[tuple[str, int, bool]]]) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        for t, _, type_only in graph.get(m, ()):
            if not type_only and t not in seen:
                seen.add(t)
                todo.append(t)
    return seen


def _imports_library(module: str, library: str) -> bool:
    path = PACKAGE.parent.joinpath(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                 else [])
        if any(n.split(".")[0] == library for n in names):
            return True
    return False


@pytest.mark.parametrize("package, library", [("pushgrasp.learning", "mujoco"),
                                              ("pushgrasp.hal.sim", "torch")])
def test_library_boundaries(package, library):
    offenders = []
    for module in GRAPH:
        if module == package or module.startswith(package + "."):
            for m in {module} | _reaches(module, GRAPH):
                if _imports_library(m, library):
                    offenders.append(f"{module} -> {m}")
    assert offenders == [], f"{package} reaches {library} through: {offenders}"


def test_the_checks_catch_what_they_forbid(tmp_path):
    """The checker itself: an upward arrow, a loop and a type-only back reference."""
    graph = {"pushgrasp.perception.x": [("pushgrasp.apps.y", 3, False)],
             "pushgrasp.apps.y": [("pushgrasp.perception.x", 1, False)]}
    assert upward_imports(graph) == [
        "pushgrasp.perception.x:3 imports pushgrasp.apps.y (apps is above perception)"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    # a device annotating the world that builds it is a loop
    assert module_cycles({"w": [("d", 1, False)], "d": [("w", 5, True)]}) == [["d", "w"]]
    src = tmp_path / "pushgrasp" / "hal" / "m.py"
    src.parent.mkdir(parents=True)
    src.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                   "    from pushgrasp.apps import eval\n"
                   "def f():\n    from pushgrasp.learning.agent import Agent\n")
    found = imports_of(src, {"pushgrasp.apps.eval", "pushgrasp.learning.agent"},
                       tmp_path / "pushgrasp")
    assert sorted(found) == [("pushgrasp.apps.eval", 3, True),
                             ("pushgrasp.learning.agent", 5, False)]
