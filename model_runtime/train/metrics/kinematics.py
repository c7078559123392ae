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


def timing_lock(joints: np.ndarray, labels: np.ndarray) -> float:
    """Mean over classes of the share of the pose's variance within windows that the class's
    frame-by-frame mean pose explains (see the module docstring); ``labels (N,)``. A class with
    fewer than two clips is left out."""
    j = np.asarray(joints, dtype=np.float64)
    pose = (j[:, :, 1:] - j[:, :, :1]).reshape(len(j), j.shape[1], -1)  # (N, T, F)
    pose -= pose.mean(axis=1, keepdims=True)
    labels = np.asarray(labels)
    shares = []
    for c in np.unique(labels):
        p = pose[labels == c]
        n = len(p)
        if n < 2:
            continue
        total = (p * p).sum()
        s = p.sum(axis=0)  # (T, F)
        # |mean(t)|^2 from pairs i != j only: (|sum_i p_i|^2 - sum_i |p_i|^2) / (n (n - 1))
        locked = ((s * s).sum() - total) / (n * (n - 1))
        shares.append(locked / max(total / n, 1e-12))
    return float(np.mean(shares)) if shares else 0.0
