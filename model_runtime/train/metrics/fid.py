"""Fréchet distance between two feature sets, and Diversity / Multimodality (numpy only).

FID here is computed on the penultimate features of the skeleton action classifier
(:mod:`.classifier`), not on ImageNet features.

Diversity and Multimodality follow Action2Motion (Guo et al. 2020) and ACTOR (Petrovich et al.
2021): Diversity is the mean feature distance of ``S_d`` random pairs drawn from the whole set;
Multimodality is, per class, the mean feature distance of ``S_l`` random pairs drawn within the
class, then averaged over classes. The real data's values are the reference.
"""

from __future__ import annotations

import numpy as np

__all__ = ["frechet_distance", "feature_stats", "diversity", "multimodality"]


def feature_stats(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (d,) and covariance (d, d) of features (n, d), float64."""
    f = np.asarray(features, dtype=np.float64)
    return f.mean(0), np.cov(f, rowvar=False)


def _sqrt_psd(m: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh((m + m.T) / 2)
    return (v * np.sqrt(np.clip(w, 0, None))) @ v.T


def frechet_distance(f1: np.ndarray, f2: np.ndarray) -> float:
    """``|mu1 - mu2|^2 + tr(S1 + S2 - 2 (S1^½ S2 S1^½)^½)`` between feature sets (n1, d), (n2, d).

    Uses symmetric eigendecompositions only, so it needs no scipy and is exact for PSD matrices.
    """
    mu1, s1 = feature_stats(f1)
    mu2, s2 = feature_stats(f2)
    r1 = _sqrt_psd(s1)
    mid = r1 @ s2 @ r1
    tr_sqrt = np.sqrt(np.clip(np.linalg.eigvalsh((mid + mid.T) / 2), 0, None)).sum()
    d = float(((mu1 - mu2) ** 2).sum() + np.trace(s1) + np.trace(s2) - 2.0 * tr_sqrt)
    return max(d, 0.0)


def diversity(features: np.ndarray, pairs: int = 200, seed: int = 0) -> float:
    """Mean L2 distance between ``pairs`` random pairs of rows of ``features`` (n, d)."""
    f = np.asarray(features, dtype=np.float64)
    rng = np.random.default_rng(seed)
    i = rng.integers(0, len(f), pairs)
    j = rng.integers(0, len(f), pairs)
    return float(np.linalg.norm(f[i] - f[j], axis=1).mean())


def multimodality(
    features: np.ndarray, labels: np.ndarray, pairs: int = 20, seed: int = 0
) -> float:
    """Per class, the mean L2 distance of ``pairs`` random within-class pairs; then the mean over
    the classes that have at least two rows."""
    f = np.asarray(features, dtype=np.float64)
    labels = np.asarray(labels)
    rng = np.random.default_rng(seed)
    vals = []
    for c in np.unique(labels):
        fc = f[labels == c]
        if len(fc) < 2:
            continue
        i = rng.integers(0, len(fc), pairs)
        j = rng.integers(0, len(fc), pairs)
        vals.append(np.linalg.norm(fc[i] - fc[j], axis=1).mean())
    return float(np.mean(vals)) if vals else float("nan")
