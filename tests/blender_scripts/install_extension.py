"""Install the built extension zip into a fresh user repository through Blender's extensions API.

Run as ``python install_extension.py ZIP REPO_DIR`` with the ``bpy`` module, in a process whose
``BLENDER_USER_RESOURCES`` points at an empty folder. Prints one JSON line with what it saw.
"""

import importlib
import json
import sys

import bpy

# addon_utils is on the path only once bpy is imported.
addon_utils = importlib.import_module("addon_utils")

zip_path, repo_dir = sys.argv[1], sys.argv[2]
NAME = "kgan_test"


def registered():
    return {
        "operator": hasattr(bpy.types, "KINETIC_GAN_OT_generate_action"),
        "panels": sorted(n for n in dir(bpy.types) if n.startswith("VIEW3D_PT_kinetic_gan")),
        "scene_settings": hasattr(bpy.types.Scene, "kinetic_gan"),
        "enabled": MODULE in {a.module for a in bpy.context.preferences.addons},
    }


result = {}
bpy.ops.preferences.extension_repo_add(
    name=NAME, type="LOCAL", use_custom_directory=True, custom_directory=repo_dir
)
repo = next(r for r in bpy.context.preferences.extensions.repos if r.name == NAME)
REPO = repo.module
MODULE = f"bl_ext.{REPO}.kinetic_gan"
result["repo"] = {"module": REPO, "directory": repo.directory}
bpy.ops.extensions.package_install_files(filepath=zip_path, repo=REPO, enable_on_install=True)
result["installed"] = registered()
result["module_file"] = sys.modules[MODULE].__file__ if MODULE in sys.modules else None
bpy.ops.preferences.addon_disable(module=MODULE)
result["disabled"] = registered()
bpy.ops.preferences.addon_enable(module=MODULE)
result["reenabled"] = registered()
# Leave nothing registered: bpy 4.5 hangs at exit while classes are registered.
addon_utils.disable(MODULE, default_set=True)
result["final"] = registered()
print("RESULT " + json.dumps(result))
