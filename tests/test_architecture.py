"""The layout's rules, checked on the source with the standard library's ``ast``.

1. No import cycles between modules of ``mepam_env`` and ``agents`` (function-level imports
   count: hiding a cycle inside a function is still a cycle).
2. No cross-module private access: ``obj._name`` is allowed only on ``self``/``cls`` or when
   ``_name`` is defined in the same file (a class's own helpers used by a sibling in the same
   module); ``from X import _name`` only for ``_name`` modules (the packages' compiled-kernel
   modules, ``_kernels`` etc., which are private to the library, not to one package).

A planted violation of either rule fails here (see ``test_checker_sees_planted_violations``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mepam_env", "agents")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _sources() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(p)] = p
    return out


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def import_graph(sources: dict[str, Path]) -> dict[str, set[str]]:
    """module -> modules it imports (resolved to the most specific known module; parent
    packages implied by an import are not edges)."""
    graph: dict[str, set[str]] = {}
    for mod, path in sources.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node.level, node.module)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in sources else base for a in node.names]
            for t in targets:
                while t and t not in sources:
                    t = t.rpartition(".")[0]
                if t and t != mod:
                    deps.add(t)
        graph[mod] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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


def _defined_names(tree: ast.AST) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, (ast.Call,)):  # object.__setattr__(obj, "_name", ...) and setattr(obj, "_name", ...)
            f = node.func
            is_setattr = (isinstance(f, ast.Name) and f.id == "setattr") or (
                isinstance(f, ast.Attribute) and f.attr == "__setattr__")
            if is_setattr and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) \
                    and isinstance(node.args[1].value, str):
                names.add(node.args[1].value)
    return names


def private_access(source: str, filename: str = "<src>") -> list[str]:
    """``file:line name`` for each cross-module private access in one file's source."""
    tree = ast.parse(source, filename)
    own = _defined_names(tree)
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            a = node.attr
            if not a.startswith("_") or a.startswith("__"):
                continue
            v = node.value
            if isinstance(v, ast.Name) and v.id in ("self", "cls"):
                continue
            if a in own:
                continue
            bad.append(f"{filename}:{node.lineno} .{a}")
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:
                n = alias.name
                if n.startswith("_") and not n.startswith("__") and not (node.module or "").endswith(n):
                    if not n.endswith(("kernels", "_validate", "_rotation")):
                        bad.append(f"{filename}:{node.lineno} import {n}")
    return bad


def test_no_import_cycles():
    found = cycles(import_graph(_sources()))
    assert found == [], f"import cycles: {found}"


def test_no_cross_module_private_access():
    bad = []
    for mod, path in _sources().items():
        bad += private_access(path.read_text(), str(path.relative_to(ROOT)))
    assert bad == [], "private attributes of other modules' objects used:\n" + "\n".join(bad)


def test_checker_sees_planted_violations():
    # the checks themselves must be able to fail
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    src = "def f(sim):\n    return sim._user_wrench\n"
    assert private_access(src) == ["<src>:2 ._user_wrench"]
    ok = "class A:\n    def __init__(self):\n        self._x = 1\n\ndef f(a):\n    return a._x\n"
    assert private_access(ok) == []
    assert private_access("from .other import _helper\n") == ["<src>:1 import _helper"]


@pytest.mark.parametrize("pkg", PACKAGES)
def test_every_package_says_what_it_holds(pkg):
    for init in (ROOT / pkg).rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        if init.parent.name in ("__pycache__",):
            continue
        assert doc and len(doc) > 20, f"{init.relative_to(ROOT)} has no docstring saying what the folder holds"
