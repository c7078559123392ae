"""Maximum mean discrepancy with an RBF kernel, as used for action synthesis (numpy only).

Two variants of the paper's MMD_a (per frame, averaged over frames) and MMD_s (whole sequence):

- the intended one: for every class, the set of real clips of that class against the set of
  generated clips of that class, then the mean over classes. The kernel is
  ``k(a, b) = exp(-|a - b|^2 / bandwidth)`` with one fixed bandwidth per mode: the median squared
  pairwise distance of the reference (real) set, pooled over classes. The bandwidth is computed
  once from the reference set and shared by every row that is compared with it, so the numbers of
  different models are comparable.
- the authors' published variant (``*_authors``): per class it compares only the first real clip
  with the first generated clip; the 25 joints of that clip act as the sample set (per frame a
  set of 25 points of C coordinates, or 25 trajectories of T*C values), and the largest value over
  the bandwidths 1e-4 ... 1e9 is taken.

Shapes: clips are ``(N, C, T, V)`` in the model's normalised space.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "mmd_rbf",
    "median_bandwidth",
    "per_class_mmd",
    "authors_mmd",
]


def _sq_dists(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise squared distances of the rows of ``a`` (m, d) and ``b`` (n, d), float64."""
    a = a.astype(np.float64, copy=False)
    b = b.astype(np.float64, copy=False)
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return np.maximum(d, 0.0)


def median_bandwidth(samples: np.ndarray, max_samples: int = 1000, seed: int = 0) -> float:
    """Median of the squared pairwise distances between distinct rows of ``samples`` (n, d)."""
    samples = np.asarray(samples).reshape(len(samples), -1)
    if len(samples) > max_samples:
        idx = np.random.default_rng(seed).choice(len(samples), max_samples, replace=False)
        samples = samples[idx]
    d = _sq_dists(samples, samples)
    iu = np.triu_indices(len(samples), k=1)
    med = float(np.median(d[iu])) if len(iu[0]) else 1.0
    return med if med > 0 else 1.0


def mmd_rbf(x: np.ndarray, y: np.ndarray, bandwidth: float) -> float:
    """Unbiased MMD^2 estimate between sample sets ``x`` (m, d) and ``y`` (n, d), returned as its
    square root (clipped at 0), the unit the paper reports. Needs m, n >= 2."""
    x = np.asarray(x).reshape(len(x), -1)
    y = np.asarray(y).reshape(len(y), -1)
    m, n = len(x), len(y)
    if m < 2 or n < 2:
        raise ValueError(f"MMD needs at least 2 samples per set, got {m} and {n}")
    kxx = np.exp(-_sq_dists(x, x) / bandwidth)
    kyy = np.exp(-_sq_dists(y, y) / bandwidth)
    kxy = np.exp(-_sq_dists(x, y) / bandwidth)
    mmd2 = (
        (kxx.sum() - np.trace(kxx)) / (m * (m - 1))
        + (kyy.sum() - np.trace(kyy)) / (n * (n - 1))
        - 2.0 * kxy.mean()
    )
    return float(np.sqrt(max(mmd2, 0.0)))


def _frames(x: np.ndarray) -> np.ndarray:
    """(N, C, T, V) -> (T, N, C*V): one pose vector per clip and frame."""
    n, c, t, v = x.shape
    return x.transpose(2, 0, 1, 3).reshape(t, n, c * v)


def bandwidths(reference: np.ndarray, seed: int = 0) -> dict[str, float]:
    """The fixed bandwidths for MMD_a (pose vectors) and MMD_s (whole clips) of a reference set
    ``(N, C, T, V)``: median heuristic over the pooled reference."""
    n, c, t, v = reference.shape
    rng = np.random.default_rng(seed)
    poses = _frames(reference).reshape(t * n, c * v)
    pick = rng.choice(len(poses), min(len(poses), 1000), replace=False)
    return {
        "a": median_bandwidth(poses[pick], seed=seed),
        "s": median_bandwidth(reference.reshape(n, -1), seed=seed),
    }


def per_class_mmd(
    real: np.ndarray,
    real_y: np.ndarray,
    fake: np.ndarray,
    fake_y: np.ndarray,
    bw: dict[str, float],
) -> dict[str, object]:
    """Intended MMD_a and MMD_s: per class, real clips ``(N, C, T, V)`` of class c against the
    compared clips of class c, then the mean over the classes present in both sets (≥2 clips)."""
    per_a: dict[int, float] = {}
    per_s: dict[int, float] = {}
    for c in np.unique(real_y):
        r = real[real_y == c]
        f = fake[fake_y == c]
        if len(r) < 2 or len(f) < 2:
            continue
        rf, ff = _frames(r), _frames(f)
        per_a[int(c)] = float(np.mean([mmd_rbf(rf[t], ff[t], bw["a"]) for t in range(len(rf))]))
        per_s[int(c)] = mmd_rbf(r.reshape(len(r), -1), f.reshape(len(f), -1), bw["s"])
    if not per_a:
        raise ValueError("no class has at least 2 clips in both sets")
    return {
        "mmd_a": float(np.mean(list(per_a.values()))),
        "mmd_s": float(np.mean(list(per_s.values()))),
        "mmd_a_per_class": per_a,
        "mmd_s_per_class": per_s,
    }


def _authors_rkhs(a: np.ndarray, b: np.ndarray, bandwidth: float) -> float:
    # Their estimator: sqrt(sum(kxx + kyy - 2 kxy without diagonal) / (m (m - 1))), equal sizes.
    m = len(a)
    h = (
        np.exp(-_sq_dists(a, a) / bandwidth)
        + np.exp(-_sq_dists(b, b) / bandwidth)
        - 2.0 * np.exp(-_sq_dists(a, b) / bandwidth)
    )
    val = (h.sum() - np.trace(h)) / (m * (m - 1))
    return float(np.sqrt(val)) if val > 0 else 0.0


def authors_mmd(real: np.ndarray, real_y: np.ndarray, fake: np.ndarray, fake_y: np.ndarray):
    """The authors' published computation: first clip of each class only, joints as samples,
    maximum over bandwidths 10^-4 ... 10^9, mean over classes."""
    out_a, out_s = [], []
    for c in np.unique(real_y):
        if not np.any(fake_y == c):
            continue
        r = real[real_y == c][0].transpose(2, 1, 0)  # (V, T, C)
        f = fake[fake_y == c][0].transpose(2, 1, 0)
        v, t, ch = r.shape
        best_a = best_s = 0.0
        for j in range(-4, 10):
            bw = 10.0**j
            a = np.mean([_authors_rkhs(f[:, k, :], r[:, k, :], bw) for k in range(t)])
            s = _authors_rkhs(f.reshape(v, t * ch), r.reshape(v, t * ch), bw)
            best_a, best_s = max(best_a, float(a)), max(best_s, s)
        out_a.append(best_a)
        out_s.append(best_s)
    return {"mmd_a_authors": float(np.mean(out_a)), "mmd_s_authors": float(np.mean(out_s))}
