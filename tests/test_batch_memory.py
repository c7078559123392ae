"""Nothing piles up from clip to clip in one rendering process (bpy).

Clip after clip is rendered in this process through ``worker.render_clip`` (with the preview
frame, which loads the first video as an image); after the first clip, no ``bpy.data``
collection may grow, for every kind of character: the procedural body (a new mesh per clip),
the mannequin (one action whose keys are overwritten) and a user rig from a .blend (a new
action per clip). Data-block counts are exact, unlike resident memory, whose slope is a bench
figure (``python -m kinetic_gan_addon.batch memory-bench``, docs/BATCH.md).

Blender 5.x must not draw on lavapipe, where its descriptor sets are never freed
(``compat.render.avoid_lavapipe``); that is checked in a fresh process, whose GPU backend is not
settled yet.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from batch_support import random_model, spec_text  # noqa: E402

from kinetic_gan_addon import scene  # noqa: E402
from kinetic_gan_addon.batch.blender import worker  # noqa: E402
from kinetic_gan_addon.batch.core import driver, memory  # noqa: E402
from kinetic_gan_addon.compat import render as compat_render  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
CLIPS = 6  # the first one warms up; the other five must leave every count as it was

CHARACTERS = {
    "body": '\n[character]\nkind = "body"\n',
    "mannequin": '\n[character]\nkind = "mannequin"\n',
    "blend": '\n[character]\nblend = "hero.blend"\narmature = "Hero"\npreset = "ntu25"\n',
}


def _spec(root: Path, character: str) -> Path:
    """One class × CLIPS clips × one camera × 8 frames at 64×48, numpy backend."""
    text = spec_text(random_model(root / "tiny.safetensors"), backend="numpy")
    text = text.replace('classes = ["walk", "jump"]', 'classes = ["walk"]')
    text = text.replace("clips_per_class = 1", f"clips_per_class = {CLIPS}")
    text = text.replace("[[cameras]]\nazimuth = 45\n", "")
    if character == "blend":
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene.add_reference_rig(bpy.context.scene, location=(0.3, 0.0, 0.0), name="Hero")
        bpy.ops.wm.save_as_mainfile(filepath=str(root / "hero.blend"), copy=True)
    path = root / "spec.toml"
    path.write_text(text + CHARACTERS[character], encoding="utf-8")
    return path


@pytest.mark.parametrize("character", list(CHARACTERS))
def test_no_datablock_collection_grows_from_clip_to_clip(character, tmp_path):
    p = driver.prepare(_spec(tmp_path, character))
    out = tmp_path / "out"
    try:
        counts = []
        for item in p.plan:
            worker.render_clip(item, out, p.spec, preview=True)
            counts.append(memory.datablock_counts(bpy.data))
        assert len(counts) == CLIPS
        for n, after in enumerate(counts[1:], start=2):
            assert memory.grown(counts[0], after) == {}, f"after clip {n}"
        assert counts[-1] == counts[0]  # nothing removed that the next clip needs either
    finally:
        worker._WORKERS.clear()
        bpy.ops.wm.read_factory_settings(use_empty=True)


def test_grown_names_only_the_collections_that_grew():
    assert memory.grown({"meshes": 2, "actions": 1}, {"meshes": 3, "actions": 1, "images": 1}) == {
        "images": (0, 1),
        "meshes": (2, 3),
    }
    assert memory.grown({"meshes": 3}, {"meshes": 2}) == {}


# The renderer's GL probe (one 8×8 Workbench frame) with lavapipe avoided first, as the renderer
# does; it prints the GPU backend and device Blender drew with.
DRAW = (
    "from kinetic_gan_addon.compat import render\n"
    "render.avoid_lavapipe()\n" + compat_render._PROBE + "import gpu, json\n"
    "print(json.dumps([gpu.platform.backend_type_get(), gpu.platform.renderer_get()]))\n"
)


@pytest.mark.skipif(bpy.app.version < (5, 0, 0), reason="Blender 4.x draws with OpenGL")
def test_blender_5_does_not_draw_on_lavapipe(tmp_path):
    if os.environ.get(compat_render.LAVAPIPE_ENV) == "1" or not compat_render.gl_available():
        pytest.skip("lavapipe allowed here (KINETIC_GAN_LAVAPIPE=1, or nothing else draws)")
    env = {k: v for k, v in os.environ.items() if k != compat_render.VK_DRIVERS_DISABLE}
    proc = subprocess.run(
        [sys.executable, "-c", DRAW, str(tmp_path / "frame.png")],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    backend, device = json.loads(proc.stdout.strip().splitlines()[-1])
    # lavapipe calls its Vulkan device "llvmpipe (LLVM …)", as Mesa's OpenGL driver does
    assert not (backend == "VULKAN" and device.startswith("llvmpipe")), (backend, device)


def test_memory_bench_reports_the_slope_and_what_grew(tmp_path):
    """The bench's own bookkeeping, on three tiny clips (its figures are not checked)."""
    from kinetic_gan_addon.batch.blender import memory_bench

    model = random_model(tmp_path / "tiny.safetensors")
    try:
        r = memory_bench.run(
            None, 3, tmp_path / "out", model=str(model), kind="mannequin", warmup=1
        )
    finally:
        worker._WORKERS.clear()
        bpy.ops.wm.read_factory_settings(use_empty=True)
    assert r["clips"] == 3 and r["character"] == "mannequin" and r["frames_per_clip"] == 16
    assert r["datablocks_grown"] == {}
    assert isinstance(r["slope_mb_per_clip"], float) and r["warmup_clips"] == 1
    assert len(list((tmp_path / "out" / "clips").iterdir())) == 3
    assert memory_bench.slope([1.0, 5.0, 6.0, 7.0], warmup=1) == pytest.approx(1.0)
