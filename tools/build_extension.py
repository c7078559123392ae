"""Build the installable Blender extension zip with Blender's own extension tooling.

    python -m tools.build_extension --out dist

The zip's root is the extension package (``bl_ext.<repo>.kinetic_gan``): the add-on modules of
``kinetic_gan_addon/`` at the top, with ``model_runtime/`` and ``rigs/`` copied *inside* it (see
``kinetic_gan_addon/deps.py``) and the bundled weights under ``models/``. Training and
evaluation code (torch only) stays out. The staged folder is validated and packed by the
``bl_pkg`` command-line builder that ships inside the ``bpy`` wheel, the same code as
``blender --command extension validate|build``; a manifest error fails the build.
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# model_runtime modules that need torch and only serve training / evaluation.
TRAINING_ONLY = ("train", "train.py", "export.py", "evaluate.py", "baselines.py", "metrics")
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*_test.py", "test_*.py")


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
    shutil.copytree(REPO / "kinetic_gan_addon", dest, ignore=IGNORE)
    shutil.copy2(REPO / "blender_manifest.toml", dest / "blender_manifest.toml")
    shutil.copy2(REPO / "LICENSE", dest / "LICENSE")
    shutil.copytree(REPO / "rigs", dest / "rigs", ignore=IGNORE)
    shutil.copytree(
        REPO / "model_runtime",
        dest / "model_runtime",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", *TRAINING_ONLY),
    )
    models = dest / "models"
    models.mkdir()
    for weights in sorted((REPO / "models").glob("*.safetensors")):
        if "train_state" not in weights.name:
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
