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


def read_labels(folder: str | os.PathLike) -> list[ClipInfo]:
    """Clips listed in ``folder/labels.csv``, in file order; every listed file must exist."""
    folder = Path(folder)
    csv_path = folder / "labels.csv"
    if not csv_path.is_file():
        raise LabelsError(csv_path, None, "no labels.csv in the source folder")
    base = folder.resolve().parent.parent
    clips = []
    with open(csv_path, encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
        if missing:
            raise LabelsError(csv_path, "line 1", f"missing columns {missing}")
        for row in reader:
            where = f"line {reader.line_num}"
            try:
                fps = float(row["fps"])
                frames = int(row["frames"])
                subject = int(row["subject"])
            except (TypeError, ValueError):
                raise LabelsError(
                    csv_path, where, "fps, frames and subject must be numbers"
                ) from None
            if not fps > 0 or frames < 0:
                raise LabelsError(csv_path, where, f"bad fps {fps} or frames {frames}")
            action = (row["action"] or "").strip()
            if not action:
                raise LabelsError(csv_path, where, "empty action")
            path = base / row["file"]
            if not path.is_file():
                raise LabelsError(csv_path, where, f"{row['file']} does not exist under {base}")
            clips.append(
                ClipInfo(
                    clip=clip_id(row["file"]),
                    path=path,
                    subject=subject,
                    action=action,
                    fps=fps,
                    frames=frames,
                    description=row.get("description") or "",
                )
            )
    return clips


def read_sources(folders) -> list[ClipInfo]:
    """Clips of several source folders; clip ids must be unique across them."""
    clips, seen = [], {}
    for folder in folders:
        for c in read_labels(folder):
            if c.clip in seen:
                raise LabelsError(
                    Path(folder) / "labels.csv", None, f"clip {c.clip} also in {seen[c.clip]}"
                )
            seen[c.clip] = folder
            clips.append(c)
    return clips
