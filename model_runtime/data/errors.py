"""The one error family of the data package.

Every reader raises a subclass of :class:`DataFormatError` (itself a ``ValueError``) whose message
names the file and the line (BVH, CSV) or the frame and body (NTU ``.skeleton``).
"""

from __future__ import annotations

import os


class DataFormatError(ValueError):
    """Bad input data. ``path`` and ``where`` (e.g. ``"line 12"``) are kept as attributes."""

    def __init__(self, path: str | os.PathLike | None, where: str | None, message: str):
        self.path = None if path is None else os.fspath(path)
        self.where = where
        self.detail = message
        prefix = self.path or "<input>"
        if where:
            prefix = f"{prefix}, {where}"
        super().__init__(f"{prefix}: {message}")


class BvhError(DataFormatError):
    """A BVH file that cannot be read."""


class SkeletonFormatError(DataFormatError):
    """An NTU RGB+D ``.skeleton`` file (or the data handed to the writer) that is malformed."""


class LabelsError(DataFormatError):
    """A ``labels.csv`` that is malformed or names files that do not exist."""


class AuthorsFormatError(DataFormatError):
    """The authors' preprocessed ``.npy``/``.pkl`` pair is malformed or not allowed to unpickle."""
