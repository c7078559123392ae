"""The layering rules, checked by reading the source (ast), not by importing it.

- ``bpy`` (and ``mathutils``, ``bmesh``) only under ``kinetic_gan_addon/``;
- ``rigs/`` imports neither bpy nor torch;
- the numpy inference modules of ``model_runtime`` never import torch.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BLENDER_MODULES = {"bpy", "mathutils", "bmesh", "bpy_extras", "gpu"}
# Modules of model_runtime that may import torch: training, evaluation and the torch backend.
TORCH_ALLOWED = (
    "model_runtime/train",
    "model_runtime/export",
    "model_runtime/evaluate",
    "model_runtime/metrics",
    "model_runtime/torch_",
    "model_runtime/pth_torch",
    "model_runtime/networks_torch",
    "model_runtime/baselines",
    "model_runtime/bench",
)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _py_files(folder: str):
    return sorted((REPO / folder).rglob("*.py"))


@pytest.mark.parametrize("folder", ["model_runtime", "rigs", "tools"])
def test_no_blender_outside_addon(folder):
    offenders = [
        str(p.relative_to(REPO)) for p in _py_files(folder) if _imports(p) & BLENDER_MODULES
    ]
    assert offenders == []


def test_rigs_is_numpy_only():
    offenders = [
        str(p.relative_to(REPO)) for p in _py_files("rigs") if _imports(p) & {"torch", "bpy"}
    ]
    assert offenders == []


def test_inference_path_has_no_torch():
    offenders = []
    for p in _py_files("model_runtime"):
        rel = p.relative_to(REPO).as_posix()
        if rel.startswith(TORCH_ALLOWED):
            continue
        if "torch" in _imports(p):
            offenders.append(rel)
    assert offenders == []


def test_addon_is_not_named_absolutely():
    """Extensions load as bl_ext.<repo>.<id>; the add-on must never import itself by name."""
    offenders = [
        str(p.relative_to(REPO))
        for p in _py_files("kinetic_gan_addon")
        if {"kinetic_gan_addon", "model_runtime", "rigs"} & _imports(p)
    ]
    assert offenders == []
