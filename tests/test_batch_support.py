"""The comparison the batch tests use for two renders of one plan (``batch_support``): exact
bytes for labels; for rendered pixels, the slack that H.264 needs when its input moved by less
than a level, and no more than that."""

import hashlib
import io
import json

import numpy as np
import pytest
from batch_support import assert_same_files, decoded, frame_psnr

from kinetic_gan_addon.batch.core import png

av = pytest.importorskip("av")

VIDEO = "clips/A/S001C001P001R001A001.mp4"


def _files(data: bytes, name: str = "clips/A/preview.png", label: bytes = b"label") -> dict:
    row = {"clip": "A", "files": [{"path": name, "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)},
                                  {"path": "clips/A/labels.json", "sha256": "x", "bytes": 5}]}  # fmt: skip
    return {name: data, "clips/A/labels.json": label, "manifest.jsonl": (json.dumps(row) + "\n").encode()}  # fmt: skip


def _scene(frames: int = 8) -> np.ndarray:
    """``(frames, 48, 64, 3)`` uint8: a figure (an anti-aliased disc and bar) moving over a
    shaded floor, about what the test spec renders."""
    y, x = np.mgrid[0:48, 0:64].astype(np.float64)
    out = []
    for t in range(frames):
        img = np.stack([60 + 0.8 * y, 70 + 0.5 * y + 0.2 * x, 90 + 0.3 * x], -1)
        cx, cy = 24 + 1.5 * t, 18 + 0.5 * np.sin(t)
        disc = np.clip(6.5 - np.hypot(x - cx, y - cy), 0, 1)
        bar = np.clip(2.5 - np.abs(x - cx - 0.3 * (y - cy)), 0, 1) * (y > cy) * (y < cy + 20)
        cover = np.maximum(disc, bar)[..., None]
        out.append(img * (1 - cover) + np.array([200.0, 170, 150]) * cover)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _h264(frames: np.ndarray) -> bytes:
    """The frames as the renderer's MP4: H.264 at CRF 20, no B-frames, 12-frame GOP, one thread."""
    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as out:
        opts = {"crf": "20", "bf": "0", "g": "12", "threads": "1"}
        stream = out.add_stream("libx264", rate=30, options=opts)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for f in frames:
            out.mux(stream.encode(av.VideoFrame.from_ndarray(f, format="rgb24")))
        out.mux(stream.encode())
    return buf.getvalue()


def test_decoded_png_is_the_image():
    img = np.random.default_rng(0).integers(0, 256, (12, 20, 3), dtype=np.uint8)
    assert np.array_equal(decoded(png.encode(img))[0], img)


def test_frame_psnr():
    a = np.zeros((2, 4, 4, 3), np.uint8)
    b = a.copy()
    b[1] = 1  # every value one level off: MSE 1
    assert frame_psnr(a, b)[0] == np.inf
    assert frame_psnr(a, b)[1] == pytest.approx(20 * np.log10(255))


@pytest.mark.skipif("libx264" not in av.codecs_available, reason="PyAV without libx264")
def test_encoder_slack_is_allowed_and_other_frames_are_not():
    """Where the encoder's input moved by one level in a few values, x264 sometimes encodes
    blocks otherwise (the decoded video then differs by many levels in some pixels); those
    videos pass. Every frame one frame late, or the picture one pixel to the side, do not."""
    frames = _scene()
    want = _files(_h264(frames), VIDEO)
    assert_same_files(want, want)
    rng = np.random.default_rng(0)
    amplified = 0
    for _ in range(12):
        near = frames.astype(np.int16)
        idx = rng.integers(0, near.size, 20)
        near.flat[idx] = np.clip(near.flat[idx] + rng.choice([-1, 1], idx.size), 0, 255)
        data = _h264(near.astype(np.uint8))
        if data == want[VIDEO]:
            continue
        diff = np.abs(decoded(data).astype(int) - decoded(want[VIDEO]).astype(int))
        amplified += diff.max() > 1
        assert_same_files(_files(data, VIDEO), want)
    assert amplified, "no input change reached the decoded pixels: the case is not exercised"
    late = np.concatenate([frames[:1], frames[:-1]])  # every frame one frame late
    shifted = np.roll(frames, 1, axis=2)  # one pixel to the right
    for bad in (late, shifted):
        with pytest.raises(AssertionError, match="PSNR"):
            assert_same_files(_files(_h264(bad), VIDEO), want)


def test_images_and_labels():
    img = np.random.default_rng(1).integers(1, 255, (40, 40, 3), dtype=np.uint8)
    want = _files(png.encode(img))
    near = img.copy()
    near[3, 4:9, 0] += 3  # 5 of 4,800 values, three levels
    assert_same_files(_files(png.encode(near)), want)
    noisy = np.clip(img.astype(int) + np.random.default_rng(2).integers(-12, 13, img.shape), 0, 255)
    with pytest.raises(AssertionError, match="PSNR"):
        assert_same_files(_files(png.encode(noisy.astype(np.uint8))), want)
    with pytest.raises(AssertionError, match="labels.json"):
        assert_same_files(_files(png.encode(img), label=b"LABEL"), want)
    other = _files(png.encode(near))
    other["manifest.jsonl"] = other["manifest.jsonl"].replace(b'"clip": "A"', b'"clip": "B"')
    with pytest.raises(AssertionError):
        assert_same_files(other, want)
    with pytest.raises(AssertionError):
        assert_same_files({**want, "extra.npy": b""}, want)
