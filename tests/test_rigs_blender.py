"""Retargeting checked by Blender itself: real rigs, real CMU motion, Blender's pose evaluation.

Each rig gets two CMU clips (a dance for directions and twists, a walk for the root path and foot
contacts), written as keyframes; after ``frame_set`` the evaluated pose bones are compared with
the source segments.
"""

from __future__ import annotations

import lzma

import numpy as np
import pytest

import rigs
from rigs import contact
from rigs.skeleton import J

pytestmark = pytest.mark.bpy
bpy = pytest.importorskip("bpy")
cmu = pytest.importorskip("model_runtime.data.cmu")

DANCE, WALK = "05/05_02", "02/02_01"
FRAMES = 150
SKIP = 2  # the first resampled frames still carry the converter's T-pose


@pytest.fixture(scope="module")
def motion(shared_dir):
    root = shared_dir / "data" / "cmu_daz_bvh" / "bvh"
    out = {}
    for name in (DANCE, WALK):
        x = cmu.clip_to_ntu25(root / f"{name}.bvh.xz", 120.0, 30.0)
        out[name] = x[SKIP : SKIP + FRAMES]
    return out


def build_armature(name, names, parents, heads, tails, rolls):
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    ebs = []
    for n, h, t, r in zip(names, heads, tails, rolls):
        eb = arm.edit_bones.new(n)
        eb.head, eb.tail, eb.roll = tuple(h), tuple(t), float(r)
        ebs.append(eb)
    for eb, p in zip(ebs, parents):
        if p is not None and p != -1:
            eb.parent = ebs[p] if isinstance(p, int) else arm.edit_bones[p]
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def rest_of(obj) -> rigs.RigRest:
    bones = obj.data.bones
    return rigs.RigRest.from_arrays(
        [b.name for b in bones],
        [b.parent.name if b.parent else None for b in bones],
        np.array([np.array(b.matrix_local) for b in bones]),
        lengths=[b.length for b in bones],
    )


def play(obj, res) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keyframe ``res`` on ``obj``; Blender's evaluated heads, tails, matrices per frame."""
    obj.animation_data_clear()
    moving = [
        i for i in range(len(res.bones)) if not np.allclose(res.rotations[:, i], [1, 0, 0, 0])
    ]
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
        pb.rotation_quaternion = (1, 0, 0, 0)
        pb.location = (0, 0, 0)
    root = obj.pose.bones[res.root_bone]
    for f in range(len(res.rotations)):
        for i in moving:
            pb = obj.pose.bones[res.bones[i]]
            pb.rotation_quaternion = tuple(res.rotations[f, i])
            pb.keyframe_insert("rotation_quaternion", frame=f + 1)
        root.location = tuple(res.root_location[f])
        root.keyframe_insert("location", frame=f + 1)
    scene = bpy.context.scene
    names = [b.name for b in obj.data.bones]
    t, b = len(res.rotations), len(names)
    heads, tails, mats = np.zeros((t, b, 3)), np.zeros((t, b, 3)), np.zeros((t, b, 4, 4))
    for f in range(t):
        scene.frame_set(f + 1)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        world = ev.matrix_world
        for i, n in enumerate(names):
            pb = ev.pose.bones[n]
            heads[f, i], tails[f, i] = world @ pb.head, world @ pb.tail
            mats[f, i] = np.array(world @ pb.matrix)
    mats[..., :3, :3] /= np.linalg.norm(mats[..., :3, 0], axis=-1)[..., None, None]
    return heads, tails, mats  # world space


def _angle(u, v):
    c = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def check_rig(obj, preset, motion, expect_scale=None):
    """Retarget both clips onto ``obj`` and check what Blender evaluates; returns the numbers."""
    rest = rest_of(obj)
    obj_matrix = np.array(obj.matrix_world)
    world_rest = rest.transformed(obj_matrix)[0]
    plan = rigs.retarget_plan(world_rest, preset)
    out = {}
    x = motion[DANCE]
    res = rigs.retarget(x, rest, preset, armature_matrix=obj_matrix)
    assert np.isfinite(res.rotations).all() and np.isfinite(res.root_location).all()
    heads, tails, mats = play(obj, res)
    assert np.isfinite(mats).all()

    def point(j):
        b, f = plan.point_src[j]
        return heads[:, b] + f * (tails[:, b] - heads[:, b])

    def direction_errors(x):
        errs = []
        for rp in plan.roles:
            src = x[:, J[rp.role.b]] - x[:, J[rp.role.a]]
            if rp.name == "pelvis":
                rig = point("HipLeft") - point("HipRight")
            else:
                rig = point(rp.role.b) - heads[:, rp.chain[0]]
            errs.append(_angle(rig, src))
        errs = np.concatenate(errs)
        return float(np.median(errs)), float(np.percentile(errs, 95))

    out["median"], out["p95"] = direction_errors(x)
    assert out["median"] <= 2.0 and out["p95"] <= 5.0, out

    # hands (thumb) and feet (shin) twist: the rest reference carried by the evaluated bone
    twist = []
    for role in ("hand.L", "hand.R", "foot.L", "foot.R"):
        rp = plan.by_name[role]
        b = rp.chain[-1]
        kind, p, q = rp.role.ref
        if q not in plan.point_src:
            continue
        ref_rest = plan.points[J[q]] - plan.points[J[p]]
        d_world = mats[:, b, :3, :3] @ world_rest.matrices[b, :3, :3].T
        carried = np.einsum("tij,j->ti", d_world, ref_rest)
        axis = x[:, J[rp.role.b]] - x[:, J[rp.role.a]]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        src_ref = x[:, J[q]] - x[:, J[p]]

        def flat(v, axis=axis):
            return v - np.sum(v * axis, -1, keepdims=True) * axis

        twist.append(_angle(flat(carried), flat(src_ref)))
    out["twist_max"] = float(np.max(np.concatenate(twist)))
    assert out["twist_max"] <= 10.0, out

    # walk: root path scale and foot skating after foot lock
    w = motion[WALK]
    res = rigs.retarget(w, rest, preset, foot_lock=True, armature_matrix=obj_matrix)
    heads, tails, _ = play(obj, res)
    assert np.isfinite(heads).all()
    out["walk_median"], out["walk_p95"] = direction_errors(w)
    assert out["walk_median"] <= 2.0 and out["walk_p95"] <= 5.0, out
    s = res.report["scale"]
    if expect_scale is not None:
        assert s == pytest.approx(expect_scale, rel=1e-6)
    base = point("SpineBase")
    src_path = np.linalg.norm(np.diff(w[:, J["SpineBase"], :2], axis=0), axis=-1).sum()
    rig_path = np.linalg.norm(np.diff(base[:, :2], axis=0), axis=-1).sum()
    out["path_ratio"] = float(rig_path / (s * src_path))
    assert out["path_ratio"] == pytest.approx(1.0, abs=0.03)
    out["skate_src"] = res.report["foot_skate_source"]
    out["skate_after"] = res.report["foot_skate_after"]
    leg = contact.source_leg_length(w)
    touch = contact.detect_contacts(w, contact.source_ground(w), 30.0, leg)
    # the lower contact foot's sole (ankle or toe, less its rest height above the rig's rest
    # floor) is on the ground: z = 0, or the rest floor for a rig standing on z = 0 at rest
    sole = np.full(len(w), np.inf)
    for f, side in enumerate(("Left", "Right")):
        low = np.inf
        for j in (f"Ankle{side}", f"Foot{side}"):
            low = np.minimum(low, point(j)[:, 2] - (plan.points[J[j], 2] - plan.floor))
        sole = np.where(touch[:, f], np.minimum(sole, low), sole)
    rest_floor_on_zero = -0.05 * plan.leg_length <= plan.floor <= 0.15 * plan.leg_length
    floor = plan.floor if rest_floor_on_zero else 0.0
    out["contact_height"] = float(np.abs(sole[np.isfinite(sole)] - floor).max() / s)
    assert out["contact_height"] < 0.005, out  # source metres (IK reach limits: mm)
    for f, side in enumerate(("Left", "Right")):
        ankle = point(f"Ankle{side}") / s  # what Blender shows, in source metres
        evaluated = contact.skating(ankle, touch[:, f], 30.0)
        source = contact.skating(w[:, J[f"Ankle{side}"]], touch[:, f], 30.0)
        assert evaluated <= source + 1e-6, (side, evaluated, source)
    return out


def test_rigify_metarig(bpy_factory, motion):
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    try:
        bpy.ops.object.armature_human_metarig_add()
        obj = bpy.context.active_object
        out = check_rig(obj, rigs.load_preset("rigify_metarig"), motion)
        mapped = rigs.auto_map(rest_of(obj).names, rest_of(obj).parents, rest_of(obj))
        assert mapped.roles == rigs.load_preset("rigify_metarig").roles
    finally:
        addon_utils.disable("rigify", default_set=True)
    print("rigify metarig", out)


def test_bvh_import(bpy_factory, motion, shared_dir, tmp_path):
    src = shared_dir / "data" / "cmu_daz_bvh" / "bvh" / "13" / "13_11.bvh.xz"
    text = lzma.open(src, "rt").read()
    head, _, frames = text.partition("MOTION")
    lines = frames.strip().splitlines()
    path = tmp_path / "clip.bvh"  # the hierarchy and three frames are all the test needs
    path.write_text(head + "MOTION\nFrames: 3\n" + "\n".join(lines[1:2] + lines[2:5]) + "\n")
    bpy.ops.import_anim.bvh(filepath=str(path))  # centimetres, Blender's default axes
    obj = bpy.context.active_object
    rest = rest_of(obj)
    auto = rigs.auto_map(rest.names, rest.parents, rest)
    assert auto.roles == rigs.load_preset("cmu_daz").roles and auto.confidence == 1.0
    out = check_rig(obj, rigs.load_preset("cmu_daz"), motion)
    assert out  # numbers printed for the record
    print("cmu bvh", out)


def synthetic_rig(pose: str, scale: float, seed: int, fbx: bool = False):
    """A Blender-named rig with other proportions than NTU's, a 3-bone spine, twist bones on the
    upper arms, random rolls; ``pose`` "T" (arms level) or "A" (arms 40° down, elbows bent)."""
    rng = np.random.default_rng(seed)
    p = {"hips": (0, 0, 1.02), "spine": (0, 0.01, 1.12), "spine.001": (0, 0.0, 1.25),
         "chest": (0, 0.0, 1.38), "neck": (0, 0.01, 1.55), "head": (0, -0.01, 1.66)}  # fmt: skip
    bones = [("hips", None, "hips", (0, 0, 1.12)), ("spine", "hips", "spine", "spine.001"),
             ("spine.001", "spine", "spine.001", "chest"), ("chest", "spine.001", "chest", "neck"),
             ("neck", "chest", "neck", "head"), ("head", "neck", "head", (0, -0.01, 1.85))]  # fmt: skip
    for s, x in (("L", 1), ("R", -1)):
        drop = np.radians(40.0 if pose == "A" else 0.0)
        sh = np.array([0.17 * x, 0.02, 1.50])

        def arm(r, fwd=0.0, sh=sh, x=x, drop=drop):
            return tuple(sh + [r * np.cos(drop) * x, fwd, -r * np.sin(drop)])

        bend = -0.04 if pose == "A" else 0.0
        pts = {"sh": tuple(sh), "mid": arm(0.14), "el": arm(0.28, bend), "wr": arm(0.52),
               "hd": arm(0.61), "th": arm(0.58, -0.06)}  # fmt: skip
        bones += [
            (f"shoulder.{s}", "chest", (0.02 * x, 0.0, 1.50), pts["sh"]),
            (f"upper_arm.{s}", f"shoulder.{s}", pts["sh"], pts["mid"]),
            (f"upper_arm.{s}.001", f"upper_arm.{s}", pts["mid"], pts["el"]),
            (f"forearm.{s}", f"upper_arm.{s}.001", pts["el"], pts["wr"]),
            (f"hand.{s}", f"forearm.{s}", pts["wr"], pts["hd"]),
            (f"thumb.{s}", f"hand.{s}", pts["wr"], pts["th"]),
            (f"thigh.{s}", "hips", (0.11 * x, 0.0, 1.0), (0.12 * x, -0.01, 0.55)),
            (f"shin.{s}", f"thigh.{s}", (0.12 * x, -0.01, 0.55), (0.12 * x, 0.03, 0.09)),
            (f"foot.{s}", f"shin.{s}", (0.12 * x, 0.03, 0.09), (0.13 * x, -0.12, 0.02)),
            (f"toe.{s}", f"foot.{s}", (0.13 * x, -0.12, 0.02), (0.13 * x, -0.18, 0.02)),
        ]
    names = [b[0] for b in bones]
    heads = np.array([p[b[2]] if isinstance(b[2], str) else b[2] for b in bones]) * scale
    tails = np.array([p[b[3]] if isinstance(b[3], str) else b[3] for b in bones]) * scale
    rolls = rng.uniform(-np.pi, np.pi, len(bones))
    if fbx:  # Y-up bone data in centimetres under a 90° X rotation and 0.01 scale
        heads = heads[:, [0, 2, 1]] * [1, 1, -1] * 100
        tails = tails[:, [0, 2, 1]] * [1, 1, -1] * 100
    obj = build_armature(f"synthetic_{pose}", names, [b[1] for b in bones], heads, tails, rolls)
    if fbx:
        obj.rotation_euler = (np.pi / 2, 0.0, 0.0)
        obj.scale = (0.01, 0.01, 0.01)
        bpy.context.view_layer.update()
    return obj


@pytest.mark.parametrize(
    "pose,scale,fbx", [("T", 0.01, False), ("A", 100.0, False), ("A", 1, True)]
)
def test_synthetic_rigs(bpy_factory, motion, pose, scale, fbx):
    """T- and A-pose, random rolls, scaled; the last one Y-up like an FBX import."""
    obj = synthetic_rig(pose, scale, seed=7, fbx=fbx)
    rest = rest_of(obj)
    preset = rigs.auto_map(rest.names, rest.parents, rest)
    assert preset.unmapped == [] and preset.roles["upper_arm.L"] == [
        "upper_arm.L",
        "upper_arm.L.001",
    ]
    legs = rest.lengths[[rest.index("thigh.L"), rest.index("shin.L")]].sum() * (0.01 if fbx else 1)
    src = contact.source_leg_length(motion[WALK])
    out = check_rig(obj, preset, motion, expect_scale=legs / src)
    print(pose, scale, "fbx" if fbx else "", out)


def test_reference_rig(bpy_factory, motion):
    ref = rigs.reference_rig()
    obj = build_armature("ntu25", ref.names, ref.parents, ref.heads, ref.tails, ref.rolls)
    rest = rest_of(obj)
    order = [rest.index(n) for n in ref.names]  # Blender lists bones parents first
    assert np.allclose(rest.matrices[order], ref.rest().matrices, atol=1e-5)  # numpy == Blender
    out = check_rig(obj, rigs.load_preset("ntu25"), motion)
    print("ntu25", out)
