"""Headless batch rendering of labelled synthetic action videos (see docs/BATCH.md).

``python -m kinetic_gan_addon.batch render SPEC.toml --out DIR`` (with the ``bpy`` module) or
``blender -b -P kinetic_gan_addon/batch/blender_entry.py -- SPEC.toml --out DIR``.

``core``: everything bpy-free (spec, plan, cameras, body geometry, motion, labels, label channels,
data-set files, the driver, the Ray engine); ``blender``: the adapter that stages and renders a
clip; this package's ``cli``, ``ray_cli``, ``ray_bench`` and ``blender_entry`` join the two.
"""
