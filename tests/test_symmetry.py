"""Mirrored draws (``model_runtime.symmetry``): the mirror of a bone-output model's output is
the mirrored body exactly, numpy equals torch, the coin is the seed's own and leaves z and noise
alone, and the bundled model's classes no longer drift to one side."""

import numpy as np
import pytest
from model_support import random_bones_generator

from model_runtime import load_generator
from model_runtime import motion_head as mh
from model_runtime.config import GeneratorConfig
from model_runtime.data.windows import mirror as mirror_joints
from model_runtime.skeletons import get_skeleton
from model_runtime.symmetry import mirror_coins, mirror_index, mirror_raw

NTU = get_skeleton("ntu25")
MIR = mirror_index(NTU)
CLASSES = ["walk", "wave", "sit"]


def symmetric_config(**kw) -> GeneratorConfig:
    """A bone-output config with equal left and right bones (as a mirrored data set gives) and a
    root mean off the midline, so the root's offset is exercised."""
    rng = np.random.default_rng(3)
    lengths = np.r_[0.0, rng.uniform(0.03, 0.45, 24)]
    lengths = (lengths + lengths[MIR]) / 2
    base = dict(n_classes=3, latent_dim=16, t_size=32, mlp_dim=2, widths=(16, 16, 8, 8, 8),
                output="bones", bone_lengths=lengths.tolist(), root_mean=[0.1, -0.2, 0.95],
                root_scale=[1.5, 2.0, 0.4], root_velocity=True)  # fmt: skip
    return GeneratorConfig(**{**base, **kw})


def random_output(cfg, n=5, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return mh.apply_head(rng.uniform(-1, 1, (n, 3, cfg.t_size, 25)).astype(np.float32), cfg)


def test_the_counterpart_of_every_joint_by_name():
    names = NTU.joint_names
    assert np.array_equal(MIR[MIR], np.arange(25))
    for i, j in enumerate(MIR):
        a, b = names[i], names[j]
        if "Left" in a or "Right" in a:
            assert b == a.replace("Left", "R").replace("Right", "Left").replace("R", "Right", 1)
        else:
            assert i == j
    h36 = get_skeleton("h36m16")
    m = mirror_index(h36)
    assert h36.joint_names[m[h36.joint_names.index("LeftElbow")]] == "RightElbow"


def test_mirrored_bones_are_the_mirrored_body_in_every_frame():
    for cfg in (symmetric_config(), symmetric_config(root_velocity=False, root_clearance=True)):
        raw = random_output(cfg)
        m = mirror_raw(raw, cfg)
        np.testing.assert_allclose(mirror_raw(m, cfg), raw, atol=1e-6)  # an involution
        want = mirror_joints(mh.bones_to_joints(raw, cfg))
        np.testing.assert_allclose(mh.bones_to_joints(m, cfg), want, atol=2e-5)
        # the root's offset is needed: a plain sign flip moves the path by 2 root_mean_x a frame
        naive = raw[:, :, :, MIR].copy()
        naive[:, 0] *= -1
        assert np.abs(mh.bones_to_joints(naive, cfg) - want).max() > 0.1
    planted = symmetric_config(plant_feet=True)
    raw = random_output(planted, seed=1)
    np.testing.assert_allclose(
        mh.to_joints(mirror_raw(raw, planted), planted),
        mirror_joints(mh.to_joints(raw, planted)), atol=1e-4,
    )  # fmt: skip


def test_only_the_chosen_draws_change_and_bad_input_is_named():
    cfg = symmetric_config()
    raw = random_output(cfg, n=4)
    which = np.array([True, False, False, True])
    m = mirror_raw(raw, cfg, which)
    assert np.array_equal(m[~which], raw[~which])
    np.testing.assert_allclose(m[which], mirror_raw(raw[which], cfg))
    with pytest.raises(ValueError, match="4 flags"):
        mirror_raw(raw, cfg, [True])
    with pytest.raises(ValueError, match="bone-output"):
        mirror_raw(raw, GeneratorConfig(n_classes=3, latent_dim=16, mlp_dim=2))
    with pytest.raises(ValueError, match="mirror_draws is for output 'bones'"):
        GeneratorConfig(n_classes=3, latent_dim=16, mlp_dim=2, mirror_draws=True)
    with pytest.raises(ValueError, match="mirror_draws: expected true or false"):
        symmetric_config(mirror_draws="yes")


def test_numpy_and_torch_mirror_alike_and_gradients_pass():
    torch = pytest.importorskip("torch")
    from model_runtime.train.mirror import Mirror

    cfg = symmetric_config()
    raw = random_output(cfg, n=6)
    which = np.array([True, False, True, True, False, False])
    x = torch.from_numpy(raw).requires_grad_(True)
    out = Mirror(cfg)(x, torch.from_numpy(which))
    np.testing.assert_allclose(out.detach().numpy(), mirror_raw(raw, cfg, which), atol=1e-6)
    out[:, 0].sum().backward()  # x's gradient: -1 where mirrored, +1 where not
    g = x.grad[:, 0].numpy()
    assert np.all(g[which] == -1) and np.all(g[~which] == 1)


def test_a_model_that_mirrors_its_draws_flips_a_seeds_coin_and_nothing_else(tmp_path):
    path = random_bones_generator(tmp_path / "m.safetensors", CLASSES, seed=2, mirror_draws=True)
    g = load_generator(path, backend="numpy")
    seeds = np.arange(200)
    plain = g.generate([0], seeds=seeds, mirror=False)
    out = g.generate([0], seeds=seeds)
    coins = mirror_coins(200, seeds=seeds)
    assert 70 < coins.sum() < 130  # a fair coin, 200 throws
    assert np.array_equal(out[~coins], plain[~coins])  # z and noise are the seed's as before
    np.testing.assert_allclose(out[coins], mirror_raw(plain[coins], g.config), atol=1e-6)
    # a draw is the same whatever batch it is in (to float32 rounding of the batched products)
    np.testing.assert_allclose(g.generate([0], seeds=seeds[5:9]), out[5:9], atol=1e-5)
    everything = g.generate([0], seeds=seeds[:4], mirror=True)
    first = g.generate([0], seeds=seeds[:4], mirror=False)
    np.testing.assert_allclose(everything, mirror_raw(first, g.config), atol=1e-6)
    z = np.random.default_rng(0).standard_normal((3, 16)).astype(np.float32)
    np.testing.assert_array_equal(g.generate([1], z=z, variation=False),
                                  g.generate([1], z=z, variation=False, mirror=False))  # fmt: skip
    with pytest.raises(ValueError, match="one per sample"):
        g.generate([0], seeds=seeds[:3], mirror=[True, False])
    with pytest.raises(ValueError, match="one per sample"):
        g.generate([0], seeds=seeds[:3], mirror="yes")


def test_a_model_without_the_flag_does_not_mirror_unless_asked(tmp_path):
    g = load_generator(random_bones_generator(tmp_path / "p.safetensors", CLASSES, seed=2))
    seeds = np.arange(12)
    plain = g.generate([2], seeds=seeds)
    assert np.array_equal(plain, g.generate([2], seeds=seeds, mirror=False))
    np.testing.assert_allclose(g.generate([2], seeds=seeds, mirror=True),
                               mirror_raw(plain, g.config), atol=1e-6)  # fmt: skip


def test_an_authors_joint_model_cannot_be_mirrored(fixture_dir):
    g = load_generator(fixture_dir / "ntu60_mlp4_t64.pth", backend="numpy")
    g.generate([0], seeds=[1, 2], mirror=False)
    with pytest.raises(ValueError, match="joint-output model"):
        g.generate([0], seeds=[1, 2], mirror=True)


def test_the_bundled_models_classes_do_not_drift_to_one_side():
    """Every real class's mean sideways drift over a window is 0 (the data set holds every window
    and its mirror image); with mirrored draws the bundled model's is within four standard errors
    of 0 in every class, and smaller over the classes than with every draw as G makes it."""
    g = load_generator("default", backend="numpy")
    assert g.config.mirror_draws
    n = 48
    drift = {}
    for mirror in (None, False):
        per = []
        for c in range(g.config.n_classes):
            j = g.to_joints(g.generate([c], seeds=np.arange(n), mirror=mirror))
            per.append(j[:, -1, 0, 0] - j[:, 0, 0, 0])  # the pelvis's x, last frame - first
        drift[mirror] = np.array(per)  # (classes, n) metres
    sym = drift[None]
    stderr = sym.std(axis=1) / np.sqrt(n)
    assert np.all(np.abs(sym.mean(axis=1)) < 4 * stderr + 1e-3), np.round(sym.mean(axis=1), 3)
    assert np.abs(sym.mean(axis=1)).mean() < np.abs(drift[False].mean(axis=1)).mean()


def test_training_with_mirrored_draws_mirrors_half_of_each_fake_batch(tmp_path):
    """``--mirror-draws``: every fake the critic, the auxiliary classifier and the motion term
    see is G's draw or its mirror image; the export keeps the setting, a resume cannot flip it."""
    torch = pytest.importorskip("torch")
    from train_support import opts

    from model_runtime.train import Trainer
    from model_runtime.train.export import main as export_main
    from model_runtime.train.mirror import Mirror

    quiet = dict(log=lambda *_: None)
    o = opts(tmp_path, output="bones", mirror_draws=True)
    tr = Trainer(o, **quiet)
    assert tr.model_config.mirror_draws
    z, y = torch.randn(64, o.latent_dim), torch.arange(64) % 2
    with torch.no_grad():
        fake, plain = tr.fakes(z, y), tr.G(z, y)
        mirrored = Mirror(tr.model_config)(plain, torch.ones(64, dtype=torch.bool))
    same = (fake - plain).flatten(1).abs().amax(1) < 1e-6
    flipped = (fake - mirrored).flatten(1).abs().amax(1) < 1e-6
    assert torch.all(same ^ flipped) and 16 < int(flipped.sum()) < 48
    tr.run(steps=2, progress=False)
    src = str(tmp_path / "run" / "last.pt")
    assert export_main([src, str(tmp_path / "on.safetensors")]) == 0
    assert export_main([src, str(tmp_path / "off.safetensors"), "--no-mirror-draws"]) == 0
    assert load_generator(tmp_path / "on.safetensors").config.mirror_draws
    assert not load_generator(tmp_path / "off.safetensors").config.mirror_draws
    with pytest.raises(ValueError, match="configuration differs"):
        Trainer(opts(tmp_path, output="bones"), resume=True, **quiet)
    with pytest.raises(ValueError, match="mirror_draws is for output 'bones'"):
        opts(tmp_path, mirror_draws=True)
