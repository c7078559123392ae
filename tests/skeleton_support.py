"""Write a Daz-skeleton CMU take as a BVH with another skeleton (test support, numpy only).

Every joint of the new skeleton is a point fixed in the frame of one Daz joint: a Daz joint's
own origin, or a rest point in its frame (an inserted spine joint, a toe, a finger with the
fingers straight). It turns with that Daz joint, so the new file's joint positions are the Daz
file's own, whatever the new hierarchy, names, channel order, units or up axis. The writer
checks that every new parent-child pair is fixed in one Daz frame (else the positions could not
be reproduced by a rigid skeleton).

Skeletons:

- ``max``: the cgspeed "3dsMax/MotionBuilder-friendly" CMU names (``Hips``, ``LHipJoint``,
  ``LeftUpLeg``, ``LeftLeg``, ``LeftFoot``, ``LeftToeBase``, ``LowerBack``, ``Spine``,
  ``Spine1``, ``Neck``, ``Neck1``, ``Head``, ``LeftShoulder``, ``LeftArm``, ``LeftForeArm``,
  ``LeftHand``, ``LeftFingerBase``, ``LeftHandIndex1``, ``LThumb``), as in the hierarchy those
  files carry;
- ``asf``: the segment names of CMU's own ASF skeleton files (``root``, ``lhipjoint``,
  ``lfemur``, ``ltibia``, ``lfoot``, ``ltoes``, ``lowerback``, ``upperback``, ``thorax``,
  ``lowerneck``, ``upperneck``, ``head``, ``lclavicle``, ``lhumerus``, ``lradius``, ``lwrist``,
  ``lhand``, ``lfingers``, ``lthumb``);
- ``bare``: meaningless names (``j00`` ...), no fingers, toes or head top: each hand ends in an
  End Site at the knuckles, each foot at the toe, the head at the eyes' height.

The head top End Site of ``max`` and ``asf`` is twice the Daz ``Head`` point above the head
joint, so the middle of the head bone is that point.
"""

from __future__ import annotations

import numpy as np

from model_runtime.data.bvh import Bvh, read_bvh
from model_runtime.data.bvh import _axis_rotations as _rot

# joint names per convention; {side} Left/Right, {o} L/R, {s} l/r
NAMES = {
    "max": {"root": "Hips", "hipjoint": "{o}HipJoint", "thigh": "{side}UpLeg",
            "shin": "{side}Leg", "foot": "{side}Foot", "toe": "{side}ToeBase",
            "lowerback": "LowerBack", "upperback": "Spine", "thorax": "Spine1",
            "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head",
            "clavicle": "{side}Shoulder", "humerus": "{side}Arm", "radius": "{side}ForeArm",
            "wrist": "{side}Hand", "hand": None, "fingers": "{side}FingerBase",
            "finger2": "{side}HandIndex1", "thumb": "{o}Thumb"},
    "asf": {"root": "root", "hipjoint": "{s}hipjoint", "thigh": "{s}femur", "shin": "{s}tibia",
            "foot": "{s}foot", "toe": "{s}toes", "lowerback": "lowerback",
            "upperback": "upperback", "thorax": "thorax", "lowerneck": "lowerneck",
            "upperneck": "upperneck", "head": "head", "clavicle": "{s}clavicle",
            "humerus": "{s}humerus", "radius": "{s}radius", "wrist": "{s}wrist",
            "hand": "{s}hand", "fingers": "{s}fingers", "finger2": None, "thumb": "{s}thumb"},
}  # fmt: skip
for _names in NAMES.values():
    _names["l"] = {"side": "Left", "o": "L", "s": "l"}
    _names["r"] = {"side": "Right", "o": "R", "s": "r"}

# metres per file unit
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
DAZ_CM = 0.01


def daz_pose(bvh: Bvh):
    """Global rotations ``(F, J, 3, 3)``, positions ``(F, J, 3)`` (cm, Y up) and rest
    positions ``(J, 3)`` of every Daz node (the reader's FK keeps no rotations)."""
    f, n = bvh.n_frames, len(bvh.names)
    rot = np.zeros((f, n, 3, 3))
    pos = np.zeros((f, n, 3))
    rest = np.zeros((n, 3))
    col = 0
    for j, p in enumerate(bvh.parents):
        local_r = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
        t = np.broadcast_to(bvh.offsets[j], (f, 3)).copy()
        if any(c.endswith("position") for c in bvh.channels[j]):
            t[:] = 0.0
        for c in bvh.channels[j]:
            v = bvh.motion[:, col]
            col += 1
            if c.endswith("position"):
                t[:, "XYZ".index(c[0])] = v
            else:
                local_r = local_r @ _rot(c[0], v)
        if p < 0:
            rot[:, j], pos[:, j], rest[j] = local_r, t, bvh.offsets[j]
        else:
            rot[:, j] = rot[:, p] @ local_r
            pos[:, j] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], t)
            rest[j] = rest[p] + bvh.offsets[j]
    return rot, pos, rest


def _skeleton(kind: str, rest, idx):
    """``[(name, parent, daz frame, rest point (cm, Daz axes) or None for its origin, kind)]``
    with End Sites as ``(None, parent, frame, point, "end")``."""
    r = lambda n: rest[idx[n]]  # noqa: E731
    eye = np.mean([rest[idx["leftEye"]], rest[idx["rightEye"]]], axis=0) - r("head")
    head_point = r("head") + np.array([eye[0], eye[1], 0.0])  # the Daz table's Head
    crown = r("head") + 2 * (head_point - r("head"))
    mid = lambda a, b, f=0.5: r(a) + f * (r(b) - r(a))  # noqa: E731
    out = []

    def joint(name, parent, daz, point=None):
        out.append((name, parent, daz, point, "joint"))

    def end(parent, daz, point):
        out.append((None, parent, daz, point, "end"))

    if kind in NAMES:
        n = {k: v for k, v in NAMES[kind].items() if k not in ("l", "r")}

        def side(key, s):
            return n[key].format(**NAMES[kind][s]) if n[key] else None

        root = n["root"]
        joint(root, None, "hip")
        for s in "lr":
            joint(side("hipjoint", s), root, f"{s}Buttock")
            joint(side("thigh", s), side("hipjoint", s), f"{s}Thigh")
            joint(side("shin", s), side("thigh", s), f"{s}Shin")
            joint(side("foot", s), side("shin", s), f"{s}Foot")
            joint(side("toe", s), side("foot", s), f"{s}Foot", mid(f"{s}Foot", f"{s}Foot_end", 0.6))
            end(side("toe", s), f"{s}Foot", r(f"{s}Foot_end"))
        joint(n["lowerback"], root, "abdomen")
        joint(n["upperback"], n["lowerback"], "abdomen", mid("abdomen", "chest"))
        joint(n["thorax"], n["upperback"], "chest")
        joint(n["lowerneck"], n["thorax"], "neck")
        joint(n["upperneck"], n["lowerneck"], "neck", mid("neck", "head"))
        joint(n["head"], n["upperneck"], "head")
        end(n["head"], "head", crown)
        for s in "lr":
            joint(side("clavicle", s), n["thorax"], f"{s}Collar")
            joint(side("humerus", s), side("clavicle", s), f"{s}Shldr")
            joint(side("radius", s), side("humerus", s), f"{s}ForeArm")
            joint(side("wrist", s), side("radius", s), f"{s}Hand")
            palm = side("wrist", s)
            if side("hand", s):  # ASF: a hand segment between the wrist and the fingers
                joint(side("hand", s), palm, f"{s}Hand", mid(f"{s}Hand", f"{s}Mid1", 0.4))
                palm = side("hand", s)
            joint(side("fingers", s), palm, f"{s}Hand", r(f"{s}Mid1"))
            tip = side("fingers", s)
            if side("finger2", s):  # 3dsMax: FingerBase -> HandIndex1
                joint(side("finger2", s), tip, f"{s}Hand", r(f"{s}Mid2"))
                tip = side("finger2", s)
            end(tip, f"{s}Hand", r(f"{s}Mid2_end"))
            joint(side("thumb", s), palm, f"{s}Hand", r(f"{s}Thumb1"))
            end(side("thumb", s), f"{s}Hand", r(f"{s}Thumb2_end"))
    elif kind == "bare":
        names = iter(f"j{i:02d}" for i in range(100))
        n = {}

        def j(key, parent, daz, point=None):
            n[key] = next(names)
            joint(n[key], n.get(parent), daz, point)

        j("hip", None, "hip")
        for s in "lr":
            j(f"{s}Thigh", "hip", f"{s}Thigh")  # no hip offset joint: the thigh hangs from the hip
            j(f"{s}Shin", f"{s}Thigh", f"{s}Shin")
            j(f"{s}Foot", f"{s}Shin", f"{s}Foot")
            end(n[f"{s}Foot"], f"{s}Foot", r(f"{s}Foot_end"))
        j("abdomen", "hip", "abdomen")
        j("chest", "abdomen", "chest")
        j("neck", "chest", "neck")
        j("head", "neck", "head")
        end(n["head"], "head", head_point)
        for s in "lr":
            j(f"{s}Collar", "chest", f"{s}Collar")
            j(f"{s}Shldr", f"{s}Collar", f"{s}Shldr")
            j(f"{s}ForeArm", f"{s}Shldr", f"{s}ForeArm")
            j(f"{s}Hand", f"{s}ForeArm", f"{s}Hand")
            end(n[f"{s}Hand"], f"{s}Hand", r(f"{s}Mid1"))
    else:
        raise ValueError(kind)
    return out


def _fixed_in(bvh, rot, own: int, frame: int, origin: bool) -> bool:
    """Whether node ``own``'s point stays fixed in Daz frame ``frame``: the same frame, or the
    origin of a descendant whose joints in between never turn (the Daz collars, buttocks)."""
    if own == frame:
        return True
    if not origin:
        return False
    a = bvh.parents[own]
    while a >= 0 and a != frame:
        local = np.swapaxes(rot[:, bvh.parents[a]], 1, 2) @ rot[:, a]
        if np.abs(local - np.eye(3)).max() > 1e-9:
            return False
        a = bvh.parents[a]
    return a == frame


def _euler(m: np.ndarray, order: str) -> np.ndarray:
    """Degrees ``(F, 3)`` such that ``R_order[0] @ R_order[1] @ R_order[2] = m`` (F, 3, 3)."""
    i, j, k = ("XYZ".index(a) for a in order)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    b = np.arcsin(np.clip(sign * m[:, i, k], -1.0, 1.0))
    a = np.arctan2(-sign * m[:, j, k], m[:, k, k])
    c = np.arctan2(-sign * m[:, i, j], m[:, i, i])
    out = np.degrees(np.stack([a, b, c], axis=1))
    back = _rot(order[0], out[:, 0]) @ _rot(order[1], out[:, 1]) @ _rot(order[2], out[:, 2])
    assert np.abs(back - m).max() < 1e-6, "gimbal lock in the test conversion"
    return out


def _num(v: float) -> str:
    return f"{v:.10g}"


def convert(src, dst, kind: str, units: str = "cm", up: str = "Y", order: str = "ZYX") -> Bvh:
    """Write the Daz take ``src`` as ``dst`` with skeleton ``kind``; returns the source Bvh.

    :param units: ``m``, ``cm``, ``mm``, ``in`` or ``cmu`` (CMU's ASF unit, 1/0.45 in); :param up: ``Y`` (BVH's usual) or ``Z``
    :param order: the rotation channel order of every joint (``ZYX`` = ``Zrotation Yrotation
        Xrotation``)
    """
    bvh = read_bvh(src)
    idx = {n: i for i, n in enumerate(bvh.names)}
    rot, pos, rest = daz_pose(bvh)
    spec = _skeleton(kind, rest, idx)
    axes = np.eye(3) if up == "Y" else np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    k = DAZ_CM / UNITS[units]
    frame_of = {name: daz for name, _, daz, _, what in spec if what == "joint"}
    point_of = {}
    for name, parent, daz, point, what in spec:
        p = rest[idx[daz]] if point is None else np.asarray(point, dtype=float)
        if what == "joint":
            point_of[name] = p
        if parent is not None:  # the pair must be fixed in the parent's Daz frame
            assert _fixed_in(bvh, rot, idx[daz], idx[frame_of[parent]], point is None), (
                f"{name or 'End Site'} under {parent} moves in no single Daz frame"
            )
    lines = ["HIERARCHY"]
    rows = []  # per joint: the (F, k) channel values
    depth = 0
    children = {}
    for entry in spec:
        children.setdefault(entry[1], []).append(entry)

    def offset(child_point, parent_name):
        v = (child_point - point_of[parent_name]) if parent_name else child_point
        return " ".join(_num(x) for x in axes @ v * k)

    def write(entry):
        nonlocal depth
        name, parent, daz, point, what = entry
        pad = "  " * depth
        p = rest[idx[daz]] if point is None else np.asarray(point, dtype=float)
        if what == "end":
            lines.extend(
                [f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {offset(p, parent)}", f"{pad}}}"]
            )
            return
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {offset(p, parent) if parent else '0 0 0'}")
        chans = [f"{a}rotation" for a in order]
        g = rot[:, idx[daz]]
        local = g if parent is None else np.swapaxes(rot[:, idx[frame_of[parent]]], 1, 2) @ g
        values = _euler(axes @ local @ axes.T, order)
        if parent is None:
            chans = ["Xposition", "Yposition", "Zposition"] + chans
            world = pos[:, idx[daz]] + np.einsum("fij,j->fi", g, p - rest[idx[daz]])
            values = np.concatenate([world @ axes.T * k, values], axis=1)
        rows.append(values)
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        depth += 1
        for child in children.get(name, []):
            write(child)
        depth -= 1
        lines.append(f"{pad}}}")

    write(children[None][0])
    motion = np.concatenate(rows, axis=1)
    lines += ["MOTION", f"Frames: {bvh.n_frames}", f"Frame Time: {_num(bvh.frame_time)}"]
    lines += [" ".join(_num(v) for v in row) for row in motion]
    with open(dst, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return bvh


def write_rig(path, names, parents, heads, frames: int = 8, frame_time: float = 1 / 30) -> None:
    """A BVH of a hierarchy given as joint names, parent indices (``-1`` root) and rest heads
    (file units): every joint rotates a little each frame, the root moves."""
    heads = np.asarray(heads, dtype=float)
    kids = {i: [j for j, p in enumerate(parents) if p == i] for i in range(len(names))}
    lines = ["HIERARCHY"]
    n_ch = []

    def write(i, depth):
        pad = "  " * depth
        off = heads[i] - (heads[parents[i]] if parents[i] >= 0 else 0)
        lines.append(f"{pad}{'ROOT' if parents[i] < 0 else 'JOINT'} {names[i]}")
        lines.extend([f"{pad}{{", f"{pad}  OFFSET {' '.join(_num(v) for v in off)}"])
        ch = (["Xposition", "Yposition", "Zposition"] if parents[i] < 0 else []) + [
            "Zrotation",
            "Xrotation",
            "Yrotation",
        ]
        n_ch.append(len(ch))
        lines.append(f"{pad}  CHANNELS {len(ch)} {' '.join(ch)}")
        for k in kids[i]:
            write(k, depth + 1)
        if not kids[i]:
            lines.extend(
                [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0 0.05 0", f"{pad}  }}"]
            )
        lines.append(f"{pad}}}")

    write(parents.index(-1), 0)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {_num(frame_time)}"]
    rng = np.random.default_rng(0)
    for _ in range(frames):
        vals = []
        for i, n in enumerate(n_ch):
            vals += list(heads[i]) if n == 6 else []
            vals += list(rng.normal(0, 2, 3))
        lines.append(" ".join(_num(v) for v in vals))
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
