"""The import graph of ``src/keyposes``: no circle and no import back up to a package's own door.

Every import statement counts, those inside functions (and under ``TYPE_CHECKING``) included:
a circle hidden behind a function-local import does not break at import time, which is why it
must be found here. ``from a.b import c`` is an edge to the module ``a.b.c`` when there is one,
else to the package ``a.b``; ``import a.b.c`` is an edge to ``a.b.c`` only (not to its parents,
which Python imports first).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "keyposes"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(path: Path, known: set[str]) -> list[tuple[str, int]]:
    """``(module imported, line)`` for every import of the project's own modules in ``path``."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name in known]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base not in known:
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub if sub in known else base, node.lineno))
    return out


def graph() -> dict[str, list[tuple[str, int]]]:
    mods = modules()
    return {m: imports(p, set(mods)) for m, p in mods.items()}


def cycles(edges: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The circles of the graph (one per strongly connected component with more than one
    module, or a module importing itself), each as a path that closes on its first module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w, _ in edges.get(v, []):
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
            if len(comp) > 1 or any(w == v for w, _ in edges.get(v, [])):
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def upward(edges: dict[str, list[tuple[str, int]]]) -> list[str]:
    """Imports from one's own ancestor package (its ``__init__``, the door): back up the tree."""
    return sorted(
        {f"{m}:{line} imports from {t}" for m, targets in edges.items() for t, line in targets if m.startswith(t + ".")}
    )


def test_no_circle_in_the_import_graph():
    found = cycles(graph())
    assert not found, "import circles: " + "; ".join(" -> ".join(c) for c in found)


def test_no_import_runs_back_up_to_a_package_door():
    found = upward(graph())
    assert not found, "\n".join(found)


def test_the_walk_sees_function_local_circles_and_upward_imports(tmp_path, monkeypatch):
    # the checks themselves: a circle closed by an import inside a function, and an upward import
    pkg = tmp_path / "keyposes"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from keyposes.sub import a\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("def f():\n    from keyposes.sub import b\n")
    (pkg / "sub" / "b.py").write_text("from keyposes.sub.a import f\n")
    (pkg / "sub" / "c.py").write_text("def g():\n    from keyposes import __version__\n")
    monkeypatch.setitem(globals(), "SRC", tmp_path)
    monkeypatch.setitem(globals(), "PACKAGE", pkg)
    edges = graph()
    assert cycles(edges) == [["keyposes.sub.a", "keyposes.sub.b"]]
    assert upward(edges) == ["keyposes.sub.c:2 imports from keyposes"]
