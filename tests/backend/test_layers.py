"""The layers read top-down: no import cycle among ``backend`` modules (imports inside
functions and modules named by string count too), and ``sim_core`` imports nothing of
``backend`` or ``frontend``."""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_MODULE_NAME = re.compile(r"(backend|sim_core|frontend)(\.[a-z_][a-z0-9_]*)+")


def modules(package: str) -> dict[str, Path]:
    """``{dotted name: path}`` of every module of a top-level package."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imported(path: Path, name: str, known: set[str]) -> Iterator[str]:
    """Every module of ``known`` that ``name`` imports at any depth (``if TYPE_CHECKING``
    excepted: it never runs), and every module it names in a string (a preload)."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]

    def visit(node: ast.AST) -> Iterator[str]:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                yield from visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                yield f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and _MODULE_NAME.fullmatch(node.value)
            and node.value in known
        ):
            yield node.value
        for child in ast.iter_child_nodes(node):
            yield from visit(child)

    for target in visit(ast.parse(path.read_text(), str(path))):
        while target and target not in known:  # ``import a.b.c`` names the module a.b.c
            target = target.rpartition(".")[0]
        if target and target != name:
            yield target


def graph(package: str) -> dict[str, set[str]]:
    mods = modules(package)
    known = set(mods)
    return {name: set(imported(path, name, known)) for name, path in mods.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                strong(w)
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
                out.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def _without_packages(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    """Edges into a package's ``__init__`` from its own submodules are how Python
    loads a package, not a dependency: dropped."""
    return {
        src: {dst for dst in dsts if not src.startswith(dst + ".")} for src, dsts in edges.items()
    }


def test_the_checker_finds_a_cycle_hidden_in_a_function_and_a_string() -> None:
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(edges) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    src = (
        "def f():\n    from backend.services import alarms\n"
        "PRELOAD = ['backend.services.comparison']\n"
    )
    path = ROOT / "tests" / "backend" / "_layer_probe.py"
    try:
        path.write_text(src)
        known = {"backend.services.alarms", "backend.services.comparison", "backend.services"}
        found = set(imported(path, "backend.probe", known))
    finally:
        path.unlink()
    assert found == {"backend.services.alarms", "backend.services.comparison"}


def test_no_import_cycle_among_backend_modules() -> None:
    found = cycles(_without_packages(graph("backend")))
    assert found == [], "import cycles among backend modules:\n" + "\n".join(
        " <-> ".join(c) for c in found
    )


def test_sim_core_imports_nothing_of_backend_or_frontend() -> None:
    mods = modules("sim_core")
    known = set(modules("backend")) | set(modules("frontend")) | set(mods)
    wrong = {
        name: sorted(t for t in imported(path, name, known) if not t.startswith("sim_core"))
        for name, path in mods.items()
    }
    assert {k: v for k, v in wrong.items() if v} == {}
