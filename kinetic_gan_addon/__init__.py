"""Kinetic-GAN for Blender: generate human motion with a Kinetic-GAN generator and put it on any rig.

This file only registers. The add-on's modules each list their classes in ``CLASSES`` and
provide ``register()`` / ``unregister()``; they are imported lazily so that the bpy-free modules
of this package (batch planning, specs) can be imported and tested without Blender.
"""

import importlib

# Registration order matters: properties before the operators and panels that use them.
_MODULES = ("preferences", "properties", "operators", "panels")


def _modules():
    return [importlib.import_module(f"{__package__}.{name}") for name in _MODULES]


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
