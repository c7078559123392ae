"""A small BVH reader and vectorised forward kinematics (numpy only).

``read_bvh(path)`` parses a ``.bvh`` or ``.bvh.xz`` file into a :class:`Bvh`;
``forward_kinematics(bvh)`` returns the positions of every node for every frame, by default in
the project's world frame (metres, Z up: BVH ``(x, y, z)`` -> ``(x, -z, y) * scale``).

Semantics (the ones CMU/cgspeed files and Blender's importer use):

- each joint's local transform is ``T(offset + position channels) @ R``, where ``R`` is the
  product of the axis rotations in the order the ``CHANNELS`` line lists them (intrinsic order:
  ``Zrotation Xrotation Yrotation`` gives ``Rz @ Rx @ Ry``), angles in degrees, column vectors;
- ``End Site`` blocks become nodes named ``<parent>_end`` with no channels;
- nothing is dropped or resampled here (the converter's T-pose frame 0 is still frame 0).

Errors are :class:`BvhError` with the file and line.
"""

from __future__ import annotations

import io
import lzma
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import BvhError

_CHANNEL_NAMES = {f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}
MAX_FRAMES = 10_000_000
# No skeleton nests this deep (a humanoid is about 20 levels, a face or hair rig under 100); a
# deeper hierarchy is a broken or hostile file, refused at the first joint past the limit.
MAX_DEPTH = 1000


@dataclass(frozen=True, eq=False)
class Bvh:
    """A parsed BVH file.

    :param path: where it was read from (for messages)
    :param names: node names in file (depth-first) order; end sites are ``<parent>_end``
    :param parents: parent index per node, ``-1`` for the root
    :param offsets: ``(J, 3)`` float64 OFFSETs in file units and axes
    :param channels: channel names per node (``()`` for end sites)
    :param motion: ``(F, C)`` float64 channel values, one row per frame
    :param frame_time: seconds per frame as written in the header
    """

    path: str
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    motion: np.ndarray
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def is_end_site(self) -> tuple[bool, ...]:
        return tuple(len(c) == 0 and n.endswith("_end") for n, c in zip(self.names, self.channels))

    @property
    def channel_start(self) -> tuple[int, ...]:
        """Column of each node's first channel in :attr:`motion`."""
        starts, k = [], 0
        for ch in self.channels:
            starts.append(k)
            k += len(ch)
        return tuple(starts)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.path}: no joint named {name!r}") from None


def _read_text(path: str | os.PathLike) -> str:
    path = os.fspath(path)
    try:
        if path.endswith(".xz"):
            with lzma.open(path, "rt", encoding="utf-8-sig", newline=None) as f:
                return f.read()
        with open(path, encoding="utf-8-sig", newline=None) as f:  # a BOM is skipped
            return f.read()
    except (lzma.LZMAError, EOFError) as e:
        raise BvhError(path, None, f"cannot decompress: {e}") from None
    except UnicodeDecodeError as e:
        raise BvhError(path, None, f"not a text file: {e}") from None


def _is_count(tok: str) -> bool:
    """ASCII digits only (``str.isdigit`` also accepts ``³`` and ``٣``, which ``int`` refuses)."""
    return tok.isascii() and tok.isdigit()


def read_bvh(path: str | os.PathLike, text: str | None = None) -> Bvh:
    """Read a BVH file (``.xz`` compressed or plain); ``text`` parses a string instead of reading."""
    path = os.fspath(path)
    if text is None:
        text = _read_text(path)
    return parse_bvh(text, path)


def _hierarchy_tokens(lines: list[str], path: str):
    for lineno, line in enumerate(lines, start=1):
        for tok in line.split():
            yield tok, lineno


def parse_bvh(text: str, path: str = "<string>") -> Bvh:
    """Parse BVH text; see the module docstring for the conventions."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    motion_at = next((i for i, ln in enumerate(lines) if ln.strip() == "MOTION"), None)
    if motion_at is None:
        raise BvhError(path, f"line {len(lines)}", "no MOTION section")
    names, parents, offsets, channels = _parse_hierarchy(lines[:motion_at], path)
    n_channels = sum(len(c) for c in channels)
    n_frames, frame_time, data_from = _parse_motion_header(lines, motion_at, path)
    motion = _parse_motion(lines, data_from, n_frames, n_channels, path)
    return Bvh(
        path=path,
        names=tuple(names),
        parents=tuple(parents),
        offsets=np.asarray(offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(tuple(c) for c in channels),
        motion=motion,
        frame_time=frame_time,
    )


def _float(tok: str, path: str, lineno: int, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise BvhError(path, f"line {lineno}", f"{what}: {tok!r} is not a number") from None
    if not math.isfinite(v):
        raise BvhError(path, f"line {lineno}", f"{what}: {tok!r} is not finite")
    return v


def _parse_hierarchy(lines: list[str], path: str):
    toks = list(_hierarchy_tokens(lines, path))
    end_line = max(len(lines), 1)
    pos = 0

    def take(expect: str | None = None) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(toks):
            raise BvhError(path, f"line {end_line}", "hierarchy ends early")
        tok, ln = toks[pos]
        pos += 1
        if expect is not None and tok != expect:
            raise BvhError(path, f"line {ln}", f"expected {expect!r}, found {tok!r}")
        return tok, ln

    take("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    # Stack of open nodes; each block: NAME { OFFSET x y z [CHANNELS n ...] children... }
    tok, ln = take()
    if tok != "ROOT":
        raise BvhError(path, f"line {ln}", f"expected 'ROOT', found {tok!r}")
    stack: list[int] = []
    end_nodes: set[int] = set()
    seen: set[str] = set()  # names so far: a list lookup made parsing quadratic in the joints
    kind = "ROOT"
    while True:
        if kind == "End":
            take("Site")
            parent = stack[-1]
            name = f"{names[parent]}_end"
        else:
            name, ln = take()
            if name in ("{", "}"):
                raise BvhError(path, f"line {ln}", f"{kind} without a name")
            parent = stack[-1] if stack else -1
        if name in seen:
            raise BvhError(path, f"line {ln}", f"duplicate joint name {name!r}")
        if len(stack) >= MAX_DEPTH:
            raise BvhError(
                path, f"line {ln}", f"hierarchy deeper than {MAX_DEPTH} levels at {name!r}"
            )
        seen.add(name)
        take("{")
        _, ln = take("OFFSET")
        off = [_float(take()[0], path, ln, "OFFSET") for _ in range(3)]
        chans: list[str] = []
        if kind != "End" and pos < len(toks) and toks[pos][0] == "CHANNELS":
            _, ln = take("CHANNELS")
            tok, ln = take()
            if not _is_count(tok) or int(tok) > 6:
                raise BvhError(path, f"line {ln}", f"bad channel count {tok!r}")
            for _ in range(int(tok)):
                ch, ln = take()
                if ch not in _CHANNEL_NAMES:
                    raise BvhError(path, f"line {ln}", f"unknown channel {ch!r}")
                if ch in chans:
                    raise BvhError(path, f"line {ln}", f"repeated channel {ch!r}")
                chans.append(ch)
        names.append(name)
        parents.append(parent)
        offsets.append(off)
        channels.append(chans)
        stack.append(len(names) - 1)
        if kind == "End":
            end_nodes.add(len(names) - 1)
        # children or closing braces
        while True:
            tok, ln = take()
            if tok == "}":
                stack.pop()
                if not stack:
                    if pos != len(toks):
                        raise BvhError(path, f"line {toks[pos][1]}", "text after the hierarchy")
                    return names, parents, offsets, channels
                continue
            if tok in ("JOINT", "End"):
                if stack[-1] in end_nodes:
                    raise BvhError(path, f"line {ln}", "an End Site cannot have children")
                kind = tok
                break
            raise BvhError(path, f"line {ln}", f"expected 'JOINT', 'End' or '}}', found {tok!r}")


def _parse_motion_header(lines: list[str], motion_at: int, path: str):
    i = motion_at + 1

    def field(label: str) -> tuple[str, int]:
        nonlocal i
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines):
            raise BvhError(path, f"line {len(lines)}", f"missing '{label}'")
        ln = lines[i]
        if not ln.strip().startswith(label):
            raise BvhError(path, f"line {i + 1}", f"expected '{label}', found {ln.strip()[:40]!r}")
        i += 1
        return ln.strip()[len(label) :].strip(), i

    val, ln = field("Frames:")
    if not _is_count(val) or int(val) > MAX_FRAMES:
        raise BvhError(path, f"line {ln}", f"bad frame count {val!r}")
    n_frames = int(val)
    val, ln = field("Frame Time:")
    frame_time = _float(val, path, ln, "Frame Time")
    if frame_time <= 0:
        raise BvhError(path, f"line {ln}", f"frame time {val!r} must be positive")
    return n_frames, frame_time, i


def _parse_motion(lines, start: int, n_frames: int, n_channels: int, path: str) -> np.ndarray:
    rows = lines[start:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) < n_frames:
        raise BvhError(
            path,
            f"line {start + len(rows) + 1}",
            f"truncated: header says {n_frames} frames, file has {len(rows)}",
        )
    if len(rows) > n_frames:
        raise BvhError(
            path, f"line {start + n_frames + 1}", f"more frame lines than the {n_frames} announced"
        )
    if n_frames == 0:
        return np.zeros((0, n_channels), dtype=np.float64)
    try:  # fast path: numpy's C parser; any doubt goes to the exact line-by-line check below
        arr = np.loadtxt(io.StringIO("\n".join(rows)), dtype=np.float64, comments=None, ndmin=2)
        if arr.shape == (n_frames, n_channels) and np.isfinite(arr).all():
            return arr
    except ValueError:
        pass
    values = []
    for k, row in enumerate(rows):
        toks = row.split()
        if len(toks) != n_channels:
            raise BvhError(
                path, f"line {start + k + 1}", f"{len(toks)} values, expected {n_channels} channels"
            )
        values.append([_float(t, path, start + k + 1, "frame value") for t in toks])
    return np.array(values, dtype=np.float64).reshape(n_frames, n_channels)


def _axis_rotations(axis: str, deg: np.ndarray) -> np.ndarray:
    """``(F, 3, 3)`` rotation matrices about one axis, angles in degrees."""
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(deg.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    m[:, i, i] = 1.0
    m[:, j, j] = c
    m[:, k, k] = c
    m[:, j, k] = -s
    m[:, k, j] = s
    return m


def bvh_to_world(points: np.ndarray, scale: float = 0.01) -> np.ndarray:
    """BVH ``(x, y, z)`` (Y up) -> world ``(x, -z, y) * scale`` (Z up), any leading shape."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1) * scale


def forward_kinematics(
    bvh: Bvh,
    frames: slice | np.ndarray | None = None,
    world: bool = True,
    scale: float = 0.01,
    local_points: list[tuple[int, tuple[float, float, float]]] | None = None,
    nodes: list[int] | None = None,
) -> np.ndarray:
    """Positions of every node for every frame.

    :param frames: optional frame selection (slice or index array) into ``bvh.motion``
    :param world: convert to the world frame (metres with ``scale``, Z up); else file units/axes
    :param local_points: extra points ``(node index, offset in that node's frame, file units)``
        appended after the nodes, for landmarks the skeleton has no node for
    :param nodes: compute only these nodes (and their ancestors); the others are NaN
    :returns: ``(F, J + len(local_points), 3)`` float64
    """
    motion = bvh.motion if frames is None else bvh.motion[frames]
    n = motion.shape[0]
    n_nodes = len(bvh.names)
    extra = list(local_points or [])
    pos = np.zeros((n, n_nodes + len(extra), 3))
    rot: list[np.ndarray | None] = [None] * n_nodes
    has_child = set(bvh.parents) | {i for i, _ in extra}
    starts = bvh.channel_start
    wanted = set(range(n_nodes))
    if nodes is not None:
        pos[:] = np.nan
        wanted = set()
        for j in list(nodes) + [i for i, _ in extra]:
            while j >= 0 and j not in wanted:
                wanted.add(j)
                j = bvh.parents[j]
    for j in range(n_nodes):
        if j not in wanted:
            continue
        p = bvh.parents[j]
        local_t = np.broadcast_to(bvh.offsets[j], (n, 3)).copy()
        if any(ch.endswith("position") for ch in bvh.channels[j]):
            local_t[:] = 0.0  # position channels replace the offset (as Blender's importer)
        local_r = None
        for c, ch in enumerate(bvh.channels[j]):
            col = motion[:, starts[j] + c]
            if ch.endswith("position"):
                local_t[:, "XYZ".index(ch[0])] = col
            else:
                r = _axis_rotations(ch[0], col)
                local_r = r if local_r is None else local_r @ r
        if p < 0:
            pos[:, j] = local_t
            g = local_r
        else:
            pr = rot[p]
            pos[:, j] = pos[:, p] + (
                local_t if pr is None else np.einsum("fij,fj->fi", pr, local_t)
            )
            g = pr if local_r is None else (local_r if pr is None else pr @ local_r)
        if j in has_child:
            rot[j] = g
    for k, (j, off) in enumerate(extra):
        o = np.broadcast_to(np.asarray(off, dtype=np.float64), (n, 3))
        pos[:, n_nodes + k] = pos[:, j] + (
            o if rot[j] is None else np.einsum("fij,fj->fi", rot[j], o)
        )
    return bvh_to_world(pos, scale) if world else pos
