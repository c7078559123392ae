"""Atomic file writing: every file goes to a temporary name in its folder, then is renamed.

Temporary names are ``.<name>.<pid>.partial`` (files) and ``.<name>.<pid>.partial/`` (folders),
so a run can tell its own from those a killed run left behind (:func:`remove_stale`).
"""

import hashlib
import io
import json
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...deps import model_runtime

PARTIAL = model_runtime.PARTIAL
temp_path = model_runtime.temp_path  # the one temporary-name scheme (model_runtime.atomic)


_TEMP_NAME = re.compile(r"^\.(?P<name>.+)\.(?P<pid>[0-9]{1,10})\.partial$")


def temp_target(name: str) -> tuple[str, int] | None:
    """``(final name, pid)`` if ``name`` is a temporary name of :func:`temp_path`, else None."""
    m = _TEMP_NAME.match(name)
    return (m["name"], int(m["pid"])) if m else None


def _alive(pid: int) -> bool:
    """Whether process ``pid`` (not this one) is still running."""
    if pid == os.getpid() or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: Path, owns: Callable[[str], bool]) -> list[Path]:
    """Delete the temporary files and folders directly in ``folder`` (not below it) whose final
    name ``owns`` accepts and whose writing process has died. Nothing else is looked at: a
    temporary-looking name that this renderer would not have made stays."""
    removed = []
    if not folder.is_dir() or folder.is_symlink():
        return removed
    for p in sorted(folder.iterdir()):
        target = temp_target(p.name)
        if target is None or not owns(target[0]) or _alive(target[1]):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()
        removed.append(p)
    return removed


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes(path: Path, data: bytes, sync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename).

    :param sync: fsync before the rename; False for files in a staging folder, which
        :func:`move_into_place` syncs once when it moves them to their final place.
    """
    return model_runtime.atomic_write(path, lambda fh: fh.write(data), sync=sync)


def move_into_place(src: Path, dst: Path) -> Path:
    """Rename a finished temporary file onto its final name (fsynced first)."""
    with open(src, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(src, dst)
    return dst


def json_bytes(obj) -> bytes:
    """Canonical JSON: sorted keys, two-space indent, trailing newline; a NaN or infinity is
    a ValueError (standard JSON has neither)."""
    text = json.dumps(obj, indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False)
    return (text + "\n").encode("utf-8")


def write_json(path: Path, obj, sync: bool = True) -> Path:
    return write_bytes(path, json_bytes(obj), sync)


def write_npy(path: Path, array: np.ndarray, sync: bool = True) -> Path:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(array), allow_pickle=False)
    return write_bytes(path, buf.getvalue(), sync)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
