"""The batch renderer's default character, the procedural body, in Blender (bpy).

The mesh Blender deforms is checked, not the armature: the joints read off the evaluated mesh
(affine combinations of the vertices that carry each joint) project within 1 px of the
labels, frame by frame; the body is closed and weighted to every bone; the same clip gives the
same body and look, another clip another; the mannequin is still there on request.
"""

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from batch_support import random_model  # noqa: E402

from kinetic_gan_addon.batch.blender import worker  # noqa: E402
from kinetic_gan_addon.batch.blender.stage import BODY_COLORS, Stage, first_frame  # noqa: E402
from kinetic_gan_addon.batch.core import body, clipdata, plan, pose  # noqa: E402
from kinetic_gan_addon.batch.core.cameras import project  # noqa: E402
from kinetic_gan_addon.batch.core.spec import parse_spec  # noqa: E402
from kinetic_gan_addon.deps import rigs  # noqa: E402

pytestmark = pytest.mark.bpy
J = rigs.J

SPEC = """\
[model]
path = "{model}"
backend = "numpy"

[motion]
classes = ["walk", "jump"]
frames = 6
seed = 5

[character]
kind = "{kind}"

[render]
resolution = [160, 120]

[outputs]
video = "png"

[[cameras]]
azimuth = 30
distance = 3.5
"""


def _spec(tmp_path, kind="body"):
    model = random_model(tmp_path / "tiny.safetensors")
    path = tmp_path / f"{kind}.toml"
    path.write_text(SPEC.format(model=model, kind=kind), encoding="utf-8")
    return parse_spec(path)


def _motion(stage, t=6):
    """The rig's rest joints, turning, walking forward, arms and knees bending."""
    names, _, rest, lengths = stage._ref
    rest_j = pose.rest_joints(names, rest, lengths)
    out = []
    for k in range(t):
        j = rest_j.copy()
        for side, sign in (("Left", 1), ("Right", -1)):
            a = 1.3 * k / t
            c, s = np.cos(a), np.sin(a)
            arm = np.array([[c, 0, -sign * s], [0, 1, 0], [sign * s, 0, c]])
            p = j[J[f"Shoulder{side}"]]
            for n in ("Elbow", "Wrist", "Hand", "HandTip", "Thumb"):
                j[J[n + side]] = p + arm @ (j[J[n + side]] - p)
            knee = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
            p = j[J[f"Knee{side}"]]
            for n in ("Ankle", "Foot"):
                j[J[n + side]] = p + knee @ (j[J[n + side]] - p)
        yaw = 0.4 * k / t
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        out.append(j @ rz.T * 1.05 + [0.0, -0.1 * k, 0.0])
    return np.array(out)


def _evaluated_vertices(obj) -> np.ndarray:
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    try:
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    m = np.array(obj.matrix_world, dtype=np.float64)
    return co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]


@pytest.fixture(scope="module")
def staged(tmp_path_factory):
    spec = _spec(tmp_path_factory.mktemp("body"))
    stage = Stage(spec, "BLENDER_WORKBENCH")
    yield spec, stage
    bpy.ops.wm.read_factory_settings(use_empty=True)


def test_the_body_is_closed_and_weighted_to_every_bone(staged):
    spec, stage = staged
    joints = _motion(stage)
    stage.pose("S001P001R001A001", joints, 30.0)
    mesh = stage.body.data
    edges = {}
    for poly in mesh.polygons:
        vs = list(poly.vertices)
        for a, b in zip(vs, vs[1:] + vs[:1], strict=True):
            key = (min(a, b), max(a, b))
            edges[key] = edges.get(key, 0) + 1
    assert set(edges.values()) == {2}
    assert all(p.use_smooth for p in mesh.polygons)
    groups = {g.index: g.name for g in stage.body.vertex_groups}
    bones = {b.name for b in stage.character.data.bones}
    assert set(groups.values()) == bones
    used = {groups[g.group] for v in mesh.vertices for g in v.groups if g.weight > 0}
    assert used == bones
    mod = stage.body.modifiers["Armature"]
    assert mod.object is stage.character and not mod.use_deform_preserve_volume
    assert BODY_COLORS in mesh.color_attributes
    assert stage.scene.display.shading.color_type == "VERTEX"


def test_mesh_joints_project_onto_the_labels(staged):
    spec, stage = staged
    joints = _motion(stage)
    name = "S001P001R001A001"
    stage.pose(name, joints, 30.0)
    built = stage.built
    names, _, rest, lengths = stage._ref
    rest_j = pose.rest_joints(names, rest, lengths)
    bands = body.joint_bands(built, rest_j)
    assert set(bands) == set(J)
    coef = {n: body.joint_coefficients(built.vertices[i], rest_j[J[n]]) for n, i in bands.items()}
    item = plan.build_plan(spec, ["walk", "jump", "run"], [0])[0]
    (view,) = clipdata.clip_cameras(item, joints, spec.render.resolution)
    labels_2d, _, _ = project(joints, view.K, view.extrinsic, *spec.render.resolution)
    worst = 0.0
    for t in range(len(joints)):
        stage.scene.frame_set(t + 1)
        v = _evaluated_vertices(stage.body)
        mesh_j = np.array([coef[n] @ v[bands[n]] for n in rigs.NTU_JOINTS])
        np.testing.assert_allclose(mesh_j, joints[t], atol=1e-3)  # metres (float32 vertices)
        uv, _, _ = project(mesh_j[None], view.K, view.extrinsic, *spec.render.resolution)
        worst = max(worst, float(np.abs(uv[0] - labels_2d[t]).max()))
    assert worst < 0.1  # pixels (the requirement is 1)
    # the rendered frame shows the body at its labelled joints (not the backdrop or floor)
    stage.aim(0, view.extrinsic, view.camera.focal_length)
    stage.light(item.lighting)
    img = stage.render_still(0, spec.base_dir / "still.png").astype(np.float64)
    stage.body.hide_render = True
    empty = stage.render_still(0, spec.base_dir / "empty.png").astype(np.float64)
    stage.body.hide_render = False
    for n in ("SpineMid", "SpineShoulder", "HipLeft", "KneeRight", "Head"):
        u, v = np.round(labels_2d[0, J[n]]).astype(int)
        assert np.abs(img[v, u] - empty[v, u]).sum() > 30, n


def test_same_clip_same_body_other_clip_other_body(staged):
    spec, stage = staged
    joints = _motion(stage)
    stage.pose("S001P001R001A001", joints, 30.0)
    first = (json.dumps(stage.character_info, sort_keys=True), stage.built.vertices.copy())
    colours = np.empty(len(stage.body.data.vertices) * 4, dtype=np.float32)
    stage.body.data.color_attributes[BODY_COLORS].data.foreach_get("color", colours)
    stage.pose("S001P001R002A001", joints, 30.0)
    other = json.dumps(stage.character_info, sort_keys=True)
    assert other != first[0]
    stage.pose("S001P001R001A001", joints, 30.0)
    assert json.dumps(stage.character_info, sort_keys=True) == first[0]
    np.testing.assert_array_equal(stage.built.vertices, first[1])
    again = np.empty_like(colours)
    stage.body.data.color_attributes[BODY_COLORS].data.foreach_get("color", again)
    np.testing.assert_array_equal(again, colours)
    info = stage.character_info
    assert info["kind"] == "body"
    assert set(info["shape"]) == {*body.SHAPE_RANGES, "bottoms"}
    assert {"skin_tone", "top", "bottoms", "shoes", "hair_style"} <= set(info["appearance"])
    assert 1.6 < info["measured"]["stature_m"] < 1.95
    # one mesh data-block whatever the number of clips
    assert len([m for m in bpy.data.meshes if m.name.startswith("KGAN_Body")]) == 1


def test_labels_record_the_body_and_the_mannequin_still_works(tmp_path):
    for kind in ("body", "mannequin"):
        (tmp_path / kind).mkdir()
        spec = _spec(tmp_path / kind, kind)
        w = worker.worker_for(spec)
        item = plan.build_plan(spec, ["walk", "jump", "run"], [0])[0]
        out = tmp_path / f"out_{kind}"
        worker.render_clip(item, out, spec, preview=True)
        lab = json.loads((worker.clip_dir(out, item) / "labels.json").read_text())
        assert lab["character"]["kind"] == kind
        assert ("appearance" in lab["character"]) == (kind == "body")
        frame = first_frame(worker.clip_dir(out, item) / worker.PREVIEW)
        assert frame.shape == (120, 160, 3) and frame.std() > 5
        if kind == "mannequin":
            assert w.stage.body is None
            assert w.stage.scene.display.shading.color_type == "OBJECT"
        worker._WORKERS.clear()
