"""Plausibility of generated clips: how far a joint gets from the pelvis, and how low the pelvis sinks.

A GAN sample can be broken while most samples of the same model are fine (truncation,
``psi < 1``, makes that rarer). Two rules, each of which real motion keeps:

- **reach**: a limb thrown metres away for a few frames. Real people reach at most about 1.15 m
  from the pelvis (SpineBase) with any joint (raised hands; CMU data: 1.14 m), so a clip whose
  joints get further than :data:`MAX_REACH_M` is implausible. A bone-output model keeps every
  bone's length, so it cannot break this rule;
- **sink**: a body that sinks onto the floor, its legs splayed flat (measured on the bundled
  model: 30 % of swordplay and 18 % of kick draws), which no bone length betrays. The pelvis's
  height above the frame's lowest joint (translation-invariant, Z up), at its lowest over the
  clip, is below :data:`MIN_PELVIS_M` in 0.6 % of the 14,090 real CMU windows (dance moves on
  the floor, none of another class; the lowest 0.05 m) and in 3.7 % of the bundled model's
  draws at ψ 1 (kick and swordplay only, whose real windows stay above 0.35 and 0.53 m).

Shapes: ``joints (N, T, V, 3)`` metres, NTU-25 joint order (SpineBase = joint 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_REACH_M = 1.5
MIN_PELVIS_M = 0.2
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


def _clips(joints) -> np.ndarray:
    x = np.asarray(joints, np.float64)
    if x.ndim == 3:
        x = x[None]
    if x.ndim != 4 or x.shape[-1] != 3:
        raise ValueError(f"joints: expected (N, T, V, 3), got {np.shape(joints)}")
    return x


def reach(joints: np.ndarray) -> list[Reach]:
    """Per clip of ``(N, T, V, 3)`` (or one ``(T, V, 3)``) the farthest joint from the pelvis."""
    x = _clips(joints)
    d = np.linalg.norm(x - x[:, :, PELVIS : PELVIS + 1], axis=-1)  # (N, T, V)
    flat = d.reshape(len(d), -1).argmax(axis=1)
    t, v = np.unravel_index(flat, d.shape[1:])
    return [Reach(float(d[i, t[i], v[i]]), int(t[i]), int(v[i])) for i in range(len(d))]


@dataclass(frozen=True)
class Sink:
    metres: float  # the pelvis's lowest height above its frame's lowest joint over the clip
    frame: int  # where it happens

    @property
    def implausible(self) -> bool:
        """Lower than :data:`MIN_PELVIS_M`."""
        return self.metres < MIN_PELVIS_M


def sink(joints: np.ndarray) -> list[Sink]:
    """Per clip of ``(N, T, V, 3)`` (or one ``(T, V, 3)``, Z up) the pelvis's lowest height
    above the lowest joint of the same frame."""
    x = _clips(joints)
    h = x[:, :, PELVIS, 2] - x[..., 2].min(axis=2)  # (N, T)
    t = h.argmin(axis=1)
    return [Sink(float(h[i, t[i]]), int(t[i])) for i in range(len(h))]


@dataclass(frozen=True)
class Plausibility:
    """Both rules of one clip."""

    reach: Reach
    sink: Sink

    @property
    def implausible(self) -> bool:
        return self.reach.implausible or self.sink.implausible

    @property
    def badness(self) -> float:
        """Metres past the rules' bounds (0 for a plausible clip): the least bad of several
        implausible draws is the one to keep."""
        return max(self.reach.metres - MAX_REACH_M, 0.0) + max(MIN_PELVIS_M - self.sink.metres, 0.0)

    def problems(self, first_frame: int = 0) -> list[str]:
        """What is wrong, in words; frames numbered from ``first_frame``."""
        out = []
        if self.reach.implausible:
            out.append(
                f"a joint gets {self.reach.metres:.1f} m from the pelvis at frame "
                f"{first_frame + self.reach.frame} (people reach about 1.1 m)"
            )
        if self.sink.implausible:
            out.append(
                f"the pelvis sinks to {self.sink.metres:.2f} m above the lowest joint at frame "
                f"{first_frame + self.sink.frame} (the body lies or splays on the floor)"
            )
        return out


def check(joints: np.ndarray) -> list[Plausibility]:
    """Both rules for each clip of ``(N, T, V, 3)`` (or one ``(T, V, 3)``)."""
    return [Plausibility(r, s) for r, s in zip(reach(joints), sink(joints))]


def implausible(
    joints: np.ndarray, max_reach: float = MAX_REACH_M, min_pelvis: float = MIN_PELVIS_M
) -> list[int]:
    """Indices of the clips whose joints get farther than ``max_reach`` metres from the pelvis,
    or whose pelvis sinks lower than ``min_pelvis`` metres above the lowest joint."""
    return [
        i
        for i, p in enumerate(check(joints))
        if p.reach.metres > max_reach or p.sink.metres < min_pelvis
    ]
