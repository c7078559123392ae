"""Add-on preferences: compute backend and device, the user's models and presets folders.

``bl_idname = __package__``: an extension is loaded as ``bl_ext.<repo>.<id>``, so the add-on
never spells its own name. :func:`get_preferences` also works when the classes are registered
without the add-on being enabled through ``addon_utils`` (as in the test suite): it then returns
the defaults.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

import bpy
from bpy.props import EnumProperty, StringProperty

ADDON_ID = __package__


def torch_available() -> bool:
    return importlib.util.find_spec("torch") is not None


def _backend_items(self, context):
    items = [
        ("auto", "Auto", "torch when it is installed, numpy otherwise"),
        ("numpy", "NumPy", "Pure NumPy inference: works in any Blender"),
    ]
    if torch_available():
        items.append(("torch", "PyTorch", "PyTorch inference (faster for many variants)"))
    return items


class KINETIC_GAN_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    backend: EnumProperty(name="Compute backend", items=_backend_items)
    device: EnumProperty(
        name="Device",
        items=[("cpu", "CPU", "Run on the processor"), ("cuda", "CUDA", "Run on an NVIDIA GPU")],
        description="Device for the PyTorch backend",
    )
    models_folder: StringProperty(
        name="Models folder",
        subtype="DIR_PATH",
        description="Folder with generator checkpoints (.safetensors, or the authors' .pth)",
    )
    presets_folder: StringProperty(
        name="Presets folder",
        subtype="DIR_PATH",
        description="Folder where 'Save preset' writes rig mappings, and where they are listed from",
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "backend")
        row = layout.row()
        row.enabled = torch_available()
        row.prop(self, "device")
        layout.prop(self, "models_folder")
        layout.prop(self, "presets_folder")


@dataclass
class PreferenceValues:
    """The preferences as plain values (defaults when the add-on is not enabled by name)."""

    backend: str = "auto"
    device: str = "cpu"
    models_folder: str = ""
    presets_folder: str = ""


def get_preferences(context=None) -> PreferenceValues:
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_ID)
    if addon is None or addon.preferences is None:
        return PreferenceValues()
    p = addon.preferences
    return PreferenceValues(
        backend=p.backend,
        device=p.device,
        models_folder=bpy.path.abspath(p.models_folder),
        presets_folder=bpy.path.abspath(p.presets_folder),
    )


CLASSES = (KINETIC_GAN_AddonPreferences,)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
