"""Physical plausibility of joint motion in metres (numpy only).

- Bone-length variation: for every bone (joint, parent) the length over the T frames of a clip;
  its standard deviation divided by its mean (coefficient of variation), averaged over bones and
  clips, in percent. Real mocap has rigid bones (≈0 %); a generator that does not keep bone
  lengths shows how much they stretch.
- Foot skating: a foot joint is in ground contact in a frame when its height above the floor
  (z = 0, Z up) is below ``contact_height``; skating is its mean horizontal speed (m/s) over its
  contact frames. Real data's value is the reference (mocap feet slip a little too).

- Mean acceleration: ``|x[t+1] - 2 x[t] + x[t-1]| * fps^2`` averaged over joints and frames of
  a clip, then the median over clips (m/s^2): jitter at the frame rate shows up here.
- Hip width: the median LeftHip-RightHip distance (m); broken draws: the share of clips with a
  joint farther than ``BROKEN_REACH_M`` from the pelvis; sunk draws: the share whose pelvis
  gets lower than ``quality.MIN_PELVIS_M`` above its frame's lowest joint (legs splayed flat on
  the floor, which keeps every bone's length and every joint near the pelvis); ground
  penetration: the mean depth (m) of each frame's lowest joint under the floor (0 where it is
  above); root speed: the mean horizontal speed (m/s) of the root, per clip.
- Motion profile deviation: per class, the mean joint speed at each frame step of the window
  (over the class's clips and all joints); its mean ``|log(profile(t) / mean_t profile)|``,
  averaged over classes. Real windows are cut anywhere in a take, so their profile is flat (≈0
  but for sampling noise); a generator that starts its windows from rest or slows down towards
  their end shows it here, and composed or longer motion inherits it at every window seam.
- Timing lock: per class, each window's pose about the pelvis (every joint's offset from it)
  less its mean over the window; the share of what is left that the class's mean over windows,
  frame by frame, explains (an unbiased estimate: pairs of different windows only), averaged
  over classes. Real windows are cut anywhere in a take, so the phase of a step or a swing is
  uniform over the window's frames and the share is near 0; a generator whose draws of a class
  all step, sit or swing at the same frames of the window shows it here.
- Spread lock (the timing lock of second order): the same share for the pose's products
  ``p(t) p(t)^T`` in place of ``p(t)``. A model that mirrors half its draws can hide a lock from
  the timing lock: a step of the left foot at the same frames in every draw and its mirror, a
  step of the right, cancel in the mean, but not in the products (both halves open and close
  their legs at the same frames). Real windows cut anywhere give near 0; clips padded at their
  end to the window length (short takes held at their last frame) do not.
- Net turn: how far the body's heading (the horizontal line from the left hip and shoulder to
  the right ones) has turned between a window's first and last frame, in degrees, summed frame
  by frame so that a full circle is 360 and not 0. Real swordplay, boxing and martial-arts
  windows turn by tens of degrees; a generator that keeps every draw facing one way does not.
- Pelvis range: how far the pelvis rises and falls over a window (its highest height less its
  lowest, metres). A real jump's is 0.45 m (the median of the train windows), a dribble's or a
  walk's 3 cm; a generator whose jumps do not leave the ground, or whose walks bob, shows it.
- Limb speed: the mean speed (m/s) of a set of joints (the wrists, the ankles) about the pelvis,
  the body's travel taken out: how much the arms swing and the legs step. A walk whose arms
  hang still or a run whose legs hardly move at its travelling speed shows it here, where the
  root speed and MMD do not.

Shapes: joints ``(N, T, V, 3)`` in metres, Z up.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "bone_length_variation",
    "foot_skating",
    "mean_acceleration",
    "hip_width",
    "broken_rate",
    "sunk_rate",
    "ground_penetration",
    "root_speed",
    "motion_profile_deviation",
    "timing_lock",
    "spread_lock",
    "centred_pose",
    "main_pose_direction",
    "net_turn",
    "pelvis_range",
    "limb_speed",
]

BROKEN_REACH_M = 1.3  # a joint farther than this from the pelvis: no human body (real max ~1.1)


def bone_length_variation(joints: np.ndarray, parents: list[int] | np.ndarray) -> float:
    """Mean coefficient of variation (percent) of bone lengths over time. ``parents[v]`` is the
    parent joint of ``v`` (negative for the root)."""
    joints = np.asarray(joints, dtype=np.float64)
    child = np.array([v for v, p in enumerate(parents) if p >= 0])
    par = np.array([p for p in parents if p >= 0])
    lengths = np.linalg.norm(joints[:, :, child] - joints[:, :, par], axis=-1)  # (N, T, B)
    mean = lengths.mean(1)
    cv = lengths.std(1) / np.maximum(mean, 1e-6)
    return float(100.0 * cv.mean())


def contact_speeds(
    joints: np.ndarray, feet: list[int], fps: float, contact_height: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """``(N, T-1, F)`` horizontal speed (m/s) of the ``feet`` joints between consecutive frames
    and whether the step is in ground contact (the foot below ``contact_height`` in either frame)."""
    joints = np.asarray(joints, dtype=np.float64)
    f = joints[:, :, feet]  # (N, T, F, 3)
    speed = np.linalg.norm(np.diff(f[..., :2], axis=1), axis=-1) * fps  # (N, T-1, F)
    height = np.minimum(f[:, 1:, :, 2], f[:, :-1, :, 2])
    return speed, height < contact_height


def foot_skating(
    joints: np.ndarray, feet: list[int], fps: float, contact_height: float = 0.05
) -> dict[str, float]:
    """Mean horizontal speed (m/s) of the ``feet`` joints while in ground contact, and the
    fraction of frames in contact."""
    speed, contact = contact_speeds(joints, feet, fps, contact_height)
    n = int(contact.sum())
    return {
        "foot_skate": float(speed[contact].mean()) if n else 0.0,
        "contact_ratio": float(contact.mean()),
    }


def mean_acceleration(joints: np.ndarray, fps: float) -> float:
    """Median over clips of the mean joint acceleration magnitude (m/s^2)."""
    j = np.asarray(joints, dtype=np.float64)
    acc = np.linalg.norm(np.diff(j, 2, axis=1), axis=-1).mean(axis=(1, 2)) * fps * fps
    return float(np.median(acc))


def hip_width(joints: np.ndarray, left: int, right: int) -> float:
    """Median distance (m) between the two hip joints over all frames."""
    j = np.asarray(joints, dtype=np.float64)
    return float(np.median(np.linalg.norm(j[:, :, left] - j[:, :, right], axis=-1)))


def broken_rate(joints: np.ndarray, root: int = 0, reach: float = BROKEN_REACH_M) -> float:
    """Share of clips with any joint farther than ``reach`` metres from the root."""
    j = np.asarray(joints, dtype=np.float64)
    far = np.linalg.norm(j - j[:, :, root : root + 1], axis=-1).max(axis=(1, 2))
    return float((far > reach).mean())


def sunk_rate(joints: np.ndarray, min_height: float | None = None) -> float:
    """Share of clips whose pelvis sinks, in some frame, lower than ``min_height`` metres
    (default ``quality.MIN_PELVIS_M``) above that frame's lowest joint (``quality.sink``): a body
    on the floor."""
    from ...quality import MIN_PELVIS_M, sink

    low = np.array([s.metres for s in sink(joints)])
    return float((low < (MIN_PELVIS_M if min_height is None else min_height)).mean())


def ground_penetration(joints: np.ndarray) -> float:
    """Mean depth (m) of each frame's lowest joint below z = 0 (0 for frames above it)."""
    low = np.asarray(joints, dtype=np.float64)[..., 2].min(axis=2)
    return float(np.maximum(-low, 0.0).mean())


def root_speed(joints: np.ndarray, fps: float, root: int = 0) -> np.ndarray:
    """``(N,)`` mean horizontal root speed (m/s) of each clip."""
    r = np.asarray(joints, dtype=np.float64)[:, :, root, :2]
    return np.linalg.norm(np.diff(r, axis=1), axis=-1).mean(axis=1) * fps


def motion_profile_deviation(joints: np.ndarray, labels: np.ndarray) -> float:
    """Mean over classes of the mean ``|log(p(t) / mean_t p)|``, ``p(t)`` the class's mean joint
    displacement between frames t and t+1 (see the module docstring); ``labels (N,)``."""
    j = np.asarray(joints, dtype=np.float64)
    step = np.linalg.norm(np.diff(j, axis=1), axis=-1).mean(axis=2)  # (N, T-1)
    labels = np.asarray(labels)
    devs = []
    for c in np.unique(labels):
        p = np.maximum(step[labels == c].mean(axis=0), 1e-9)
        devs.append(np.abs(np.log(p / p.mean())).mean())
    return float(np.mean(devs))


def centred_pose(joints: np.ndarray) -> np.ndarray:
    """``(N, T, F)``, F = 3 (V - 1): every joint's offset from the pelvis (joint 0), less its mean
    over the window: the pose's motion within each window, which the timing lock looks at."""
    j = np.asarray(joints, dtype=np.float64)
    pose = (j[:, :, 1:] - j[:, :, :1]).reshape(len(j), j.shape[1], -1)
    return pose - pose.mean(axis=1, keepdims=True)


def main_pose_direction(joints: np.ndarray) -> np.ndarray:
    """``(F,)`` unit vector: the direction of :func:`centred_pose` (over all windows and frames
    of ``joints``) with the most variance, its first principal axis; its sign makes its largest
    component positive, so it does not flip between calls."""
    pose = centred_pose(joints).reshape(-1, 3 * (np.shape(joints)[2] - 1))
    _, _, vt = np.linalg.svd(pose, full_matrices=False)
    d = vt[0]
    return d if d[np.argmax(np.abs(d))] > 0 else -d


def _class_poses(joints: np.ndarray, labels: np.ndarray):
    """:func:`centred_pose` of each class's windows ``(n, T, F)``, for classes with n >= 2."""
    pose, labels = centred_pose(joints), np.asarray(labels)
    for c in np.unique(labels):
        if (labels == c).sum() >= 2:
            yield pose[labels == c]


def timing_lock(joints: np.ndarray, labels: np.ndarray) -> float:
    """Mean over classes of the share of the pose's variance within windows that the class's
    frame-by-frame mean pose explains (see the module docstring); ``labels (N,)``. A class with
    fewer than two clips is left out."""
    shares = []
    for p in _class_poses(joints, labels):
        n = len(p)
        total = (p * p).sum()
        s = p.sum(axis=0)  # (T, F)
        # |mean(t)|^2 from pairs i != j only: (|sum_i p_i|^2 - sum_i |p_i|^2) / (n (n - 1))
        locked = ((s * s).sum() - total) / (n * (n - 1))
        shares.append(locked / max(total / n, 1e-12))
    return float(np.mean(shares)) if shares else 0.0


def spread_lock(joints: np.ndarray, labels: np.ndarray, chunk: int = 64) -> float:
    """The timing lock of second order (see the module docstring), ``labels (N,)``: the share
    of the products' variance within windows that the class's frame-by-frame mean product
    explains, from pairs of different windows only, as for :func:`timing_lock`; ``chunk``
    windows' ``(T, F, F)`` products at a time. A class with fewer than two clips is left out."""
    shares = []
    for p in _class_poses(joints, labels):
        n, t, f = p.shape
        total, own = np.zeros((t, f, f)), 0.0
        for i in range(0, n, chunk):
            m = np.einsum("ntf,ntg->ntfg", p[i : i + chunk], p[i : i + chunk])  # (chunk, T, F, F)
            m -= m.mean(axis=1, keepdims=True)
            total += m.sum(axis=0)
            own += float((m * m).sum())
        locked = ((total * total).sum() - own) / (n * (n - 1))
        shares.append(locked / max(own / n, 1e-12))
    return float(np.mean(shares)) if shares else 0.0


def net_turn(
    joints: np.ndarray, hip_l: int, hip_r: int, shoulder_l: int, shoulder_r: int
) -> np.ndarray:
    """``(N,)`` degrees, at least 0: how far each window's heading has turned from its first
    frame to its last (see the module docstring), the turn between consecutive frames summed
    with its sign, so that turning back and forth nets out and a full circle is 360."""
    j = np.asarray(joints, dtype=np.float64)
    line = (
        j[:, :, hip_r, :2] - j[:, :, hip_l, :2] + j[:, :, shoulder_r, :2] - j[:, :, shoulder_l, :2]
    )
    a = np.arctan2(line[..., 1], line[..., 0])  # (N, T) heading of the line
    step = np.angle(np.exp(1j * np.diff(a, axis=1)))  # (N, T - 1) in (-pi, pi]
    return np.degrees(np.abs(step.sum(axis=1)))


def pelvis_range(joints: np.ndarray, root: int = 0) -> np.ndarray:
    """``(N,)`` metres: each window's highest pelvis height less its lowest."""
    z = np.asarray(joints, dtype=np.float64)[:, :, root, 2]
    return z.max(axis=1) - z.min(axis=1)


def limb_speed(joints: np.ndarray, limbs, fps: float, root: int = 0) -> np.ndarray:
    """``(N,)`` m/s: each window's mean speed of the joints ``limbs`` about the ``root`` joint."""
    j = np.asarray(joints, dtype=np.float64)
    about = j[:, :, list(limbs)] - j[:, :, root : root + 1]  # (N, T, L, 3)
    return np.linalg.norm(np.diff(about, axis=1), axis=-1).mean(axis=(1, 2)) * fps
