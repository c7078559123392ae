"""The retargeting solver without Blender: exactness, rest-pose and scale independence, chains,
temporal continuity, root motion and foot contacts."""

from __future__ import annotations

import numpy as np
import pytest

import rigs
from rigs import contact
from rigs.linalg import quat_to_matrix
from rigs.skeleton import J
from rigs.synthetic import synthetic_motion


@pytest.fixture(scope="module")
def motion():
    """Synthetic motion with its generating rotations (ground truth for the reference rig)."""
    x, q = synthetic_motion(240, seed=3)
    return x, q


@pytest.fixture(scope="module")
def real(shared_dir):
    """Real CMU motion: a walk (contacts, root path) and a dance, 30 fps (first frames dropped:
    they still carry the converter's T-pose)."""
    cmu = pytest.importorskip("model_runtime.data.cmu")
    root = shared_dir / "data" / "cmu_daz_bvh" / "bvh"
    walk = cmu.clip_to_ntu25(root / "02" / "02_01.bvh.xz", 120.0, 30.0)[2:]
    dance = cmu.clip_to_ntu25(root / "05" / "05_02.bvh.xz", 120.0, 30.0)[2:200]
    return walk, dance


def _angle(u, v):
    c = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def posed_segments(rest, preset, res):
    """Per role ``(T, 3)``: the posed rig's vector from the chain's first head to its end point."""
    plan = rigs.retarget_plan(rest, preset)
    heads, tails = rigs.pose_heads_tails(rest, res.rotations, res.root_location, res.root_bone)

    def point(j):
        b, f = plan.point_src[j]
        return heads[:, b] + f * (tails[:, b] - heads[:, b])

    out = {}
    for rp in plan.roles:
        if rp.name == "pelvis":
            out[rp.name] = point("HipLeft") - point("HipRight")
        else:
            out[rp.name] = point(rp.role.b) - heads[:, rp.chain[0]]
    return out, point


def source_segments(x):
    return {r: x[:, J[role.b]] - x[:, J[role.a]] for r, role in rigs.ROLES.items()}


def test_reference_rig_reproduces_source_directions(motion):
    x, _ = motion
    rest = rigs.reference_rig().rest()
    res = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    seg, _ = posed_segments(rest, "ntu25", res)
    src = source_segments(x)
    for role, v in seg.items():
        assert _angle(v, src[role]).max() < 1e-4, role
    assert res.rotations.shape == (len(x), len(rest.names), 4)
    assert np.allclose(np.linalg.norm(res.rotations, axis=-1), 1.0)


def test_hand_rotations_match_the_generating_pose(motion):
    """Where the twist is observable (the thumb fixes the hand's) the solver finds the true
    world rotation; a foot's roll about its own axis is not observable from ankle and toe."""
    x, q_true = motion
    rest = rigs.reference_rig().rest()
    res = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    for bone in ("Hand.L", "Hand.R"):
        i = rest.index(bone)
        # world rotations of the bone: compare the posed frames directly
        a = rigs.forward_kinematics(rest, q_true)[:, i, :3, :3]
        locs = np.zeros(res.rotations.shape[:2] + (3,))
        b = rigs.forward_kinematics(rest, res.rotations, locs)[:, i, :3, :3]
        cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1) / 2
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-3, bone


def _variant(pose: str, scale: float, seed: int) -> rigs.RigRest:
    """The reference rig in T- or A-pose (arms 45° down), random rolls, scaled."""
    ref = rigs.reference_rig()
    heads, tails = ref.heads.copy(), ref.tails.copy()
    if pose == "A":
        for s, sign in (("L", 1), ("R", -1)):
            pivot = heads[ref.names.index(f"UpperArm.{s}")].copy()
            a = np.radians(45.0) * sign
            rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
            for n in ("UpperArm", "Forearm", "Hand", "HandTip", "Thumb"):
                i = ref.names.index(f"{n}.{s}")
                heads[i] = pivot + rot @ (heads[i] - pivot)
                tails[i] = pivot + rot @ (tails[i] - pivot)
    rolls = np.random.default_rng(seed).uniform(-np.pi, np.pi, len(ref.names))
    return rigs.RigRest.from_heads_tails(
        ref.names, ref.parents, heads * scale, tails * scale, rolls
    )


def test_rest_pose_and_roll_independence(real):
    """T-pose, A-pose and random rolls give the same posed joints."""
    x = real[1]
    base = None
    for pose, seed in (("T", 0), ("A", 1), ("A", 2)):
        rest = _variant(pose, 1.0, seed)
        res = rigs.retarget(x, rest, "ntu25", foot_lock=False)
        _, point = posed_segments(rest, "ntu25", res)
        pts = np.stack([point(j) for j in rigs.NTU_JOINTS], axis=1)
        if base is None:
            base = pts
        assert np.abs(pts - base).max() < 1e-6, pose


def test_scale_independence(real):
    x = real[0]
    small, big = _variant("T", 0.01, 5), _variant("T", 100.0, 5)
    a = rigs.retarget(x, small, "ntu25")
    b = rigs.retarget(x, big, "ntu25")
    dots = np.abs(np.sum(a.rotations * b.rotations, -1))
    assert dots.min() > 1 - 1e-9
    assert np.allclose(b.root_location, a.root_location * 1e4, rtol=1e-6, atol=1e-9)
    assert b.report["scale"] == pytest.approx(a.report["scale"] * 1e4)
    assert a.report["foot_skate_after"] == pytest.approx(b.report["foot_skate_after"], abs=1e-9)


def test_chain_shares_rotation_and_unmapped_bones_rest(real):
    """A 3-bone spine bends evenly; bones outside the preset keep the identity rotation."""
    x = real[1]
    ref = rigs.reference_rig()
    names, parents = list(ref.names), list(ref.parents)
    heads, tails = list(ref.heads), list(ref.tails)
    spine = names.index("Spine")
    h, t = heads[spine], tails[spine]
    tails[spine] = h + (t - h) / 3
    for k in (1, 2):  # Spine -> Spine.001 -> Spine.002 -> Chest
        names.append(f"Spine.00{k}")
        heads.append(h + (t - h) * k / 3)
        tails.append(h + (t - h) * (k + 1) / 3)
        parents.append(len(names) - 2 if k == 2 else spine)
    parents[names.index("Chest")] = len(names) - 1
    rest = rigs.RigRest.from_heads_tails(names, parents, np.array(heads), np.array(tails))
    preset = rigs.load_preset("ntu25")
    preset.roles["spine"] = ["Spine", "Spine.001", "Spine.002"]
    res = rigs.retarget(x, rest, preset, foot_lock=False)
    seg, _ = posed_segments(rest, preset, res)
    assert _angle(seg["spine"], source_segments(x)["spine"]).max() < 1e-4
    ang = [
        np.degrees(2 * np.arccos(np.clip(np.abs(res.rotations[:, rest.index(n), 0]), 0, 1)))
        for n in ("Spine.001", "Spine.002")
    ]
    big = ang[0] > 2.0
    assert big.any() and np.allclose(ang[0][big], ang[1][big], rtol=0.05)
    for n in ("HandTip.L", "Thumb.R"):
        assert np.array_equal(res.rotations[:, rest.index(n)], np.tile([1.0, 0, 0, 0], (len(x), 1)))


def test_temporal_continuity_through_straight_limbs():
    """Arms swinging through straight: no sign flips, no twist jumps."""
    t = np.arange(300) / 30.0
    x, _ = synthetic_motion(300, seed=11)
    # straighten the left arm for a while: put the wrist on the shoulder-elbow line
    s, e, w = J["ShoulderLeft"], J["ElbowLeft"], J["WristLeft"]
    straight = (t > 3) & (t < 6)
    d = x[:, e] - x[:, s]
    line = x[:, e] + d / np.linalg.norm(d, axis=-1, keepdims=True) * 0.25
    blend = np.clip(np.minimum(t - 3, 6 - t) * 2, 0, 1)[:, None] * straight[:, None]
    shift = blend * (line - x[:, w])
    for j in (w, J["HandLeft"], J["HandTipLeft"], J["ThumbLeft"]):
        x[:, j] += shift
    rest = rigs.reference_rig().rest()
    res = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    q = res.rotations
    assert (np.sum(q[1:] * q[:-1], -1) >= 0).all()
    step = np.degrees(2 * np.arccos(np.clip(np.sum(q[1:] * q[:-1], -1), -1, 1)))
    src = np.degrees(np.arccos(np.clip(np.sum(_unit(d[1:]) * _unit(d[:-1]), -1), -1, 1)))
    assert step[:, rest.index("UpperArm.L")].max() < max(20.0, 4 * src.max())


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_root_motion_modes(real):
    x = real[0]
    rest = rigs.reference_rig().rest()
    full = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    inplace = rigs.retarget(x, rest, "ntu25", in_place=True, foot_lock=False)
    none = rigs.retarget(x, rest, "ntu25", root_motion=False)
    assert np.array_equal(full.rotations, inplace.rotations)
    # Pelvis rest frame: bone Y is world +Z, so world X/Y live in local X/Z
    world = full.root_location @ rest.matrices[rest.index("Pelvis"), :3, :3].T
    world_in = inplace.root_location @ rest.matrices[rest.index("Pelvis"), :3, :3].T
    src = (x[:, J["SpineBase"]] - x[0, J["SpineBase"]]) * full.report["scale"]
    assert full.report["scale"] == pytest.approx(
        rigs.retarget_plan(rest, "ntu25").leg_length / contact.source_leg_length(x)
    )
    assert np.allclose(world[:, :2] - world[0, :2], src[:, :2], atol=1e-9)
    assert np.allclose(world_in[:, :2], 0.0, atol=1e-9)
    assert np.allclose(world_in[:, 2], world[:, 2])
    assert np.array_equal(none.root_location, np.zeros_like(none.root_location))
    assert full.root_bone == "Pelvis"


def test_foot_lock_removes_sliding_and_grounds_feet(real):
    x = real[0]
    rest = rigs.reference_rig().rest()
    res = rigs.retarget(x, rest, "ntu25", foot_lock=True)
    rep = res.report
    assert sum(rep["contact_frames"]) > 0
    assert rep["foot_skate_after"] < 0.2 * rep["foot_skate_source"]
    _, point = posed_segments(rest, "ntu25", res)
    plan = rigs.retarget_plan(rest, "ntu25")
    c = contact.detect_contacts(x, contact.source_ground(x), 30.0, contact.source_leg_length(x))
    lowest = []
    for f, side in enumerate(("Left", "Right")):
        a = point(f"Ankle{side}")[:, 2] - plan.points[J[f"Ankle{side}"], 2] + plan.floor
        toe = point(f"Foot{side}")[:, 2] - plan.points[J[f"Foot{side}"], 2] + plan.floor
        lowest.append(np.where(c[:, f], np.minimum(a, toe), np.inf))
    sole = np.min(lowest, axis=0)
    assert plan.ground == plan.floor  # the reference rig stands on z = 0 at rest
    assert np.abs(sole[np.isfinite(sole)] - plan.ground).max() < 1e-6  # lower contact foot down


def test_bad_joints_are_reported():
    rest = rigs.reference_rig().rest()
    with pytest.raises(ValueError, match=r"\(T, 25, 3\)"):
        rigs.retarget(np.zeros((10, 24, 3)), rest, "ntu25")
    x, _ = synthetic_motion(20)
    x[7, 3, 1] = np.nan
    with pytest.raises(ValueError, match="frames \\[7\\]"):
        rigs.retarget(x, rest, "ntu25")
    with pytest.raises(ValueError, match="scale"):
        rigs.retarget(synthetic_motion(20)[0], rest, "ntu25", scale=-1.0)


def test_rig_rest_errors_name_the_bone():
    eye = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(rigs.RigError, match="duplicate bone names: a"):
        rigs.RigRest.from_arrays(["a", "a", "b"], [-1, 0, 0], eye)
    with pytest.raises(rigs.RigError, match="'b'.*'zz'"):
        rigs.RigRest.from_arrays(["a", "b", "c"], [None, "zz", "a"], eye)
    with pytest.raises(rigs.RigError, match="loops"):
        rigs.RigRest.from_arrays(["a", "b", "c"], [2, 0, 1], eye)
    with pytest.raises(rigs.RigError, match=r"\(3, 4, 4\)"):
        rigs.RigRest.from_arrays(["a", "b", "c"], [-1, 0, 0], eye[:2])
    bad = eye.copy()
    bad[1, 0, 3] = np.inf
    with pytest.raises(rigs.RigError, match="bones b"):
        rigs.RigRest.from_arrays(["a", "b", "c"], [-1, 0, 0], bad)


def test_forward_kinematics_matches_blender_formula():
    """pose = parent_pose @ inv(parent_rest) @ rest @ basis, checked on a random pose."""
    rest = _variant("A", 1.0, 9)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(2, len(rest.names), 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    pose = rigs.forward_kinematics(rest, q)
    i = rest.index("Forearm.L")
    p = rest.parents[i]
    basis = np.eye(4)
    basis[:3, :3] = quat_to_matrix(q[1, i])
    expect = pose[1, p] @ np.linalg.inv(rest.matrices[p]) @ rest.matrices[i] @ basis
    assert np.allclose(pose[1, i], expect)


def test_object_transform_of_an_fbx_style_rig(real):
    """Y-up centimetre bone data under a 90° X rotation and 0.01 scale (what an FBX import
    gives) retargets to the same local rotations as the Z-up metre rig."""
    x = real[0]
    ref = rigs.reference_rig()
    to_yup = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # (x, y, z) -> (x, z, -y)
    zup = rigs.RigRest.from_heads_tails(ref.names, ref.parents, ref.heads, ref.tails, ref.rolls)
    m = zup.matrices.copy()
    m[:, :3, :3] = to_yup @ m[:, :3, :3]
    m[:, :3, 3] = zup.heads @ to_yup.T * 100.0
    yup = rigs.RigRest(list(zup.names), zup.parents.copy(), m, zup.lengths * 100.0)
    obj = np.eye(4)
    obj[:3, :3] = to_yup.T * 0.01
    a = rigs.retarget(x, zup, "ntu25")
    b = rigs.retarget(x, yup, "ntu25", armature_matrix=obj)
    assert np.abs(np.sum(a.rotations * b.rotations, -1)).min() > 1 - 1e-9
    assert np.allclose(b.root_location, 100.0 * a.root_location, atol=1e-7)
    with pytest.raises(rigs.RigError, match="uniform positive scale"):
        rigs.retarget(x, yup, "ntu25", armature_matrix=np.diag([1.0, 2.0, 1.0, 1.0]))


def test_upper_body_rig(real):
    """A rig without legs: the pelvis still turns with the hips, proportions from the trunk."""
    x = real[1]
    rest = rigs.reference_rig().rest()
    preset = rigs.load_preset("ntu25")
    for role in [r for r in preset.roles if r.split(".")[0] in ("thigh", "shin", "foot")]:
        del preset.roles[role]
    res = rigs.retarget(x, rest, preset)
    full = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    assert np.isfinite(res.rotations).all()
    i = rest.index("Pelvis")
    assert np.abs(np.sum(res.rotations[:, i] * full.rotations[:, i], -1)).min() > 1 - 1e-6
    trunk = np.linalg.norm(x[:, J["SpineShoulder"]] - x[:, J["SpineBase"]], axis=-1)
    ref = rigs.reference_rig()
    rig_trunk = np.linalg.norm(ref.tails[ref.names.index("Chest")] - ref.heads[0])
    assert res.report["scale"] == pytest.approx(rig_trunk / np.median(trunk))
    assert "foot_skate_after" not in res.report


def test_real_motion_has_no_flips(real):
    """Real dance: consecutive quaternions never change sign and no bone turns by ~180° in a
    frame (what a twist flip looks like)."""
    rest = _variant("A", 1.0, 4)
    res = rigs.retarget(real[1], rest, "ntu25")
    q = res.rotations
    dots = np.sum(q[1:] * q[:-1], -1)
    assert (dots >= 0).all()
    step = np.degrees(2 * np.arccos(np.clip(dots, -1, 1)))
    assert step.max() < 120.0, step.max()


def test_smoothing_reduces_jitter_of_noisy_joints(real):
    x = real[0]
    noisy = x + np.random.default_rng(0).normal(scale=0.01, size=x.shape)
    rest = rigs.reference_rig().rest()

    def jitter(res):
        q = res.rotations
        return np.degrees(2 * np.arccos(np.clip(np.sum(q[1:] * q[:-1], -1), -1, 1))).mean()

    raw = jitter(rigs.retarget(noisy, rest, "ntu25"))
    smooth = jitter(rigs.retarget(noisy, rest, "ntu25", smooth=2.0))
    clean = jitter(rigs.retarget(x, rest, "ntu25"))
    assert smooth < 0.5 * raw and smooth < 2.0 * clean
    with pytest.raises(ValueError, match="smooth"):
        rigs.retarget(x, rest, "ntu25", smooth=-1)


def _turned(x, angle):
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return x @ r.T + [0.7, -0.3, 0.0]


def test_face_rig_turns_any_heading_to_the_rigs_front(real):
    from rigs.plan import facing_of

    x = real[0]  # CMU walk
    rest = rigs.reference_rig().rest()  # faces -Y at rest
    out = []
    for angle in (0.0, 1.1, -2.5, np.pi):
        res = rigs.retarget(_turned(x, angle), rest, "ntu25", foot_lock=False, face_rig=True)
        heads, _ = rigs.pose_heads_tails(rest, res.rotations, res.root_location, res.root_bone)
        out.append((res, heads))
    first_facing = facing_of(x[0])
    for res, heads in out:
        # the posed rig's first frame faces -Y, whatever the clip's heading was
        d = heads[0, rest.index("Thigh.R")] - heads[0, rest.index("Thigh.L")]
        f = np.array([-d[1], d[0]]) / np.linalg.norm(d[:2])  # left -> right turned +90° about Z
        assert f @ [0.0, -1.0] > np.cos(np.radians(3.0))
        assert np.allclose(res.rotations, out[0][0].rotations, atol=1e-6)
        # the same path from wherever the clip starts (the turn pivots on the first pelvis)
        path, path0 = res.root_location, out[0][0].root_location
        assert np.allclose(path - path[0], path0 - path0[0], atol=1e-6)
    turn = out[0][0].report["facing_turn_deg"]
    want = np.degrees(np.arctan2(-1.0, 0.0) - np.arctan2(first_facing[1], first_facing[0]))
    assert np.isclose(np.cos(np.radians(turn)), np.cos(np.radians(want)))
    plain = rigs.retarget(x, rest, "ntu25", foot_lock=False)
    assert plain.report["facing_turn_deg"] == 0.0
