"""Seeded draws of the generator inputs with numpy, shared by both backends.

With per-sample ``seeds`` every sample's z and noise depend on its own seed only, so a sample is
reproducible whatever batch it is generated in, and both backends see the same numbers.
"""

from __future__ import annotations

import numpy as np


def noise_shapes(blocks) -> list[tuple[int, int]]:
    """``(T_l, V_l)`` of the noise map of each block."""
    return [(b.t_out, b.num_joints) for b in blocks]


def draw_inputs(
    n: int,
    latent_dim: int,
    shapes: list[tuple[int, int]],
    seeds=None,
    rng: np.random.Generator | None = None,
    draw_z: bool = True,
) -> tuple[np.ndarray | None, list[np.ndarray]]:
    """Draw ``z (N, latent)`` and per-block noise ``[(N, 1, T_l, V_l), ...]`` as float32.

    :param seeds: ``N`` integers; sample ``i`` uses ``numpy.random.default_rng(seeds[i])``, drawing
        z first, then the noise of blocks 0..6.
    :param rng: used for the whole batch when ``seeds`` is None (a fresh one if None too).
    """
    if seeds is not None:
        seeds = [int(s) for s in np.asarray(seeds).reshape(-1)]
        if len(seeds) != n:
            raise ValueError(f"seeds: expected {n} seeds (one per sample), got {len(seeds)}")
        z = np.empty((n, latent_dim), np.float32) if draw_z else None
        noise = [np.empty((n, 1, t, v), np.float32) for t, v in shapes]
        for i, s in enumerate(seeds):
            r = np.random.default_rng(s)
            zi = r.standard_normal(latent_dim, dtype=np.float32)
            if z is not None:
                z[i] = zi
            for arr, (t, v) in zip(noise, shapes):
                arr[i, 0] = r.standard_normal((t, v), dtype=np.float32)
        return z, noise
    rng = rng if rng is not None else np.random.default_rng()
    z = rng.standard_normal((n, latent_dim), dtype=np.float32) if draw_z else None
    noise = [rng.standard_normal((n, 1, t, v), dtype=np.float32) for t, v in shapes]
    return z, noise


def w_mean_inputs(n: int, dim: int, seed: int | None = 0) -> np.ndarray:
    """The authors' truncation draw: ``n`` standard-normal rows of size D (float32).

    ``numpy.random.RandomState(seed).normal(0, 1, (n, D))`` equals the authors'
    ``np.random.seed(seed); np.random.normal(0, 1, (n, D))``. The whole row is Gaussian, the
    label-embedding slot included, and goes straight into the mapping MLP.
    """
    return np.random.RandomState(seed).normal(0.0, 1.0, (n, dim)).astype(np.float32)


def class_w_mean(mapping, n_classes: int, latent_dim: int, n: int = 1000, seed: int = 0):
    """Truncation centres per class ``(K, D)`` float32: for each class k the mean of
    ``mapping(z, k)`` over the same ``n`` standard-normal z (``RandomState(seed)``).

    The authors truncate towards one mean over Gaussian mapping inputs (``w_mean_inputs``), whose
    label slot is noise too: that centre belongs to no class, so a small psi blends classes.
    Centring on the class's own mean keeps the action while psi trades variety for typicality.
    ``mapping(z (n, latent), labels (n,)) -> (n, D)`` may return numpy or a CPU/GPU tensor.
    """
    z = w_mean_inputs(n, latent_dim, seed)  # the same draw, latent-sized rows
    rows = []
    for k in range(n_classes):
        w = mapping(z, np.full(n, k, dtype=np.int64))
        w = w.detach().cpu().numpy() if hasattr(w, "detach") else np.asarray(w)
        rows.append(w.astype(np.float64).mean(axis=0))
    return np.stack(rows).astype(np.float32)


def truncation_centre(w_mean: np.ndarray, labels, n_classes: int) -> np.ndarray:
    """The centre each sample is truncated towards: ``w_mean (1, D)`` (one centre, the authors'
    form) as is, or row ``labels[i]`` of per-class centres ``(K, D)``."""
    w_mean = np.asarray(w_mean, np.float32)
    if w_mean.shape[0] == 1:
        return w_mean
    if labels is None:
        raise ValueError("truncation towards per-class centres needs the labels")
    if w_mean.shape[0] != n_classes:
        raise ValueError(f"w_mean: expected 1 or {n_classes} rows, got {w_mean.shape[0]}")
    return w_mean[np.asarray(labels, np.int64)]


def as_w_mean(value, n_classes: int, dim: int, source: str = "w_mean") -> np.ndarray:
    """Check a truncation centre: ``dim`` floats (one centre) or ``(n_classes, dim)``."""
    w = np.asarray(value)
    if w.dtype.kind not in "fiu":
        raise ValueError(f"{source}: expected floats, found {w.dtype}")
    if w.size == dim:
        w = w.reshape(1, dim)
    elif w.shape != (n_classes, dim):
        raise ValueError(
            f"{source}: expected {dim} floats (1, D) or one row per class ({n_classes}, {dim}), "
            f"found shape {tuple(w.shape)}"
        )
    if not np.isfinite(w).all():
        raise ValueError(f"{source}: expected finite values, found NaN/inf")
    return w.astype(np.float32)
