"""Byte-reproducible ``.npz`` writing and the stable data set keys.

``np.savez`` stamps the current time into the zip entries; this writer uses a fixed timestamp,
stores the arrays uncompressed in the order given, and writes to a temporary file in the target
folder that is renamed into place (no partial file on error). Strings must be fixed-width
unicode arrays so the file loads with ``allow_pickle=False``.
"""

from __future__ import annotations

import os
import zipfile

import numpy as np

from ..atomic import atomic_write

FIXED_DATE = (1980, 1, 1, 0, 0, 0)


def save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as an ``.npz`` that is identical byte for byte for identical inputs."""
    for k, v in arrays.items():
        if np.asarray(v).dtype.hasobject:
            raise TypeError(f"{k}: object arrays are not allowed (use fixed-width strings)")

    def write(f):
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, value in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=FIXED_DATE)
                info.external_attr = 0o644 << 16
                with zf.open(info, "w", force_zip64=True) as entry:
                    np.lib.format.write_array(
                        entry, np.ascontiguousarray(value), allow_pickle=False
                    )

    atomic_write(path, write)
