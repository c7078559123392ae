"""Any humanoid BVH skeleton -> NTU-25 joints, through the rig matcher of ``rigs`` (numpy only).

The Daz skeleton of the CMU release has its own table (``cmu.py``); every other skeleton is
mapped here (docs/DATA.md, "Other skeletons", has the rules with their reasons):

1. **Bones** are the BVH joints: head = the joint's rest position (OFFSETs summed), tail = its
   End Site, else its one child, else the mean of its children (as Blender's BVH importer).
2. **Roles** (pelvis, spine, chest, neck, head, clavicle, upper arm, forearm, hand, thigh, shin,
   foot) come from ``rigs.auto_map`` on that rest pose: topology and geometry first, names only
   break ties. The **up axis** is the first of +Y, +Z, -Y, -Z, +X, -X along which the matcher
   finds an upright biped (legs pointing down to a floor, spine within 45° of up).
3. **Units** from the rest height (the skeleton's extent along up): the unit of :data:`UNITS`
   that makes it closest to :data:`TYPICAL_HEIGHT`, refused outside :data:`HEIGHT_RANGE`
   unless the caller names the unit.
4. **NTU joints** are bone heads (the BVH joint positions), except SpineMid (halfway along the
   spine path), Head (the middle of the head bone), Foot (the toe tip), and Hand, HandTip and
   Thumb: the knuckle, finger tip and thumb tip with the fingers straight, as points in the hand's
   frame (finger channels are ignored as for Daz), or extrapolated along the hand when the
   skeleton has no fingers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .bvh import Bvh, forward_kinematics
from .errors import BvhError
from .ntu25 import JOINTS as NTU_JOINTS

#: file unit -> metres per unit
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
UNIT_NAMES = {
    "m": "metres",
    "cm": "centimetres",
    "mm": "millimetres",
    "in": "inches",
    "cmu": "CMU ASF units (1/0.45 in)",
}
# Rest height (lowest to highest rest point: toe to the head top or the eyes) of an adult
# skeleton, and the range a detected unit must put it in. The CMU Daz rig is 1.53 m (its top is
# the eyes); rigs with a head-top end site are 1.6-1.8 m.
TYPICAL_HEIGHT = 1.6
HEIGHT_RANGE = (1.0, 2.5)
UP_AXES = ("+Y", "+Z", "-Y", "-Z", "+X", "-X")  # BVH is Y up by convention; tried in this order
MAX_JOINTS = 2000  # more nodes than any humanoid skeleton has (the matcher is O(joints x depth))
MAX_POSITIONS = 200_000_000  # frames x nodes of one clip (5 GB of positions; a CMU take: < 2e5)
REST_TOLERANCE = 0.05  # frame 0 is the rest pose when every mapped joint is this close (x height)
# Proportions of the Daz CMU rig (forearm length L = elbow to wrist), for skeletons without them
KNUCKLE, FINGER_TIP = 0.38, 0.63  # wrist -> middle knuckle / middle finger tip, x L
# wrist -> thumb tip along the hand, forward and down (palm down), x L
THUMB_ALONG, THUMB_FORWARD, THUMB_DOWN = 0.37, 0.23, 0.13
HEAD_ABOVE_NECK = 0.05  # Head above the head joint, x rest height, when no head top is given
HEAD_TOP_MIN = 0.08  # a head sub-tree rising less than this (x rest height) has no head top
TOE_FORWARD, TOE_DOWN = 0.08, 0.025  # ankle -> toe tip (x rest height) when no toe is given
REQUIRED_ROLES = tuple(
    ["pelvis", "head"] + [f"{b}.{s}" for s in "LR" for b in ("thigh", "shin", "foot")]
    + [f"{b}.{s}" for s in "LR" for b in ("upper_arm", "forearm", "hand")]
)  # fmt: skip


@dataclass(frozen=True)
class SkeletonMap:
    """How a BVH skeleton becomes NTU-25 joints.

    :param kind: ``"daz"`` (the Daz table of ``cmu.py``) or ``"matched"`` (this module)
    :param how: one line saying what was recognised and how (printed by ``prepare``)
    :param scale: metres per file unit; ``units`` its key in :data:`UNITS`
    :param up: the file's up axis (``"+Y"``); ``rotation`` (3, 3) takes file axes to the world
        frame (Z up) as the smallest rotation of ``up`` onto +Z (Y up: ``(x, y, z) -> (x, -z, y)``)
    :param rest_height: metres, lowest to highest rest point
    :param roles: role -> BVH joint names (matched only)
    :param recipe: per NTU joint ``("node", j)``, ``("point", k)`` (``points[k]``: a node and an
        offset in its frame, file units) or ``("lerp", a, b, f)`` (``(1 - f) a + f b``)
    """

    kind: str
    how: str
    scale: float
    units: str
    up: str
    rotation: np.ndarray
    rest_height: float
    roles: dict = dataclasses.field(default_factory=dict)
    confidence: float = 1.0
    uncertain: tuple = ()
    recipe: tuple = ()
    points: tuple = ()


def _rigs():
    """The ``rigs`` package: beside ``model_runtime`` inside the built extension, a top-level
    package in the source tree. Imported when a skeleton is matched: reading Daz files, NTU
    files and everything else in this package never needs it."""
    try:
        from ... import rigs  # the extension: <extension>.model_runtime and <extension>.rigs
    except ImportError:
        import rigs  # the source tree
    return rigs


def rest_positions(bvh: Bvh) -> np.ndarray:
    """``(J, 3)`` rest position of every node (OFFSETs summed), file units and axes."""
    rest = np.zeros((len(bvh.names), 3))
    for j, p in enumerate(bvh.parents):  # parents come before children in a BVH
        rest[j] = bvh.offsets[j] + (rest[p] if p >= 0 else 0.0)
    return rest


def _axis(name: str) -> np.ndarray:
    v = np.zeros(3)
    v["XYZ".index(name[1])] = 1.0 if name[0] == "+" else -1.0
    return v


def up_rotation(up: str) -> np.ndarray:
    """The smallest rotation taking the file's ``up`` axis to +Z."""
    u, z = _axis(up), np.array([0.0, 0.0, 1.0])
    c = float(u @ z)
    if c > 0.5:
        return np.eye(3)
    if c < -0.5:  # -Z up: half a turn about X
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(u, z)  # unit: u is perpendicular to z
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + kx + kx @ kx  # Rodrigues for 90 degrees


def _bones(bvh: Bvh, rest: np.ndarray):
    """Bones (joints that are not End Sites): names, parents, heads, tails as Blender builds."""
    ends = bvh.is_end_site
    joints = [j for j in range(len(bvh.names)) if not ends[j]]
    index = {j: k for k, j in enumerate(joints)}
    nodes = _Nodes(bvh.parents)
    extent = float(np.ptp(rest, axis=0).max()) or 1.0
    heads = rest[joints]
    tails = heads.copy()
    for k, j in enumerate(joints):
        end = [c for c in nodes.kids[j] if ends[c]]
        kids = [c for c in nodes.kids[j] if not ends[c]]
        if end:
            tails[k] = rest[end[0]]
        elif kids:
            tails[k] = rest[kids].mean(axis=0)
        if np.linalg.norm(tails[k] - heads[k]) <= 1e-6 * extent:  # zero length: point it on
            p = bvh.parents[j]
            d = heads[k] - rest[p] if p >= 0 else np.zeros(3)
            n = np.linalg.norm(d)
            d = d / n if n > 1e-9 * extent else np.array([0.0, 1.0, 0.0])
            tails[k] = heads[k] + 0.01 * extent * d
    parents = [index[bvh.parents[j]] if bvh.parents[j] >= 0 else -1 for j in joints]
    return joints, [bvh.names[j] for j in joints], parents, heads, tails


class _Nodes:
    """Children and descendants of the BVH nodes. A file lists its nodes depth first, so a
    node's descendants are the nodes after it up to ``last[j]``."""

    def __init__(self, parents):
        n = len(parents)
        self.kids: list[list[int]] = [[] for _ in range(n)]
        self.last = list(range(n))
        for j in range(n - 1, 0, -1):
            p = parents[j]
            if p >= 0:
                self.last[p] = max(self.last[p], self.last[j])
        for j, p in enumerate(parents):
            if p >= 0:
                self.kids[p].append(j)

    def below(self, j: int) -> list[int]:
        return list(range(j + 1, self.last[j] + 1))


def _path(parents, top, node) -> list[int]:
    """Nodes from ``top`` (excluded) down to ``node`` (included)."""
    out = []
    while node >= 0 and node != top:
        out.append(node)
        node = parents[node]
    return out[::-1]


def _choose_units(height: float, units: str | None, path: str) -> str:
    if units is not None:
        if units not in UNITS:
            raise BvhError(path, None, f"unknown units {units!r} (known: {', '.join(UNITS)})")
        return units
    best = min(UNITS, key=lambda u: abs(math.log(height * UNITS[u] / TYPICAL_HEIGHT)))
    lo, hi = HEIGHT_RANGE
    if not lo <= height * UNITS[best] <= hi:
        seen = ", ".join(f"{height * f:.3g} m if {UNIT_NAMES[u]}" for u, f in UNITS.items())
        raise BvhError(
            path,
            None,
            f"rest height {height:.4g} file units is no person's in any known unit ({seen}); "
            "name the unit (--units)",
        )
    return best


def _match(bvh: Bvh, rest: np.ndarray):
    rigs = _rigs()
    joints, names, parents, heads, tails = _bones(bvh, rest)
    rig = rigs.RigRest.from_heads_tails(names, parents, heads, tails)
    reasons = {}
    for up in UP_AXES:
        try:
            preset = rigs.auto_map(names, parents, rig, up=_axis(up))
        except rigs.RigError as e:  # NotHumanoidError and parent loops
            reasons[up] = str(e)
            continue
        missing = [r for r in REQUIRED_ROLES if r not in preset.roles]
        if missing:
            reasons[up] = f"no {', '.join(missing)}"
            continue
        node = {n: j for n, j in zip(names, joints)}
        roles = {r: [node[b] for b in chain] for r, chain in preset.roles.items()}
        return up, preset, roles
    # the reason to show: that of the axis with the most leaves on its floor (feet, paws)
    ends = [j for j in range(len(bvh.names)) if j not in set(bvh.parents)]
    size = float(np.ptp(rest, axis=0).max()) or 1.0

    def on_floor(up):
        h = rest[ends] @ _axis(up)
        return int((h <= h.min() + 0.05 * size).sum())

    likely = max(UP_AXES, key=on_floor)  # the first of the best, in UP_AXES order
    reason = reasons[likely].removeprefix("not a humanoid: ")
    raise BvhError(
        bvh.path, None, f"not a humanoid skeleton (no up axis fits; with {likely} up: {reason})"
    )


def _toe(j_foot, rest, nodes) -> int | None:
    """The toe tip: the node below the foot farthest from the ankle (``None`` without one)."""
    sub = nodes.below(j_foot)
    if not sub:
        return None
    return sub[int(np.argmax(np.linalg.norm(rest[sub] - rest[j_foot], axis=1)))]


def _hand(roles, side, bvh, rest, nodes, facing, up, tok):
    """The hand frame's node; Hand, HandTip and Thumb as offsets in it; whether it has fingers."""
    hand = roles[f"hand.{side}"]
    hb, wrist = hand[-1], rest[hand[0]]
    fore = np.linalg.norm(wrist - rest[roles[f"forearm.{side}"][0]])
    ends = bvh.is_end_site
    sub = nodes.below(hb)
    fingers = [j for j in sub if not ends[j]]
    if fingers:
        dist = np.linalg.norm(rest[sub] - wrist, axis=1)
        tip = sub[int(np.argmax(dist))]
        path = _path(bvh.parents, hb, tip)
        knuckle = rest[path[0]]
        d = rest[tip] - wrist
        tip_p = rest[tip]
    else:
        end = [j for j in sub if ends[j]]
        d = rest[end[0]] - wrist if end else np.zeros(3)
        if np.linalg.norm(d) < 0.1 * fore:
            d = wrist - rest[roles[f"forearm.{side}"][0]]
        path = []
    d = d / (np.linalg.norm(d) or 1.0)
    if not fingers:
        knuckle, tip_p = wrist + KNUCKLE * fore * d, wrist + FINGER_TIP * fore * d
    on_path = set(path)
    # thumb: a branch named so, else the side branch farthest in angle from the middle finger
    branches = [k for b in hand for k in nodes.kids[b] if k not in on_path and k not in hand]
    thumb, best = None, None
    for k in branches:
        members = [k] + nodes.below(k)
        if ends[k]:  # the hand's own End Site is no thumb
            continue
        far = members[int(np.argmax(np.linalg.norm(rest[members] - wrist, axis=1)))]
        v = rest[far] - wrist
        if np.linalg.norm(v) < 0.3 * np.linalg.norm(tip_p - wrist):
            continue
        named = any("thumb" in tok(bvh.names[m]) for m in members)
        angle = math.degrees(math.acos(np.clip(v @ d / np.linalg.norm(v), -1.0, 1.0)))
        key = (named, angle)
        if best is None or key > best:
            thumb, best = rest[far], key
    if thumb is None:
        f = facing - (facing @ d) * d
        f = f / (np.linalg.norm(f) or 1.0)
        down = -up - (-up @ d) * d - (-up @ f) * f
        down = down / (np.linalg.norm(down) or 1.0)
        thumb = wrist + fore * (THUMB_ALONG * d + THUMB_FORWARD * f + THUMB_DOWN * down)
    return hb, knuckle - rest[hb], tip_p - rest[hb], thumb - rest[hb], bool(fingers)


def check_size(bvh: Bvh) -> None:
    """Refuse more joints than a humanoid has, or more joint positions than fit in memory."""
    n = len(bvh.names)
    if n > MAX_JOINTS:
        raise BvhError(
            bvh.path, None, f"{n} joints: more than a humanoid has (at most {MAX_JOINTS})"
        )
    if n * bvh.n_frames > MAX_POSITIONS:
        raise BvhError(
            bvh.path,
            None,
            f"{bvh.n_frames} frames of {n} joints: more than {MAX_POSITIONS:.0e} joint positions",
        )


def match_skeleton(bvh: Bvh, units: str | None = None) -> SkeletonMap:
    """Map a humanoid BVH skeleton (not the Daz one) to NTU-25; :class:`BvhError` says why not.

    :param units: the file unit (a key of :data:`UNITS`); ``None`` detects it from the rest height
    """
    check_size(bvh)
    rest = rest_positions(bvh)
    up, preset, roles = _match(bvh, rest)
    ax = _axis(up)
    height = float(np.ptp(rest @ ax))  # file units
    units = _choose_units(height, units, bvh.path)
    scale = UNITS[units]
    nodes = _Nodes(bvh.parents)
    tok = _rigs().automap.tokens

    # facing: the feet point forward (the matcher's own cue); left = up x facing
    fwd = np.zeros(3)
    toes = {s: _toe(roles[f"foot.{s}"][0], rest, nodes) for s in "LR"}
    for s, toe in toes.items():
        if toe is not None:
            v = rest[toe] - rest[roles[f"foot.{s}"][0]]
            v = v - (v @ ax) * ax
            fwd += v / (np.linalg.norm(v) or 1.0)
    if np.linalg.norm(fwd) < 1.0:  # toes missing or splayed: from the hips
        left = rest[roles["thigh.L"][0]] - rest[roles["thigh.R"][0]]
        fwd = np.cross(left, ax)
    facing = fwd - (fwd @ ax) * ax
    facing = facing / (np.linalg.norm(facing) or 1.0)

    points: list[tuple[int, tuple[float, float, float]]] = []

    def point(node, off):
        points.append((int(node), tuple(float(v) for v in off)))
        return ("point", len(points) - 1)

    def lerp(a, b, f):
        return ("lerp", int(a), int(b), float(f))

    recipe: dict[str, tuple] = {"SpineBase": ("node", roles["pelvis"][0])}
    notes = []
    for s, side in (("L", "Left"), ("R", "Right")):
        recipe[f"Hip{side}"] = ("node", roles[f"thigh.{s}"][0])
        recipe[f"Knee{side}"] = ("node", roles[f"shin.{s}"][0])
        recipe[f"Ankle{side}"] = ("node", roles[f"foot.{s}"][0])
        if toes[s] is None:
            foot = roles[f"foot.{s}"][0]
            recipe[f"Foot{side}"] = point(foot, (TOE_FORWARD * facing - TOE_DOWN * ax) * height)
            notes.append(f"{side.lower()} toe extrapolated")
        else:
            recipe[f"Foot{side}"] = ("node", toes[s])
        recipe[f"Shoulder{side}"] = ("node", roles[f"upper_arm.{s}"][0])
        recipe[f"Elbow{side}"] = ("node", roles[f"forearm.{s}"][0])
        recipe[f"Wrist{side}"] = ("node", roles[f"hand.{s}"][0])
        hb, knuckle, tip, thumb, fingers = _hand(roles, s, bvh, rest, nodes, facing, ax, tok)
        recipe[f"Hand{side}"] = point(hb, knuckle)
        recipe[f"HandTip{side}"] = point(hb, tip)
        recipe[f"Thumb{side}"] = point(hb, thumb)
        if not fingers:
            notes.append(f"{side.lower()} fingers extrapolated")
    head = roles["head"][-1]
    recipe["Neck"] = ("node", roles["head"][0])
    if roles.get("neck"):
        recipe["SpineShoulder"] = ("node", roles["neck"][0])
        top = roles["neck"][0]
    else:
        a = (roles.get("clavicle.L") or roles["upper_arm.L"])[0]
        b = (roles.get("clavicle.R") or roles["upper_arm.R"])[0]
        recipe["SpineShoulder"] = lerp(a, b, 0.5)
        top = roles["head"][0]
        notes.append("no neck: SpineShoulder between the shoulders")
    column = [roles["pelvis"][0]] + roles.get("spine", []) + roles.get("chest", []) + [top]
    column = list(dict.fromkeys(column))
    seg = np.linalg.norm(np.diff(rest[column], axis=0), axis=1)
    half, acc = 0.5 * seg.sum(), 0.0
    for k, length in enumerate(seg):
        if acc + length >= half or k == len(seg) - 1:
            recipe["SpineMid"] = lerp(column[k], column[k + 1], (half - acc) / (length or 1.0))
            break
        acc += length
    above = nodes.below(head)
    rise = (rest[above] - rest[head]) @ ax if above else np.zeros(0)
    if len(rise) and rise.max() >= HEAD_TOP_MIN * height:
        crown = above[int(np.argmax(rise))]
        recipe["Head"] = point(head, 0.5 * (rest[crown] - rest[head]))
    else:
        recipe["Head"] = point(head, HEAD_ABOVE_NECK * height * ax)
        notes.append("no head top: Head above the head joint")

    conf = float(preset.confidence)
    uncertain = tuple(preset.uncertain)
    how = (
        f"humanoid matcher: up {up}, {UNIT_NAMES[units]}, rest height {height * scale:.2f} m, "
        f"confidence {conf:.2f}"
    )
    if uncertain:
        how += f", uncertain {', '.join(uncertain)}"
    if notes:
        how += f" ({'; '.join(notes)})"
    return SkeletonMap(
        kind="matched",
        how=how,
        scale=scale,
        units=units,
        up=up,
        rotation=up_rotation(up),
        rest_height=height * scale,
        roles={r: [bvh.names[j] for j in chain] for r, chain in roles.items()},
        confidence=conf,
        uncertain=uncertain,
        recipe=tuple(recipe[name] for name in NTU_JOINTS),
        points=tuple(points),
    )


def _nodes(smap: SkeletonMap) -> list[int]:
    out = []
    for r in smap.recipe:
        if r[0] == "node":
            out.append(r[1])
        elif r[0] == "lerp":
            out += [r[1], r[2]]
    return out


def starts_at_rest(bvh: Bvh, smap: SkeletonMap) -> bool:
    """Whether frame 0 is the rest pose (as the cgspeed converters write their T-pose frame):
    every joint the map uses within :data:`REST_TOLERANCE` x the rest height of its rest place
    relative to the root, once the root's own rotation and translation are taken out."""
    if bvh.n_frames == 0:
        return False
    row = bvh.motion[:1].copy()
    row[0, : len(bvh.channels[0])] = 0.0  # the root's channels: its place and heading
    still = dataclasses.replace(bvh, motion=row)
    used = _nodes(smap) + [j for j, _ in smap.points]
    pos = forward_kinematics(still, world=False, nodes=used)[0]
    rest = rest_positions(bvh)
    dev = np.linalg.norm((pos[used] - pos[0]) - (rest[used] - rest[0]), axis=1).max()
    return bool(dev <= REST_TOLERANCE * smap.rest_height / smap.scale)


def matched_to_ntu25(
    bvh: Bvh, smap: SkeletonMap, frames: slice | np.ndarray | None = None
) -> np.ndarray:
    """NTU-25 joints ``(F, 25, 3)`` (metres, Z up) of the selected frames, by ``smap``."""
    pos = forward_kinematics(
        bvh, frames=frames, world=False, local_points=list(smap.points), nodes=_nodes(smap)
    )
    n_nodes = len(bvh.names)
    out = np.empty((pos.shape[0], len(NTU_JOINTS), 3))
    for i, r in enumerate(smap.recipe):
        if r[0] == "node":
            out[:, i] = pos[:, r[1]]
        elif r[0] == "point":
            out[:, i] = pos[:, n_nodes + r[1]]
        else:
            out[:, i] = (1.0 - r[3]) * pos[:, r[1]] + r[3] * pos[:, r[2]]
    return (out @ smap.rotation.T) * smap.scale
