"""NTU-25 joint positions -> local bone rotations of any armature (vectorised over frames).

For every role the world rotation ``D = F_pose @ F_rest.T`` turns the rig's rest frame of the
segment (aim + twist reference measured on the rig) into the source's frame in that frame. A
chain of bones on one role shares ``D`` (``"bend"``: the whole rotation, spine-like; ``"twist"``:
only the twist, collinear twist bones), unmapped bones keep their rest pose relative to their
parent, and each bone's local rotation is ``R_b^T D_parent^T D_b R_b`` (``R`` = rest rotation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import contact
from .linalg import (
    axis_angle_matrix,
    continuous_quats,
    frame,
    matrix_to_quat,
    mv,
    mvt,
    normalize,
    swing,
    twist_angle,
    wrap_angle,
)
from .plan import Plan, RolePlan, facing_of, make_plan
from .preset import Preset, load_preset
from .rest import RigRest
from .skeleton import NTU_JOINTS, J
from .table import distribute

FOREARM_TWIST = 0.5  # share of the hand's twist the forearm takes


BEND_LO, BEND_HI = np.sin(np.radians(10.0)), np.sin(np.radians(40.0))


@dataclass
class RetargetResult:
    """Output of :func:`retarget`.

    ``rotations`` ``(T, B, 4)``: ``pose_bone.rotation_quaternion`` (w, x, y, z) for every bone
    of ``bones`` (identity for bones that keep their rest pose); ``root_location`` ``(T, 3)``:
    ``pose_bone.location`` of ``root_bone`` (its own rest frame, armature units).
    """

    bones: list[str]
    rotations: np.ndarray
    root_location: np.ndarray
    root_bone: str
    report: dict = field(default_factory=dict)
    world_rotations: np.ndarray | None = None  # (T, B, 3, 3) armature-space D per bone


def gaussian_filter_time(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian filter along axis 0 (edges reflected); ``sigma`` in frames."""
    if sigma < 0 or not np.isfinite(sigma):
        raise ValueError(f"smooth must be a non-negative number of frames, got {sigma!r}")
    r = int(np.ceil(3 * sigma))
    if r == 0 or len(x) < 2:
        return x
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.pad(x, [(r, r)] + [(0, 0)] * (x.ndim - 1), mode="reflect" if len(x) > r else "edge")
    out = np.zeros_like(x)
    for i, w in enumerate(k):
        out += w * pad[i : i + len(x)]
    return out


def check_joints(joints) -> np.ndarray:
    x = np.asarray(joints, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (len(NTU_JOINTS), 3):
        raise ValueError(f"joints must have shape (T, 25, 3), got {x.shape}")
    bad = ~np.isfinite(x).all(axis=(1, 2))
    if bad.any():
        raise ValueError(f"joints are not finite at frames {np.nonzero(bad)[0][:10].tolist()}")
    if len(x) == 0:
        raise ValueError("joints has no frames")
    return x


def _ref(rp: RolePlan, x: np.ndarray, d: np.ndarray, parent_d: np.ndarray) -> np.ndarray:
    """Posed twist reference ``(T, 3)`` of a role from source joints ``x`` ``(T, 25, 3)``."""
    ref = rp.role.ref
    if ref[0] == "vec":
        return x[:, J[ref[2]]] - x[:, J[ref[1]]]
    s, m, e = x[:, J[ref[1]]], x[:, J[ref[2]]], x[:, J[ref[3]]]
    upper, lower = m - s, e - m
    n = np.cross(upper, lower)
    sin_bend = np.linalg.norm(n, axis=-1) / np.maximum(
        np.linalg.norm(upper, axis=-1) * np.linalg.norm(lower, axis=-1), 1e-12
    )
    # The limb plane is undefined when the limb is straight. The base is the rest normal carried
    # by the parent and the smallest swing onto the segment; the plane's twist about the segment
    # relative to that base is measured where the limb is bent and interpolated over time where
    # it is (nearly) straight, so the twist never jumps.
    carried_dir = mv(parent_d, rp.rest_dir)
    carried_normal = mv(parent_d, rp.rest_limb_normal)
    base = mvt(swing(carried_dir, d), carried_normal)
    axis = normalize(d)
    nn = normalize(n)
    phi_obs = np.arctan2(np.sum(axis * np.cross(base, nn), -1), np.sum(base * nn, -1))
    w = np.clip((sin_bend - BEND_LO) / (BEND_HI - BEND_LO), 0.0, 1.0)
    w = w * w * (3 - 2 * w)
    sure = w > 0.5
    if sure.any():
        frames = np.arange(len(x))
        phi_fill = np.interp(frames, frames[sure], np.unwrap(phi_obs[sure]))
    else:
        phi_fill = np.zeros(len(x))
    phi = phi_fill + w * wrap_angle(phi_obs - phi_fill)
    return mvt(axis_angle_matrix(axis, _smooth(np.unwrap(phi))), base)


def _smooth(a: np.ndarray) -> np.ndarray:
    """Light temporal smoothing (1-2-1 kernel, edges kept): the limb plane is noisy at small
    bends (and in generated motion)."""
    if len(a) < 3:
        return a
    out = a.copy()
    out[1:-1] = 0.25 * a[:-2] + 0.5 * a[1:-1] + 0.25 * a[2:]
    return out


def _hand_twist(plan: Plan, rp: RolePlan, x: np.ndarray, d: np.ndarray, dr: np.ndarray):
    """Share the forearm's twist halfway between the elbow plane and the hand."""
    hand = plan.by_name.get("hand." + rp.name[-1])
    if hand is None:
        return dr
    d_hand = frame(x[:, J[hand.role.b]] - x[:, J[hand.role.a]], _ref(hand, x, None, None))
    d_hand = d_hand @ hand.rest_frame.T
    carried = swing(mv(d_hand, rp.rest_dir), d) @ d_hand
    axis = normalize(d)
    tau = twist_angle(carried @ np.swapaxes(dr, -1, -2), axis)
    # sin keeps the share continuous where the twist wraps at ±180° (there it is ambiguous)
    return axis_angle_matrix(axis, FOREARM_TWIST * np.sin(tau)) @ dr


def solve_world(plan: Plan, x: np.ndarray) -> tuple[np.ndarray, dict]:
    """World rotations ``(T, S, 3, 3)`` per D-table slot (slot 0 = identity) and limb refs."""
    t = len(x)
    table = np.empty((t, plan.n_slots, 3, 3))
    table[:, 0] = np.eye(3)
    refs = {}
    limb_cache = {}
    for rp in plan.roles:
        role = rp.role
        parent_d = table[:, rp.parent_slot]
        d = x[:, J[role.b]] - x[:, J[role.a]]
        if role.ref[0] == "limb":
            key = role.ref[1:4]
            if key not in limb_cache:
                limb_cache[key] = _ref(rp, x, d, parent_d)
            r = limb_cache[key]
        else:
            r = _ref(rp, x, d, parent_d)
        refs[rp.name] = r
        dr = frame(d, r) @ rp.rest_frame.T
        if rp.name.startswith("forearm."):
            dr = _hand_twist(plan, rp, x, d, dr)
        distribute(rp, parent_d, dr, table)
    by_name = plan.by_name
    for slot, role, frac in plan.twist_slots:
        rp = by_name[role]
        last = table[:, rp.slots[-1]]
        tau = twist_angle(np.swapaxes(table[:, rp.parent_slot], -1, -2) @ last, rp.rest_dir)
        table[:, slot] = last @ axis_angle_matrix(rp.rest_dir, -(1 - frac) * tau)
    return table, refs


def local_rotations(plan: Plan, table: np.ndarray) -> np.ndarray:
    """Pose-bone quaternions ``(T, B, 4)`` from the world rotation table."""
    rest = plan.rest
    rot = rest.matrices[:, :3, :3]  # (B, 3, 3)
    par_slot = np.where(rest.parents >= 0, plan.bone_slot[np.maximum(rest.parents, 0)], 0)
    moving = np.nonzero(plan.bone_slot != par_slot)[0]  # the others keep their rest pose
    d_b = table[:, plan.bone_slot[moving]]
    d_p = table[:, par_slot[moving]]
    r = rot[moving]
    m = np.swapaxes(r, -1, -2) @ (np.swapaxes(d_p, -1, -2) @ d_b) @ r
    q = np.zeros((len(table), len(rest.names), 4))
    q[..., 0] = 1.0
    q[:, moving] = continuous_quats(matrix_to_quat(m))
    return q


def turn_to_face(x: np.ndarray, facing: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotate joints ``(T, 25, 3)`` about the vertical through the first frame's SpineBase so the
    first frame faces ``facing`` (horizontal); returns the turned joints and the angle (rad)."""
    have = facing_of(x[0])
    turn = float(wrap_angle(np.arctan2(facing[1], facing[0]) - np.arctan2(have[1], have[0])))
    rot = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), turn)
    pivot = np.array([x[0, J["SpineBase"], 0], x[0, J["SpineBase"], 1], 0.0])
    return (x - pivot) @ rot.T + pivot, turn


def retarget(
    joints,
    rest: RigRest,
    preset: Preset | str,
    root_motion: bool = True,
    in_place: bool = False,
    foot_lock: bool = True,
    scale="auto",
    fps: float = 30.0,
    armature_matrix=None,
    smooth: float = 0.0,
    face_rig: bool = False,
) -> RetargetResult:
    """Retarget NTU-25 joint positions onto an armature.

    :param joints: ``(T, 25, 3)`` metres, Z up, in the armature's space (world space when the
        armature object has no transform).
    :param rest: the target's rest pose.
    :param preset: a :class:`Preset` (``load_preset`` / ``auto_map``) or a preset name or path.
    :param root_motion: move the root bone along the source's pelvis path.
    :param in_place: remove the horizontal part of the root motion (keep the vertical).
    :param foot_lock: detect foot contacts and remove sliding (root height and leg IK).
    :param scale: ``"auto"`` (target leg length / source leg length) or a number: armature units
        per source metre for the root path (``report["scale"]`` is in world units).
    :param fps: frame rate of ``joints`` (contact speed threshold and skating in m/s).
    :param armature_matrix: the armature object's ``matrix_world`` when it is not identity
        (e.g. an FBX import: Y-up bone data under a 90° X rotation and 0.01 scale); ``joints``
        are then world space. Rotations and ``root_location`` stay in the bones' local frames.
    :param smooth: Gaussian filter width (sigma, frames) applied to the joints before solving;
        0 = none. Short segments (head, hands) turn position noise into rotation jitter.
    :param face_rig: first turn the clip about the vertical through its first pelvis position so
        that its first frame faces the way the rig faces at rest (``report["facing_turn_deg"]``).
    """
    x = check_joints(joints)
    if smooth:
        x = gaussian_filter_time(x, float(smooth))
    unit = 1.0
    if armature_matrix is not None:
        rest, unit = rest.transformed(armature_matrix)
    plan = make_plan(rest, load_preset(preset))
    turn = 0.0
    if face_rig:
        x, turn = turn_to_face(x, plan.facing)
    table, refs = solve_world(plan, x)

    src_leg = contact.source_leg_length(x)
    ratio = plan.leg_length / src_leg
    if plan.trunk_length is not None:
        ratio = plan.trunk_length / contact.source_trunk_length(x)
    s = ratio if scale == "auto" else float(scale) * unit
    if not np.isfinite(s) or s <= 0:
        raise ValueError(f"scale must be a positive number or 'auto', got {scale!r}")
    g_src = contact.source_ground(x)
    target = s * (x[:, J["SpineBase"]] - [0.0, 0.0, g_src]) + [0.0, 0.0, plan.ground]
    sb_rest = plan.points[J["SpineBase"]]
    if not np.isfinite(sb_rest).all():
        sb_rest = plan.rest.heads[plan.root]
    if in_place or not root_motion:
        target[:, :2] = sb_rest[:2]
    if not root_motion:
        target[:, 2] = sb_rest[2]
    root_d = table[:, plan.bone_slot[plan.root]]
    root_head = target + mv(root_d, plan.rest.heads[plan.root] - sb_rest)

    report = {"scale": s, "source_leg_length": src_leg, "target_leg_length": plan.leg_length}
    report["frames"] = len(x)
    report["facing_turn_deg"] = float(np.degrees(turn))
    report["mapped_bones"] = int(sum(len(rp.chain) for rp in plan.roles))
    report["unmapped_roles"] = [
        r for r in ("pelvis", "spine", "chest") if r not in plan.preset.roles
    ]
    if foot_lock and root_motion:
        table, root_head, lock_report = contact.lock_feet(
            plan, x, table, refs, root_head, s, g_src, fps
        )
        report.update(lock_report)
    rot_root = plan.rest.matrices[plan.root, :3, :3]
    loc = (root_head - plan.rest.heads[plan.root]) @ rot_root / unit  # R^T v per frame
    if not root_motion:
        loc[:] = 0.0
    quats = local_rotations(plan, table)
    world = table[:, plan.bone_slot]
    return RetargetResult(
        list(plan.rest.names), quats, loc, plan.rest.names[plan.root], report, world
    )


def retarget_plan(rest: RigRest, preset) -> Plan:
    """The precomputed rig analysis (rest points, chains) used by :func:`retarget`."""
    return make_plan(rest, load_preset(preset))
