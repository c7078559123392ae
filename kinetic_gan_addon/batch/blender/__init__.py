"""The batch renderer's Blender adapter (bpy): the scene (``stage``), one clip rendered in any
process (``worker.render_clip``), the Ray task bodies (``ray_tasks``), the scene's triangles for
the label channels (``scene_mesh``), world HDRIs (``world``) and the benches that render. It
uses the bpy-free core (``..core``); the core never imports it. See ``README.md``.
"""
