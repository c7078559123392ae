"""Export the active armature's action as BVH through Blender's own exporter.

BVH files are Y up (docs/CONVENTIONS.md) and Blender's exporter writes armature space as it is,
so the export goes through a temporary copy of the armature whose armature space is Y up
(``Armature.transform``) and whose object matrix undoes that turn: same pose, same action, same
world positions. Blender's importer with its default axes (forward -Z, up Y) reads the file back
onto the original armature-space positions.
"""

from __future__ import annotations

import math
import os

import bpy
from bpy_extras.io_utils import ExportHelper
from mathutils import Matrix

from .. import state
from ..compat import actions

Z_UP_TO_Y_UP = Matrix.Rotation(-math.pi / 2, 4, "X")  # (x, y, z) -> (x, z, -y)


def export_bvh(context, obj, filepath: str, frame_start: int, frame_end: int) -> None:
    """Write ``obj``'s animation over ``frame_start..frame_end`` to ``filepath`` (Y up)."""
    data = obj.data.copy()
    data.transform(Z_UP_TO_Y_UP)
    proxy = bpy.data.objects.new(f"{obj.name}_bvh", data)
    context.scene.collection.objects.link(proxy)
    try:
        proxy.matrix_world = obj.matrix_world @ Z_UP_TO_Y_UP.inverted()
        context.view_layer.update()  # builds proxy.pose
        for pb in obj.pose.bones:
            proxy.pose.bones[pb.name].rotation_mode = pb.rotation_mode
        channels = actions.channels_for(obj)
        if channels is not None:
            actions.assign_action(proxy, channels)
        with context.temp_override(
            active_object=proxy,
            object=proxy,
            selected_objects=[proxy],
            selected_editable_objects=[proxy],
        ):
            bpy.ops.export_anim.bvh(
                filepath=filepath,
                frame_start=frame_start,
                frame_end=frame_end,
                rotate_mode="NATIVE",
                root_transform_only=False,
            )
    finally:
        bpy.data.objects.remove(proxy)
        bpy.data.armatures.remove(data)


class KINETIC_GAN_OT_export_bvh(bpy.types.Operator, ExportHelper):
    """Export the active armature's action (e.g. a generated motion on the reference rig) as BVH"""

    bl_idname = "kinetic_gan.export_bvh"
    bl_label = "Export BVH"
    bl_options = {"REGISTER"}

    filename_ext = ".bvh"
    filter_glob: bpy.props.StringProperty(default="*.bvh", options={"HIDDEN"})

    def execute(self, context):
        obj = state.active_armature(context)
        if obj is None:
            self.report({"ERROR"}, "No armature is active: select the rig to export")
            return {"CANCELLED"}
        action = actions.active_action(obj)
        if action is None:
            self.report({"ERROR"}, f"{obj.name!r} has no action: generate one first")
            return {"CANCELLED"}
        start, end = (int(round(f)) for f in action.frame_range)
        folder = os.path.dirname(os.path.abspath(bpy.path.abspath(self.filepath)))
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            self.report(
                {"ERROR"}, f"Cannot write into {folder!r}: choose an existing, writable folder"
            )
            return {"CANCELLED"}
        export_bvh(context, obj, bpy.path.abspath(self.filepath), start, end)
        self.report({"INFO"}, f"Exported {action.name!r} (frames {start}–{end}) to {self.filepath}")
        return {"FINISHED"}


CLASSES = (KINETIC_GAN_OT_export_bvh,)
