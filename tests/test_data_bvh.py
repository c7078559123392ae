"""BVH reader and forward kinematics on small hand-written files; bad input; fuzzing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from model_runtime.data.bvh import bvh_to_world, forward_kinematics, parse_bvh, read_bvh
from model_runtime.data.errors import BvhError, DataFormatError

TEXT = """HIERARCHY
ROOT hip
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT arm
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 0 5
    }
  }
  JOINT leg
  {
    OFFSET 3 -2 0
    CHANNELS 3 Zrotation Xrotation Yrotation
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0 0 0 0
0 0 0 90 0 0 0 0 0 0 0 0
5 6 7 10 20 30 40 50 60 -70 80 -90
"""


def rot(axis: str, deg: float) -> np.ndarray:
    """Rodrigues' formula, independent of the reader's own matrices."""
    k = np.eye(3)["XYZ".index(axis)]
    a = np.radians(deg)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx


def test_hierarchy_channels_and_end_sites():
    b = parse_bvh(TEXT, "t.bvh")
    assert b.names == ("hip", "arm", "arm_end", "leg")
    assert b.parents == (-1, 0, 1, 0)
    assert b.channels[0] == (
        "Xposition",
        "Yposition",
        "Zposition",
        "Zrotation",
        "Yrotation",
        "Xrotation",
    )
    assert b.channels[2] == () and b.is_end_site == (False, False, True, False)
    assert b.motion.shape == (3, 12) and b.n_frames == 3
    assert b.frame_time == pytest.approx(1 / 30, rel=1e-5)
    np.testing.assert_array_equal(b.offsets[3], [3, -2, 0])


def test_forward_kinematics_known_values_and_channel_order():
    b = parse_bvh(TEXT, "t.bvh")
    p = forward_kinematics(b, world=False)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 12, 3], [1, 12, 8], [4, 0, 3]])
    # root Zrotation 90: the arm (0, 10, 0) turns to (-10, 0, 0)
    np.testing.assert_allclose(p[1, 1], [-10, 0, 0], atol=1e-12)
    root = rot("Z", 10) @ rot("Y", 20) @ rot("X", 30)  # file order Z Y X for the root
    arm = rot("Z", 40) @ rot("X", 50) @ rot("Y", 60)  # and Z X Y for the other joints
    base = np.array([5, 6, 7.0])
    np.testing.assert_allclose(p[2, 1], base + root @ [0, 10, 0], atol=1e-12)
    np.testing.assert_allclose(p[2, 2], p[2, 1] + root @ arm @ [0, 0, 5], atol=1e-12)
    wrong = rot("Z", 40) @ rot("Y", 60) @ rot("X", 50)
    assert np.abs(p[2, 2] - (p[2, 1] + root @ wrong @ [0, 0, 5])).max() > 0.1


def test_world_frame_is_blender_z_up_metres():
    b = parse_bvh(TEXT, "t.bvh")
    w = forward_kinematics(b)
    np.testing.assert_allclose(w, bvh_to_world(forward_kinematics(b, world=False)))
    np.testing.assert_allclose(w[0, 0], [0.01, -0.03, 0.02])  # (x, -z, y) / 100


def test_local_points_follow_the_joint_frame():
    b = parse_bvh(TEXT, "t.bvh")
    p = forward_kinematics(b, world=False, local_points=[(1, (0.0, 0.0, 5.0))])
    np.testing.assert_allclose(p[:, 4], p[:, 2], atol=1e-12)  # same as the end site


def test_reads_plain_and_xz_files(tmp_path):
    import lzma

    (tmp_path / "a.bvh").write_text(TEXT.replace("\n", "\r\n"))
    with lzma.open(tmp_path / "b.bvh.xz", "wt") as f:
        f.write(TEXT)
    a, b = read_bvh(tmp_path / "a.bvh"), read_bvh(tmp_path / "b.bvh.xz")
    np.testing.assert_array_equal(a.motion, b.motion)
    assert a.names == b.names


def _lines(text: str) -> list[str]:
    return text.split("\n")


BAD = {
    "truncated": (lambda t: "\n".join(_lines(t)[:-2]) + "\n", "line 26", "truncated"),
    "wrong channel count": (
        lambda t: t.replace("0 0 0 90 0 0 0 0 0 0 0 0", "0 0 0 90 0 0 0 0 0 0 0"),
        "line 25",
        "11 values, expected 12",
    ),
    "non-numeric": (
        lambda t: t.replace("5 6 7 10", "5 6 x7 10"),
        "line 26",
        "'x7' is not a number",
    ),
    "NaN": (lambda t: t.replace("5 6 7 10", "5 6 nan 10"), "line 26", "not finite"),
    "no MOTION": (lambda t: t.split("MOTION")[0], None, "no MOTION section"),
    "bad header channel count": (
        lambda t: t.replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation\n    End",
            "CHANNELS 2 Zrotation Xrotation Yrotation\n    End",
        ),
        "line 9",
        "expected 'JOINT', 'End' or '}'",
    ),
    "bad offset": (
        lambda t: t.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"),
        "line 8",
        "not a number",
    ),
    "extra frame": (lambda t: t + "1 2 3 4 5 6 7 8 9 10 11 12\n", "line 27", "more frame lines"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_and_line(case):
    mutate, where, message = BAD[case]
    with pytest.raises(BvhError) as info:
        parse_bvh(mutate(TEXT), "clip.bvh")
    assert isinstance(info.value, DataFormatError) and isinstance(info.value, ValueError)
    text = str(info.value)
    assert text.startswith("clip.bvh") and message in text
    if where:
        assert f"clip.bvh, {where}:" in text


def test_corrupt_xz_is_a_bvh_error(tmp_path):
    (tmp_path / "x.bvh.xz").write_bytes(b"\xfd7zXZ\x00garbage")
    with pytest.raises(BvhError, match="x.bvh.xz"):
        read_bvh(tmp_path / "x.bvh.xz")


TOKENS = ["nan", "inf", "x", "-", "1e999", "{", "}", "JOINT", "End", "Site", "CHANNELS", "OFFSET",
          "7", "-3", "0.5", "MOTION", "Frames:", "\n", "", "Zrotation", "Xposition", "ROOT"]  # fmt: skip


@st.composite
def mutated(draw):
    toks = TEXT.replace("\n", " \n ").split(" ")
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(toks) - 1))
        op = draw(st.sampled_from(["replace", "delete", "insert", "truncate"]))
        if op == "replace":
            toks[i] = draw(st.sampled_from(TOKENS))
        elif op == "delete":
            del toks[i]
        elif op == "insert":
            toks.insert(i, draw(st.sampled_from(TOKENS)))
        else:
            toks = toks[:i]
        if not toks:
            break
    return " ".join(toks)


def _parses_or_bvh_error(text: str) -> None:
    try:
        b = parse_bvh(text, "fuzz.bvh")
    except BvhError:
        return
    assert b.motion.shape == (b.n_frames, sum(len(c) for c in b.channels))
    assert np.isfinite(forward_kinematics(b)).all()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_fuzz_mutated_files(text):
    _parses_or_bvh_error(text)


@settings(max_examples=150, deadline=None)
@given(
    st.text(
        alphabet=st.sampled_from(list("HIERARCHYROOTMOTIONFrames:{}0123456789.- \n\t")),
        max_size=300,
    )
)
def test_fuzz_random_text(text):
    _parses_or_bvh_error(text)


def test_node_subset_matches_full_kinematics():
    b = parse_bvh(TEXT, "t.bvh")
    full = forward_kinematics(b)
    part = forward_kinematics(b, nodes=[2])
    np.testing.assert_array_equal(part[:, :3], full[:, :3])  # arm_end and its ancestors
    assert np.isnan(part[:, 3]).all()  # leg not asked for
