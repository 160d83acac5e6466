"""The package's layout: no import circles, the core free of the command line.

The import graph is read from the source (every ``import`` statement, at module level
or inside a function), so a lazy import that closes a circle counts as one too.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "gyrocalc"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (by name, anywhere in its code)."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node)
                # `from pkg import sub` imports the module pkg.sub when there is one
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != name and t.startswith("gyrocalc"):
                    graph[name].add(t)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_circle_finder_finds_a_circle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(g) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_relative_and_lazy_imports():
    g = import_graph()
    assert "gyrocalc.spec.models" in g["gyrocalc.spec.validate"]  # lazy, inside validate_spec
    assert "gyrocalc.errors" in g["gyrocalc.spec.fields"]  # `from ..errors import`


def test_no_import_circles():
    assert circles(import_graph()) == []


def test_the_core_does_not_import_the_command_line():
    g = import_graph()
    for name, deps in g.items():
        if name.startswith("gyrocalc.cli") or name == "gyrocalc.__main__":
            continue
        assert not {d for d in deps if d.startswith("gyrocalc.cli")}, name


def _third_party(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


def test_only_the_command_line_and_the_report_import_click_and_rich():
    """The core is pure: click only in the command line, rich there and in the report
    (which formats tables; it never prints)."""
    for name, path in _modules().items():
        if name.startswith("gyrocalc.cli") or name == "gyrocalc.__main__":
            continue
        banned = {"click"} if name == "gyrocalc.report" else {"click", "rich"}
        assert not _third_party(path) & banned, name


def test_the_readme_layout_names_every_module():
    """README's Layout draws the package: every module of the core, the spec and the
    stages has its line (the command modules are drawn as one line)."""
    readme = (PACKAGE.parent / "README.md").read_text(encoding="utf-8")
    layout = readme.split("## Layout", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"[\w]+\.py", layout))
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if path.name in ("__init__.py", "__main__.py") or rel.parts[0] == "cli" or path.name.startswith("_samples"):
            continue
        assert path.name in named, f"README's Layout does not name gyrocalc/{rel}"
    for folder in ("spec/", "stages/", "cli/"):
        assert folder in layout
