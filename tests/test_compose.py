"""compose(): chained windows with continuous seams, labels and bounds, determinism, one plain
generation for a short single segment, and the class's root speed kept over long segments."""

import numpy as np
import pytest
from model_support import random_bones_generator

from model_runtime import compose, load_generator
from model_runtime.compose import frame_steps
from model_runtime.skeletons import get_skeleton

PARENTS = get_skeleton("ntu25").parents
CHILD = [v for v, p in enumerate(PARENTS) if p >= 0]
PAR = [p for p in PARENTS if p >= 0]


@pytest.fixture(scope="module")
def bones_model(tmp_path_factory):
    path = random_bones_generator(
        tmp_path_factory.mktemp("m") / "bones.safetensors", ["a", "b", "c"]
    )
    return load_generator(path, backend="numpy")


@pytest.fixture(scope="module")
def bundled():
    return load_generator("default", backend="numpy")


def test_labels_and_bounds_add_up(bones_model):
    seq = compose(bones_model, [("a", 50), ("c", 7), (1, 40)], seed=3, psi=0.9)
    assert seq.joints.shape == (97, 25, 3) and seq.joints.dtype == np.float32
    assert seq.bounds == [(0, 50), (50, 57), (57, 97)]
    assert seq.labels.tolist() == [0] * 50 + [2] * 7 + [1] * 40
    assert seq.fps == bones_model.config.fps
    again = compose(bones_model, [("a", 50), ("c", 7), (1, 40)], seed=3, psi=0.9)
    assert np.array_equal(again.joints, seq.joints) and again.seeds == seq.seeds
    other = compose(bones_model, [("a", 50), ("c", 7), (1, 40)], seed=4, psi=0.9)
    assert not np.allclose(other.joints, seq.joints)


@pytest.mark.parametrize("which", ["bones_model", "bundled"])
def test_a_short_single_segment_is_a_plain_generation(which, request):
    g = request.getfixturevalue(which)
    n = g.config.t_size - 5
    seq = compose(g, [(g.classes[1], n)], seed=11, psi=0.8)
    plain = g.to_joints(g.generate(g.classes[1], seeds=[11], psi=0.8))[0, :n]
    assert np.abs(seq.joints - plain).max() < 1e-5
    assert seq.seeds == [11]


def test_bone_lengths_stay_exact_through_every_seam(bones_model):
    seq = compose(bones_model, [("b", 120), ("a", 60)], seed=0)
    lengths = np.linalg.norm(seq.joints[:, CHILD] - seq.joints[:, PAR], axis=-1)
    want = np.asarray(bones_model.config.bone_lengths)[CHILD]
    assert np.abs(lengths - want).max() < 5e-6


# random weights move every joint by up to a metre per frame through their noise maps; without
# the noise their motion is smooth enough for a pop to show
@pytest.mark.parametrize("which, variation", [("bones_model", False)])
def test_seams_are_no_bigger_than_steps_inside_windows(which, variation, request):
    g = request.getfixturevalue(which)
    t = g.config.t_size
    seq = compose(g, [(g.classes[0], 3 * t), (g.classes[1], t)], seed=5, variation=variation)
    steps = frame_steps(seq.joints.astype(np.float64))  # step i: frame i -> i + 1
    # a seam before every window but the first, 8 frames each, in order
    assert len(seq.seams) == len(seq.offsets) - 1 >= 5 and seq.seams[0] == (t - 8, t)
    assert all(b - a == 8 for a, b in seq.seams) and np.all(np.diff(seq.seams, axis=0) > 0)
    around = np.unique([i for a, b in seq.seams for i in range(a - 1, min(b, len(steps)))])
    inside = np.setdiff1d(np.arange(len(steps)), around)
    # a pop at a seam (a window put down in the wrong place or heading) would stand out from
    # every step the windows make on their own
    assert steps[around].max() <= 1.5 * np.percentile(steps[inside], 99)


def test_a_long_walk_keeps_walking(bundled):
    fps = bundled.config.fps
    walk = bundled.label_indices("walk")[0]
    windows = bundled.to_joints(bundled.generate(np.full(16, walk), seeds=range(16)))
    alone = np.linalg.norm(np.diff(windows[:, :, 0, :2], axis=1), axis=-1).mean() * fps
    seq = compose(bundled, [("walk", int(10 * fps))], seed=2)
    speed = np.linalg.norm(np.diff(seq.joints[:, 0, :2], axis=0), axis=-1) * fps
    last = speed[-int(2 * fps) :].mean()  # the last two seconds still move like a walk
    assert 0.5 * alone < speed.mean() < 2.0 * alone and last > 0.5 * alone


def test_bad_requests_are_refused(bones_model):
    with pytest.raises(ValueError, match="at least one"):
        compose(bones_model, [])
    with pytest.raises(ValueError, match=">= 1"):
        compose(bones_model, [("a", 0)])
    with pytest.raises(ValueError, match="overlap"):
        compose(bones_model, [("a", 40)], overlap=20)
    with pytest.raises(ValueError, match="not a class"):
        compose(bones_model, [("run", 40)])
    t = bones_model.config.t_size
    with pytest.raises(ValueError, match=f"shifts: expected 0..{t - 16} frames"):
        compose(bones_model, [("a", 40)], shifts=t - 15)


def test_later_windows_are_taken_up_at_the_frame_that_fits_best(bones_model):
    from model_runtime.compose import _Chain, _window_seeds

    g, t = bones_model, bones_model.config.t_size
    plain = compose(g, [("a", 100)], seed=4, shifts=0)
    seq = compose(g, [("a", 100)], seed=4, shifts=6)
    assert plain.offsets == [0] * len(plain.offsets)
    assert seq.offsets[0] == 0 and all(0 <= o <= 6 for o in seq.offsets)
    assert len(seq.joints) == 100 and len(seq.offsets) == len(seq.seeds) == len(seq.seams) + 1
    # each window adds T - overlap - its offset frames (the last one what is left)
    adds = [t] + [t - 8 - o for o in seq.offsets[1:]]
    assert sum(adds[:-1]) < 100 <= sum(adds)
    # the first seam: the same chain end in both, and the shifted choice is the best of more
    chain = _Chain(g.config.skeleton, 8, float(g.config.fps))
    chain.extend(g.to_joints(g.generate(np.zeros(1, int), seeds=[4]))[0].astype(float), t)
    seeds = _window_seeds(4, 1, 8)
    wins = g.to_joints(g.generate(np.zeros(8, int), seeds=seeds)).astype(float)

    def fit(seed, offset):
        return chain.mismatch(
            chain.align(wins[seeds.index(seed) : seeds.index(seed) + 1, offset:])[0]
        )

    every = [fit(s, o) for s in seeds for o in range(7)]
    assert fit(seq.seeds[1], seq.offsets[1]) == pytest.approx(min(every))
    assert min(every) <= fit(plain.seeds[1], 0)
    assert any(o > 0 for o in seq.offsets)


def _stepping_body(t: int = 24, fps: float = 30.0):
    """``(T, 25, 3)``: a rigid standing pose gliding +Y at 0.6 m/s with the left foot on the
    floor (ankle 2 cm up) and the right foot lifted 0.3 m: the left foot is in contact."""
    g = np.zeros((25, 3))
    names = get_skeleton("ntu25").joint_names
    for v, p in enumerate(PARENTS):
        if p >= 0:
            down = "Hip" in names[v] or "Knee" in names[v] or "Ankle" in names[v]
            side = -0.09 if "Left" in names[v] else 0.09
            step = (side, 0.0, -0.25) if down else (0.0, 0.0, 0.12)
            if "Foot" in names[v]:
                step = (0.0, 0.1, -0.02)
            g[v] = g[p] + np.asarray(step)
    g[..., 2] -= g[names.index("AnkleLeft"), 2] - 0.02
    j = np.repeat(g[None], t, axis=0)
    right = [names.index(n) for n in ("KneeRight", "AnkleRight", "FootRight")]
    j[:, right, 2] += 0.3
    j[..., 1] += np.arange(t)[:, None] * 0.6 / fps
    return j, names


def test_a_window_is_put_down_on_the_foot_the_chain_stands_on():
    from model_runtime.compose import _Chain

    tail, names = _stepping_body()
    chain = _Chain("ntu25", 8, 30.0)
    chain.joints = tail
    # the same step further on, with its body 10 cm ahead of the foot: aligned by the root
    # alone the standing foot would jump 10 cm at the seam
    head = tail[-8:].copy()
    legs = [names.index(n) for n in ("KneeLeft", "AnkleLeft", "FootLeft")]
    body = [v for v in range(25) if v not in legs]
    head[:, body, 1] += 0.1
    head[..., 0] += 2.0  # and somewhere else entirely
    aligned = chain.align(head[None])[0]
    ankle = names.index("AnkleLeft")
    assert np.abs(aligned[:, ankle] - tail[-8:, ankle]).max() < 1e-9
    # nothing to stand on in common: the roots are matched
    flying = head.copy()
    flying[..., 2] += 0.5
    aligned = chain.align(flying[None])[0]
    assert np.abs(aligned[:, 0, :2] - tail[-8:, 0, :2]).max() < 1e-9


def test_chained_walks_slide_their_feet_little_more_than_single_windows(bundled):
    from model_runtime.train.metrics.kinematics import foot_skating

    fps = bundled.config.fps
    walk = bundled.label_indices("walk")[0]
    feet = [get_skeleton("ntu25").joint_names.index(n) for n in ("FootLeft", "FootRight")]
    windows = bundled.to_joints(bundled.generate(np.full(32, walk), seeds=range(32)))
    alone = foot_skating(windows, feet, fps)["foot_skate"]
    walks = np.stack([compose(bundled, [("walk", int(10 * fps))], seed=s).joints for s in range(8)])
    chained = foot_skating(walks, feet, fps)["foot_skate"]
    # 36 seams in all (measured 0.88x; with the export before, 1.18x, and seams aligned on the
    # root alone 1.43x)
    assert chained < 1.3 * alone
