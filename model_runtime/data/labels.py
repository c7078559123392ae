"""``labels.csv`` of a clip folder: ``file,subject,action,description,fps,frames``.

``file`` is relative to the folder two levels above the one holding ``labels.csv`` (for
``shared/data/cmu_daz_bvh/labels.csv`` that is ``shared/``); ``frames`` is the BVH ``Frames:``
count, the converter's T-pose included; ``fps`` is the true capture rate (it overrides the BVH
header, which is wrong for the salsa takes).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

from .errors import LabelsError

REQUIRED = ("file", "subject", "action", "fps", "frames")
# Capture rates a clip may declare (frames per second): motion capture runs at 30-480 Hz; a
# larger rate would make the resampling filter absurdly long.
MIN_FPS, MAX_FPS = 1.0, 1000.0


@dataclass(frozen=True)
class ClipInfo:
    """One labelled clip. ``clip`` is the file name without ``.bvh``/``.xz`` (e.g. ``"60_01"``)."""

    clip: str
    path: Path
    subject: int
    action: str
    fps: float
    frames: int
    description: str = ""

    @property
    def trial(self) -> str:
        """The take number after the subject (``"01"`` for ``60_01``), or the whole id."""
        head, sep, tail = self.clip.partition("_")
        return tail if sep else self.clip


def clip_id(file: str) -> str:
    name = os.path.basename(file)
    for ext in (".xz", ".bvh"):
        if name.lower().endswith(ext):
            name = name[: -len(ext)]
    return name


def _row_clip(row: dict, base: Path, csv_path: Path, where: str) -> ClipInfo:
    try:
        fps = float(row["fps"])
        frames = int(row["frames"])
        subject = int(row["subject"])
    except (TypeError, ValueError):
        raise LabelsError(csv_path, where, "fps, frames and subject must be numbers") from None
    if not MIN_FPS <= fps <= MAX_FPS:  # also NaN
        raise LabelsError(
            csv_path, where, f"fps {row['fps']!r} is not from {MIN_FPS:g} to {MAX_FPS:g}"
        )
    if frames < 0:
        raise LabelsError(csv_path, where, f"bad frames {frames}")
    action = (row["action"] or "").strip()
    if not action:
        raise LabelsError(csv_path, where, "empty action")
    file = row["file"] or ""
    if not file.strip():
        raise LabelsError(csv_path, where, "empty file")
    path = base / file
    if not path.is_file():
        raise LabelsError(csv_path, where, f"{file} does not exist under {base}")
    description = row.get("description") or ""
    return ClipInfo(clip_id(file), path, subject, action, fps, frames, description)


def read_labels(folder: str | os.PathLike, skipped: list | None = None) -> list[ClipInfo]:
    """Clips listed in ``folder/labels.csv``, in file order; every listed file must exist.

    :param skipped: when given, a bad row (a missing file, a number that is not one) is left out
        and its :class:`LabelsError` appended here instead of raised; a file that cannot be read
        as a table (no ``labels.csv``, missing columns, not UTF-8) is still an error.
    """
    folder = Path(folder)
    csv_path = folder / "labels.csv"
    if not csv_path.is_file():
        raise LabelsError(csv_path, None, "no labels.csv in the source folder")
    base = folder.resolve().parent.parent
    clips = []
    try:
        with open(csv_path, encoding="utf-8-sig", newline="") as f:  # a BOM is skipped
            reader = csv.DictReader(f)
            missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
            if missing:
                raise LabelsError(csv_path, "line 1", f"missing columns {missing}")
            for row in reader:
                try:
                    clips.append(_row_clip(row, base, csv_path, f"line {reader.line_num}"))
                except LabelsError as e:
                    if skipped is None:
                        raise
                    skipped.append(e)
    except UnicodeDecodeError as e:
        raise LabelsError(csv_path, None, f"not a UTF-8 text file: {e}") from None
    except csv.Error as e:
        raise LabelsError(csv_path, f"line {reader.line_num}", f"not a CSV table: {e}") from None
    return clips


def read_sources(folders, skipped: list | None = None) -> list[ClipInfo]:
    """Clips of several source folders; clip ids must be unique across them (``skipped`` as in
    :func:`read_labels`)."""
    clips, seen = [], {}
    for folder in folders:
        for c in read_labels(folder, skipped):
            if c.clip in seen:
                raise LabelsError(
                    Path(folder) / "labels.csv", None, f"clip {c.clip} also in {seen[c.clip]}"
                )
            seen[c.clip] = folder
            clips.append(c)
    return clips
