"""Function size: no function over 80 lines of code or with more than 8 parameters.

Lines of code exclude blank lines, comment lines and the docstring; parameters exclude
``self`` and ``cls`` (settings go in dataclasses, not in long argument lists). Checked
over the modules listed in :data:`CHECKED`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

MAX_LINES = 80
MAX_PARAMETERS = 8
CHECKED = ("auger_uq/studies/tradeoffs.py", "auger_uq/scenario/ladder.py",
           "auger_uq/model/batch.py", "auger_uq/model/solver.py", "auger_uq/model/physics.py")


def code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef, source: list[str]) -> int:
    """Lines of code of a function: no blank lines, comment lines or docstring lines."""
    skip: set[int] = set()
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        skip |= set(range(body[0].lineno, body[0].end_lineno + 1))
    count = 0
    for n in range(node.lineno, node.end_lineno + 1):
        text = source[n - 1].strip()
        if n not in skip and text and not text.startswith("#"):
            count += 1
    return count


def parameters(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = node.args
    names = [p.arg for p in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
    names += [p.arg for p in (a.vararg, a.kwarg) if p is not None]
    return len([n for n in names if n not in ("self", "cls")])


def functions(path: Path) -> list[tuple[str, int, int]]:
    """(qualified name, lines of code, parameters) of every function in a module."""
    source = path.read_text()
    lines = source.splitlines()
    out = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                out.append((name, code_lines(child, lines), parameters(child)))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")

    visit(ast.parse(source), "")
    return out


@pytest.mark.parametrize("module", CHECKED)
def test_no_long_function_and_no_long_parameter_list(module: str) -> None:
    found = functions(ROOT / module)
    assert found
    too_long = [(n, c) for n, c, _ in found if c > MAX_LINES]
    too_many = [(n, p) for n, _, p in found if p > MAX_PARAMETERS]
    assert not too_long, f"{module}: functions over {MAX_LINES} lines of code: {too_long}"
    assert not too_many, f"{module}: functions over {MAX_PARAMETERS} parameters: {too_many}"


def test_the_counter_counts_code_lines_and_parameters(tmp_path: Path) -> None:
    path = tmp_path / "m.py"
    path.write_text('def f(a, b, *, c=1, **kw):\n    """Doc\n\n    more doc.\n    """\n'
                    "    # a comment\n\n    x = a + b\n    return x\n\n\n"
                    "class K:\n    def g(self, d):\n        return d\n")
    assert functions(path) == [("f", 3, 4), ("K.g", 2, 1)]
