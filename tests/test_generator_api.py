"""The public API: load_generator, generate, to_joints, model_id, default model path."""

import hashlib

import numpy as np
import pytest

from model_runtime import CheckpointError, load_generator
from model_runtime.api import DEFAULT_MODEL, models_dir
from model_runtime.checkpoint import save_checkpoint
from model_runtime.config import GeneratorConfig
from model_runtime.numpy_backend import NumpyGenerator
from model_runtime.sampling import draw_inputs

FIXTURE = "ntu60_mlp4_t64"
BACKENDS = ["numpy", "torch"]


@pytest.fixture(scope="module")
def ref(fixture_dir):
    npz = np.load(fixture_dir / f"{FIXTURE}.npz")
    return {k: npz[k] for k in npz.files}


@pytest.fixture(scope="module")
def pth(fixture_dir):
    return fixture_dir / f"{FIXTURE}.pth"


def _backend(name):
    if name == "torch":
        pytest.importorskip("torch")
    return name


@pytest.mark.parametrize("backend", BACKENDS)
def test_authors_file_replays_the_fixture(pth, ref, backend):
    g = load_generator(pth, backend=_backend(backend))
    assert g.backend == backend and g.config.t_size == 64
    assert g.classes[0] == "drink water" and len(g.classes) == 60
    assert g.model_id == hashlib.sha256(pth.read_bytes()).hexdigest()
    noise = [ref[f"noise/{i}"] for i in range(7)]
    out = g.generate(ref["y"].tolist(), z=ref["z"], noise=noise)
    assert out.dtype == np.float32 and out.shape == (6, 3, 64, 25)
    assert np.abs(out - ref["out"]).max() <= 5e-5
    g.w_mean = ref["trunc/w_mean"]
    trunc = g.generate(ref["y"], z=ref["z"], noise=noise, psi=0.95)
    assert np.abs(trunc - ref["trunc/out_psi095"]).max() <= 5e-5


def test_w_mean_is_computed_once_at_load(pth):
    g = load_generator(pth, backend="numpy")
    first = g.w_mean
    assert first.shape == (60, 572)  # one truncation centre per class
    z = np.random.RandomState(0).normal(0.0, 1.0, (1000, 512)).astype(np.float32)
    impl = NumpyGenerator(g.config, g.checkpoint.params)
    for k in (0, 17, 59):  # each row is the mean mapping output of its own class
        want = impl.mapping(z, np.full(1000, k)).astype(np.float64).mean(0)
        np.testing.assert_allclose(first[k], want, rtol=1e-5, atol=1e-5)
    g.generate([0], seeds=[1], psi=0.5)
    assert g.w_mean is first  # generate never replaces it


@pytest.mark.parametrize("backend", BACKENDS)
def test_truncation_keeps_each_sample_on_its_own_class(pth, backend):
    g = load_generator(pth, backend=_backend(backend))
    labels = [3, 3, 40, 40]
    noise = [np.zeros((4, 1, t, v), np.float32) for t, v in g.noise_shapes()]
    # psi = 0 puts every sample on its class centre: same class -> same clip, classes differ
    out = g.generate(labels, seeds=[1, 2, 3, 4], psi=0.0, noise=noise)
    assert np.abs(out[0] - out[1]).max() < 1e-6 and np.abs(out[2] - out[3]).max() < 1e-6
    assert np.abs(out[0] - out[2]).max() > 1e-3
    # the authors' single centre belongs to no class: psi = 0 gives one clip for all labels
    per_class = g.w_mean
    g.w_mean = NumpyGenerator(g.config, g.checkpoint.params).compute_w_mean(1000, seed=0)
    one = g.generate(labels, seeds=[1, 2, 3, 4], psi=0.0, noise=noise)
    assert np.abs(one[0] - one[2]).max() < 1e-6
    # both backends compute the same centres and apply them alike
    ref = NumpyGenerator(g.config, g.checkpoint.params)
    np.testing.assert_allclose(per_class, ref.compute_class_w_mean(), rtol=1e-5, atol=1e-5)
    g.w_mean = per_class
    z, nz = draw_inputs(4, 512, ref.noise_shapes(), seeds=[5, 6, 7, 8])
    np.testing.assert_allclose(
        g.generate(labels, z=z, noise=nz, psi=0.7), ref.forward(z, labels, nz, psi=0.7), atol=5e-5
    )
    with pytest.raises(ValueError, match="per-class centres needs the labels"):
        ref.truncate(ref.mapping(z, labels), 0.7)
    with pytest.raises(ValueError, match=r"w_mean: expected 572 floats \(1, D\) or one row per"):
        g.w_mean = np.zeros((5, 572), np.float32)


@pytest.mark.parametrize("backend", BACKENDS)
def test_seeds_labels_and_variation(pth, backend):
    g = load_generator(pth, backend=_backend(backend))
    a = g.generate(["drink water", "Falling", 7], seeds=[10, 11, 12])
    b = g.generate([42, 0], seeds=[11, 10])
    np.testing.assert_allclose(a[1], b[0], atol=1e-5)  # seed 11 + class 42 ("falling")
    np.testing.assert_allclose(a[0], b[1], atol=1e-5)
    one = g.generate(3, seeds=[5, 6])  # one label repeated over the seeds
    assert one.shape[0] == 2 and np.abs(one[0] - one[1]).max() > 1e-3
    z = np.random.default_rng(0).standard_normal((2, 512)).astype(np.float32)
    still = g.generate([1, 1], z=z, variation=False)
    np.testing.assert_array_equal(still, g.generate([1, 1], z=z, variation=False))
    assert np.abs(g.generate([1, 1], z=z) - still).max() > 1e-3  # noise does something
    with pytest.raises(ValueError, match="label 'moonwalk': not a class"):
        g.generate(["moonwalk"])
    with pytest.raises(ValueError, match="label 60: expected a class index 0..59"):
        g.generate([60])
    with pytest.raises(ValueError, match="labels: expected at least one"):
        g.generate([])
    assert "ntu60_mlp4_t64.pth (authors-pth" in repr(g) and "60 classes" in repr(g)
    with pytest.raises(ValueError, match="disagree on the batch size"):
        g.generate([1, 2], seeds=[1, 2, 3])
    with pytest.raises(ValueError, match=r"z: expected shape \(N, 512\)"):
        g.generate([1], z=np.zeros((1, 10)))


def test_to_joints(tmp_path, pth, ref):
    params = {k[len("param/") :]: v for k, v in ref.items() if k.startswith("param/")}
    authors = load_generator(pth, backend="numpy")  # no normalisation: placed by estimate
    j = authors.to_joints(np.zeros((1, 3, 64, 25), np.float32))
    assert j.shape == (1, 64, 25, 3) and not j.any() and authors.placement is not None
    cfg = GeneratorConfig(n_classes=60, norm_min=[-1.0, -2.0, 0.0], norm_max=[1.0, 2.0, 2.0])
    g = load_generator(save_checkpoint(tmp_path / "m.safetensors", params, cfg), backend="numpy")
    out = np.zeros((2, 3, 64, 25), np.float32)
    out[:, :, 0, 0] = -1.0
    out[:, :, 0, 1] = 1.0
    j = g.to_joints(out)
    assert j.shape == (2, 64, 25, 3)
    np.testing.assert_allclose(j[0, 0, 0], [-1.0, -2.0, 0.0])
    np.testing.assert_allclose(j[0, 0, 1], [1.0, 2.0, 2.0])
    np.testing.assert_allclose(j[1, 5, 7], [0.0, 0.0, 1.0])  # x = 0 is the middle of the range
    assert g.to_joints(out[0]).shape == (64, 25, 3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_our_file_round_trip_matches_direct_forward(tmp_path, ref, backend):
    params = {k[len("param/") :]: v for k, v in ref.items() if k.startswith("param/")}
    cfg = GeneratorConfig(n_classes=60, t_size=128, dataset="unit")
    wm = ref["trunc/w_mean"]
    path = save_checkpoint(tmp_path / "m.safetensors", params, cfg, wm)
    g = load_generator(path, backend=_backend(backend))
    np.testing.assert_array_equal(g.w_mean, wm)
    assert g.config.dataset == "unit" and g.config.t_size == 128
    out = g.generate([3, 4], seeds=[1, 2], psi=0.8)
    direct = NumpyGenerator(cfg, params, wm)

    z, noise = draw_inputs(2, 512, direct.noise_shapes(), seeds=[1, 2])
    np.testing.assert_allclose(out, direct.forward(z, [3, 4], noise, psi=0.8), atol=1e-5)
    assert out.shape == (2, 3, 128, 25)


def test_torch_export_loads_without_torch(tmp_path):
    torch = pytest.importorskip("torch")
    from model_runtime.torch_backend import export_generator
    from model_runtime.torch_backend.networks import Generator

    torch.manual_seed(0)
    cfg = GeneratorConfig(
        n_classes=4, t_size=32, widths=(32, 16, 16, 8, 8), class_names=["a", "b", "c", "d"]
    )
    gen = Generator(cfg, mapping_init="torch").eval()
    with torch.no_grad():
        for blk in gen.st_gcn_networks:
            blk.noise.weight.normal_()
    path = export_generator(gen, tmp_path / "exported.safetensors", n_w_mean=100, seed=3)
    g = load_generator(path, backend="numpy")
    assert g.classes == ["a", "b", "c", "d"]
    np.testing.assert_allclose(g.w_mean, gen.w_mean.numpy(), atol=1e-6)
    z = np.random.default_rng(1).standard_normal((3, 512)).astype(np.float32)
    noise = [
        np.random.default_rng(i).standard_normal((3, 1, t, v)).astype(np.float32)
        for i, (t, v) in enumerate(g.noise_shapes())
    ]
    with torch.no_grad():
        want = gen(z, [0, 1, 3], noise=noise, psi=0.7).numpy()
    np.testing.assert_allclose(
        g.generate(["a", "b", "d"], z=z, noise=noise, psi=0.7), want, atol=1e-5
    )


def test_default_path_and_bad_arguments(tmp_path):
    default = models_dir() / DEFAULT_MODEL
    if default.is_file():
        assert load_generator("default", backend="numpy").path == default
    else:
        with pytest.raises(
            FileNotFoundError, match="cmu_default.safetensors: the default model is not installed"
        ):
            load_generator("default")
    with pytest.raises(ValueError, match="backend: expected one of"):
        load_generator("default", backend="jax")
    with pytest.raises(CheckpointError, match="no such model file"):
        load_generator(tmp_path / "missing.safetensors", backend="numpy")
    p = tmp_path / "junk.safetensors"
    p.write_bytes(b"not a model at all")
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        load_generator(p, backend="numpy")


def test_device_choice(tmp_path, pth, ref):
    z, y = ref["z"], ref["y"]
    noise = [ref[f"noise/{i}"] for i in range(7)]
    cpu = load_generator(pth, backend="numpy").generate(y, z=z, noise=noise)
    with pytest.raises(ValueError, match="device 'cuda' needs the torch backend"):
        load_generator(pth, backend="numpy", device="cuda")
    torch = pytest.importorskip("torch")
    g = load_generator(pth, backend="torch", device="cpu")
    assert g.device == "cpu" and np.allclose(g.generate(y, z=z, noise=noise), cpu, atol=1e-5)
    with pytest.raises(ValueError, match="device 'gpu0'"):
        load_generator(pth, backend="torch", device="gpu0")
    if torch.cuda.is_available():
        gpu = load_generator(pth, backend="torch", device="cuda")
        assert np.allclose(gpu.generate(y, z=z, noise=noise), cpu, atol=5e-5)
        assert np.allclose(gpu.w_mean, g.w_mean, atol=1e-5)
    else:
        with pytest.raises(ValueError, match=r"no usable CUDA GPU .*use device='cpu'"):
            load_generator(pth, backend="torch", device="cuda")
