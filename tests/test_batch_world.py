"""World HDRIs for EEVEE and Cycles: drawn per clip after every other draw, present in every
Blender target, and what actually backs a rendered frame."""

import json

import numpy as np
import pytest

from kinetic_gan_addon.batch.core.plan import build_plan
from kinetic_gan_addon.batch.core.spec import HDRI_NAMES, SpecError, spec_from_dict


def _spec(lighting, **extra):
    return spec_from_dict({"motion": {"classes": ["walk", "jump"], "clips_per_class": 4},
                           "lighting": lighting, **extra})  # fmt: skip


def _first_cycles_frame(tmp_path, name, lighting, camera, samples=1):
    """Render one 2-frame clip of a random model with Cycles at 64x48 (PNG frames); its first
    frame ``(48, 64, 3)`` (rows bottom-up, as Blender stores them) and its ``labels.json``."""
    bpy = pytest.importorskip("bpy")
    from batch_support import random_model

    from kinetic_gan_addon.batch.blender import worker
    from kinetic_gan_addon.batch.core.spec import check_classes
    from kinetic_gan_addon.deps import model_runtime

    model = random_model(tmp_path / "tiny.safetensors")
    spec = spec_from_dict({"model": {"path": str(model), "backend": "numpy"},
                           "motion": {"classes": ["walk"], "frames": 2, "seed": 1},
                           "render": {"engine": "CYCLES", "samples": samples, "resolution": [64, 48]},
                           "lighting": lighting,
                           "outputs": {"video": "png", "skeleton": False, "pyskl": False},
                           "cameras": [camera]},
                          tmp_path / "spec.toml")  # fmt: skip
    g = model_runtime.load_generator(spec.model.path)
    (item,) = build_plan(spec, list(g.classes), check_classes(spec, list(g.classes)))
    out = tmp_path / name
    try:
        worker.render_clip(item, out, spec)
    finally:
        worker._WORKERS.clear()
    clip = out / "clips" / item.name
    labels = json.loads((clip / "labels.json").read_text())
    png = sorted((clip / item.video_name(item.cameras[0])).glob("*.png"))[0]
    img = bpy.data.images.load(str(png))
    try:
        px = np.array(img.pixels[:], np.float32).reshape(48, 64, 4)[..., :3]
    finally:
        bpy.data.images.remove(img)
    return px, labels


def test_hdri_draws_have_their_own_stream_and_stay_in_range():
    none = build_plan(_spec({"hdri": "none"}), ["walk", "jump"], [0, 1])
    auto = build_plan(_spec({"hdri_strength": [0.5, 2.0]}), ["walk", "jump"], [0, 1])
    for a, b in zip(none, auto):
        assert a.lighting.hdri == "" and b.lighting.hdri in HDRI_NAMES
        assert (a.psi, a.cameras) == (b.psi, b.cameras)
        assert a.lighting.sun_strength == b.lighting.sun_strength
        assert 0.5 <= b.lighting.hdri_strength <= 2.0 and 0 <= b.lighting.hdri_rotation < 360
    assert len({b.lighting.hdri for b in auto}) > 1
    only = build_plan(_spec({"hdri": ["forest"]}), ["walk", "jump"], [0, 1])
    assert {b.lighting.hdri for b in only} == {"forest"}


@pytest.mark.parametrize(
    "lighting,match",
    [({"hdri": ["moon"]}, r"lighting\.hdri: expected \"auto\", \"none\" or a list of city"),
     ({"hdri": "forest"}, r"lighting\.hdri"), ({"hdri_strength": [-1, 1]}, "must be ≥ 0")],
)  # fmt: skip
def test_bad_hdri_fields_are_named(lighting, match):
    with pytest.raises(SpecError, match=match):
        _spec(lighting)


def test_every_hdri_ships_with_this_blender():
    pytest.importorskip("bpy")
    from kinetic_gan_addon.batch.blender.world import hdri_path

    assert all(hdri_path(n).stat().st_size > 1000 for n in HDRI_NAMES)
    with pytest.raises(FileNotFoundError, match="no world HDRI 'moon'"):
        hdri_path("moon")


def test_a_cycles_frame_is_backed_by_its_hdri(tmp_path):
    frames = {}
    for hdri in ("none", ["forest"]):
        px, labels = _first_cycles_frame(tmp_path, str(hdri), {"hdri": hdri, "floor": False},
                                         {"azimuth": 0, "elevation": 0})  # fmt: skip
        frames[str(hdri)] = (px, labels["lighting"])
    plain, plain_lit = frames["none"]
    forest, forest_lit = frames["['forest']"]
    assert "hdri" not in plain_lit and forest_lit["hdri"]["name"] == "forest"
    top = slice(0, 8)  # sky rows, above the body
    assert plain[top].std(axis=(0, 1)).max() < 0.01  # a plain backdrop: one colour
    assert forest[top].std(axis=(0, 1)).max() > 0.02  # the HDRI: an image behind the body
    assert np.abs(forest[top].mean(axis=(0, 1)) - plain[top].mean(axis=(0, 1))).max() > 0.02


def test_sun_colour_temperatures_are_drawn_apart_and_are_black_bodies():
    """``sun_temperature``: 6500 K (the default) is a white sun and changes nothing; a range is
    drawn per clip from a stream of its own; warm suns are red, cold ones blue."""
    from kinetic_gan_addon.batch.core.plan import kelvin_to_rgb

    white = build_plan(_spec({}), ["walk", "jump"], [0, 1])
    warm = build_plan(_spec({"sun_temperature": [3000, 5000]}), ["walk", "jump"], [0, 1])
    for a, b in zip(white, warm, strict=True):
        assert a.lighting.sun_temperature == 6500 and a.lighting.sun_rgb == (1.0, 1.0, 1.0)
        assert (a.psi, a.cameras, a.lighting.sun_strength, a.lighting.hdri) == (
            b.psi, b.cameras, b.lighting.sun_strength, b.lighting.hdri)  # fmt: skip
        assert 3000 <= b.lighting.sun_temperature <= 5000
    assert len({b.lighting.sun_temperature for b in warm}) == len(warm)
    reds = [kelvin_to_rgb(k) for k in (2000, 3000, 4500, 6500, 9000, 14000)]
    assert [r[2] / r[0] for r in reds] == sorted(r[2] / r[0] for r in reds)  # bluer as it heats
    assert kelvin_to_rgb(2700)[0] == 1.0 and kelvin_to_rgb(2700)[2] < 0.2  # tungsten: orange
    with pytest.raises(SpecError, match="lighting.sun_temperature"):
        _spec({"sun_temperature": 500})


def test_the_sun_gets_its_colour_and_labels_record_it(tmp_path):
    pytest.importorskip("bpy")
    from kinetic_gan_addon.batch.blender.stage import Stage
    from kinetic_gan_addon.batch.core import clipdata

    spec = spec_from_dict({"motion": {"classes": ["walk"]},
                           "lighting": {"sun_temperature": [2500, 3000]},
                           "render": {"engine": "CYCLES"}}, tmp_path / "s.toml")  # fmt: skip
    (item,) = build_plan(spec, ["walk"], [0])
    stage = Stage(spec, "CYCLES")
    stage.light(item.lighting)
    assert tuple(stage.sun.data.color) == pytest.approx(item.lighting.sun_rgb, abs=1e-6)
    lab = clipdata._lighting_label(item, "CYCLES")
    assert lab["sun_temperature_k"] == item.lighting.sun_temperature
    assert lab["sun_rgb"] == list(item.lighting.sun_rgb)
    plain = build_plan(_spec({}), ["walk"], [0])[0]
    assert "sun_rgb" not in clipdata._lighting_label(plain, "CYCLES")


def test_floor_patterns_are_drawn_apart_and_coloured_per_tile():
    from kinetic_gan_addon.batch.core.plan import FLOOR_CELL, Floor

    plain = build_plan(_spec({}), ["walk", "jump"], [0, 1])
    drawn = build_plan(_spec({"floor_pattern": "random", "floor_tile": [0.4, 1.2]}),
                       ["walk", "jump"], [0, 1])  # fmt: skip
    for a, b in zip(plain, drawn, strict=True):
        assert a.floor == Floor()
        assert (a.psi, a.cameras, a.lighting) == (b.psi, b.cameras, b.lighting)
        assert 0.4 <= b.floor.tile <= 1.2 and b.floor.pattern in ("plain", "checker", "tiles")
    assert len({b.floor.pattern for b in drawn}) > 1
    # a checker alternates tile by tile, tiles of whole cells
    f = Floor("checker", 0.6, ((0.1, 0.1, 0.1), (0.9, 0.9, 0.9)))
    centres = (np.arange(12)[:, None] + 0.5) * FLOOR_CELL * np.array([[1.0, 0.0]])
    rgb = f.cell_colours(centres)[:, 0]
    assert rgb.tolist() == [0.1] * 3 + [0.9] * 3 + [0.1] * 3 + [0.9] * 3
    t = Floor("tiles", 0.4, ((0.5, 0.5, 0.5),), 0.3, seed=7).cell_colours(centres)[:, 0]
    assert np.all(t[0::2] == t[1::2]) and len(set(t[0::2].tolist())) > 1
    assert np.all(np.abs(t - 0.5) <= 0.15 + 1e-9)
    with pytest.raises(SpecError, match="floor_pattern"):
        _spec({"floor_pattern": "marble"})


def test_lit_engines_draw_darker_floors_by_default():
    """``floor_pattern = "auto"``: Workbench keeps the plain grey plane; EEVEE and Cycles draw a
    floor per clip, each colour within the documented values, recorded in the labels."""
    from kinetic_gan_addon.batch.core import clipdata
    from kinetic_gan_addon.batch.core.plan import FLOOR_GREY, Floor

    names, ids = ["walk", "jump"], [0, 1]
    flat = build_plan(_spec({}), names, ids)
    assert all(i.floor == Floor() for i in flat)
    assert "floor" not in clipdata._lighting_label(flat[0], "BLENDER_WORKBENCH")
    for engine in ("CYCLES", "BLENDER_EEVEE"):
        lit = build_plan(_spec({}, render={"engine": engine}), names, ids)
        same = build_plan(_spec({"floor_pattern": "random"}, render={"engine": engine}), names, ids)
        assert [i.floor for i in lit] == [i.floor for i in same]
        assert len({i.floor.pattern for i in lit}) > 1
        for item in lit:
            rgb = np.asarray(item.floor.colours)
            assert rgb.max() <= 0.6 + 1e-9 and rgb.max() < max(FLOOR_GREY)
            dark = rgb.max(axis=1)  # the HSV value of each colour
            if item.floor.pattern == "checker":
                assert 0.05 - 1e-9 <= dark[0] <= 0.2 + 1e-9 and 0.3 - 1e-9 <= dark[1]
            label = clipdata._lighting_label(item, engine)["floor"]
            assert label["pattern"] == item.floor.pattern and label["rgb"] == rgb.tolist()
    plain = build_plan(_spec({"floor_pattern": "plain"}, render={"engine": "CYCLES"}), names, ids)
    assert all(i.floor == Floor() for i in plain)


def test_a_patterned_floor_is_rendered_with_its_tiles(tmp_path):
    bpy = pytest.importorskip("bpy")
    from kinetic_gan_addon.batch.blender.stage import BODY_COLORS, Stage

    spec = spec_from_dict({"motion": {"classes": ["walk"]},
                           "lighting": {"floor_pattern": "checker", "floor_tile": 0.6}},
                          tmp_path / "s.toml")  # fmt: skip
    (item,) = build_plan(spec, ["walk"], [0])
    stage = Stage(spec, "BLENDER_WORKBENCH")
    stage.pattern_floor(item.floor)
    mesh = stage.floor.data
    colours = np.empty(len(mesh.loops) * 4, np.float32)
    mesh.color_attributes[BODY_COLORS].data.foreach_get("color", colours)
    per_face = colours.reshape(-1, 4, 4)
    assert np.all(per_face == per_face[:, :1])  # one colour a cell
    assert len(np.unique(per_face[:, 0, 0])) == 2  # a checker of two colours
    # and the render shows them: the floor below the horizon is not one colour
    from kinetic_gan_addon.batch.core.cameras import look_at

    stage.light(item.lighting)
    stage.aim(0, look_at([0, 0, 1], 0, 30, 4), 35.0)
    img = stage.render_still(0, tmp_path / "floor.png").astype(np.float64)
    floor_rows = img[-20:].reshape(-1, 3).mean(1)
    assert np.percentile(floor_rows, 90) - np.percentile(floor_rows, 10) > 15  # two tile shades
    assert bpy.data.objects["KGAN_Floor"] == stage.floor


def test_a_sunlit_floor_is_not_clipped_to_white_in_a_lit_render(tmp_path):
    lighting = {"hdri": ["sunrise"], "hdri_strength": [1.4, 1.4], "sun_strength": [4, 4],
                "sun_elevation": [70, 70], "floor_pattern": "plain"}  # fmt: skip
    px, _ = _first_cycles_frame(tmp_path, "out", lighting, {"azimuth": 0, "elevation": 30}, 4)
    floor = px[:6]  # image rows run bottom-up: the floor in front of the feet
    # with Blender's "Standard" view transform this floor is pure white (1.0 in every channel)
    assert floor.max() < 0.97 and floor.mean() > 0.3
