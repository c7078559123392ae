"""NTU RGB+D ``.skeleton`` text files: reader and (atomic) writer.

Layout: line 1 is the frame count; each frame has a line with its body count, then per body one
line of 10 body fields (``BODY_FIELDS``), a line with the joint count (25) and 25 lines of 12
joint fields (``JOINT_FIELDS``). Coordinates ``x y z`` are Kinect v2 camera space in metres, a
right-handed frame: x to the sensor's left, y up, z away from the sensor (so a performer facing
the sensor has ShoulderRight at larger x than ShoulderLeft); :func:`camera_to_world` maps them to
the project's Z-up world frame.

``depthX depthY`` and ``colorX colorY`` are pixel coordinates (origin top left, x to the right, y
down) in the Kinect's depth and colour images, which are horizontal mirror images of the scene.
Pixel x therefore grows with camera x, and pixel y shrinks with camera y:
``colorX ≈ cx + fx·x/z``, ``colorY ≈ cy − fy·y/z`` (:func:`camera_to_pixels`). NTU's own sample,
S001C001P001R001A001 SpineBase: x = +0.218 m at z = 3.79 m has colorX 1036 (> 960, the centre of
the 1920-pixel row) and depthX 277 (> 256).

In memory a file is ``list[Frame]`` with ``Frame = list[Body]`` (0 or more bodies per frame;
the authors' arrays keep M <= 2 of them, see :func:`to_array`).
"""

from __future__ import annotations

import numbers
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..atomic import atomic_write
from .errors import SkeletonFormatError

BODY_FIELDS = (
    "clippedEdges", "handLeftConfidence", "handLeftState", "handRightConfidence",
    "handRightState", "isRestricted", "leanX", "leanY", "trackingState",
)  # fmt: skip
JOINT_FIELDS = (
    "x", "y", "z", "depthX", "depthY", "colorX", "colorY",
    "orientationW", "orientationX", "orientationY", "orientationZ", "trackingState",
)  # fmt: skip
N_JOINTS = 25
MAX_BODIES = 6  # the most a Kinect v2 tracks
_INT_BODY = {0, 1, 2, 3, 4, 5, 8}  # BODY_FIELDS written as integers (all but leanX, leanY)


@dataclass
class Body:
    """One tracked body in one frame.

    :param joints: ``(25, 12)`` float64, columns ``JOINT_FIELDS`` (x y z in camera metres;
        depth/colour pixel coordinates; joint orientation quaternion w x y z; tracking state
        0 = not tracked, 1 = inferred, 2 = tracked)
    :param body_id: the tracking id (the same person keeps it across frames)
    :param info: ``(9,)`` float64, ``BODY_FIELDS`` (defaults: all 0 except trackingState 2)
    """

    joints: np.ndarray
    body_id: int = 0
    info: np.ndarray = field(default_factory=lambda: np.array([0.0] * 8 + [2.0]))


Frame = list[Body]


def body_from_xyz(xyz: np.ndarray, body_id: int = 0) -> Body:
    """A :class:`Body` from ``(25, 3)`` camera-space positions: identity orientation, tracked."""
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.shape != (N_JOINTS, 3):
        raise ValueError(f"expected (25, 3) joint positions, got {xyz.shape}")
    joints = np.zeros((N_JOINTS, 12))
    joints[:, :3] = xyz
    joints[:, 7] = 1.0
    joints[:, 11] = 2.0
    return Body(joints=joints, body_id=int(body_id))


def camera_to_world(xyz: np.ndarray) -> np.ndarray:
    """Kinect camera ``(x, y, z)`` -> world ``(-x, z, y)``: camera looks along +Y, Z up."""
    p = np.asarray(xyz, dtype=np.float64)
    return np.stack([-p[..., 0], p[..., 2], p[..., 1]], axis=-1)


def world_to_camera(xyz: np.ndarray) -> np.ndarray:
    """Inverse of :func:`camera_to_world`."""
    p = np.asarray(xyz, dtype=np.float64)
    return np.stack([-p[..., 0], p[..., 2], p[..., 1]], axis=-1)


def camera_to_pixels(xyz: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Kinect camera ``(..., 3)`` metres -> ``(..., 2)`` pixels of the Kinect's (mirrored) image,
    as NTU's depthX/depthY and colorX/colorY: ``(cx + fx·x/z, cy − fy·y/z)``.

    :param K: 3×3 pinhole intrinsics ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` of that image.
    """
    p = np.asarray(xyz, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    z = p[..., 2]
    z = np.where(np.abs(z) < 1e-9, 1e-9, z)
    return np.stack([K[0, 2] + K[0, 0] * p[..., 0] / z, K[1, 2] - K[1, 1] * p[..., 1] / z], axis=-1)


def to_array(frames: Sequence[Frame], max_bodies: int = 2) -> np.ndarray:
    """Camera-space ``(M, T, 25, 3)`` positions; bodies beyond ``max_bodies`` dropped, absent
    bodies zero (the authors' convention). Body slot = order of first appearance of its id."""
    ids: list[int] = []
    for fr in frames:
        for b in fr:
            if b.body_id not in ids:
                ids.append(b.body_id)
    out = np.zeros((max_bodies, len(frames), N_JOINTS, 3))
    for t, fr in enumerate(frames):
        for b in fr:
            m = ids.index(b.body_id)
            if m < max_bodies:
                out[m, t] = b.joints[:, :3]
    return out


class _Lines:
    def __init__(self, text: str, path: str):
        self.lines = text.split("\n")
        self.i = 0
        self.path = path

    def next(self, where: str, n: int | None = None) -> list[str]:
        while self.i < len(self.lines) and not self.lines[self.i].strip():
            self.i += 1
        if self.i >= len(self.lines):
            raise SkeletonFormatError(self.path, f"{where}, line {self.i + 1}", "file ends early")
        toks = self.lines[self.i].split()
        self.i += 1
        if n is not None and len(toks) != n:
            raise SkeletonFormatError(
                self.path, f"{where}, line {self.i}", f"{len(toks)} values, expected {n}"
            )
        return toks

    def count(self, where: str, what: str, limit: int) -> int:
        toks = self.next(where, 1)
        if not (toks[0].isascii() and toks[0].isdigit()) or int(toks[0]) > limit:
            raise SkeletonFormatError(
                self.path, f"{where}, line {self.i}", f"bad {what} {toks[0]!r}"
            )
        return int(toks[0])

    def floats(self, toks: list[str], where: str) -> np.ndarray:
        try:
            v = np.array([float(t) for t in toks])
        except ValueError:
            raise SkeletonFormatError(
                self.path, f"{where}, line {self.i}", "non-numeric value"
            ) from None
        if not np.isfinite(v).all():
            raise SkeletonFormatError(self.path, f"{where}, line {self.i}", "NaN or infinite value")
        return v


def parse_skeleton(text: str, path: str = "<string>") -> list[Frame]:
    """Parse ``.skeleton`` text; errors name the frame, body and line."""
    src = _Lines(text.replace("\r\n", "\n").replace("\r", "\n"), path)
    n_frames = src.count("header", "frame count", 10_000_000)
    frames: list[Frame] = []
    for t in range(n_frames):
        n_bodies = src.count(f"frame {t}", "body count", MAX_BODIES)
        bodies = []
        for m in range(n_bodies):
            where = f"frame {t}, body {m}"
            toks = src.next(where, 1 + len(BODY_FIELDS))
            if not re.fullmatch(r"-?[0-9]+", toks[0]):
                raise SkeletonFormatError(
                    path, f"{where}, line {src.i}", f"bad body id {toks[0]!r}"
                )
            info = src.floats(toks[1:], where)
            n_joints = src.count(where, "joint count", 1000)
            if n_joints != N_JOINTS:
                raise SkeletonFormatError(
                    path, f"{where}, line {src.i}", f"{n_joints} joints, expected {N_JOINTS}"
                )
            joints = np.empty((N_JOINTS, len(JOINT_FIELDS)))
            for j in range(N_JOINTS):
                joints[j] = src.floats(src.next(f"{where}, joint {j}", len(JOINT_FIELDS)), where)
            bodies.append(Body(joints=joints, body_id=int(toks[0]), info=info))
        frames.append(bodies)
    while src.i < len(src.lines) and not src.lines[src.i].strip():
        src.i += 1
    if src.i < len(src.lines):
        raise SkeletonFormatError(path, f"line {src.i + 1}", "text after the last frame")
    return frames


def read_skeleton(path: str | os.PathLike) -> list[Frame]:
    """Read an NTU RGB+D ``.skeleton`` file."""
    path = os.fspath(path)
    try:
        with open(path, encoding="ascii", newline=None) as f:
            text = f.read()
    except UnicodeDecodeError as e:
        raise SkeletonFormatError(path, None, f"not a text file: {e}") from None
    return parse_skeleton(text, path)


def _num(v: float, as_int: bool) -> str:
    return str(int(v)) if as_int else repr(float(v))


def format_skeleton(frames: Sequence[Frame], path: str = "<frames>") -> str:
    """The ``.skeleton`` text for ``frames``; validates every body first."""
    out = [str(len(frames))]
    for t, fr in enumerate(frames):
        if len(fr) > MAX_BODIES:
            raise SkeletonFormatError(path, f"frame {t}", f"{len(fr)} bodies, at most {MAX_BODIES}")
        out.append(str(len(fr)))
        for m, b in enumerate(fr):
            where = f"frame {t}, body {m}"
            joints = np.asarray(b.joints, dtype=np.float64)
            info = np.asarray(b.info, dtype=np.float64)
            if joints.shape != (N_JOINTS, len(JOINT_FIELDS)):
                raise SkeletonFormatError(path, where, f"joints {joints.shape}, expected (25, 12)")
            if info.shape != (len(BODY_FIELDS),):
                raise SkeletonFormatError(path, where, f"info {info.shape}, expected (9,)")
            if not (np.isfinite(joints).all() and np.isfinite(info).all()):
                raise SkeletonFormatError(path, where, "NaN or infinite value")
            ints = np.concatenate([info[sorted(_INT_BODY)], joints[:, 11]])
            if not (ints == np.round(ints)).all():
                raise SkeletonFormatError(
                    path, where, "states and tracking states must be integers"
                )
            bid = b.body_id
            if isinstance(bid, bool) or not (
                isinstance(bid, numbers.Integral)
                or (isinstance(bid, numbers.Real) and float(bid).is_integer())
            ):
                raise SkeletonFormatError(
                    path, where, f"body id must be an integer, got {b.body_id!r}"
                )
            fields = [str(int(b.body_id))]
            fields += [_num(v, k in _INT_BODY) for k, v in enumerate(info.tolist())]
            out.append(" ".join(fields))
            out.append(str(N_JOINTS))
            for row in joints.tolist():
                out.append(" ".join([repr(v) for v in row[:11]] + [str(int(row[11]))]))
    return "\n".join(out) + "\n"


def write_skeleton(path: str | os.PathLike, frames: Sequence[Frame]) -> None:
    """Write ``frames`` (``list[list[Body]]``) as a ``.skeleton`` file, atomically.

    Integer fields (body id, states, tracking states) are written as integers, the rest with the
    shortest text that reads back to the same float64.
    """
    text = format_skeleton(frames, os.fspath(path))
    atomic_write(path, lambda f: f.write(text), mode="w")
