"""Pose the reference mannequin so that its bones sit exactly on a clip's joints (numpy only).

Retargeting keeps the rig's bone lengths, so a rendered body would drift from the labelled
joints. For the reference rig the batch renderer instead moves every bone onto its NTU segment:
the bone's head goes to the segment's first joint, it is rotated onto the segment and scaled
uniformly by the segment's length change, so the rendered mannequin matches ``joints3d.npy``
exactly, frame by frame. Torso, clavicle and foot bones take their twist from a second
direction (hip line, shoulder line, spine, shin); the other limbs use the smallest swing from
the rest pose (their boxes are square, so twist does not show).

Blender's pose rule for bones that inherit rotation and scale is
``P_b = P_p · R_p⁻¹ · R_b · B_b`` (``R``: rest ``matrix_local``; ``B``: local basis from
``location``, ``rotation_quaternion`` and ``scale``); :func:`local_channels` inverts it.
"""

import numpy as np

from ...deps import rigs

# bone: (head joint, tail joint, twist reference (from, to) or None)
_SIDE = {}
for _s, _side in (("L", "Left"), ("R", "Right")):
    _SIDE.update(
        {
            f"Clavicle.{_s}": ("SpineShoulder", f"Shoulder{_side}", ("SpineMid", "SpineShoulder")),
            f"UpperArm.{_s}": (f"Shoulder{_side}", f"Elbow{_side}", None),
            f"Forearm.{_s}": (f"Elbow{_side}", f"Wrist{_side}", None),
            f"Hand.{_s}": (f"Wrist{_side}", f"Hand{_side}", None),
            f"HandTip.{_s}": (f"Hand{_side}", f"HandTip{_side}", None),
            f"Thumb.{_s}": (f"Wrist{_side}", f"Thumb{_side}", None),
            f"Thigh.{_s}": (f"Hip{_side}", f"Knee{_side}", None),
            f"Shin.{_s}": (f"Knee{_side}", f"Ankle{_side}", None),
            f"Foot.{_s}": (f"Ankle{_side}", f"Foot{_side}", (f"Knee{_side}", f"Ankle{_side}")),
        }
    )
HIPS = ("HipRight", "HipLeft")
SHOULDERS = ("ShoulderRight", "ShoulderLeft")
SEGMENTS = {
    "Pelvis": ("SpineBase", "SpineMid", HIPS),
    "Spine": ("SpineBase", "SpineMid", HIPS),
    "Chest": ("SpineMid", "SpineShoulder", SHOULDERS),
    "Neck": ("SpineShoulder", "Neck", SHOULDERS),
    "Head": ("Neck", "Head", SHOULDERS),
    **_SIDE,
}


def rest_joints(bone_names, rest: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """(25, 3) NTU joint positions of the rig at rest (armature space), read off its bones."""
    index = {n: i for i, n in enumerate(bone_names)}
    joints = np.full((len(rigs.NTU_JOINTS), 3), np.nan)
    for bone, (a, b, _) in SEGMENTS.items():
        if bone == "Pelvis":  # its tail is not on a joint
            continue
        i = index[bone]
        joints[rigs.J[a]] = rest[i, :3, 3]
        joints[rigs.J[b]] = rest[i, :3, 3] + rest[i, :3, 1] * lengths[i]
    if np.isnan(joints).any():
        missing = [n for n, j in zip(rigs.NTU_JOINTS, joints, strict=True) if np.isnan(j).any()]
        raise ValueError(f"the rig does not place joints {missing}")
    return joints


def _frames(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """(..., 3, 3) orthonormal frames, columns (y = primary, x ⟂ in the primary/secondary plane)."""
    y = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    z = np.cross(secondary, y)
    z = z / np.maximum(np.linalg.norm(z, axis=-1, keepdims=True), 1e-12)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def _swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, 3, 3) smallest rotations taking unit vector ``a`` (3,) onto unit vectors ``b`` (T, 3)."""
    v = np.cross(a, b)
    c = b @ a
    k = np.zeros((len(b), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    factor = (1.0 / np.maximum(1.0 + c, 1e-9))[:, None, None]
    out = np.eye(3) + k + k @ k * factor
    flip = c < -1 + 1e-9  # opposite: half a turn about an axis perpendicular to a
    if flip.any():
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        out[flip] = 2 * np.outer(axis, axis) - np.eye(3)
    return out


def target_pose(
    bone_names, rest: np.ndarray, lengths: np.ndarray, joints: np.ndarray
) -> np.ndarray:
    """(T, B, 4, 4) armature-space pose matrices putting each bone on its segment of ``joints``.

    :param joints: (T, 25, 3) NTU joints in armature space.
    """
    joints = np.asarray(joints, dtype=np.float64)
    rest_j = rest_joints(bone_names, rest, lengths)
    n_t = joints.shape[0]
    pose = np.zeros((n_t, len(bone_names), 4, 4))
    pose[:, :, 3, 3] = 1.0
    J = rigs.J
    for i, bone in enumerate(bone_names):
        a, b, ref = SEGMENTS[bone]
        d_rest = rest_j[J[b]] - rest_j[J[a]]
        d = joints[:, J[b]] - joints[:, J[a]]
        length = np.linalg.norm(d, axis=-1)
        scale = np.maximum(length, 1e-6) / np.linalg.norm(d_rest)
        if ref is None:
            rot = _swing(d_rest / np.linalg.norm(d_rest), d / np.maximum(length, 1e-9)[:, None])
        else:
            r_rest = rest_j[J[ref[1]]] - rest_j[J[ref[0]]]
            r = joints[:, J[ref[1]]] - joints[:, J[ref[0]]]
            rot = _frames(d, r) @ _frames(d_rest, r_rest).T
        offset = rest[i, :3, 3] - rest_j[J[a]]  # zero for every bone of the reference rig
        pose[:, i, :3, :3] = rot @ rest[i, :3, :3] * scale[:, None, None]
        pose[:, i, :3, 3] = joints[:, J[a]] + scale[:, None] * (rot @ offset)
    return pose


def local_channels(rest: np.ndarray, parents, pose: np.ndarray):
    """``pose_bone.location`` (T, B, 3), ``rotation_quaternion`` (T, B, 4) w x y z and uniform
    ``scale`` (T, B) that produce armature-space ``pose`` (T, B, 4, 4) (similarity transforms)."""
    n_t, n_b = pose.shape[:2]
    loc = np.zeros((n_t, n_b, 3))
    quat = np.zeros((n_t, n_b, 4))
    scale = np.ones((n_t, n_b))
    for b in range(n_b):
        p = parents[b]
        left = np.linalg.inv(rest[b])
        if p >= 0:
            left = left @ rest[p] @ np.linalg.inv(pose[:, p])
        basis = left @ pose[:, b]
        s = np.cbrt(np.linalg.det(basis[:, :3, :3]))
        loc[:, b] = basis[:, :3, 3]
        scale[:, b] = s
        quat[:, b] = rigs.matrix_to_quat(basis[:, :3, :3] / s[:, None, None])
    return loc, rigs.continuous_quats(quat), scale


def forward(rest: np.ndarray, parents, loc, quat, scale) -> np.ndarray:
    """(T, B, 4, 4) pose matrices from local channels with Blender's rule (for checks)."""
    n_t, n_b = quat.shape[:2]
    out = np.zeros((n_t, n_b, 4, 4))
    for b in range(n_b):
        basis = np.zeros((n_t, 4, 4))
        basis[:, :3, :3] = rigs.quat_to_matrix(quat[:, b]) * scale[:, b, None, None]
        basis[:, :3, 3] = loc[:, b]
        basis[:, 3, 3] = 1.0
        p = parents[b]
        base = rest[b] if p < 0 else out[:, p] @ np.linalg.inv(rest[p]) @ rest[b]
        out[:, b] = base @ basis
    return out
