"""The one normalised-space <-> metres conversion, and the joint-count -> skeleton rule."""

import numpy as np
import pytest

from model_runtime.normalisation import to_metres, to_normalised
from model_runtime.skeletons import get_skeleton, skeleton_for_joints


def test_per_axis_ranges_apply_per_channel_and_move_channels_last():
    x = np.zeros((2, 3, 4, 25), np.float32)
    x[:, 0], x[:, 1], x[:, 2] = -1.0, 0.0, 1.0
    m = to_metres(x, [-2.0, 0.0, 1.0], [2.0, 4.0, 3.0])
    assert m.shape == (2, 4, 25, 3) and m.dtype == np.float64 and m.flags.c_contiguous
    np.testing.assert_array_equal(m[0, 0, 0], [-2.0, 2.0, 3.0])
    # a scalar range is the same range on every axis; a single window (C, T, V) works too
    np.testing.assert_array_equal(
        to_metres(x[0], -4.76, 4.76), to_metres(x, [-4.76] * 3, [4.76] * 3)[0]
    )
    np.testing.assert_array_equal(to_metres(x, None, None), np.moveaxis(x, 1, -1))


def test_round_trip_and_float32_matches_the_float32_formula():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (5, 3, 8, 25)).astype(np.float32)
    lo, hi = np.array([-1.2, -0.3, -2.0]), np.array([1.5, 2.1, 0.7])
    back = to_normalised(to_metres(x, lo, hi), lo, hi)
    assert back.shape == x.shape and back.dtype == np.float32
    np.testing.assert_allclose(back, x, atol=1e-6)
    lo32, hi32 = lo.astype(np.float32), hi.astype(np.float32)
    by_hand = (x.transpose(0, 2, 3, 1) + 1.0) * 0.5 * (hi32 - lo32) + lo32
    np.testing.assert_array_equal(to_metres(x, lo, hi, np.float32), by_hand)


def test_skeleton_for_joints():
    assert skeleton_for_joints(25) is get_skeleton("ntu25")
    assert skeleton_for_joints(16) is get_skeleton("h36m16")
    with pytest.raises(ValueError, match=r"no skeleton layout has 17 joints \(known: 25 \(ntu25\)"):
        skeleton_for_joints(17)
