"""Add the reference rig; bake a generated motion onto another rig."""

from __future__ import annotations

import bpy

from .. import generation, scene, state


class KINETIC_GAN_OT_add_reference_rig(bpy.types.Operator):
    """Add the NTU-25 reference armature with a skinned mannequin at the 3D cursor"""

    bl_idname = "kinetic_gan.add_reference_rig"
    bl_label = "Add Reference Rig"
    bl_options = {"REGISTER", "UNDO"}

    mannequin: bpy.props.BoolProperty(name="Mannequin mesh", default=True)

    def execute(self, context):
        if context.mode != "OBJECT":
            self.report({"ERROR"}, "Switch to Object Mode to add the reference rig")
            return {"CANCELLED"}
        rig = scene.add_reference_rig(
            context, tuple(context.scene.cursor.location), mannequin=self.mannequin
        )
        self.report({"INFO"}, f"Added {rig.name!r}")
        return {"FINISHED"}


class KINETIC_GAN_OT_bake_to_selected(bpy.types.Operator):
    """Retarget the motion generated on another rig (e.g. the reference rig) onto the active
    armature, as a new action"""

    bl_idname = "kinetic_gan.bake_to_selected"
    bl_label = "Bake to Selected Rig"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        target = state.active_armature(context)
        if target is None:
            self.report({"ERROR"}, "No armature is active: select the rig to bake onto")
            return {"CANCELLED"}
        source = state.bake_source(context, target)
        if source is None:
            self.report(
                {"ERROR"},
                "No generated motion to bake: generate an action on the reference rig first, "
                "then select the target rig",
            )
            return {"CANCELLED"}
        try:
            result = generation.bake(context, source, target)
        except generation.GenerationError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Baked {source.name!r} onto {target.name!r}: {result.summary()}")
        return {"FINISHED"}


CLASSES = (KINETIC_GAN_OT_add_reference_rig, KINETIC_GAN_OT_bake_to_selected)
