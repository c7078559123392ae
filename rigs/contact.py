"""Foot contacts: detection on the source, root height correction and two-bone leg IK.

Contacts are frames where a foot's lowest joint (ankle or toe) is near the ground and slow. In
contact frames the root is lowered or raised so the lower contact foot's sole touches the ground
(``z = ground``), and each contact foot's ankle is held at the mean position of its contact run
(blended in and out over a few frames outside the run) by a two-bone IK on thigh and shin that
keeps the leg's plane; the foot keeps its world orientation. Skating is the mean horizontal
ankle speed over contact frames, in source metres per second.
"""

from __future__ import annotations

import numpy as np

from .linalg import frame, normalize
from .skeleton import J
from .table import bone_heads, distribute, rig_points

HEIGHT = 0.06  # m above the ground (scaled by leg length / 0.85 m)
SPEED = 0.30  # m/s
RAMP_S = 0.15  # blend in/out time
MIN_RUN = 3  # frames


def source_leg_length(x: np.ndarray) -> float:
    legs = []
    for s in ("Left", "Right"):
        h, k, a = x[:, J[f"Hip{s}"]], x[:, J[f"Knee{s}"]], x[:, J[f"Ankle{s}"]]
        legs.append(np.linalg.norm(k - h, axis=-1) + np.linalg.norm(a - k, axis=-1))
    return float(np.median(np.concatenate(legs)))


def source_trunk_length(x: np.ndarray) -> float:
    return float(
        np.median(np.linalg.norm(x[:, J["SpineShoulder"]] - x[:, J["SpineBase"]], axis=-1))
    )


def source_ground(x: np.ndarray) -> float:
    """Floor height of the source: a low percentile of the lowest foot joint per frame."""
    feet = x[:, [J["AnkleLeft"], J["FootLeft"], J["AnkleRight"], J["FootRight"]], 2]
    return float(np.percentile(feet.min(axis=1), 2))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) of the runs of True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]


def detect_contacts(x: np.ndarray, g_src: float, fps: float, leg: float) -> np.ndarray:
    """``(T, 2)`` bool contact per frame for the left and right foot."""
    k = leg / 0.85
    out = np.zeros((len(x), 2), dtype=bool)
    for f, s in enumerate(("Left", "Right")):
        a, toe = x[:, J[f"Ankle{s}"]], x[:, J[f"Foot{s}"]]
        low = np.minimum(a[:, 2], toe[:, 2]) - g_src
        mid = 0.5 * (a + toe)[:, :2]
        v = np.zeros(len(x))
        if len(x) > 1:  # the slower of the steps into and out of each frame
            step = np.linalg.norm(np.diff(mid, axis=0), axis=-1) * fps
            v[0], v[-1] = step[0], step[-1]
            v[1:-1] = np.minimum(step[:-1], step[1:])
        c = (low < HEIGHT * k) & (v < SPEED * k)
        starts, ends = _runs(c)
        for a0, e0 in zip(starts, ends):
            if e0 - a0 < MIN_RUN:
                c[a0:e0] = False
        out[:, f] = c
    return out


def skating(pos: np.ndarray, contact: np.ndarray, fps: float) -> float:
    """Mean horizontal speed ``pos`` ``(T, 3)`` over consecutive contact frames."""
    both = contact[1:] & contact[:-1]
    if not both.any():
        return 0.0
    step = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=-1)[both]
    return float(step.mean() * fps)


def _lock_targets(ankle: np.ndarray, c: np.ndarray, ramp: int):
    """Locked ankle xy per frame and the blend weight ``(T,)``."""
    t = len(ankle)
    target = ankle[:, :2].copy()
    weight = np.zeros(t)
    starts, ends = _runs(c)
    for a0, e0 in zip(starts, ends):
        xy = ankle[a0:e0, :2].mean(axis=0)
        lo, hi = max(a0 - ramp, 0), min(e0 + ramp, t)
        idx = np.arange(lo, hi)
        dist = np.maximum(np.maximum(a0 - idx, idx - (e0 - 1)), 0)
        w = 1.0 - dist / (ramp + 1.0)
        w = w * w * (3 - 2 * w)
        take = w > weight[lo:hi]
        weight[lo:hi] = np.where(take, w, weight[lo:hi])
        target[lo:hi] = np.where(take[:, None], xy, target[lo:hi])
    return target, weight


def two_bone_ik(hip, target, l1, l2, normal):
    """Knee positions ``(T, 3)`` putting the ankle at ``target``; ``normal`` = leg plane normal."""
    v = target - hip
    dist = np.linalg.norm(v, axis=-1)
    dist_c = np.clip(dist, abs(l1 - l2) + 1e-6 * (l1 + l2), (l1 + l2) * (1 - 1e-6))
    u = v / np.maximum(dist, 1e-12)[:, None]
    a = (l1 * l1 - l2 * l2 + dist_c * dist_c) / (2 * dist_c)
    b = np.sqrt(np.maximum(l1 * l1 - a * a, 0.0))
    side = normalize(np.cross(u, normal))
    knee = hip + u * a[:, None] + side * b[:, None]
    ankle = hip + u * dist_c[:, None]
    return knee, ankle


def lock_feet(plan, x, table, refs, root_head, s, g_src, fps):
    """Apply contacts to the world rotation table; returns (table, root_head, report)."""
    leg_src = source_leg_length(x)
    c = detect_contacts(x, g_src, fps, leg_src)
    heads = bone_heads(plan, table, root_head)
    pts = rig_points(plan, table, heads)
    report = {"contact_frames": [int(c[:, 0].sum()), int(c[:, 1].sum())]}
    sides = [("Left", "L", 0), ("Right", "R", 1)]
    have = [
        (side, short, f)
        for side, short, f in sides
        if f"thigh.{short}" in plan.preset.roles and f"shin.{short}" in plan.preset.roles
    ]
    src_sk = [skating(x[:, J[f"Ankle{sd}"]], c[:, f], fps) for sd, _, f in sides]
    report["foot_skate_source"] = float(np.mean(src_sk))
    if not have:  # no legs on the rig: nothing to lock
        return table, root_head, report
    before = [skating(pts[:, J[f"Ankle{sd}"]] / s, c[:, f], fps) for sd, _, f in sides]
    report["foot_skate_before"] = float(np.mean(before))

    # root height: the lower contact foot's sole on the ground
    sole = np.full((len(x), 2), np.inf)
    for side, _, f in have:
        a_rest = plan.points[J[f"Ankle{side}"], 2] - plan.floor
        toe_rest = plan.points[J[f"Foot{side}"], 2] - plan.floor
        h = pts[:, J[f"Ankle{side}"], 2] - a_rest - plan.ground
        if np.isfinite(toe_rest):
            h = np.minimum(h, pts[:, J[f"Foot{side}"], 2] - toe_rest - plan.ground)
        sole[:, f] = np.where(c[:, f], h, np.inf)
    low = sole.min(axis=1)
    known = np.isfinite(low)
    dz = np.zeros(len(x))
    if known.any():
        frames = np.arange(len(x))
        dz = np.interp(frames, frames[known], -low[known])
    root_head = root_head + dz[:, None] * [0.0, 0.0, 1.0]
    pts = pts + dz[:, None, None] * [0.0, 0.0, 1.0]
    report["root_height_correction_max"] = float(np.abs(dz).max() / s)

    ramp = max(1, int(round(RAMP_S * fps)))
    by_name = {rp.name: rp for rp in plan.roles}
    after = list(before)
    for side, short, f in have:
        hip, knee, ankle = (pts[:, J[f"{n}{side}"]] for n in ("Hip", "Knee", "Ankle"))
        xy, w = _lock_targets(ankle, c[:, f], ramp)
        if not w.any():
            continue
        goal = ankle.copy()
        goal[:, :2] = w[:, None] * xy + (1 - w[:, None]) * ankle[:, :2]
        pr = plan.points
        l1 = float(np.linalg.norm(pr[J[f"Knee{side}"]] - pr[J[f"Hip{side}"]]))
        l2 = float(np.linalg.norm(pr[J[f"Ankle{side}"]] - pr[J[f"Knee{side}"]]))
        thigh, shin = by_name[f"thigh.{short}"], by_name[f"shin.{short}"]
        normal = normalize(refs[thigh.name])
        new_knee, new_ankle = two_bone_ik(hip, goal, l1, l2, normal)
        sel = w > 0
        for rp, d in ((thigh, new_knee - hip), (shin, new_ankle - new_knee)):
            sub = table[sel]
            dr = frame(d[sel], refs[rp.name][sel]) @ rp.rest_frame.T
            distribute(rp, sub[:, rp.parent_slot], dr, sub)
            table[sel] = sub
        pos = ankle.copy()
        pos[sel] = new_ankle[sel]
        after[f] = skating(pos / s, c[:, f], fps)
    report["foot_skate_after"] = float(np.mean(after))
    return table, root_head, report
