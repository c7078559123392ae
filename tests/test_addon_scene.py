"""scene.add_reference_rig and scene.apply_motion (shared with the batch renderer)."""

import numpy as np
import pytest

pytestmark = pytest.mark.bpy


def _reference():
    from kinetic_gan_addon.deps import submodule

    return submodule("rigs.skeleton").reference_rig()


def test_reference_rig_matches_the_definition(bpy_factory):
    from kinetic_gan_addon import bridge, scene

    bpy = bpy_factory
    rig = scene.add_reference_rig(bpy.context, location=(1.0, -2.0, 0.5))
    ref = _reference()
    names, parents, mats = bridge.rest_arrays(rig)
    order = [names.index(n) for n in ref.names]
    assert sorted(names) == sorted(ref.names)
    assert np.allclose(mats[order], ref.rest().matrices, atol=1e-5)
    assert [names[p] if p >= 0 else None for p in parents[order]] == ref.parent_names
    assert tuple(rig.location) == pytest.approx((1.0, -2.0, 0.5))
    assert scene.is_reference_rig(rig)
    mesh = [o for o in bpy.data.objects if o.type == "MESH"]
    assert len(mesh) == 1 and mesh[0].parent == rig
    (mod,) = mesh[0].modifiers
    assert mod.type == "ARMATURE" and mod.object == rig
    assert {g.name for g in mesh[0].vertex_groups} == set(names)
    assert all(len(v.groups) == 1 for v in mesh[0].data.vertices)


def test_reference_rig_into_another_scene(bpy_factory):
    from kinetic_gan_addon import scene

    bpy = bpy_factory
    other = bpy.data.scenes.new("Other")
    rig = scene.add_reference_rig(other, mannequin=False)
    assert rig.name in other.objects and rig.name not in bpy.context.scene.objects
    assert len(rig.data.bones) == len(_reference().names)


def test_mannequin_follows_the_pose(bpy_factory):
    from kinetic_gan_addon import scene

    bpy = bpy_factory
    rig = scene.add_reference_rig(bpy.context)
    mesh = next(o for o in bpy.data.objects if o.type == "MESH")
    dg = bpy.context.evaluated_depsgraph_get()
    before = np.array([v.co[:] for v in mesh.evaluated_get(dg).data.vertices])
    rig.pose.bones["Pelvis"].location = (0.0, 0.3, 0.0)  # Pelvis points up: local Y = world Z
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    after = np.array([v.co[:] for v in mesh.evaluated_get(dg).data.vertices])
    assert np.allclose(after - before, [0.0, 0.0, 0.3], atol=1e-5)
