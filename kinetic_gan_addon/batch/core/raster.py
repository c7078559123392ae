"""Depth, object index and joint visibility from a scene's triangles (numpy only, no bpy).

The batch renderer's extra label channels (``[outputs] masks``, ``depth``, ``visibility``) come
from here, the same for every engine: the stage hands over the evaluated triangles of what the
camera can see (the deformed body or user character, the floor, occluders) in world metres, and
:func:`rasterize` z-buffers them at the pixel centres of the OpenCV convention of
:mod:`.cameras` (pixel ``(u, v)`` is the point ``u, v`` itself; the image spans
``[-0.5, W - 0.5]``). A render samples the same centres, so the mask is the silhouette a render
shows, to within the renderer's own edge rule.

- depth: ``(H, W)`` float32 metres along the optical axis (the camera's ``z``, like Blender's Z
  pass and the depth maps used with ``K``), ``inf`` where no surface is;
- index: ``(H, W)`` int32, the triangle's object id (0 where no surface is);
- :func:`joint_visibility`: one code per joint (:data:`OUTSIDE`, :data:`VISIBLE`,
  :data:`SELF_OCCLUDED`, :data:`OCCLUDED`) by testing the joint against the depth at its pixel.

Triangles that cross the near plane are clipped against it, so a floor that reaches behind the
camera is drawn to the image's bottom edge.
"""

from __future__ import annotations

import numpy as np

OUTSIDE, VISIBLE, SELF_OCCLUDED, OCCLUDED = 0, 1, 2, 3
VISIBILITY_CODES = {
    OUTSIDE: "outside the image or behind the camera",
    VISIBLE: "visible",
    SELF_OCCLUDED: "hidden by the person's own body",
    OCCLUDED: "hidden by another object",
}
NEAR = 0.01  # metres: the near clipping plane
_CHUNK = 65_536  # pixel candidates per step: its arrays stay in the CPU cache (2.4x faster than 2M)


def _clip_near(tri: np.ndarray, ids: np.ndarray, near: float):
    """Triangles ``(F, 3, 3)`` in camera coordinates, clipped against ``z = near``."""
    inside = tri[..., 2] >= near
    n_in = inside.sum(axis=1)
    keep_tri, keep_ids = [tri[n_in == 3]], [ids[n_in == 3]]
    for f in np.flatnonzero((n_in == 1) | (n_in == 2)):
        poly = []
        for k in range(3):
            a, b = tri[f, k], tri[f, (k + 1) % 3]
            if a[2] >= near:
                poly.append(a)
            if (a[2] >= near) != (b[2] >= near):
                s = (near - a[2]) / (b[2] - a[2])
                poly.append(a + s * (b - a))
        for k in range(1, len(poly) - 1):  # a fan: 1 triangle from 3 points, 2 from 4
            keep_tri.append(np.stack([poly[0], poly[k], poly[k + 1]])[None])
            keep_ids.append(ids[f : f + 1])
    return np.concatenate(keep_tri), np.concatenate(keep_ids)


def rasterize(
    cam_tris: np.ndarray, ids: np.ndarray, K: np.ndarray, width: int, height: int,
    near: float = NEAR,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Z-buffer triangles at pixel centres.

    :param cam_tris: ``(F, 3, 3)`` triangle corners in OpenCV camera coordinates (metres).
    :param ids: ``(F,)`` positive object id of each triangle.
    :returns: ``depth (H, W)`` float32 (``inf``: nothing) and ``index (H, W)`` int32 (0: nothing).
    """
    depth = np.full(width * height, np.inf)
    index = np.zeros(width * height, np.int32)
    tri, tid = _clip_near(np.asarray(cam_tris, np.float64), np.asarray(ids, np.int32), near)
    if not len(tri):
        return depth.reshape(height, width).astype(np.float32), index.reshape(height, width)
    z = tri[..., 2]  # (F, 3); float64 throughout: a floor clipped at the near plane spans 1/z
    u = K[0, 0] * tri[..., 0] / z + K[0, 2]  # from 100 to 0.02, which float32 cannot interpolate
    v = K[1, 1] * tri[..., 1] / z + K[1, 2]
    x0 = np.clip(np.ceil(u.min(1)), 0, width).astype(np.int64)
    x1 = np.clip(np.floor(u.max(1)), -1, width - 1).astype(np.int64)
    y0 = np.clip(np.ceil(v.min(1)), 0, height).astype(np.int64)
    y1 = np.clip(np.floor(v.max(1)), -1, height - 1).astype(np.int64)
    area = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (u[:, 2] - u[:, 0]) * (v[:, 1] - v[:, 0])
    bw, bh = x1 - x0 + 1, y1 - y0 + 1
    faces = np.flatnonzero((bw > 0) & (bh > 0) & (np.abs(area) > 1e-12))
    # Per triangle, the barycentric weights l0, l1 of a pixel and its 1/z are affine in (u, v):
    # l = a·u + b·v + c. Nine coefficients a row, gathered once per pixel candidate.
    (u0, u1, u2), (v0, v1, v2) = u[faces].T, v[faces].T
    iz0, iz1, iz2 = (1.0 / z[faces]).T
    inv = 1.0 / area[faces]
    a0, b0, c0 = (v1 - v2) * inv, (u2 - u1) * inv, (u1 * v2 - u2 * v1) * inv
    a1, b1, c1 = (v2 - v0) * inv, (u0 - u2) * inv, (u2 * v0 - u0 * v2) * inv
    d0, d1 = iz0 - iz2, iz1 - iz2
    coef = np.stack([a0, b0, c0, a1, b1, c1, a0 * d0 + a1 * d1, b0 * d0 + b1 * d1,
                     c0 * d0 + c1 * d1 + iz2], axis=1)  # fmt: skip
    counts = (bw * bh)[faces]
    ends = np.cumsum(counts)
    start = 0
    while start < len(faces):
        stop = int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK, "right"))
        stop = max(stop, start + 1)
        c = counts[start:stop]
        rep = np.repeat(np.arange(start, stop), c)
        k = np.arange(len(rep)) - np.repeat(np.cumsum(c) - c, c)
        f = faces[rep]
        py, px = np.divmod(k, bw[f])
        px += x0[f]
        py += y0[f]
        g = coef[rep]
        l0 = g[:, 0] * px + g[:, 1] * py + g[:, 2]
        l1 = g[:, 3] * px + g[:, 4] * py + g[:, 5]
        hit = np.flatnonzero((l0 >= 0) & (l1 >= 0) & (l0 + l1 <= 1))
        g, px, py = g[hit], px[hit], py[hit]
        d = 1.0 / (g[:, 6] * px + g[:, 7] * py + g[:, 8])
        pid = py * width + px
        np.minimum.at(depth, pid, d)  # the nearest surface of each pixel
        won = d == depth[pid]  # (of equal depths, the last triangle's id stays)
        index[pid[won]] = tid[f[hit[won]]]
        start = stop
    return depth.reshape(height, width).astype(np.float32), index.reshape(height, width)


def joint_visibility(
    uv: np.ndarray, cam_z: np.ndarray, depth: np.ndarray, index: np.ndarray, person: int,
    radius: np.ndarray | float,
) -> np.ndarray:  # fmt: skip
    """One visibility code per joint of one frame.

    A joint lies inside its body part, whose front surface is about ``radius`` (metres, per
    joint or one value) nearer to the camera. At the joint's pixel, the nearest surface decides:
    the person's own, no more than ``radius`` in front of the joint: :data:`VISIBLE`; the
    person's, further in front: :data:`SELF_OCCLUDED`; another object's, in front of the joint:
    :data:`OCCLUDED`; nothing, or a surface behind the joint: :data:`VISIBLE`. Joints behind the
    camera or outside the image are :data:`OUTSIDE`.

    :param uv: ``(V, 2)`` pixels (OpenCV); :param cam_z: ``(V,)`` camera ``z`` of the joints.
    """
    h, w = depth.shape
    radius = np.broadcast_to(np.asarray(radius, np.float64), cam_z.shape)
    px, py = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    inside = (cam_z > NEAR) & (px >= 0) & (px < w) & (py >= 0) & (py < h)
    codes = np.full(len(cam_z), OUTSIDE, np.uint8)
    i = np.flatnonzero(inside)
    d, who = depth[py[i], px[i]], index[py[i], px[i]]
    codes[i] = VISIBLE
    codes[i[(who == person) & (d < cam_z[i] - radius[i])]] = SELF_OCCLUDED
    codes[i[(who != person) & (who != 0) & (d < cam_z[i])]] = OCCLUDED
    return codes


def depth_to_png16(depth: np.ndarray) -> np.ndarray:
    """Metres → ``(H, W)`` uint16 millimetres for a 16-bit PNG; 0 where no surface is (or it is
    more than 65.534 m away)."""
    mm = np.where(np.isfinite(depth), np.rint(depth * 1000.0), 0.0)
    return np.where(mm > 65534, 0, mm).astype(np.uint16)
