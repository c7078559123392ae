"""The one motion request of the add-on and the batch: bounds, class lookup, resampling, and the
motion itself (compose, then the requested frame rate)."""

import numpy as np
import pytest
from model_support import random_bones_generator

from model_runtime import compose, load_generator
from model_runtime.request import (
    DEFAULT_PSI,
    REDRAW_STRIDE,
    MotionRequest,
    class_index,
    make_motion,
    resample,
    source_frames,
)


@pytest.fixture(scope="module")
def g(tmp_path_factory):
    path = random_bones_generator(tmp_path_factory.mktemp("m") / "b.safetensors", ["Walk", "jump"])
    return load_generator(path, backend="numpy")


def test_one_class_rule():
    names = ["Walk", "walk_fast", "jump"]
    assert class_index(names, "Walk") == 0 and class_index(names, "walk") == 0
    assert class_index(names, "JUMP") == 2 and class_index(names, 1) == 1
    with pytest.raises(ValueError, match="no action class 'run'.*'Walk'"):
        class_index(names, "run")
    with pytest.raises(ValueError, match="0..2"):
        class_index(names, 3)


@pytest.mark.parametrize(
    "kw, field",
    [({"psi": float("nan")}, "psi"), ({"psi": float("inf")}, "psi"), ({"psi": -0.1}, "psi"),
     ({"seed": -1}, "seed"), ({"seed": 2**40}, "seed"), ({"seed": 1.5}, "seed"),
     ({"fps": 0.0}, "fps"), ({"fps": float("nan")}, "fps")],
)  # fmt: skip
def test_bad_requests_name_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        MotionRequest.single("walk", 32, **kw)
    with pytest.raises(ValueError, match="frames"):
        MotionRequest.single("walk", 0)
    assert MotionRequest.single("walk", 10).psi == DEFAULT_PSI


def test_resample_keeps_time_and_holds_the_end():
    x = np.arange(31, dtype=np.float64)[:, None, None] * np.ones((1, 2, 3))  # 1 unit per frame
    y = resample(x, 30.0, 24.0)
    assert len(y) == 25 and np.allclose(y[:, 0, 0], np.arange(25) * 30 / 24)
    assert np.allclose(y[4], x[5]) and np.allclose(y[-1], x[-1])  # 4/24 s == 5/30 s, same end
    assert np.array_equal(resample(x, 30.0, 30.0), x)
    held = resample(x, 30.0, 30.0, 40)
    assert np.array_equal(held[:31], x) and (held[31:] == 30).all()


def test_motion_at_the_model_rate_is_the_plain_generation_for_short_lengths(g):
    m = make_motion(g, MotionRequest.single("jump", 20, seed=4, psi=0.9, redraw=False))
    plain = g.to_joints(g.generate("jump", seeds=[4], psi=0.9))[0, :20]
    assert m.joints.shape == (20, 25, 3) and np.abs(m.joints - plain).max() < 1e-5
    assert m.fps == g.config.fps and m.seed == 4 and m.redraws == 0


def test_frames_count_at_the_requested_rate_and_labels_follow_the_bounds(g):
    req = MotionRequest(((0, 48), ("jump", 24)), seed=1, fps=24.0, redraw=False)
    m = make_motion(g, req)
    assert m.joints.shape == (72, 25, 3) and m.fps == 24.0
    assert m.bounds == [(0, 48), (48, 72)]
    assert m.labels.tolist() == [0] * 48 + [1] * 24
    # the same motion as compose at 30 fps, read at 24 fps: frame 47 at 24 fps is 58.75 at 30
    first, total = source_frames(48, 30.0, 24.0), source_frames(72, 30.0, 24.0)
    assert (first, total) == (60, 90)
    src = compose(g, [(0, first), (1, total - first)], seed=1, psi=req.psi)
    again = resample(src.joints, 30.0, 24.0, 72)
    assert np.abs(m.joints - again).max() < 1e-5


def test_a_sunk_draw_is_drawn_again(tmp_path):
    """A random bone-output body sinks onto the floor in some draws (``quality.sink``); the one
    motion request draws such a motion again, deterministically."""
    from model_runtime import quality

    path = random_bones_generator(tmp_path / "sinks.safetensors", ["walk", "jump"], seed=2)
    g = load_generator(path, backend="numpy")
    req = lambda s, redraw: MotionRequest.single("walk", 32, seed=s, psi=1.0, redraw=redraw)  # noqa: E731
    raw = {s: make_motion(g, req(s, False)) for s in range(30)}
    sunk = [s for s, m in raw.items() if m.sink.implausible]
    fine = [s for s, m in raw.items() if not m.plausibility.implausible]
    assert sunk and fine, "the model gives both sunk and standing draws"
    for s in sunk[:3]:
        assert raw[s].redraws == 0 and raw[s].plausibility.implausible
        m = make_motion(g, req(s, True))
        assert m.redraws >= 1 and m.seed == s + m.redraws * REDRAW_STRIDE
        assert not m.plausibility.implausible and m.sink.metres >= quality.MIN_PELVIS_M
        assert np.array_equal(make_motion(g, req(s, True)).joints, m.joints)
    assert make_motion(g, req(fine[0], True)).redraws == 0


def test_the_bundled_model_stands():
    """Regression guard on the shipped weights: 20 draws per class at ψ 1, none sunk onto the
    floor (s32Z sank 30 % of its swordplay draws) or broken, and a class's draws not all moving
    at the same frames of the window (timing lock: s34D 0.144 on these draws, s35C 0.064, real
    test windows 0.011), neither as drawn before the mirror coin, which hides a lock of the
    left-right motion (s35C 0.343, s38A 0.175, s40A 0.184, s42A 0.175, s47A 0.179, s49A
    0.186, s51A 0.198), nor in the spread lock (s35C 0.172, s38A 0.145, s40A 0.142, s42A 0.145,
    s47A 0.140, s49A 0.142, s51A 0.145; real test windows 0.038), and a dribble's pelvis not
    bobbing (its median range over a window: s38A 0.095 m, s40A 0.055, s42A 0.056, s47A 0.062,
    s49A 0.054, s51A 0.063; real train windows 0.025)."""
    from model_runtime import quality
    from model_runtime.train.metrics.kinematics import pelvis_range, spread_lock, timing_lock

    g = load_generator("default", backend="numpy")
    k = len(g.classes)
    labels = np.repeat(np.arange(k), 20)
    raw = g.generate(labels, seeds=np.arange(len(labels)), psi=1.0)
    joints = g.to_joints(raw)
    bad = quality.implausible(joints)
    assert len(bad) <= 0.01 * len(labels), [g.classes[labels[i]] for i in bad]
    assert timing_lock(joints, labels) < 0.1
    assert spread_lock(joints, labels) < 0.155
    drawn = g.to_joints(g.generate(labels, seeds=np.arange(len(labels)), psi=1.0, mirror=False))
    assert timing_lock(drawn, labels) < 0.27
    dribble = labels == g.classes.index("basketball_dribble")
    assert np.median(pelvis_range(joints[dribble])) < 0.075
