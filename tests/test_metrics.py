"""Metrics on sets whose answer is known (numpy only; runs without torch)."""

import numpy as np
import pytest

from model_runtime.skeletons import get_skeleton
from model_runtime.train.metrics import EvalContext, calc_metric, calc_metrics, list_metrics
from model_runtime.train.metrics.fid import diversity, frechet_distance, multimodality
from model_runtime.train.metrics.kinematics import (
    BROKEN_REACH_M,
    bone_length_variation,
    broken_rate,
    foot_skating,
    ground_penetration,
    hip_width,
    limb_speed,
    mean_acceleration,
    motion_profile_deviation,
    net_turn,
    pelvis_range,
    root_speed,
    spread_lock,
    timing_lock,
)
from model_runtime.train.metrics.mmd import authors_mmd, bandwidths, mmd_rbf, per_class_mmd


def clips(rng, n, shift=0.0, t=16):
    """(N, 3, T, 25) smooth random motion: per-clip offsets plus a slow sinusoid."""
    base = rng.normal(0, 0.3, (n, 3, 1, 25))
    tt = np.linspace(0, np.pi, t).reshape(1, 1, t, 1)
    amp = rng.normal(0, 0.2, (n, 3, 1, 1))
    return (base + amp * np.sin(tt) + shift).astype(np.float32)


def test_mmd_same_distribution_near_zero_shift_clearly_more():
    rng = np.random.default_rng(0)
    a, b = clips(rng, 60), clips(rng, 60)
    c = clips(rng, 60, shift=0.3)
    y = np.arange(60) % 3
    bw = bandwidths(a)
    same = per_class_mmd(a, y, b, y, bw)
    shifted = per_class_mmd(a, y, c, y, bw)
    for key in ("mmd_a", "mmd_s"):
        assert same[key] < 0.1
        assert shifted[key] > 3 * same[key] + 0.1
    assert set(same["mmd_a_per_class"]) == {0, 1, 2}


def test_mmd_rbf_of_identical_sets_is_zero_and_symmetric():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(30, 5))
    y = rng.normal(size=(40, 5)) + 1.0
    assert mmd_rbf(x, x, 2.0) == pytest.approx(0.0, abs=1e-7)
    assert mmd_rbf(x, y, 2.0) == pytest.approx(mmd_rbf(y, x, 2.0), rel=1e-9)
    with pytest.raises(ValueError):
        mmd_rbf(x[:1], y, 2.0)


def test_authors_variant_uses_only_the_first_clip_per_class():
    rng = np.random.default_rng(2)
    a, b = clips(rng, 20), clips(rng, 20)
    y = np.arange(20) % 2
    base = authors_mmd(a, y, b, y)
    b2 = b.copy()
    b2[2:] += 5.0  # every clip except the first of each class (indices 0 and 1)
    assert authors_mmd(a, y, b2, y) == base
    b3 = b.copy()
    b3[0] += 1.0
    assert authors_mmd(a, y, b3, y)["mmd_s_authors"] > base["mmd_s_authors"]


def test_fid_of_a_set_with_itself_is_zero_and_known_gaussians():
    rng = np.random.default_rng(3)
    f = rng.normal(size=(4000, 8))
    assert frechet_distance(f, f) == pytest.approx(0.0, abs=1e-6)
    # N(0, I) vs N(m, 4 I) in d = 8: |m|^2 + d (1 + 4 - 2 * 2) = |m|^2 + 8
    m = np.full(8, 0.5)
    g = 2.0 * rng.normal(size=(4000, 8)) + m
    assert frechet_distance(f, g) == pytest.approx(8 * 0.25 + 8, rel=0.08)


def test_diversity_and_multimodality_scale_with_spread():
    rng = np.random.default_rng(4)
    f = rng.normal(size=(400, 16))
    y = np.arange(400) % 4
    d1, d2 = diversity(f), diversity(2 * f)
    assert d2 == pytest.approx(2 * d1)
    assert d1 == pytest.approx(np.sqrt(2 * 16), rel=0.1)  # E|a - b| for N(0, I), d = 16
    # classes far apart: diversity grows, within-class multimodality does not
    g = f + 10.0 * np.eye(16)[y]
    assert diversity(g) > 2 * d1
    assert multimodality(g, y) == pytest.approx(multimodality(f, y))


def rigid_walk(n=4, t=30, fps=30.0, speed=0.0):
    """(N, T, 25, 3) metres: a rigid pose translated along x at ``speed`` m/s."""
    rng = np.random.default_rng(5)
    pose = rng.uniform(-0.3, 0.3, (25, 3))
    pose[:, 2] += 1.0
    sk = get_skeleton("ntu25")
    for foot in (sk.joint_names.index("FootLeft"), sk.joint_names.index("FootRight")):
        pose[foot, 2] = 0.01
    x = np.repeat(pose[None, None], t, 1).repeat(n, 0)
    x[..., 0] += speed * np.arange(t).reshape(1, t, 1) / fps
    return x


def test_bone_length_variation():
    parents = get_skeleton("ntu25").parents
    j = rigid_walk(speed=1.0)
    assert bone_length_variation(j, parents) == pytest.approx(0.0, abs=1e-9)
    k = j.copy()
    k[:, ::2, 3] += 0.1  # the head jumps every other frame
    assert bone_length_variation(k, parents) > 0.3


def test_foot_skating_is_the_sliding_speed_of_planted_feet():
    sk = get_skeleton("ntu25")
    feet = [sk.joint_names.index("FootLeft"), sk.joint_names.index("FootRight")]
    assert foot_skating(rigid_walk(speed=0.0), feet, 30.0)["foot_skate"] == pytest.approx(0.0)
    res = foot_skating(rigid_walk(speed=0.8), feet, 30.0)
    assert res["foot_skate"] == pytest.approx(0.8, rel=1e-6)
    assert res["contact_ratio"] == 1.0
    lifted = rigid_walk(speed=0.8)
    lifted[:, :, feet, 2] = 0.5
    assert foot_skating(lifted, feet, 30.0)["contact_ratio"] == 0.0


def test_white_noise_raises_acceleration_by_its_known_amount():
    fps, sigma = 30.0, 0.004
    smooth = rigid_walk(n=64, t=60, speed=1.2)  # constant velocity: no acceleration at all
    assert mean_acceleration(smooth, fps) == pytest.approx(0.0, abs=1e-9)
    noisy = smooth + np.random.default_rng(0).normal(0.0, sigma, smooth.shape)
    # x[t+1] - 2x[t] + x[t-1] of white noise: per axis N(0, 6 sigma^2); its 3-D length has
    # mean sqrt(6) sigma * 2 sqrt(2 / pi) (a chi distribution with 3 degrees of freedom)
    want = np.sqrt(6.0) * sigma * 2.0 * np.sqrt(2.0 / np.pi) * fps * fps
    assert mean_acceleration(noisy, fps) == pytest.approx(want, rel=0.02)


def test_body_figures_on_known_poses():
    sk = get_skeleton("ntu25")
    left, right = sk.joint_names.index("HipLeft"), sk.joint_names.index("HipRight")
    j = rigid_walk(speed=0.8)
    j[:, :, left] = j[:, :, 0] + [-0.09, 0, 0]
    j[:, :, right] = j[:, :, 0] + [0.09, 0, 0]
    assert hip_width(j, left, right) == pytest.approx(0.18)
    assert np.allclose(root_speed(j, 30.0), 0.8)
    assert broken_rate(j) == 0.0
    far = j.copy()
    far[1, 7, 11] = far[1, 7, 0] + [0, 0, BROKEN_REACH_M + 0.01]
    assert broken_rate(far) == pytest.approx(1 / len(j))
    assert ground_penetration(j) == 0.0
    sunk = j.copy()
    sunk[..., 2] -= 0.01 + 0.03  # the lowest joints were at z = 0.01 (the feet)
    assert ground_penetration(sunk) == pytest.approx(0.03)


def test_a_steady_walk_has_a_flat_profile_and_one_from_rest_does_not():
    steady = rigid_walk(n=8, t=32, speed=1.0)
    labels = np.arange(8) % 2
    assert motion_profile_deviation(steady, labels) == pytest.approx(0.0, abs=1e-9)
    # the same walk speeding up from 0.1 to 1.9 m/s over the window
    ramp = steady.copy()
    v = np.linspace(0.1, 1.9, 31)
    ramp[:, 1:, :, 0] = ramp[:, :1, :, 0] + np.cumsum(v / 30.0)[None, :, None]
    dev = motion_profile_deviation(ramp, labels)
    assert dev == pytest.approx(np.abs(np.log(v / v.mean())).mean(), rel=1e-6) and dev > 0.4


def _swinging(phase, t=32, v=4):
    """(N, T, V, 3): a pelvis at the origin and joints swinging on x with the given phases."""
    tt = np.arange(t)[None, :, None]
    j = np.zeros((len(phase), t, v, 3))
    j[:, :, 1:, 0] = np.sin(2 * np.pi * tt / 16 + phase[:, None, None]) * np.arange(1, v)
    j[:, :, 1:, 2] = 1.0  # a constant offset: taken out with each window's mean
    return j


def test_timing_lock_is_1_for_draws_in_step_and_near_0_for_random_phases():
    rng = np.random.default_rng(3)
    labels = np.arange(400) % 2
    in_step = _swinging(np.zeros(400) + 0.3)
    assert timing_lock(in_step, labels) == pytest.approx(1.0)
    assert abs(timing_lock(_swinging(rng.uniform(0, 2 * np.pi, 400)), labels)) < 0.02
    # in step, plus white noise on every offset with the swing's variance: half of it is locked
    noisy = in_step.copy()
    noisy[..., 0] += rng.normal(0, 1, noisy.shape[:3]) * np.sqrt(0.5) * np.arange(4)
    assert timing_lock(noisy, labels) == pytest.approx(0.5, abs=0.03)
    # a class with one window is left out
    assert timing_lock(in_step[:3], np.array([0, 0, 1])) == pytest.approx(1.0)


def test_spread_lock_sees_draws_in_step_that_a_mirror_coin_hides_from_the_timing_lock():
    rng = np.random.default_rng(4)
    labels = np.arange(400) % 2
    in_step = _swinging(np.zeros(400) + 0.3)
    # half the draws half a cycle later (a left step and its mirror, a right step): the mean
    # cancels, the products do not
    two_groups = _swinging(0.3 + np.pi * (np.arange(400) // 2 % 2))
    assert abs(timing_lock(two_groups, labels)) < 0.01  # -1 / (n - 1): pairs only
    assert spread_lock(two_groups, labels) == pytest.approx(1.0)
    assert spread_lock(in_step, labels) == pytest.approx(1.0)
    random = _swinging(rng.uniform(0, 2 * np.pi, 400))
    assert abs(spread_lock(random, labels)) < 0.02
    # a known share: random phases, but every draw's swing scaled up over the window's second
    # half, at the same frames in every draw
    grow = random.copy()
    grow[:, 16:] *= 2.0
    assert spread_lock(grow, labels) > 0.2 > abs(timing_lock(grow, labels))
    # chunking does not change the estimate; a class with one window is left out
    assert spread_lock(random[:40], labels[:40], chunk=3) == pytest.approx(
        spread_lock(random[:40], labels[:40]), rel=1e-9, abs=1e-12
    )
    assert spread_lock(in_step[:3], np.array([0, 0, 1])) == pytest.approx(1.0)


def test_net_turn_sums_the_heading_frame_by_frame():
    sk = get_skeleton("ntu25")
    sides = [
        sk.joint_names.index(n) for n in ("HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight")
    ]
    j = rigid_walk(n=3, t=41, speed=0.5)
    centre = j[:, :, :1].copy()
    turned = np.radians(np.array([0.0, 90.0, 400.0]))[:, None] * np.linspace(0, 1, 41)  # (N, T)
    c, s = np.cos(turned)[..., None], np.sin(turned)[..., None]
    off = j - centre
    x, y = off[..., 0].copy(), off[..., 1].copy()
    off[..., 0], off[..., 1] = c * x - s * y, s * x + c * y  # about the vertical through the pelvis
    got = net_turn(centre + off, *sides)
    assert got == pytest.approx([0.0, 90.0, 400.0], abs=1e-6)  # a full circle is not 0
    back = np.concatenate([(centre + off)[1:2], (centre + off)[1:2, ::-1]], axis=1)
    assert net_turn(back, *sides) == pytest.approx([0.0], abs=1e-6)  # there and back nets out


def test_pelvis_range_is_how_far_the_pelvis_rises_and_falls():
    from model_runtime.normalisation import to_normalised

    j = rigid_walk(n=3, t=41, speed=0.5)
    hop = np.array([0.0, 0.05, 0.4])[:, None] * np.sin(np.linspace(0, 2 * np.pi, 41)) ** 2
    hopped = j + hop[:, :, None, None] * np.array([0.0, 0.0, 1.0])
    assert pelvis_range(hopped) == pytest.approx([0.0, 0.05, 0.4], abs=1e-9)  # the walk: level
    # the registry's ratios: per class, the median over the clips' against the reference's
    x = to_normalised(hopped, -2.0, 2.0)
    ctx = EvalContext(ref=x[[0, 2]], ref_y=np.array([0, 1]), clips=x, clips_y=np.array([0, 1, 1]),
                      norm_min=-2.0, norm_max=2.0)  # fmt: skip
    res = calc_metric("kinematics", ctx)
    assert res["pelvis_range_real"] == pytest.approx(0.2, abs=1e-6)  # the median of 0 and 0.4
    assert res["pelvis_range"] == pytest.approx(0.05, abs=1e-6)
    assert res["pelvis_range_ratio/0"] == pytest.approx(1.0)  # both level: under 0.01 m each
    assert res["pelvis_range_ratio/1"] == pytest.approx(0.225 / 0.4, abs=1e-5)
    assert res["pelvis_range_ratio_worst"] == res["pelvis_range_ratio/1"]


def swinging(omega, n=2, t=31, fps=30.0, radius=0.3):
    """(N, T, 25, 3): ``rigid_walk`` at 1.2 m/s with both wrists on a vertical circle of
    ``radius`` about the pelvis, at ``omega`` rad/s."""
    sk = get_skeleton("ntu25")
    j = rigid_walk(n=n, t=t, fps=fps, speed=1.2)
    a = omega * np.arange(t) / fps
    circle = radius * np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], -1)  # (T, 3)
    for w in ("WristLeft", "WristRight"):
        j[:, :, sk.joint_names.index(w)] = j[:, :, 0] + circle
    return j


def test_limb_speed_is_the_joints_speed_about_the_pelvis():
    from model_runtime.normalisation import to_normalised

    sk = get_skeleton("ntu25")
    wrists = [sk.joint_names.index(w) for w in ("WristLeft", "WristRight")]
    assert limb_speed(rigid_walk(speed=1.2), wrists, 30.0) == pytest.approx(0.0, abs=1e-9)
    # the travel is taken out: a wrist on a circle moves one chord, 2 r sin(w / 2 fps), a frame
    chord = lambda w: 2 * 0.3 * np.sin(w / 60.0) * 30.0  # noqa: E731
    assert limb_speed(swinging(6.0), wrists, 30.0) == pytest.approx(chord(6.0), rel=1e-9)
    # the registry's ratios: per class, the median over the clips' against the reference's
    ref = np.concatenate([swinging(6.0), swinging(0.0)])
    mine = np.concatenate([swinging(3.0), swinging(0.0)])
    y = np.array([0, 0, 1, 1])
    ctx = EvalContext(ref=to_normalised(ref, -3.0, 3.0), ref_y=y, clips=to_normalised(mine, -3.0, 3.0),
                      clips_y=y, norm_min=-3.0, norm_max=3.0)  # fmt: skip
    res = calc_metric("kinematics", ctx)
    assert res["wrist_speed_ratio/0"] == pytest.approx(chord(3.0) / chord(6.0), rel=1e-4)
    assert res["wrist_speed_ratio/1"] == pytest.approx(1.0)  # both still: under 0.01 m/s each
    assert res["wrist_speed_ratio_worst"] == res["wrist_speed_ratio/0"]
    assert res["wrist_speed_real"] == pytest.approx(chord(6.0) / 2, rel=1e-4)  # median of 4 clips
    assert res["ankle_speed_ratio_worst"] == pytest.approx(1.0)  # the ankles ride with the pelvis


def test_registry_runs_every_metric_with_a_classifier_stand_in():
    rng = np.random.default_rng(6)
    ref, cmp_ = clips(rng, 40), clips(rng, 40)
    y = np.arange(40) % 2

    def embed(x):  # a fixed linear feature map stands in for the classifier here
        f = x.reshape(len(x), -1)[:, :12].astype(np.float64)
        return f, np.stack([f[:, 0], -f[:, 0]], 1)

    ctx = EvalContext(ref=ref, ref_y=y, clips=cmp_, clips_y=y, norm_min=-2.0, norm_max=2.0,
                      fps=30.0, embed=embed)  # fmt: skip
    names = list_metrics()
    assert {
        "mmd",
        "mmd_authors",
        "fid",
        "accuracy",
        "diversity",
        "bone_variation",
        "foot_skating",
        "kinematics",
    } <= set(names)
    res = calc_metrics(names, ctx)
    for key in ("mmd_a", "mmd_s", "mmd_a_authors", "fid", "accuracy", "diversity",
                "multimodality", "bone_cv_pct", "foot_skate", "hip_width", "hip_width_err_pct",
                "broken_pct", "sunk_pct", "sunk_pct_real", "accel", "accel_ratio", "penetration", "root_speed_ratio/0",
                "profile_dev", "profile_dev_real", "timing_lock", "timing_lock_real", "spread_lock", "spread_lock_real", "turn_deg", "turn_deg_real", "turn_ratio/0", "turn_ratio_worst", "pelvis_range", "pelvis_range_real", "pelvis_range_ratio/0", "pelvis_range_ratio_worst", "wrist_speed", "wrist_speed_real", "wrist_speed_ratio/0", "wrist_speed_ratio_worst", "ankle_speed", "ankle_speed_real", "ankle_speed_ratio/0", "ankle_speed_ratio_worst", "accuracy/0", "accuracy_worst"):  # fmt: skip
        assert np.isfinite(res[key]), key
    hit = embed(cmp_)[1].argmax(1) == y  # per class: that class's share of hits
    assert [res["accuracy/0"], res["accuracy/1"]] == [hit[y == 0].mean(), hit[y == 1].mean()]
    assert res["accuracy_worst"] == min(hit[y == 0].mean(), hit[y == 1].mean())
    with pytest.raises(ValueError, match="unknown metric"):
        calc_metric("nope", ctx)
    no_clf = EvalContext(ref=ref, ref_y=y, clips=cmp_, clips_y=y, norm_min=-2.0, norm_max=2.0)
    with pytest.raises(RuntimeError, match="classifier"):
        calc_metric("fid", no_clf)
