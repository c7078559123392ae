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
