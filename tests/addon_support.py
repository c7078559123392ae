"""What the add-on tests share (their fixtures ``model_path``, ``addon``, ``rigify`` are in
conftest.py): the tiny random-weight model, the rigs they generate onto, keyframe checks.

A small random-weight generator (3 classes, T = 32) is written with model_runtime's own
``save_checkpoint``; its motions are meaningless but deterministic, which is all these tests need.
"""

import os

import numpy as np
import pytest

CLASSES = ["walk", "run", "wave"]
# bpy 4.5 deadlocks at interpreter exit once a process has imported both Rigify and torch: under
# 4.x the Rigify tests run in a fresh pytest process marked by this variable
# (test_addon_generate.py::test_rigify_tests_in_a_fresh_process).
CHILD_ENV = "KINETIC_GAN_RIGIFY_CHILD"


def isolate_rigify() -> bool:
    bpy = pytest.importorskip("bpy")
    return bpy.app.version < (5, 0, 0) and os.environ.get(CHILD_ENV) != "1"


def tiny_model(path, norm_min=(-0.4, -0.4, 0.0), norm_max=(0.4, 0.4, 1.8)):
    """A random-weight generator file; its output spans the ``norm_min..norm_max`` box (m)."""
    from model_support import random_generator

    return random_generator(
        path, CLASSES, (32, 16, 16, 8, 8), norm_min, norm_max, fps=30.0, dataset="test"
    )


def reference(bpy):
    bpy.ops.kinetic_gan.add_reference_rig()
    return bpy.context.active_object


def metarig(bpy):
    bpy.ops.object.armature_human_metarig_add()
    return bpy.context.active_object


def curves(rig, action=None):
    from kinetic_gan_addon import bridge
    from kinetic_gan_addon.compat import actions

    return bridge.curve_values(actions.action_fcurves(rig, action))


def assert_keys_equal(rig, res, action=None):
    from kinetic_gan_addon import bridge

    values = curves(rig, action)
    assert len(values) == 4 * len(res.bones) + 3
    for b, bone in enumerate(res.bones):
        for i in range(4):
            co = values[(bridge.bone_path(bone, "rotation_quaternion"), i)]
            assert np.isfinite(co).all()
            assert np.allclose(co[:, 1], res.rotations[:, b, i], atol=1e-6)
    for i in range(3):
        co = values[(bridge.bone_path(res.root_bone, "location"), i)]
        assert np.allclose(co[:, 1], res.root_location[:, i], atol=1e-5)
