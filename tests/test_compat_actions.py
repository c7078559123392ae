"""The action compatibility layer on the Blender this environment has (4.5 or 5.3)."""

import pytest

pytestmark = pytest.mark.bpy


@pytest.fixture
def actions(bpy_factory):
    from kinetic_gan_addon.compat import actions

    return actions


def _empty(bpy, name="Target"):
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _key(fcurve, pairs):
    fcurve.keyframe_points.add(len(pairs))
    fcurve.keyframe_points.foreach_set("co", [v for p in pairs for v in p])
    fcurve.update()


def test_flags_match_this_blender(bpy_factory, actions):
    bpy = bpy_factory
    has_fcurves = "fcurves" in bpy.types.Action.bl_rna.properties
    assert actions.HAS_LEGACY_FCURVES == has_fcurves
    assert actions.LAYERED == ("layers" in bpy.types.Action.bl_rna.properties)
    if bpy.app.version >= (5, 0, 0):
        assert not has_fcurves and actions.LAYERED


def test_curves_drive_the_assigned_id(bpy_factory, actions):
    bpy = bpy_factory
    obj = _empty(bpy)
    channels = actions.new_action("KGAN_test", slot_name=obj.name)
    fc = channels.new_fcurve("location", 2, group="Root")
    _key(fc, [(1, 0.0), (11, 2.0)])
    actions.assign_action(obj, channels)
    assert actions.active_action(obj) == channels.action
    assert [f.data_path for f in actions.action_fcurves(obj)] == ["location"]
    assert fc.group.name == "Root"
    bpy.context.scene.frame_set(6)
    assert obj.location.z == pytest.approx(1.0)
    assert tuple(channels.action.frame_range) == (1.0, 11.0)
    if actions.LAYERED:
        assert obj.animation_data.action_slot == channels.slot


def test_assign_after_curves_uses_the_written_slot(bpy_factory, actions):
    """Two actions in a row on one ID: each assignment picks the slot its curves are on."""
    bpy = bpy_factory
    obj = _empty(bpy)
    for value in (3.0, 5.0):
        channels = actions.new_action("A", slot_name=obj.name)
        _key(channels.new_fcurve("location", 0), [(1, value)])
        actions.assign_action(obj, channels)
        bpy.context.scene.frame_set(1)
        assert obj.location.x == pytest.approx(value)
        found = actions.channels_for(obj)
        assert found is not None and list(found.fcurves) == list(channels.fcurves)


def test_channels_for_without_action(bpy_factory, actions):
    obj = _empty(bpy_factory)
    assert actions.channels_for(obj) is None
    assert actions.action_fcurves(obj) == []


def test_push_to_nla_plays_without_active_action(bpy_factory, actions):
    bpy = bpy_factory
    obj = _empty(bpy)
    channels = actions.new_action("N", slot_name=obj.name)
    _key(channels.new_fcurve("location", 1), [(1, 4.0), (5, 4.0)])
    strip = actions.push_to_nla(obj, channels, 1)
    assert strip.action == channels.action
    assert obj.animation_data.action is None
    bpy.context.scene.frame_set(3)
    assert obj.location.y == pytest.approx(4.0)
