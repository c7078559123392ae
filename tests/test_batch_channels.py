"""The opt-in label channels in real renders (bpy): person masks against Blender's own
silhouette render, depth against the floor's closed-form depth, joint visibility against the
masks and the NTU tracking states."""

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from batch_support import random_model  # noqa: E402

from kinetic_gan_addon.batch.blender import scene_mesh, worker  # noqa: E402
from kinetic_gan_addon.batch.core import channels, driver, plan, png, raster  # noqa: E402
from kinetic_gan_addon.batch.core.cameras import project  # noqa: E402
from kinetic_gan_addon.batch.core.spec import parse_spec  # noqa: E402

pytestmark = pytest.mark.bpy

SPEC = """\
[model]
path = "{model}"
backend = "numpy"

[motion]
classes = ["walk"]
frames = 4
seed = 3

[character]
kind = "{kind}"

[render]
resolution = [320, 240]

[outputs]
video = "none"
pyskl = false
contact_sheet = false
masks = true
depth = true
visibility = true

[[cameras]]
azimuth = 30
distance = 3.5

[[cameras]]
azimuth = 120
distance = 4.5
elevation = 25
"""


@pytest.fixture(scope="module", params=["body", "mannequin"])
def rendered(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    model = random_model(tmp / "tiny.safetensors")
    (tmp / "spec.toml").write_text(SPEC.format(model=model, kind=request.param), "utf-8")
    spec = parse_spec(tmp / "spec.toml")
    item = plan.build_plan(spec, ["walk", "jump", "run"], [0])[0]
    out = tmp / "out"
    entries = worker.render_clip(item, out, spec)
    yield spec, item, worker.clip_dir(out, item), entries
    worker._WORKERS.clear()
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _silhouette(stage, camera: int, frame: int, path) -> np.ndarray:
    """Blender's own render of the person alone: flat white on black, no anti-aliasing."""
    sc = stage.scene
    shading = sc.display.shading
    saved = (shading.light, shading.color_type, tuple(shading.single_color), sc.display.render_aa,
             tuple(sc.world.color), shading.show_shadows, shading.show_cavity)  # fmt: skip
    hidden = [o for o in sc.objects if o.type == "MESH" and not o.hide_render]
    person = [o for o in hidden if scene_mesh.descends_from(o, stage.character)]
    try:
        shading.light, shading.color_type, shading.single_color = "FLAT", "SINGLE", (1, 1, 1)
        sc.display.render_aa = "OFF"
        sc.world.color = (0, 0, 0)
        shading.show_shadows = shading.show_cavity = False
        for o in hidden:
            o.hide_render = o not in person
        sc.frame_set(frame)
        img = stage.render_still(camera, path)  # renders frame_start: set it for the still
    finally:
        for o in hidden:
            o.hide_render = False
        (shading.light, shading.color_type, shading.single_color, sc.display.render_aa,
         sc.world.color, shading.show_shadows, shading.show_cavity) = saved  # fmt: skip
    return img.mean(axis=2) > 127


def test_every_channel_file_is_written_and_listed(rendered):
    spec, item, clip, entries = rendered
    listed = {e["path"].split("/", 2)[-1] for e in entries}
    for cam in item.cameras:
        sample = item.video_name(cam)
        for t in range(1, item.frames + 1):
            assert f"{sample}_mask/{t:06d}.png" in listed
            assert f"{sample}_depth/{t:06d}.png" in listed
        assert f"visibility_C{cam.index:03d}.npy" in listed
        codes = np.load(clip / f"visibility_C{cam.index:03d}.npy")
        assert codes.shape == (item.frames, 25) and codes.dtype == np.uint8
        assert set(np.unique(codes).tolist()) <= set(raster.VISIBILITY_CODES)
    lab = json.loads((clip / "labels.json").read_text())
    assert set(lab["channels"]) == {"masks", "depth", "visibility"}
    assert lab["channels"]["masks"]["ids"]["person"] == channels.PERSON


def test_the_person_mask_is_blenders_silhouette(rendered):
    """IoU of the mask's person pixels with Blender's own silhouette render, every camera."""
    spec, item, clip, _ = rendered
    stage = worker.worker_for(spec).stage
    views = worker.clipdata.clip_cameras(
        item, np.load(clip / "joints3d.npy"), spec.render.resolution
    )
    for c, view in enumerate(views):
        stage.aim(c, view.extrinsic, view.camera.focal_length)
        stage.scene.frame_start = 1
        sil = _silhouette(stage, c, 1, spec.base_dir / f"sil{c}.png")
        mask = png.read(clip / f"{view.name}_mask/000001.png") == channels.PERSON
        iou = (sil & mask).sum() / (sil | mask).sum()
        assert sil.sum() > 500 and iou >= 0.99, (view.name, iou, sil.sum(), mask.sum())


def test_depth_is_the_floors_distance_and_the_persons_range(rendered):
    spec, item, clip, _ = rendered
    w, h = spec.render.resolution
    joints = np.load(clip / "joints3d.npy")
    views = worker.clipdata.clip_cameras(item, joints, spec.render.resolution)
    for view in views:
        ext = view.extrinsics[0]
        depth = png.read(clip / f"{view.name}_depth/000001.png").astype(np.float64) / 1000
        index = png.read(clip / f"{view.name}_mask/000001.png")
        # the floor (z = 0 in the world) along each pixel's ray, in camera z
        u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        rays = np.stack([(u - view.K[0, 2]) / view.K[0, 0], (v - view.K[1, 2]) / view.K[1, 1],
                         np.ones_like(u)], -1)  # fmt: skip
        n = ext[:3, :3] @ np.array([0.0, 0.0, 1.0])
        floor = (n @ ext[:3, 3]) / (rays @ n)
        on_floor = index == channels.FLOOR
        assert on_floor.sum() > 1000
        np.testing.assert_allclose(depth[on_floor], floor[on_floor], atol=0.0006)
        person = index == channels.PERSON
        _, _, cam = project(joints[:1], view.K, ext, w, h)
        z = cam[0, :, 2]
        assert (depth[person] > z.min() - 0.4).all() and (depth[person] < z.max() + 0.4).all()


def test_visible_joints_lie_on_the_person_or_before_the_background(rendered):
    spec, item, clip, _ = rendered
    joints = np.load(clip / "joints3d.npy")
    views = worker.clipdata.clip_cameras(item, joints, spec.render.resolution)
    seen = set()
    for view in views:
        codes = np.load(clip / f"visibility_C{view.camera.index:03d}.npy")
        seen |= set(np.unique(codes).tolist())
        uv = np.load(clip / f"joints2d_C{view.camera.index:03d}.npy")
        for t in range(item.frames):
            mask = png.read(clip / f"{view.name}_mask/{t + 1:06d}.png")
            px = np.rint(uv[t]).astype(int)
            vis = codes[t] == raster.VISIBLE
            on = mask[px[vis, 1], px[vis, 0]]
            # a visible joint's pixel shows the person, or nothing in front of it
            assert np.isin(on, [channels.PERSON, channels.FLOOR, 0]).all()
    # a person seen from two sides hides some of its own joints
    assert raster.VISIBLE in seen and raster.SELF_OCCLUDED in seen


def test_skeleton_tracking_states_follow_visibility(rendered):
    spec, item, clip, _ = rendered
    view_cam = item.cameras[0]
    codes = np.load(clip / f"visibility_C{view_cam.index:03d}.npy")
    inframe = np.load(clip / f"joints2d_C{view_cam.index:03d}_inframe.npy")
    lines = (clip / f"{item.video_name(view_cam)}.skeleton").read_text().splitlines()
    states, i = [], 1
    for _ in range(int(lines[0])):  # frames
        n_bodies = int(lines[i])
        i += 1
        for _ in range(n_bodies):
            i += 1  # body info
            n_joints = int(lines[i])
            i += 1
            states.append([int(float(lines[i + j].split()[11])) for j in range(n_joints)])
            i += n_joints
    states = np.array(states)
    expected = np.where(inframe, np.where(codes == raster.VISIBLE, 2, 1), 0)
    np.testing.assert_array_equal(states, expected)


OCCLUDED_SPEC = """\
[model]
path = "default"
backend = "numpy"

[motion]
classes = ["walk"]
frames = 3
seed = 4

[occluders]
count = 2
distance = [0.8, 1.0]
spread = 0
width = [0.9, 1.0]
height = [1.2, 1.3]

[render]
resolution = [320, 240]

[outputs]
video = "none"
pyskl = false
contact_sheet = false
masks = true
visibility = true

[[cameras]]
azimuth = 0
distance = 4.0
"""


def test_occluders_stand_between_camera_and_person_and_hide_the_legs(tmp_path):
    """Two boxes placed towards the only camera: they are in the mask as other objects, the
    joints behind them are coded hidden by another object, and labels.json records them (the
    bundled model's walk: a body on the floor)."""
    (tmp_path / "spec.toml").write_text(OCCLUDED_SPEC, "utf-8")
    prepared = driver.prepare(tmp_path / "spec.toml")
    spec, item = prepared.spec, prepared.plan[0]
    assert (
        item.class_name == "walk"
        and len(item.occluders) == 2
        and {o.toward_camera for o in item.occluders} == {1}
    )
    try:
        worker.render_clip(item, tmp_path / "out", spec)
        clip = worker.clip_dir(tmp_path / "out", item)
        lab = json.loads((clip / "labels.json").read_text())
        assert [o["toward_camera"] for o in lab["occluders"]] == [1, 1]
        assert all(1.2 <= o["size"][2] <= 1.3 for o in lab["occluders"])
        sample = item.video_name(item.cameras[0])
        mask = png.read(clip / f"{sample}_mask/000001.png")
        assert (mask == channels.OTHER).sum() > 1000
        codes = np.load(clip / "visibility_C001.npy")
        ankles = [model_runtime_joint("AnkleLeft"), model_runtime_joint("AnkleRight")]
        assert (codes[:, ankles] == raster.OCCLUDED).mean() > 0.5
        head = model_runtime_joint("Head")
        assert (codes[:, head] == raster.VISIBLE).all()  # 1.3 m boxes leave the head in sight
    finally:
        worker._WORKERS.clear()
        bpy.ops.wm.read_factory_settings(use_empty=True)


def model_runtime_joint(name: str) -> int:
    from kinetic_gan_addon.deps import rigs

    return rigs.J[name]
