"""Benchmarks: bulk keyframing against ``keyframe_insert``, and click-to-keyframes latency.

Run in an environment with the ``bpy`` module::

    python -m kinetic_gan_addon.bench                 # both parts, default model
    python -m kinetic_gan_addon.bench --model PATH --frames 64 1024 --repeat 3

Keyframing writes the same random rotations (and root location) for every bone of the NTU-25
reference rig, once with :func:`bridge.write_bone_keys` and once with
``pose_bone.keyframe_insert`` per bone per frame. Latency runs the steps of
``kinetic_gan.generate_action`` one by one for a 64-frame action with the numpy backend.
"""

from __future__ import annotations

import argparse
import time

import bpy
import numpy as np

from . import bridge, runtime, scene
from .compat import actions
from .deps import model_runtime, rigs


def keyframe_insert_motion(scene_, obj, bone_names, rotations, frame_start=1, root_bone=None,
                           root_location=None):  # fmt: skip
    """The slow reference: set the pose and ``keyframe_insert`` per bone per frame."""
    bridge.use_quaternions(obj, bone_names)
    bones = [obj.pose.bones[n] for n in bone_names]
    for t in range(rotations.shape[0]):
        frame = frame_start + t
        for b, pb in enumerate(bones):
            pb.rotation_quaternion = rotations[t, b]
            pb.keyframe_insert("rotation_quaternion", frame=frame, group=pb.name)
        if root_bone is not None:
            pb = obj.pose.bones[root_bone]
            pb.location = root_location[t]
            pb.keyframe_insert("location", frame=frame, group=root_bone)


def _random_motion(frames: int, bones: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(frames, bones, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.sign(q[..., :1]), rng.normal(scale=0.1, size=(frames, 3))


def _clear_animation(obj):
    if obj.animation_data:
        obj.animation_data_clear()
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)


def bench_keyframing(frames_list=(64, 1024), repeat=3) -> list[dict]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    context = bpy.context
    rig = scene.add_reference_rig(context, mannequin=False)
    names = [b.name for b in rig.data.bones]
    rows = []
    for frames in frames_list:
        rot, loc = _random_motion(frames, len(names))
        best = {"bulk": np.inf, "keyframe_insert": np.inf}
        for _ in range(repeat):
            _clear_animation(rig)
            t0 = time.perf_counter()
            ch = actions.new_action("bulk", slot_name=rig.name)
            bridge.use_quaternions(rig, names)
            bridge.write_bone_keys(ch, names, rot, 1, names[0], loc)
            actions.assign_action(rig, ch)
            best["bulk"] = min(best["bulk"], time.perf_counter() - t0)
            if np.isfinite(best["keyframe_insert"]) and frames > 256:
                continue  # seconds per run: once is enough
            _clear_animation(rig)
            t0 = time.perf_counter()
            keyframe_insert_motion(context.scene, rig, names, rot, 1, names[0], loc)
            best["keyframe_insert"] = min(best["keyframe_insert"], time.perf_counter() - t0)
        rows.append(
            {
                "frames": frames,
                "bones": len(names),
                "bulk_ms": 1e3 * best["bulk"],
                "keyframe_insert_ms": 1e3 * best["keyframe_insert"],
                "speedup": best["keyframe_insert"] / best["bulk"],
            }
        )
    return rows


def bench_latency(model="default", frames=64, repeat=5, backend="numpy") -> dict:
    """Best-of-``repeat`` times (ms) of the generate / retarget / keyframe steps of one click."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    context = bpy.context
    rig = scene.add_reference_rig(context)
    g = runtime.load(model, backend=backend)
    preset = rigs.load_preset(scene.REFERENCE_PRESET)
    best = {"generate": np.inf, "retarget": np.inf, "keyframe": np.inf}
    for i in range(repeat):
        t0 = time.perf_counter()
        req = model_runtime.MotionRequest.single(0, frames, seed=i, psi=0.95, redraw=False)
        joints = model_runtime.make_motion(g, req).joints
        t1 = time.perf_counter()
        rest = bridge.rig_rest(rig)
        res = rigs.retarget(joints, rest, preset)
        t2 = time.perf_counter()
        scene.apply_motion(rig, res, f"bench_{i}", joints=joints, fps=g.config.fps)
        t3 = time.perf_counter()
        for k, dt in (("generate", t1 - t0), ("retarget", t2 - t1), ("keyframe", t3 - t2)):
            best[k] = min(best[k], dt)
    out = {f"{k}_ms": 1e3 * v for k, v in best.items()}
    out["total_ms"] = sum(out.values())
    out["frames"] = frames
    out["backend"] = backend
    out["operator_ms"] = _operator_ms(context, rig, model, frames, repeat)
    return out


def _operator_ms(context, rig, model, frames, repeat) -> float:
    """Best time of the whole ``generate_action`` work (mapping, generate, retarget, keys),
    with the add-on enabled and its backend preference set to numpy."""
    import addon_utils

    from . import generation

    addon_utils.enable(__package__, default_set=True, handle_error=None)
    try:
        context.preferences.addons[__package__].preferences.backend = "numpy"
        s = context.scene.kinetic_gan
        s.model_source, s.model_path, s.frames = "FILE", model, frames
        if model == "default":
            s.model_source = "DEFAULT"
        s.action_class = runtime.generator_for(s, context).classes[0]
        best = np.inf
        for i in range(repeat):
            s.seed = i
            t0 = time.perf_counter()
            generation.generate_actions(context, rig)
            best = min(best, time.perf_counter() - t0)
        return 1e3 * best
    finally:
        addon_utils.disable(__package__, default_set=True)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m kinetic_gan_addon.bench", description=__doc__)
    parser.add_argument("--frames", type=int, nargs="+", default=[64, 1024])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--model", default="default", help="checkpoint for the latency part")
    parser.add_argument("--only", choices=["keyframing", "latency"], default=None)
    args = parser.parse_args(argv)
    print(f"Blender {bpy.app.version_string}")
    if args.only in (None, "keyframing"):
        for row in bench_keyframing(args.frames, args.repeat):
            print(
                f"keyframing {row['frames']:5d} frames x {row['bones']} bones: "
                f"bulk {row['bulk_ms']:8.1f} ms  keyframe_insert {row['keyframe_insert_ms']:9.1f} "
                f"ms  speed-up {row['speedup']:6.1f}x"
            )
    if args.only in (None, "latency"):
        lat = bench_latency(args.model, repeat=max(args.repeat, 3))
        print(
            f"click latency ({lat['frames']} frames, {lat['backend']}): generate "
            f"{lat['generate_ms']:.1f} ms, retarget {lat['retarget_ms']:.1f} ms, keyframe "
            f"{lat['keyframe_ms']:.1f} ms, total {lat['total_ms']:.1f} ms; whole operator "
            f"{lat['operator_ms']:.1f} ms"
        )


if __name__ == "__main__":
    main()
