"""``python -m model_runtime.data prepare|preview`` on a small folder of real clips."""

from __future__ import annotations

import csv
import hashlib
import lzma
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

from model_runtime.data.__main__ import main
from model_runtime.data.preview import COL_L, COL_R

PICK = ["02_01", "02_02", "07_01", "10_01", "10_02", "10_03", "60_01", "61_01", "60_02", "61_02"]
KEYS = {
    "x",
    "y",
    "class_names",
    "norm_min",
    "norm_max",
    "fps",
    "clip",
    "split",
    "start",
    "T",
    "stride",
}


@pytest.fixture(scope="module")
def source(shared_dir, tmp_path_factory):
    """A folder laid out like shared/data/cmu_daz_bvh holding a few of the real clips."""
    root = tmp_path_factory.mktemp("src")
    (root / "data" / "sub").mkdir(parents=True)
    for name in ("cmu_daz_bvh", "cmu_more"):
        os.symlink(shared_dir / "data" / name, root / "data" / name)
    rows = []
    for name in ("cmu_daz_bvh", "cmu_more"):
        with open(shared_dir / "data" / name / "labels.csv", newline="") as f:
            reader = csv.DictReader(f)
            fields = reader.fieldnames
            rows += [r for r in reader if os.path.basename(r["file"]).split(".")[0] in PICK]
    with open(root / "data" / "sub" / "labels.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    assert len(rows) == len(PICK)
    return root / "data" / "sub"


def _prepare(source, out, *extra):
    return main(
        [
            "prepare",
            "--source",
            str(source),
            "--out",
            str(out),
            "--min-clips",
            "1",
            "--no-progress",
            *extra,
        ]
    )


def _printed_counts(text: str) -> dict[str, tuple[int, int, int]]:
    rows = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[1].isdigit() and parts[2].isdigit():
            rows[parts[0]] = tuple(int(p) for p in parts[1:])
    return rows


def test_prepare_is_reproducible_and_prints_counts(source, tmp_path, capsys):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert _prepare(source, a) == 0
    printed = _printed_counts(capsys.readouterr().out)
    assert _prepare(source, b) == 0
    capsys.readouterr()
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    with np.load(a, allow_pickle=False) as f:
        d = {k: f[k] for k in f.files}
    assert KEYS <= set(d)
    assert d["x"].dtype == np.float32 and d["x"].shape[1:] == (3, 64, 25)
    assert d["fps"] == 30.0 and d["T"] == 64 and d["stride"] == 16
    assert set(d["class_names"]) == {"dance", "kick", "walk"} == set(printed)
    for k, name in enumerate(d["class_names"]):
        clips, n_train, n_test = printed[str(name)]
        assert n_train == ((d["y"] == k) & (d["split"] == "train")).sum()
        assert n_test == ((d["y"] == k) & (d["split"] == "test")).sum()
        assert clips == len(set(d["clip"][d["y"] == k]))
    side = dict(zip(d["clip"], d["split"]))
    assert side["60_01"] == side["61_01"] and side["60_02"] == side["61_02"]
    assert sorted(os.listdir(tmp_path)) == ["a.npz", "b.npz"]  # no temporary files left


def test_prepare_runs_as_a_module_with_options(source, tmp_path):
    out = tmp_path / "d.npz"
    cmd = [sys.executable, "-m", "model_runtime.data", "prepare", "--source", str(source), "--out", str(out),
           "--min-clips", "1", "--split", "none", "--T", "32", "--stride", "8", "--yaw", "--mirror"]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "clips" in res.stderr  # progress on a non-terminal: one line per tenth
    with np.load(out, allow_pickle=False) as d:
        assert set(d["split"]) == {"train"} and d["T"] == 32 and d["x"].shape[2] == 32
        assert d["mirrored"].sum() * 2 == len(d["y"]) and bool(d["yaw"]) and bool(d["mirror"])


def _bad_source(source, tmp_path, damage):
    root = tmp_path / "bad"
    (root / "data" / "sub").mkdir(parents=True)
    real = source.parent / "cmu_daz_bvh" / "bvh" / "02" / "02_01.bvh.xz"
    with lzma.open(real, "rt") as f:
        text = f.read()
    (root / "data" / "clip.bvh").write_text(damage(text))
    (root / "data" / "sub" / "labels.csv").write_text(
        "file,subject,action,description,fps,frames\ndata/clip.bvh,2,walk,walk,120,344\n"
    )
    return root / "data" / "sub"


@pytest.mark.parametrize(
    "damage, where",
    [
        (lambda t: t[: len(t) // 2].rsplit("\n", 1)[0] + "\n", "truncated"),
        (lambda t: t.replace("\n57.4159 ", "\nabc ", 1), "is not a number"),
    ],
)
def test_bad_clip_fails_cleanly_without_output(source, tmp_path, capsys, damage, where):
    bad = _bad_source(source, tmp_path, damage)
    out = tmp_path / "out" / "d.npz"
    out.parent.mkdir()
    assert _prepare(bad, out) == 2
    err = capsys.readouterr().err
    assert "clip.bvh, line " in err and where in err
    assert os.listdir(out.parent) == []


def test_missing_file_in_labels(tmp_path, capsys):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "b" / "labels.csv").write_text(
        "file,subject,action,fps,frames\nnope.bvh,1,walk,120,10\n"
    )
    assert _prepare(tmp_path / "a" / "b", tmp_path / "x.npz") == 2
    assert "labels.csv, line 2: nope.bvh does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def _decode_png(path):
    blob = path.read_bytes()
    assert blob[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    while pos < len(blob):
        (n,) = struct.unpack(">I", blob[pos : pos + 4])
        tag, data = blob[pos + 4 : pos + 8], blob[pos + 8 : pos + 8 + n]
        assert struct.unpack(">I", blob[pos + 8 + n : pos + 12 + n])[0] == zlib.crc32(tag + data)
        chunks[tag] = chunks.get(tag, b"") + data
        pos += 12 + n
    w, h, depth, kind = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    assert (depth, kind) == (8, 2)
    raw = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), np.uint8).reshape(h, 1 + 3 * w)
    assert not raw[:, 0].any()  # filter type 0 on every row
    return raw[:, 1:].reshape(h, w, 3)


def test_preview_contact_sheet(source, tmp_path, capsys):
    data = tmp_path / "d.npz"
    assert _prepare(source, data) == 0
    sheet = tmp_path / "sheet.png"
    assert (
        main(["preview", str(data), "--out", str(sheet), "--per-class", "2", "--frames", "6"]) == 0
    )
    img = _decode_png(sheet)
    with np.load(data, allow_pickle=False) as d:
        n_rows = sum(
            min(2, int(((d["y"] == k) & ~d["mirrored"]).sum()))
            for k in range(len(d["class_names"]))
        )
    assert img.shape[1] == 6 * 72 and img.shape[0] == n_rows * (112 + 14)
    for color in (COL_L, COL_R):
        assert (img == np.array(color, np.uint8)).all(axis=-1).sum() > 100
