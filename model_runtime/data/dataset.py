"""Build the windowed, normalised training set from labelled clip folders.

Keys of the output ``.npz`` (all plain arrays, ``np.load(path, allow_pickle=False)`` works):

=============== =============== ==========================================================
key             shape / dtype   meaning
=============== =============== ==========================================================
``x``           (N,3,T,25) f32  joints in ``[-1, 1]``: channels x, y, z; frames; NTU joints
``y``           (N,) int64      class index into ``class_names``
``class_names`` (K,) str
``norm_min``    () f64          metres = (x + 1) / 2 * (norm_max - norm_min) + norm_min
``norm_max``    () f64          (scalars: one global min/max, as the authors normalise)
``fps`` ``T``   () f64, () i64  frame rate and window length
``stride``      () i64          window stride in frames
``clip``        (N,) str        clip id of each window (e.g. ``"60_01"``)
``start``       (N,) int64      first frame of the window in the resampled clip
``mirrored``    (N,) bool       window is the left/right mirror of the clip
``split``       (N,) str        ``"train"`` or ``"test"`` (all ``"train"`` with split none)
``weight``      (N,) f32        class-balancing sample weight: within each split every class
                                has the same total weight; mean 1 per split
``clips``       (C,) str        clips used; ``clip_split``/``clip_class``/``clip_frames`` per clip
``clip_skeleton`` (C,) str      how each clip's skeleton was mapped: ``daz`` (the Daz table),
                                ``matched`` (the humanoid matcher), or what ``build`` was told;
                                ``clip_skeleton_how`` (C,) str: the line ``prepare`` prints
``train_clips`` ``test_clips``  the split lists
``yaw`` ``mirror`` () bool      options used
=============== =============== ==========================================================
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .cmu import read_clip
from .errors import DataFormatError
from .labels import MAX_FPS, MIN_FPS, ClipInfo
from .windows import check_coordinates, clip_problems, cut_windows, floor_height, mirror, pad_to

DEFAULT_MIN_CLIPS = 5  # keeps the classes of the held-out evaluation clips (6 or more clips)
DEFAULT_PARTNERS = ((60, 61),)  # CMU salsa: 60_NN and 61_NN are the two dancers of one take


@dataclass(frozen=True)
class Options:
    T: int = 64
    stride: int = 16
    fps: float = 30.0
    min_clips: int = DEFAULT_MIN_CLIPS
    split: str = "clip"  # "clip" or "none"
    test_fraction: float = 0.2
    seed: int = 0
    yaw: bool = False
    mirror: bool = False
    short: str = "drop"  # clips shorter than T: "drop" or "pad" (hold the last frame)
    partners: tuple[tuple[int, ...], ...] = DEFAULT_PARTNERS
    units: str | None = None  # file unit of non-Daz BVH skeletons (None: from the rest height)
    skip_bad: bool = False  # a clip that cannot be read is listed and left out, not an error

    def __post_init__(self):
        if not 0.0 < self.test_fraction < 1.0:  # also NaN
            raise ValueError(
                f"test fraction must be between 0 and 1 (exclusive), got {self.test_fraction}"
            )
        if not MIN_FPS <= self.fps <= MAX_FPS:
            raise ValueError(f"fps must be from {MIN_FPS:g} to {MAX_FPS:g}, got {self.fps}")


def group_key(clip: ClipInfo, partners: Sequence[Sequence[int]]) -> str:
    """Clips with the same key always land on the same side of the split."""
    for group in partners:
        if clip.subject in group:
            return "+".join(str(s) for s in group) + "_" + clip.trial
    return clip.clip


def split_clips(
    clips: Sequence[ClipInfo], test_fraction: float, seed: int, partners=DEFAULT_PARTNERS
) -> dict[str, str]:
    """``clip id -> "train" | "test"``: per class a fixed, hash-ordered share of clip groups.

    Every class with at least two groups gets at least one test and one training group.
    """
    side: dict[str, str] = {}
    by_class: dict[str, list[str]] = {}
    key_of = {c.clip: group_key(c, partners) for c in clips}
    for c in clips:
        by_class.setdefault(c.action, [])
        if key_of[c.clip] not in by_class[c.action]:
            by_class[c.action].append(key_of[c.clip])
    group_side: dict[str, str] = {}
    for action in sorted(by_class):
        keys = [k for k in by_class[action] if k not in group_side]
        keys.sort(key=lambda k: hashlib.sha256(f"{seed}/{k}".encode()).hexdigest())
        n = len(keys)
        n_test = 0 if n < 2 else max(1, min(n - 1, int(round(test_fraction * n))))
        for i, k in enumerate(keys):
            group_side[k] = "test" if i < n_test else "train"
    for c in clips:
        side[c.clip] = group_side[key_of[c.clip]]
    return side


def balance_weights(y: np.ndarray, split: np.ndarray) -> np.ndarray:
    """Per-window weights: in each split every present class sums to the same, mean 1."""
    w = np.zeros(len(y), dtype=np.float64)
    for s in np.unique(split):
        m = split == s
        classes, counts = np.unique(y[m], return_counts=True)
        per = {int(c): m.sum() / (len(classes) * n) for c, n in zip(classes, counts)}
        w[m] = [per[int(v)] for v in y[m]]
    return w.astype(np.float32)


def _progress(i: int, n: int, label: str, stream) -> None:
    if not getattr(stream, "isatty", lambda: False)():
        if i == n or (i * 10 // max(n, 1)) != ((i - 1) * 10 // max(n, 1)):
            stream.write(f"{i}/{n} clips {label}\n")
        return
    width = 30
    done = int(width * i / max(n, 1))
    stream.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<12}")
    if i == n:
        stream.write("\n")
    stream.flush()


@dataclass(frozen=True)
class Skeleton:
    """How one clip's skeleton was mapped: ``kind`` and a line saying how (``SkeletonMap``)."""

    kind: str
    how: str


def load_clips(
    clips: Sequence[ClipInfo],
    fps: float,
    progress: bool = False,
    stream=sys.stderr,
    units: str | None = None,
    skipped: list | None = None,
    skeletons: dict | None = None,
) -> dict[str, np.ndarray]:
    """``clip id -> (F, 25, 3)`` NTU joints in metres at ``fps`` (T-pose dropped).

    :param skipped: when given, a clip that cannot be read (its :class:`DataFormatError` or
        ``OSError``) is left out and the error appended here instead of raised
    :param skeletons: when given, filled with ``clip id ->`` :class:`Skeleton`
    """
    out = {}
    for i, c in enumerate(clips):
        if progress:
            _progress(i, len(clips), c.clip, stream)
        try:
            out[c.clip], smap = read_clip(c.path, c.fps, fps, units=units)
        except (DataFormatError, OSError) as e:
            if skipped is None:
                raise
            skipped.append(e)
            continue
        if skeletons is not None:
            skeletons[c.clip] = Skeleton(smap.kind, smap.how)
    if progress:
        _progress(len(clips), len(clips), "done", stream)
    return out


def build(
    clips: Sequence[ClipInfo],
    opts: Options,
    joints: dict[str, np.ndarray] | None = None,
    progress: bool = False,
    log: Callable[[str], None] = print,
    skeletons: dict | None = None,
    skipped: list | None = None,
) -> dict[str, np.ndarray]:
    """The data set arrays (see the module docstring) for ``clips``.

    :param joints: the clips' joints (``load_clips`` when ``None``); clips missing from it were
        skipped
    :param skeletons: ``clip id ->`` :class:`Skeleton` (filled by ``load_clips`` when ``joints``
        is ``None``; a clip missing from it gets ``Skeleton("given", "")``)
    :param skipped: errors of clips left out under ``opts.skip_bad`` are appended here
    """
    if opts.split not in ("clip", "none"):
        raise ValueError(f"split must be 'clip' or 'none', got {opts.split!r}")
    if opts.short not in ("drop", "pad"):
        raise ValueError(f"short must be 'drop' or 'pad', got {opts.short!r}")
    clips = sorted(clips, key=lambda c: c.clip)
    if skipped is None:
        skipped = []
    if skeletons is None:
        skeletons = {}
    if joints is None:
        joints = load_clips(
            clips,
            opts.fps,
            progress=progress,
            units=opts.units,
            skipped=skipped if opts.skip_bad else None,
            skeletons=skeletons,
        )
    clips = [c for c in clips if c.clip in joints]
    per_clip: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for c in clips:
        j = joints[c.clip]
        try:
            check_coordinates(j, c.path, f"clip {c.clip}")
        except DataFormatError as e:
            if not opts.skip_bad:
                raise
            skipped.append(e)
            continue
        problems = clip_problems(j, opts.fps)
        if problems:
            log(f"skipped {c.clip} ({c.action}): implausible, {'; '.join(problems)}")
            continue
        floor = floor_height(j)
        if opts.short == "pad":
            j = pad_to(j, opts.T)
        w, starts = cut_windows(j, opts.T, opts.stride, yaw=opts.yaw, floor=floor)
        if len(w):
            per_clip[c.clip] = (w, starts)
        else:
            log(f"skipped {c.clip} ({c.action}): {len(j)} frames < T={opts.T}")
    n_clips: dict[str, int] = {}
    for c in clips:
        if c.clip in per_clip:
            n_clips[c.action] = n_clips.get(c.action, 0) + 1
    class_names = sorted(a for a, n in n_clips.items() if n >= opts.min_clips)
    for a in sorted(set(c.action for c in clips) - set(class_names)):
        log(
            f"dropped class {a}: {n_clips.get(a, 0)} clips with windows < --min-clips {opts.min_clips}"
        )
    if not class_names:
        raise ValueError("no class has enough clips; lower --min-clips or T")
    used = [c for c in clips if c.clip in per_clip and c.action in class_names]
    if opts.split == "clip":
        side = split_clips(used, opts.test_fraction, opts.seed, opts.partners)
    else:
        side = {c.clip: "train" for c in used}
    xs, ys, cl, st, mi, sp = [], [], [], [], [], []
    for mirrored in (False, True) if opts.mirror else (False,):
        for c in used:
            w, starts = per_clip[c.clip]
            xs.append(mirror(w) if mirrored else w)
            n = len(w)
            ys.append(np.full(n, class_names.index(c.action), dtype=np.int64))
            cl += [c.clip] * n
            st.append(starts)
            mi.append(np.full(n, mirrored))
            sp += [side[c.clip]] * n
    lo, hi = min(float(w.min()) for w in xs), max(float(w.max()) for w in xs)
    if not hi > lo:
        raise ValueError("all windows are the same point; nothing to normalise")
    x = np.empty((sum(len(w) for w in xs), 3, opts.T, xs[0].shape[2]), dtype=np.float32)
    at = 0
    for w in xs:  # (W, T, V, 3) metres -> (W, 3, T, V) in [-1, 1]
        x[at : at + len(w)] = np.clip(2.0 * (w - lo) / (hi - lo) - 1.0, -1.0, 1.0).transpose(
            0, 3, 1, 2
        )
        at += len(w)
    y = np.concatenate(ys)
    split = np.array(sp, dtype="<U5")
    return {
        "x": x,
        "y": y,
        "class_names": np.array(class_names, dtype=str),
        "norm_min": np.float64(lo),
        "norm_max": np.float64(hi),
        "fps": np.float64(opts.fps),
        "T": np.int64(opts.T),
        "stride": np.int64(opts.stride),
        "clip": np.array(cl, dtype=str),
        "start": np.concatenate(st).astype(np.int64),
        "mirrored": np.concatenate(mi).astype(bool),
        "split": split,
        "weight": balance_weights(y, split),
        "clips": np.array([c.clip for c in used], dtype=str),
        "clip_split": np.array([side[c.clip] for c in used], dtype="<U5"),
        "clip_class": np.array([class_names.index(c.action) for c in used], dtype=np.int64),
        "clip_frames": np.array([len(joints[c.clip]) for c in used], dtype=np.int64),
        "clip_skeleton": np.array(
            [skeletons.get(c.clip, Skeleton("given", "")).kind for c in used], dtype=str
        ),
        "clip_skeleton_how": np.array(
            [skeletons.get(c.clip, Skeleton("given", "")).how for c in used], dtype=str
        ),
        "train_clips": np.array(sorted(k for k, v in side.items() if v == "train"), dtype=str),
        "test_clips": np.array(sorted(k for k, v in side.items() if v == "test"), dtype=str),
        "yaw": np.bool_(opts.yaw),
        "mirror": np.bool_(opts.mirror),
    }


def to_metres(x: np.ndarray, norm_min, norm_max) -> np.ndarray:
    """Normalised ``(..., 3, T, V)`` or any shape -> metres (same shape)."""
    return (np.asarray(x, dtype=np.float64) + 1.0) / 2.0 * (norm_max - norm_min) + norm_min


def class_table(data: dict[str, np.ndarray]) -> list[tuple[str, int, int, int]]:
    """``(class, clips, train windows, test windows)`` per class."""
    rows = []
    for k, name in enumerate(data["class_names"]):
        m = data["y"] == k
        n_clips = int((data["clip_class"] == k).sum())
        rows.append(
            (
                str(name),
                n_clips,
                int((m & (data["split"] == "train")).sum()),
                int((m & (data["split"] == "test")).sum()),
            )
        )
    return rows
