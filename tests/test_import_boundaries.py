"""The layering rules, checked by reading the source (ast), not by importing it.

Every import counts: absolute and relative (resolved against the module's package), at module
level and inside functions (``import_support``).

- ``bpy`` (and ``mathutils``, ``bmesh``) only under ``kinetic_gan_addon/``;
- ``rigs/`` imports neither bpy nor torch, nor anything else of the project; ``model_runtime``
  never imports the add-on;
- only training code and the optional torch backend import torch, and shipped code reaches the
  torch backend only inside a function (the declaration is in ``tools/build_extension.py``);
- the add-on reaches ``model_runtime`` and ``rigs`` only through ``deps.py`` and their fronts;
- no test module imports another one (shared helpers live in ``conftest.py`` / ``*_support.py``).
"""

import ast
import textwrap
from pathlib import Path

import pytest
from import_support import REPO, imports, module_name, project_files, top_names

from tools import build_extension

BLENDER_MODULES = {"bpy", "mathutils", "bmesh", "bpy_extras", "gpu"}
LIBRARIES = build_extension.VENDORED


def _py_files(folder: str):
    return sorted((REPO / folder).rglob("*.py"))


def _rel(path: Path) -> str:
    return path.relative_to(REPO).as_posix()


def _module_path(name: str) -> str:
    """``model_runtime.checkpoint`` -> ``model_runtime/checkpoint.py``, a package's
    ``__init__.py`` (``model_runtime.torch_backend`` -> ``model_runtime/torch_backend/__init__.py``)."""
    path = Path(*name.split("."))
    return (path / "__init__.py" if (REPO / path).is_dir() else path.with_suffix(".py")).as_posix()


@pytest.mark.parametrize("folder", ["model_runtime", "rigs", "tools"])
def test_no_blender_outside_addon(folder):
    offenders = [_rel(p) for p in _py_files(folder) if top_names(p) & BLENDER_MODULES]
    assert offenders == []


def test_rigs_is_numpy_only():
    offenders = [_rel(p) for p in _py_files("rigs") if top_names(p) & {"torch", "bpy"}]
    assert offenders == []


# What each library may import of the project: rigs stands alone; model_runtime's data
# preparation matches BVH skeletons with rigs (model_runtime.data.humanoid).
MAY_IMPORT = {"rigs": set(), "model_runtime": {"rigs"}}


@pytest.mark.parametrize("folder", LIBRARIES)
def test_libraries_import_neither_the_addon_nor_each_other_beyond_the_rules(folder):
    others = {build_extension.ADDON, "tools", *LIBRARIES} - {folder} - MAY_IMPORT[folder]
    offenders = {_rel(p): sorted(top_names(p) & others) for p in _py_files(folder)}
    assert {k: v for k, v in offenders.items() if v} == {}


def torch_offenders(path: Path, source: str | None = None) -> list[str]:
    """Breaches of the torch rules of ``tools/build_extension.py`` in one module: outside
    DEV_ONLY / TORCH_BACKEND it imports torch; shipped, it imports the torch backend at module
    level or imports DEV_ONLY code at all."""
    rel = _rel(path)
    if build_extension.is_dev_only(rel):
        return []
    torch_backend = build_extension.is_torch_backend(rel)
    out = []
    for i in imports(path, source=source):
        target = _module_path(i.name)
        if i.name.split(".")[0] == "torch" and not torch_backend:
            out.append(f"{rel}:{i.line} imports torch")
        elif build_extension.is_dev_only(target):
            out.append(f"{rel}:{i.line} ships but imports {i.name}, which does not ship")
        elif build_extension.is_torch_backend(target) and i.top_level and not torch_backend:
            out.append(f"{rel}:{i.line} imports the torch backend {i.name} at module level")
    return out


def test_only_training_code_and_the_torch_backend_import_torch():
    files = [p for folder in (build_extension.ADDON, *LIBRARIES) for p in _py_files(folder)]
    assert [o for p in files for o in torch_offenders(p)] == []


@pytest.mark.parametrize(
    ("source", "found"),
    [
        ("from .torch_backend import TorchGenerator\n", "at module level"),
        ("from .torch_backend import networks\n", "at module level"),
        ("from .torch_backend.networks import Generator\n", "at module level"),
        ("def f():\n    from .torch_backend import TorchGenerator\n", None),
        ("from .train import loop\n", "does not ship"),
        ("def f():\n    from .train.metrics.fid import fid\n", "does not ship"),
        ("def f():\n    from ..model_runtime.train import evaluate\n", "does not ship"),
        ("import torch\n", "imports torch"),
        ("from .checkpoint import load_checkpoint\n", None),
    ],
)
def test_the_torch_rules_see_relative_imports(source, found):
    """A relative reach into the torch backend or training code fails like an absolute one."""
    got = torch_offenders(REPO / "model_runtime" / "probe.py", source)
    assert [found in g for g in got] == ([] if found is None else [True])


def test_addon_is_not_named_absolutely():
    """Extensions load as bl_ext.<repo>.<id>; the add-on never imports itself by name, and only
    ``deps.py`` names ``model_runtime`` and ``rigs`` (their source-tree layout, fronts only)."""
    offenders = []
    for p in _py_files(build_extension.ADDON):
        for i in imports(p):
            top = i.name.split(".")[0]
            if i.level or top not in {build_extension.ADDON, *LIBRARIES}:
                continue
            if _rel(p) == "kinetic_gan_addon/deps.py" and i.name in LIBRARIES:
                continue
            offenders.append(f"{_rel(p)}:{i.line} {i.name}")
    assert offenders == []


def _front(package: str) -> set[str]:
    """The names in ``__all__`` of ``package/__init__.py``, read from the source."""
    tree = ast.parse((REPO / package / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            return set(ast.literal_eval(node.value))
    raise AssertionError(f"{package}/__init__.py has no __all__")


def front_offenders(path: Path, source: str | None = None) -> list[str]:
    """Where an add-on module reaches ``model_runtime`` / ``rigs`` other than as
    ``from .deps import model_runtime, rigs`` and names of their fronts."""
    rel = _rel(path)
    if rel == "kinetic_gan_addon/deps.py":
        return []
    if source is None:
        source = path.read_text(encoding="utf-8")
    tree = ast.parse(source)
    out = [
        f"{rel}:{i.line} imports {i.name}"
        for i in imports(path, source=source)
        if i.name.split(".")[0] in LIBRARIES
    ]
    bound = {}  # local name -> package, from `from .deps import ...`
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level and node.module == "deps":
            for alias in node.names:
                if alias.name == "submodule":
                    out.append(f"{rel}:{node.lineno} uses deps.submodule")
                elif alias.name in LIBRARIES:
                    bound[alias.asname or alias.name] = alias.name
    fronts = {name: _front(name) for name in set(bound.values())}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in bound
            and node.attr not in fronts[bound[node.value.id]]
        ):
            out.append(f"{rel}:{node.lineno} {node.value.id}.{node.attr} is not in its front")
    return out


def test_addon_uses_only_the_library_fronts():
    offenders = [o for p in _py_files(build_extension.ADDON) for o in front_offenders(p)]
    assert offenders == []


def test_front_rule_sees_submodules_and_deep_names():
    source = textwrap.dedent(
        """\
        from .deps import model_runtime, rigs, submodule
        from ..rigs import linalg
        model_runtime.load_generator, rigs.retarget
        model_runtime.request, rigs.skeleton
        """
    )
    found = front_offenders(REPO / "kinetic_gan_addon" / "batch" / "probe.py", source)
    assert [f.split(" ", 1)[1] for f in found] == [
        "imports rigs.linalg",
        "uses deps.submodule",
        "model_runtime.request is not in its front",
        "rigs.skeleton is not in its front",
    ]


def test_no_test_module_imports_another():
    """Shared fixtures live in conftest.py, shared helpers in ``*_support.py`` modules."""
    tests = REPO / "tests"
    offenders = [
        f"{p.relative_to(tests).as_posix()}:{i.line} imports {i.name}"
        for p in sorted(tests.rglob("*.py"))
        for i in imports(p, root=tests)
        if any(part.startswith("test_") for part in i.name.split("."))
    ]
    assert offenders == []


def test_every_project_module_is_read():
    assert {"model_runtime.torch_backend", "rigs.solver", "kinetic_gan_addon.deps"} <= {
        module_name(p) for p in project_files()
    }


BATCH_CORE = "kinetic_gan_addon/batch/core"
# what the batch core may import of the add-on: itself and deps.py (model_runtime, rigs)
CORE_MAY = ("kinetic_gan_addon.batch.core", "kinetic_gan_addon.deps")


def core_offenders(path: Path, source: str | None = None) -> list[str]:
    """Imports of a batch-core module that reach Blender, the adapter or the add-on's Blender
    side (anything of the add-on but the core and deps.py)."""
    out = []
    for i in imports(path, source=source):
        ours = i.name == "kinetic_gan_addon" or i.name.startswith("kinetic_gan_addon.")
        if i.name.split(".")[0] in BLENDER_MODULES or (ours and not i.name.startswith(CORE_MAY)):
            out.append(f"{_rel(path)}:{i.line} {i.name}")
    return out


def test_the_batch_core_imports_nothing_of_blender_or_its_adapter():
    """The batch renderer's core is bpy-free: no Blender module, nothing of its Blender adapter
    (``batch/blender/``) or of the add-on's Blender side, at module level or in a function."""
    assert [o for p in _py_files(BATCH_CORE) for o in core_offenders(p)] == []


@pytest.mark.parametrize(
    ("source", "bad"),
    [
        ("def f():\n    from ..blender import worker\n", True),
        ("from ...compat import render\n", True),
        ("import bpy\n", True),
        ("from . import files\nfrom ...deps import rigs\n", False),
    ],
)
def test_the_core_rule_sees_relative_and_function_imports(source, bad):
    probe = REPO / BATCH_CORE / "probe.py"
    assert bool(core_offenders(probe, source)) == bad


def test_the_batch_core_imports_where_bpy_cannot(tmp_path):
    """Every core module imports in a Python whose ``bpy`` (and mathutils) import fails."""
    import subprocess
    import sys

    names = [module_name(p) for p in _py_files(BATCH_CORE) if p.name != "__main__.py"]
    code = textwrap.dedent(f"""
        import importlib, sys
        for blocked in {sorted(BLENDER_MODULES)!r}:
            sys.modules[blocked] = None
        for name in {names!r}:
            importlib.import_module(name)
        print("imported", len({names!r}))
    """)
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert f"imported {len(names)}" in res.stdout and len(names) >= 20
