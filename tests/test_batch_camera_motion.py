"""Moving cameras: orbit, dolly and handheld shake over a clip (numpy), their spec checks, and
labels that follow the camera in every frame of a real render."""

import json
import math

import numpy as np
import pytest

from kinetic_gan_addon.batch.core.cameras import camera_path, look_at
from kinetic_gan_addon.batch.core.plan import build_plan
from kinetic_gan_addon.batch.core.spec import SpecError, spec_from_dict

TARGET = np.array([0.3, -0.2, 1.0])


def _position(ext):
    return -np.einsum("...ji,...j->...i", ext[..., :3, :3], ext[..., :3, 3])


def test_static_path_is_look_at_in_every_frame():
    ext = camera_path(TARGET, 30.0, 10.0, 4.0, 16, 30.0)
    assert ext.shape == (16, 4, 4)
    np.testing.assert_array_equal(ext, np.repeat(look_at(TARGET, 30.0, 10.0, 4.0)[None], 16, 0))


def test_orbit_and_dolly_are_centred_on_the_middle_frame():
    ext = camera_path(TARGET, 30.0, 10.0, 4.0, 9, 30.0, orbit_deg=40.0, dolly=-1.0)
    np.testing.assert_allclose(ext[4], look_at(TARGET, 30.0, 10.0, 4.0), atol=1e-12)
    pos = _position(ext)
    dist = np.linalg.norm(pos - TARGET, axis=1)
    np.testing.assert_allclose(dist, np.linspace(4.5, 3.5, 9), atol=1e-9)  # dolly in by 1 m
    off = pos - TARGET
    az = np.degrees(np.arctan2(-off[:, 0], off[:, 1]))  # azimuth 0 on +Y, counter-clockwise
    np.testing.assert_allclose(az, np.linspace(10.0, 50.0, 9), atol=1e-9)
    centre = np.einsum("tij,j->ti", ext[:, :3, :3], TARGET) + ext[:, :3, 3]
    np.testing.assert_allclose(centre[:, :2], 0.0, atol=1e-9)  # the target stays centred


def test_shake_turns_the_camera_in_place_by_at_most_its_amplitude():
    kw = dict(shake_deg=2.0, shake_hz=1.5, shake_phase=(0.1, 2.0, 4.0))
    still = camera_path(TARGET, 0.0, 10.0, 4.0, 60, 30.0)
    ext = camera_path(TARGET, 0.0, 10.0, 4.0, 60, 30.0, **kw)
    np.testing.assert_allclose(_position(ext), _position(still), atol=1e-9)
    r = ext[:, :3, :3]
    np.testing.assert_allclose(
        r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    turn = np.degrees(np.arccos(np.clip(np.einsum("ti,ti->t", r[:, 2], still[:, 2, :3]), -1, 1)))
    assert 0.5 < turn.max() <= 2.0 * math.sqrt(2) + 1e-9  # pan and tilt together
    again = camera_path(TARGET, 0.0, 10.0, 4.0, 60, 30.0, **kw)
    np.testing.assert_array_equal(ext, again)


def _spec(cameras, **motion):
    return spec_from_dict({"motion": {"classes": ["walk", "jump"], "seed": 3, **motion},
                           "cameras": cameras})  # fmt: skip


def test_shake_phases_have_their_own_stream_so_other_draws_do_not_change():
    plain = _spec([{"azimuth": 0, "jitter": {"azimuth": 5}}, {"azimuth": 45}], psi=[0.5, 1.0])
    shaky = _spec([{"azimuth": 0, "jitter": {"azimuth": 5}}, {"azimuth": 45, "shake": 1.0}],
                  psi=[0.5, 1.0])  # fmt: skip
    a = build_plan(plain, ["walk", "jump"], [0, 1])
    b = build_plan(shaky, ["walk", "jump"], [0, 1])
    for x, y in zip(a, b):
        assert x.psi == y.psi and x.lighting == y.lighting and x.cameras[0] == y.cameras[0]
        assert y.cameras[1].moves and not x.cameras[1].moves and not y.cameras[0].moves
        assert y.cameras[1].shake_phase != (0.0, 0.0, 0.0)
    assert b[0].cameras[1].shake_phase != b[1].cameras[1].shake_phase  # drawn per clip


@pytest.mark.parametrize(
    "cam,match",
    [
        ({"orbit": 400}, r"cameras\[0\]\.orbit: expected from -360 to 360"),
        ({"shake": -1}, r"cameras\[0\]\.shake: expected from 0 to 10"),
        ({"shake": 11}, r"cameras\[0\]\.shake: expected from 0 to 10"),
        ({"shake_hz": 0}, r"cameras\[0\]\.shake_hz: expected a number > 0"),
        ({"shake_hz": 20}, r"cameras\[0\]\.shake_hz: expected from 0 to 15"),
        ({"distance": 1.0, "dolly": 2.0}, r"cameras\[0\]\.distance: .*half the dolly"),
    ],
)
def test_bad_camera_motion_is_named(cam, match):
    with pytest.raises(SpecError, match=match):
        _spec([cam])


def test_labels_follow_a_moving_camera_in_every_rendered_frame(tmp_path):
    """A real render (in this process): every frame's 2D labels are the joints seen through the
    keyed Blender camera of that frame; a static clip after it has no camera keys left."""
    pytest.importorskip("bpy")
    from batch_support import random_model
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from kinetic_gan_addon.batch.blender import worker
    from kinetic_gan_addon.batch.core.spec import check_classes
    from kinetic_gan_addon.deps import model_runtime

    model = random_model(tmp_path / "tiny.safetensors")
    cams = [{"azimuth": 20, "orbit": 60, "dolly": -1.5, "shake": 2.0, "shake_hz": 2.0}]
    spec = spec_from_dict({"model": {"path": str(model), "backend": "numpy"},
                           "motion": {"classes": ["walk"], "frames": 12, "seed": 5},
                           "render": {"resolution": [64, 48]}, "outputs": {"video": "none"},
                           "cameras": cams}, tmp_path / "spec.toml")  # fmt: skip
    g = model_runtime.load_generator(spec.model.path)
    (item,) = build_plan(spec, list(g.classes), check_classes(spec, list(g.classes)))
    try:
        worker.render_clip(item, tmp_path / "out", spec)
        stage = worker.worker_for(spec).stage
        clip = tmp_path / "out" / "clips" / item.name
        joints = np.load(clip / "joints3d.npy").astype(np.float64)
        labels = json.loads((clip / "labels.json").read_text())
        (cam_label,) = labels["cameras"]
        assert cam_label["motion"]["orbit_deg"] == 60.0 and len(cam_label["extrinsics"]) == 12
        ext = np.array(cam_label["extrinsics"])
        assert not np.allclose(ext[0], ext[-1])
        uv = np.load(clip / "joints2d_C001.npy")
        sc, cam = stage.scene, stage.cameras[0]
        stage.aim(0, ext, cam_label["focal_length_mm"])
        w, h = spec.render.resolution
        checked = 0
        for t in range(spec.motion.frames):
            sc.frame_set(t + 1)
            for v in range(25):
                p = world_to_camera_view(sc, cam, Vector(joints[t, v].tolist()))
                if p.z > 0:
                    expect = (p.x * w - 0.5, (1.0 - p.y) * h - 0.5)
                    np.testing.assert_allclose(uv[t, v], expect, atol=0.01)
                    checked += 1
        assert checked > 200
        stage.aim(0, ext[0], cam_label["focal_length_mm"])  # a static clip after a moving one
        assert cam.animation_data is None or cam.animation_data.action is None
    finally:
        worker._WORKERS.clear()
