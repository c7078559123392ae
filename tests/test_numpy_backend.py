"""The numpy backend against the authors' recorded pass and against the torch reference."""

import numpy as np
import pytest
from model_support import random_params

from model_runtime.config import GeneratorConfig
from model_runtime.numpy_backend import NumpyGenerator
from model_runtime.pth_reader import read_pth_numpy
from model_runtime.sampling import draw_inputs

FIXTURE = "ntu60_mlp4_t64"
ATOL_OUT, ATOL_W = 5e-5, 1e-5


@pytest.fixture(scope="module")
def ref(fixture_dir):
    npz = np.load(fixture_dir / f"{FIXTURE}.npz")
    return {k: npz[k] for k in npz.files}


def _params(ref):
    return {k[len("param/") :]: v for k, v in ref.items() if k.startswith("param/")}


def _maxdiff(a, b):
    return float(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).max())


@pytest.mark.parametrize("source", ["npz", "pth"])
def test_fixture_replay(ref, fixture_dir, source):
    params = _params(ref) if source == "npz" else read_pth_numpy(fixture_dir / f"{FIXTURE}.pth")
    g = NumpyGenerator(GeneratorConfig(n_classes=60), params)
    noise = [ref[f"noise/{i}"] for i in range(7)]
    assert _maxdiff(g.mapping(ref["z"], ref["y"]), ref["w"]) <= ATOL_W
    out, blocks = g.forward(ref["z"], ref["y"], noise=noise, return_blocks=True)
    assert out.dtype == np.float32 and out.shape == (6, 3, 64, 25)
    for i, b in enumerate(blocks):
        assert _maxdiff(b, ref[f"block/{i}"]) <= ATOL_OUT, f"block {i}"
    assert _maxdiff(out, ref["out"]) <= ATOL_OUT
    g.compute_w_mean(z=ref["trunc/z1000"])
    assert _maxdiff(g.w_mean, ref["trunc/w_mean"]) <= ATOL_W
    assert _maxdiff(g.truncate(g.mapping(ref["z"], ref["y"]), 0.95), ref["trunc/w"]) <= ATOL_W
    trunc = g.forward(ref["z"], ref["y"], noise=noise, psi=float(ref["trunc/psi"]))
    assert _maxdiff(trunc, ref["trunc/out_psi095"]) <= ATOL_OUT
    # a wrong label moves the output far beyond the tolerance (the test can fail)
    other = g.forward(ref["z"], (ref["y"] + 1) % 60, noise=noise)
    assert _maxdiff(other, ref["out"]) > 100 * ATOL_OUT


def test_w_mean_from_seed_equals_authors_draw(ref):
    g = NumpyGenerator(GeneratorConfig(n_classes=60), _params(ref))
    assert _maxdiff(g.compute_w_mean(1000, seed=4001), ref["trunc/w_mean"]) <= ATOL_W


@pytest.mark.parametrize("t", [32, 64, 128, 256, 512, 1024])
@pytest.mark.parametrize("skeleton, c, v", [("ntu25", 3, 25), ("h36m16", 2, 16)])
def test_shapes_all_lengths(t, skeleton, c, v):
    cfg = GeneratorConfig(
        n_classes=5, t_size=t, channels=c, skeleton=skeleton, widths=(32, 16, 16, 8, 8)
    )
    g = NumpyGenerator(cfg, random_params(cfg, t))
    z, noise = draw_inputs(3, cfg.latent_dim, g.noise_shapes(), seeds=[1, 2, 3])
    out = g.forward(z, [0, 4, 2], noise)
    assert out.shape == (3, c, t, v) and out.dtype == np.float32
    assert np.isfinite(out).all() and np.abs(out).max() <= 1.0
    assert _maxdiff(out[0], out[1]) > 1e-3  # different samples differ
    try:
        from model_runtime.torch_backend import TorchGenerator
    except ImportError:
        return
    fast = TorchGenerator(cfg, random_params(cfg, t)).forward(z, [0, 4, 2], noise)
    assert fast.shape == out.shape and _maxdiff(fast, out) <= ATOL_W


def test_authors_widths_h36m_t1024():
    cfg = GeneratorConfig(n_classes=10, t_size=1024, channels=2, skeleton="h36m16")
    g = NumpyGenerator(cfg, random_params(cfg, 3))
    assert g.forward(np.zeros((2, 512), np.float32), [1, 9]).shape == (2, 2, 1024, 16)


def test_noise_and_truncation_errors(ref):
    g = NumpyGenerator(GeneratorConfig(n_classes=60), _params(ref))
    with pytest.raises(ValueError, match="w_mean"):
        g.forward(ref["z"], ref["y"], psi=0.5)
    bad = [ref[f"noise/{i}"] for i in range(7)]
    bad[3] = bad[3][:, :, :4]
    with pytest.raises(ValueError, match=r"noise\[3\]: expected shape \(6, 1, 8, 5\)"):
        g.forward(ref["z"], ref["y"], noise=bad)


CONFIGS = [
    dict(n_classes=7, latent_dim=64, t_size=32, mlp_dim=2, widths=(48, 24, 16, 12, 8)),
    dict(
        n_classes=3,
        latent_dim=32,
        t_size=128,
        mlp_dim=1,
        channels=2,
        skeleton="h36m16",
        widths=(16, 16, 8, 8, 4),
    ),
    dict(n_classes=12, latent_dim=128, t_size=64, mlp_dim=3, widths=(64, 64, 32, 16, 3)),
    dict(n_classes=10, latent_dim=512, t_size=256, mlp_dim=4, channels=2, skeleton="h36m16"),
]


# numpy and torch sum in different orders (BLAS blocking, SIMD width, FMA), so they agree to the
# rounding of float32 sums, not bit for bit. The longest sums here have K ~ 1,500 terms (512
# channels x a temporal kernel of 3, then the graph's partitions); reordering one moves its
# result by about sqrt(K) u ~ 2e-6 of the terms' magnitude (u = 2^-24), and about ten such
# layers follow each other, each adding its own. So the tolerance is relative to the tensor's
# scale (its largest magnitude, at least 1) plus the element's own: RTOL_TORCH (scale + |want|).
# Worst seen over 200 random configurations (latent 16-512, T 16-256, the authors' widths and
# small ones): 1.1e-5 x scale; an absolute 1e-5 failed there, and at 1.5e-5 with another BLAS.
RTOL_TORCH = 4e-5


def _assert_float32_close(got, want):
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    scale = max(1.0, float(np.abs(want).max()))
    diff = np.abs(got - want)
    allowed = RTOL_TORCH * (scale + np.abs(want))
    assert (diff <= allowed).all(), f"max |difference| {diff.max():.3e}, scale {scale:.3g}"


@pytest.mark.parametrize("i", range(len(CONFIGS)))
def test_parity_with_torch_on_random_configurations(i):
    torch = pytest.importorskip("torch")
    from model_runtime.torch_backend import TorchGenerator
    from model_runtime.torch_backend.networks import Generator

    torch.set_num_threads(1)
    cfg = GeneratorConfig(**CONFIGS[i])
    params = random_params(cfg, 100 + i)
    ours, fast = NumpyGenerator(cfg, params), TorchGenerator(cfg, params)
    module = Generator.from_params(cfg, params)
    rng = np.random.default_rng(i)
    n = 5
    z, noise = draw_inputs(n, cfg.latent_dim, ours.noise_shapes(), rng=rng)
    labels = rng.integers(0, cfg.n_classes, n)
    wm = ours.compute_w_mean(200, seed=i)
    module.compute_w_mean(200, seed=i)
    _assert_float32_close(wm, module.w_mean)
    for psi in (1.0, 0.6):
        with torch.no_grad():
            want, want_blocks = module(z, labels, noise=noise, psi=psi, return_blocks=True)
        got, got_blocks = ours.forward(z, labels, noise, psi=psi, return_blocks=True)
        _assert_float32_close(got, want)
        for a, b in zip(got_blocks, want_blocks):
            _assert_float32_close(a, b)
        _assert_float32_close(fast.forward(z, labels, noise, psi=psi, w_mean=wm), want)
    assert np.abs(got).max() > 0.05  # the comparison is not between two near-zero tensors


def test_parity_property_over_small_configurations():
    """Random small architectures, including equal widths (identity residuals) and C = 1..3."""
    torch = pytest.importorskip("torch")
    hyp = pytest.importorskip("hypothesis")
    st = hyp.strategies
    from model_runtime.torch_backend import TorchGenerator
    from model_runtime.torch_backend.networks import Generator

    torch.set_num_threads(1)

    @hyp.settings(max_examples=12, deadline=None, derandomize=True)
    @hyp.given(
        n_classes=st.integers(1, 6),
        latent=st.integers(4, 40),
        mlp=st.integers(1, 3),
        widths=st.lists(st.sampled_from([4, 8, 12]), min_size=5, max_size=5),
        t=st.sampled_from([16, 32, 64]),
        skeleton=st.sampled_from(["ntu25", "h36m16"]),
        channels=st.integers(1, 3),
        n=st.integers(1, 4),
        psi=st.sampled_from([1.0, 0.5]),
        seed=st.integers(0, 2**16),
    )
    def check(n_classes, latent, mlp, widths, t, skeleton, channels, n, psi, seed):
        cfg = GeneratorConfig(n_classes=n_classes, latent_dim=latent, t_size=t, mlp_dim=mlp,
                              channels=channels, skeleton=skeleton, widths=tuple(widths))  # fmt: skip
        params = random_params(cfg, seed)
        ours = NumpyGenerator(cfg, params)
        module = Generator.from_params(cfg, params)
        rng = np.random.default_rng(seed)
        z, noise = draw_inputs(n, latent, ours.noise_shapes(), rng=rng)
        labels = rng.integers(0, n_classes, n)
        wm = ours.compute_w_mean(64, seed=seed)
        with torch.no_grad():
            want = module(z, labels, noise=noise, psi=psi, w_mean=wm).numpy()
        assert want.shape == (n, channels, t, cfg.num_joints)
        assert _maxdiff(ours.forward(z, labels, noise, psi=psi), want) <= ATOL_W
        fast = TorchGenerator(cfg, params, wm)
        assert _maxdiff(fast.forward(z, labels, noise, psi=psi), want) <= ATOL_W

    check()
