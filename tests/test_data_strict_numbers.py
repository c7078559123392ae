"""Counts and ids in BVH and NTU files are ASCII integers: anything else is the reader's own
error (not a raw traceback), a BOM is skipped, and a fractional body id is never truncated."""

import os
import stat

import numpy as np
import pytest
from bvh_support import BVH

from model_runtime.data import ntu_skeleton as ns
from model_runtime.data.bvh import read_bvh
from model_runtime.data.errors import BvhError, SkeletonFormatError


@pytest.mark.parametrize(
    "old, new, words",
    [("CHANNELS 3", "CHANNELS ³", "bad channel count '³'"), ("Frames: 3", "Frames: ³", "bad frame count"),
     ("Frames: 3", "Frames: ٣", "bad frame count")],
)  # fmt: skip
def test_bvh_unicode_digits(tmp_path, old, new, words):
    p = tmp_path / "m.bvh"
    p.write_text(BVH.replace(old, new), encoding="utf-8")
    with pytest.raises(BvhError, match=words):
        read_bvh(p)


def test_bvh_with_a_bom(tmp_path):
    p = tmp_path / "m.bvh"
    p.write_bytes(b"\xef\xbb\xbf" + BVH.encode())
    assert read_bvh(p).motion.shape == (3, 9)


def _skeleton(tmp_path, body_id=7):
    p = tmp_path / "S001C001P001R001A001.skeleton"
    ns.write_skeleton(p, [[ns.body_from_xyz(np.full((25, 3), 0.5) + [0, 0, 2], body_id)]])
    return p


@pytest.mark.parametrize("bad", ["--5", "5-", "3.7", "-", "+-5"])
def test_ntu_bad_body_id(tmp_path, bad):
    p = _skeleton(tmp_path)
    lines = p.read_text().splitlines()
    lines[2] = " ".join([bad, *lines[2].split()[1:]])
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(SkeletonFormatError, match="bad body id"):
        ns.read_skeleton(p)


def test_ntu_writer_refuses_a_fractional_body_id(tmp_path):
    body = ns.body_from_xyz(np.full((25, 3), 0.5), 3)
    body.body_id = 3.7
    with pytest.raises(SkeletonFormatError, match="body id must be an integer"):
        ns.write_skeleton(tmp_path / "x.skeleton", [[body]])
    assert not (tmp_path / "x.skeleton").exists()
    body.body_id = 3.0
    ns.write_skeleton(tmp_path / "x.skeleton", [[body]])
    assert ns.read_skeleton(tmp_path / "x.skeleton")[0][0].body_id == 3


def test_outputs_get_the_usual_file_mode(tmp_path):
    from model_runtime.data.npzio import save_npz

    umask = os.umask(0o022)
    try:
        save_npz(tmp_path / "d.npz", {"x": np.zeros(3)})
        ns.write_skeleton(tmp_path / "s.skeleton", [[ns.body_from_xyz(np.zeros((25, 3)), 1)]])
    finally:
        os.umask(umask)
    for name in ("d.npz", "s.skeleton"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name
