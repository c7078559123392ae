"""What a (rest pose, preset) pair fixes before any motion: chains, rest points and rest frames.

Everything here is per rig, computed once per :func:`rigs.retarget` call; the per-frame work is in
``solver.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linalg import frame, normalize
from .preset import Preset, PresetError
from .rest import RigRest
from .skeleton import NTU_JOINTS, ROLES, J, Role

UP = np.array([0.0, 0.0, 1.0])


@dataclass
class RolePlan:
    name: str
    role: Role
    chain: list[int]  # bone indices, parent first
    parent_slot: int  # slot (in the D table) of the chain's nearest mapped ancestor, 0 = identity
    slots: list[int]  # slots of the chain bones
    rest_frame: np.ndarray  # (3, 3) rest frame of the role (columns x, y, z)
    rest_dir: np.ndarray  # (3,) unit rest direction pivot -> b
    rest_vecs: np.ndarray  # (n, 3) rest vectors of the chain pieces (they sum to pivot -> b)
    rest_limb_normal: np.ndarray | None  # (3,) for limb roles


@dataclass
class Plan:
    rest: RigRest
    preset: Preset
    points: np.ndarray  # (25, 3) rest positions of the NTU joints on the rig (nan = unknown)
    point_src: dict  # joint -> (bone index, fraction)
    roles: list[RolePlan]  # in processing order (ancestors first)
    bone_slot: np.ndarray  # (B,) slot of the D table each bone takes its world rotation from
    n_slots: int
    root: int  # index of the bone that receives the translation
    facing: np.ndarray  # (3,) rest facing of the rig (horizontal, unit)
    leg_length: float  # rig thigh + shin length (armature units)
    trunk_length: float | None  # SpineBase -> SpineShoulder, only for rigs without legs
    floor: float  # rest z of the lowest foot point
    ground: float  # z that point has in contact frames (docs/RIGS.md)
    twist_slots: list  # (slot, role name, fraction) of the twist bones outside the chains

    @property
    def by_name(self) -> dict[str, RolePlan]:
        return {rp.name: rp for rp in self.roles}


def _point(rest: RigRest, bone: int, frac: float) -> np.ndarray:
    return rest.heads[bone] + frac * (rest.tails[bone] - rest.heads[bone])


def _derive_points(rest: RigRest, preset: Preset, idx: dict[str, int]) -> dict:
    src = {j: (idx[b], f) for j, (b, f) in preset.points.items() if b in idx}
    order = [r for r in ROLES if r in preset.roles]
    pelvis = preset.roles.get("pelvis")
    if pelvis:
        src.setdefault("SpineBase", (idx[pelvis[0]], 0.0))
    for r in order:  # a role's first bone head is its start joint ...
        if r != "pelvis":
            src.setdefault(ROLES[r].a, (idx[preset.roles[r][0]], 0.0))
    for r in order:  # ... and its last bone tail its end joint, unless another role starts there
        if r != "pelvis":
            src.setdefault(ROLES[r].b, (idx[preset.roles[r][-1]], 1.0))
    if not pelvis and "SpineBase" not in src and preset.root:
        src["SpineBase"] = (idx[preset.root], 0.0)
    return src


def facing_of(points: np.ndarray) -> np.ndarray:
    """Horizontal unit facing of NTU-25 points ``(25, 3)`` (hips, else shoulders, else -Y)."""
    left, right = points[J["HipLeft"]], points[J["HipRight"]]
    if not (np.isfinite(left).all() and np.isfinite(right).all()):
        left, right = points[J["ShoulderLeft"]], points[J["ShoulderRight"]]
    if not (np.isfinite(left).all() and np.isfinite(right).all()):
        return np.array([0.0, -1.0, 0.0])
    v = right - left  # left -> right rotated by +90° about Z
    f = np.array([-v[1], v[0], 0.0])
    n = np.linalg.norm(f)
    return f / n if n > 1e-9 else np.array([0.0, -1.0, 0.0])


def rest_reference(role: Role, points: np.ndarray, facing: np.ndarray, rest_dir: np.ndarray):
    """The rest twist reference of a role on the rig (a vector, not necessarily unit)."""
    kind = role.ref[0]
    if kind == "limb":
        bend = facing * role.ref[4]
        upper = points[J[role.ref[2]]] - points[J[role.ref[1]]]
        n = np.cross(upper, bend)
        if np.linalg.norm(n) < 1e-6 * max(np.linalg.norm(upper), 1e-12):
            n = np.cross(upper, UP)
        return normalize(n)
    p, q = points[J[role.ref[1]]], points[J[role.ref[2]]]
    v = q - p if (np.isfinite(p).all() and np.isfinite(q).all()) else np.full(3, np.nan)
    ok = np.isfinite(v).all() and np.linalg.norm(np.cross(normalize(v), rest_dir)) > 0.05
    if ok:
        return v
    # fallbacks: thumb forward (palm down), the body's up for trunk and clavicles, else facing
    if role.ref[2].startswith("Thumb") or role.ref[2].startswith("Knee"):
        cand = facing if role.ref[2].startswith("Thumb") else UP
    elif role.ref[1] == "SpineMid" or role.ref[1] == "SpineBase":
        cand = UP
    else:
        cand = np.cross(UP, facing) * (1 if role.ref[2].endswith("Left") else -1)
    if np.linalg.norm(np.cross(normalize(cand), rest_dir)) < 0.05:
        cand = facing
    return cand


def make_plan(rest: RigRest, preset: Preset) -> Plan:
    preset.validate(rest.names)
    idx = {n: i for i, n in enumerate(rest.names)}
    point_src = _derive_points(rest, preset, idx)
    points = np.full((len(NTU_JOINTS), 3), np.nan)
    for j, (b, f) in point_src.items():
        points[J[j]] = _point(rest, b, f)
    facing = facing_of(points)

    depth = {i: d for d, i in enumerate(rest.order())}
    present = sorted(preset.roles, key=lambda r: depth[idx[preset.roles[r][0]]])
    mapped = {idx[b]: None for r in present for b in preset.roles[r]}
    twist = {idx[b]: spec for b, spec in preset.twist.items() if b in idx and idx[b] not in mapped}
    mapped.update({b: None for b in twist})
    slot_of = {b: s + 1 for s, b in enumerate(mapped)}
    bone_slot = np.zeros(len(rest.names), dtype=np.int64)
    for i in rest.order():  # unmapped bones follow their nearest mapped ancestor
        p = rest.parents[i]
        bone_slot[i] = slot_of.get(i, bone_slot[p] if p >= 0 else 0)

    plans = []
    for r in present:
        role = ROLES[r]
        chain = [idx[b] for b in preset.roles[r]]
        if r == "pelvis":
            a, b = points[J["HipRight"]], points[J["HipLeft"]]
            if not (np.isfinite(a).all() and np.isfinite(b).all()):  # no legs: from the facing
                a = rest.heads[chain[0]]
                b = a + np.cross(UP, facing) * rest.lengths[chain[0]]
            pivot = a
        else:
            pivot, b = rest.heads[chain[0]], points[J[role.b]]
        seg = b - pivot
        if np.linalg.norm(seg) < 1e-9 * max(rest.lengths.max(), 1e-9):
            seg = rest.tails[chain[-1]] - rest.heads[chain[0]]
        rest_dir = normalize(seg)
        ref = rest_reference(role, points, facing, rest_dir)
        heads = [rest.heads[c] for c in chain] + [pivot + seg]
        vecs = np.diff(np.array(heads), axis=0) if r != "pelvis" else np.array([seg])
        p = rest.parents[chain[0]]
        plans.append(
            RolePlan(
                name=r,
                role=role,
                chain=chain,
                parent_slot=int(bone_slot[p]) if p >= 0 else 0,
                slots=[slot_of[c] for c in chain],
                rest_frame=frame(rest_dir, ref),
                rest_dir=rest_dir,
                rest_vecs=vecs,
                rest_limb_normal=normalize(ref) if role.ref[0] == "limb" else None,
            )
        )

    root = idx[preset.root] if preset.root else (plans[0].chain[0] if plans else 0)
    anc = rest.parents[root]
    while anc >= 0:
        if anc in slot_of:
            raise PresetError(
                f"preset {preset.name!r}: root bone {rest.names[root]!r} has a mapped ancestor "
                f"{rest.names[anc]!r}; the root must sit above every mapped bone"
            )
        anc = rest.parents[anc]

    legs = []
    for s in ("Left", "Right"):
        h, k, a = (points[J[f"{n}{s}"]] for n in ("Hip", "Knee", "Ankle"))
        if np.isfinite([h, k, a]).all():
            legs.append(np.linalg.norm(k - h) + np.linalg.norm(a - k))
    trunk = None
    if not legs:  # an upper-body rig: proportions from the trunk (SpineBase -> SpineShoulder)
        a, b = points[J["SpineBase"]], points[J["SpineShoulder"]]
        if np.isfinite([a, b]).all() and np.linalg.norm(b - a) > 0:
            trunk = float(np.linalg.norm(b - a))
    leg = float(np.mean(legs)) if legs else float(rest.lengths.sum() / 4)
    feet = points[[J[n] for n in ("AnkleLeft", "AnkleRight", "FootLeft", "FootRight")], 2]
    floor = float(np.nanmin(feet)) if np.isfinite(feet).any() else float(rest.heads[:, 2].min())
    # a rig standing on z = 0 keeps its rest foot heights; one whose rest pose hangs elsewhere
    # (a BVH import has the hips at the origin) is put on z = 0
    ground = floor if -0.05 * leg <= floor <= 0.15 * leg else 0.0
    return Plan(
        rest,
        preset,
        points,
        point_src,
        plans,
        bone_slot,
        len(mapped) + 1,
        root,
        facing,
        leg,
        trunk,
        floor,
        ground,
        [(slot_of[b], role, frac) for b, (role, frac) in twist.items()],
    )
