"""compat.render: engine and output names on this Blender, and the OpenGL fallback."""

import os
import subprocess
import sys
import warnings

import pytest

bpy = pytest.importorskip("bpy")

from kinetic_gan_addon.compat import render as compat_render  # noqa: E402

pytestmark = pytest.mark.bpy


def test_engine_names(bpy_factory):
    sc = bpy_factory.context.scene
    expected = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"
    assert compat_render.engine_id("BLENDER_EEVEE") == expected
    assert compat_render.engine_id("BLENDER_EEVEE_NEXT") == expected
    for name in ("BLENDER_WORKBENCH", "BLENDER_EEVEE", "CYCLES"):
        compat_render.set_engine(sc, name, samples=4)
        assert sc.render.engine == compat_render.engine_id(name)
    assert sc.cycles.samples == 4
    compat_render.set_engine(sc, "BLENDER_WORKBENCH", samples=6)
    assert sc.display.render_aa == "5"
    with pytest.raises(ValueError, match="POVRAY"):
        compat_render.engine_id("POVRAY")


def test_output_formats(bpy_factory):
    sc = bpy_factory.context.scene
    compat_render.set_output_video_h264(sc)
    settings = sc.render.image_settings
    assert settings.file_format == "FFMPEG" and sc.render.ffmpeg.codec == "H264"
    if hasattr(settings, "media_type"):
        assert settings.media_type == "VIDEO"
    compat_render.set_output_png(sc)
    assert settings.file_format == "PNG"
    compat_render.disable_stamps(sc)
    assert not sc.render.use_stamp_date and not sc.render.use_stamp_hostname


def test_gl_fallback_to_cycles(monkeypatch):
    monkeypatch.setattr(compat_render, "_gl_ok", None)
    monkeypatch.setenv(compat_render.GL_ENV, "0")
    with pytest.warns(RuntimeWarning, match="OpenGL is not available.*CYCLES"):
        assert compat_render.resolve_engine("BLENDER_WORKBENCH") == "CYCLES"
    assert compat_render.resolve_engine("CYCLES") == "CYCLES"
    monkeypatch.setattr(compat_render, "_gl_ok", None)
    monkeypatch.setenv(compat_render.GL_ENV, "1")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compat_render.resolve_engine("BLENDER_EEVEE_NEXT") == "BLENDER_EEVEE"


def test_gl_probe_runs_in_a_subprocess(monkeypatch, tmp_path):
    """The probe itself: a child process renders one Workbench frame (it must not crash us)."""
    monkeypatch.setattr(compat_render, "_gl_ok", None)
    monkeypatch.delenv(compat_render.GL_ENV, raising=False)
    ok = compat_render.gl_available()
    assert os.environ[compat_render.GL_ENV] == ("1" if ok else "0")
    # the same answer as rendering a frame directly in a fresh process
    code = (
        "import bpy; sc = bpy.context.scene; sc.render.engine = 'BLENDER_WORKBENCH';"
        "sc.render.resolution_x = sc.render.resolution_y = 8; sc.render.filepath = sys.argv[1];"
        "bpy.ops.render.render(write_still=True)"
    )
    direct = subprocess.run(
        [sys.executable, "-c", "import sys;" + code, str(tmp_path / "probe.png")],
        capture_output=True,
    )
    assert ok == (direct.returncode == 0 and (tmp_path / "probe.png").is_file())


def test_material_and_world_colours(bpy_factory):
    mat = compat_render.flat_material("m", (0.1, 0.2, 0.3, 1.0))
    assert tuple(mat.diffuse_color) == pytest.approx((0.1, 0.2, 0.3, 1.0))
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    assert tuple(bsdf.inputs["Base Color"].default_value) == pytest.approx((0.1, 0.2, 0.3, 1.0))
    world = bpy.data.worlds.new("w")
    compat_render.set_world_color(world, (0.4, 0.5, 0.6))
    assert tuple(world.color) == pytest.approx((0.4, 0.5, 0.6))
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    assert tuple(bg.inputs["Color"].default_value)[:3] == pytest.approx((0.4, 0.5, 0.6))
