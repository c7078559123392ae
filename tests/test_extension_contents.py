"""What the extension zip ships (``tools/build_extension.py``): no training code, and every shipped
module of ``model_runtime`` and ``rigs`` imports and runs without torch in the zip's layout.

The staged folder is the zip's content before Blender's tooling packs it, so these tests need
neither bpy nor torch; the packed zip itself is checked in test_extension.py.
"""

import json
import subprocess
import sys

import pytest

from tools import build_extension

# Never in the zip, whatever the declaration says: training, evaluation, benches, pictures.
TRAINING = ("model_runtime/train/",)
TRAINING_FILES = ("evaluate.py", "baselines.py", "export.py", "pictures.py", "bench.py")


@pytest.fixture(scope="module")
def staged(tmp_path_factory):
    return build_extension.stage(tmp_path_factory.mktemp("ext") / "kinetic_gan")


def _shipped_names():
    return [rel for _, rel in build_extension.shipped_files()]


def test_no_training_code_ships():
    names = _shipped_names()
    assert "model_runtime/__init__.py" in names and "rigs/__init__.py" in names
    assert "__init__.py" in names and "deps.py" in names
    library = [n for n in names if n.startswith(build_extension.VENDORED)]
    offenders = [
        n
        for n in library + [n for n in names if "/" not in n]
        if n.startswith(TRAINING) or n.rsplit("/", 1)[-1] in TRAINING_FILES
    ]
    assert offenders == []
    assert not any(n.endswith((".pyc", ".pt")) or "__pycache__" in n for n in names)
    assert not any(n.rsplit("/", 1)[-1].startswith("test_") for n in names)


def test_the_torch_backend_ships_with_what_it_needs():
    """The optional torch inference backend ships (preferences offer it); its TorchGenerator
    uses the trainable networks' output head, so torch_backend.networks ships with it."""
    names = set(_shipped_names())
    backend = {n for n in names if build_extension.is_torch_backend(n)}
    assert "model_runtime/torch_backend/networks.py" in backend
    assert "model_runtime/torch_backend/generator.py" in backend
    assert "model_runtime/torch_backend/pth.py" in backend


def test_stage_copies_the_declared_files(staged):
    on_disk = {p.relative_to(staged).as_posix() for p in staged.rglob("*") if p.is_file()}
    assert on_disk == set(_shipped_names()) | build_extension.extras()
    assert "models/cmu_default.safetensors" in on_disk


CHECK = r"""
import importlib, json, sys
from pathlib import Path

stage = Path(sys.argv[1])
modules, chosen = json.loads(sys.argv[2]), json.loads(sys.argv[3])
# No torch, and nothing from the source tree: only what the zip holds can be imported.
for name in ("torch", "model_runtime", "rigs", "kinetic_gan_addon"):
    if name != "torch" or not chosen:
        sys.modules[name] = None
sys.path.insert(0, str(stage.parent))
out = {"outside": [], "torch_backend_loaded": []}
for name in modules + chosen:
    module = importlib.import_module(name)
    if not Path(module.__file__).resolve().is_relative_to(stage.resolve()):
        out["outside"].append(name)
mr = importlib.import_module("kinetic_gan.model_runtime")
if not chosen:
    g = mr.load_generator("default", backend="auto", t_size=32)
    joints = g.to_joints(g.generate(["walk"], seeds=[1], psi=0.7))
    out["backend"], out["shape"] = g.backend, list(joints.shape)
    out["torch_backend_loaded"] = [n for n in sys.modules if "torch_backend" in n.split(".")]
    out["torch"] = "torch" in sys.modules and sys.modules["torch"] is not None
print("RESULT " + json.dumps(out))
"""


def _modules(staged, torch_backend: bool):
    names = []
    for rel in _shipped_names():
        if not rel.endswith(".py") or not rel.startswith(build_extension.VENDORED):
            continue
        if build_extension.is_torch_backend(rel) != torch_backend:
            continue
        parts = rel.removesuffix(".py").split("/")
        if parts[-1] == "__init__":
            parts.pop()
        names.append(".".join([staged.name, *parts]))
    return names


def _run(staged, modules, chosen):
    proc = subprocess.run(
        [sys.executable, "-c", CHECK, str(staged), json.dumps(modules), json.dumps(chosen)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=staged.parent,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(lines[-1][len("RESULT ") :])


def test_shipped_modules_import_and_generate_without_torch(staged):
    """Every shipped module of model_runtime and rigs imports from the zip's layout with torch
    unavailable, the bundled model generates on numpy, and the torch backend stays unloaded."""
    modules = _modules(staged, torch_backend=False)
    assert len(modules) > 20
    res = _run(staged, modules, [])
    assert res["outside"] == []
    assert res["backend"] == "numpy" and res["shape"] == [1, 32, 25, 3]
    assert res["torch_backend_loaded"] == [] and not res["torch"]


@pytest.mark.torch
def test_the_torch_backend_imports_from_the_zip_layout(staged):
    pytest.importorskip("torch")
    chosen = _modules(staged, torch_backend=True)
    assert sorted(name.rsplit(".", 1)[-1] for name in chosen) == [
        "generator",
        "networks",
        "pth",
        "torch_backend",
    ]
    assert _run(staged, [], chosen)["outside"] == []
