"""Ray stays an optional extra: nothing imports it unless the Ray engine runs (no Ray needed)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _imported(code: str) -> set[str]:
    """Top-level modules imported by ``python -c code`` (from ``-X importtime``)."""
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", code],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    names = set()
    for line in proc.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            names.add(line.rsplit("|", 1)[1].strip().split(".")[0])
    return names


def test_ray_modules_import_without_ray():
    names = _imported(
        "from kinetic_gan_addon.batch import cli, ray_bench, ray_cli\n"
        "from kinetic_gan_addon.batch.blender import ray_tasks\n"
        "from kinetic_gan_addon.batch.core import driver, ray_engine"
    )
    assert "kinetic_gan_addon" in names and "numpy" in names  # the probe sees imports
    assert "ray" not in names


def test_batch_help_does_not_import_ray():
    names = _imported(
        "from kinetic_gan_addon.batch import cli\n"
        "try:\n    cli.main(['render', '--help'])\nexcept SystemExit:\n    pass"
    )
    assert "ray" not in names


def test_ray_engine_without_ray_says_what_is_missing(tmp_path):
    """Where Ray is not installed (the Blender 5.x environment), the Ray engine names what to
    install and writes nothing."""
    if importlib.util.find_spec("ray") is not None:
        pytest.skip("ray is installed here")
    out = tmp_path / "out"
    spec = tmp_path / "spec.toml"
    spec.write_text('[motion]\nclasses = ["walk"]\nclips_per_class = 1\nframes = 8\n')
    proc = subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch.ray_cli", "render", "any.toml"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2 and "error: --engine ray needs Ray 2.61.0" in proc.stderr
    assert not out.exists()
    # The main command with --engine ray says the same, without a traceback.
    proc = subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch", "render", str(spec)]
        + ["--out", str(out), "--engine", "ray"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2 and "error: --engine ray needs Ray 2.61.0" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
