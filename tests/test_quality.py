"""Plausibility check of generated clips, on real CMU motion and on broken clips."""

import numpy as np
import pytest

from model_runtime.quality import MAX_REACH_M, implausible, reach


@pytest.fixture(scope="module")
def real(shared_dir):
    from model_runtime.data.cmu import clip_to_ntu25

    root = shared_dir / "data" / "cmu_daz_bvh" / "bvh"
    clips = [
        ("02", "02_04"),
        ("05", "05_02"),
        ("13", "13_33"),
        ("02", "02_01"),
    ]  # jump, dance, climb, walk
    return [clip_to_ntu25(root / s / f"{c}.bvh.xz", 120.0, 30.0)[6:] for s, c in clips]


def test_real_motion_is_plausible(real):
    for clip in real:
        (r,) = reach(clip)
        assert 0.6 < r.metres < 1.2 and not implausible(clip[None])


def test_a_thrown_limb_is_found(real):
    clip = real[1][:64].copy()
    broken = clip.copy()
    broken[40, 7] = broken[40, 0] + [0.0, 2.0, 0.3]  # HandLeft thrown 2 m off in frame 40
    rs = reach(np.stack([clip, broken]))
    assert implausible(np.stack([clip, broken])) == [1]
    assert (rs[1].frame, rs[1].joint) == (40, 7) and rs[1].metres > MAX_REACH_M
    assert implausible(np.stack([clip, broken]), max_reach=10.0) == []
    with pytest.raises(ValueError, match=r"expected \(N, T, V, 3\)"):
        reach(clip[..., :2])
