"""Armature rest poses and forward kinematics (numpy; Blender's bone conventions).

A bone's rest matrix is Blender's ``bone.matrix_local``: a 4x4 armature-space matrix whose
translation is the bone's head, whose Y axis points along the bone (head -> tail) and whose X/Z
axes carry the bone roll. A pose bone's armature-space matrix is

    pose[b] = pose[parent] @ inv(rest[parent]) @ rest[b] @ basis[b]
    basis[b] = Translation(location) @ Rotation(rotation_quaternion)

(``pose[b] = rest[b] @ basis[b]`` for a bone without parent), which is what Blender evaluates
with ``inherit_rotation`` on and no constraints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .linalg import axis_angle_matrix, normalize, quat_to_matrix


class RigError(ValueError):
    """Bad rest-pose input; the message names the bone or field."""


def bone_matrix(head, tail, roll) -> np.ndarray:
    """Blender's rest matrix ``(..., 4, 4)`` of bones given head, tail ``(..., 3)`` and roll (rad).

    Same construction as Blender's ``vec_roll_to_mat3``: the smallest rotation taking +Y onto the
    bone direction, then the roll about the bone axis.
    """
    head = np.asarray(head, dtype=np.float64)
    tail = np.asarray(tail, dtype=np.float64)
    roll = np.asarray(roll, dtype=np.float64)
    n = normalize(tail - head)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    theta = 1.0 + y
    theta_alt = x * x + z * z
    theta = np.where(theta <= 6.1e-3, theta_alt * 0.5 + theta_alt * theta_alt * 0.125, theta)
    theta = np.maximum(theta, 1e-30)
    b = np.empty(n.shape[:-1] + (3, 3))
    b[..., 0, 0] = 1 - x * x / theta
    b[..., 1, 0] = -x
    b[..., 2, 0] = -x * z / theta
    b[..., :, 1] = n
    b[..., 0, 2] = -x * z / theta
    b[..., 1, 2] = -z
    b[..., 2, 2] = 1 - z * z / theta
    down = (1.0 + y <= 6.1e-3) & (theta_alt <= 2.5e-4**2)
    b = np.where(down[..., None, None], np.diag([-1.0, -1.0, 1.0]), b)
    r = axis_angle_matrix(b[..., :, 1], roll) @ b
    m = np.zeros(n.shape[:-1] + (4, 4))
    m[..., :3, :3] = r
    m[..., :3, 3] = head
    m[..., 3, 3] = 1.0
    return m


@dataclass
class RigRest:
    """Rest pose of an armature: bone names, parents, rest matrices and lengths.

    :param names: bone names ``(B,)``.
    :param parents: parent index per bone, ``-1`` for a root.
    :param matrices: ``(B, 4, 4)`` armature-space rest matrices (``bone.matrix_local``).
    :param lengths: ``(B,)`` bone lengths (``bone.length``), armature units.
    """

    names: list[str]
    parents: np.ndarray
    matrices: np.ndarray
    lengths: np.ndarray

    @classmethod
    def from_arrays(
        cls,
        bone_names: Sequence[str],
        parents: Sequence,
        rest_matrices,
        lengths=None,
        tails=None,
    ) -> RigRest:
        """Build a rest pose from Blender-style data.

        :param bone_names: ``B`` unique names.
        :param parents: ``B`` parents, each an index (``-1`` / ``None`` for a root) or a name
            (``None`` / ``""`` for a root).
        :param rest_matrices: ``(B, 4, 4)`` ``bone.matrix_local`` (a rotation part with scale is
            re-orthonormalised).
        :param lengths: optional ``(B,)`` ``bone.length``.
        :param tails: optional ``(B, 3)`` armature-space tails (``bone.tail_local``); used for
            lengths when ``lengths`` is not given.
        Without either, a bone's length is the distance to its first child's head (or its
        parent's length for a leaf).
        """
        names = [str(n) for n in bone_names]
        b = len(names)
        seen, dup = set(), []
        for n in names:
            if n in seen:
                dup.append(n)
            seen.add(n)
        if dup:
            raise RigError(f"duplicate bone names: {', '.join(sorted(set(dup)))}")
        if len(parents) != b:
            raise RigError(f"parents has {len(parents)} entries for {b} bones")
        index = {n: i for i, n in enumerate(names)}
        par = np.empty(b, dtype=np.int64)
        for i, p in enumerate(parents):
            if p is None or p == "" or (isinstance(p, int | np.integer) and p < 0):
                par[i] = -1
            elif isinstance(p, str):
                if p not in index:
                    raise RigError(f"bone {names[i]!r}: parent {p!r} is not a bone of the rig")
                par[i] = index[p]
            else:
                if not 0 <= int(p) < b:
                    raise RigError(f"bone {names[i]!r}: parent index {p} out of range")
                par[i] = int(p)
        mats = np.array(rest_matrices, dtype=np.float64)
        if mats.shape != (b, 4, 4):
            raise RigError(f"rest_matrices has shape {mats.shape}, expected ({b}, 4, 4)")
        bad = [names[i] for i in np.nonzero(~np.isfinite(mats).all(axis=(1, 2)))[0]]
        if bad:
            raise RigError(f"rest matrices of bones {', '.join(bad)} are not finite")
        u, _, vt = np.linalg.svd(mats[:, :3, :3])
        mats[:, :3, :3] = u @ vt
        _check_acyclic(names, par)
        if lengths is not None:
            lens = np.asarray(lengths, dtype=np.float64).reshape(b)
        elif tails is not None:
            lens = np.linalg.norm(np.asarray(tails, dtype=np.float64) - mats[:, :3, 3], axis=-1)
        else:
            lens = _guess_lengths(mats[:, :3, 3], par)
        return cls(names, par, mats, lens)

    @classmethod
    def from_heads_tails(cls, bone_names, parents, heads, tails, rolls=None) -> RigRest:
        """Rest pose from edit-bone data: heads, tails ``(B, 3)`` and rolls ``(B,)`` radians."""
        heads = np.asarray(heads, dtype=np.float64)
        tails = np.asarray(tails, dtype=np.float64)
        rolls = np.zeros(len(heads)) if rolls is None else np.asarray(rolls, dtype=np.float64)
        return cls.from_arrays(bone_names, parents, bone_matrix(heads, tails, rolls), tails=tails)

    @property
    def heads(self) -> np.ndarray:
        return self.matrices[:, :3, 3]

    @property
    def tails(self) -> np.ndarray:
        return self.heads + self.matrices[:, :3, 1] * self.lengths[:, None]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise RigError(f"bone {name!r} is not in the rig") from None

    def order(self) -> list[int]:
        """Bone indices, parents before children."""
        depth = np.zeros(len(self.names), dtype=np.int64)
        for i in range(len(self.names)):
            p, d = self.parents[i], 0
            while p >= 0:
                d += 1
                p = self.parents[p]
            depth[i] = d
        return [int(i) for i in np.argsort(depth, kind="stable")]

    def scaled(self, factor: float) -> RigRest:
        """The same rig with every length and head position multiplied by ``factor``."""
        m = self.matrices.copy()
        m[:, :3, 3] *= factor
        return RigRest(list(self.names), self.parents.copy(), m, self.lengths * factor)

    def transformed(self, matrix) -> tuple[RigRest, float]:
        """The rest pose in world space under an object matrix (rotation, uniform scale,
        translation: ``obj.matrix_world``); returns it and the scale."""
        a = np.asarray(matrix, dtype=np.float64)
        if a.shape != (4, 4) or not np.isfinite(a).all():
            raise RigError(f"armature_matrix must be a finite 4x4 matrix, got shape {a.shape}")
        lin = a[:3, :3]
        s = np.cbrt(np.linalg.det(lin))
        if not s > 0 or not np.allclose(lin.T @ lin, s * s * np.eye(3), atol=1e-6 * s * s):
            raise RigError(
                "armature_matrix must be a rotation with uniform positive scale (no shear or "
                "mirroring); apply the object's scale in Blender first"
            )
        q = lin / s
        m = self.matrices.copy()
        m[:, :3, :3] = q @ m[:, :3, :3]
        m[:, :3, 3] = self.heads @ lin.T + a[:3, 3]
        return RigRest(list(self.names), self.parents.copy(), m, self.lengths * s), float(s)


def _check_acyclic(names, par):
    for i in range(len(names)):
        p, steps = par[i], 0
        while p >= 0:
            steps += 1
            if steps > len(names):
                raise RigError(f"bone {names[i]!r}: the parent chain loops")
            p = par[p]


def _guess_lengths(heads, par):
    b = len(heads)
    lens = np.full(b, np.nan)
    for i in range(b):
        kids = np.nonzero(par == i)[0]
        for k in kids:
            d = np.linalg.norm(heads[k] - heads[i])
            if d > 1e-6:
                lens[i] = d
                break
    for i in range(b):
        if np.isnan(lens[i]):
            p = par[i]
            lens[i] = lens[p] if p >= 0 and np.isfinite(lens[p]) else 0.1
    return lens


def forward_kinematics(rest: RigRest, rotations, locations=None) -> np.ndarray:
    """Armature-space pose matrices ``(T, B, 4, 4)``.

    :param rotations: ``(T, B, 4)`` local quaternions (w, x, y, z), ``pose_bone.rotation_quaternion``.
    :param locations: optional ``(T, B, 3)`` ``pose_bone.location`` (each in its bone's rest frame).
    """
    rot = quat_to_matrix(np.asarray(rotations, dtype=np.float64))
    t, b = rot.shape[:2]
    basis = np.zeros((t, b, 4, 4))
    basis[:, :, :3, :3] = rot
    basis[:, :, 3, 3] = 1.0
    if locations is not None:
        basis[:, :, :3, 3] = locations
    rest_m = rest.matrices
    inv_rest = np.linalg.inv(rest_m)
    pose = np.empty((t, b, 4, 4))
    for i in rest.order():
        p = rest.parents[i]
        if p < 0:
            pose[:, i] = rest_m[i] @ basis[:, i]
        else:
            pose[:, i] = pose[:, p] @ (inv_rest[p] @ rest_m[i]) @ basis[:, i]
    return pose


def pose_heads_tails(rest: RigRest, rotations, root_location=None, root_bone=None):
    """World (armature-space) heads and tails ``(T, B, 3)`` of a retargeted pose.

    :param root_location: optional ``(T, 3)`` ``pose_bone.location`` of ``root_bone``.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    locs = None
    if root_location is not None:
        locs = np.zeros(rotations.shape[:2] + (3,))
        locs[:, rest.index(root_bone)] = root_location
    pose = forward_kinematics(rest, rotations, locs)
    heads = pose[:, :, :3, 3]
    tails = heads + pose[:, :, :3, 1] * rest.lengths[None, :, None]
    return heads, tails
