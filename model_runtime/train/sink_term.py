"""The floor term of the generator loss: a body must not sink lower than its class ever does.

Measured on the s32Z export (100 draws per class, ψ 1), 30 % of swordplay draws and 18 % of
kick draws sink their pelvis to less than 0.2 m above the lowest joint, legs splayed flat on the
floor (``model_runtime.quality.sink``); in the real windows of those classes it never gets
below 0.53 and 0.35 m. Every bone keeps its length in such a draw, so neither the bone-length
figures nor the reach rule see it, and a critic trained on one CPU core has not corrected it.

With ``sink_weight = λ > 0`` the generator step adds ``λ L_sink``, a hinge on the support of the
class's real windows:

``L_sink = mean_{n, t} (max(0, h_c - h_n(t)) / 0.1 m)^2``

- ``h_n(t)`` is the pelvis's height above the lowest joint of frame ``t`` of window ``n`` (class
  ``c``), in metres, from the bone output's unit directions and the canonical bone lengths
  (forward kinematics of the z coordinate only: ``z_v - z_root = sum_u A[v, u] l_u d_u,z``);
- ``h_c`` is the :data:`QUANTILE` quantile over the real windows of class ``c`` of the window's
  lowest ``h``: a draw is only pushed up where it goes lower than all but a few real windows of
  its class (a dance on the floor stays allowed; a swordplay split does not).

The term is 0 for every draw inside its class's support, so it leaves the rest of the
distribution to the critic. Shapes: ``x (N, C, T, V)`` bone space (slot 0 the root).
"""

from __future__ import annotations

import torch

from .class_mmd import bone_reach

QUANTILE = 0.005
SCALE_M = 0.1


class SinkTerm:
    """``L_sink`` of a batch, against per-class floors measured once on real windows."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths):  # fmt: skip
        self.reach = bone_reach(real, parents, bone_lengths)  # (V, V) m
        with torch.no_grad():
            low = torch.cat([self.heights(c).amin(1) for c in real.split(1024)])  # (N,)
        floors = []
        for c in range(n_classes):
            mine = low[labels == c]
            if len(mine) == 0:
                raise ValueError(f"real windows: no window of class {c}")
            floors.append(torch.quantile(mine, QUANTILE))
        self.floor = torch.stack(floors)  # (K,) metres

    def heights(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T)``: the pelvis's height above each frame's lowest joint, metres."""
        off = x[:, 2] @ self.reach.T  # (N, T, V): z of every joint relative to the root
        return -off.amin(dim=2).clamp(max=0.0)

    def __call__(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        short = (self.floor[labels][:, None] - self.heights(fake)).clamp(min=0.0) / SCALE_M
        return (short * short).mean()
