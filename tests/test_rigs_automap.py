"""auto_map: every shipped rig and other common naming schemes, from names and hierarchy only."""

from __future__ import annotations

import pytest

import rigs

SHIPPED = [n for n in rigs.builtin_presets() if n != "ntu25"]


@pytest.mark.parametrize("name", SHIPPED)
def test_recognises_every_shipped_rig(name):
    preset = rigs.load_preset(name)
    names = list(preset.hierarchy)
    parents = [preset.hierarchy[b] for b in names]
    auto = rigs.auto_map(names, parents)
    assert auto.roles == preset.roles
    assert auto.root == preset.root
    assert auto.confidence == 1.0 and auto.unmapped == []


def test_recognises_the_reference_rig():
    ref = rigs.reference_rig()
    auto = rigs.auto_map(ref.names, ref.parents, ref.rest())
    assert auto.roles == rigs.load_preset("ntu25").roles


def _humanoid(name_of):
    """A generic 21-bone humanoid hierarchy, bones named by ``name_of(part, side)``."""
    bones = [("hips", None, None), ("spine", None, "hips"), ("spine1", None, "spine"),
             ("chest", None, "spine1"), ("neck", None, "chest"), ("head", None, "neck")]  # fmt: skip
    for s in ("L", "R"):
        bones += [("clavicle", s, "chest"), ("upperarm", s, ("clavicle", s)),
                  ("forearm", s, ("upperarm", s)), ("hand", s, ("forearm", s)),
                  ("thigh", s, "hips"), ("calf", s, ("thigh", s)), ("foot", s, ("calf", s)),
                  ("toe", s, ("foot", s))]  # fmt: skip
    names = [name_of(p, s) for p, s, _ in bones]
    parents = []
    for _, _, par in bones:
        if par is None:
            parents.append(None)
        elif isinstance(par, tuple):
            parents.append(name_of(*par))
        else:
            parents.append(name_of(par, None))
    return names, parents


HIK = {"hips": "Hips", "spine": "Spine", "spine1": "Spine1", "chest": "Spine2", "neck": "Neck",
       "head": "Head", "clavicle": "Shoulder", "upperarm": "Arm", "forearm": "ForeArm",
       "hand": "Hand", "thigh": "UpLeg", "calf": "Leg", "foot": "Foot", "toe": "ToeBase"}  # fmt: skip
BLENDER = {"hips": "pelvis", "spine": "spine", "spine1": "spine.001", "chest": "chest",
           "neck": "neck", "head": "head", "clavicle": "shoulder", "upperarm": "upper_arm",
           "forearm": "forearm", "hand": "hand", "thigh": "thigh", "calf": "shin", "foot": "foot",
           "toe": "toe"}  # fmt: skip
UNITY = {"hips": "Hips", "spine": "Spine", "spine1": "Spine_1", "chest": "Chest", "neck": "Neck",
         "head": "Head", "clavicle": "Clavicle", "upperarm": "UpperArm", "forearm": "LowerArm",
         "hand": "Hand", "thigh": "Thigh", "calf": "Calf", "foot": "Foot", "toe": "Toes"}  # fmt: skip
BIPED = {"hips": "Pelvis", "spine": "Spine", "spine1": "Spine1", "chest": "Spine2", "neck": "Neck",
         "head": "Head", "clavicle": "Clavicle", "upperarm": "UpperArm", "forearm": "Forearm",
         "hand": "Hand", "thigh": "Thigh", "calf": "Calf", "foot": "Foot", "toe": "Toe0"}  # fmt: skip

SCHEMES = {
    "humanik": lambda p, s: "Character1_" + ({"L": "Left", "R": "Right"}.get(s, "")) + HIK[p],
    "blender": lambda p, s: BLENDER[p] + (f".{s}" if s else ""),
    "left_thigh": lambda p, s: ({"L": "Left_", "R": "Right_"}.get(s, "")) + UNITY[p],
    "lower_l": lambda p, s: UNITY[p].lower() + (f"_{s.lower()}" if s else ""),
    "biped": lambda p, s: "Bip01 " + (f"{s} " if s else "") + BIPED[p],
    "namespace": lambda p, s: "rig:" + ({"L": "left", "R": "right"}.get(s, "")) + HIK[p],
}


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_other_naming_schemes(scheme):
    name_of = SCHEMES[scheme]
    names, parents = _humanoid(name_of)
    auto = rigs.auto_map(names, parents)
    assert auto.unmapped == [] and auto.confidence == 1.0
    assert auto.roles["thigh.L"] == [name_of("thigh", "L")]
    assert auto.roles["shin.R"] == [name_of("calf", "R")]
    assert auto.roles["upper_arm.L"] == [name_of("upperarm", "L")]
    assert auto.roles["clavicle.R"] == [name_of("clavicle", "R")]
    assert auto.roles["foot.L"] == [name_of("foot", "L")]
    assert auto.roles["spine"] == [name_of("spine", None), name_of("spine1", None)]
    assert auto.roles["chest"] == [name_of("chest", None)]
    assert auto.roles["head"] == [name_of("head", None)]
    assert auto.root == name_of("hips", None)


def test_unknown_limb_names_follow_topology():
    names, parents = _humanoid(lambda p, s: BLENDER[p] + (f".{s}" if s else ""))
    names = ["bone_a.L" if n == "forearm.L" else n for n in names]
    parents = ["bone_a.L" if p == "forearm.L" else p for p in parents]
    auto = rigs.auto_map(names, parents)
    assert auto.roles["forearm.L"] == ["bone_a.L"]
    assert auto.roles["hand.L"] == ["hand.L"]
    assert 0.9 < auto.confidence < 1.0  # a guessed role scores less


def test_partial_rig_lists_what_it_could_not_place():
    names = ["Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg"]
    parents = [None, "Hips", "Spine", "Hips", "LeftUpLeg", "Hips", "RightUpLeg"]
    auto = rigs.auto_map(names, parents)
    assert "hand.L" in auto.unmapped and "foot.R" in auto.unmapped
    assert auto.roles["thigh.L"] == ["LeftUpLeg"] and auto.roles["pelvis"] == ["Hips"]
    assert auto.roles["spine"] == ["Spine"] and "chest" in auto.unmapped
    assert auto.confidence < 0.5
