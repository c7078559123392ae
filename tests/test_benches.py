"""Every documented benchmark command runs end to end on a tiny budget (``make bench`` runs them
at full size; these only prove none of them has rotted)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(*args, timeout=600) -> str:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", *args], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.mark.parametrize("output", ["joints", "bones"])
def test_train_bench_times_both_formulations(output):
    pytest.importorskip("torch")
    out = _run("model_runtime.train", "--bench", "--bench-reps", "1", "--bench-classes", "2",
               "--widths", "8,8,8,8,8", "--d-widths", "8,8,8,8,8,8", "--latent-dim", "8",
               "--batch", "4", "--threads", "1", "--output", output)  # fmt: skip
    res = json.loads(out.strip().splitlines()[-1])
    for key in ("ms_D_step", "ms_G_step", "ms_D_step_authors_form", "ms_G_step_authors_form"):
        assert res[key] > 0, key
    want = res["ms_per_D_step_incl_G_share_authors_form"] / res["ms_per_D_step_incl_G_share"]
    assert res["speedup_vs_authors_form"] == pytest.approx(want)
    assert "authors' form / ours" in out


def test_inference_bench(fixture_dir):
    pytest.importorskip("torch")
    out = _run(
        "model_runtime.train.inference_bench", "--batches", "1", "--repeats", "1", "--threads", "1"
    )
    assert "batch    1: numpy" in out and "truncation (numpy" in out


def test_rigs_bench():
    out = _run("rigs.bench", "--frames", "30", "--repeat", "1")
    assert "smpl (25 bones)" in out


def test_addon_bench():
    pytest.importorskip("bpy")
    out = _run("kinetic_gan_addon.bench", "--frames", "16", "--repeat", "1")
    assert "keyframing" in out and "click latency" in out
