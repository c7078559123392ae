"""Bake to another rig, foot lock, the mapping editor and BVH export through real operators."""

import numpy as np
import pytest
from addon_support import assert_keys_equal, metarig, reference

pytestmark = pytest.mark.bpy


def _sliding_stance(frames=48, fps=24.0, speed=0.1):
    """The reference rig's rest joints drifting sideways: planted feet that skate."""
    from kinetic_gan_addon.deps import rigs, submodule

    rest = rigs.reference_rig().rest()
    pose = rigs.forward_kinematics(rest, np.tile([1.0, 0, 0, 0], (1, len(rest.names), 1)))
    still = submodule("rigs.synthetic").joints_from_pose(rest, pose)[0]
    x = np.repeat(still[None], frames, 0)
    x[:, :, 0] += speed * np.arange(frames)[:, None] / fps
    return x


def _source_with_motion(bpy, joints):
    """A reference rig whose active action holds ``joints`` (as a generated action does)."""
    from kinetic_gan_addon import bridge, scene
    from kinetic_gan_addon.deps import rigs

    src = scene.add_reference_rig(bpy.context, mannequin=False, name="Source")
    res = rigs.retarget(joints, bridge.rig_rest(src), "ntu25", fps=24.0)
    scene.apply_motion(src, res, "KGAN_test_s0", joints=joints, fps=24.0)
    return src


def test_bake_to_selected_rig_and_foot_lock(addon, rigify):
    from kinetic_gan_addon import bridge, mapping, state
    from kinetic_gan_addon.deps import rigs

    bpy = addon
    joints = _sliding_stance()
    src = _source_with_motion(bpy, joints)
    target = metarig(bpy)
    assert state.bake_source(bpy.context, target) == src
    s = bpy.context.scene.kinetic_gan
    keys, reports = {}, {}
    for lock in (True, False):
        s.foot_lock = lock
        assert bpy.ops.kinetic_gan.bake_to_selected() == {"FINISHED"}
        action = target.animation_data.action
        assert action.name.startswith("KGAN_test_s0")
        preset = mapping.resolve(bpy.context, target).preset
        res = rigs.retarget(joints, bridge.rig_rest(target), preset, foot_lock=lock, fps=24.0)
        assert_keys_equal(target, res)
        keys[lock], reports[lock] = res.rotations, res.report
        back, _ = bridge.load_motion(action)
        assert np.allclose(back, joints, atol=1e-6)
    assert sum(reports[True]["contact_frames"]) > 0
    assert not np.allclose(keys[True], keys[False], atol=1e-4)  # the skating foot was locked


def test_detect_edit_and_save_preset(addon, tmp_path):
    from kinetic_gan_addon import mapping, state
    from kinetic_gan_addon.deps import rigs

    bpy = addon
    rig = reference(bpy)
    bpy.context.preferences.addons["kinetic_gan_addon"].preferences.presets_folder = str(tmp_path)
    assert bpy.ops.kinetic_gan.detect_mapping() == {"FINISHED"}
    s = bpy.context.scene.kinetic_gan
    rows = {r.role: r.bone for r in s.mapping}
    assert set(rows) == set(rigs.ROLE_NAMES) and rows["thigh.L"] == "Thigh.L"
    assert s.mapping_root == "Pelvis" and s.mapping_object == rig
    assert state.panel_state(bpy.context).mapping_label == "ntu25 (edited)"
    # Un-map the left hand: still a valid preset, now without that role.
    next(r for r in s.mapping if r.role == "hand.L").bone = ""
    assert bpy.ops.kinetic_gan.save_preset(name="my rig") == {"FINISHED"}
    saved = rigs.load_preset(str(tmp_path / "my_rig.json"))
    assert "hand.L" not in saved.roles and saved.roles["thigh.L"] == ["Thigh.L"]
    assert s.preset == "my_rig" and "my_rig" in mapping.preset_names(bpy.context)
    bpy.ops.kinetic_gan.clear_mapping()
    assert len(s.mapping) == 0
    choice = mapping.resolve(bpy.context, rig)  # now the saved preset, by name
    assert choice.source == "preset" and choice.ok and "hand.L" not in choice.preset.roles


def test_bvh_export_reimports_to_the_same_joints(addon, tmp_path):
    from kinetic_gan_addon import bridge

    bpy = addon
    rig = reference(bpy)
    rig.location = (0.0, 0.0, 0.0)
    bpy.ops.kinetic_gan.generate_action()
    start, end = (int(f) for f in rig.animation_data.action.frame_range)
    frames = list(range(start, end + 1))
    before = bridge.pose_heads(rig, frames)
    path = tmp_path / "walk.bvh"
    assert bpy.ops.kinetic_gan.export_bvh(filepath=str(path)) == {"FINISHED"}
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT Pelvis") and f"Frames: {len(frames)}" in text
    assert [o.name for o in bpy.data.objects if o.name.endswith("_bvh")] == []  # no leftovers
    bpy.ops.import_anim.bvh(filepath=str(path))  # Blender's importer, default axes (Y up)
    imported = bpy.context.active_object
    assert imported != rig and imported.type == "ARMATURE"
    after = bridge.pose_heads(imported, frames)
    names = [b.name for b in rig.data.bones]
    order = [[b.name for b in imported.data.bones].index(n) for n in names]
    assert np.abs(after[:, order] - before).max() < 1e-4


def _root_channels(text: str) -> tuple[np.ndarray, np.ndarray]:
    """The root's OFFSET and its first frame's position channels (a BVH file's own text)."""
    lines = text.splitlines()
    assert lines[3].split()[0] == "OFFSET" and "Xposition Yposition Zposition" in lines[4]
    offset = np.array([float(v) for v in lines[3].split()[1:4]])
    motion = lines.index("MOTION")
    first = np.array([float(v) for v in lines[motion + 3].split()[:3]])
    return offset, first


def test_bvh_export_of_a_moved_and_turned_rig_keeps_world_positions(addon, tmp_path):
    from mathutils import Matrix

    from kinetic_gan_addon import bridge

    bpy = addon
    rig = reference(bpy)
    rig.location = (0.0, 0.0, 0.0)
    bpy.ops.kinetic_gan.generate_action()
    start, end = (int(f) for f in rig.animation_data.action.frame_range)
    frames = list(range(start, end + 1))
    at_origin = bridge.pose_heads(rig, frames)
    rig.location = (1.5, -0.75, 0.25)
    rig.rotation_euler = (0.0, 0.0, np.radians(30.0))
    bpy.context.view_layer.update()
    world = bridge.pose_heads(rig, frames)
    assert np.abs(world - at_origin).max() > 1.0
    names = [b.name for b in rig.data.bones]
    results = {}
    for space in ("WORLD", "ARMATURE"):
        path = tmp_path / f"{space}.bvh"
        bpy.context.view_layer.objects.active = rig
        assert bpy.ops.kinetic_gan.export_bvh(filepath=str(path), space=space) == {"FINISHED"}
        bpy.ops.import_anim.bvh(filepath=str(path))  # Blender's importer, default axes
        imported = bpy.context.active_object
        assert imported != rig and np.allclose(np.array(imported.matrix_world), np.eye(4))
        heads = bridge.pose_heads(imported, frames)
        order = [[b.name for b in imported.data.bones].index(n) for n in names]
        results[space] = heads[:, order]
        bpy.data.objects.remove(imported)
    assert np.abs(results["WORLD"] - world).max() < 1e-4
    assert np.abs(results["ARMATURE"] - at_origin).max() < 1e-4

    # The root channels are absolute positions; the root's OFFSET is its rest position too, so a
    # parser that adds the two (as for child joints) is off by the OFFSET (the pelvis height).
    offset, first = _root_channels((tmp_path / "WORLD.bvh").read_text())
    pelvis = names.index("Pelvis")
    np.testing.assert_allclose([first[0], -first[2], first[1]], world[0, pelvis], atol=1e-4)
    rest_pelvis = np.array(rig.matrix_world @ rig.data.bones["Pelvis"].head_local)
    np.testing.assert_allclose([offset[0], -offset[2], offset[1]], rest_pelvis, atol=1e-4)
    assert offset[1] > 0.9  # the pelvis height: what a naive parser puts the body off by

    # A uniform scale goes through the exporter's global scale; a non-uniform one is refused.
    rig.scale = (1.25, 1.25, 1.25)
    bpy.context.view_layer.update()
    scaled = bridge.pose_heads(rig, frames)
    path = tmp_path / "scaled.bvh"
    bpy.context.view_layer.objects.active = rig
    assert bpy.ops.kinetic_gan.export_bvh(filepath=str(path)) == {"FINISHED"}
    bpy.ops.import_anim.bvh(filepath=str(path))
    imported = bpy.context.active_object
    heads = bridge.pose_heads(imported, frames)
    order = [[b.name for b in imported.data.bones].index(n) for n in names]
    assert np.abs(heads[:, order] - scaled).max() < 1e-4
    bpy.data.objects.remove(imported)
    rig.scale = (1.0, 2.0, 1.0)
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = rig
    with pytest.raises(RuntimeError, match="non-uniform"):
        bpy.ops.kinetic_gan.export_bvh(filepath=str(tmp_path / "bad.bvh"))
    assert not (tmp_path / "bad.bvh").exists()
    rig.matrix_world = Matrix.Identity(4)
