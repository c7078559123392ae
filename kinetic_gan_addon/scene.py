"""Scene helpers shared by the operators and the batch renderer.

- :func:`add_reference_rig` builds the project's NTU-25 reference armature (``rigs``' definition:
  T-pose, facing -Y, metres) with a simple skinned mannequin mesh;
- :func:`apply_motion` turns a retargeting result into a new action on an armature.

They take a scene (or a context) explicitly and never depend on the UI.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import bridge
from .compat import actions
from .deps import rigs

REFERENCE_TAG = "kinetic_gan_reference"  # object custom property marking the reference rig
REFERENCE_PRESET = "ntu25"


def _scene_of(context_or_scene) -> bpy.types.Scene:
    if isinstance(context_or_scene, bpy.types.Scene):
        return context_or_scene
    return context_or_scene.scene


def build_armature(
    context_or_scene,
    name: str,
    bone_names,
    parents,
    heads,
    tails,
    rolls=None,
    location=(0.0, 0.0, 0.0),
) -> bpy.types.Object:
    """An armature object with the given bones, linked to the scene.

    :param parents: parent index per bone (-1 for a root).
    :param heads: (B, 3) heads, armature space.
    :param tails: (B, 3) tails, armature space.
    :param rolls: (B,) ``edit_bone.roll`` in radians (default 0).
    A bone whose head sits on its parent's tail is connected to it.
    """
    rolls = np.zeros(len(bone_names)) if rolls is None else np.asarray(rolls, dtype=np.float64)
    scene = _scene_of(context_or_scene)
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    scene.collection.objects.link(obj)
    view_layer = scene.view_layers[0]
    previous = view_layer.objects.active
    view_layer.objects.active = obj  # stays the active object, like Blender's own "Add" tools
    with bpy.context.temp_override(
        scene=scene, view_layer=view_layer, active_object=obj, object=obj
    ):
        bpy.ops.object.mode_set(mode="EDIT")
        edit = []
        for bone_name, head, tail, roll in zip(bone_names, heads, tails, rolls, strict=True):
            eb = data.edit_bones.new(bone_name)
            eb.head = tuple(head)
            eb.tail = tuple(tail)
            eb.roll = float(roll)
            edit.append(eb)
        for eb, p in zip(edit, parents, strict=True):
            if p >= 0:
                eb.parent = edit[p]
                eb.use_connect = (eb.head - edit[p].tail).length < 1e-6
        bpy.ops.object.mode_set(mode="OBJECT")
    if previous is not None:
        previous.select_set(False, view_layer=view_layer)
    obj.select_set(True, view_layer=view_layer)
    return obj


def _mannequin_geometry(rest: np.ndarray, lengths: np.ndarray):
    """Tapered boxes, one per bone: 8 vertices and 6 quads each, in armature space."""
    verts, faces = [], []
    for b, (mat, length) in enumerate(zip(rest, lengths, strict=True)):
        r0 = float(np.clip(0.22 * length, 0.02, 0.09))
        r1 = 0.7 * r0
        local = np.array(
            [[x * r, y, z * r] for y, r in ((0.0, r0), (length, r1)) for x, z in
             ((-1, -1), (1, -1), (1, 1), (-1, 1))],
            dtype=np.float64,
        )  # fmt: skip
        verts.append(local @ mat[:3, :3].T + mat[:3, 3])
        o = 8 * b
        faces += [
            (o + 0, o + 1, o + 2, o + 3),
            (o + 7, o + 6, o + 5, o + 4),
            (o + 0, o + 4, o + 5, o + 1),
            (o + 1, o + 5, o + 6, o + 2),
            (o + 2, o + 6, o + 7, o + 3),
            (o + 3, o + 7, o + 4, o + 0),
        ]
    return np.concatenate(verts), faces


def add_mannequin(context_or_scene, armature: bpy.types.Object, name: str = "") -> bpy.types.Object:
    """A simple mesh skinned to ``armature`` (each box weighted 1.0 to its bone)."""
    scene = _scene_of(context_or_scene)
    names, _, rest = bridge.rest_arrays(armature)
    lengths = np.array([b.length for b in armature.data.bones])
    verts, faces = _mannequin_geometry(rest, lengths)
    mesh = bpy.data.meshes.new(name or f"{armature.name}_mesh")
    mesh.from_pydata(verts.tolist(), [], faces)
    mesh.update()
    obj = bpy.data.objects.new(mesh.name, mesh)
    scene.collection.objects.link(obj)
    obj.parent = armature
    for b, bone_name in enumerate(names):
        group = obj.vertex_groups.new(name=bone_name)
        group.add(list(range(8 * b, 8 * b + 8)), 1.0, "REPLACE")
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = armature
    return obj


def add_reference_rig(
    context_or_scene, location=(0.0, 0.0, 0.0), name: str = "KGAN_Reference", mannequin=True
) -> bpy.types.Object:
    """The project's NTU-25 reference armature (``rigs.reference_rig()``) at ``location``.

    :param context_or_scene: a ``bpy.types.Context`` or the scene to link the rig into.
    :param location: world position of the armature object (e.g. the 3D cursor).
    :param mannequin: also add a skinned mannequin mesh parented to the rig.
    :returns: the armature object; ``obj[REFERENCE_TAG]`` is True.
    """
    ref = rigs.reference_rig()
    obj = build_armature(
        context_or_scene, name, ref.names, ref.parents, ref.heads, ref.tails, ref.rolls, location
    )
    obj[REFERENCE_TAG] = True
    obj.data.display_type = "STICK"
    if mannequin:
        add_mannequin(context_or_scene, obj)
    return obj


def is_reference_rig(obj) -> bool:
    return obj is not None and obj.type == "ARMATURE" and bool(obj.get(REFERENCE_TAG, False))


def apply_motion(
    armature: bpy.types.Object,
    result,
    name: str,
    frame_start: int = 1,
    joints: np.ndarray | None = None,
    fps: float | None = None,
    push_to_nla: bool = False,
    make_active: bool = True,
) -> actions.ActionChannels:
    """Write a retargeting result as a new action of ``armature``.

    :param result: a :func:`rigs.retarget` result (``bones``, ``rotations`` (T, B, 4) w x y z,
        ``root_bone``, ``root_location`` (T, 3) or None).
    :param name: the action's name.
    :param joints: the (T, V, 3) source joints, kept on the action for baking later.
    :param make_active: make it the armature's active action (False: keep it with a fake user).
    """
    bones = list(result.bones)
    bridge.use_quaternions(armature, bones)
    channels = actions.new_action(name, "OBJECT", slot_name=armature.name)
    root_location = getattr(result, "root_location", None)
    bridge.write_bone_keys(
        channels,
        bones,
        result.rotations,
        frame_start=frame_start,
        root_bone=result.root_bone if root_location is not None else None,
        root_location=root_location,
    )
    if joints is not None:
        bridge.store_motion(channels.action, joints, fps or 30.0)
    if make_active:
        actions.assign_action(armature, channels)
    else:
        channels.action.use_fake_user = True
    if push_to_nla:
        actions.push_to_nla(armature, channels, frame_start)
    return channels
