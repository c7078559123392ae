"""NTU RGB+D 25-joint names and parents for the data package, from ``model_runtime.skeletons``
(the project's single source), plus the left/right tables the data pipeline needs."""

from __future__ import annotations

from ..skeletons import NTU25
from ..symmetry import mirror_index

JOINTS: tuple[str, ...] = tuple(NTU25.joint_names)
PARENTS: tuple[int, ...] = tuple(NTU25.parents)
V = len(JOINTS)
INDEX = {name: i for i, name in enumerate(JOINTS)}
#: joint index -> its left/right counterpart (itself on the midline), for mirroring
MIRROR: tuple[int, ...] = tuple(int(i) for i in mirror_index(NTU25))
LEFT = tuple(i for i, n in enumerate(JOINTS) if n.endswith("Left"))
RIGHT = tuple(i for i, n in enumerate(JOINTS) if n.endswith("Right"))
