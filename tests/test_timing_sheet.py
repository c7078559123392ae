"""The timing-lock picture: each window's main pose component, real beside generated."""

import numpy as np
import pytest

from model_runtime.train.metrics.kinematics import main_pose_direction
from model_runtime.train.pictures import read_png_size, write_png
from model_runtime.train.timing_sheet import (
    GEN,
    HEAD_H,
    PAD,
    PLOT_H,
    PLOT_W,
    REAL,
    TITLE_H,
    class_curves,
    timing_image,
)


def _swing(phase, direction, t=32, v=5):
    """(N, T, V, 3): joints about a pelvis at (0, 0, 1) swinging along ``direction (V-1, 3)``."""
    tt = np.arange(t)[None, :, None, None]
    j = np.zeros((len(phase), t, v, 3))
    j[:, :, 0, 2] = 1.0
    j[:, :, 1:] = j[:, :, :1] + np.sin(2 * np.pi * tt / 16 + phase[:, None, None, None]) * direction
    return j


def test_main_pose_direction_recovers_the_swing_and_keeps_its_sign():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4, 3))
    j = _swing(rng.uniform(0, 2 * np.pi, 50), d)
    j[:, :, 1:] += 0.01 * rng.normal(size=j[:, :, 1:].shape)  # a little noise off the axis
    got = main_pose_direction(j)
    unit = d.ravel() / np.linalg.norm(d)
    assert abs(got @ unit) > 0.999 and np.linalg.norm(got) == pytest.approx(1.0)
    assert got[np.argmax(np.abs(got))] > 0
    assert np.allclose(main_pose_direction(_swing(rng.uniform(0, 6, 50), -d)), got, atol=1e-3)


def test_class_curves_are_the_swing_amplitude_on_the_real_axis():
    rng = np.random.default_rng(1)
    d = rng.normal(size=(4, 3))
    real = _swing(rng.uniform(0, 2 * np.pi, 40), d)
    fake = _swing(np.zeros(7), 0.5 * d)  # in step, half as far
    r, f = class_curves(real, fake)
    assert r.shape == (40, 32) and f.shape == (7, 32)
    amp = np.linalg.norm(d)
    assert np.abs(r).max() == pytest.approx(amp, rel=0.01)
    assert np.abs(f).max() == pytest.approx(0.5 * amp, rel=0.01)
    assert np.allclose(f, f[0])  # in step: every draw the same curve


def test_timing_image_lays_out_one_cell_per_class_in_both_colours(tmp_path):
    rng = np.random.default_rng(2)
    d = rng.normal(size=(4, 3))
    real = [_swing(rng.uniform(0, 2 * np.pi, 30), d) for _ in range(3)]
    fake = [_swing(np.zeros(12) + k, d) for k in range(3)]
    img = timing_image(real, fake, ["walk", "run", "jump"], columns=2)
    cell_w, cell_h = 2 * PLOT_W + 3 * PAD, TITLE_H + PLOT_H + PAD
    assert img.shape == (HEAD_H + 2 * cell_h, 2 * cell_w, 3)
    write_png(tmp_path / "t.png", img)
    assert read_png_size(tmp_path / "t.png") == (2 * cell_w, HEAD_H + 2 * cell_h)
    px = img
    for c in range(3):  # each class's real panel blue, its generated panel orange
        x0, y0 = (c % 2) * cell_w + PAD, HEAD_H + (c // 2) * cell_h + TITLE_H
        left = px[y0 : y0 + PLOT_H, x0 : x0 + PLOT_W].reshape(-1, 3)
        right = px[y0 : y0 + PLOT_H, x0 + PLOT_W + PAD : x0 + 2 * PLOT_W + PAD].reshape(-1, 3)
        assert (left == REAL).all(1).any() and not (left == GEN).all(1).any()
        assert (right == GEN).all(1).any() and not (right == REAL).all(1).any()
    with pytest.raises(ValueError, match="3 real, 2 generated"):
        timing_image(real, fake[:2], ["a", "b", "c"])
