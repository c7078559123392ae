"""Synthetic NTU-25 motion: the reference rig driven by smooth random rotations.

Used by the benchmark and the solver's unit tests (real motion comes from the CMU clips).
"""

from __future__ import annotations

import numpy as np

from .linalg import axis_angle_matrix, matrix_to_quat, normalize
from .rest import forward_kinematics
from .skeleton import NTU_JOINTS, J, reference_rig

# bone -> amplitude (degrees) of its random swing
_AMP = {"Spine": 15, "Chest": 12, "Neck": 15, "Head": 20, "Clavicle": 10, "UpperArm": 60,
        "Hand": 30, "Thigh": 35, "Foot": 20}  # fmt: skip
_HINGE = {"Forearm": (10, 110), "Shin": (5, 70)}  # min, max flexion in degrees


def _smooth(rng, t, n, lo=0.2, hi=1.2):
    """``n`` smooth random signals in [-1, 1] over times ``t``."""
    out = np.zeros((len(t), n))
    for _ in range(3):
        f = rng.uniform(lo, hi, n)
        ph = rng.uniform(0, 2 * np.pi, n)
        out += np.sin(2 * np.pi * f * t[:, None] + ph) / 3
    return out


def synthetic_motion(frames: int = 240, fps: float = 30.0, seed: int = 0, speed: float = 1.0):
    """``(T, 25, 3)`` joints in metres, Z up, and the rig's local quaternions ``(T, B, 4)``.

    Elbows and knees only flex the natural way; the pelvis walks forward at ``speed`` m/s.
    """
    rng = np.random.default_rng(seed)
    rig = reference_rig()
    rest = rig.rest()
    t = np.arange(frames) / fps
    b = len(rest.names)
    rot = np.tile(np.eye(3), (frames, b, 1, 1))
    facing = np.array([0.0, -1.0, 0.0])
    for i, name in enumerate(rest.names):
        kind = name.split(".")[0]
        r_rest = rest.matrices[i, :3, :3]
        if kind in _AMP:
            axes = normalize(rng.normal(size=3))
            sig = _smooth(rng, t, 3)
            aa = sig * np.radians(_AMP[kind])  # (T, 3) rotation vector, world axes mixed
            aa = aa + 0.3 * axes * sig[:, :1]
            ang = np.linalg.norm(aa, axis=-1)
            ax = aa / np.maximum(ang, 1e-12)[:, None]
            rot[:, i] = axis_angle_matrix(ax, ang)
        elif kind in _HINGE:
            lo, hi = np.radians(_HINGE[kind])
            d = r_rest[:, 1]
            bend = facing if kind == "Forearm" else -facing
            hinge_world = normalize(np.cross(d, bend))
            axis_local = r_rest.T @ hinge_world
            ang = lo + (hi - lo) * (0.5 + 0.5 * _smooth(rng, t, 1)[:, 0])
            rot[:, i] = axis_angle_matrix(np.broadcast_to(axis_local, (frames, 3)), ang)
    quats = matrix_to_quat(rot)
    locs = np.zeros((frames, b, 3))
    pelvis = rest.names.index("Pelvis")
    path = np.zeros((frames, 3))
    path[:, 1] = -speed * t  # walk along the facing (-Y)
    path[:, 0] = 0.1 * np.sin(0.5 * t)
    path[:, 2] = 0.03 * np.sin(2 * np.pi * 1.8 * t) - 0.02
    locs[:, pelvis] = path @ rest.matrices[pelvis, :3, :3]
    pose = forward_kinematics(rest, quats, locs)
    return joints_from_pose(rest, pose), quats


def joints_from_pose(rest, pose: np.ndarray) -> np.ndarray:
    """NTU joints ``(T, 25, 3)`` of the posed reference rig ``(T, B, 4, 4)``."""
    from .plan import make_plan
    from .preset import load_preset

    plan = make_plan(rest, load_preset("ntu25"))
    out = np.zeros((len(pose), len(NTU_JOINTS), 3))
    for j, (bone, frac) in plan.point_src.items():
        out[:, J[j]] = pose[:, bone, :3, 3] + pose[:, bone, :3, 1] * (frac * rest.lengths[bone])
    return out
