"""The package's architecture, checked: imports go one way, functions stay small.

Layers, lowest first; a module may import from its own layer's package and from
lower layers only (``uq`` and ``model`` are side by side and never import each
other; ``uq`` is a generic engine with no auger physics in it)::

    _base  <  model, uq  <  scenario  <  calibration  <  spec  <  outputs  <  studies
           <  run  <  cli, testing

The data flow a newcomer reads in the tree: a study file becomes a spec
(``spec``), the spec the inputs and the zeta model (``scenario``, on ``model``),
designs and estimators (``uq``) give a dataset (``studies``), written as netCDF,
figures and a report (``outputs``) by the pipeline (``run``).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import pathlib
import typing

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "auger_uq"

LAYERS: dict[str, int] = {
    "_base": 0, "model": 1, "uq": 1, "scenario": 2, "calibration": 3, "spec": 4,
    "outputs": 5, "studies": 6, "run": 7, "cli": 8, "testing": 8,
}
SIDE_BY_SIDE = {frozenset({"model", "uq"})}  # same layer, and they may not import each other

MAX_LINES = 80  # lines of code of a function: no docstring, comments or blank lines
MAX_PARAMETERS = 8  # parameters of a function, not counting settings dataclasses


def _part(module: str) -> str | None:
    """The layer package of ``auger_uq.X...`` (None for the root's ``__version__``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _imports(path: pathlib.Path) -> list[tuple[int, str]]:
    """Every ``auger_uq...`` module a file imports (absolute or relative), with its line."""
    rel = path.relative_to(PACKAGE).as_posix() if path.is_relative_to(PACKAGE) else path.name
    return _imports_of(path.read_text(), rel)


def _modules() -> list[pathlib.Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_is_in_a_layer() -> None:
    for path in _modules():
        rel = path.relative_to(PACKAGE)
        top = rel.parts[0].removesuffix(".py")
        assert top in LAYERS or top == "__init__", f"{rel}: not in a layer of {list(LAYERS)}"


def layer_violations(files: dict[str, str]) -> list[str]:
    """Imports against the layers in ``files`` (path relative to the package -> source)."""
    bad = []
    for rel, source in sorted(files.items()):
        me = pathlib.PurePosixPath(rel).parts[0].removesuffix(".py")
        if me == "__init__":
            continue
        for line, mod in _imports_of(source, rel):
            other = _part(mod)
            if other in (None, "__version__") or other == me:
                continue
            if other not in LAYERS:
                bad.append(f"{rel}:{line} imports {mod}: not a layer")
            elif (LAYERS[other] > LAYERS[me]
                  or frozenset({me, other}) in SIDE_BY_SIDE):
                bad.append(f"{rel}:{line} ({me}) imports {mod} ({other})")
    return bad


def _imports_of(source: str, rel: str) -> list[tuple[int, str]]:
    """:func:`_imports` of a source text at ``rel`` (relative to the package)."""
    package = ["auger_uq", *pathlib.PurePosixPath(rel).parts[:-1]]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "auger_uq":
                names = [f"{mod}.{a.name}" for a in node.names] if mod == "auger_uq" else [mod]
                out += [(node.lineno, n) for n in names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names
                    if a.name.split(".")[0] == "auger_uq"]
    return out


def _package_files() -> dict[str, str]:
    return {str(p.relative_to(PACKAGE).as_posix()): p.read_text() for p in _modules()}


def test_imports_go_one_way() -> None:
    """No module imports from a higher layer or from the package beside it."""
    bad = layer_violations(_package_files())
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_the_comparison_catches_a_real_violation() -> None:
    """The check itself, fed a lower layer importing a higher one, a relative import that
    climbs to a higher layer, and uq importing model (side by side), reports each."""
    files = {**_package_files(),
             "_base/probe.py": "from auger_uq.run.pipeline import run_study\n",
             "model/probe.py": "from ..outputs import report\n",
             "uq/probe.py": "def f():\n    from auger_uq.model import physics\n"}
    bad = layer_violations(files)
    assert [b.split(":")[0] for b in bad] == ["_base/probe.py", "model/probe.py", "uq/probe.py"]


def module_graph(files: dict[str, str]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (at module level or inside a function)."""
    names = {}
    for rel in files:
        parts = pathlib.PurePosixPath(rel).with_suffix("").parts
        names[rel] = ".".join(("auger_uq", *parts)).removesuffix(".__init__")
    known = set(names.values())
    graph: dict[str, set[str]] = {m: set() for m in known}
    for rel, source in files.items():
        for _, mod in _imports_of(source, rel):
            while mod and mod not in known:  # auger_uq.uq.study.run_uq -> auger_uq.uq.study
                mod = mod.rpartition(".")[0]
            if mod and mod != names[rel] and not names[rel].startswith(mod + "."):
                graph[names[rel]].add(mod)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The cycles a depth-first search meets (edges to a module's own parent package, which
    re-exports it, are left out by :func:`module_graph`)."""
    cycles, state = [], {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_import_cycle() -> None:
    """No module imports one that (through others) imports it back, inside a layer too
    (function-local imports count: they hide a cycle, they do not remove it)."""
    cycles = import_cycles(module_graph(_package_files()))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_a_cycle_is_found() -> None:
    files = {"studies/a.py": "def f():\n    from auger_uq.studies.b import g\n",
             "studies/b.py": "from auger_uq.studies.a import f\n",
             "studies/c.py": "from auger_uq.studies.a import f\n"}
    assert import_cycles(module_graph(files)) == [
        ["auger_uq.studies.a", "auger_uq.studies.b", "auger_uq.studies.a"]]


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef, source: list[str]) -> int:
    body = node.body
    start = body[0].lineno
    if (isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)):
        start = body[1].lineno if len(body) > 1 else body[0].end_lineno + 1
    lines = source[start - 1: node.end_lineno]
    return sum(1 for s in lines if s.strip() and not s.strip().startswith("#"))


def test_no_function_over_80_lines_of_code() -> None:
    long = []
    for path in _modules():
        source = path.read_text().splitlines()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = _code_lines(node, source)
                if n > MAX_LINES:
                    long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}: {n}")
    assert not long, f"functions over {MAX_LINES} lines of code:\n" + "\n".join(long)


def _is_settings(annotation: object) -> bool:
    """A settings dataclass, or an optional one."""
    options = typing.get_args(annotation) or (annotation,)
    return any(dataclasses.is_dataclass(a) and isinstance(a, type) for a in options)


def _functions():
    import importlib

    for path in _modules():
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if inspect.isclass(obj) and obj.__module__ == name:
                yield from (f for f in vars(obj).values() if inspect.isfunction(f))
            fn = getattr(obj, "py_func", obj)  # numba's dispatchers wrap the Python function
            if inspect.isfunction(fn) and fn.__module__ == name:
                yield fn


def _generated(fn) -> bool:
    """A dataclass's generated ``__init__`` (its fields are the record, not arguments)."""
    return fn.__code__.co_filename.startswith("<")


@pytest.mark.filterwarnings("ignore")
def test_no_function_with_more_than_8_parameters() -> None:
    many = []
    for fn in _functions():
        if _generated(fn):
            continue
        try:
            hints = typing.get_type_hints(fn)
        except Exception:  # noqa: BLE001 - unresolvable annotations: count every parameter
            hints = {}
        params = [p for name, p in inspect.signature(fn).parameters.items()
                  if name not in ("self", "cls") and not _is_settings(hints.get(name))]
        if len(params) > MAX_PARAMETERS:
            many.append(f"{fn.__module__}.{fn.__qualname__}: {len(params)}")
    assert not many, (f"functions with more than {MAX_PARAMETERS} parameters (settings "
                      "dataclasses not counted):\n" + "\n".join(sorted(set(many))))


def _nested_functions(tree: ast.AST):
    """Functions defined inside another function (closures: the import-based parameter
    check above does not see them)."""
    for outer in ast.walk(tree):
        if isinstance(outer, ast.FunctionDef | ast.AsyncFunctionDef):
            for node in ast.walk(outer):
                if node is not outer and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    yield node


def test_no_nested_function_with_more_than_8_parameters() -> None:
    many = []
    for path in _modules():
        for fn in _nested_functions(ast.parse(path.read_text())):
            a = fn.args
            n = len([x for x in a.posonlyargs + a.args + a.kwonlyargs
                     if x.arg not in ("self", "cls")])
            if n > MAX_PARAMETERS:
                many.append(f"{path.relative_to(PACKAGE)}:{fn.lineno} {fn.name}: {n}")
    assert not many, "nested functions with too many parameters:\n" + "\n".join(many)


def test_the_size_rules_see_nested_functions_and_methods() -> None:
    source = ("class A:\n    def m(self, a, b, c, d, e, f, g, h, i):\n        pass\n"
              "def outer():\n    def inner(a, b, c, d, e, f, g, h, i):\n"
              + "".join(f"        x{k} = {k}\n" for k in range(MAX_LINES + 1))
              + "    return inner\n")
    tree = ast.parse(source)
    inner = [f.name for f in _nested_functions(tree)]
    assert inner == ["inner"]
    lines = {n.name: _code_lines(n, source.splitlines()) for n in ast.walk(tree)
             if isinstance(n, ast.FunctionDef)}
    assert lines["inner"] > MAX_LINES and lines["outer"] > MAX_LINES and lines["m"] == 1
