"""The one conversion between a data set's normalised space and metres.

Data sets and joint-output models store ``norm_min`` / ``norm_max``: a scalar (one range for
every axis) or one value per coordinate channel. A normalised value ``x`` in ``[-1, 1]`` is
``(x + 1) / 2 * (max - min) + min`` metres.
"""

from __future__ import annotations

import numpy as np


def _range(norm_min, norm_max, dtype) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(norm_min if norm_min is not None else -1.0, dtype).reshape(-1, 1, 1)
    hi = np.asarray(norm_max if norm_max is not None else 1.0, dtype).reshape(-1, 1, 1)
    return lo, hi


def to_metres(x: np.ndarray, norm_min, norm_max, dtype=np.float64) -> np.ndarray:
    """Normalised ``(..., C, T, V)`` -> ``(..., T, V, C)`` metres, computed in ``dtype``.

    ``norm_min`` / ``norm_max``: scalars or ``(C,)``; ``None`` means the range [-1, 1]."""
    lo, hi = _range(norm_min, norm_max, dtype)
    m = (np.asarray(x, dtype) + 1.0) * 0.5 * (hi - lo) + lo
    return np.ascontiguousarray(np.moveaxis(m, -3, -1))


def to_normalised(joints: np.ndarray, norm_min, norm_max, dtype=np.float32) -> np.ndarray:
    """``(..., T, V, C)`` metres -> ``(..., C, T, V)`` normalised (the inverse of :func:`to_metres`,
    computed in float64, returned as ``dtype``)."""
    lo, hi = _range(norm_min, norm_max, np.float64)
    x = np.moveaxis(np.asarray(joints, np.float64), -1, -3)
    return np.ascontiguousarray(((x - lo) / (hi - lo) * 2.0 - 1.0).astype(dtype))
