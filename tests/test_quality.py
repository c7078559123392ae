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


def _sunk(clip, frame=20):
    """``clip`` whose body sinks from frame ``frame`` on: every joint below the pelvis pressed
    down to 5 cm under it, as legs splayed flat on the floor (no bone length kept)."""
    out = clip.copy()
    pz = out[frame:, 0:1, 2]
    out[frame:, :, 2] = np.maximum(out[frame:, :, 2], pz - 0.05)
    return out


def test_a_body_sunk_onto_the_floor_is_found(real):
    from model_runtime.quality import MIN_PELVIS_M, check, sink

    clips = [c[:64] for c in real]
    for s in sink(np.stack(clips)):
        assert s.metres > 0.5 and not s.implausible  # jump, dance, climb, walk stand on legs
    bad = _sunk(clips[3])
    (s,) = sink(bad)
    assert s.metres == pytest.approx(0.05, abs=1e-9) and s.frame >= 20 and s.implausible
    assert implausible(np.stack([clips[3], bad])) == [1]
    assert implausible(np.stack([clips[3], bad]), min_pelvis=0.0) == []
    (p,) = check(bad)
    assert p.implausible and not p.reach.implausible
    assert p.badness == pytest.approx(MIN_PELVIS_M - 0.05)
    (text,) = p.problems(first_frame=1)
    assert "pelvis sinks to 0.05 m" in text and f"frame {1 + s.frame}" in text
    (ok,) = check(clips[3])
    assert not ok.implausible and ok.badness == 0.0 and ok.problems() == []
    # translation-invariant: the same body 3 m up (or on a floor below z = 0) is the same clip
    assert sink(bad + [0.0, 0.0, 3.0])[0].metres == pytest.approx(s.metres)


def test_the_sunk_rate_metric(real):
    from model_runtime.train.metrics.kinematics import sunk_rate

    clips = np.stack([c[:64] for c in real])
    assert sunk_rate(clips) == 0.0
    assert sunk_rate(np.stack([clips[0], _sunk(clips[1])])) == 0.5
    assert sunk_rate(clips, min_height=5.0) == 1.0
