"""``manifest.jsonl``: one JSON row per finished clip, the data set's record of what is done.

Only the driver writes it. A row is appended (one ``write`` under an exclusive ``flock``, then
fsync) after every file of its clip is in place, so a clip is done exactly when its row is there
and its files match the row. A line torn by a kill is ignored when reading. When the whole plan
is done, :func:`finalize` rewrites the file (temporary name + rename) in plan order, one row per
clip, so the finished manifest does not depend on shards, resumes or worker order.
"""

import fcntl
import json
import os
from pathlib import Path

from . import files
from .mp4 import MP4Error, video_info

NAME = "manifest.jsonl"


def path_of(out_dir: Path) -> Path:
    return Path(out_dir) / NAME


def read(out_dir: Path) -> dict[str, dict]:
    """Rows by clip name (the last row of a name wins); torn or unparsable lines are skipped."""
    p = path_of(out_dir)
    rows: dict[str, dict] = {}
    if not p.is_file():
        return rows
    for line in p.read_text(encoding="utf-8").split("\n"):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and isinstance(row.get("clip"), str):
            rows[row["clip"]] = row
    return rows


def row_bytes(row: dict) -> bytes:
    text = json.dumps(row, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return (text + "\n").encode("utf-8")


class _Lock:
    """An exclusive ``flock`` on the output folder itself (the manifest is replaced on finalize,
    so it cannot carry the lock)."""

    def __init__(self, out_dir: Path):
        self.fd = os.open(out_dir, os.O_RDONLY)

    def __enter__(self):
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        os.close(self.fd)


def append(out_dir: Path, row: dict) -> None:
    p = path_of(out_dir)
    data = row_bytes(row)
    with _Lock(out_dir):
        # A writer killed mid-line leaves no newline at the end: start on a fresh line.
        if p.is_file() and p.stat().st_size:
            with open(p, "rb") as fh:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    data = b"\n" + data
        fd = os.open(p, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)


def finalize(out_dir: Path, names_in_order: list[str]) -> bool:
    """Rewrite the manifest in plan order if every clip of the plan has a row; returns whether."""
    with _Lock(out_dir):
        rows = read(out_dir)
        if any(n not in rows for n in names_in_order):
            return False
        data = b"".join(row_bytes(rows[n]) for n in names_in_order)
        files.write_bytes(path_of(out_dir), data)
        return True


def file_entry(out_dir: Path, path: Path) -> dict:
    """``{path (relative to out_dir), bytes, sha256}``, plus ``frames`` and ``size`` for MP4."""
    entry = {"path": path.relative_to(out_dir).as_posix(), "bytes": path.stat().st_size}
    entry["sha256"] = files.sha256(path)
    if path.suffix == ".mp4":
        info = video_info(path)
        entry["frames"], entry["size"] = info.frames, [info.width, info.height]
    return entry


def _entry_is_well_formed(entry) -> bool:
    """``{path: relative str inside the folder, bytes: int, sha256: str, [frames: int]}``."""
    if not isinstance(entry, dict):
        return False
    path, size, digest = entry.get("path"), entry.get("bytes"), entry.get("sha256")
    if not (isinstance(path, str) and path and isinstance(digest, str)):
        return False
    if type(size) is not int or size < 0:
        return False
    parts = Path(path).parts
    if Path(path).is_absolute() or ".." in parts or "\0" in path:
        return False
    return not (path.endswith(".mp4") and type(entry.get("frames")) is not int)


def row_is_valid(out_dir: Path, row: dict) -> bool:
    """Every file of the row exists with its size and checksum (and, for MP4, its frame count).
    A row of the wrong shape (a value of the wrong type, a path outside the folder) is not
    valid: its clip is rendered again."""
    entries = row.get("files") if isinstance(row, dict) else None
    if not isinstance(entries, list) or not all(_entry_is_well_formed(e) for e in entries):
        return False
    for entry in entries:
        p = Path(out_dir) / entry["path"]
        try:
            if p.stat().st_size != entry["bytes"]:
                return False
        except OSError:
            return False
        if files.sha256(p) != entry["sha256"]:
            return False
        if p.suffix == ".mp4":
            try:
                info = video_info(p)
            except MP4Error:
                return False
            if info.frames != entry["frames"]:
                return False
    return bool(entries)
