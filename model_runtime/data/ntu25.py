"""NTU RGB+D 25-joint names and parents used by the data package.

``model_runtime.skeletons`` is the project's single source of these; this module re-exports them
when it is importable and otherwise carries the same tuples (a test keeps the two equal).
"""

from __future__ import annotations

_OWN_JOINTS = (
    "SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft",
    "HandLeft", "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft",
    "AnkleLeft", "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder",
    "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip
_OWN_PARENTS = (-1, 0, 20, 2, 20, 4, 5, 6, 20, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18, 1,
           7, 7, 11, 11)  # fmt: skip

JOINTS, PARENTS = _OWN_JOINTS, _OWN_PARENTS
try:  # the project-wide definition, once present
    from ..skeletons import NTU25 as _NTU25

    JOINTS = tuple(_NTU25.joint_names)
    PARENTS = tuple(_NTU25.parents)
except ImportError:  # pragma: no cover - only before model_runtime.skeletons exists
    pass

V = len(JOINTS)
INDEX = {name: i for i, name in enumerate(JOINTS)}
#: joint index -> its left/right counterpart (itself on the midline), for mirroring
MIRROR = tuple(
    INDEX[n.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")] for n in JOINTS
)
LEFT = tuple(i for i, n in enumerate(JOINTS) if n.endswith("Left"))
RIGHT = tuple(i for i, n in enumerate(JOINTS) if n.endswith("Right"))
