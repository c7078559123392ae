"""Depth, object index and joint visibility from triangles (kinetic_gan_addon.batch.core.raster):
checked against closed-form depths of planes and boxes seen by the batch renderer's cameras."""

import numpy as np
import pytest

from kinetic_gan_addon.batch.core import cameras, raster

W, H = 80, 60


def _quad(corners) -> np.ndarray:
    """Two triangles of the quad ``a b c d`` (in order round its edge)."""
    a, b, c, d = (np.asarray(p, float) for p in corners)
    return np.stack([np.stack([a, b, c]), np.stack([a, c, d])])


def _box(lo, hi) -> np.ndarray:
    """The 12 triangles of an axis-aligned box."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    p = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.concatenate([_quad(p[list(q)]) for q in quads])


def _rays(K):
    """Camera-space directions with z = 1 through every pixel centre, (H, W, 3)."""
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)


def _camera():
    K = cameras.intrinsics(35.0, 36.0, W, H)
    E = cameras.look_at([0.0, 0.0, 1.0], azimuth_deg=20.0, elevation_deg=15.0, distance=4.0)
    return K, E


def test_a_plane_facing_the_camera_has_its_distance_where_it_covers_the_image():
    K = cameras.intrinsics(35.0, 36.0, W, H)
    tris = _quad([[-0.5, -0.4, 3.0], [0.5, -0.4, 3.0], [0.5, 0.4, 3.0], [-0.5, 0.4, 3.0]])
    depth, index = raster.rasterize(tris, np.array([7, 7]), K, W, H)
    rays = _rays(K)
    inside = (np.abs(rays[..., 0] * 3.0) <= 0.5) & (np.abs(rays[..., 1] * 3.0) <= 0.4)
    assert np.array_equal(index == 7, inside)
    assert np.allclose(depth[inside], 3.0, atol=1e-6)
    assert np.isinf(depth[~inside]).all() and (index[~inside] == 0).all()


def test_a_floor_reaching_behind_the_camera_has_the_exact_depth_of_every_pixel():
    """The floor's corners lie behind the camera: clipped at the near plane, it still covers the
    image below the horizon, with the ray-plane depth at each pixel (perspective-correct)."""
    K, E = _camera()
    floor = _quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]])
    depth, index = raster.rasterize(cameras.to_camera(floor, E), np.array([2, 2]), K, W, H)
    # the floor in camera coordinates: n . x = c
    n = E[:3, :3] @ np.array([0.0, 0.0, 1.0])
    c = n @ E[:3, 3]
    denom = _rays(K) @ n
    expected = np.where(denom * c > 0, c / np.where(denom == 0, 1, denom), np.inf)
    rays = _rays(K)
    world = np.einsum(
        "ji,hwj->hwi",
        E[:3, :3],
        rays * np.where(np.isfinite(expected), expected, 0)[..., None] - E[:3, 3],
    )
    hit = np.isfinite(expected) & (np.abs(world[..., :2]) < 50).all(-1)  # the floor is 100 m wide
    assert hit[-1].all() and not hit[0].any()  # the bottom row sees floor, the top row sky
    assert np.array_equal(index[hit] == 2, np.ones(hit.sum(), bool))
    assert np.allclose(depth[hit], expected[hit], rtol=1e-5)


def test_the_nearer_surface_wins_and_keeps_its_id():
    K, E = _camera()
    floor = _quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]])
    box = _box([-0.3, -0.3, 0.0], [0.3, 0.3, 1.8])
    tris = np.concatenate([floor, box])
    ids = np.array([2] * len(floor) + [1] * len(box))
    depth, index = raster.rasterize(cameras.to_camera(tris, E), ids, K, W, H)
    alone, _ = raster.rasterize(cameras.to_camera(floor, E), ids[:2], K, W, H)
    person = index == 1
    assert person.sum() > 100
    assert (depth[person] < alone[person]).all()  # the box stands in front of the floor there
    assert np.array_equal(depth[~person], alone[~person])
    # a box face's depth: the front faces of an axis-aligned box seen from its front-right
    centre = cameras.to_camera(np.array([[0.0, 0.0, 0.9]]), E)[0, 2]
    assert np.median(depth[person]) == pytest.approx(centre - 0.3, abs=0.15)


def test_joint_codes_outside_visible_self_occluded_and_occluded():
    K = cameras.intrinsics(35.0, 36.0, W, H)
    torso = _box([-0.2, -0.3, 2.8], [0.2, 0.3, 3.2])  # the person, 2.8 m to 3.2 m away
    wall = _box([0.3, -0.3, 1.9], [0.6, 0.3, 2.0])  # another object, in front on the right
    tris = np.concatenate([torso, wall])
    ids = np.array([1] * len(torso) + [5] * len(wall))
    depth, index = raster.rasterize(tris, ids, K, W, H)
    joints = np.array(
        [
            [0.0, 0.0, 3.0],  # inside the torso, 0.2 m behind its front: visible
            [0.0, 0.0, 3.6],  # behind the torso: hidden by the person
            [0.45, 0.0, 2.5],  # behind the wall: hidden by another object
            [-0.6, 0.0, 3.0],  # beside the body, nothing in front: visible
            [0.0, 0.0, -1.0],  # behind the camera
            [5.0, 0.0, 3.0],  # outside the image
        ]
    )
    uv = np.stack([K[0, 0] * joints[:, 0] / joints[:, 2] + K[0, 2],
                   K[1, 1] * joints[:, 1] / joints[:, 2] + K[1, 2]], -1)  # fmt: skip
    codes = raster.joint_visibility(uv, joints[:, 2], depth, index, person=1, radius=0.25)
    assert codes.tolist() == [
        raster.VISIBLE,
        raster.SELF_OCCLUDED,
        raster.OCCLUDED,
        raster.VISIBLE,
        raster.OUTSIDE,
        raster.OUTSIDE,
    ]
    # a radius smaller than the joint's depth inside its body part calls it hidden
    tight = raster.joint_visibility(uv[:1], joints[:1, 2], depth, index, person=1, radius=0.1)
    assert tight.tolist() == [raster.SELF_OCCLUDED]


def test_large_scenes_are_rasterized_in_chunks_with_the_same_result(monkeypatch):
    K, E = _camera()
    floor = _quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]])
    tris = np.concatenate([floor, _box([-0.3, -0.3, 0.0], [0.3, 0.3, 1.8])])
    ids = np.arange(1, len(tris) + 1)
    whole = raster.rasterize(cameras.to_camera(tris, E), ids, K, W, H)
    monkeypatch.setattr(raster, "_CHUNK", 97)
    chunked = raster.rasterize(cameras.to_camera(tris, E), ids, K, W, H)
    assert np.array_equal(whole[0], chunked[0]) and np.array_equal(whole[1], chunked[1])


def test_depth_png_is_millimetres_with_zero_for_nothing():
    d = np.array([[1.2345, np.inf], [0.0004, 70.0]], np.float32)
    assert raster.depth_to_png16(d).tolist() == [[1234, 0], [0, 0]]
    assert raster.depth_to_png16(d).dtype == np.uint16


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_grey_pngs_round_trip(tmp_path, dtype):
    from kinetic_gan_addon.batch.core import png

    img = np.random.default_rng(0).integers(0, np.iinfo(dtype).max, (7, 9), dtype=dtype)
    png.write(tmp_path / "a.png", img)
    back = png.read(tmp_path / "a.png")
    assert back.dtype == dtype and np.array_equal(back, img)


def test_a_16_bit_png_reads_in_blender(tmp_path):
    """Blender's own image reader (what a user opens the depth maps with) sees the millimetres."""
    bpy = pytest.importorskip("bpy")
    from kinetic_gan_addon.batch.core import png

    mm = np.array([[0, 1000, 65535], [2500, 40000, 7]], np.uint16)
    png.write(tmp_path / "d.png", mm)
    img = bpy.data.images.load(str(tmp_path / "d.png"))
    try:
        assert img.is_float  # 16-bit PNGs load as float buffers
        img.colorspace_settings.name = "Non-Color"
        px = np.array(img.pixels[:], np.float64).reshape(2, 3, img.channels)[::-1, :, 0]
        assert np.allclose(px * 65535, mm, atol=0.6)
    finally:
        bpy.data.images.remove(img)


def test_channel_writer_writes_masks_depth_and_visibility(tmp_path):
    """One clip of two frames seen by two cameras: a box person on a floor, a wall in front of
    the person for the second camera only; files named per camera and frame, codes per joint."""
    from kinetic_gan_addon.batch.core import channels, png
    from kinetic_gan_addon.batch.core.clipdata import View
    from kinetic_gan_addon.batch.core.plan import CameraPlan

    views = []
    for index, az in ((1, 0.0), (2, 90.0)):
        cam = CameraPlan(azimuth=az, index=index)
        ext = cam.extrinsics([0.0, 0.0, 1.0], 2, 30.0)
        views.append(View(cam, cam.K(W, H), ext, f"S001C{index:03d}P001R001A001"))
    floor = _quad([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]])
    person = _box([-0.2, -0.15, 0.0], [0.2, 0.15, 1.7])
    wall = _box([-2.5, -1.0, 0.0], [-2.0, 1.0, 2.5])  # on -x: in front of camera 2 (azimuth 90)
    tris = np.concatenate([floor, person, wall])
    ids = np.array([2] * 2 + [1] * 12 + [3] * 12)
    joints = np.array([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.6]]] * 2)  # (T=2, V=2, 3)
    writer = channels.ChannelWriter(tmp_path, views, joints, (W, H), True, True, True)
    for t in range(2):
        writer.add_frame(t, tris, ids, person.reshape(-1, 3))
    names = writer.finish()
    assert sorted(names) == sorted(
        [
            f"{v.name}_{kind}/{t:06d}.png"
            for v in views
            for kind in ("mask", "depth")
            for t in (1, 2)
        ]
        + ["visibility_C001.npy", "visibility_C002.npy"]
    )
    mask = png.read(tmp_path / f"{views[0].name}_mask/000001.png")
    depth = png.read(tmp_path / f"{views[0].name}_depth/000001.png")
    assert mask.dtype == np.uint8 and depth.dtype == np.uint16
    assert {0, 1, 2} <= set(np.unique(mask).tolist())  # the wall may show at the side
    # the person's front face, 4 m from camera 1 less its half-depth, within a few millimetres
    centre = np.array([H // 2, W // 2])
    assert mask[tuple(centre)] == 1 and abs(int(depth[tuple(centre)]) - 3850) < 10
    assert (depth[mask == 0] == 0).all() and (depth[mask > 0] > 0).all()
    # the two joints lie 0.15 m behind the box's front for camera 1: visible; the wall hides
    # them from camera 2
    assert np.load(tmp_path / "visibility_C001.npy").tolist() == [[1, 1], [1, 1]]
    assert np.load(tmp_path / "visibility_C002.npy").tolist() == [[3, 3], [3, 3]]
