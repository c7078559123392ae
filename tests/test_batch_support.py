"""The comparison the batch tests use for two renders of one plan (``batch_support``): exact
bytes for labels, one 8-bit level of slack in a few pixels of rendered images."""

import hashlib
import json

import numpy as np
import pytest
from batch_support import assert_same_files, decoded

from kinetic_gan_addon.batch.core import png

pytest.importorskip("av")


def _files(image: np.ndarray, label: bytes = b"label") -> dict[str, bytes]:
    data = png.encode(image)
    row = {"clip": "A", "files": [{"path": "clips/A/preview.png", "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)},
                                  {"path": "clips/A/labels.json", "sha256": "x", "bytes": 5}]}  # fmt: skip
    return {
        "clips/A/preview.png": data,
        "clips/A/labels.json": label,
        "manifest.jsonl": (json.dumps(row) + "\n").encode(),
    }


def test_decoded_png_is_the_image():
    img = np.random.default_rng(0).integers(0, 256, (12, 20, 3), dtype=np.uint8)
    assert np.array_equal(decoded(png.encode(img))[0], img)


def test_pixels_may_differ_by_one_level_in_a_few_values_and_nothing_else_may():
    img = np.random.default_rng(1).integers(1, 255, (40, 40, 3), dtype=np.uint8)
    want = _files(img)
    assert_same_files(want, want)
    near = img.copy()
    near[3, 4:9, 0] += 1  # 5 of 4,800 values, one level
    assert_same_files(_files(near), want)
    far = img.copy()
    far[3, 4, 0] += 2  # two levels
    with pytest.raises(AssertionError):
        assert_same_files(_files(far), want)
    many = np.clip(img.astype(int) + 1, 0, 255).astype(np.uint8)  # every value
    with pytest.raises(AssertionError):
        assert_same_files(_files(many), want)
    with pytest.raises(AssertionError, match="labels.json"):
        assert_same_files(_files(img, b"LABEL"), want)
    other = _files(near)
    other["manifest.jsonl"] = other["manifest.jsonl"].replace(b'"clip": "A"', b'"clip": "B"')
    with pytest.raises(AssertionError):
        assert_same_files(other, want)
    with pytest.raises(AssertionError):
        assert_same_files({**want, "extra.npy": b""}, want)
