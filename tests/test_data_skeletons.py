"""``prepare`` on BVH skeletons other than the Daz one: real CMU takes written with other
hierarchies, names, channel orders, units and up axes (tests/skeleton_support.py) give the Daz
windows back; a non-humanoid is refused naming the file."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest
from skeleton_support import NAMES, convert, write_rig

from model_runtime.data import dataset
from model_runtime.data.__main__ import main
from model_runtime.data.bvh import read_bvh
from model_runtime.data.cmu import LEAD_IN_FRAMES, daz_to_ntu25, read_clip
from model_runtime.data.errors import BvhError
from model_runtime.data.humanoid import UNITS, _choose_units, starts_at_rest
from model_runtime.data.ntu25 import INDEX, JOINTS
from model_runtime.data.windows import cut_windows

TAKES = ("02_01", "10_03")  # a walk and a kick
# (suffix, skeleton, units, up axis, channel order, what prepare must say)
VARIANTS = (
    ("max", "max", "in", "Y", "ZYX", "up +Y, inches"),
    ("asf", "asf", "m", "Z", "XYZ", "up +Z, metres"),
    ("bare", "bare", "mm", "Z", "ZXY", "up +Z, millimetres"),
    ("mb", "max", "cmu", "Y", "ZXY", "up +Y, CMU ASF units"),
)
# Agreement with the Daz windows of the same take, metres (docs/DATA.md, "Other skeletons"):
# bone heads are the same points; SpineMid is halfway along the spine path instead of the middle
# of the Daz abdomen (8 mm apart); without fingers or a head top (``bare``) Head and the hand
# points are extrapolated from Daz proportions.
EXACT = 1e-4
TOLERANCE = {"SpineMid": 0.012}
BARE = {"Head": 0.008, "HandLeft": 0.005, "HandRight": 0.005, "HandTipLeft": 0.025, "HandTipRight": 0.025, "ThumbLeft": 0.02,
        "ThumbRight": 0.02}  # fmt: skip
LIMBS = [("HipLeft", "KneeLeft"), ("KneeLeft", "AnkleLeft"), ("AnkleLeft", "FootLeft"),
         ("ShoulderLeft", "ElbowLeft"), ("ElbowLeft", "WristLeft"), ("WristLeft", "HandLeft"),
         ("HandLeft", "HandTipLeft"), ("WristLeft", "ThumbLeft"), ("Neck", "Head")]  # fmt: skip
LIMBS += [(a.replace("Left", "Right"), b.replace("Left", "Right")) for a, b in LIMBS[:-1]]


def _daz_path(shared_dir, take):
    return shared_dir / "data" / "cmu_daz_bvh" / "bvh" / take[:2] / f"{take}.bvh.xz"


@pytest.fixture(scope="module")
def source(shared_dir, tmp_path_factory):
    """A labelled folder with the Daz takes and every variant of each."""
    root = tmp_path_factory.mktemp("skel")
    (root / "data" / "sub").mkdir(parents=True)
    os.symlink(shared_dir / "data" / "cmu_daz_bvh", root / "data" / "cmu_daz_bvh")
    with open(shared_dir / "data" / "cmu_daz_bvh" / "labels.csv", newline="") as f:
        rows = {os.path.basename(r["file"]).split(".")[0]: r for r in csv.DictReader(f)}
    out = []
    for take in TAKES:
        out.append(rows[take])
        for suffix, kind, units, up, order, _ in VARIANTS:
            name = f"{take}_{suffix}.bvh"
            convert(_daz_path(shared_dir, take), root / "data" / name, kind, units, up, order)
            out.append({**rows[take], "file": f"data/{name}"})
    with open(root / "data" / "sub" / "labels.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[TAKES[0]]))
        w.writeheader()
        w.writerows(out)
    return root / "data" / "sub"


@pytest.fixture(scope="module")
def prepared(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("npz") / "d.npz"
    args = ["prepare", "--source", str(source), "--out", str(out), "--min-clips", "1",
            "--split", "none", "--T", "32", "--stride", "16", "--no-progress"]  # fmt: skip
    import contextlib
    import io

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(args) == 0
    with np.load(out, allow_pickle=False) as f:
        d = {k: f[k] for k in f.files}
    return d, printed.getvalue()


def _windows(d, clip):
    m = d["clip"] == clip
    x = dataset.to_metres(d["x"][m], d["norm_min"], d["norm_max"])
    return x.transpose(0, 2, 3, 1), d["start"][m]  # (W, T, V, 3)


def test_every_skeleton_is_recognised_and_reported(prepared):
    d, printed = prepared
    kinds = dict(zip(d["clips"], d["clip_skeleton"]))
    how = dict(zip(d["clips"], d["clip_skeleton_how"]))
    for take in TAKES:
        assert kinds[take] == "daz" and "Daz CMU table" in how[take]
        for suffix, *_, said in VARIANTS:
            clip = f"{take}_{suffix}"
            assert kinds[clip] == "matched", clip
            assert "humanoid matcher" in how[clip] and said in how[clip], how[clip]
            line = next(ln for ln in printed.splitlines() if ln.startswith("skeleton") and
                        said in ln and clip in ln)  # fmt: skip
            assert "clip(s)" in line
    assert "fingers extrapolated" in how[f"{TAKES[0]}_bare"]


def _expected_roles(kind):
    n = {k: v for k, v in NAMES[kind].items() if k not in ("l", "r")}
    roles = {"pelvis": [n["root"]], "spine": [n["lowerback"], n["upperback"]],
             "chest": [n["thorax"]], "neck": [n["lowerneck"], n["upperneck"]], "head": [n["head"]]}  # fmt: skip
    for s, side in (("l", "L"), ("r", "R")):
        f = NAMES[kind][s]
        for role, key in (("thigh", "thigh"), ("shin", "shin"), ("foot", "foot"),
                          ("clavicle", "clavicle"), ("upper_arm", "humerus"),
                          ("forearm", "radius")):  # fmt: skip
            roles[f"{role}.{side}"] = [n[key].format(**f)]
        roles[f"hand.{side}"] = [n[k].format(**f) for k in ("wrist", "hand") if n[k]]
    return roles


@pytest.mark.parametrize("suffix", ["max", "asf", "mb"])
def test_every_role_is_the_right_joint(source, suffix):
    kind = next(v[1] for v in VARIANTS if v[0] == suffix)
    _, smap = read_clip(source.parent / f"{TAKES[0]}_{suffix}.bvh", 120.0, 30.0)
    assert smap.roles == _expected_roles(kind)
    assert smap.confidence == 1.0 and smap.uncertain == ()


@pytest.mark.parametrize("suffix", [v[0] for v in VARIANTS])
def test_windows_agree_with_the_daz_skeleton(prepared, suffix):
    d, _ = prepared
    tol = np.array([TOLERANCE.get(n, BARE.get(n, EXACT) if suffix == "bare" else EXACT)
                    for n in JOINTS])  # fmt: skip
    for take in TAKES:
        ref, ref_start = _windows(d, take)
        got, start = _windows(d, f"{take}_{suffix}")
        assert len(ref) > 0 and np.array_equal(start, ref_start)
        err = np.linalg.norm(got - ref, axis=-1).max(axis=(0, 1))  # per joint
        bad = {n: round(float(e), 4) for n, e, t in zip(JOINTS, err, tol) if e > t}
        assert not bad, (take, suffix, bad)


@pytest.mark.parametrize("suffix", [v[0] for v in VARIANTS])
def test_stature_and_rigid_bones(source, suffix):
    """At the capture rate (no anti-alias filter, which bends a fast foot by up to 3 % at
    30 fps for every skeleton alike), each limb keeps its length to 1 % in every window."""
    for take in TAKES:
        j, _ = read_clip(source.parent / f"{take}_{suffix}.bvh", 120.0, 120.0)
        w, _ = cut_windows(j, 128, 64)  # about 1 s, as the 32-frame windows at 30 fps
        crown = np.linalg.norm(w[..., INDEX["Head"], :] - w[..., INDEX["Neck"], :], axis=-1)
        feet = w[..., [INDEX["FootLeft"], INDEX["FootRight"]], 2].min(axis=-1)
        stature = np.percentile(w[..., INDEX["Head"], 2] + crown - feet, 90)
        assert 1.4 <= stature <= 2.0, (take, suffix, stature)
        for a, b in LIMBS:
            n = np.linalg.norm(w[..., INDEX[a], :] - w[..., INDEX[b], :], axis=-1)  # (W, T)
            change = (n.max(axis=1) - n.min(axis=1)) / n.mean(axis=1)
            assert change.max() <= 0.01, (take, suffix, a, b, change.max())


def test_lead_in_dropped_only_when_frame_0_is_the_rest_pose(shared_dir, tmp_path):
    src = _daz_path(shared_dir, "02_01")
    convert(src, tmp_path / "a.bvh", "asf", "m", "Z", "XYZ")
    text = (tmp_path / "a.bvh").read_text().split("\n")
    at = text.index("MOTION")
    n = int(text[at + 1].split()[1])
    del text[at + 3]  # frame 0, the converter's T-pose
    text[at + 1] = f"Frames: {n - 1}"
    (tmp_path / "b.bvh").write_text("\n".join(text))
    daz = daz_to_ntu25(read_bvh(src))
    a, smap = read_clip(tmp_path / "a.bvh", 120.0, 120.0)
    assert starts_at_rest(read_bvh(tmp_path / "a.bvh"), smap)
    assert len(a) == n - LEAD_IN_FRAMES
    b, smap = read_clip(tmp_path / "b.bvh", 120.0, 120.0)
    assert not starts_at_rest(read_bvh(tmp_path / "b.bvh"), smap)
    assert len(b) == n - 1  # every frame kept
    direct = [INDEX[j] for j in ("SpineBase", "KneeLeft", "WristRight", "FootLeft")]
    np.testing.assert_allclose(b[:, direct], daz[1:, direct], atol=1e-6)


@pytest.mark.parametrize(
    "height, units",
    [(1.6, "m"), (172.0, "cm"), (1530.0, "mm"), (66.0, "in"), (29.5, "cmu"), (1.1, "m")],
)
def test_units_from_the_rest_height(height, units):
    assert _choose_units(height, None, "x.bvh") == units
    assert _choose_units(height, "cm", "x.bvh") == "cm"  # named: taken as it is
    assert set(UNITS) == {"m", "cm", "mm", "in", "cmu"}


@pytest.mark.parametrize("height", [7.0, 0.3, 9000.0])
def test_implausible_rest_height_asks_for_the_units(height):
    with pytest.raises(BvhError, match=r"x\.bvh: rest height .*--units"):
        _choose_units(height, None, "x.bvh")


def test_units_option_overrides_the_detection(shared_dir, tmp_path):
    convert(_daz_path(shared_dir, "02_01"), tmp_path / "a.bvh", "max", "in", "Y", "ZYX")
    auto, smap = read_clip(tmp_path / "a.bvh", 120.0, 30.0)
    assert smap.units == "in"
    cm, smap = read_clip(tmp_path / "a.bvh", 120.0, 30.0, units="cm")
    assert smap.units == "cm"
    np.testing.assert_allclose(cm, auto * 0.01 / 0.0254)


def _quadruped():
    """A dog: horizontal spine, four legs to the floor, neck and tail (metres, Z up)."""
    j = [("root", -1, (0, 0.5, 1.0)), ("spine", 0, (0, 0.0, 1.02)), ("chest", 1, (0, -0.45, 1.05)),
         ("neck", 2, (0, -0.7, 1.35)), ("head", 3, (0, -0.95, 1.3)), ("tail", 0, (0, 0.8, 0.7))]  # fmt: skip
    for s, x in (("L", 0.15), ("R", -0.15)):
        k = len(j)
        j += [(f"thigh{s}", 0, (x, 0.45, 0.95)), (f"shin{s}", k, (x, 0.5, 0.55)),
              (f"foot{s}", k + 1, (x, 0.55, 0.12)), (f"toe{s}", k + 2, (x, 0.5, 0.0)),
              (f"upperArm{s}", 2, (x, -0.45, 0.9)), (f"foreArm{s}", k + 4, (x, -0.45, 0.5)),
              (f"hand{s}", k + 5, (x, -0.45, 0.12)), (f"finger{s}", k + 6, (x, -0.5, 0.0))]  # fmt: skip
    return [a for a, _, _ in j], [p for _, p, _ in j], [h for _, _, h in j]


def _source_with(tmp_path, files):
    (tmp_path / "data" / "sub").mkdir(parents=True, exist_ok=True)
    rows = "".join(f"data/{name},1,walk,x,30,8\n" for name in files)
    (tmp_path / "data" / "sub" / "labels.csv").write_text(
        "file,subject,action,description,fps,frames\n" + rows
    )
    return tmp_path / "data" / "sub"


@pytest.mark.parametrize("what", ["quadruped", "chain"])
def test_a_non_humanoid_is_refused_naming_the_file(tmp_path, capsys, what):
    if what == "quadruped":
        names, parents, heads = _quadruped()
    else:
        names = [f"seg{i}" for i in range(12)]
        parents, heads = list(range(-1, 11)), [(0, 0, 0.15 * i) for i in range(12)]
    src = _source_with(tmp_path, [f"{what}.bvh"])
    write_rig(tmp_path / "data" / f"{what}.bvh", names, parents, heads)
    out = tmp_path / "d.npz"
    args = ["prepare", "--source", str(src), "--out", str(out), "--min-clips", "1", "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"{what}.bvh: not a humanoid skeleton" in err, err
    assert ("single chain" in err) == (what == "chain")
    assert not out.exists()
