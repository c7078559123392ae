"""Placing a model's output that stores no normalisation (the authors' .pth files): the scale
and axes estimated from the motion itself, checked on real CMU clips put into another space."""

import numpy as np
import pytest

from model_runtime.data.bvh import read_bvh
from model_runtime.data.cmu import LEAD_IN_FRAMES, daz_to_ntu25
from model_runtime.data.labels import read_sources
from model_runtime.data.ntu_skeleton import world_to_camera
from model_runtime.placement import REFERENCE_BONE_LENGTHS, estimate_placement
from model_runtime.skeletons import get_skeleton

SK = get_skeleton("ntu25")
PARENTS = np.asarray(SK.parents)


@pytest.fixture(scope="module")
def real_windows(shared_dir):
    """(N, 32, 25, 3) world metres, Z up: 32-frame windows of every 8th real clip."""
    clips = read_sources([shared_dir / "data" / "cmu_daz_bvh", shared_dir / "data" / "cmu_more"])
    wins = []
    for c in clips[::8]:
        j = daz_to_ntu25(read_bvh(c.path), frames=slice(LEAD_IN_FRAMES, None))
        wins += [j[s : s + 32] for s in range(0, len(j) - 32, 48)]
    return np.stack(wins)


def _lengths(j):
    return np.linalg.norm(j[..., 1:, :] - j[..., PARENTS[1:], :], axis=-1)


def test_reference_lengths_are_the_real_clips_medians(real_windows):
    med = np.median(_lengths(real_windows).reshape(-1, 24), axis=0)
    np.testing.assert_allclose(REFERENCE_BONE_LENGTHS["ntu25"][1:], med, atol=0.012)


@pytest.mark.parametrize("scale", [0.4, 2.5])
def test_scale_and_axes_are_recovered_from_kinect_space(real_windows, scale):
    """Real motion in Kinect camera axes (Y up), divided by ``scale`` and moved: the estimate
    finds metres again, Z up, with bone lengths and the motion's shape unchanged."""
    world = real_windows
    out = np.moveaxis(world_to_camera(world) / scale + [0.3, -0.2, 1.0], -1, 1)  # (N, 3, T, V)
    p = estimate_placement(out)
    assert p.scale == pytest.approx(scale, rel=0.03)
    assert np.linalg.det(p.rotation) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(p.rotation @ [0.0, 1.0, 0.0], [0, 0, 1], atol=0.05)  # camera y
    placed = p.apply(out)
    assert placed.shape == world.shape and placed.dtype == np.float32
    np.testing.assert_allclose(_lengths(placed), _lengths(world) * p.scale / scale, atol=1e-4)
    root = SK.joint_names.index("SpineBase")
    np.testing.assert_allclose(placed[:, 0, root, :2], 0.0, atol=1e-5)
    np.testing.assert_allclose(placed[..., 2].min(axis=(1, 2)), 0.0, atol=1e-6)
    # the same motion up to a rotation about Z and a shift: heights above the floor agree
    h_world = world[..., 2] - world[..., 2].min(axis=(1, 2), keepdims=True)
    np.testing.assert_allclose(placed[..., 2] * scale / p.scale, h_world, atol=0.03)
    # it faces -Y: the feet point that way on average
    feet = placed[:, :, [15, 19]] - placed[:, :, [14, 18]]
    mean = feet.reshape(-1, 3).mean(axis=0)
    assert mean[1] < -0.99 * np.linalg.norm(mean[:2])
    assert "1 output unit" in p.note and "estimate" in p.note


def test_pre_normalised_z_up_space_and_bad_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"expected \(N, 3, T, 25\)"):
        estimate_placement(rng.normal(size=(2, 3, 8, 16)))
    with pytest.raises(ValueError, match="no measurable bone lengths"):
        estimate_placement(np.zeros((2, 3, 8, 25)))
    with pytest.raises(ValueError, match="no reference bone lengths"):
        estimate_placement(rng.normal(size=(2, 3, 8, 16)), skeleton="h36m16")


def test_authors_checkpoint_places_its_output_once_per_model(fixture_dir):
    from model_runtime import compose, load_generator

    g = load_generator(fixture_dir / "ntu60_mlp4_t64.pth", backend="numpy")
    assert not g.config.has_normalisation and g.places_in_metres
    p = g.placement
    assert g.placement is p  # estimated once, then kept
    raw = g.generate(["drink water", 5], seeds=[1, 2])
    j = g.to_joints(raw)
    np.testing.assert_array_equal(j, p.apply(raw))
    assert j.shape == (2, 64, 25, 3) and np.isfinite(j).all()
    np.testing.assert_allclose(j[..., 2].min(axis=(1, 2)), 0.0, atol=1e-6)
    again = load_generator(fixture_dir / "ntu60_mlp4_t64.pth", backend="numpy").placement
    assert again.scale == p.scale and np.array_equal(again.rotation, p.rotation)
    seq = compose(g, [("drink water", 40), (5, 40)], seed=3)  # chaining works on it too
    assert seq.joints.shape == (80, 25, 3) and np.isfinite(seq.joints).all()
