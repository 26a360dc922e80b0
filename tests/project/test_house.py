"""The house: the package's modules import each other without a cycle, nothing in the code or docs points outside
the repository, and no code puts a folder on ``sys.path``."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

from tests.scripts import ROOT

PACKAGE = ROOT / "maeact"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(path: Path) -> set[str]:
    """The maeact modules a module imports when it is imported (not inside functions or TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for sub in [node] if not isinstance(node, ast.Try) else node.body:
            if isinstance(sub, ast.Import):
                found |= {a.name for a in sub.names if a.name.startswith("maeact")}
            elif isinstance(sub, ast.ImportFrom) and sub.module and sub.module.startswith("maeact") and sub.level == 0:
                found.add(sub.module)
                found |= {f"{sub.module}.{a.name}" for a in sub.names}
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in graph[node]:
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return out


def test_the_package_has_no_import_cycle():
    """At import time: a module's top-level imports of other maeact modules form no cycle (a package's
    ``__init__`` re-exporting its own submodules is how packages work, not a cycle)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = {m for m in _top_level_imports(path) if m in modules and m != name}
        graph[name] = {m for m in targets if not m.startswith(name + ".")}  # a package importing its submodules
    assert len(modules) > 80
    assert _cycles(graph) == []


def test_nothing_in_code_or_docs_points_outside_the_repository():
    files = [*PACKAGE.rglob("*.py"), *PACKAGE.rglob("*.yaml"), *(ROOT / "docs").glob("*.md"), ROOT / "README.md"]
    pattern = re.compile(r"REFERENCE\.md|DESIGN\.md|decision [0-9]|shared/")
    found = [f"{p.relative_to(ROOT)}:{i}" for p in files for i, line in enumerate(p.read_text().splitlines(), 1)
             if pattern.search(line)]  # fmt: skip
    assert not found, found


def test_no_module_of_the_package_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > 400}
    assert not long, f"split these modules: {long}"


PATH_EDITS = {"insert", "append", "extend", "remove", "pop", "clear"}


def _edits_sys_path(tree: ast.AST) -> bool:
    """A call of ``sys.path.<list method>``, or ``sys.path`` (or an item or slice of it) assigned to."""

    def is_path(node: ast.AST) -> bool:
        node = node.value if isinstance(node, ast.Subscript) else node
        return isinstance(node, ast.Attribute) and node.attr == "path" and ast.unparse(node.value) == "sys"

    for node in ast.walk(tree):
        call = node.func if isinstance(node, ast.Call) else None
        if isinstance(call, ast.Attribute) and call.attr in PATH_EDITS and is_path(call.value):
            return True
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign) and any(map(is_path, targets)):
            return True
    return False


def test_no_tracked_python_file_edits_sys_path():
    """Code is imported as modules of the repository (``python -m bench.<name>``, ``python -m viz.<name>``), never
    by putting a folder on ``sys.path``: a module then means the same thing from every entry point."""
    tracked = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, capture_output=True, text=True, check=True)
    paths = tracked.stdout.split()
    assert len(paths) > 150
    editing = {p for p in paths if _edits_sys_path(ast.parse((ROOT / p).read_text()))}
    assert not editing, sorted(editing)
    assert _edits_sys_path(ast.parse("import sys\nsys.path.insert(0, 'bench')"))
    assert _edits_sys_path(ast.parse("import sys\nsys.path[:0] = ['bench']"))
    assert not _edits_sys_path(ast.parse("import sys\nprint(sys.path)"))
