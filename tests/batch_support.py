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


def assert_same_files(got: dict[str, bytes], want: dict[str, bytes]) -> None:
    """Two :func:`tree` s of renders of one plan hold the same files, byte for byte: labels,
    joints, text, pickles. Rendered pixels too, except that in rare runs Blender's movie path
    changes a video's frames by one 8-bit level in a few pixels (docs/BATCH.md, "What is
    byte-identical"): where such a file's bytes differ, its decoded frames must agree within one
    level in at most 2 % of the values, and the manifest must agree but for that file's
    checksum and size."""
    assert sorted(got) == sorted(want)
    loose = []
    for name, data in got.items():
        if data == want[name] or name == MANIFEST:
            continue
        assert name.endswith(PIXELS), f"{name} differs"
        a, b = decoded(data).astype(np.int16), decoded(want[name]).astype(np.int16)
        assert a.shape == b.shape, name
        diff = np.abs(a - b)
        assert diff.max() <= 1 and (diff > 0).mean() <= 0.02, (name, diff.max(), (diff > 0).mean())
        loose.append(name)
    if MANIFEST in got and got[MANIFEST] != want[MANIFEST]:

        def rows(data):
            out = []
            for line in data.decode("utf-8").splitlines():
                row = json.loads(line)
                for f in row.get("files", []):
                    if f["path"] in loose:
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
