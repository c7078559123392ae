"""Export a trained run to our checkpoint format and load it back with both backends."""

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "models" / "cmu_default.safetensors"


@pytest.fixture
def tiny_run(tmp_path):
    pytest.importorskip("torch")
    from train_support import opts

    from model_runtime.train import Trainer

    tr = Trainer(opts(tmp_path, ema=0.5), log=lambda *_: None)
    tr.run(steps=4, progress=False)
    return tr


def test_export_load_generate_round_trip_both_backends(tiny_run, tmp_path):
    import torch

    from model_runtime import load_generator
    from model_runtime.train.export import export_generator, main

    dst = tmp_path / "tiny.safetensors"
    assert main([str(Path(tiny_run.opts.out) / "last.pt"), str(dst)]) == 0
    g_np = load_generator(dst, backend="numpy")
    g_t = load_generator(dst, backend="torch")
    assert g_np.classes == g_t.classes == ["sway", "rise"]
    seeds = [11, 12, 13, 14]
    a = g_np.generate([0, 1, 1, 0], seeds=seeds)
    b = g_t.generate([0, 1, 1, 0], seeds=seeds)
    assert a.shape == (4, 3, 16, 25)
    assert np.abs(a - b).max() < 1e-5
    # the exported weights are the EMA copy, evaluated in eval mode
    ema = tiny_run.G_ema
    z = np.random.default_rng(0).normal(size=(4, 16)).astype(np.float32)
    noise = [np.zeros((4, 1, t, v), np.float32) for t, v in g_np.noise_shapes()]
    with torch.no_grad():
        ref = ema.eval()(torch.from_numpy(z), torch.tensor([0, 1, 1, 0]), noise=noise).numpy()
    assert np.abs(g_np.generate([0, 1, 1, 0], z=z, noise=noise) - ref).max() < 1e-5
    # truncation works from the stored w_mean; metres use the data set's normalisation
    assert g_np.w_mean.shape == (2, 18)  # one centre per class
    labels = [0, 1, 1, 0]
    assert np.abs(g_np.generate(labels, seeds=seeds, psi=1.0) - a).max() == 0.0
    assert np.abs(g_np.generate(labels, seeds=seeds, psi=0.5) - a).max() > 1e-6
    j = g_np.to_joints(a)
    assert np.allclose(j, (a.transpose(0, 2, 3, 1) + 1) / 2 * 4.0 - 2.0, atol=1e-6)
    # the raw G differs from its EMA copy
    raw = export_generator(
        Path(tiny_run.opts.out) / "last.pt", tmp_path / "raw.safetensors", raw=True
    )
    assert (
        np.abs(load_generator(raw, backend="numpy").generate([0, 1, 1, 0], seeds=seeds) - a).max()
        > 1e-6
    )


def test_export_refuses_a_baseline_run(tmp_path):
    pytest.importorskip("torch")
    from train_support import opts

    from model_runtime.train import Trainer
    from model_runtime.train.export import export_generator

    tr = Trainer(opts(tmp_path, arch="cgan"), log=lambda *_: None)
    tr.run(steps=2, progress=False)
    with pytest.raises(ValueError, match="cgan"):
        export_generator(Path(tr.opts.out) / "last.pt", tmp_path / "x.safetensors")


@pytest.mark.skipif(not DEFAULT.exists(), reason="the bundled model is not in this checkout")
def test_bundled_default_model_loads_without_torch():
    from model_runtime import load_generator

    g = load_generator("default", backend="numpy")
    assert DEFAULT.stat().st_size <= 25 * 1024 * 1024
    assert len(g.classes) >= 2 and g.config.dataset
    k = len(g.classes)
    out = g.generate(list(range(k)) * 4, seeds=list(range(4 * k)))
    assert out.shape[1:] == (3, g.config.t_size, 25) and np.isfinite(out).all()
    # the root slot within the activation's ±root_headroom, every other slot within tanh's ±1
    assert np.abs(out[..., 0]).max() <= g.config.root_headroom
    assert np.abs(out[..., 1:]).max() <= 1.0
    j = g.to_joints(out)
    extent = j[..., 2].max(axis=(1, 2)) - j[..., 2].min(axis=(1, 2))  # vertical extent, metres
    assert 1.2 < np.median(extent) < 2.5  # human-sized figures
    assert np.mean((extent > 0.5) & (extent < 3.0)) >= 0.75


def test_extra_smoothing_widens_the_trained_low_pass_in_both_backends(tmp_path):
    """``--extra-smooth N``: the exported file's output filter is the run's taps convolved with
    an N-tap binomial; numpy and torch agree, and the motion's acceleration falls."""
    pytest.importorskip("torch")
    from train_support import opts

    from model_runtime import load_generator
    from model_runtime.train import Trainer
    from model_runtime.train.export import main, widened_taps

    taps = (0.25, 0.5, 0.25)
    tr = Trainer(opts(tmp_path, output="bones", smooth_taps=taps), log=lambda *_: None)
    tr.run(steps=2, progress=False)
    src = str(Path(tr.opts.out) / "last.pt")
    assert main([src, str(tmp_path / "a.safetensors")]) == 0
    assert main([src, str(tmp_path / "b.safetensors"), "--extra-smooth", "5"]) == 0
    a, b = (load_generator(tmp_path / f"{n}.safetensors", backend="numpy") for n in "ab")
    want = np.convolve(taps, [1 / 16, 4 / 16, 6 / 16, 4 / 16, 1 / 16])
    assert np.allclose(b.config.smooth_taps, want) and len(b.config.smooth_taps) == 7
    assert widened_taps((), 3) == (0.25, 0.5, 0.25)
    with pytest.raises(ValueError, match="odd"):
        widened_taps(taps, 4)
    seeds = list(range(8))
    ja, jb = (g.to_joints(g.generate([0, 1] * 4, seeds=seeds), plant=False) for g in (a, b))
    accel = [np.abs(np.diff(j, 2, axis=1)).mean() for j in (ja, jb)]
    assert accel[1] < accel[0]
    bt = load_generator(tmp_path / "b.safetensors", backend="torch")
    assert (
        np.abs(bt.generate([0, 1] * 4, seeds=seeds) - b.generate([0, 1] * 4, seeds=seeds)).max()
        < 1e-5
    )


def test_a_run_given_root_headroom_from_a_plain_carry_exports_it_to_both_backends(tmp_path):
    """``--root-headroom 2 --init-from`` a plain bone run: the same weights, the root slot's
    activation widened; the exported file carries the headroom and both backends apply it."""
    pytest.importorskip("torch")
    import torch
    from train_support import opts

    from model_runtime import load_generator
    from model_runtime.train import Trainer
    from model_runtime.train.export import main, write_carry_forward

    plain = Trainer(opts(tmp_path, output="bones"), log=lambda *_: None)
    plain.run(steps=2, progress=False)
    carry = write_carry_forward(Path(plain.opts.out) / "last.pt", tmp_path / "carry.pt")
    said = []
    wide = Trainer(
        opts(tmp_path, output="bones", out=str(tmp_path / "wide"), init_from=str(carry),
             root_headroom=2.0),
        log=said.append,
    )  # fmt: skip
    assert any("trained with root headroom 1, this run uses 2" in line for line in said), said
    assert wide.G.cfg.root_headroom == 2.0
    for a, b in zip(plain.G.state_dict().values(), wide.G.state_dict().values()):
        assert torch.equal(a, b)
    wide.run(steps=2, progress=False)
    assert main([str(Path(wide.opts.out) / "last.pt"), str(tmp_path / "w.safetensors")]) == 0
    g = load_generator(tmp_path / "w.safetensors", backend="numpy")
    gt = load_generator(tmp_path / "w.safetensors", backend="torch")
    assert g.config.root_headroom == gt.config.root_headroom == 2.0
    seeds = list(range(6))
    a, b = g.generate([0, 1] * 3, seeds=seeds), gt.generate([0, 1] * 3, seeds=seeds)
    assert np.abs(a - b).max() < 1e-5
    with pytest.raises(ValueError, match="root_headroom is for output 'bones'"):
        opts(tmp_path, root_headroom=2.0)
    wide_carry = write_carry_forward(Path(wide.opts.out) / "last.pt", tmp_path / "wide.pt")
    said.clear()
    Trainer(
        opts(tmp_path, output="bones", out=str(tmp_path / "again"), init_from=str(wide_carry),
             root_headroom=2.0),
        log=said.append,
    )  # fmt: skip
    assert not any("root headroom" in line for line in said), said
