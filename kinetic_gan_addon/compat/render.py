"""Render engine and output-format names across Blender 4.2 … 5.3, in one place.

- EEVEE is ``BLENDER_EEVEE_NEXT`` in 4.2–4.5 and ``BLENDER_EEVEE`` again from 5.0.
- From 5.0, ``ImageFormatSettings.media_type`` must be ``'VIDEO'`` before ``file_format`` can be
  ``'FFMPEG'`` (and ``'IMAGE'`` before an image format).
- The H.264 encoder (x264 inside Blender's FFmpeg) picks its thread count from the CPUs the
  rendering thread may use, and the bytes of the video depend on it; :func:`one_encoder_thread`
  makes it one on every machine.
- Workbench and EEVEE need OpenGL. Without any GL context Blender aborts the whole process, so
  :func:`gl_available` renders one tiny frame in a *subprocess* (once per process) and
  :func:`resolve_engine` falls back to Cycles with a warning when that fails.
- Blender 5.x draws with Vulkan where it finds a Vulkan driver. On Mesa's software driver
  (lavapipe) its descriptor sets are never freed: Blender recycles a descriptor pool only when
  the driver reports it full, and lavapipe never does (it does not count a pool's sets), so every
  draw call keeps its set, about 9 KB per 64×48 Workbench frame, for the life of the process.
  :func:`avoid_lavapipe` hides lavapipe from the Vulkan loader before Blender's first draw;
  Blender then uses a hardware Vulkan driver, or OpenGL (Mesa's llvmpipe, as 4.x does), whose
  memory stays flat.

Callers use the engine names of the spec (``BLENDER_WORKBENCH``, ``BLENDER_EEVEE``, ``CYCLES``).
"""

import contextlib
import os
import subprocess
import sys
import tempfile
import warnings

import bpy

WORKBENCH = "BLENDER_WORKBENCH"
EEVEE = "BLENDER_EEVEE"
CYCLES = "CYCLES"
GL_ENGINES = (WORKBENCH, EEVEE)
# Set to "1"/"0" to skip the probe (a parent process that already probed passes it on).
GL_ENV = "KINETIC_GAN_GL_OK"
# Set to "1" to let Blender 5.x draw on lavapipe anyway (the frames of the renderer before it
# avoided lavapipe, byte for byte; memory grows with every frame). The probe sets it where
# lavapipe is the only way to draw.
LAVAPIPE_ENV = "KINETIC_GAN_LAVAPIPE"
# The Vulkan loader (1.3.234+; Blender 5.x ships one) skips the drivers whose manifest file
# matches one of these comma-separated patterns; lavapipe's is lvp_icd.<arch>.json.
VK_DRIVERS_DISABLE = "VK_LOADER_DRIVERS_DISABLE"
LAVAPIPE_DRIVER = "*lvp*"

_gl_ok: bool | None = None

_PROBE = """
import bpy, sys
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.render.engine = 'BLENDER_WORKBENCH'
sc.render.resolution_x = sc.render.resolution_y = 8
cam = bpy.data.objects.new('c', bpy.data.cameras.new('c'))
sc.collection.objects.link(cam)
sc.camera = cam
sc.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
"""


#: EEVEE's identifier: ``BLENDER_EEVEE_NEXT`` in 4.2–4.5, ``BLENDER_EEVEE`` from 5.0.
EEVEE_ID = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"


def engine_id(name: str) -> str:
    """Spec engine name → this Blender's identifier (``BLENDER_EEVEE`` ↔ ``BLENDER_EEVEE_NEXT``)."""
    if name in (EEVEE, "BLENDER_EEVEE_NEXT"):
        return EEVEE_ID
    if name in (WORKBENCH, CYCLES):
        return name
    raise ValueError(f"unknown render engine {name!r} (expected {WORKBENCH}, {EEVEE} or {CYCLES})")


def _probe_command(png: str) -> list[str]:
    if getattr(bpy.app, "module", False) or not bpy.app.binary_path:
        return [sys.executable, "-c", _PROBE, png]
    return [
        bpy.app.binary_path,
        "-b",
        "--factory-startup",
        "--python-expr",
        _PROBE,
        "--",
        png,
    ]


def _gpu_started() -> bool:
    """Whether this process has drawn already (5.x; its GPU backend is settled then)."""
    import gpu

    try:
        gpu.platform.backend_type_get()
    except SystemError:  # "requires the gpu module to be initialized"
        return False
    return True


def _disabled_drivers() -> list[str]:
    return [n for n in os.environ.get(VK_DRIVERS_DISABLE, "").split(",") if n]


def avoid_lavapipe() -> bool:
    """Keep Blender 5.x off lavapipe (see the module's notes) in this process and the processes
    it starts; call before anything is drawn. Returns whether lavapipe is hidden now.

    Does nothing in 4.x (OpenGL), with ``KINETIC_GAN_LAVAPIPE=1``, or once this process has
    drawn (its driver cannot change any more)."""
    if bpy.app.version < (5, 0, 0) or os.environ.get(LAVAPIPE_ENV) == "1":
        return False
    names = _disabled_drivers()
    if LAVAPIPE_DRIVER in names:
        return True
    if _gpu_started():
        return False
    os.environ[VK_DRIVERS_DISABLE] = ",".join([*names, LAVAPIPE_DRIVER])
    return True


def _allow_lavapipe() -> None:
    os.environ[LAVAPIPE_ENV] = "1"
    names = [n for n in _disabled_drivers() if n != LAVAPIPE_DRIVER]
    if names:
        os.environ[VK_DRIVERS_DISABLE] = ",".join(names)
    else:
        os.environ.pop(VK_DRIVERS_DISABLE, None)


def _probe() -> bool:
    with tempfile.TemporaryDirectory() as tmp:
        png = os.path.join(tmp, "probe.png")
        proc = subprocess.run(_probe_command(png), capture_output=True, timeout=300)
        return proc.returncode == 0 and os.path.isfile(png)


def gl_available() -> bool:
    """Whether OpenGL rendering works here: one 8×8 Workbench frame in a subprocess, cached.

    The probe draws as the renderer will, off lavapipe (:func:`avoid_lavapipe`). Where nothing
    else draws, lavapipe is allowed after all, with a warning: Blender's memory then grows with
    every frame rendered."""
    global _gl_ok
    if _gl_ok is None:
        hidden = avoid_lavapipe()
        env = os.environ.get(GL_ENV)
        if env in ("0", "1"):
            _gl_ok = env == "1"
        else:
            _gl_ok = _probe()
            if not _gl_ok and hidden:
                _allow_lavapipe()
                _gl_ok = _probe()
                if _gl_ok:
                    warnings.warn(
                        "neither OpenGL nor a hardware Vulkan driver works here, so Blender draws "
                        "on lavapipe (software Vulkan), which never frees its descriptor sets: "
                        "memory grows by about 9 KB per rendered frame",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                else:
                    del os.environ[LAVAPIPE_ENV]
                    avoid_lavapipe()
            os.environ[GL_ENV] = "1" if _gl_ok else "0"
    return _gl_ok


def resolve_engine(name: str) -> str:
    """The engine to use for spec engine ``name``: Cycles (with a warning) when GL is missing."""
    if name in GL_ENGINES or name == "BLENDER_EEVEE_NEXT":
        if not gl_available():
            warnings.warn(
                f"OpenGL is not available, so {name} cannot render here; using CYCLES instead",
                RuntimeWarning,
                stacklevel=2,
            )
            return CYCLES
        return EEVEE if name == "BLENDER_EEVEE_NEXT" else name
    return name


def set_engine(scene, name: str, samples: int | None = None) -> None:
    """Select engine ``name`` (spec naming) on ``scene`` with ``samples`` (engine's own default if None)."""
    scene.render.engine = engine_id(name)
    if samples is None:
        return
    if name == CYCLES:
        scene.cycles.samples = samples
        scene.cycles.device = "CPU"
    elif name == EEVEE:
        scene.eevee.taa_render_samples = samples
    elif name == WORKBENCH:
        # Workbench anti-aliasing takes a fixed set of sample counts.
        levels = [1, 5, 8, 11, 16, 32]
        level = max(v for v in levels if v <= max(1, samples))
        scene.display.render_aa = "OFF" if level == 1 else str(level)


def _set_media(image_settings, media: str) -> None:
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = media


def set_output_video_h264(scene, quality: str = "HIGH") -> None:
    """Write an MP4 (H.264) movie; ``quality`` is an ffmpeg constant-rate-factor name."""
    settings = scene.render.image_settings
    _set_media(settings, "VIDEO")
    settings.file_format = "FFMPEG"
    ffmpeg = scene.render.ffmpeg
    ffmpeg.format = "MPEG4"
    ffmpeg.codec = "H264"
    ffmpeg.constant_rate_factor = quality
    ffmpeg.audio_codec = "NONE"
    ffmpeg.gopsize = 12


@contextlib.contextmanager
def one_encoder_thread():
    """Render movies in the block with a one-thread H.264 encoder, whatever the machine.

    Blender lets x264 choose its threads: 1.5 per CPU the calling thread may run on (capped
    by the frame height), and the choice changes the bytes of the video (the settings text in
    the stream, and with frame threads the encoding itself). So from the start of each render
    job (``render_init``) to its first frame (``render_pre``), the span in which the movie
    writer opens the encoder, the calling thread is pinned to one of its CPUs; the frames
    themselves render with every CPU. Only this thread's affinity changes (Linux), and it is
    restored however the block ends. Without ``os.sched_setaffinity`` this does nothing.
    """
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    allowed = os.sched_getaffinity(0)
    # Several renderers on one machine spread over its CPUs for that short moment.
    cpu = sorted(allowed)[os.getpid() % len(allowed)]

    def pin(*_args):
        os.sched_setaffinity(0, {cpu})

    def unpin(*_args):
        os.sched_setaffinity(0, allowed)

    handlers = bpy.app.handlers
    handlers.render_init.append(pin)
    handlers.render_pre.append(unpin)
    try:
        yield
    finally:
        handlers.render_init.remove(pin)
        handlers.render_pre.remove(unpin)
        unpin()


def set_output_png(scene) -> None:
    """Write one 8-bit RGB PNG per frame."""
    settings = scene.render.image_settings
    _set_media(settings, "IMAGE")
    settings.file_format = "PNG"
    settings.color_mode = "RGB"
    settings.color_depth = "8"
    settings.compression = 15


def disable_stamps(scene) -> None:
    """No date, time or host metadata in the files: renders of the same frames are byte-identical.

    ``use_stamp_labels`` stays on: it is the inverse of a stamp flag ("hide labels"), and
    turning it off would make Blender write the render result's metadata into every image again
    (Cycles' render times among it)."""
    render = scene.render
    render.use_stamp = False
    for name in dir(render):
        if name.startswith("use_stamp_") and name != "use_stamp_labels":
            setattr(render, name, False)
    render.use_stamp_labels = True


def _ensure_nodes(idblock) -> None:
    """Materials and worlds have a node tree from 5.0 on (``use_nodes`` is deprecated there);
    4.x creates them without one until ``use_nodes`` is set."""
    if idblock.node_tree is None:
        idblock.use_nodes = True


def flat_material(name: str, rgba) -> bpy.types.Material:
    """A material of one colour for every engine (Principled base colour + viewport colour)."""
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = tuple(rgba)
    _ensure_nodes(mat)
    for node in mat.node_tree.nodes:
        if node.type == "BSDF_PRINCIPLED":
            node.inputs["Base Color"].default_value = tuple(rgba)
            node.inputs["Roughness"].default_value = 0.8
    return mat


def set_world_color(world, rgb) -> None:
    """Background colour for every engine: ``world.color`` (Workbench) and the Background node."""
    world.color = tuple(rgb)
    _ensure_nodes(world)
    for node in world.node_tree.nodes:
        if node.type == "BACKGROUND":
            node.inputs["Color"].default_value = (*rgb, 1.0)
            node.inputs["Strength"].default_value = 1.0
