"""The torch generator and discriminator against the authors' recorded forward pass."""

import copy

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from model_runtime.config import GeneratorConfig  # noqa: E402
from model_runtime.torch_backend.networks import Discriminator, Generator  # noqa: E402

FIXTURE = "ntu60_mlp4_t64"
ATOL_OUT, ATOL_W = 5e-5, 1e-5


@pytest.fixture(scope="module", autouse=True)
def _threads():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def ref(fixture_dir):
    npz = np.load(fixture_dir / f"{FIXTURE}.npz")
    return {k: npz[k] for k in npz.files}


@pytest.fixture(scope="module")
def gen(fixture_dir):
    sd = torch.load(fixture_dir / f"{FIXTURE}.pth", weights_only=True, map_location="cpu")
    g = Generator(GeneratorConfig(n_classes=60))
    result = g.load_state_dict(sd, strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    assert list(g.state_dict()) == list(sd)
    return g.eval()


def _maxdiff(a, b):
    return float(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).max())


def test_fixture_forward_matches(gen, ref):
    noise = [ref[f"noise/{i}"] for i in range(7)]
    with torch.no_grad():
        w = gen.mapping(torch.from_numpy(ref["z"]), torch.from_numpy(ref["y"]))
        out, blocks = gen(ref["z"], ref["y"], noise=noise, return_blocks=True)
    assert _maxdiff(w, ref["w"]) <= ATOL_W
    for i, b in enumerate(blocks):
        assert _maxdiff(b, ref[f"block/{i}"]) <= ATOL_OUT, f"block {i}"
    assert _maxdiff(out, ref["out"]) <= ATOL_OUT
    # structural sanity: the recorded noise matters far more than the tolerance
    with torch.no_grad():
        other = gen(ref["z"], ref["y"], noise=[np.zeros_like(n) for n in noise])
    assert _maxdiff(other, ref["out"]) > 0.1


def test_fixture_truncation_matches(gen, ref):
    noise = [ref[f"noise/{i}"] for i in range(7)]
    g = copy.deepcopy(gen)
    wm = g.compute_w_mean(z=ref["trunc/z1000"])
    assert _maxdiff(wm, ref["trunc/w_mean"]) <= ATOL_W
    assert _maxdiff(g.compute_w_mean(seed=4001), ref["trunc/w_mean"]) <= ATOL_W
    with torch.no_grad():
        out = g(ref["z"], ref["y"], noise=noise, psi=float(ref["trunc/psi"]))
        w = g.truncate(g.mapping(torch.from_numpy(ref["z"]), torch.from_numpy(ref["y"])), 0.95)
        explicit = gen(ref["z"], ref["y"], noise=noise, psi=0.95, w_mean=ref["trunc/w_mean"])
    assert _maxdiff(w, ref["trunc/w"]) <= ATOL_W
    assert _maxdiff(out, ref["trunc/out_psi095"]) <= ATOL_OUT
    assert _maxdiff(explicit, ref["trunc/out_psi095"]) <= ATOL_OUT


def test_npz_params_load_strict_and_agree(gen, ref):
    params = {k[len("param/") :]: v for k, v in ref.items() if k.startswith("param/")}
    g = Generator.from_params(GeneratorConfig(n_classes=60), params)
    for k, v in gen.state_dict().items():
        assert torch.equal(g.state_dict()[k], v), k
    exported = g.params_numpy()
    assert exported.keys() == params.keys()
    assert all(np.array_equal(exported[k], params[k]) for k in params)


def test_truncation_needs_w_mean():
    g = Generator(GeneratorConfig(n_classes=2, widths=(16, 8, 8, 8, 8))).eval()
    with pytest.raises(ValueError, match="w_mean"):
        g(torch.zeros(1, 512), torch.zeros(1, dtype=torch.long), psi=0.7)


def test_views_share_parameters_and_keys():
    g = Generator(GeneratorConfig(n_classes=5, widths=(16, 8, 8, 8, 8))).eval()
    assert g.mapping.mlp is g.mlp and g.synthesis.blocks is g.st_gcn_networks
    assert not any(k.startswith(("mapping", "synthesis")) for k in g.state_dict())
    z, y = torch.randn(2, 512), torch.tensor([1, 4])
    noise = [np.random.default_rng(0).standard_normal((2, 1, t, v)).astype(np.float32)
             for t, v in g.synthesis.noise_shapes()]  # fmt: skip
    with torch.no_grad():
        a = g(z, y, noise=noise)
        b = g.synthesis(g.mapping(z, y), noise)
    assert torch.equal(a, b)
    twin = copy.deepcopy(g)
    assert twin.mapping.mlp is twin.mlp and twin.mlp is not g.mlp


def test_seeded_noise_is_reproducible_and_shape_checked():
    g = Generator(GeneratorConfig(n_classes=3, widths=(16, 8, 8, 8, 8))).eval()
    with torch.no_grad():  # noise weights start at zero, as in the authors' code
        for block in g.st_gcn_networks:
            block.noise.weight.fill_(0.5)
    z, y = torch.randn(2, 512), torch.tensor([0, 2])
    with torch.no_grad():
        a = g(z, y, generator=torch.Generator().manual_seed(5))
        b = g(z, y, generator=torch.Generator().manual_seed(5))
        c = g(z, y, generator=torch.Generator().manual_seed(6))
    assert torch.equal(a, b) and not torch.equal(a, c)
    bad = [np.zeros((2, 1, 1, 1), np.float32)] * 7
    with pytest.raises(ValueError, match=r"noise\[1\]: expected shape \(2, 1, 4, 1\)"):
        g(z, y, noise=bad)


@pytest.mark.parametrize("t", [32, 64, 128, 256, 512, 1024])
@pytest.mark.parametrize("skeleton, c, v", [("ntu25", 3, 25), ("h36m16", 2, 16)])
def test_generator_and_discriminator_shapes(t, skeleton, c, v):
    cfg = GeneratorConfig(n_classes=4, t_size=t, channels=c, skeleton=skeleton,
                          widths=(32, 16, 16, 8, 8), d_widths=(8, 8, 16, 16, 16, 16))  # fmt: skip
    g, d = Generator(cfg).eval(), Discriminator(cfg)
    with torch.no_grad():
        out = g(torch.randn(2, 512), torch.tensor([0, 3]))
        score = d(out, torch.tensor([0, 3]))
    assert out.shape == (2, c, t, v) and out.abs().max() <= 1
    assert score.shape == (2, 1) and torch.isfinite(score).all()


def test_authors_widths_t1024_shape():
    cfg = GeneratorConfig(n_classes=10, t_size=1024, channels=2, skeleton="h36m16")
    with torch.no_grad():
        out = Generator(cfg).eval()(torch.randn(1, 512), torch.tensor([9]))
    assert out.shape == (1, 2, 1024, 16)


def test_discriminator_gradient_penalty_double_backward():
    cfg = GeneratorConfig(n_classes=6, widths=(16, 8, 8, 8, 8), d_widths=(8, 8, 16, 16, 16, 16))
    d = Discriminator(cfg)
    x = torch.randn(3, 3, 64, 25, requires_grad=True)
    score = d(x, torch.tensor([0, 1, 5]))
    (grad,) = torch.autograd.grad(score.sum(), x, create_graph=True)
    penalty = ((grad.flatten(1).norm(dim=1) - 1) ** 2).mean()
    penalty.backward()
    # biases do not reach the input gradient; every weight does
    grads = {k: p.grad for k, p in d.named_parameters() if not k.endswith("bias")}
    assert all(gr is not None and torch.isfinite(gr).all() for gr in grads.values())
    assert (
        d.fcn.weight.grad.abs().sum() > 0
        and d.st_gcn_networks[0].gcn.conv.weight.grad.abs().sum() > 0
    )
    assert Discriminator(cfg, widths=(4, 4, 4, 4, 4, 8)).fcn.in_features == 8


def test_generator_trains_end_to_end():
    cfg = GeneratorConfig(n_classes=2, widths=(16, 8, 8, 8, 8), t_size=32)
    g = Generator(cfg, mapping_init="torch").train()
    out = g(torch.randn(4, 512), torch.tensor([0, 1, 0, 1]))
    out.square().mean().backward()
    assert g.label_emb.weight.grad.abs().sum() > 0 and g.edge_importance[6].grad.abs().sum() > 0


def _plain_forward(g, z, labels, noise):
    """The authors' block order written out directly (add joints, repeat frames, residual, graph
    conv, temporal conv, noise, activation), over the same modules: the reference for training."""
    x = g.mlp(torch.cat((g.label_emb(labels), z), -1))
    x = x.view(*x.shape, 1, 1)
    for block, imp, nz in zip(g.st_gcn_networks, g.edge_importance, noise):
        s = block.spec
        if s.upsample:
            x = x @ block.up
        x = torch.nn.functional.interpolate(x, size=(s.t_out, x.shape[-1]))
        res = {"none": 0, "identity": x}.get(s.residual)
        res = block.residual(x) if res is None else res
        n, _, t, v = x.shape
        h = block.gcn.conv(x).view(n, 3, s.c_out, t, v)
        h = torch.einsum("nkctv,kvw->nctw", h, block.A * imp)
        y = block.tcn(h) + res + block.noise.weight * nz
        x = torch.tanh(y) if s.activation == "tanh" else torch.nn.functional.leaky_relu(y, 0.2)
    return x


@pytest.mark.parametrize(
    "t, skeleton, c, widths",
    [(32, "ntu25", 3, (48, 32, 24, 16, 8)), (64, "h36m16", 2, (48, 32, 24, 16, 8)),
     (32, "ntu25", 3, (96, 160, 144, 136, 8))],  # wide: temporal taps at the input frame rate
)  # fmt: skip
def test_training_forward_and_gradients_match_the_plain_block_order(t, skeleton, c, widths):
    """Train mode (BatchNorm on batch statistics): same outputs, gradients and running stats.

    Gradients are compared in float64: in float32, gradients through batch statistics (e.g. of
    conv biases right before a BatchNorm, which are exactly 0) are dominated by rounding.
    """
    cfg = GeneratorConfig(n_classes=5, t_size=t, channels=c, skeleton=skeleton, widths=widths)
    torch.manual_seed(1)
    ours = Generator(cfg, mapping_init="torch").train()
    with torch.no_grad():
        for p in ours.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    z, y = torch.randn(6, 512), torch.tensor([0, 1, 2, 3, 4, 0])
    noise = [torch.randn(6, 1, tt, v) for tt, v in ours.synthesis.noise_shapes()]
    with torch.no_grad():
        a32, b32 = ours(z, y, noise=noise), _plain_forward(copy.deepcopy(ours), z, y, noise)
    assert (a32 - b32).abs().max() <= 1e-5 and b32.std() > 0.05
    ours = ours.double()
    plain = copy.deepcopy(ours)
    z, noise = z.double(), [nz.double() for nz in noise]
    a, b = ours(z, y, noise=noise), _plain_forward(plain, z, y, noise)
    weight = torch.linspace(-1, 1, a.numel(), dtype=torch.float64).view_as(a)
    (a * weight).sum().backward()
    (b * weight).sum().backward()
    for (name, p), q in zip(ours.named_parameters(), plain.parameters()):
        scale = max(1.0, float(q.grad.abs().max()))
        assert (p.grad - q.grad).abs().max() <= 1e-9 * scale, name
    assert max(float(p.grad.abs().max()) for p in plain.parameters()) > 1e-2
    for (name, buf), ref_buf in zip(ours.named_buffers(), plain.buffers()):
        if "running" in name:
            assert torch.allclose(buf, ref_buf, atol=1e-9), name  # same BN statistics updates


@pytest.mark.parametrize("skeleton, c", [("ntu25", 3), ("h36m16", 2)])
def test_discriminator_keys_follow_the_authors_layout(skeleton, c):
    from model_runtime.architecture import discriminator_param_shapes

    cfg = GeneratorConfig(n_classes=60, channels=c, skeleton=skeleton)
    d = Discriminator(cfg)
    got = {k: tuple(v.shape) for k, v in d.state_dict().items()}
    assert got == discriminator_param_shapes(cfg)
    # authors' widths: block 5 maps 512 -> 512, so its residual is the identity (no weights)
    assert (
        "st_gcn_networks.5.residual.weight" not in got
        and "st_gcn_networks.0.residual.weight" not in got
    )
    assert got["st_gcn_networks.0.gcn.conv.weight"] == (96, 60 + c, 1, 1)


def test_bench_authors_order_reference_replays_the_fixture(gen, ref):
    from model_runtime.train.inference_bench import _authors_order

    noise = [torch.from_numpy(ref[f"noise/{i}"]) for i in range(7)]
    with torch.no_grad():
        out = _authors_order(gen, torch.from_numpy(ref["z"]), torch.from_numpy(ref["y"]), noise)
    assert _maxdiff(out, ref["out"]) <= ATOL_OUT
