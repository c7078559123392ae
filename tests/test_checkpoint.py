"""Our safetensors checkpoints, the authors' .pth (with and without torch), hostile files."""

import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest

from model_runtime.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from model_runtime.config import GeneratorConfig
from model_runtime.pth_reader import read_pth_numpy
from model_runtime.safetensors_io import read_safetensors, write_safetensors

FIXTURE = "ntu60_mlp4_t64"


@pytest.fixture(scope="module")
def params(fixture_dir):
    npz = np.load(fixture_dir / f"{FIXTURE}.npz")
    return {k[len("param/") :]: npz[k] for k in npz.files if k.startswith("param/")}


@pytest.fixture(scope="module")
def pth(fixture_dir):
    return fixture_dir / f"{FIXTURE}.pth"


CFG = dict(
    n_classes=60, fps=30, norm_min=[-1.0, -1.0, 0.0], norm_max=[1.0, 1.0, 2.0], dataset="ntu-test"
)


def test_round_trip_without_torch(tmp_path, params):
    cfg = GeneratorConfig(**CFG)
    wm = np.linspace(-1, 1, 572, dtype=np.float32)[None]
    path = save_checkpoint(tmp_path / "m.safetensors", params, cfg, wm)
    assert sorted(os.listdir(tmp_path)) == ["m.safetensors"]  # no temporary left behind
    ck = load_checkpoint(path)
    assert ck.source == "safetensors" and ck.config == cfg
    np.testing.assert_array_equal(ck.w_mean, wm)
    assert ck.params.keys() == params.keys()
    for k, v in params.items():
        np.testing.assert_array_equal(ck.params[k], v)
        assert ck.params[k].dtype == v.dtype
    raw = path.read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8 : 8 + n])
    assert (8 + n) % 8 == 0 and json.loads(header["__metadata__"]["config"])[
        "dataset"
    ] == "ntu-test"
    assert header["__metadata__"]["format"] == "kinetic-gan-blender/1"


def test_extra_metadata(tmp_path, params):
    cfg = GeneratorConfig(**CFG)
    path = save_checkpoint(
        tmp_path / "m.safetensors", params, cfg, metadata={"step": 1200, "note": "x"}
    )
    assert load_checkpoint(path).metadata == {"step": "1200", "note": "x"}
    with pytest.raises(CheckpointError, match=r"metadata keys \['config'\] are reserved"):
        save_checkpoint(tmp_path / "n.safetensors", params, cfg, metadata={"config": "{}"})


def test_t_size_override(tmp_path, params):
    path = save_checkpoint(tmp_path / "m.safetensors", params, GeneratorConfig(**CFG))
    ck = load_checkpoint(path, t_size=256)
    assert ck.config.t_size == 256 and ck.w_mean is None


def test_interop_with_safetensors_package(tmp_path, params):
    st = pytest.importorskip("safetensors.numpy")
    path = save_checkpoint(tmp_path / "m.safetensors", params, GeneratorConfig(**CFG))
    theirs = st.load_file(str(path))
    assert theirs.keys() == params.keys()
    assert all(np.array_equal(theirs[k], params[k]) for k in params)
    other = tmp_path / "theirs.safetensors"
    st.save_file(
        {"a": np.arange(6, dtype=np.int64).reshape(2, 3), "b": np.ones(3, np.float16)},
        str(other),
        {"x": "y"},
    )
    tensors, meta = read_safetensors(other)
    assert meta == {"x": "y"} and tensors["a"].tolist() == [[0, 1, 2], [3, 4, 5]]
    assert tensors["b"].dtype == np.float16


def test_authors_pth_without_torch_equals_npz(pth, params):
    sd = read_pth_numpy(pth)
    assert list(sd) == list(params)
    for k, v in params.items():
        assert sd[k].dtype == v.dtype and np.array_equal(sd[k], v), k


@pytest.mark.parametrize("use_torch", [False, True])
def test_authors_pth_infers_config(pth, params, use_torch):
    if use_torch:
        pytest.importorskip("torch")
    ck = load_checkpoint(pth, use_torch=use_torch)
    c = ck.config
    assert (c.n_classes, c.latent_dim, c.mlp_dim, c.channels, c.skeleton, c.t_size) == (
        60,
        512,
        4,
        3,
        "ntu25",
        64,
    )
    assert (
        c.widths == (512, 256, 128, 64, 32) and c.class_names[59] == "walking apart from each other"
    )
    assert ck.source == "authors-pth" and not c.has_normalisation
    assert load_checkpoint(pth, t_size=512, use_torch=use_torch).config.t_size == 512
    assert all(np.array_equal(ck.params[k], params[k]) for k in params)


# ---- hostile and malformed files --------------------------------------------------------------


class _RunsCode:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _zip_pickle(path, payload: bytes):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("archive/data.pkl", payload)
        z.writestr("archive/byteorder", "little")
    return path


@pytest.mark.parametrize("use_torch", [False, True])
def test_pickle_that_runs_code_is_refused(tmp_path, use_torch):
    if use_torch:
        pytest.importorskip("torch")
    marker = tmp_path / "pwned"
    evil = _zip_pickle(tmp_path / "evil.pth", pickle.dumps({"w": _RunsCode(marker)}, protocol=2))
    with pytest.raises(CheckpointError, match="evil.pth"):
        load_checkpoint(evil, use_torch=use_torch)
    bare = tmp_path / "bare.pth"
    bare.write_bytes(pickle.dumps(_RunsCode(marker), protocol=2))
    with pytest.raises(CheckpointError, match="bare.pth.*(refusing|cannot be loaded safely)"):
        load_checkpoint(bare, use_torch=use_torch)
    assert not marker.exists()


def test_restricted_reader_names_the_forbidden_global(tmp_path, pth):
    marker = tmp_path / "pwned"
    evil = _zip_pickle(tmp_path / "evil.pth", pickle.dumps([_RunsCode(marker)], protocol=2))
    with pytest.raises(
        CheckpointError,
        match=r"evil.pth: refusing to load: the pickle asks for (posix|os|nt)\.system",
    ):
        read_pth_numpy(evil)
    # the real file with one global swapped: still refused before anything is called
    tampered = _rewrite_pickle(
        pth, tmp_path / "t.pth", b"ccollections\nOrderedDict\n", b"cbuiltins\neval\n"
    )
    with pytest.raises(CheckpointError, match="builtins.eval"):
        read_pth_numpy(tampered)
    assert not marker.exists()


def _rewrite_pickle(src, dst, old: bytes, new: bytes, drop: str | None = None):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename.endswith("data.pkl"):
                assert old in data
                data = data.replace(old, new, 1)
            if drop is None or not info.filename.endswith(drop):
                zout.writestr(info.filename, data)
    return dst


@pytest.mark.parametrize("use_torch", [False, True])
def test_gpu_saved_and_legacy_files(tmp_path, pth, params, use_torch):
    """The authors saved from a CUDA model: storages say 'cuda:0'; older torch wrote bare pickles."""
    if use_torch:
        pytest.importorskip("torch")
    cuda = _rewrite_pickle(
        pth, tmp_path / "gpu.pth", b"X\x03\x00\x00\x00cpu", b"X\x06\x00\x00\x00cuda:0"
    )
    assert b"cuda:0" in zipfile.ZipFile(cuda).read("ntu60_mlp4_t64/data.pkl")
    ck = load_checkpoint(cuda, use_torch=use_torch)
    assert all(np.array_equal(ck.params[k], params[k]) for k in params)
    if not use_torch:
        return
    import torch

    legacy = tmp_path / "legacy.pth"
    torch.save(torch.load(pth, weights_only=True), legacy, _use_new_zipfile_serialization=False)
    assert legacy.read_bytes()[:1] == b"\x80"
    ck = load_checkpoint(legacy, use_torch=True)
    assert all(np.array_equal(ck.params[k], params[k]) for k in params)
    with pytest.raises(
        CheckpointError, match="legacy.pth: this is a bare pickle .* Convert it once"
    ):
        load_checkpoint(legacy, use_torch=False)


def test_pth_storage_problems(tmp_path, pth):
    wrong_type = _rewrite_pickle(
        pth, tmp_path / "a.pth", b"torch\nFloatStorage", b"torch\nDoubleStorage"
    )
    with pytest.raises(
        CheckpointError,
        match=r"a.pth: storage .* holds 1308736 bytes, expected 327184 elements of DoubleStorage",
    ):
        read_pth_numpy(wrong_type)
    missing = _rewrite_pickle(pth, tmp_path / "b.pth", b"", b"", drop="/data/3")
    with pytest.raises(CheckpointError, match="b.pth: storage .*data/3 is missing"):
        read_pth_numpy(missing)


@pytest.mark.parametrize("use_torch", [False, True])
def test_truncated_files(tmp_path, pth, params, use_torch):
    if use_torch:
        pytest.importorskip("torch")
    cut = tmp_path / "cut.pth"
    cut.write_bytes(pth.read_bytes()[:3_000_000])
    with pytest.raises(CheckpointError, match="cut.pth"):
        load_checkpoint(cut, use_torch=use_torch)
    ours = save_checkpoint(tmp_path / "m.safetensors", params, GeneratorConfig(**CFG))
    short = tmp_path / "short.safetensors"
    short.write_bytes(ours.read_bytes()[:-100])
    with pytest.raises(CheckpointError, match="short.safetensors: tensor .* outside .*truncated"):
        load_checkpoint(short)
    tiny = tmp_path / "tiny.safetensors"
    tiny.write_bytes(b"\x10\x00")
    with pytest.raises(CheckpointError, match="tiny.safetensors: expected a safetensors file"):
        load_checkpoint(tiny)
    huge = tmp_path / "huge.safetensors"
    huge.write_bytes((10**9).to_bytes(8, "little") + b"{}")
    with pytest.raises(CheckpointError, match="header length"):
        load_checkpoint(huge)


def _write_raw(path, tensors, cfg=None, meta=None):
    meta = (
        meta
        if meta is not None
        else {
            "format": "kinetic-gan-blender/1",
            "config": (cfg or GeneratorConfig(**CFG)).to_json(),
        }
    )
    write_safetensors(path, tensors, meta)
    return path


def test_wrong_shapes_missing_keys_and_nans(tmp_path, params):
    bad = dict(params)
    bad["st_gcn_networks.2.tcn.0.weight"] = np.zeros((128, 128, 5, 1), np.float32)
    p = _write_raw(tmp_path / "shape.safetensors", bad)
    with pytest.raises(
        CheckpointError,
        match=r"shape.safetensors: st_gcn_networks.2.tcn.0.weight: expected shape \(128, 128, 3, 1\), found \(128, 128, 5, 1\)",
    ):
        load_checkpoint(p)
    missing = {k: v for k, v in params.items() if k != "edge_importance.4"}
    p = _write_raw(tmp_path / "missing.safetensors", missing)
    with pytest.raises(CheckpointError, match=r"missing \['edge_importance.4'\]"):
        load_checkpoint(p)
    nan = dict(params)
    nan["mlp.mlp.2.bias"] = params["mlp.mlp.2.bias"].copy()
    nan["mlp.mlp.2.bias"][5] = np.nan
    p = _write_raw(tmp_path / "nan.safetensors", nan)
    with pytest.raises(
        CheckpointError,
        match="nan.safetensors: mlp.mlp.2.bias: expected finite values, found 1 NaN",
    ):
        load_checkpoint(p)
    with pytest.raises(CheckpointError, match="mlp.mlp.2.bias: expected finite"):
        save_checkpoint(tmp_path / "refused.safetensors", nan, GeneratorConfig(**CFG))
    assert not (tmp_path / "refused.safetensors").exists()
    p = _write_raw(tmp_path / "wm.safetensors", {**params, "w_mean": np.zeros((1, 7), np.float32)})
    with pytest.raises(CheckpointError, match="w_mean: expected 572 floats"):
        load_checkpoint(p)


def test_bad_metadata_and_header(tmp_path, params):
    p = _write_raw(tmp_path / "nometa.safetensors", {"a": np.zeros(2, np.float32)}, meta={})
    with pytest.raises(
        CheckpointError, match="nometa.safetensors: expected __metadata__ with format"
    ):
        load_checkpoint(p)
    p = _write_raw(
        tmp_path / "badcfg.safetensors",
        params,
        meta={"format": "kinetic-gan-blender/1", "config": '{"n_classes": 60, "colour": 1}'},
    )
    with pytest.raises(ValueError, match="badcfg.safetensors: unknown GeneratorConfig field"):
        load_checkpoint(p)
    header = json.dumps({"a": {"dtype": "F32", "shape": [4], "data_offsets": [0, 8]}}).encode()
    p = tmp_path / "sizes.safetensors"
    p.write_bytes(len(header).to_bytes(8, "little") + header + bytes(16))
    with pytest.raises(
        CheckpointError,
        match=r"sizes.safetensors: tensor 'a': shape \[4\] F32 needs 16 bytes, found 8",
    ):
        read_safetensors(p)
    header = json.dumps(
        {
            "a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
            "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]},
        }
    ).encode()
    p.write_bytes(len(header).to_bytes(8, "little") + header + bytes(16))
    with pytest.raises(CheckpointError, match="overlap"):
        read_safetensors(p)
    p.write_bytes((5).to_bytes(8, "little") + b"{oops" + bytes(8))
    with pytest.raises(CheckpointError, match="not valid JSON"):
        read_safetensors(p)


def test_not_a_generator_state_dict(tmp_path):
    torch = pytest.importorskip("torch")
    p = tmp_path / "other.pth"
    torch.save({"fc.weight": torch.zeros(2, 2)}, p)
    for use_torch in (True, False):
        with pytest.raises(
            CheckpointError,
            match="other.pth: expected a Kinetic-GAN generator state_dict, but 'label_emb.weight' is missing",
        ):
            load_checkpoint(p, use_torch=use_torch)
    buf = io.BytesIO()
    torch.save({"model": {"x": torch.zeros(1)}}, buf)
    p.write_bytes(buf.getvalue())
    for use_torch in (True, False):
        with pytest.raises(CheckpointError, match="other.pth"):
            load_checkpoint(p, use_torch=use_torch)


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="nothing.safetensors: no such model file"):
        load_checkpoint(tmp_path / "nothing.safetensors")


def test_convert_authors_file(tmp_path, pth, params):
    from model_runtime.checkpoint import convert_checkpoint
    from model_runtime.numpy_backend import NumpyGenerator

    out = convert_checkpoint(
        pth, tmp_path / "ntu60.safetensors", t_size=128, fps=30.0, dataset="ntu60 (authors)"
    )
    ck = load_checkpoint(out)
    assert (
        ck.source == "safetensors"
        and ck.config.t_size == 128
        and ck.config.dataset == "ntu60 (authors)"
    )
    assert ck.config.class_names[0] == "drink water"
    want = NumpyGenerator(ck.config, params).compute_class_w_mean(1000, seed=0)
    assert ck.w_mean.shape == (60, 572)
    np.testing.assert_allclose(ck.w_mean, want, atol=1e-6)
    assert all(np.array_equal(ck.params[k], params[k]) for k in params)


def test_authors_style_h36m_file_infers_its_config(tmp_path):
    torch = pytest.importorskip("torch")
    from model_runtime.torch_backend.networks import Generator

    cfg = GeneratorConfig(n_classes=10, channels=2, skeleton="h36m16", mlp_dim=2, t_size=32)
    p = tmp_path / "h36m.pth"
    torch.save(Generator(cfg).state_dict(), p)
    for use_torch in (True, False):
        c = load_checkpoint(p, t_size=256, use_torch=use_torch).config
        assert (c.n_classes, c.channels, c.skeleton, c.mlp_dim, c.t_size) == (
            10,
            2,
            "h36m16",
            2,
            256,
        )
        assert c.dataset == "h36m" and c.class_names[9] == "class_009"
