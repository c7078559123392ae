"""The batch renderer's NTU-format outputs read the way real NTU RGB+D files do (no bpy).

Each test writes clip files with the batch code from the bundled model's motion and reads them
back with a line reader that follows NTU's published file layout, not with the project's reader.
"""

import pickle
import textwrap
from pathlib import Path

import numpy as np
import pytest

from kinetic_gan_addon.batch.core import clipdata, motion, pyskl
from kinetic_gan_addon.batch.core.plan import build_plan
from kinetic_gan_addon.batch.core.spec import SpecError, check_classes, parse_spec
from kinetic_gan_addon.deps import submodule

REPO = Path(__file__).resolve().parents[1]
ntu = submodule("model_runtime.data.ntu_skeleton")
classes = submodule("model_runtime.classes")
BUNDLED = [
    "basketball_dribble", "climb", "dance", "drink", "jump", "jump_reach", "kick", "martial_arts",
    "punch_box", "run", "sit_stand", "swordplay", "walk",
]  # fmt: skip
SHOULDER_LEFT, SHOULDER_RIGHT = 4, 8

SPEC = """\
[model]
path = "default"
backend = "numpy"

[motion]
classes = ["walk"]
frames = 24
seed = 3
psi = 0.6

[render]
resolution = [320, 240]

[[cameras]]
azimuth = -45

[[cameras]]
azimuth = 0

[[cameras]]
azimuth = 45
"""


def read_ntu_text(path: Path) -> np.ndarray:
    """(T, 25, 12) of a one-body ``.skeleton`` file, read line by line as NTU's layout says:
    frame count; per frame the body count, the body line, the joint count and 25 joint lines."""
    lines = path.read_text().split("\n")
    i = 0
    n_frames = int(lines[i])
    out = []
    for _ in range(n_frames):
        i += 1
        assert int(lines[i]) == 1
        i += 2  # the body line
        assert int(lines[i]) == 25
        joints = []
        for _ in range(25):
            i += 1
            joints.append([float(v) for v in lines[i].split()])
        out.append(joints)
    return np.array(out)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    if not (REPO / "models" / "cmu_default.safetensors").is_file():
        pytest.skip("the bundled model is not there")
    root = tmp_path_factory.mktemp("ntu")
    done = {}

    def write(extra: str = "", name: str = "spec.toml"):
        if name in done:
            return done[name]
        path = root / name
        path.write_text(textwrap.dedent(SPEC) + extra, encoding="utf-8")
        spec = parse_spec(path)
        g, info = motion.load(spec)
        (item,) = build_plan(spec, info.class_names, check_classes(spec, info.class_names))
        drawn = motion.plausible_clip_joints(
            g, info, item.class_id, item.seed, item.psi, item.frames, item.fps
        )
        views = clipdata.clip_cameras(item, drawn.joints, spec.render.resolution)
        out = root / name.replace(".toml", "")
        out.mkdir()
        clipdata.write_clip_data(
            out, item, spec, info, drawn.joints, views, {"kind": "mannequin"}, "X", drawn=drawn
        )
        done[name] = out, item, views, drawn.joints
        return done[name]

    return write


def test_skeleton_x_grows_with_colour_x_as_in_ntu(written):
    out, item, views, joints = written()
    w, h = 320, 240
    for view in views:
        data = read_ntu_text(out / f"{view.name}.skeleton")
        xyz, depth, colour = data[..., :3], data[..., 3:5], data[..., 5:7]
        # A walker facing the camera: the right shoulder is to the camera's left, +x in Kinect
        # camera space, and as in NTU's files further right in the (mirrored) Kinect image.
        dx = xyz[:, SHOULDER_RIGHT, 0] - xyz[:, SHOULDER_LEFT, 0]
        du = colour[:, SHOULDER_RIGHT, 0] - colour[:, SHOULDER_LEFT, 0]
        assert (dx > 0.05).all() and (du > 0).all(), view.camera.azimuth
        # x/z and colorX rise together, y/z and colorY opposite (NTU: x 0.218 -> colorX 1036).
        assert (
            np.corrcoef((xyz[..., 0] / xyz[..., 2]).ravel(), colour[..., 0].ravel())[0, 1] > 0.999
        )
        assert (
            np.corrcoef((xyz[..., 1] / xyz[..., 2]).ravel(), colour[..., 1].ravel())[0, 1] < -0.999
        )
        # A pinhole with the clip's own intrinsics reproduces the pixel columns exactly.
        K = view.K
        u = K[0, 2] + K[0, 0] * xyz[..., 0] / xyz[..., 2]
        v = K[1, 2] - K[1, 1] * xyz[..., 1] / xyz[..., 2]
        np.testing.assert_allclose(colour, np.stack([u, v], -1), atol=1e-6)
        np.testing.assert_allclose(depth, colour)
        # The same pixels are the video's, mirrored: u_video = W - 1 - colorX.
        uv = np.load(out / f"joints2d_C{view.camera.index:03d}.npy")
        np.testing.assert_allclose(w - 1 - colour[..., 0], uv[..., 0], atol=1e-3)
        np.testing.assert_allclose(colour[..., 1], uv[..., 1], atol=1e-3)
        assert (colour[..., 1] > 0).all() and (colour[..., 1] < h).all()


def test_skeleton_camera_space_is_a_rotation_of_the_world(written):
    """No mirror between the world and the files' x y z: the best rigid fit of
    ``camera_to_world(xyz)`` onto joints3d is a proper rotation with no residual."""
    out, item, views, joints = written()
    for view in views:
        world = ntu.camera_to_world(read_ntu_text(out / f"{view.name}.skeleton")[..., :3])
        a = world.reshape(-1, 3) - world.reshape(-1, 3).mean(0)
        b = joints.reshape(-1, 3) - joints.reshape(-1, 3).mean(0)
        u, _, vt = np.linalg.svd(a.T @ b)
        r = (u @ vt).T
        assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_allclose(a @ r.T, b, atol=1e-6)


def test_skeleton_pixels_can_follow_the_video(written):
    out, item, views, joints = written('\n[outputs]\nskeleton_pixels = "video"\n', "video.toml")
    for view in views:
        data = read_ntu_text(out / f"{view.name}.skeleton")
        uv = np.load(out / f"joints2d_C{view.camera.index:03d}.npy")
        np.testing.assert_allclose(data[..., 5:7], uv, atol=1e-3)
        np.testing.assert_allclose(data[..., 3:5], uv, atol=1e-3)


def _ntu_label(sample: str) -> int:
    """The label NTU's preprocessing gives a sample: its A number minus one."""
    return int(sample.split("A")[-1]) - 1


def _plan_names(tmp_path, names, extra=""):
    text = SPEC.replace('classes = ["walk"]', f"classes = {list(names)!r}".replace("'", '"'))
    path = tmp_path / "a.toml"
    path.write_text(text.replace("[model]", "[model]\n# no model is loaded here") + extra)
    spec = parse_spec(path)
    return build_plan(spec, names, list(range(len(names))))


def test_action_codes_never_name_another_ntu_action(tmp_path):
    items = _plan_names(tmp_path, BUNDLED)
    codes = {it.class_name: it.name for it in items}
    assert len(set(codes.values())) == len(BUNDLED)
    for it in items:
        label = _ntu_label(it.name)
        assert it.action_id == label + 1
        if label < len(classes.NTU120_CLASSES):  # one of NTU's actions: it must be this one
            assert classes.NTU120_CLASSES[label] == classes.NTU_EQUIVALENTS[it.class_name]
        else:
            assert it.class_name not in classes.NTU_EQUIVALENTS
    assert codes["drink"].endswith("A001") and codes["jump"].endswith("A027")
    assert codes["kick"].endswith("A024") and codes["basketball_dribble"].endswith("A064")
    # NTU-60's A005 (drop) and A008 (sitting down) are no class of this model
    assert not any(c.endswith(("A005", "A008")) for c in codes.values())
    for name in ("walk", "sit_stand", "run", "punch_box"):  # none of NTU's: 121 + class index
        assert codes[name].endswith(f"A{121 + BUNDLED.index(name):03d}")


def test_ntu_class_names_keep_their_ntu_codes(tmp_path):
    names = list(classes.NTU60_CLASSES)
    items = _plan_names(tmp_path, names[:5] + ["walk"])
    assert [it.action_id for it in items] == [1, 2, 3, 4, 5, 126]


def test_action_ids_from_the_spec(tmp_path):
    items = _plan_names(tmp_path, BUNDLED, '\n[dataset]\naction_ids = "class"\n')
    assert [it.action_id for it in items] == list(range(1, len(BUNDLED) + 1))
    items = _plan_names(tmp_path, BUNDLED, "\n[dataset]\naction_ids = { walk = 300 }\n")
    ids = {it.class_name: it.action_id for it in items}
    assert ids["walk"] == 300 and ids["jump"] == 27 and ids["climb"] == 122
    bad = [
        ("{ walk = 0 }", "dataset.action_ids.*walk: expected an action id"),
        ('"ntu60"', "dataset.action_ids.*expected"),
        ("{ walk = 27 }", "dataset.action_ids.*27.*more than one class: jump, walk"),
        ("{ wlak = 130 }", "dataset.action_ids.*unknown classes.*wlak"),
    ]
    for value, message in bad:
        with pytest.raises(SpecError, match=message):
            _plan_names(tmp_path, BUNDLED, f"\n[dataset]\naction_ids = {value}\n")


def test_docs_list_the_bundled_models_action_codes():
    text = (REPO / "docs" / "BATCH.md").read_text("utf-8")
    table = text[text.index("| class | `A` | NTU action |") :].split("\n\n")[0]
    rows = [r.strip("|").split("|") for r in table.splitlines()[2:]]
    documented = {name.strip(): int(code) for name, code, _ in rows}
    assert documented == dict(zip(BUNDLED, classes.action_ids(BUNDLED)))
    if (REPO / "models" / "cmu_default.safetensors").is_file():
        g = submodule("model_runtime").load_generator("default", backend="numpy")
        assert list(g.classes) == BUNDLED


# NTU-60's training performers, as NTU's paper lists them for the cross-subject split.
NTU_TRAINING_SUBJECTS = {1, 2, 4, 5, 8, 9, 13, 14, 15, 16, 17, 18, 19, 25, 27, 28, 31, 34, 35, 38}


def _pose_dataset(ann: dict, split: str) -> list[dict]:
    """The samples PYSKL's PoseDataset keeps for ``split``: ``data['split'][split]`` (a missing
    name is its KeyError) matched against each annotation's ``frame_dir``."""
    names = set(ann["split"][split])
    return [a for a in ann["annotations"] if a["frame_dir"] in names]


@pytest.fixture(scope="module")
def demo_set(tmp_path_factory):
    """The label files of `make demo` (examples/demo.toml: 4 clips x 3 cameras), written by the
    batch code without rendering, and its PYSKL files."""
    if not (REPO / "models" / "cmu_default.safetensors").is_file():
        pytest.skip("the bundled model is not there")
    out = tmp_path_factory.mktemp("demo")
    spec = parse_spec(REPO / "examples" / "demo.toml")
    g, info = motion.load(spec)
    items = build_plan(spec, info.class_names, check_classes(spec, info.class_names))
    for item in items:
        drawn = motion.plausible_clip_joints(
            g, info, item.class_id, item.seed, item.psi, item.frames, item.fps
        )
        views = clipdata.clip_cameras(item, drawn.joints, spec.render.resolution)
        folder = out / "clips" / item.name
        folder.mkdir(parents=True)
        clipdata.write_clip_data(
            folder, item, spec, info, drawn.joints, views, {"kind": "mannequin"}, "X", drawn=drawn
        )
    pyskl.write(out, [it.name for it in items], spec.dataset.val_fraction)
    return out, spec, items


def test_stock_split_names_are_there_and_not_empty(demo_set):
    out, spec, items = demo_set
    assert len(items) == 4 and spec.dataset.val_fraction == 0.2
    for name in (pyskl.FILE_2D, pyskl.FILE_3D):
        ann = pickle.loads((out / name).read_bytes())
        videos = {a["frame_dir"] for a in ann["annotations"]}
        assert len(videos) == 12
        for a, b in (("train", "val"), ("xsub_train", "xsub_val"), ("xview_train", "xview_val")):
            train, val = _pose_dataset(ann, a), _pose_dataset(ann, b)
            assert train and val, (name, a, b)
            assert {x["frame_dir"] for x in train} | {x["frame_dir"] for x in val} == videos
            assert not {x["frame_dir"] for x in train} & {x["frame_dir"] for x in val}
        # every camera of a clip on one side of the clip and subject splits
        val_clips = {n.replace(n[4:8], "") for n in ann["split"]["xsub_val"]}
        train_clips = {n.replace(n[4:8], "") for n in ann["split"]["xsub_train"]}
        assert val_clips and train_clips and not val_clips & train_clips
        assert ann["split"]["xsub_val"] == ann["split"]["val"]


def test_xview_holds_out_camera_1_as_ntus_tools_do(demo_set):
    out, _, _ = demo_set
    ann = pickle.loads((out / pyskl.FILE_3D).read_bytes())
    names = [a["frame_dir"] for a in ann["annotations"]]
    # PYSKL's NTU preprocessing: a sample whose name holds C001 is in xview_val
    assert sorted(ann["split"]["xview_val"]) == sorted(n for n in names if "C001" in n)
    # 2s-AGCN / MS-G3D: training cameras 2 and 3, read from the three digits after "C"
    cams = {n: int(n[n.find("C") + 1 : n.find("C") + 4]) for n in names}
    assert sorted(ann["split"]["xview_train"]) == sorted(n for n in names if cams[n] in (2, 3))


def test_our_performer_numbers_do_not_make_an_ntu_subject_split(demo_set):
    """Why xsub is the clip split: NTU's training-performer list, applied to our P numbers as
    NTU's tools do, would hold nothing out."""
    out, _, _ = demo_set
    ann = pickle.loads((out / pyskl.FILE_3D).read_bytes())
    names = [a["frame_dir"] for a in ann["annotations"]]
    performers = {int(n[n.find("P") + 1 : n.find("P") + 4]) for n in names}
    assert performers == {1} and performers <= NTU_TRAINING_SUBJECTS


def test_val_is_never_empty_with_two_clips_or_more():
    for n in range(2, 40):
        clips = [f"S001P001R{r:03d}A027" for r in range(1, n + 1)]
        for fraction in (0.01, 0.2, 0.5, 0.99):
            val = pyskl.val_clips(clips, fraction)
            assert 1 <= len(val) < n, (n, fraction)
            assert val == pyskl.val_clips(list(reversed(clips)), fraction)
    assert pyskl.val_clips(["S001P001R001A027"], 0.2) <= {"S001P001R001A027"}
    assert pyskl.val_clips(["S001P001R001A027", "S001P001R002A027"], 0.0) == set()


def test_demo_val_split_as_documented(demo_set):
    out, _, items = demo_set
    ann = pickle.loads((out / pyskl.FILE_2D).read_bytes())
    text = (REPO / "docs" / "BATCH.md").read_text("utf-8")
    n_val = len(pyskl.val_clips([it.name for it in items], 0.2))
    assert f"`make demo`: {n_val} clip of 4, {3 * n_val} videos" in text
    assert len(ann["split"]["val"]) == 3 * n_val
