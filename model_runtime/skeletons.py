"""Skeleton definitions as data: joint names, parents, edges and the graph pyramid.

Two layouts are defined, matching the Kinetic-GAN authors' graphs (0-based indices):

- ``ntu25``: NTU RGB+D 25 joints (names as in docs/CONVENTIONS.md), centre 20 = SpineShoulder,
  pyramid 25 -> 11 -> 5 -> 1.
- ``h36m16``: the 16-joint 2-D Human3.6M layout of the authors' H3.6M model, centre 8 = thorax,
  pyramid 16 -> 7 -> 2 -> 1.

Each :class:`PyramidLevel` of a skeleton stores which joints of the next finer level it keeps
(``kept``), its own edges and centre, and the up-sampling entries ``[new index, sources...]`` that
rebuild the finer level from it (sources index *this* coarser level). ``model_runtime.graph``
turns these facts into adjacency matrices and resampling operators.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Edge = tuple[int, int]


@dataclass(frozen=True)
class PyramidLevel:
    """One coarser graph level.

    :param kept: indices (into the finer level) of the joints this level keeps, in order.
    :param edges: undirected edges of this level, in its own indices.
    :param center: centre joint of this level.
    :param upsample: entries ``(new_index, source, ...)`` that rebuild the finer level from this
        one: the finer joint ``new_index`` is the mean of this level's joints ``source...``.
    :param upsample_scale: extra factor on those means (the authors halve at the 1-joint level).
    """

    kept: tuple[int, ...]
    edges: tuple[Edge, ...]
    center: int
    upsample: tuple[tuple[int, ...], ...]
    upsample_scale: float = 1.0


@dataclass(frozen=True)
class Skeleton:
    """A skeleton layout and its graph pyramid (level 0 = the full skeleton)."""

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for the root
    edges: tuple[Edge, ...]  # level-0 graph edges (undirected)
    center: int  # graph centre joint of level 0
    coarse_levels: tuple[PyramidLevel, ...] = field(default=())  # levels 1, 2, 3
    channels: int = 3  # coordinate channels of the authors' model for this layout

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def num_levels(self) -> int:
        return 1 + len(self.coarse_levels)

    def level_sizes(self) -> list[int]:
        """Joint count per level, finest first, e.g. ``[25, 11, 5, 1]``."""
        return [self.num_joints] + [len(lv.kept) for lv in self.coarse_levels]

    def level_edges(self, level: int) -> tuple[Edge, ...]:
        return self.edges if level == 0 else self.coarse_levels[level - 1].edges

    def level_center(self, level: int) -> int:
        return self.center if level == 0 else self.coarse_levels[level - 1].center


NTU25_JOINTS = (
    "SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft",
    "HandLeft", "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft",
    "AnkleLeft", "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder",
    "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip

NTU25 = Skeleton(
    name="ntu25",
    joint_names=NTU25_JOINTS,
    parents=(
        -1,
        0,
        20,
        2,
        20,
        4,
        5,
        6,
        20,
        8,
        9,
        10,
        0,
        12,
        13,
        14,
        0,
        16,
        17,
        18,
        1,
        7,
        7,
        11,
        11,
    ),  # fmt: skip
    edges=(
        (0, 1),
        (0, 12),
        (0, 16),
        (1, 20),
        (2, 20),
        (2, 3),
        (4, 20),
        (4, 5),
        (5, 6),
        (6, 7),
        (7, 21),
        (7, 22),
        (8, 20),
        (8, 9),
        (9, 10),
        (10, 11),
        (11, 23),
        (11, 24),
        (12, 13),
        (13, 14),
        (14, 15),
        (16, 17),
        (17, 18),
        (18, 19),
    ),  # fmt: skip
    center=20,
    coarse_levels=(
        PyramidLevel(
            kept=(0, 2, 5, 7, 9, 11, 13, 14, 17, 18, 20),
            edges=(
                (0, 10),
                (0, 6),
                (0, 8),
                (1, 10),
                (2, 10),
                (2, 3),
                (4, 10),
                (4, 5),
                (6, 7),
                (8, 9),
            ),  # fmt: skip
            center=10,
            upsample=(
                (1, 0, 10),
                (3, 1),
                (4, 2, 10),
                (6, 2, 3),
                (8, 4, 10),
                (10, 4, 5),
                (12, 0, 6),
                (15, 7),
                (16, 0, 8),
                (19, 9),
                (21, 3),
                (22, 3),
                (23, 5),
                (24, 5),
            ),  # fmt: skip
        ),
        PyramidLevel(
            kept=(2, 4, 6, 8, 10),
            edges=((0, 4), (1, 4), (2, 4), (2, 3), (3, 4)),
            center=4,
            upsample=((0, 2, 3, 4), (1, 4), (3, 0), (5, 1), (7, 2), (9, 3)),
        ),
        PyramidLevel(
            kept=(4,),
            edges=(),
            center=0,
            upsample=((0, 0), (1, 0), (2, 0), (3, 0)),
            upsample_scale=0.5,
        ),
    ),
    channels=3,
)

# The authors' 2-D Human3.6M layout (16 joints, pelvis-rooted, thorax centre).
H36M16_JOINTS = (
    "Hip", "RightHip", "RightKnee", "RightFoot", "LeftHip", "LeftKnee", "LeftFoot", "Spine",
    "Thorax", "Head", "LeftShoulder", "LeftElbow", "LeftWrist", "RightShoulder", "RightElbow",
    "RightWrist",
)  # fmt: skip

H36M16 = Skeleton(
    name="h36m16",
    joint_names=H36M16_JOINTS,
    parents=(-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 8, 10, 11, 8, 13, 14),
    edges=(
        (0, 1),
        (0, 4),
        (0, 7),
        (1, 2),
        (2, 3),
        (4, 5),
        (5, 6),
        (7, 8),
        (8, 9),
        (8, 10),
        (8, 13),
        (10, 11),
        (11, 12),
        (13, 14),
        (14, 15),
    ),  # fmt: skip
    center=8,
    coarse_levels=(
        PyramidLevel(
            kept=(0, 2, 5, 8, 9, 11, 14),
            edges=((0, 1), (0, 2), (0, 3), (3, 4), (3, 5), (3, 6)),
            center=3,
            upsample=(
                (1, 0, 1),
                (3, 1),
                (4, 0, 2),
                (6, 2),
                (7, 0, 3),
                (10, 3, 5),
                (12, 5),
                (13, 3, 6),
                (15, 6),
            ),  # fmt: skip
        ),
        PyramidLevel(
            kept=(0, 3),
            edges=((0, 1),),
            center=1,
            upsample=((1, 0), (2, 0), (4, 1), (5, 1), (6, 1)),
        ),
        PyramidLevel(
            kept=(1,),
            edges=(),
            center=0,
            upsample=((0, 0),),
            upsample_scale=0.5,
        ),
    ),
    channels=2,
)

SKELETONS: dict[str, Skeleton] = {"ntu25": NTU25, "h36m16": H36M16}
# Accepted spellings (the authors' ``dataset`` argument and short names).
ALIASES = {"ntu": "ntu25", "ntu25": "ntu25", "h36m": "h36m16", "h36m16": "h36m16"}


def skeleton_for_joints(n_joints: int) -> Skeleton:
    """The layout with ``n_joints`` joints (25: NTU RGB+D, 16: the authors' H3.6M)."""
    for sk in SKELETONS.values():
        if sk.num_joints == n_joints:
            return sk
    counts = ", ".join(f"{s.num_joints} ({s.name})" for s in SKELETONS.values())
    raise ValueError(f"no skeleton layout has {n_joints} joints (known: {counts})")


def get_skeleton(name: str) -> Skeleton:
    """Look a skeleton up by name (``ntu25``, ``ntu``, ``h36m16`` or ``h36m``)."""
    key = ALIASES.get(str(name).lower())
    if key is None:
        raise KeyError(f"unknown skeleton {name!r}; expected one of {sorted(ALIASES)}")
    return SKELETONS[key]
