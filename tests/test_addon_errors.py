"""Every user error of the operators cancels with a message that says what to do.

An operator that reports an error makes ``bpy.ops`` raise ``RuntimeError`` carrying the message;
each test also checks that nothing was created.
"""

import pytest
from addon_support import metarig, reference

pytestmark = pytest.mark.bpy


def _generate_fails(bpy, match):
    before = set(bpy.data.actions.keys())
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.kinetic_gan.generate_action()
    assert set(bpy.data.actions.keys()) == before


def test_no_armature(addon):
    bpy = addon
    _generate_fails(bpy, "No armature is active: select an armature, or use 'Add Reference Rig'")
    bpy.ops.mesh.primitive_cube_add()
    _generate_fails(bpy, "No armature is active")


def test_mapping_missing_bones(addon, rigify):
    bpy = addon
    metarig(bpy)
    bpy.context.scene.kinetic_gan.preset = "ntu25"
    _generate_fails(bpy, r"bones not in the rig: Pelvis.*fix the mapping or choose another preset")


def test_edited_mapping_with_a_missing_bone(addon):
    bpy = addon
    rig = reference(bpy)
    bpy.ops.kinetic_gan.detect_mapping()
    s = bpy.context.scene.kinetic_gan
    assert s.mapping_object == rig and len(s.mapping) > 0
    s.mapping[0].bone = "NoSuchBone"
    _generate_fails(bpy, "bones not in the rig: NoSuchBone")


def test_unknown_preset(addon):
    bpy = addon
    reference(bpy)
    bpy.context.scene.kinetic_gan.preset = "no_such_preset"
    _generate_fails(bpy, "no preset 'no_such_preset'.*choose another preset")


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "does not exist: choose an existing file"),
        (b"not a model at all", "Cannot read model 'broken.safetensors'"),
    ],
)
def test_unreadable_model(addon, tmp_path, content, match):
    bpy = addon
    reference(bpy)
    path = tmp_path / "broken.safetensors"
    if content is not None:
        path.write_bytes(content)
    bpy.context.scene.kinetic_gan.model_path = str(path)
    _generate_fails(bpy, match)


def test_not_a_checkpoint_file(addon, tmp_path):
    bpy = addon
    reference(bpy)
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    bpy.context.scene.kinetic_gan.model_path = str(path)
    _generate_fails(bpy, "is not a checkpoint")


def test_no_file_chosen(addon):
    bpy = addon
    reference(bpy)
    bpy.context.scene.kinetic_gan.model_path = ""
    _generate_fails(bpy, "No checkpoint file chosen")


def test_models_folder_not_set(addon):
    bpy = addon
    reference(bpy)
    bpy.context.scene.kinetic_gan.model_source = "LIBRARY"
    _generate_fails(bpy, "set the folder in the add-on's preferences")


def test_bad_action_class(addon):
    bpy = addon
    reference(bpy)
    bpy.context.scene.kinetic_gan.action_class = "fly"
    _generate_fails(bpy, "no action class 'fly'.*'walk'")


def test_no_action_class_starts_with_walk(addon):
    bpy = addon
    rig = reference(bpy)
    bpy.context.scene.kinetic_gan.action_class = ""
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    assert bpy.context.scene.kinetic_gan.action_class == "walk"
    assert rig.animation_data.action.name.startswith("KGAN_walk_s")


def test_bake_without_motion(addon):
    bpy = addon
    reference(bpy)
    with pytest.raises(RuntimeError, match="No generated motion to bake"):
        bpy.ops.kinetic_gan.bake_to_selected()


def test_export_without_action(addon, tmp_path):
    bpy = addon
    reference(bpy)
    with pytest.raises(RuntimeError, match="has no action: generate one first"):
        bpy.ops.kinetic_gan.export_bvh(filepath=str(tmp_path / "x.bvh"))
    assert not (tmp_path / "x.bvh").exists()


def test_save_preset_errors(addon, tmp_path):
    bpy = addon
    reference(bpy)
    with pytest.raises(RuntimeError, match="press 'Detect Mapping' first"):
        bpy.ops.kinetic_gan.save_preset(name="mine")
    bpy.ops.kinetic_gan.detect_mapping()
    with pytest.raises(RuntimeError, match="No presets folder"):
        bpy.ops.kinetic_gan.save_preset(name="mine")


def test_edit_mode(addon):
    bpy = addon
    reference(bpy)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        _generate_fails(bpy, "in Edit Mode: switch to Object or Pose Mode")
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def test_authors_checkpoint_is_placed_by_estimate_with_a_note(addon, fixture_dir):
    """The authors' .pth (60 NTU classes, T from 'frames') stores no normalisation: its scale and
    axes are estimated from its motion, and the panel and the report say so."""
    from kinetic_gan_addon import state

    bpy = addon
    rig = reference(bpy)
    s = bpy.context.scene.kinetic_gan
    s.model_path = str(fixture_dir / "ntu60_mlp4_t64.pth")
    s.frames = 64
    s.action_class = "drink water"
    st = state.panel_state(bpy.context)
    assert st.model.ok and len(st.model.class_names) == 60 and st.can_generate
    assert "placed by estimate" in st.model.message and "1 output unit = " in st.model.message
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    assert "Placed by estimate" in s.last_report
    action = rig.animation_data.action
    assert action is not None and "drink" in action.name


def test_export_into_a_missing_folder(addon, tmp_path):
    bpy = addon
    reference(bpy)
    bpy.ops.kinetic_gan.generate_action()
    target = tmp_path / "no" / "such" / "x.bvh"
    with pytest.raises(RuntimeError, match="choose an existing, writable folder"):
        bpy.ops.kinetic_gan.export_bvh(filepath=str(target))
    assert not target.parent.exists()
