"""Preset files: the shipped ones load and fit their rigs; bad ones fail with clear errors."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

import rigs
from rigs.synthetic import synthetic_motion

SHIPPED = ["auto_rig_pro", "character_creator", "cmu_asf", "cmu_daz", "cmu_motionbuilder",
           "daz_genesis8", "daz_genesis9", "makehuman", "mixamo", "ntu25", "rigify",
           "rigify_metarig", "smpl", "smplx", "ue5_manny", "unity_humanoid", "vroid"]  # fmt: skip


def test_every_shipped_preset_is_listed():
    assert rigs.builtin_presets() == sorted(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_preset_fits_its_hierarchy(name):
    preset = rigs.load_preset(name)
    assert set(preset.roles) == set(rigs.ROLE_NAMES)
    if name == "ntu25":
        ref = rigs.reference_rig()
        bones = dict(zip(ref.names, ref.parent_names))
    else:
        bones = preset.hierarchy
    preset.validate(list(bones))
    for chain in preset.roles.values():  # every chain runs parent first
        for parent, child in zip(chain, chain[1:]):
            p = bones[child]
            while p is not None and p != parent:
                p = bones[p]
            assert p == parent, (name, chain)


def test_ntu25_file_matches_the_model_skeleton():
    skeletons = pytest.importorskip("model_runtime.skeletons")
    assert rigs.NTU_JOINTS == skeletons.NTU25.joint_names
    assert rigs.NTU_PARENTS == skeletons.NTU25.parents


def test_save_and_load_round_trip(tmp_path):
    preset = rigs.load_preset("mixamo")
    path = preset.save(tmp_path / "my_rig.json")
    again = rigs.load_preset(str(path))
    assert again.roles == preset.roles and again.points == preset.points
    assert again.root == preset.root and again.hierarchy == preset.hierarchy
    assert [p.name for p in tmp_path.iterdir()] == ["my_rig.json"]  # no temporary left
    umask = os.umask(0o022)
    os.umask(umask)  # a saved preset has the mode of any new file, not mkstemp's 0600
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_auto_map_result_saves_and_retargets(tmp_path):
    ref = rigs.reference_rig()
    rest = ref.rest()
    auto = rigs.auto_map(ref.names, ref.parents, rest)
    loaded = rigs.load_preset(str(auto.save(tmp_path / "auto.json")))
    x, _ = synthetic_motion(30)
    a = rigs.retarget(x, rest, auto)
    b = rigs.retarget(x, rest, loaded)
    assert np.array_equal(a.rotations, b.rotations)


def test_missing_and_duplicate_bones_are_listed_together():
    rest = rigs.reference_rig().rest()
    preset = rigs.load_preset("ntu25")
    preset.roles["hand.L"] = ["Hand_L_typo"]
    preset.roles["foot.R"] = ["Knee.R"]
    preset.roles["shin.L"] = ["Shin.L", "Foot.L"]
    preset.roles["foot.L"] = ["Foot.L"]
    with pytest.raises(rigs.PresetError) as err:
        rigs.retarget(synthetic_motion(5)[0], rest, preset)
    msg = str(err.value)
    assert "'ntu25'" in msg and "Hand_L_typo" in msg and "Knee.R" in msg
    assert "Foot.L (shin.L, foot.L)" in msg


def _write(tmp_path, text):
    p = tmp_path / "bad.json"
    p.write_text(text)
    return p


def test_malformed_file_names_file_and_line(tmp_path):
    p = _write(
        tmp_path, '{\n  "format": "kinetic-gan-rig-preset",\n  "version": 1,\n  "roles": {,}\n}\n'
    )
    with pytest.raises(rigs.PresetError, match=r"bad\.json:4: not valid JSON"):
        rigs.load_preset(str(p))


def test_duplicate_role_is_an_error(tmp_path):
    doc = '{\n "format": "kinetic-gan-rig-preset",\n "version": 1,\n "roles": {\n  "head": ["Head"],\n  "head": ["Neck"]\n }\n}\n'
    with pytest.raises(rigs.PresetError, match=r"bad\.json:5: duplicate key 'head'"):
        rigs.load_preset(str(_write(tmp_path, doc)))


@pytest.mark.parametrize(
    "change,match",
    [
        ({"format": "something"}, "field 'format'"),
        ({"version": 2}, "field 'version'"),
        ({"roles": {"tail": ["Bone"]}}, "unknown role 'tail'"),
        ({"roles": {"head": []}}, r"roles\.head"),
        ({"points": {"Nose": ["Head", 1.0]}}, "unknown NTU joint 'Nose'"),
        ({"points": {"Head": ["Head"]}}, r"points\.Head"),
        ({"colour": "red"}, "unknown field 'colour'"),
        ({"root": 3}, "field 'root'"),
    ],
)
def test_bad_fields_are_named(tmp_path, change, match):
    doc = {
        "format": "kinetic-gan-rig-preset",
        "version": 1,
        "name": "x",
        "roles": {"head": ["Head"]},
    }
    doc.update(change)
    with pytest.raises(rigs.PresetError, match=match):
        rigs.load_preset(str(_write(tmp_path, json.dumps(doc, indent=1))))


def test_unknown_preset_name():
    with pytest.raises(rigs.PresetError, match="no preset 'nope'.*mixamo"):
        rigs.load_preset("nope")


def test_root_below_a_mapped_bone_is_refused():
    rest = rigs.reference_rig().rest()
    preset = rigs.load_preset("ntu25")
    preset.root = "Chest"
    with pytest.raises(rigs.PresetError, match="root bone 'Chest'.*'Spine'"):
        rigs.retarget(synthetic_motion(5)[0], rest, preset)


def rig_for(preset: rigs.Preset) -> rigs.RigRest:
    """A rest pose with the preset's bone names and hierarchy on the reference rig's geometry:
    each role's chain splits the reference bone of that role; other bones sit at their parent's
    tail."""
    ref = rigs.reference_rig()
    ref_roles = rigs.load_preset("ntu25").roles
    geo = {}
    for role, chain in preset.roles.items():
        i = ref.names.index(ref_roles[role][0])
        h, t = ref.heads[i], ref.tails[i]
        for k, bone in enumerate(chain):
            geo[bone] = (h + (t - h) * k / len(chain), h + (t - h) * (k + 1) / len(chain))
    names = list(preset.hierarchy)
    done = {}

    def place(b):
        if b in done:
            return done[b]
        if b in geo:
            done[b] = geo[b]
        else:
            p = preset.hierarchy[b]
            ph, pt = place(p) if p else (np.zeros(3), np.array([0.0, 0.0, 0.1]))
            done[b] = (pt, pt + (pt - ph) * 0.3 + [0.0, 0.0, 1e-3])
        return done[b]

    heads = np.array([place(b)[0] for b in names])
    tails = np.array([place(b)[1] for b in names])
    return rigs.RigRest.from_heads_tails(names, [preset.hierarchy[b] for b in names], heads, tails)


@pytest.mark.parametrize("name", [n for n in SHIPPED if n != "ntu25"])
def test_shipped_preset_retargets_exactly(name):
    """Every shipped preset drives a rig with its names: each role's chain lies on the source
    segment, the motion has no NaN and auto_map finds the same mapping on it."""
    preset = rigs.load_preset(name)
    rest = rig_for(preset)
    x, _ = synthetic_motion(60, seed=4)
    res = rigs.retarget(x, rest, preset, foot_lock=True)
    assert np.isfinite(res.rotations).all() and np.isfinite(res.root_location).all()
    assert res.root_bone == preset.root
    res = rigs.retarget(x, rest, preset, foot_lock=False)
    plan = rigs.retarget_plan(rest, preset)
    heads, tails = rigs.pose_heads_tails(rest, res.rotations, res.root_location, res.root_bone)
    for rp in plan.roles:
        b, f = plan.point_src[rp.role.b]
        end = heads[:, b] + f * (tails[:, b] - heads[:, b])
        start = heads[:, rp.chain[0]]
        if rp.name == "pelvis":
            b, f = plan.point_src["HipRight"]
            start = heads[:, b] + f * (tails[:, b] - heads[:, b])
        src = x[:, rigs.skeleton.J[rp.role.b]] - x[:, rigs.skeleton.J[rp.role.a]]
        v = end - start
        cos = np.sum(v * src, -1) / np.linalg.norm(v, axis=-1) / np.linalg.norm(src, axis=-1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-3, (name, rp.name)
    auto = rigs.auto_map(rest.names, rest.parents, rest)
    assert auto.roles == preset.roles


def test_twist_bones_share_the_limb_twist(shared_dir):
    """UE5's twist bones: same direction as their limb, a set share of its twist, and the
    mapping auto_map proposes is the shipped one."""
    cmu = pytest.importorskip("model_runtime.data.cmu")
    x = cmu.clip_to_ntu25(shared_dir / "data/cmu_daz_bvh/bvh/05/05_02.bvh.xz", 120.0, 30.0)[2:150]
    preset = rigs.load_preset("ue5_manny")
    rest = rig_for(preset)
    assert rigs.auto_map(rest.names, rest.parents, rest).twist == preset.twist
    res = rigs.retarget(x, rest, preset, foot_lock=False)
    world = res.world_rotations
    plan = rigs.retarget_plan(rest, preset)
    largest = 0.0
    for bone, (role, frac) in preset.twist.items():
        rp = plan.by_name[role]
        limb, tw = world[:, rp.chain[-1]], world[:, rest.index(bone)]
        axis = rp.rest_dir
        assert np.allclose(tw @ axis, limb @ axis, atol=1e-9)  # same direction
        parent = np.swapaxes(world[:, rest.parents[rp.chain[0]]], -1, -2)
        full = rigs.linalg.twist_angle(parent @ limb, axis)
        part = rigs.linalg.twist_angle(parent @ tw, axis)
        assert np.allclose(part, frac * full, atol=1e-6), bone
        largest = max(largest, np.abs(full).max())
    assert largest > 0.3  # the test motion does twist the limbs


def test_preset_built_in_code_is_checked_too():
    rest = rigs.reference_rig().rest()
    preset = rigs.Preset(
        name="code", roles={"head": ["Head"], "tail": ["Neck"]}, points={"Nose": ("Head", 1.0)}
    )
    with pytest.raises(rigs.PresetError, match="unknown roles: tail.*unknown NTU joints: Nose"):
        rigs.retarget(synthetic_motion(5)[0], rest, preset)


def _preset_doc(**change) -> dict:
    doc = {"format": "kinetic-gan-rig-preset", "version": 1, "name": "x",
           "roles": {"head": ["Head"]}}  # fmt: skip
    doc.update(change)
    return doc


@pytest.mark.parametrize(
    "change,match",
    [
        ({"points": [["Head", "Head", 1.0]]}, r"field 'points' must be an object.*got list"),
        ({"twist": ["Head_twist", "head", 0.5]}, r"field 'twist' must be an object.*got list"),
        ({"hierarchy": ["Head"]}, r"field 'hierarchy' must be an object"),
        ({"hierarchy": {"Head": 3}}, r"hierarchy\.Head: the parent must be a bone name"),
        ({"points": {"Head": ["Head", True]}}, r"points\.Head: .*finite"),
        ({"name": ["x"]}, "field 'name' must be a string"),
    ],
)
def test_wrong_types_in_optional_fields_are_named(tmp_path, change, match):
    with pytest.raises(rigs.PresetError, match=match):
        rigs.load_preset(str(_write(tmp_path, json.dumps(_preset_doc(**change), indent=1))))


@pytest.mark.parametrize("const", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_fractions_are_refused_with_their_line(tmp_path, const):
    text = json.dumps(_preset_doc(points={"Head": ["Head", 0.5]}), indent=1).replace("0.5", const)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if const in s)
    with pytest.raises(rigs.PresetError, match=rf"bad\.json:{line}: .*not a number"):
        rigs.load_preset(str(_write(tmp_path, text)))


def test_deeply_nested_json_is_a_preset_error(tmp_path):
    p = _write(tmp_path, '{"roles": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(rigs.PresetError, match=r"bad\.json: .*nested too deeply"):
        rigs.load_preset(str(p))


def test_latin1_bytes_name_the_line_and_a_bom_is_accepted(tmp_path):
    text = json.dumps(_preset_doc(description="r\u00e9sum\u00e9"), indent=1, ensure_ascii=False)
    p = tmp_path / "latin.json"
    p.write_bytes(text.encode("latin-1"))
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "description" in s)
    with pytest.raises(rigs.PresetError, match=rf"latin\.json:{line}: not UTF-8 .*byte 0xe9"):
        rigs.load_preset(str(p))
    p.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    pre = rigs.load_preset(str(p))
    assert pre.roles == {"head": ["Head"]} and pre.description == "r\u00e9sum\u00e9"
    assert rigs.parse_preset("\ufeff" + text).name == "x"
