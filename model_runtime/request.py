"""One motion request for every consumer: the add-on, the batch renderer and scripts (numpy).

>>> from model_runtime import load_generator
>>> from model_runtime.request import MotionRequest, make_motion
>>> g = load_generator("default")
>>> m = make_motion(g, MotionRequest.single("walk", frames=120, seed=7, fps=24))
>>> m.joints.shape, m.fps, m.seed                       # (120, 25, 3) metres at 24 fps

This module holds the one set of defaults and bounds (ψ, seed, frames), the one class lookup,
the one resampler and the one plausibility rule, so a motion asked for in Blender's panel and in
a batch spec is the same motion:

- the motion is :func:`~model_runtime.compose.compose` at the model's frame rate (for a length
  up to the model's T, exactly ``to_joints(generate(seed))``), then resampled linearly to the
  requested frame rate: ``frames`` counts frames at ``fps``;
- an implausible motion (``quality.check``: a joint implausibly far from the pelvis, or the
  pelvis sunk to the floor) is drawn again with seed ``seed + k * REDRAW_STRIDE``
  (k = 1 … ``MAX_REDRAWS``) unless ``redraw`` is off; after the last try the least implausible
  draw is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import quality
from .compose import MAX_FRAMES, compose

DEFAULT_PSI = 0.7  # truncation of the add-on's panel and of a batch spec without [motion] psi
PSI_MIN, PSI_MAX = 0.0, 2.0
SEED_MAX = 2**31 - 1  # Blender's integer properties hold at most this
MAX_REDRAWS = 8
REDRAW_STRIDE = 1_000_000_007  # redraw k uses seed + k * stride: far from every plan seed


def class_index(names, label) -> int:
    """The index of class ``label`` (an index, or a name matched exactly, else ignoring case)."""
    names = list(names)
    if isinstance(label, int | np.integer) and not isinstance(label, bool):
        if not 0 <= int(label) < len(names):
            raise ValueError(f"class index {label}: expected 0..{len(names) - 1}")
        return int(label)
    label = str(label)
    if label in names:
        return names.index(label)
    lowered = [n.lower() for n in names]
    if label.lower() in lowered:
        return lowered.index(label.lower())
    shown = ", ".join(repr(n) for n in names[:8]) + (", …" if len(names) > 8 else "")
    raise ValueError(f"no action class {label!r}: the model's classes are {shown}")


def check_psi(psi: float, where: str = "psi") -> float:
    psi = float(psi)
    if not (math.isfinite(psi) and PSI_MIN <= psi <= PSI_MAX):
        raise ValueError(f"{where}: expected a number in {PSI_MIN:g}..{PSI_MAX:g}, got {psi}")
    return psi


def check_seed(seed: int, where: str = "seed") -> int:
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= int(seed) <= SEED_MAX:
        raise ValueError(f"{where}: expected an integer in 0..{SEED_MAX}, got {seed!r}")
    return int(seed)


def check_frames(frames: int, where: str = "frames") -> int:
    if isinstance(frames, bool) or int(frames) != frames or not 1 <= int(frames) <= MAX_FRAMES:
        raise ValueError(f"{where}: expected an integer in 1..{MAX_FRAMES}, got {frames!r}")
    return int(frames)


def resample(joints: np.ndarray, src_fps: float, dst_fps: float, frames: int | None = None):
    """The first ``frames`` frames at ``dst_fps`` of ``(T, ...)`` samples at ``src_fps`` (linear;
    the last frame is held past the end). ``frames`` defaults to the same duration."""
    x = np.asarray(joints, np.float64)
    if frames is None:
        frames = int(round((len(x) - 1) * dst_fps / src_fps)) + 1
    if abs(src_fps - dst_fps) < 1e-12 and frames <= len(x):
        return x[:frames].copy()
    pos = np.clip(np.arange(frames) * (src_fps / dst_fps), 0, len(x) - 1)
    lo = np.minimum(np.floor(pos).astype(np.int64), max(len(x) - 2, 0))
    hi = np.minimum(lo + 1, len(x) - 1)
    w = (pos - lo).reshape((-1,) + (1,) * (x.ndim - 1))
    return x[lo] * (1.0 - w) + x[hi] * w


def source_frames(frames: int, src_fps: float, dst_fps: float) -> int:
    """Frames at ``src_fps`` that cover ``frames`` frames at ``dst_fps``."""
    return int(math.floor((frames - 1) * src_fps / dst_fps + 1e-9)) + 2 if frames > 1 else 1


@dataclass(frozen=True)
class MotionRequest:
    """What to generate: ``segments`` = ``((class, frames), ...)`` with frames at ``fps`` (None:
    the model's), the seed of the first window, ψ, the per-block noise, and the redraw rule."""

    segments: tuple[tuple[str | int, int], ...]
    seed: int = 0
    psi: float = DEFAULT_PSI
    fps: float | None = None
    variation: bool = True
    redraw: bool = True

    def __post_init__(self):
        segs = tuple((c, check_frames(n, "frames")) for c, n in self.segments)
        if not segs:
            raise ValueError("segments: expected at least one (class, frames) pair")
        if sum(n for _, n in segs) > MAX_FRAMES:
            raise ValueError(f"frames: at most {MAX_FRAMES} in all")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "seed", check_seed(self.seed))
        object.__setattr__(self, "psi", check_psi(self.psi))
        if self.fps is not None and not (math.isfinite(self.fps) and 0 < self.fps <= 1000):
            raise ValueError(f"fps: expected a number in (0, 1000], got {self.fps}")

    @classmethod
    def single(cls, label, frames: int, **kw) -> MotionRequest:
        return cls(((label, frames),), **kw)


@dataclass
class Motion:
    """``joints (T, V, 3)`` metres at ``fps``, ``labels (T,)`` class indices, ``bounds`` per
    segment, the ``seed`` that made it, how many implausible draws came before (``redraws``),
    its largest joint distance from the pelvis (``reach``) and the pelvis's lowest height above
    the lowest joint (``sink``)."""

    joints: np.ndarray
    labels: np.ndarray
    bounds: list[tuple[int, int]]
    fps: float
    seed: int
    redraws: int
    reach: quality.Reach
    sink: quality.Sink

    @property
    def plausibility(self) -> quality.Plausibility:
        return quality.Plausibility(self.reach, self.sink)


def _draw(g, req: MotionRequest, seed: int, fps: float) -> Motion:
    src = float(g.config.fps)
    ends = np.cumsum([n for _, n in req.segments])
    # each segment's frames at the model's rate, so the bounds land where they were asked
    starts_dst = np.concatenate([[0], ends[:-1]])
    segs, prev = [], 0
    for (c, _), end in zip(req.segments, ends):
        stop = source_frames(int(end), src, fps)
        segs.append((class_index(g.classes, c), max(stop - prev, 1)))
        prev += segs[-1][1]
    seq = compose(g, segs, seed=seed, psi=req.psi, variation=req.variation)
    joints = resample(seq.joints, src, fps, int(ends[-1])).astype(np.float32)
    labels = np.repeat([c for c, _ in segs], [n for _, n in req.segments]).astype(np.int64)
    (p,) = quality.check(joints[None])
    bounds = [(int(a), int(b)) for a, b in zip(starts_dst, ends)]
    return Motion(joints, labels, bounds, fps, seed, 0, p.reach, p.sink)


def make_motion(g, req: MotionRequest) -> Motion:
    """The request's motion from loaded generator ``g`` (see the module docstring)."""
    fps = float(g.config.fps) if req.fps is None else float(req.fps)
    best = None
    for k in range(MAX_REDRAWS + 1 if req.redraw else 1):
        m = _draw(g, req, req.seed + k * REDRAW_STRIDE, fps)
        m.redraws = k
        if not m.plausibility.implausible:
            return m
        if best is None or m.plausibility.badness < best.plausibility.badness:
            best = m
    return best
