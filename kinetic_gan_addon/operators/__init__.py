"""The add-on's operators, one module per area; ``CLASSES`` joins theirs."""

import bpy

from . import export, generate, mapping_ops, rig

CLASSES = (*generate.CLASSES, *rig.CLASSES, *mapping_ops.CLASSES, *export.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
