"""The world rotation table of a retarget and what follows from it.

``table`` ``(T, S, 3, 3)`` holds one world rotation per slot of a :class:`~rigs.plan.Plan` (a
role's chain bones and its twist bones). The solver fills it; the foot lock (``contact``) edits it
and reads the posed bone heads and NTU points back.
"""

from __future__ import annotations

import numpy as np

from .linalg import axis_angle_matrix, mv, rotation_power, swing, twist_angle
from .plan import Plan, RolePlan
from .skeleton import NTU_JOINTS, J


def distribute(rp: RolePlan, parent_d: np.ndarray, dr: np.ndarray, table: np.ndarray) -> None:
    """Write the chain's world rotations into ``table`` (the last bone gets ``dr``)."""
    n = len(rp.chain)
    if n == 1 or rp.name == "pelvis":
        table[:, rp.slots] = dr[:, None]
        return
    rel = np.swapaxes(parent_d, -1, -2) @ dr
    ws = np.arange(1, n + 1) / n
    if rp.role.mode == "twist":
        tau = twist_angle(rel, rp.rest_dir)
        for k, slot in enumerate(rp.slots):
            table[:, slot] = dr @ axis_angle_matrix(rp.rest_dir, -(1 - ws[k]) * tau)
        return
    parts = [parent_d @ rotation_power(rel, w) for w in ws[:-1]] + [dr]
    chord = sum(mv(p, v) for p, v in zip(parts, rp.rest_vecs))
    fix = swing(chord, mv(dr, rp.rest_vecs.sum(axis=0)))
    for slot, p in zip(rp.slots, parts):
        table[:, slot] = fix @ p


def bone_heads(plan: Plan, table: np.ndarray, root_head: np.ndarray) -> np.ndarray:
    """Posed heads ``(T, B, 3)``; ``root_head`` ``(T, 3)`` is the root bone's posed head."""
    rest = plan.rest
    heads = np.empty((len(table), len(rest.names), 3))
    for i in rest.order():
        p = rest.parents[i]
        if i == plan.root:
            heads[:, i] = root_head
        elif p < 0:
            heads[:, i] = rest.heads[i]
        else:
            v = rest.heads[i] - rest.heads[p]
            heads[:, i] = heads[:, p] + mv(table[:, plan.bone_slot[p]], v)
    return heads


def rig_points(plan: Plan, table: np.ndarray, heads: np.ndarray) -> np.ndarray:
    """Posed NTU joint points on the rig ``(T, 25, 3)`` (nan where the rig has none)."""
    rest = plan.rest
    pts = np.full((len(table), len(NTU_JOINTS), 3), np.nan)
    for j, (b, f) in plan.point_src.items():
        v = f * (rest.tails[b] - rest.heads[b])
        pts[:, J[j]] = heads[:, b] + mv(table[:, plan.bone_slot[b]], v)
    return pts
