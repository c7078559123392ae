"""The one atomic writer: temporary name beside the target, renamed into place, nothing left
behind on error, the mode of any new file."""

import os
import stat

import pytest

from model_runtime.atomic import atomic_write, temp_path


def test_writes_renames_and_gets_the_usual_mode(tmp_path):
    target = tmp_path / "sub" / "out.bin"
    assert temp_path(target).name == f".out.bin.{os.getpid()}.partial"
    seen = []
    atomic_write(target, lambda f: (seen.append(sorted(p.name for p in target.parent.iterdir())),
                                    f.write(b"abc")), sync=True)  # fmt: skip
    assert seen == [[temp_path(target).name]] and target.read_bytes() == b"abc"
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    atomic_write(target, lambda f: f.write("d\u00e9f\n"), mode="w")
    assert target.read_text(encoding="utf-8") == "d\u00e9f\n"
    assert [p.name for p in target.parent.iterdir()] == ["out.bin"]


def test_an_error_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "keep.txt"
    target.write_text("old")

    def fail(f):
        f.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, fail)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
