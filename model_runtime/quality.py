"""Plausibility of generated clips: how far a joint gets from the pelvis.

A GAN sample can be broken — a limb thrown metres away for a few frames — while most samples of
the same model are fine (truncation, ``psi < 1``, makes that rarer). Real people reach at most
about 1.15 m from the pelvis (SpineBase) with any joint (raised hands; CMU data: 1.14 m), so a
clip whose joints get further than :data:`MAX_REACH_M` is reported as implausible.

Shapes: ``joints (N, T, V, 3)`` metres, NTU-25 joint order (SpineBase = joint 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_REACH_M = 1.5
PELVIS = 0  # SpineBase in NTU-25


@dataclass(frozen=True)
class Reach:
    metres: float  # the largest joint-to-pelvis distance in the clip
    frame: int  # where it happens
    joint: int

    @property
    def implausible(self) -> bool:
        """Farther than :data:`MAX_REACH_M` from the pelvis."""
        return self.metres > MAX_REACH_M


def reach(joints: np.ndarray) -> list[Reach]:
    """Per clip of ``(N, T, V, 3)`` (or one ``(T, V, 3)``) the farthest joint from the pelvis."""
    x = np.asarray(joints, np.float64)
    if x.ndim == 3:
        x = x[None]
    if x.ndim != 4 or x.shape[-1] != 3:
        raise ValueError(f"joints: expected (N, T, V, 3), got {np.shape(joints)}")
    d = np.linalg.norm(x - x[:, :, PELVIS : PELVIS + 1], axis=-1)  # (N, T, V)
    flat = d.reshape(len(d), -1).argmax(axis=1)
    t, v = np.unravel_index(flat, d.shape[1:])
    return [Reach(float(d[i, t[i], v[i]]), int(t[i]), int(v[i])) for i in range(len(d))]


def implausible(joints: np.ndarray, max_reach: float = MAX_REACH_M) -> list[int]:
    """Indices of the clips whose joints get farther than ``max_reach`` metres from the pelvis."""
    return [i for i, r in enumerate(reach(joints)) if r.metres > max_reach]
