"""The NTU-25 source skeleton, the retargeting roles and the project's reference armature.

Names and parents are data in ``presets/ntu25.json`` (the same as ``docs/CONVENTIONS.md``).

A *role* is one body segment of the source skeleton that drives a chain of target bones:
``a -> b`` is the segment the chain is aimed along, ``ref`` the second direction that fixes the
twist about it (see docs/RIGS.md for the table).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

PRESET_DIR = Path(__file__).resolve().parent / "presets"


@cache
def _ntu_doc() -> dict:
    return json.loads((PRESET_DIR / "ntu25.json").read_text(encoding="utf-8"))


NTU_JOINTS: tuple[str, ...] = tuple(_ntu_doc()["ntu_joints"])
NTU_PARENTS: tuple[int, ...] = tuple(_ntu_doc()["ntu_parents"])
J = {name: i for i, name in enumerate(NTU_JOINTS)}


@dataclass(frozen=True)
class Role:
    """A source segment ``a -> b`` and how its twist is fixed.

    ``ref`` is ``("vec", p, q)`` (direction ``q - p``) or ``("limb", s, m, e, bend)``: the normal
    of the plane through joints ``s, m, e``; at rest that normal is built from the body's facing
    with ``bend`` = +1 (the limb folds forward, arms) or -1 (backward, legs).
    ``mode`` is ``"bend"`` (a chain shares the whole rotation: spine, neck) or ``"twist"`` (a chain
    of collinear bones shares only the twist: limb twist bones).
    """

    a: str
    b: str
    ref: tuple
    mode: str = "twist"


def _sided() -> dict[str, Role]:
    roles = {}
    for s, side in (("L", "Left"), ("R", "Right")):
        roles[f"clavicle.{s}"] = Role(
            "SpineShoulder", f"Shoulder{side}", ("vec", "SpineMid", "SpineShoulder")
        )
        arm = ("limb", f"Shoulder{side}", f"Elbow{side}", f"Wrist{side}", 1.0)
        roles[f"upper_arm.{s}"] = Role(f"Shoulder{side}", f"Elbow{side}", arm)
        roles[f"forearm.{s}"] = Role(f"Elbow{side}", f"Wrist{side}", arm)
        roles[f"hand.{s}"] = Role(
            f"Wrist{side}", f"Hand{side}", ("vec", f"Wrist{side}", f"Thumb{side}")
        )
        leg = ("limb", f"Hip{side}", f"Knee{side}", f"Ankle{side}", -1.0)
        roles[f"thigh.{s}"] = Role(f"Hip{side}", f"Knee{side}", leg)
        roles[f"shin.{s}"] = Role(f"Knee{side}", f"Ankle{side}", leg)
        roles[f"foot.{s}"] = Role(
            f"Ankle{side}", f"Foot{side}", ("vec", f"Ankle{side}", f"Knee{side}")
        )
    return roles


HIPS = ("vec", "HipRight", "HipLeft")
SHOULDERS = ("vec", "ShoulderRight", "ShoulderLeft")
ROLES: dict[str, Role] = {
    # the pelvis is aimed along the hip line, twisted by the lower spine
    "pelvis": Role("HipRight", "HipLeft", ("vec", "SpineBase", "SpineMid"), "bend"),
    "spine": Role("SpineBase", "SpineMid", HIPS, "bend"),
    "chest": Role("SpineMid", "SpineShoulder", SHOULDERS, "bend"),
    "neck": Role("SpineShoulder", "Neck", SHOULDERS, "bend"),
    "head": Role("Neck", "Head", SHOULDERS, "bend"),
    **_sided(),
}
ROLE_NAMES = tuple(ROLES)


@dataclass
class ReferenceRig:
    """The NTU-25 reference armature (metres, T-pose, facing -Y, ``.L`` bones at +X).

    ``parents`` are indices (``-1`` root); ``rolls`` in radians (``edit_bone.roll``).
    """

    names: list[str]
    parents: list[int]
    heads: np.ndarray
    tails: np.ndarray
    rolls: np.ndarray

    @property
    def parent_names(self) -> list[str | None]:
        return [self.names[p] if p >= 0 else None for p in self.parents]

    def rest(self):
        from .rest import RigRest

        return RigRest.from_heads_tails(
            self.names, self.parents, self.heads, self.tails, self.rolls
        )


def reference_rig() -> ReferenceRig:
    """The project's own rig, as edit-bone data the add-on can build in Blender."""
    bones = _ntu_doc()["bones"]
    names = [b["name"] for b in bones]
    parents = [names.index(b["parent"]) if b["parent"] else -1 for b in bones]
    return ReferenceRig(
        names,
        parents,
        np.array([b["head"] for b in bones], dtype=np.float64),
        np.array([b["tail"] for b in bones], dtype=np.float64),
        np.array([b.get("roll", 0.0) for b in bones], dtype=np.float64),
    )
