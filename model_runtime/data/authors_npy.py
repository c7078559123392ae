"""The Kinetic-GAN / ST-GCN authors' preprocessed arrays: ``data.npy`` and ``label.pkl``.

``data.npy`` is ``(N, C, T, V, M)`` (samples, coordinates, frames, joints, bodies); for NTU RGB+D
``C = 3`` camera-space metres, ``V = 25``, ``M = 2``. ``label.pkl`` is a pickled pair
``(sample_names: list[str], labels: list[int])``.

The pickle is read with :class:`RestrictedUnpickler`, which builds only plain ``list``, ``tuple``,
``dict``, ``str``, ``int``, ``float``, ``bool`` and ``None``: any class or function reference
(the way pickles run code) raises :class:`AuthorsFormatError` before anything is constructed.
"""

from __future__ import annotations

import io
import os
import pickle
from collections.abc import Sequence

import numpy as np

from ..atomic import atomic_write
from .errors import AuthorsFormatError

MAX_LABEL_BYTES = 64 * 1024 * 1024


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickles plain containers and scalars only; refuses every global."""

    def find_class(self, module, name):  # noqa: D401 - pickle API
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def restricted_loads(blob: bytes, path: str = "<bytes>"):
    """``pickle.loads`` limited to plain data; any failure is :class:`AuthorsFormatError`."""
    try:
        return RestrictedUnpickler(io.BytesIO(blob)).load()
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, IndexError, KeyError,
            AttributeError, MemoryError, OverflowError, RecursionError, UnicodeDecodeError) as e:  # fmt: skip
        raise AuthorsFormatError(path, None, f"not an allowed label pickle: {e}") from None


def load_labels(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """``(sample_names, labels (N,) int64)`` from the authors' ``label.pkl``."""
    path = os.fspath(path)
    if os.path.getsize(path) > MAX_LABEL_BYTES:
        raise AuthorsFormatError(path, None, "label file is implausibly large")
    with open(path, "rb") as f:
        obj = restricted_loads(f.read(), path)
    if not (isinstance(obj, (tuple, list)) and len(obj) == 2):
        raise AuthorsFormatError(path, None, "expected a pair (sample_names, labels)")
    names, labels = obj
    if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
        raise AuthorsFormatError(path, "item 0", "sample names must be a list of str")
    if not isinstance(labels, (list, tuple)) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in labels
    ):
        raise AuthorsFormatError(path, "item 1", "labels must be a list of int")
    if len(names) != len(labels):
        raise AuthorsFormatError(path, None, f"{len(names)} names but {len(labels)} labels")
    if any(v < 0 for v in labels):
        raise AuthorsFormatError(path, "item 1", "labels must be >= 0")
    return list(names), np.asarray(labels, dtype=np.int64)


def load_data(path: str | os.PathLike, mmap: bool = True) -> np.ndarray:
    """The ``(N, C, T, V, M)`` float array (memory-mapped by default; never unpickles)."""
    path = os.fspath(path)
    try:
        data = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise AuthorsFormatError(path, None, f"not a plain .npy array: {e}") from None
    if data.ndim != 5:
        raise AuthorsFormatError(path, None, f"expected (N, C, T, V, M), got shape {data.shape}")
    if data.dtype.kind != "f":
        raise AuthorsFormatError(path, None, f"expected floats, got {data.dtype}")
    return data


def load_authors(
    data_path: str | os.PathLike, label_path: str | os.PathLike, mmap: bool = True
) -> tuple[np.ndarray, list[str], np.ndarray]:
    """``(data (N, C, T, V, M), sample_names, labels (N,))``; sizes must agree."""
    data = load_data(data_path, mmap=mmap)
    names, labels = load_labels(label_path)
    if len(labels) != data.shape[0]:
        raise AuthorsFormatError(
            label_path, None, f"{len(labels)} labels for {data.shape[0]} samples in {data_path}"
        )
    return data, names, labels


def save_authors(
    data_path: str | os.PathLike,
    label_path: str | os.PathLike,
    data: np.ndarray,
    names: Sequence[str],
    labels: Sequence[int],
) -> None:
    """Write the authors' pair of files (each atomically) from plain arrays and lists."""
    data = np.asarray(data)
    if data.ndim != 5 or data.shape[0] != len(names) or len(names) != len(labels):
        raise ValueError(f"data {data.shape}, {len(names)} names, {len(labels)} labels disagree")
    blob = pickle.dumps(([str(n) for n in names], [int(v) for v in labels]), protocol=4)
    atomic_write(data_path, lambda f: np.save(f, np.ascontiguousarray(data), allow_pickle=False))
    atomic_write(label_path, lambda f: f.write(blob))


def to_joints(data: np.ndarray, body: int = 0) -> np.ndarray:
    """``(N, C, T, V, M)`` -> ``(N, T, V, C)`` joints of one body (still camera space)."""
    return np.ascontiguousarray(np.asarray(data)[..., body].transpose(0, 2, 3, 1))
