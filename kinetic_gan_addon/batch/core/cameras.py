"""Camera placement, intrinsics and projection (numpy only), in the OpenCV convention.

Conventions (also in docs/BATCH.md):

- ``K`` is the 3×3 OpenCV intrinsic matrix for a ``W×H`` image with square pixels and the
  principal point at the image centre: ``fx = fy = focal_mm / sensor_width_mm · W``,
  ``cx = W/2 − 0.5``, ``cy = H/2 − 0.5``. Pixel ``(u, v)`` has its origin at the *centre* of the
  top-left pixel, ``u`` to the right, ``v`` down (OpenCV); the image spans ``[−0.5, W−0.5]``.
- The extrinsic ``E`` is the 4×4 world→camera matrix ``[R | t]`` of the OpenCV camera frame:
  ``x`` right, ``y`` down, ``z`` forward (the viewing direction). A world point ``p`` (metres,
  Blender's Z-up world) maps to ``c = R p + t`` and to pixels ``u = fx cx/cz + cx`` etc.
- Blender's camera looks along its −Z with +Y up, so its ``matrix_world`` is
  ``inv(E) @ diag(1, −1, −1, 1)``.
"""

import math

import numpy as np

_CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])


def intrinsics(focal_mm: float, sensor_mm: float, width: int, height: int) -> np.ndarray:
    """(3, 3) OpenCV ``K`` for a horizontal sensor fit."""
    f = focal_mm / sensor_mm * width
    return np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])


def look_at(target, azimuth_deg: float, elevation_deg: float, distance: float) -> np.ndarray:
    """(4, 4) world→camera OpenCV extrinsic of a camera ``distance`` m from ``target``.

    Azimuth 0 puts the camera on +Y of the target (in front of a character facing +Y); positive
    azimuth turns it counter-clockwise seen from above. Elevation is the angle above the horizon.
    """
    target = np.asarray(target, dtype=np.float64)
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    offset = np.array([-math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
    position = target + distance * offset
    forward = -offset
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rot = np.stack([right, down, forward])  # rows: camera axes in world coordinates
    ext = np.eye(4)
    ext[:3, :3] = rot
    ext[:3, 3] = -rot @ position
    return ext


SHAKE_RATIOS = (1.0, 1.31, 0.77)  # pan, tilt, roll frequencies relative to shake_hz


def camera_path(target, azimuth_deg: float, elevation_deg: float, distance: float, frames: int,
                fps: float, orbit_deg: float = 0.0, dolly: float = 0.0, shake_deg: float = 0.0,
                shake_hz: float = 1.0, shake_phase=(0.0, 0.0, 0.0)) -> np.ndarray:  # fmt: skip
    """``(frames, 4, 4)`` world→camera extrinsics of a camera that may move over the clip.

    Frame ``t`` of ``T`` is at ``s = t / (T − 1) − 0.5`` (−0.5 … 0.5): the camera stands at
    azimuth ``azimuth + orbit · s`` and distance ``distance + dolly · s`` (:func:`look_at`), so
    the middle frame is the static camera's view. Handheld shake then turns the camera about its
    own axes, by ``shake · sin(2π f_k t / fps + φ_k)`` degrees for pan (about y), tilt (about x)
    and roll (about z), ``f_k = shake_hz ·`` :data:`SHAKE_RATIOS`; its position does not move.
    All zero gives the static camera in every frame.
    """
    t = np.arange(frames, dtype=np.float64)
    s = t / (frames - 1) - 0.5 if frames > 1 else np.zeros(1)
    if not (orbit_deg or dolly):
        ext = np.repeat(look_at(target, azimuth_deg, elevation_deg, distance)[None], frames, 0)
    else:
        ext = np.stack([look_at(target, azimuth_deg + orbit_deg * si, elevation_deg,
                                distance + dolly * si) for si in s])  # fmt: skip
    if shake_deg:
        amp = math.radians(shake_deg)
        pan, tilt, roll = (
            amp * np.sin(2 * math.pi * shake_hz * k * t / fps + ph)
            for k, ph in zip(SHAKE_RATIOS, shake_phase)
        )
        position = -np.einsum("tji,tj->ti", ext[:, :3, :3], ext[:, :3, 3])
        shaken = _rot("z", roll) @ _rot("x", tilt) @ _rot("y", pan) @ ext[:, :3, :3]
        ext[:, :3, :3] = shaken
        ext[:, :3, 3] = -np.einsum("tij,tj->ti", shaken, position)
    return ext


def _rot(axis: str, angle: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` rotations by ``angle (T,)`` rad about a camera axis."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(angle), np.zeros_like(angle)
    rows = {
        "x": [[o, z, z], [z, c, -s], [z, s, c]],
        "y": [[c, z, s], [z, o, z], [-s, z, c]],
        "z": [[c, -s, z], [s, c, z], [z, z, o]],
    }[axis]
    return np.moveaxis(np.array(rows), (0, 1), (1, 2))


def blender_matrix_world(extrinsic: np.ndarray) -> np.ndarray:
    """(4, 4) Blender camera ``matrix_world`` for an OpenCV world→camera extrinsic."""
    return np.linalg.inv(extrinsic) @ _CV_TO_BLENDER


def to_camera(points: np.ndarray, extrinsic: np.ndarray) -> np.ndarray:
    """(..., 3) world points → (..., 3) OpenCV camera coordinates; a per-frame ``extrinsic``
    ``(T, 4, 4)`` applies frame by frame to ``points (T, V, 3)``."""
    if extrinsic.ndim == 3:
        return np.einsum("tij,tvj->tvi", extrinsic[:, :3, :3], points) + extrinsic[:, None, :3, 3]
    return points @ extrinsic[:3, :3].T + extrinsic[:3, 3]


def opencv_to_kinect(cam: np.ndarray) -> np.ndarray:
    """(..., 3) OpenCV camera coordinates → Kinect camera space ``(−x, −y, z)``: right-handed,
    x to the camera's left, y up, z forward (NTU's ``.skeleton`` x y z)."""
    cam = np.asarray(cam, dtype=np.float64)
    return np.stack([-cam[..., 0], -cam[..., 1], cam[..., 2]], axis=-1)


def project(points: np.ndarray, K: np.ndarray, extrinsic: np.ndarray, width: int, height: int):
    """Project world points.

    :param points: (T, V, 3) world metres.
    :param extrinsic: (4, 4), or (T, 4, 4) one per frame.
    :returns: ``(uv, in_frame, cam)``: (T, V, 2) pixels (OpenCV), (T, V) bool — in front of the
        camera and inside the image —, and (T, V, 3) camera coordinates.
    """
    cam = to_camera(np.asarray(points, dtype=np.float64), extrinsic)
    z = cam[..., 2]
    safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
    u = K[0, 0] * cam[..., 0] / safe + K[0, 2]
    v = K[1, 1] * cam[..., 1] / safe + K[1, 2]
    uv = np.stack([u, v], axis=-1)
    in_frame = (z > 0) & (u >= -0.5) & (u <= width - 0.5) & (v >= -0.5) & (v <= height - 0.5)
    return uv, in_frame, cam
