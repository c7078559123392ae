"""CMU clips in the cgspeed "Daz-friendly" BVH release -> NTU RGB+D 25 joints; other humanoid
skeletons through ``humanoid.py`` (:func:`read_clip` picks the one that applies).

The Daz mapping (docs/DATA.md has the table with the reason for each row):

- 21 NTU joints are Daz joint origins (e.g. ``ElbowLeft`` <- ``lForeArm``, ``FootLeft`` <- the
  ``lFoot`` end site, i.e. the toe);
- ``SpineMid`` is the midpoint of ``abdomen`` and ``chest`` (the middle of that bone);
- ``Head`` is a point in the ``head`` joint's frame, at the eyes' height on the neck axis;
- ``HandTip*`` and ``Thumb*`` are the middle-finger and thumb tips with the fingers straight, as
  points in the hand's frame: CMU never captured fingers, so their channels are ignored.
"""

from __future__ import annotations

import os

import numpy as np

from .bvh import Bvh, forward_kinematics, read_bvh
from .errors import BvhError
from .humanoid import (
    SkeletonMap,
    check_size,
    match_skeleton,
    matched_to_ntu25,
    starts_at_rest,
    up_rotation,
)
from .ntu25 import JOINTS as NTU_JOINTS
from .resample import resample

DAZ_SCALE = 0.01  # centimetres -> metres
TPOSE_FRAMES = 1  # the converter's T-pose at frame 0
# The converter also blends from its T-pose into the capture over the next frames: in every clip
# the largest joint step among frames 1-5 is several times the clip's median step; from frame 6
# on it is normal. These frames are not motion either.
BLEND_FRAMES = 5
LEAD_IN_FRAMES = TPOSE_FRAMES + BLEND_FRAMES

# NTU joint -> Daz joint whose origin it is
DIRECT = {
    "SpineBase": "hip",
    "Neck": "head",
    "ShoulderLeft": "lShldr",
    "ElbowLeft": "lForeArm",
    "WristLeft": "lHand",
    "HandLeft": "lMid1",
    "ShoulderRight": "rShldr",
    "ElbowRight": "rForeArm",
    "WristRight": "rHand",
    "HandRight": "rMid1",
    "HipLeft": "lThigh",
    "KneeLeft": "lShin",
    "AnkleLeft": "lFoot",
    "FootLeft": "lFoot_end",
    "HipRight": "rThigh",
    "KneeRight": "rShin",
    "AnkleRight": "rFoot",
    "FootRight": "rFoot_end",
    "SpineShoulder": "neck",
}
# NTU joint -> (Daz joints averaged)
MIDPOINT = {"SpineMid": ("abdomen", "chest")}
# NTU joint -> (frame joint, chain of Daz rest offsets summed in that frame); see _local_points
FINGER_TIPS = {
    "HandTipLeft": ("lHand", ("lMid1", "lMid2", "lMid2_end")),
    "ThumbLeft": ("lHand", ("lThumb1", "lThumb2", "lThumb2_end")),
    "HandTipRight": ("rHand", ("rMid1", "rMid2", "rMid2_end")),
    "ThumbRight": ("rHand", ("rThumb1", "rThumb2", "rThumb2_end")),
}
HEAD = ("head", ("leftEye", "rightEye"))  # frame joint, joints whose mean height is used


def _local_points(bvh: Bvh) -> tuple[list[str], list[tuple[int, tuple[float, float, float]]]]:
    names, points = [], []
    for ntu, (frame, chain) in FINGER_TIPS.items():
        off = sum(bvh.offsets[bvh.index(j)] for j in chain)
        names.append(ntu)
        points.append((bvh.index(frame), tuple(float(v) for v in off)))
    frame, eyes = HEAD
    eye = np.mean([bvh.offsets[bvh.index(e)] for e in eyes], axis=0)
    names.append("Head")
    points.append((bvh.index(frame), (float(eye[0]), float(eye[1]), 0.0)))
    return names, points


def daz_to_ntu25(bvh: Bvh, frames: slice | np.ndarray | None = None) -> np.ndarray:
    """NTU-25 joints ``(F, 25, 3)`` (metres, Z up) for the selected frames of a Daz BVH."""
    try:
        extra_names, extra = _local_points(bvh)
        direct = {k: bvh.index(v) for k, v in DIRECT.items()}
        mid = {k: [bvh.index(j) for j in v] for k, v in MIDPOINT.items()}
    except KeyError as e:
        raise BvhError(bvh.path, None, f"not the Daz skeleton ({e.args[0]})") from None
    used = list(direct.values()) + [j for v in mid.values() for j in v]
    pos = forward_kinematics(bvh, frames=frames, scale=DAZ_SCALE, local_points=extra, nodes=used)
    n_nodes = len(bvh.names)
    out = np.empty((pos.shape[0], len(NTU_JOINTS), 3))
    for i, name in enumerate(NTU_JOINTS):
        if name in direct:
            out[:, i] = pos[:, direct[name]]
        elif name in mid:
            out[:, i] = pos[:, mid[name]].mean(axis=1)
        else:
            out[:, i] = pos[:, n_nodes + extra_names.index(name)]
    return out


def is_daz(bvh: Bvh) -> bool:
    """Whether the skeleton has every joint the Daz table names (then that table is used)."""
    have = set(bvh.names)
    need = set(DIRECT.values()) | {j for v in MIDPOINT.values() for j in v} | {HEAD[0], *HEAD[1]}
    need |= {j for frame, chain in FINGER_TIPS.values() for j in (frame, *chain)}
    return need <= have


DAZ_MAP = SkeletonMap(
    kind="daz",
    how="Daz CMU table (joint names), Y up, centimetres",
    scale=DAZ_SCALE,
    units="cm",
    up="+Y",
    rotation=up_rotation("+Y"),
    rest_height=float("nan"),
)


def skeleton_map(bvh: Bvh, units: str | None = None) -> SkeletonMap:
    """The Daz table for the Daz skeleton (centimetres whatever ``units`` says), else the
    humanoid matcher's map (``humanoid.py``; ``units`` as there)."""
    check_size(bvh)
    if is_daz(bvh):
        return DAZ_MAP
    return match_skeleton(bvh, units=units)


def read_clip(
    path: str | os.PathLike,
    source_fps: float,
    target_fps: float = 30.0,
    units: str | None = None,
) -> tuple[np.ndarray, SkeletonMap]:
    """One clip as NTU-25 joints ``(T, 25, 3)`` (metres, Z up, ``target_fps``) and how its
    skeleton was mapped.

    :param source_fps: the clip's true frame rate (the ``fps`` column of ``labels.csv``; the salsa
        headers say 120 but the takes are 60 fps)
    :param units: the file unit for a skeleton that is not the Daz one (``None``: detected)

    The Daz files lose the converter's T-pose frame 0 and its blend into the capture
    (``LEAD_IN_FRAMES`` in all). Another skeleton loses the same frames when its frame 0 is its
    rest pose (``humanoid.starts_at_rest``, as the cgspeed releases write it), none otherwise.
    """
    bvh = read_bvh(path)
    smap = skeleton_map(bvh, units)
    if smap.kind == "daz":
        lead = LEAD_IN_FRAMES
    else:
        lead = LEAD_IN_FRAMES if starts_at_rest(bvh, smap) else 0
    if bvh.n_frames <= lead:
        after = f" after the {lead}-frame lead-in" if lead else ""
        raise BvhError(bvh.path, None, f"no frames{after}")
    frames = slice(lead, None)
    if smap.kind == "daz":
        joints = daz_to_ntu25(bvh, frames=frames)
    else:
        joints = matched_to_ntu25(bvh, smap, frames=frames)
    return resample(joints, source_fps, target_fps), smap


def clip_to_ntu25(
    path: str | os.PathLike, source_fps: float, target_fps: float = 30.0
) -> np.ndarray:
    """One clip as NTU-25 joint positions ``(T, 25, 3)`` float64, metres, Z up, ``target_fps``
    (:func:`read_clip` without the skeleton map)."""
    return read_clip(path, source_fps, target_fps)[0]
