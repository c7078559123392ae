"""The batch renderer's bpy-free core: the spec, the plan, cameras, the procedural body's
geometry, motion, labels and label channels, the data-set files (manifest, PNG, MP4 boxes,
PYSKL, NTU skeletons), the local driver and the Ray engine. Nothing here imports bpy; the
Blender adapter (``..blender``) stages and renders a clip, and is handed to the driver and the Ray
engine by the command line (``..cli``), so the core never imports it. See ``README.md``.
"""
