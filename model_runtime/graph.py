"""The skeleton graph pyramid with numpy only: adjacency partitions and resampling operators.

For every level of a :class:`~model_runtime.skeletons.Skeleton` this builds the ST-GCN
"spatial" partition (max hop 1, three subsets, column normalisation ``A @ D^-1``), indexed
``A[k, source joint, target joint]``:

1. ``k = 0``: self-connections;
2. ``k = 1``: edges whose source is at the same or a larger hop distance from the centre than the
   target (distances beyond one hop all count as equally far);
3. ``k = 2``: edges whose source is closer to the centre.

Up-sampling from level ``l + 1`` to level ``l`` is a matrix ``U`` of shape ``(V_{l+1}, V_l)``:
``x_fine = x_coarse @ U`` on the joint axis. Down-sampling keeps joints by index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeletons import Skeleton, get_skeleton

MAX_HOP = 1
NUM_PARTITIONS = 3


def hop_distance(num_nodes: int, edges, max_hop: int = MAX_HOP) -> np.ndarray:
    """Hop distance ``(V, V)`` between joints; ``inf`` beyond ``max_hop``."""
    adj = np.eye(num_nodes)
    for i, j in edges:
        adj[i, j] = adj[j, i] = 1
    dist = np.full((num_nodes, num_nodes), np.inf)
    reach = np.eye(num_nodes)
    for d in range(max_hop + 1):
        if d > 0:
            reach = reach @ adj
        dist[(reach > 0) & np.isinf(dist)] = d
    return dist


def spatial_partitions(num_nodes: int, edges, center: int) -> np.ndarray:
    """ST-GCN spatial partition ``(3, V, V)`` float32, indexed ``[k, source, target]``."""
    dist = hop_distance(num_nodes, edges)
    adjacency = (dist <= MAX_HOP).astype(np.float64)
    degree = adjacency.sum(axis=0)  # per target joint, self-loop included
    norm = adjacency / degree[None, :]
    src_d = dist[:, center][:, None]  # distance of the source joint j (rows)
    dst_d = dist[:, center][None, :]  # distance of the target joint i (columns)
    hop1 = dist == 1
    out = np.zeros((NUM_PARTITIONS, num_nodes, num_nodes))
    out[0] = np.where(dist == 0, norm, 0.0)
    out[1] = np.where(hop1 & (src_d >= dst_d), norm, 0.0)  # inf == inf counts as ">="
    out[2] = np.where(hop1 & (src_d < dst_d), norm, 0.0)
    return out.astype(np.float32)


def upsample_matrix(n_coarse: int, n_fine: int, entries, scale: float = 1.0) -> np.ndarray:
    """Joint up-sampling operator ``(V_coarse, V_fine)`` float32.

    The finer joint ``idx`` of each entry ``(idx, s1, s2, ...)`` is ``scale * mean(s1, s2, ...)``
    of the coarser joints; the remaining finer positions take the coarser joints in order.
    """
    new = [int(e[0]) for e in entries]
    if len(set(new)) != len(new) or len(new) + n_coarse != n_fine:
        raise ValueError(
            f"up-sampling entries {entries} do not build {n_fine} joints from {n_coarse}"
        )
    up = np.zeros((n_coarse, n_fine), dtype=np.float64)
    kept_pos = [p for p in range(n_fine) if p not in set(new)]
    for j, p in enumerate(kept_pos):
        up[j, p] = 1.0
    for entry in entries:
        sources = [int(s) for s in entry[1:]]
        for s in sources:
            if not 0 <= s < n_coarse:
                raise ValueError(f"up-sampling source {s} outside 0..{n_coarse - 1}")
            up[s, entry[0]] += scale / len(sources)
    return up.astype(np.float32)


@dataclass(frozen=True)
class GraphLevel:
    """One level of the pyramid.

    :param A: adjacency partitions ``(K, V, V)``, ``[k, source, target]``.
    :param upsample: ``(V_coarser, V)`` operator that builds this level from the next coarser one
        (``None`` for the coarsest level).
    :param keep: indices into the next finer level kept by this level (``None`` for level 0).
    """

    index: int
    num_nodes: int
    center: int
    edges: tuple
    A: np.ndarray
    upsample: np.ndarray | None
    keep: np.ndarray | None


class Graph:
    """Graph pyramid of a skeleton: ``Graph("ntu25").levels[l].A`` is ``(3, V_l, V_l)``."""

    def __init__(self, skeleton: str | Skeleton = "ntu25"):
        self.skeleton = skeleton if isinstance(skeleton, Skeleton) else get_skeleton(skeleton)
        sk = self.skeleton
        sizes = sk.level_sizes()
        levels = []
        for lvl, n in enumerate(sizes):
            edges = sk.level_edges(lvl)
            center = sk.level_center(lvl)
            up = None
            if lvl + 1 < len(sizes):
                coarse = sk.coarse_levels[lvl]
                up = upsample_matrix(sizes[lvl + 1], n, coarse.upsample, coarse.upsample_scale)
            keep = None
            if lvl > 0:
                keep = np.asarray(sk.coarse_levels[lvl - 1].kept, dtype=np.int64)
                if keep.max() >= sizes[lvl - 1] or len(set(keep.tolist())) != len(keep):
                    raise ValueError(f"{sk.name} level {lvl}: bad kept joints {keep.tolist()}")
            A = spatial_partitions(n, edges, center)
            levels.append(GraphLevel(lvl, n, center, tuple(edges), A, up, keep))
        self.levels: list[GraphLevel] = levels

    @property
    def num_levels(self) -> int:
        return len(self.levels)

    @property
    def As(self) -> list[np.ndarray]:
        """Adjacency partitions per level, finest first."""
        return [lv.A for lv in self.levels]

    def upsample(self, x: np.ndarray, to_level: int) -> np.ndarray:
        """Add joints: ``(..., V_{to_level+1}) -> (..., V_{to_level})``."""
        return x @ self.levels[to_level].upsample

    def downsample(self, x: np.ndarray, to_level: int) -> np.ndarray:
        """Keep joints: ``(..., V_{to_level-1}) -> (..., V_{to_level})``."""
        return x[..., self.levels[to_level].keep]
