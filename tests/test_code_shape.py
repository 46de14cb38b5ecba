"""The shape the code keeps: no module of ``src/keyposes`` over 600 lines, no numba kernel over
10 arguments (the kernels pass arrays in tuples: a model, its bounds, the sums, the scratch)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "keyposes"
MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(PACKAGE)) for p in MODULES])
def test_no_module_is_over_600_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= 600, f"{path.relative_to(PACKAGE)} has {n} lines"


def kernels(path: Path) -> list[tuple[str, int]]:
    """``(name, number of arguments)`` of every function decorated with ``njit``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
            a = node.args
            out.append((node.name, len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)))
    return out


def test_no_kernel_takes_more_than_10_arguments():
    found = {f"{p.relative_to(PACKAGE)}:{name}": n for p in MODULES for name, n in kernels(p)}
    assert len(found) > 30  # the walk sees the kernels
    assert not {k: n for k, n in found.items() if n > 10}


def _body(path: Path, name: str) -> str:
    """The code of function ``name`` in ``path``, its docstring left out."""
    fn = next(n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.FunctionDef) and n.name == name)
    body = fn.body[1:] if isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant) else fn.body
    return ast.dump(ast.Module(body=body, type_ignores=[]))


@pytest.mark.parametrize("name", ["_narrow_cone", "_in_cone"])
def test_the_slope_cone_twins_stay_equal(name):
    # written twice on purpose (numba's cache is keyed on each kernel's own file), so they must
    # not drift apart
    optimal = PACKAGE / "selection" / "optimal"
    assert _body(optimal / "_channel_kernels.py", name) == _body(optimal / "_position_kernels.py", name)
