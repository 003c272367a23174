"""The rooms only point down: sim < detector < controllers < experiments (docs/DESIGN.md, Architecture).

Every import of every module is read from its source (those inside functions too): a module may import its
own room and the rooms below, never one above, and no chain of imports comes back to where it started."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("sim", "detector", "controllers", "experiments")


def _module(path: Path) -> str:
    parts = ("binpick", *path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> dict[str, set[str]]:
    modules = {_module(p): p for layer in LAYERS for p in (ROOT / layer).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module)
                found |= {f"{node.module}.{a.name}" for a in node.names}  # `from pkg import module`
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


def test_no_room_imports_one_above_it():
    upward = [f"{m} -> {dep}" for m, deps in _imports().items() for dep in sorted(deps)
              if LAYERS.index(dep.split(".")[1]) > LAYERS.index(m.split(".")[1])]
    assert upward == []


def test_no_import_circles():
    graph, circles = _imports(), []

    def visit(node: str, path: list[str], on_path: set[str], done: set[str]) -> None:
        for dep in sorted(graph[node]):
            if dep in on_path:
                circles.append(" -> ".join(path[path.index(dep):] + [dep]))
            elif dep not in done:
                visit(dep, path + [dep], on_path | {dep}, done)
        done.add(node)

    done: set[str] = set()
    for start in sorted(graph):
        if start not in done:
            visit(start, [start], {start}, done)
    assert circles == []
