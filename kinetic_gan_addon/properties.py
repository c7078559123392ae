"""The add-on's settings: one PointerProperty group, ``scene.kinetic_gan``.

Other tools (the batch renderer, scripts) set ``action_class`` (a class name of the model),
``seed``, ``psi`` and ``frames`` and call ``bpy.ops.kinetic_gan.generate_action()``.
"""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import mapping, runtime
from .deps import model_runtime


def _search_classes(self, context, edit_text):
    names = runtime.class_names(context)
    text = edit_text.lower()
    return [n for n in names if text in n.lower()]


def _search_presets(self, context, edit_text):
    text = edit_text.lower()
    return [n for n in mapping.preset_names(context) if text in n.lower()]


def _library_items(self, context):
    return runtime.library_items(context)


def _is_armature(self, obj):
    return obj.type == "ARMATURE"


class KINETIC_GAN_PG_role_map(bpy.types.PropertyGroup):
    """One row of the mapping editor: a body segment (role) and the bones it drives."""

    role: StringProperty(name="Role", description="Body segment of the NTU-25 skeleton")
    bone: StringProperty(name="Bone", description="First bone of the chain ('' = not mapped)")
    chain: StringProperty(
        name="More bones", description="Further bones of the chain, comma-separated, parent first"
    )


class KINETIC_GAN_PG_segment(bpy.types.PropertyGroup):
    """One row of the sequence list: an action class and how many scene frames it lasts."""

    action_class: StringProperty(
        name="Action",
        description="Action class of the model (a class name)",
        search=_search_classes,
    )
    frames: IntProperty(
        name="Frames", default=60, min=1, max=100_000, description="Scene frames of this action"
    )


class KINETIC_GAN_PG_settings(bpy.types.PropertyGroup):
    model_source: EnumProperty(
        name="Model",
        items=[
            ("DEFAULT", "Bundled", "The model that ships with the add-on"),
            ("LIBRARY", "Models folder", "A checkpoint from the models folder (preferences)"),
            ("FILE", "File", "Any checkpoint file"),
        ],
    )
    model_library: EnumProperty(name="Checkpoint", items=_library_items)
    model_path: StringProperty(
        name="Checkpoint file",
        subtype="FILE_PATH",
        description="A .safetensors checkpoint of this add-on, or the authors' .pth",
    )
    action_class: StringProperty(
        name="Action",
        description="Action class of the model (a class name)",
        search=_search_classes,
    )
    seed: IntProperty(name="Seed", min=0, default=0, description="Random seed of the motion")
    psi: FloatProperty(
        name="Truncation ψ",
        default=model_runtime.DEFAULT_PSI,
        min=0.0,
        soft_max=1.0,
        max=2.0,
        description="Truncation: 0 = the class average, 1 = full variety",
    )
    variation: BoolProperty(
        name="Variation", default=True, description="Noise injection in the generator's blocks"
    )
    variants: IntProperty(
        name="Variants", default=1, min=1, max=256, description="One action per seed from Seed on"
    )
    frames: IntProperty(
        name="Frames",
        default=64,
        min=16,
        max=4096,
        description="Length of the generated motion in scene frames (at the scene's frame "
        "rate); longer than the model's own length, windows are chained seamlessly",
    )
    motion_fps: FloatProperty(
        name="Motion FPS",
        default=0.0,
        min=0.0,
        max=240.0,
        description="Frame rate of the generated motion (0 = the model's); resampled to the "
        "scene's frame rate",
    )
    in_place: BoolProperty(
        name="In place", default=False, description="Drop the horizontal root motion"
    )
    face_rig: BoolProperty(
        name="Face the rig's front",
        default=True,
        description="Turn the motion so its first frame faces the way the rig faces at rest "
        "(off: keep the heading the model produced)",
    )
    foot_lock: BoolProperty(
        name="Foot lock", default=True, description="Keep planted feet from sliding"
    )
    push_to_nla: BoolProperty(
        name="Push to NLA", default=False, description="Also put each action on an NLA track"
    )
    set_frame_range: BoolProperty(
        name="Set frame range", default=True, description="Fit the scene's frame range"
    )
    preset: StringProperty(
        name="Preset",
        description="Rig mapping preset ('' = detect automatically)",
        search=_search_presets,
    )
    mapping: CollectionProperty(type=KINETIC_GAN_PG_role_map)
    mapping_index: IntProperty(name="Role", default=0)
    mapping_root: StringProperty(name="Root bone", description="Bone that gets the root motion")
    mapping_points: StringProperty(default="{}", options={"HIDDEN"})
    mapping_name: StringProperty(name="Mapping name", default="")
    mapping_object: PointerProperty(
        name="Mapped armature",
        type=bpy.types.Object,
        poll=_is_armature,
        description="The armature the mapping editor's rows were made for",
    )
    mapping_confidence: FloatProperty(name="Confidence", default=0.0, min=0.0, max=1.0)
    last_report: StringProperty(name="Last result", default="")
    sequence: CollectionProperty(type=KINETIC_GAN_PG_segment)
    sequence_index: IntProperty(name="Segment", default=0, min=0)


CLASSES = (KINETIC_GAN_PG_role_map, KINETIC_GAN_PG_segment, KINETIC_GAN_PG_settings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kinetic_gan = PointerProperty(type=KINETIC_GAN_PG_settings)


def unregister():
    runtime.clear_cache()  # loaded generators can be large
    mapping.clear_cache()
    del bpy.types.Scene.kinetic_gan
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
