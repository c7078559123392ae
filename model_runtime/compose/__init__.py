"""Any length and any sequence of actions from a fixed-length generator (numpy only).

>>> from model_runtime import load_generator, compose
>>> g = load_generator("default")
>>> seq = compose(g, [("walk", 150), ("jump", 45), ("sit_stand", 120)], seed=3, psi=0.8)
>>> seq.joints.shape, seq.labels.shape, seq.bounds   # (315, 25, 3), (315,), [(0, 150), ...]

The motion is a chain of the generator's native windows (``T = g.config.t_size`` frames) that
overlap by ``overlap`` frames:

1. the first window is exactly ``to_joints(generate(seed))`` (feet planted where the model
   plants them); every later window is the best of ``candidates`` draws of its class (seeds
   derived from ``seed`` and the window's index), each taken up at any of its first
   ``shifts + 1`` frames: the one whose ``overlap`` frames from there, after alignment, are
   closest to the chain's last ``overlap`` frames (root-relative joints and root velocity). The
   generator's draws of a class tend to step at the same frames of their window, so without a
   shift the phase of the chain's end and of every candidate's start are much alike from seam
   to seam (24 chained 10 s walks slid their feet 1.93x as fast as real walks unshifted, 1.77x
   with 8 frames of shift with the s34D export; 2.06x and 2.02x with s35C);
2. the chosen window is turned about Z so that its heading (the hip line) over the overlap
   matches the chain's, and moved on the floor plane so that a foot that stands on the floor in
   both is where the chain's is (the contact-weighted mean ankle offset; the roots' mean offset
   when no foot stands in both), so the cross-fade holds a standing foot instead of sliding it
   (with the s32K export, chained 10 s walks slid their feet 1.43x as fast as single windows
   with root alignment, 1.18x with this; with the s32P export 0.88x);
3. over the overlap the two are cross-faded in a space that keeps bone lengths: root positions
   and bone lengths are blended linearly, bone directions by normalised linear interpolation,
   and the joints rebuilt by forward kinematics, so a bone-output model's bones keep their exact
   length through every seam;
4. for a model that plants its feet (``plant_feet``), a chain with seams is planted once more
   over its whole length, so seams get the same clean-up as the inside of a window.

Each segment's frames are appended window after window; the frame labels change at the
segment bounds. A single segment no longer than ``T`` is the first ``n`` frames of
``to_joints(generate(label, seeds=[seed], psi))``: the same motion as a plain generation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion_head import FOOT_JOINTS, ancestor_matrix, contact_weights, plant_feet
from ..skeletons import get_skeleton

DEFAULT_OVERLAP = 8  # frames shared by two consecutive windows
DEFAULT_CANDIDATES = 8  # draws per window to choose the best continuation from
DEFAULT_SHIFTS = 8  # frames into a draw at which the chain may take it up
MAX_FRAMES = 100_000


@dataclass
class Sequence:
    """A composed motion: ``joints (T, V, 3)`` metres (Z up) at ``fps``, ``labels (T,)`` class
    indices, ``bounds`` the ``[start, end)`` frames of each segment, ``seeds`` the seed of each
    window in order, ``seams`` the ``[start, end)`` frames of each cross-fade, ``offsets`` the
    frame of each window's draw at which the chain takes it up (0 for the first)."""

    joints: np.ndarray
    labels: np.ndarray
    bounds: list[tuple[int, int]]
    fps: float
    seeds: list[int]
    seams: list[tuple[int, int]]
    offsets: list[int]


def _decompose(j: np.ndarray, parents) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T, V, 3)`` -> root ``(T, 3)``, unit bone directions ``(T, V, 3)`` (root slot 0) and
    bone lengths ``(T, V)`` (root 0)."""
    child = np.array([v for v, p in enumerate(parents) if p >= 0])
    par = np.array([p for p in parents if p >= 0])
    d = np.zeros_like(j)
    d[:, child] = j[:, child] - j[:, par]
    lengths = np.linalg.norm(d, axis=-1)
    dirs = d / np.maximum(lengths, 1e-12)[..., None]
    return j[:, 0].copy(), dirs, lengths


def _assemble(root, dirs, lengths, reach_mask) -> np.ndarray:
    return root[:, None] + np.einsum("vu,tu,tuc->tvc", reach_mask, lengths, dirs)


def _heading(j: np.ndarray, left: int, right: int) -> np.ndarray:
    """``(..., T)`` angle (rad) of the hip line right -> left on the floor plane, from joints
    ``(..., T, V, 3)``."""
    h = j[..., left, :2] - j[..., right, :2]
    return np.arctan2(h[..., 1], h[..., 0])


class _Chain:
    """The growing motion and the skeleton facts its seams need."""

    def __init__(self, skeleton: str, overlap: int, fps: float):
        sk = get_skeleton(skeleton)
        self.fps = fps
        self.parents = sk.parents
        self.reach = ancestor_matrix(sk.parents)
        names = sk.joint_names
        self.left, self.right = names.index("HipLeft"), names.index("HipRight")
        self.ankles = [names.index(a) for a, _ in FOOT_JOINTS if a in names]
        self.names = names
        self.overlap = overlap
        self.joints = np.zeros((0, len(names), 3))

    @property
    def k(self) -> int:
        """Frames of the seam: the overlap, or fewer while the chain is shorter."""
        return min(self.overlap, len(self.joints))

    def align(self, w: np.ndarray) -> np.ndarray:
        """Candidate windows ``w (N, T, V, 3)`` turned and moved so that their first ``overlap``
        frames face and stand where the chain's last ``overlap`` frames do."""
        k = self.k
        tail, head = self.joints[-k:], w[:, :k]
        diff = _heading(tail, self.left, self.right) - _heading(head, self.left, self.right)
        turn = np.arctan2(np.sin(diff).mean(axis=1), np.cos(diff).mean(axis=1))  # (N,)
        c, s = np.cos(turn), np.sin(turn)
        rotated = np.array(w, np.float64, copy=True)
        x, y = w[..., 0], w[..., 1]
        rotated[..., 0] = c[:, None, None] * x - s[:, None, None] * y
        rotated[..., 1] = s[:, None, None] * x + c[:, None, None] * y
        shift = (tail[None, :, 0, :2] - rotated[:, :k, 0, :2]).mean(axis=1)  # (N, 2)
        if len(self.ankles) == 2:
            # where a foot stands on the floor in both, put the window's foot where the chain's
            # is: the cross-fade then holds it instead of sliding it by the difference
            wt = contact_weights(tail[None], self.fps, self.names)  # (1, k, 2)
            wh = contact_weights(rotated[:, :k], self.fps, self.names)  # (N, k, 2)
            both = np.minimum(wt, wh)
            total = both.sum(axis=(1, 2))
            d = tail[None, :, self.ankles, :2] - rotated[:, :k][:, :, self.ankles, :2]
            on_feet = (both[..., None] * d).sum(axis=(1, 2)) / np.maximum(total, 1e-9)[:, None]
            shift = np.where((total >= 1.0)[:, None], on_feet, shift)
        rotated[..., :2] += shift[:, None, None]
        return rotated

    def mismatch(self, aligned: np.ndarray) -> float:
        """How far an aligned window's first ``overlap`` frames are from the chain's end:
        root-relative joints (m) plus root velocity (m per frame)."""
        k = self.k
        tail, head = self.joints[-k:], aligned[:k]
        pose = np.linalg.norm((tail - tail[:, :1]) - (head - head[:, :1]), axis=-1).mean()
        vel = np.linalg.norm(np.diff(tail[:, 0], axis=0) - np.diff(head[:, 0], axis=0), axis=-1)
        return float(pose + (vel.mean() if len(vel) else 0.0))

    def extend(self, w: np.ndarray, frames: int) -> None:
        """Append ``frames`` new frames of the aligned window ``w`` (cross-faded over the
        overlap; the first window is taken as it is)."""
        if len(self.joints) == 0:
            self.joints = w[:frames].copy()
            return
        k = self.k
        tail, head = self.joints[-k:], w[:k]
        r0, d0, l0 = _decompose(tail, self.parents)
        r1, d1, l1 = _decompose(head, self.parents)
        a = ((np.arange(k) + 1.0) / (k + 1.0))[:, None]  # weight of the new window
        root = (1 - a) * r0 + a * r1
        lengths = (1 - a) * l0 + a * l1
        dirs = (1 - a)[..., None] * d0 + a[..., None] * d1
        dirs /= np.maximum(np.linalg.norm(dirs, axis=-1, keepdims=True), 1e-12)
        self.joints[-k:] = _assemble(root, dirs, lengths, self.reach)
        self.joints = np.concatenate([self.joints, w[k : k + frames]])


def frame_steps(joints: np.ndarray) -> np.ndarray:
    """``(T-1,)`` largest joint displacement (m) between consecutive frames of ``(T, V, 3)``."""
    return np.linalg.norm(np.diff(joints, axis=0), axis=-1).max(axis=1)


def _window_seeds(seed: int, window: int, n: int) -> list[int]:
    """``n`` candidate seeds of window ``window`` (window 0: ``seed`` itself)."""
    if window == 0:
        return [int(seed)]
    state = np.random.SeedSequence([int(seed) % 2**63, window]).generate_state(n, np.uint64)
    return [int(s % 2**63) for s in state]


def compose(
    g,
    segments,
    seed: int = 0,
    psi: float = 1.0,
    overlap: int = DEFAULT_OVERLAP,
    candidates: int = DEFAULT_CANDIDATES,
    variation: bool = True,
    shifts: int = DEFAULT_SHIFTS,
) -> Sequence:
    """Chain ``segments`` = ``[(class name or index, frames), ...]`` into one motion (see the
    module docstring). ``g`` is a :class:`~model_runtime.api.LoadedGenerator` whose output can be
    converted to metres."""
    cfg = g.config
    t = int(cfg.t_size)
    segs = [(g.label_indices(c)[0], int(n)) for c, n in segments]
    if not segs:
        raise ValueError("segments: expected at least one (class, frames) pair")
    bad = [n for _, n in segs if n < 1]
    if bad:
        raise ValueError(f"segments: frame counts must be >= 1, got {bad}")
    total = sum(n for _, n in segs)
    if total > MAX_FRAMES:
        raise ValueError(f"segments: {total} frames in all, at most {MAX_FRAMES}")
    if not 1 <= overlap <= t // 2:
        raise ValueError(f"overlap: expected 1..{t // 2} frames (half of T = {t}), got {overlap}")
    if candidates < 1:
        raise ValueError(f"candidates: expected >= 1, got {candidates}")
    if not 0 <= shifts <= t - 2 * overlap:
        raise ValueError(
            f"shifts: expected 0..{t - 2 * overlap} frames (T = {t} less twice the overlap), "
            f"got {shifts}"
        )
    if not g.places_in_metres:
        raise ValueError(f"{g.path.name}: compose needs a model whose output converts to metres")
    chain = _Chain(cfg.skeleton, overlap, float(cfg.fps))
    labels = np.zeros(total, np.int64)
    bounds, used, seams, offsets = [], [], [], []
    window, pos = 0, 0
    for label, n in segs:
        start = pos
        left = n
        while left > 0:
            seeds = _window_seeds(seed, window, candidates)
            raw = g.generate(np.full(len(seeds), label), seeds=seeds, psi=psi, variation=variation)
            wins = g.to_joints(raw).astype(np.float64)
            if window == 0:
                best, skip = 0, 0
                aligned = wins[0]
            else:
                scored = []
                for s in range(shifts + 1):
                    options = chain.align(wins[:, s:])
                    scored += [(chain.mismatch(w), s, i, w) for i, w in enumerate(options)]
                _, skip, best, aligned = min(scored, key=lambda o: o[0])
            step = min(left, t if window == 0 else t - overlap - skip)
            if window:
                seams.append((pos - chain.k, pos))
            chain.extend(aligned, step)
            used.append(seeds[best])
            offsets.append(skip)
            left -= step
            pos += step
            window += 1
        labels[start:pos] = label
        bounds.append((start, pos))
    joints = chain.joints
    if seams and cfg.output == "bones" and cfg.plant_feet:
        joints = plant_feet(joints[None], cfg.fps, chain.names)[0]
    return Sequence(joints.astype(np.float32), labels, bounds, float(cfg.fps), used, seams, offsets)
