"""The generator layout as data (no torch): parameter shapes, block schedule, config."""

import json

import numpy as np
import pytest

from model_runtime.architecture import (
    discriminator_blocks,
    generator_blocks,
    generator_param_shapes,
)
from model_runtime.config import GeneratorConfig
from model_runtime.sampling import draw_inputs, w_mean_inputs

FIXTURE = "ntu60_mlp4_t64"


@pytest.fixture(scope="module")
def meta(fixture_dir):
    return json.loads((fixture_dir / f"{FIXTURE}.json").read_text())


def test_param_shapes_equal_authors_keys(meta):
    want = {
        k[len("param/") :]: tuple(v["shape"])
        for k, v in meta["keys"].items()
        if k.startswith("param/")
    }
    ours = generator_param_shapes(GeneratorConfig(n_classes=60))
    assert list(ours) == list(want)
    assert ours == want


def test_block_schedule_equals_fixture(meta):
    blocks = generator_blocks(GeneratorConfig(n_classes=60))
    for b, rec in zip(blocks, meta["blocks"], strict=True):
        assert (b.c_in, b.c_out, b.level, b.num_joints) == (
            rec["in_channels"], rec["out_channels"], rec["graph_level"], rec["V"]
        )  # fmt: skip
        assert (b.upsample, b.t_out, b.tcn_bn) == (
            rec["spatial_upsample"], rec["T_out"], rec["tcn_batchnorm"]
        )  # fmt: skip
        assert {"none": "none", "identity": "identity", "conv": "conv1x1+batchnorm"}[
            b.residual
        ] == rec["residual"]


@pytest.mark.parametrize("t", [32, 64, 128, 256, 512, 1024])
def test_t_schedule(t):
    ts = [b.t_out for b in generator_blocks(GeneratorConfig(n_classes=10, t_size=t))]
    assert ts == [1, t // 16, t // 16, t // 8, t // 4, t // 2, t]
    d = [b.t_out for b in discriminator_blocks(GeneratorConfig(n_classes=10, t_size=t))]
    assert d == [t, t, t // 2, t // 4, t // 8, t // 16]


def test_h36m_layout_has_identity_last_residual():
    cfg = GeneratorConfig(n_classes=10, channels=2, skeleton="h36m")
    blocks = generator_blocks(cfg)
    assert cfg.skeleton == "h36m16"
    assert [b.num_joints for b in blocks] == [1, 1, 2, 2, 7, 7, 16]
    assert blocks[6].residual == "identity" and blocks[5].c_out == 2
    assert generator_param_shapes(cfg)["edge_importance.6"] == (3, 16, 16)


def test_config_json_round_trip():
    cfg = GeneratorConfig(
        n_classes=3, t_size=128, widths=(64, 32, 32, 16, 8), class_names=["walk", "run", "jump"],
        fps=60, norm_min=[-1, -2, 0], norm_max=2.5, dataset="cmu",
    )  # fmt: skip
    back = GeneratorConfig.from_json(cfg.to_json())
    assert back == cfg
    assert back.norm_max == 2.5 and back.norm_min == [-1.0, -2.0, 0.0]


def test_config_defaults_and_class_names():
    assert GeneratorConfig(n_classes=60).class_names[0] == "drink water"
    assert GeneratorConfig(n_classes=120).class_names[119].startswith("finger-guessing")
    assert GeneratorConfig(n_classes=4).class_names == [f"class_{i:03d}" for i in range(4)]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"t_size": 40}, "t_size"),
        ({"t_size": 0}, "t_size"),
        ({"widths": (1, 2, 3)}, "widths"),
        ({"class_names": ["a"]}, "class_names"),
        ({"norm_min": 0.0}, "norm_min/norm_max"),
        ({"norm_min": [0, 1], "norm_max": [1, 2]}, "norm_min"),
        ({"skeleton": "coco"}, "skeleton"),
    ],
)
def test_config_errors_name_the_field(kwargs, field):
    with pytest.raises((ValueError, KeyError), match=field.split("/")[0]):
        GeneratorConfig(n_classes=2, **kwargs)


def test_config_from_json_rejects_unknown_and_broken():
    with pytest.raises(ValueError, match="unknown GeneratorConfig field"):
        GeneratorConfig.from_dict({"n_classes": 2, "bogus": 1}, "m.safetensors")
    with pytest.raises(ValueError, match="m.safetensors: config is not valid JSON"):
        GeneratorConfig.from_json("{", "m.safetensors")


def test_w_mean_draw_matches_the_authors(fixture_dir):
    ref = np.load(fixture_dir / f"{FIXTURE}.npz")["trunc/z1000"]
    np.testing.assert_array_equal(w_mean_inputs(1000, 572, seed=4001), ref)


def test_seeded_inputs_do_not_depend_on_the_batch():
    shapes = [(1, 1), (4, 1), (4, 5)]
    z, noise = draw_inputs(3, 8, shapes, seeds=[7, 8, 9])
    z1, noise1 = draw_inputs(1, 8, shapes, seeds=[8])
    np.testing.assert_array_equal(z[1:2], z1)
    for a, b in zip(noise, noise1):
        np.testing.assert_array_equal(a[1:2], b)
    assert not np.array_equal(z[0], z[1])
