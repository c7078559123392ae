"""Retargeting of NTU-25 joint positions onto arbitrary armatures (numpy only, no bpy).

Public API::

    from rigs import load_preset, RigRest, retarget, auto_map
    preset = load_preset("rigify")
    rest = RigRest.from_arrays(bone_names, parents, rest_matrices, lengths=lengths)
    res = retarget(joints, rest, preset, root_motion=True, in_place=False, foot_lock=True)
    heads, tails = pose_heads_tails(rest, res.rotations, res.root_location, res.root_bone)

``J`` (NTU joint name -> index) and the quaternion helpers are exported for the batch renderer,
which poses the reference rig from joints directly. See docs/RIGS.md for the conventions and the
preset file format.
"""

from .automap import auto_map
from .linalg import continuous_quats, matrix_to_quat, quat_to_matrix
from .preset import Preset, PresetError, builtin_presets, load_preset, parse_preset
from .rest import RigError, RigRest, bone_matrix, forward_kinematics, pose_heads_tails
from .skeleton import NTU_JOINTS, NTU_PARENTS, ROLE_NAMES, ROLES, J, ReferenceRig, reference_rig
from .solver import RetargetResult, retarget, retarget_plan
from .topology import NotHumanoidError

__all__ = [
    "J",
    "NTU_JOINTS",
    "NTU_PARENTS",
    "ROLES",
    "ROLE_NAMES",
    "NotHumanoidError",
    "Preset",
    "PresetError",
    "ReferenceRig",
    "RetargetResult",
    "RigError",
    "RigRest",
    "auto_map",
    "bone_matrix",
    "builtin_presets",
    "continuous_quats",
    "forward_kinematics",
    "load_preset",
    "matrix_to_quat",
    "parse_preset",
    "pose_heads_tails",
    "quat_to_matrix",
    "reference_rig",
    "retarget",
    "retarget_plan",
]
