"""One click of "Generate action": generate → resample → retarget → keyframe, as plain code.

The operator only checks its inputs, calls :func:`generate_actions` and reports; the timings it
returns are what the status bar shows and what the benchmark measures.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import bpy
import numpy as np

from . import bridge, mapping, runtime
from .compat import actions
from .deps import model_runtime, rigs
from .scene import apply_motion


class GenerationError(Exception):
    """A user-fixable problem; the message says what to do."""


@dataclass
class GenerationResult:
    actions: list[bpy.types.Action]
    results: list  # rigs.RetargetResult per variant
    joints: np.ndarray  # (N, T, V, 3) the retargeted joints, armature space, scene fps
    timings: dict = field(default_factory=dict)  # seconds: generate, retarget, keyframe
    frame_range: tuple[int, int] = (1, 1)
    warnings: list[str] = field(default_factory=list)  # kept, but worth a look (implausible)

    def summary(self) -> str:
        ms = {k: 1e3 * v for k, v in self.timings.items()}
        names = ", ".join(a.name for a in self.actions[:3]) + (
            " …" if len(self.actions) > 3 else ""
        )
        return (
            f"{names}: {len(self.actions)} action(s), frames {self.frame_range[0]}–"
            f"{self.frame_range[1]} (generate {ms['generate']:.0f} ms, retarget "
            f"{ms['retarget']:.0f} ms, keyframe {ms['keyframe']:.0f} ms)"
        )


def slug(text: str) -> str:
    """``"drink water"`` → ``"drink_water"`` (for action names)."""
    return re.sub(r"[^0-9A-Za-z]+", "_", text).strip("_").lower() or "action"


def action_name(class_name: str, seed: int) -> str:
    return f"KGAN_{slug(class_name)}_s{seed}"


def default_class(generator) -> str:
    """The class a new scene starts with: ``walk`` when the model has it, else its first."""
    names = list(generator.config.class_names)
    lowered = [n.lower() for n in names]
    return names[lowered.index("walk")] if "walk" in lowered else names[0]


def class_index(generator, class_name: str) -> int:
    """The model's class ``class_name`` (the one lookup rule: ``model_runtime.request``)."""
    try:
        return model_runtime.class_index(generator.config.class_names, class_name)
    except ValueError as exc:
        raise GenerationError(f"The model has {exc}") from None


def plausibility_warnings(
    joints: np.ndarray, seeds: list[int], psi: float, first_frame: int = 1
) -> list[str]:
    """A message per generated clip ``(N, T, V, 3)`` that looks broken (``model_runtime.check``:
    joints implausibly far from the pelvis, or a pelvis sunk to the floor); frames are numbered
    from ``first_frame`` (the scene frame of the first key)."""
    out = []
    for i, p in enumerate(model_runtime.check(joints)):
        if p.implausible:
            out.append(
                f"Seed {seeds[i]} looks broken: {'; '.join(p.problems(first_frame))}. "
                "Try another seed" + (f" or a lower psi than {psi:.2f}" if psi > 0.5 else "")
            )
    return out


def motion_joints(generator, settings, scene_fps: float) -> tuple[np.ndarray, float]:
    """The settings' variants, one motion request each (``model_runtime.request``, the batch's
    too): ``(N, frames, V, 3)`` joints at ``scene_fps`` and the motion's source fps. ``frames``
    counts scene frames; longer than the model's T, the motion is chained windows."""
    label = class_index(generator, settings.action_class)
    model_fps = float(generator.config.fps)
    src_fps = settings.motion_fps or model_fps
    # a motion played at motion_fps: generated at the model's rate, resampled as if it were
    fps = scene_fps * model_fps / src_fps
    motions = [
        model_runtime.make_motion(
            generator,
            model_runtime.MotionRequest.single(
                label,
                settings.frames,
                seed=settings.seed + i,
                psi=settings.psi,
                fps=fps,
                variation=settings.variation,
                redraw=False,
            ),  # fmt: skip
        )
        for i in range(settings.variants)
    ]
    return np.stack([np.asarray(m.joints, np.float64) for m in motions]), src_fps


def _prepare(context, obj):
    """The mapping and the generator of the settings, or a GenerationError saying what is
    missing."""
    settings = context.scene.kinetic_gan
    choice = mapping.resolve(context, obj)
    if not choice.ok:
        raise GenerationError("; ".join(choice.problems))
    try:
        generator = runtime.generator_for(settings, context)
    except runtime.ModelError as exc:
        raise GenerationError(str(exc)) from None
    if not runtime.has_metres(generator):
        raise GenerationError(runtime.no_metres_message(generator))
    return choice, generator


def _retarget(joints: np.ndarray, obj, preset, settings, fps: float):
    try:
        return rigs.retarget(
            joints,
            bridge.rig_rest(obj),
            preset,
            root_motion=True,
            in_place=settings.in_place,
            face_rig=settings.face_rig,
            foot_lock=settings.foot_lock,
            fps=fps,
        )
    except (rigs.PresetError, rigs.RigError) as exc:
        raise GenerationError(f"Cannot retarget onto {obj.name!r}: {exc}") from None


LABELS_KEY = "kinetic_gan_labels"  # per-frame class names of a sequence, on its action


def generate_sequence(
    context, obj: bpy.types.Object, progress: Callable[[int, int], None] | None = None
) -> GenerationResult:
    """One action for ``scene.kinetic_gan.sequence`` (rows of class and scene frames): the
    segments chained seamlessly (``model_runtime.compose`` through the one motion request),
    a timeline marker named after each segment's class at its first frame, and the class of
    every frame stored on the action (``LABELS_KEY``)."""
    settings = context.scene.kinetic_gan
    scene = context.scene
    rows = list(settings.sequence)
    if not rows:
        raise GenerationError("The sequence is empty: add a row with '+'")
    choice, generator = _prepare(context, obj)
    segments = [(class_index(generator, r.action_class or default_class(generator)), r.frames)
                for r in rows]  # fmt: skip
    scene_fps = scene.render.fps / scene.render.fps_base
    t0 = time.perf_counter()
    try:
        req = model_runtime.MotionRequest(
            tuple(segments),
            seed=settings.seed,
            psi=settings.psi,
            fps=scene_fps,
            variation=settings.variation,
            redraw=False,
        )
        m = model_runtime.make_motion(generator, req)
    except ValueError as exc:
        raise GenerationError(f"The model cannot make this sequence: {exc}") from None
    joints = np.asarray(m.joints, np.float64)
    t1 = time.perf_counter()
    res = _retarget(joints, obj, choice.preset, settings, scene_fps)
    t2 = time.perf_counter()
    names = list(generator.config.class_names)
    short = "_".join(slug(names[c]) for c, _ in segments[:3]) + (
        "_etc" if len(segments) > 3 else ""
    )
    start = scene.frame_start
    channels = apply_motion(obj, res, f"KGAN_seq_{short}_s{settings.seed}", frame_start=start,
                            joints=joints, fps=scene_fps, push_to_nla=settings.push_to_nla)  # fmt: skip
    channels.action[LABELS_KEY] = [names[int(c)] for c in m.labels]
    for (c, _), (b0, _) in zip(segments, m.bounds):
        scene.timeline_markers.new(names[c], frame=start + b0)
    if progress is not None:
        progress(1, 1)
    t3 = time.perf_counter()
    return _result(context, generator, [channels.action], [res], joints[None], [settings.seed],
                   (t0, t1, t2, t3))  # fmt: skip


def _result(context, generator, actions, results, joints, seeds, times) -> GenerationResult:
    """The shared tail of a generation: the scene's frame range (when asked) and the result,
    with a warning per implausible clip and the note of an estimated placement."""
    settings, scene = context.scene.kinetic_gan, context.scene
    start = scene.frame_start
    end = start + joints.shape[1] - 1
    if settings.set_frame_range:
        scene.frame_end = end
    t0, t1, t2, t3 = times
    note = runtime.placement_note(generator)
    return GenerationResult(
        actions=actions,
        results=results,
        joints=joints,
        timings={"generate": t1 - t0, "retarget": t2 - t1, "keyframe": t3 - t2},
        frame_range=(start, end),
        warnings=plausibility_warnings(joints, seeds, settings.psi, first_frame=start)
        + ([note[0].upper() + note[1:]] if note else []),
    )


def generate_actions(
    context,
    obj: bpy.types.Object,
    progress: Callable[[int, int], None] | None = None,
) -> GenerationResult:
    """Generate ``settings.variants`` actions for the armature ``obj`` from ``scene.kinetic_gan``.

    The first becomes the active action; the others are kept with a fake user (and, like the
    first, pushed to the NLA when ``push_to_nla`` is on).
    """
    settings = context.scene.kinetic_gan
    scene = context.scene
    choice, generator = _prepare(context, obj)
    if not settings.action_class:  # a new user's first click: the model's default class
        settings.action_class = default_class(generator)
    scene_fps = scene.render.fps / scene.render.fps_base

    t0 = time.perf_counter()
    try:
        joints, _ = motion_joints(generator, settings, scene_fps)
    except ValueError as exc:
        raise GenerationError(f"The model cannot make this motion: {exc}") from None
    t1 = time.perf_counter()
    results = [_retarget(j, obj, choice.preset, settings, scene_fps) for j in joints]
    t2 = time.perf_counter()
    start = scene.frame_start
    created = []
    for i, res in enumerate(results):
        channels = apply_motion(
            obj,
            res,
            action_name(settings.action_class, settings.seed + i),
            frame_start=start,
            joints=joints[i],
            fps=scene_fps,
            push_to_nla=settings.push_to_nla,
            make_active=(i == 0),
        )
        created.append(channels.action)
        if progress is not None:
            progress(i + 1, len(results))
    t3 = time.perf_counter()
    seeds = [settings.seed + i for i in range(len(joints))]
    return _result(context, generator, created, results, joints, seeds, (t0, t1, t2, t3))


def bake(context, source: bpy.types.Object, target: bpy.types.Object) -> GenerationResult:
    """Retarget the motion stored on ``source``'s active action onto ``target``."""
    action = actions.active_action(source)
    stored = bridge.load_motion(action) if action is not None else None
    if stored is None:
        raise GenerationError(
            f"{source.name!r} has no generated motion: generate an action on it first"
        )
    joints, fps = stored
    choice = mapping.resolve(context, target)
    if not choice.ok:
        raise GenerationError("; ".join(choice.problems))
    settings = context.scene.kinetic_gan
    t1 = time.perf_counter()
    res = _retarget(joints, target, choice.preset, settings, fps)
    t2 = time.perf_counter()
    start = int(action.frame_range[0])
    channels = apply_motion(target, res, action.name, start, joints=joints, fps=fps)
    t3 = time.perf_counter()
    return GenerationResult(
        actions=[channels.action],
        results=[res],
        joints=joints[None],
        timings={"generate": 0.0, "retarget": t2 - t1, "keyframe": t3 - t2},
        frame_range=(start, start + len(joints) - 1),
    )
