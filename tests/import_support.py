"""The project's imports read from the source (ast), without importing anything.

Every ``import`` statement counts, at module level and inside functions, absolute and relative
(not those under ``if TYPE_CHECKING:``, which never run): ``from .x import y`` in
``model_runtime/checkpoint.py`` is resolved against the module's package to ``model_runtime.x``
(``model_runtime.x.y`` when ``y`` is itself a module). Inside the add-on, ``model_runtime`` and
``rigs`` reached relatively (``from . import model_runtime`` in ``kinetic_gan_addon/deps.py``: the
built extension's layout) are the vendored packages themselves.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from tools.build_extension import ADDON, REPO, VENDORED  # VENDORED: copied inside the add-on

PACKAGES = (ADDON, *VENDORED, "tools")


@dataclass(frozen=True)
class Import:
    name: str  # dotted, resolved
    level: int  # 0 absolute, 1 ``from .``, 2 ``from ..``
    line: int
    top_level: bool  # at module level (not inside a function)


def module_name(path: Path, root: Path = REPO) -> str:
    """``model_runtime/data/bvh.py`` -> ``model_runtime.data.bvh``; a package's ``__init__.py``
    is the package."""
    parts = list(path.resolve().relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_of(path: Path, root: Path = REPO) -> str:
    """The package a module's relative imports start from."""
    name = module_name(path, root)
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def project_files(packages=PACKAGES, root: Path = REPO) -> list[Path]:
    return sorted(p for pkg in packages for p in (root / pkg).rglob("*.py"))


@cache
def project_modules(packages=PACKAGES, root: Path = REPO) -> frozenset[str]:
    return frozenset(module_name(p, root) for p in project_files(packages, root))


def _unvendor(name: str) -> str:
    """``kinetic_gan_addon.model_runtime.x`` (the zip's layout) -> ``model_runtime.x``."""
    head, _, rest = name.partition(".")
    if head == ADDON and rest.split(".")[0] in VENDORED:
        return rest
    return name


def _type_checking(node) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _walk(nodes, in_function=False):
    for node in nodes:
        if _type_checking(node):  # never runs: for type checkers only
            yield from _walk(node.orelse, in_function)
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, not in_function
        inner = in_function or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        yield from _walk(ast.iter_child_nodes(node), inner)


def imports(path: Path, packages=PACKAGES, root: Path = REPO, source: str | None = None):
    """Every import of the file (or of ``source`` as if it were that file), resolved to dotted
    names (see the module docstring)."""
    if source is None:
        source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, filename=str(path))
    modules = project_modules(packages, root)
    found = []
    for node, top in _walk(tree.body):
        if isinstance(node, ast.Import):
            found += [Import(a.name, 0, node.lineno, top) for a in node.names]
            continue
        if node.level:
            base = package_of(path, root).split(".")
            if node.level > 1:
                base = base[: -(node.level - 1)]
            base = ".".join(base + ([node.module] if node.module else []))
        else:
            base = node.module
        for alias in node.names:
            # beyond the top (``from ... import rigs`` in model_runtime/data): the extension's
            # sibling package
            sub = _unvendor(f"{base}.{alias.name}" if base else alias.name)
            name = sub if sub in modules else _unvendor(base)
            found.append(Import(name, node.level, node.lineno, top))
    return found


def top_names(path: Path) -> set[str]:
    """The top-level packages a file imports (``torch``, ``bpy``, ``model_runtime`` ...)."""
    return {i.name.split(".")[0] for i in imports(path)}


def import_graph(packages=PACKAGES, root: Path = REPO) -> dict[str, set[str]]:
    """Module -> the project modules it imports."""
    modules = project_modules(packages, root)
    graph = {}
    for path in project_files(packages, root):
        me = module_name(path, root)
        graph[me] = {i.name for i in imports(path, packages, root) if i.name in modules} - {me}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)
