"""Physical plausibility of joint motion in metres (numpy only).

- Bone-length variation: for every bone (joint, parent) the length over the T frames of a clip;
  its standard deviation divided by its mean (coefficient of variation), averaged over bones and
  clips, in percent. Real mocap has rigid bones (≈0 %); a generator that does not keep bone
  lengths shows how much they stretch.
- Foot skating: a foot joint is in ground contact in a frame when its height above the floor
  (z = 0, Z up) is below ``contact_height``; skating is its mean horizontal speed (m/s) over its
  contact frames. Real data's value is the reference (mocap feet slip a little too).

Shapes: joints ``(N, T, V, 3)`` in metres, Z up.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bone_length_variation", "foot_skating"]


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


def foot_skating(
    joints: np.ndarray, feet: list[int], fps: float, contact_height: float = 0.05
) -> dict[str, float]:
    """Mean horizontal speed (m/s) of the ``feet`` joints while in ground contact, and the
    fraction of frames in contact."""
    joints = np.asarray(joints, dtype=np.float64)
    f = joints[:, :, feet]  # (N, T, F, 3)
    speed = np.linalg.norm(np.diff(f[..., :2], axis=1), axis=-1) * fps  # (N, T-1, F)
    height = np.minimum(f[:, 1:, :, 2], f[:, :-1, :, 2])
    contact = height < contact_height
    n = int(contact.sum())
    return {
        "foot_skate": float(speed[contact].mean()) if n else 0.0,
        "contact_ratio": float(contact.mean()),
    }
