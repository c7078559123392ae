"""The "Generate action" operator and friends, driven through bpy.ops on real armatures.

A small random-weight generator (3 classes, T = 32) is written with model_runtime's own
``save_checkpoint``; its motions are meaningless but deterministic, which is all these tests need.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from addon_support import (
    CHILD_ENV,
    assert_keys_equal,
    curves,
    isolate_rigify,
    metarig,
    reference,
    tiny_model,
)

pytestmark = pytest.mark.bpy

REPO = Path(__file__).resolve().parents[1]
# bpy 4.5 deadlocks at interpreter exit (a condition variable of its delayed-close thread) once
# a process has imported both Rigify and torch, in either order. In 4.x the tests that need
# Rigify therefore run in a fresh pytest process (test_rigify_tests_in_a_fresh_process), one
# that never imports torch; in the parent they are skipped.
RIGIFY_TESTS = [
    "tests/test_addon_generate.py::test_generate_on_rigify_metarig",
    "tests/test_addon_state.py::test_state_valid_mapping_detected_on_metarig",
    "tests/test_addon_errors.py::test_mapping_missing_bones",
    "tests/test_addon_bake_bvh.py::test_bake_to_selected_rig_and_foot_lock",
]


def _expected(bpy, rig, preset):
    """What the solver returns for the current settings, computed outside the operator."""
    from kinetic_gan_addon import bridge, generation, runtime
    from kinetic_gan_addon.deps import rigs

    s = bpy.context.scene.kinetic_gan
    g = runtime.generator_for(s)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    joints, _ = generation.motion_joints(g, s, fps)
    rest = bridge.rig_rest(rig)
    res = [
        rigs.retarget(
            j,
            rest,
            preset,
            in_place=s.in_place,
            face_rig=s.face_rig,
            foot_lock=s.foot_lock,
            fps=fps,
        )
        for j in joints
    ]
    return joints, res


def test_generate_on_reference_rig(addon):
    bpy = addon
    rig = reference(bpy)
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    action = rig.animation_data.action
    assert action.name == "KGAN_walk_s42"
    # frames count scene frames: 32 keys at the scene's 24 fps (the 30 fps motion resampled)
    assert tuple(action.frame_range) == (1.0, 32.0)
    assert bpy.context.scene.frame_end == 32
    _, (res,) = _expected(bpy, rig, "ntu25")
    assert sorted(res.bones) == sorted(b.name for b in rig.data.bones)
    assert_keys_equal(rig, res)
    assert "KGAN_walk_s42" in bpy.context.scene.kinetic_gan.last_report


def test_generate_on_rigify_metarig(addon, rigify):
    bpy = addon
    rig = metarig(bpy)
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    from kinetic_gan_addon import mapping

    choice = mapping.resolve(bpy.context, rig)
    assert choice.ok and choice.source == "auto"
    _, (res,) = _expected(bpy, rig, choice.preset)
    assert rig.animation_data.action.name == "KGAN_walk_s42"
    assert tuple(rig.animation_data.action.frame_range) == (1.0, 32.0)
    assert_keys_equal(rig, res)


def test_running_twice_makes_a_second_action(addon):
    bpy = addon
    rig = reference(bpy)
    bpy.ops.kinetic_gan.generate_action()
    first = rig.animation_data.action
    bpy.ops.kinetic_gan.generate_action()
    second = rig.animation_data.action
    assert first != second and second.name == "KGAN_walk_s42.001"
    assert {"KGAN_walk_s42", "KGAN_walk_s42.001"} <= set(bpy.data.actions.keys())


def test_undo_restores_the_previous_action(addon):
    bpy = addon
    rig = reference(bpy)
    bpy.context.scene.kinetic_gan.seed = 1
    bpy.ops.kinetic_gan.generate_action()
    bpy.ops.ed.undo_push(message="before")
    bpy.context.scene.kinetic_gan.seed = 2
    # undo=True: push an undo step as a click in the UI does (bl_options has 'UNDO')
    assert bpy.ops.kinetic_gan.generate_action("EXEC_DEFAULT", True) == {"FINISHED"}
    assert bpy.data.objects[rig.name].animation_data.action.name == "KGAN_walk_s2"
    assert bpy.ops.ed.undo() == {"FINISHED"}
    rig = bpy.data.objects["KGAN_Reference"]  # undo reloads the data: fetch again
    assert rig.animation_data.action.name == "KGAN_walk_s1"
    assert "KGAN_walk_s2" not in bpy.data.actions
    assert bpy.context.scene.kinetic_gan.seed == 1


def test_variants_make_one_action_each(addon):
    bpy = addon
    rig = reference(bpy)
    s = bpy.context.scene.kinetic_gan
    s.variants = 3
    s.push_to_nla = True
    bpy.ops.kinetic_gan.generate_action()
    names = ["KGAN_walk_s42", "KGAN_walk_s43", "KGAN_walk_s44"]
    assert rig.animation_data.action.name == names[0]
    assert all(bpy.data.actions[n].use_fake_user for n in names[1:])
    assert [t.strips[0].action.name for t in rig.animation_data.nla_tracks] == names
    _, results = _expected(bpy, rig, "ntu25")
    for name, res in zip(names, results, strict=True):
        assert_keys_equal(rig, res, bpy.data.actions[name])
    assert not np.allclose(results[0].rotations, results[1].rotations)


def test_in_place_keeps_the_root_over_one_spot(addon):
    from kinetic_gan_addon import bridge

    bpy = addon
    rig = reference(bpy)
    s = bpy.context.scene.kinetic_gan
    path = bridge.bone_path("Pelvis", "location")
    runs = {}
    for in_place, foot_lock in ((False, True), (True, True), (False, False)):
        # each run's keys equal the solver's output for that run's options
        s.in_place, s.foot_lock = in_place, foot_lock
        bpy.ops.kinetic_gan.generate_action()
        values = curves(rig)
        runs[in_place, foot_lock] = np.stack([values[(path, i)][:, 1] for i in range(3)], -1)
        _, (res,) = _expected(bpy, rig, "ntu25")
        assert_keys_equal(rig, res)
    # in place: the root's armature-space horizontal position stays put (Pelvis points up, so
    # its local X and Z are horizontal)
    rest = rig.data.bones["Pelvis"].matrix_local.to_3x3()
    moved = np.array(runs[True, True]) @ np.array(rest).T
    assert np.ptp(moved[:, :2], axis=0).max() < 1e-6
    free = np.array(runs[False, True]) @ np.array(rest).T
    assert np.ptp(free[:, :2], axis=0).max() > 1e-3


def test_rigify_tests_in_a_fresh_process():
    if not isolate_rigify():
        pytest.skip("Rigify tests run in this process")
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *RIGIFY_TESTS],
        cwd=REPO,
        env={**os.environ, CHILD_ENV: "1"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert f"{len(RIGIFY_TESTS)} passed" in proc.stdout


def test_generate_with_the_mannequin_selected(addon):
    """Clicking the mannequin mesh selects it; its armature is the target."""
    bpy = addon
    rig = reference(bpy)
    mesh = next(o for o in bpy.data.objects if o.type == "MESH")
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    assert rig.animation_data.action.name == "KGAN_walk_s42"
    assert mesh.animation_data is None


def test_face_rig_turns_the_motion_to_the_rigs_front(addon):
    from kinetic_gan_addon import generation, runtime
    from kinetic_gan_addon.deps import rigs

    bpy = addon
    rig = reference(bpy)
    rig.rotation_euler = (0.0, 0.0, 0.6)  # the rig's front is now -Y turned by 0.6 rad
    bpy.context.view_layer.update()
    s = bpy.context.scene.kinetic_gan
    facings = {}
    for face in (True, False):
        s.face_rig = face
        assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
        bpy.context.scene.frame_set(bpy.context.scene.frame_start)
        m = np.array(rig.matrix_world)
        left = m @ np.r_[np.array(rig.pose.bones["Thigh.L"].head), 1.0]
        right = m @ np.r_[np.array(rig.pose.bones["Thigh.R"].head), 1.0]
        d = (right - left)[:2]
        facings[face] = np.arctan2(d[0], -d[1])  # left -> right turned +90° about Z
    front = np.arctan2(-np.cos(0.6), np.sin(0.6))  # -Y turned by 0.6 rad
    assert abs(np.angle(np.exp(1j * (facings[True] - front)))) < np.radians(3.0)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    joints, _ = generation.motion_joints(runtime.generator_for(s), s, fps)
    model_facing = rigs.plan.facing_of(joints[0, 0])
    # off: the rig's armature-space heading is the model's
    want = np.arctan2(model_facing[1], model_facing[0]) + 0.6
    assert abs(np.angle(np.exp(1j * (facings[False] - want)))) < np.radians(3.0)


def test_implausible_motion_is_kept_with_a_warning(addon, tmp_path):
    bpy = addon
    rig = reference(bpy)
    s = bpy.context.scene.kinetic_gan
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    # the tiny model stays inside a 0.8 m box (a random point cloud, whose pelvis may well be
    # as low as its lowest joint: quality.sink, not the point here)
    assert "m from the pelvis" not in s.last_report
    # the same weights spread over a 10 m box: joints fly metres from the pelvis
    s.model_path = str(tiny_model(tmp_path / "wild.safetensors", (-5, -5, -5), (5, 5, 5)))
    s.variants = 2
    assert bpy.ops.kinetic_gan.generate_action() == {"FINISHED"}
    assert rig.animation_data.action.name.startswith(f"KGAN_walk_s{s.seed}")  # still written
    assert s.last_report.count("looks broken") == 2
    assert f"Seed {s.seed} looks broken" in s.last_report and f"Seed {s.seed + 1}" in s.last_report
    assert s.last_report.count("m from the pelvis at frame") == 2
