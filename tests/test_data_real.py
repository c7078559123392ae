"""The data pipeline on the real CMU clips in ../shared/data (skipped when absent).

Every clip is read once per pytest run (``parsed``): bone-length statistics from full forward
kinematics and the NTU-25 joints at 30 fps are kept, the rest is dropped.
"""

from __future__ import annotations

import numpy as np
import pytest

from model_runtime.data import dataset
from model_runtime.data.bvh import forward_kinematics, read_bvh
from model_runtime.data.cmu import DIRECT, LEAD_IN_FRAMES, clip_to_ntu25, daz_to_ntu25
from model_runtime.data.labels import read_sources
from model_runtime.data.ntu25 import INDEX
from model_runtime.data.resample import n_output_frames, resample
from model_runtime.data.windows import (
    clip_problems,
    cut_windows,
    facing_angle,
    floor_height,
    mirror,
    window_starts,
)

FOLDERS = ("cmu_daz_bvh", "cmu_more")
N_CLIPS = {"cmu_daz_bvh": 119, "cmu_more": 43}


@pytest.fixture(scope="session")
def sources(shared_dir):
    return [shared_dir / "data" / f for f in FOLDERS]


@pytest.fixture(scope="session")
def clips(sources):
    return read_sources(sources)


@pytest.fixture(scope="session")
def parsed(clips):
    """clip id -> dict(frames, bone_change, bone_len, offset_len, ntu_frames, ntu30, rest_x)."""
    out = {}
    for c in clips:
        bvh = read_bvh(c.path)
        pos = forward_kinematics(bvh, world=False)  # (F, J, 3) file units (cm)
        child = [j for j, p in enumerate(bvh.parents) if p >= 0]
        par = [bvh.parents[j] for j in child]
        lengths = np.linalg.norm(pos[:, child] - pos[:, par], axis=-1)  # (F, bones)
        mean = lengths.mean(axis=0)
        ntu = daz_to_ntu25(bvh, frames=slice(LEAD_IN_FRAMES, None))
        lead = daz_to_ntu25(bvh, frames=slice(1, LEAD_IN_FRAMES + 8))  # captured frames 1..13
        out[c.clip] = {
            "frames": bvh.n_frames,
            "bone_change": float(((lengths.max(0) - lengths.min(0)) / mean).max()),
            "bone_len": mean,
            "offset_len": np.linalg.norm(bvh.offsets[child], axis=-1),
            "ntu_frames": len(ntu),
            "lead_steps": np.linalg.norm(np.diff(lead, axis=0), axis=-1).max(axis=1),
            "median_step": float(np.median(np.linalg.norm(np.diff(ntu, axis=0), axis=-1).max(1))),
            "ntu30": resample(ntu, c.fps, 30.0),
            "rest_x": {n: float(bvh.offsets[bvh.index(n)][0]) for n in ("lCollar", "rCollar")},
        }
    return out


@pytest.fixture(scope="session")
def built(clips, parsed):
    joints = {k: v["ntu30"] for k, v in parsed.items()}
    return dataset.build(clips, dataset.Options(), joints=joints, log=lambda s: None)


def test_every_clip_listed_and_parsed(sources, clips, parsed):
    for folder in sources:
        assert len([c for c in clips if folder.name in str(c.path)]) == N_CLIPS[folder.name]
    assert len(parsed) == sum(N_CLIPS.values())
    for c in clips:
        p = parsed[c.clip]
        assert p["frames"] == c.frames, c.clip
        assert p["ntu_frames"] == c.frames - LEAD_IN_FRAMES
        assert p["ntu30"].shape[0] == n_output_frames(c.frames - LEAD_IN_FRAMES, c.fps, 30.0)
        assert np.isfinite(p["ntu30"]).all()
    salsa = next(c for c in clips if c.clip == "61_03")
    np.testing.assert_array_equal(clip_to_ntu25(salsa.path, salsa.fps), parsed["61_03"]["ntu30"])


def test_lead_in_is_dropped(clips, parsed):
    """The converter blends out of its T-pose over captured frames 1-5; frame 6 on is capture."""
    blend, kept = [], []
    for c in clips:
        p = parsed[c.clip]
        steps = p["lead_steps"] / max(p["median_step"], 1e-6)  # steps 1->2 ... 12->13
        blend.append(steps[:BLEND_STEPS].max())
        kept.append(np.median(steps[BLEND_STEPS + 1 :]))
    assert np.median(blend) > 3.0  # the lead-in is a jump ...
    assert np.median(kept) < 2.0  # ... what is kept moves at the clip's own pace


BLEND_STEPS = LEAD_IN_FRAMES - 2  # steps among captured frames 1..5


def test_salsa_takes_use_the_labels_frame_rate(clips, parsed):
    salsa = [c for c in clips if c.subject in (60, 61)]
    assert len(salsa) == 28 and all(c.fps == 60 for c in salsa)
    for c in salsa:  # 60 fps -> 30 fps halves the frame count (the header's 120 would quarter it)
        assert parsed[c.clip]["ntu30"].shape[0] == (c.frames - LEAD_IN_FRAMES - 1) // 2 + 1


def test_bone_lengths_constant_and_equal_to_offsets(parsed):
    for clip, p in parsed.items():
        assert p["bone_change"] <= 1e-5, clip
        np.testing.assert_allclose(p["bone_len"], p["offset_len"], rtol=1e-6, err_msg=clip)


def _standing(j, floor):
    i = INDEX
    up = j[:, i["SpineShoulder"]] - j[:, i["SpineBase"]]
    tilt = np.degrees(np.arccos(up[:, 2] / np.linalg.norm(up, axis=1)))

    def straight(h, k, a):
        u, v = j[:, i[h]] - j[:, i[k]], j[:, i[a]] - j[:, i[k]]
        cos = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1))) > 155  # the Daz rest knee is ~165

    low = np.maximum(j[:, i["AnkleLeft"], 2], j[:, i["AnkleRight"], 2]) - floor < 0.15
    legs = straight("HipLeft", "KneeLeft", "AnkleLeft") & straight(
        "HipRight", "KneeRight", "AnkleRight"
    )
    return (tilt < 15) & low & legs


@pytest.fixture(scope="session")
def implausible(parsed):
    return {k for k, p in parsed.items() if clip_problems(p["ntu30"], 30.0)}


def test_only_the_two_broken_takes_are_implausible(parsed, implausible):
    # 07_12 and 09_10 have their root 0.7-1 m under the floor
    assert implausible == {"07_12", "09_10"}
    for k in implausible:
        j = parsed[k]["ntu30"]
        assert floor_height(j) < -0.5  # good takes: |floor| < 0.25 (test below)


def test_plausible_human_height_and_feet_on_floor(clips, parsed, implausible):
    checked = 0
    for c in clips:
        if c.clip in implausible:
            continue
        j = parsed[c.clip]["ntu30"]
        floor = floor_height(j)
        assert abs(floor) < 0.25, (c.clip, floor)  # capture floor z = 0 (03_01: uneven terrain)
        st = _standing(j, floor)
        if st.sum() < 3:
            continue
        checked += 1
        # stature: the Head joint sits mid-head, the crown about a Head-Neck distance above it
        crown = np.linalg.norm(j[st, INDEX["Head"]] - j[st, INDEX["Neck"]], axis=1)
        stature = np.median(j[st, INDEX["Head"], 2] - floor + crown)
        assert 1.4 <= stature <= 2.0, (c.clip, stature)
        feet = j[st][:, [INDEX[n] for n in ("FootLeft", "FootRight", "AnkleLeft", "AnkleRight")], 2]
        assert np.median(feet.min(axis=1) - floor) < 0.08, c.clip
    assert checked >= 30, checked  # most takes are never still: walking, dancing, climbing


def test_rest_pose_is_a_standing_adult(clips):
    bvh = read_bvh(clips[0].path)
    rest = daz_to_ntu25(bvh, frames=slice(0, 1))[0]  # the converter's T-pose frame
    feet = rest[[INDEX["FootLeft"], INDEX["FootRight"]], 2].min()
    assert 1.4 <= rest[INDEX["Head"], 2] - feet <= 2.0
    assert abs(feet) < 0.05  # standing on the capture floor
    arms = np.linalg.norm(rest[INDEX["HandTipLeft"]] - rest[INDEX["HandTipRight"]])
    assert 1.3 <= arms <= 2.1  # fingertip span of a T-pose, about the stature


def _left_side_fraction(j):
    """Share of frames whose left shoulder and hip are on the body's left, forward = toes."""
    i = INDEX
    fwd = (j[:, i["FootLeft"]] - j[:, i["AnkleLeft"]]) + (
        j[:, i["FootRight"]] - j[:, i["AnkleRight"]]
    )
    left = np.cross(np.array([0.0, 0.0, 1.0]), fwd)  # up x forward = the body's left
    sh = ((j[:, i["ShoulderLeft"]] - j[:, i["ShoulderRight"]]) * left).sum(1)
    hip = ((j[:, i["HipLeft"]] - j[:, i["HipRight"]]) * left).sum(1)
    return float(((sh > 0) & (hip > 0)).mean())


def test_left_and_right_not_swapped(parsed, implausible):
    fractions = []
    for clip, p in parsed.items():
        if clip in implausible:
            continue
        # the Daz labels: l* joints sit at +x in the rest pose, as BVH's left side is +x
        assert p["rest_x"]["lCollar"] > 0 > p["rest_x"]["rCollar"]
        assert all(DIRECT[n].startswith("l") for n in ("ShoulderLeft", "HipLeft", "FootLeft"))
        fractions.append(_left_side_fraction(p["ntu30"]))
        assert fractions[-1] > 0.8, clip
    assert np.mean(fractions) > 0.97


def test_mirror_keeps_left_on_the_left_and_yaw_faces_plus_y(parsed):
    j = parsed["07_01"]["ntu30"]
    assert _left_side_fraction(mirror(j)) > 0.95
    flipped = j.copy()
    flipped[..., 0] *= -1  # negating x without swapping joints would swap the sides
    assert _left_side_fraction(flipped) < 0.05
    w, _ = cut_windows(j, 64, 8, yaw=True)
    for k in range(len(w)):
        assert abs(facing_angle(w[k, 0]) - np.pi / 2) < 1e-9


def test_window_counts_per_class_follow_from_labels(clips, built, implausible):
    expected: dict[str, int] = {}
    for c in clips:
        if c.clip in implausible:
            continue
        n = n_output_frames(c.frames - LEAD_IN_FRAMES, c.fps, 30.0)
        expected[c.action] = expected.get(c.action, 0) + len(window_starts(n, 64, 16))
    names = list(built["class_names"])
    for k, name in enumerate(names):
        assert (built["y"] == k).sum() == expected[name], name
    assert "dance" in names and "walk" in names and "run" not in names  # run clips are < 64 frames
    assert built["x"].shape == (len(built["y"]), 3, 64, 25) and built["x"].dtype == np.float32


def test_split_by_clip_partners_and_balance(built):
    side = dict(zip(built["clips"], built["clip_split"]))
    for clip in np.unique(built["clip"]):
        assert len(set(built["split"][built["clip"] == clip])) == 1
    salsa = [k for k in side if k.startswith("60_")]
    assert len(salsa) == 14
    for k in salsa:
        assert side[k] == side["61" + k[2:]], k
    for k in range(len(built["class_names"])):
        sides = set(built["split"][built["y"] == k])
        assert sides == {"train", "test"}, built["class_names"][k]
    train = built["split"] == "train"
    per_class = [
        built["weight"][train & (built["y"] == k)].sum() for k in range(len(built["class_names"]))
    ]
    np.testing.assert_allclose(per_class, per_class[0], rtol=1e-4)
    np.testing.assert_allclose(built["weight"][train].mean(), 1.0, rtol=1e-4)
    assert set(built["train_clips"]).isdisjoint(built["test_clips"])


def test_split_is_deterministic_and_seeded(clips, parsed, built):
    joints = {k: v["ntu30"] for k, v in parsed.items()}
    again = dataset.build(clips, dataset.Options(), joints=joints, log=lambda s: None)
    for key in ("split", "clip", "start", "y"):
        np.testing.assert_array_equal(again[key], built[key])
    np.testing.assert_array_equal(again["x"], built["x"])
    other = dataset.build(clips, dataset.Options(seed=1), joints=joints, log=lambda s: None)
    assert list(other["test_clips"]) != list(built["test_clips"])
    none = dataset.build(clips, dataset.Options(split="none"), joints=joints, log=lambda s: None)
    assert set(none["split"]) == {"train"} and len(none["y"]) == len(built["y"])


def test_normalisation_maps_back_to_metres(clips, parsed, built):
    x = built["x"]
    assert x.min() == -1.0 and x.max() == 1.0
    k = int(np.flatnonzero(built["clip"] == "02_01")[1])
    j = parsed["02_01"]["ntu30"]
    s = int(built["start"][k])
    w = j[s : s + 64].copy()
    w[..., :2] -= w[0, INDEX["SpineBase"], :2]
    w[..., 2] -= floor_height(j)
    back = dataset.to_metres(x[k], built["norm_min"], built["norm_max"]).transpose(1, 2, 0)
    span = float(built["norm_max"] - built["norm_min"])
    np.testing.assert_allclose(back, w, atol=span * 1e-6)
    assert np.abs(back[0, INDEX["SpineBase"], :2]).max() < 1e-5


def test_mirror_option_adds_flagged_copies(clips, parsed):
    sub = [c for c in clips if c.action in ("walk", "kick")]
    joints = {c.clip: parsed[c.clip]["ntu30"] for c in sub}
    opts = dataset.Options(mirror=True, min_clips=1, yaw=True)
    d = dataset.build(sub, opts, joints=joints, log=lambda s: None)
    n = len(d["y"]) // 2
    assert d["mirrored"][:n].sum() == 0 and d["mirrored"][n:].all()
    np.testing.assert_array_equal(d["y"][:n], d["y"][n:])
    np.testing.assert_array_equal(d["split"][:n], d["split"][n:])
    m = dataset.to_metres(d["x"], d["norm_min"], d["norm_max"]).transpose(0, 2, 3, 1)
    np.testing.assert_allclose(m[n:], mirror(m[:n]), atol=1e-4)


def test_short_clips_padded_on_request(clips, parsed, implausible):
    runs = [c for c in clips if c.action == "run" and c.clip not in implausible]
    joints = {c.clip: parsed[c.clip]["ntu30"] for c in runs}
    d = dataset.build(
        runs, dataset.Options(short="pad", split="none"), joints=joints, log=lambda s: None
    )
    assert list(d["class_names"]) == ["run"] and len(d["y"]) == len(runs) == 10
    m = dataset.to_metres(d["x"], d["norm_min"], d["norm_max"]).transpose(0, 2, 3, 1)
    for k, clip in enumerate(d["clip"]):
        n = len(joints[str(clip)])
        assert n < 64
        np.testing.assert_allclose(
            m[k, n:], np.broadcast_to(m[k, n - 1], m[k, n:].shape), atol=1e-6
        )
