"""Build the installable Blender extension zip with Blender's own extension tooling.

    python -m tools.build_extension --out dist

The zip's root is the extension package (``bl_ext.<repo>.kinetic_gan``): the add-on modules of
``kinetic_gan_addon/`` at the top, with ``model_runtime/`` and ``rigs/`` copied *inside* it (see
``kinetic_gan_addon/deps.py``) and the bundled weights under ``models/``. What ships is declared
once, below (:data:`DEV_ONLY`, :data:`TORCH_BACKEND`); the tests read the same declaration. The
staged folder is validated and packed by the
``bl_pkg`` command-line builder that ships inside the ``bpy`` wheel, the same code as
``blender --command extension validate|build``; a manifest error fails the build.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# What the extension ships, declared once (stage() copies it; tests/test_import_boundaries.py and
# tests/test_extension_contents.py check it). The zip's root is the ADDON package; the VENDORED
# packages are copied inside it. Every file of these three folders ships except caches, tests and
# DEV_ONLY (repository paths; one ending in "/" is a folder). The rules the tests enforce:
# - only DEV_ONLY and TORCH_BACKEND modules import torch;
# - a shipped module imports a TORCH_BACKEND module only inside a function (when that backend is
#   chosen) and never imports DEV_ONLY code, so everything else runs in a Blender without torch.
ADDON = "kinetic_gan_addon"
VENDORED = ("model_runtime", "rigs")
# Training, evaluation, benches, pictures (all of model_runtime/train/) and the command lines built
# on them: never shipped.
# (The batch renderer's `bench` commands ship: they run from an installed extension too.)
DEV_ONLY = (
    "kinetic_gan_addon/bench.py",
    "model_runtime/train/",
    "model_runtime/data/preview.py",
    "model_runtime/data/__main__.py",
    "model_runtime/compose/__main__.py",
    "rigs/bench.py",
)
# The optional torch inference backend (preferences: backend "torch"; .pth files read with torch
# where it is installed): shipped, imports torch. TorchGenerator uses the trainable networks'
# output head, so the networks ship as part of it.
TORCH_BACKEND = ("model_runtime/torch_backend/",)
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*_test.py", "test_*.py")


def _listed(rel: str, entries) -> bool:
    return any(rel == e or (e.endswith("/") and rel.startswith(e)) for e in entries)


def is_dev_only(rel: str) -> bool:
    """Whether the repository path ``rel`` (posix) is training / development code."""
    return _listed(rel, DEV_ONLY)


def is_torch_backend(rel: str) -> bool:
    return _listed(rel, TORCH_BACKEND)


def shipped_files() -> list[tuple[Path, str]]:
    """``(source, path in the zip)`` of every code and data file of the add-on and the vendored
    packages that ships (the manifest, the licence and the weights are added by :func:`stage`)."""
    out = []
    for top, prefix in ((ADDON, ""), *((name, f"{name}/") for name in VENDORED)):
        for folder, dirs, files in os.walk(REPO / top):
            rel = Path(folder).relative_to(REPO).as_posix()
            dirs[:] = sorted(set(dirs) - IGNORE(folder, dirs))
            dirs[:] = [d for d in dirs if not is_dev_only(f"{rel}/{d}/")]
            for name in sorted(set(files) - IGNORE(folder, files)):
                if not is_dev_only(f"{rel}/{name}"):
                    src = Path(folder) / name
                    out.append((src, prefix + src.relative_to(REPO / top).as_posix()))
    return out


def shipped_models() -> list[Path]:
    """The bundled weights that ship under ``models/`` (not the training states)."""
    return [
        w for w in sorted((REPO / "models").glob("*.safetensors")) if "train_state" not in w.name
    ]


def extras() -> set[str]:
    """The zip's files besides :func:`shipped_files`: manifest, licence, weights."""
    return {"blender_manifest.toml", "LICENSE", *(f"models/{w.name}" for w in shipped_models())}


def find_blender_ext_cli() -> Path:
    """Locate ``bl_pkg/cli/blender_ext.py`` inside the installed ``bpy`` wheel."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("the bpy module is not installed in this Python; run `make extension`")
    root = Path(next(iter(spec.submodule_search_locations)))
    hits = sorted(root.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not hits:
        raise SystemExit(f"no bl_pkg/cli/blender_ext.py under {root}")
    return hits[-1]


def stage(dest: Path) -> Path:
    """Lay out the extension's files in ``dest`` and return it."""
    if dest.exists():
        shutil.rmtree(dest)
    for src, rel in shipped_files():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest / rel)
    shutil.copy2(REPO / "blender_manifest.toml", dest / "blender_manifest.toml")
    shutil.copy2(REPO / "LICENSE", dest / "LICENSE")
    models = dest / "models"
    models.mkdir()
    for weights in shipped_models():
        shutil.copy2(weights, models / weights.name)
    return dest


def run_cli(cli: Path, *args: str) -> None:
    proc = subprocess.run([sys.executable, str(cli), *args], capture_output=True, text=True)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"blender_ext {args[0]} failed with exit code {proc.returncode}")


def build(out_dir: Path, stage_dir: Path | None = None) -> Path:
    manifest = tomllib.loads((REPO / "blender_manifest.toml").read_text(encoding="utf-8"))
    stage_dir = stage(stage_dir or REPO / "build" / "extension" / manifest["id"])
    out_dir.mkdir(parents=True, exist_ok=True)
    zip_path = out_dir / f"{manifest['id']}-{manifest['version']}.zip"
    cli = find_blender_ext_cli()
    run_cli(cli, "validate", str(stage_dir))
    run_cli(cli, "build", "--source-dir", str(stage_dir), "--output-filepath", str(zip_path))
    run_cli(cli, "validate", str(zip_path))
    return zip_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "dist", help="output folder")
    args = parser.parse_args(argv)
    zip_path = build(args.out)
    print(f"built {zip_path} ({zip_path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
