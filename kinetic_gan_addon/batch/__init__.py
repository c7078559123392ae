"""Headless batch rendering of labelled synthetic action videos (see docs/BATCH.md).

``python -m kinetic_gan_addon.batch render SPEC.toml --out DIR`` (with the ``bpy`` module) or
``blender -b -P kinetic_gan_addon/batch/blender_entry.py -- SPEC.toml --out DIR``.

bpy-free: ``spec``, ``plan``, ``cameras``, ``pose``, ``motion``, ``clipdata``, ``manifest``,
``files``, ``mp4``, ``png``, ``pyskl``, ``progress``. Blender side: ``stage`` (the scene) and
``worker`` (:func:`worker.render_clip`, one clip in any process); ``driver`` runs a spec.
"""
