"""What the batch-rendering tests share: the small spec and a tiny random-weight generator.

The spec is the minimal one the batch renderer must accept as written (2 classes × 1 clip ×
2 cameras × 8 frames at 64×48, Workbench); ``spec_text`` adds a ``[model]`` table in front.
"""

import io
import json
import time
from pathlib import Path

import numpy as np
from model_support import random_generator

CLASSES = ["walk", "jump", "run"]
MINIMAL = """\
[motion]
classes = ["walk", "jump"]
clips_per_class = 1
frames = 8
seed = 7

[render]
engine = "BLENDER_WORKBENCH"
resolution = [64, 48]

[[cameras]]
azimuth = 0

[[cameras]]
azimuth = 45
"""


def spec_text(model: Path, backend: str | None = None) -> str:
    """The minimal spec rendered with ``model`` (and a fixed inference backend, if given). Its
    clips are named by class index (``[dataset] action_ids = "class"``: walk A001, jump A002),
    the names the end-to-end tests look for."""
    lines = ["[model]", f'path = "{model}"']
    if backend:
        lines.append(f'backend = "{backend}"')
    return "\n".join(lines) + "\n\n" + MINIMAL + '\n[dataset]\naction_ids = "class"\n'


def random_model(path: Path) -> Path:
    """A small generator with random weights whose classes include walk and jump."""
    return random_generator(
        path, CLASSES, (16, 16, 8, 8, 8), [-0.6, -0.6, 0.0], [0.6, 0.6, 1.7], unit_norms=True
    )


def tree(out: Path) -> dict[str, bytes]:
    """Every file under ``out`` by relative path, with its bytes."""
    return {
        p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()
    }


MANIFEST = "manifest.jsonl"
PIXELS = (".mp4", ".png")  # rendered pixels: videos, PNG frames, previews, the contact sheet


def decoded(data: bytes) -> np.ndarray:
    """The frames ``(N, H, W, 3)`` uint8 of an MP4 or PNG file's bytes (PyAV's FFmpeg)."""
    import av

    with av.open(io.BytesIO(data)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


def _encoder_settings(data: bytes) -> str:
    """The options text x264 writes into an H.264 stream (``threads=…`` among them), if any."""
    start = data.find(b"x264 - core")
    return data[start : data.find(b"\x00", start)].decode("ascii", "replace") if start >= 0 else ""


#: How far two renders of one plan may differ in a video's (or image's) pixels where their bytes
#: differ (docs/BATCH.md, "What is byte-identical"): in rare runs the encoder's input moves by
#: a level in a few values, and x264 then decides some blocks otherwise, which moves decoded
#: pixels by up to about 30 levels (``test_batch_support`` makes such videos). Every frame must
#: stay above this PSNR against the other render; one frame late on the test spec scores
#: 20-38.5 dB, one pixel to the side or the other camera less.
MIN_FRAME_PSNR_DB = 35.0


def frame_psnr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """PSNR in dB of each frame of ``a`` against ``b`` (``(N, H, W, 3)`` uint8); inf where equal."""
    mse = ((a.astype(np.float64) - b.astype(np.float64)) ** 2).reshape(len(a), -1).mean(1)
    with np.errstate(divide="ignore"):
        return 10 * np.log10(255.0**2 / mse)


def _pixels_agree(got: bytes, want: bytes) -> tuple[bool, str]:
    """Whether two encodings of one render's frames agree as :data:`MIN_FRAME_PSNR_DB` allows,
    and where they differ: per frame, PSNR, largest difference and share of values changed; for
    videos, each stream's encoder threads."""
    a, b = decoded(got).astype(np.int16), decoded(want).astype(np.int16)
    if a.shape != b.shape:
        return False, f"frames {a.shape} against {b.shape}"
    diff = np.abs(a - b).reshape(len(a), -1)
    psnr, share = frame_psnr(a, b), (diff > 0).mean(1)
    ok = bool(psnr.min() >= MIN_FRAME_PSNR_DB)
    frames = ", ".join(f"{p:.1f} dB/{m}/{s:.3f}" for p, m, s in zip(psnr, diff.max(1), share))
    threads = [
        next((o for o in _encoder_settings(d).split() if o.startswith("threads=")), "-")
        for d in (got, want)
    ]
    return ok, f"per frame (PSNR/max/share) {frames}; encoder {threads[0]} against {threads[1]}"


def assert_same_files(got: dict[str, bytes], want: dict[str, bytes]) -> None:
    """Two :func:`tree` s of renders of one plan hold the same files, byte for byte: labels,
    joints, text, pickles, and in nearly every run the rendered pixels too. Where a video, PNG
    frame, preview or contact sheet differs, its decoded frames must agree within
    :data:`MIN_FRAME_PSNR_DB`, and the manifest must agree but for
    those files' checksums and sizes. Every other file is compared first, so that a failure
    says whether the motion or labels changed too."""
    assert sorted(got) == sorted(want)
    differ = [n for n in got if got[n] != want[n] and n != MANIFEST]
    assert all(n.endswith(PIXELS) for n in differ), f"not pixels, yet differ: {differ}"
    for name in differ:
        ok, where = _pixels_agree(got[name], want[name])
        assert ok, f"{name}: {where}"
    if MANIFEST in got and got[MANIFEST] != want[MANIFEST]:

        def rows(data):
            out = []
            for line in data.decode("utf-8").splitlines():
                row = json.loads(line)
                for f in row.get("files", []):
                    if f["path"] in differ:
                        f.pop("sha256"), f.pop("bytes")
                out.append(row)
            return out

        assert rows(got[MANIFEST]) == rows(want[MANIFEST])


def wait_rows(out: Path, n: int, proc, timeout=120.0):
    """Wait until ``out/manifest.jsonl`` has ``n`` rows while ``proc`` still runs."""
    start = time.monotonic()
    m = out / "manifest.jsonl"
    while time.monotonic() - start < timeout:
        if m.is_file() and m.read_text().count("\n") >= n:
            return
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        time.sleep(0.005)
    raise AssertionError("no manifest row in time")
