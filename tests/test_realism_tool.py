"""tools/realism.py: the pose-check plan rendered with real windows as the motion (bpy)."""

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from kinetic_gan_addon.batch.blender import worker  # noqa: E402
from model_runtime.normalisation import to_normalised  # noqa: E402
from tools import realism  # noqa: E402

SPEC = """\
[motion]
classes = ["walk", "jump"]
frames = 6

[render]
resolution = [64, 48]

[outputs]
video = "png"
pyskl = false
contact_sheet = false

[[cameras]]
azimuth = 0
"""


def test_real_windows_drive_the_same_plan(tmp_path):
    """Each clip of the plan gets a test window of its class (by its seed), starting over the
    origin; a class the data set lacks is left out; the labels are the window's joints."""
    from model_runtime import load_generator

    g = load_generator("default", backend="numpy")
    walk = g.classes.index("walk")
    joints = g.to_joints(g.generate([walk] * 3, seeds=[1, 2, 3]))  # (3, T, 25, 3) stand-ins
    joints[..., 0] += 5.0  # away from the origin: the tool moves each window back
    lo, hi = np.array([-8.0] * 3), np.array([8.0] * 3)
    x = to_normalised(joints, lo, hi)
    data = tmp_path / "real.npz"
    np.savez(data, x=x, y=np.zeros(3, np.int64), class_names=np.array(["walk"]),
             split=np.array(["test", "test", "train"]), norm_min=lo, norm_max=hi)  # fmt: skip
    (tmp_path / "spec.toml").write_text(SPEC, "utf-8")
    try:
        n = realism.render_real(tmp_path / "spec.toml", data, tmp_path / "out")
    finally:
        worker._WORKERS.clear()
    assert n == 1  # the walk clip; jump is not in the data set
    (clip,) = (tmp_path / "out" / "clips").iterdir()
    assert json.loads((clip / "labels.json").read_text())["class_name"] == "walk"
    got = np.load(clip / "joints3d.npy")
    windows = realism.real_windows(data)["walk"]
    assert len(windows) == 2  # the test windows only
    match = [realism.fit(w, 6) - np.r_[realism.fit(w, 6)[0, 0, :2], 0.0] for w in windows]
    assert min(np.abs(got - m).max() for m in match) < 1e-4
    assert abs(got[0, 0, 0]) < 1e-5 and abs(got[0, 0, 1]) < 1e-5
    (video,) = [d for d in clip.iterdir() if d.is_dir()]  # the camera's PNG frames
    assert len(list(video.glob("*.png"))) == 6


def test_fit_cuts_or_pads_with_the_last_frame():
    w = np.arange(4 * 25 * 3, dtype=float).reshape(4, 25, 3)
    assert realism.fit(w, 2).shape == (2, 25, 3)
    padded = realism.fit(w, 6)
    assert np.array_equal(padded[4], w[3]) and np.array_equal(padded[:4], w)
