"""The batch renderer's files do not depend on how many CPUs the process may use (bpy).

Blender lets the H.264 encoder (x264) choose its thread count from the CPUs the rendering
thread may run on, and the thread count changes the video's bytes. The renderer pins the
encoder to one thread (``compat.render.one_encoder_thread``); these tests render the same clip
in a process pinned to one CPU and in one with every CPU, and check the pin itself.

The frames are 64×64: x264 gives at most one thread per two rows of 16-pixel macroblocks, so a
frame height of 48 would get one thread on any machine and prove nothing.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from batch_support import assert_same_files, random_model, spec_text, tree  # noqa: E402

from kinetic_gan_addon.compat import render as compat_render  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
CAN_PIN = hasattr(os, "sched_setaffinity")
CPUS = sorted(os.sched_getaffinity(0)) if CAN_PIN else []
needs_two_cpus = pytest.mark.skipif(
    len(CPUS) < 2, reason="needs CPU affinity and at least two CPUs to compare with one"
)

# Starts the batch command with this process pinned to the CPU given first (the pin is
# inherited across exec).
PINNED = (
    "import os, sys; os.sched_setaffinity(0, {int(sys.argv[1])}); "
    "os.execv(sys.executable, [sys.executable, '-m', 'kinetic_gan_addon.batch', *sys.argv[2:]])"
)


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    """One clip (walk) × one camera × 8 frames at 64×64, numpy backend."""
    root = tmp_path_factory.mktemp("determinism")
    text = spec_text(random_model(root / "tiny.safetensors"), backend="numpy")
    text = text.replace('classes = ["walk", "jump"]', 'classes = ["walk"]')
    text = text.replace("resolution = [64, 48]", "resolution = [64, 64]")
    text = text.replace("[[cameras]]\nazimuth = 45\n", "")
    path = root / "spec.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _render(spec: Path, out: Path, cpu: int | None = None) -> dict[str, bytes]:
    args = ["render", str(spec), "--out", str(out)]
    if cpu is None:
        cmd = [sys.executable, "-m", "kinetic_gan_addon.batch", *args]
    else:
        cmd = [sys.executable, "-c", PINNED, str(cpu), *args]
    env = dict(os.environ)
    env[compat_render.GL_ENV] = "1" if compat_render.gl_available() else "0"
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return tree(out)


@needs_two_cpus
def test_one_cpu_and_every_cpu_give_the_same_files(spec, tmp_path):
    every = _render(spec, tmp_path / "every")
    one = _render(spec, tmp_path / "one", cpu=CPUS[-1])
    videos = [k for k in every if k.endswith(".mp4")]
    assert len(videos) == 1
    # x264's settings text in the stream names the thread count it used
    assert b" threads=1 " in every[videos[0]] and b" threads=1 " in one[videos[0]]
    assert_same_files(one, every)  # videos, labels, joints, manifest


def _tiny_movie_scene(path: Path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    engine = compat_render.WORKBENCH if compat_render.gl_available() else compat_render.CYCLES
    compat_render.set_engine(sc, engine, samples=1)
    sc.render.resolution_x = sc.render.resolution_y = 64
    sc.render.resolution_percentage = 100
    sc.frame_start, sc.frame_end = 1, 3
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    compat_render.disable_stamps(sc)
    compat_render.set_output_video_h264(sc)
    sc.render.filepath = str(path / "movie_")
    return sc


@pytest.mark.skipif(not CAN_PIN, reason="needs os.sched_setaffinity")
def test_encoder_pin_lasts_from_render_init_to_the_first_frame(tmp_path):
    """One CPU while the movie writer opens the encoder, every CPU for the frames; handlers
    and affinity are back as they were afterwards, also when the block raises."""
    sc = _tiny_movie_scene(tmp_path)
    seen = {}
    handlers = bpy.app.handlers
    before = (len(handlers.render_init), len(handlers.render_pre))

    def at_init(*_):
        seen["init"] = os.sched_getaffinity(0)

    def at_post(*_):
        seen.setdefault("post", os.sched_getaffinity(0))

    try:
        with compat_render.one_encoder_thread():
            handlers.render_init.append(at_init)  # runs after the pin
            handlers.render_post.append(at_post)
            bpy.ops.render.render(animation=True, scene=sc.name)
    finally:
        handlers.render_init.remove(at_init)
        handlers.render_post.remove(at_post)
        bpy.ops.wm.read_factory_settings(use_empty=True)
    assert len(seen["init"]) == 1 and seen["init"] <= set(CPUS)
    assert seen["post"] == set(CPUS)
    assert (len(handlers.render_init), len(handlers.render_pre)) == before
    assert os.sched_getaffinity(0) == set(CPUS)
    movie = list(tmp_path.glob("movie_*.mp4"))
    assert len(movie) == 1 and b" threads=1 " in movie[0].read_bytes()

    with pytest.raises(RuntimeError, match="boom"):
        with compat_render.one_encoder_thread():
            handlers.render_init[-1]()  # the pin, as a render job would call it
            assert len(os.sched_getaffinity(0)) == 1
            raise RuntimeError("boom")
    assert os.sched_getaffinity(0) == set(CPUS)
    assert (len(handlers.render_init), len(handlers.render_pre)) == before


def _png_text_keys(path: Path) -> list[str]:
    data, i, keys = path.read_bytes(), 8, []
    while i < len(data):
        n = int.from_bytes(data[i : i + 4], "big")
        if data[i + 4 : i + 8] in (b"tEXt", b"zTXt", b"iTXt"):
            keys.append(data[i + 8 : i + 8 + n].split(b"\0")[0].decode("latin-1"))
        i += 12 + n
    return keys


def test_cycles_frames_carry_no_render_times(tmp_path):
    """Cycles puts its render times in the render result's metadata; with the stamps off none
    of it is written into the image (else PNG frames of the same pixels differ run to run)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    compat_render.set_engine(sc, compat_render.CYCLES, samples=1)
    sc.render.resolution_x = sc.render.resolution_y = 8
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    compat_render.disable_stamps(sc)
    compat_render.set_output_png(sc)
    sc.render.filepath = str(tmp_path / "frame.png")
    try:
        bpy.ops.render.render(write_still=True, scene=sc.name)
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    assert _png_text_keys(tmp_path / "frame.png") == []
