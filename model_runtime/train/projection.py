"""A projection term for the critic (Miyato & Koyama 2018, "cGANs with Projection Discriminator").

Kinetic-GAN's critic is told the class only at its input (a label embedding tiled over T x V and
concatenated before the channels). With ``--projection`` the score gains the inner product of a
per-class embedding with the pooled last-block features:

``D(x|y) = w^T h(x, y) + b + e_y^T h(x, y)``,  ``h (N, C_last)``, ``e (n_classes, C_last)``

so the class reaches the output directly, and so does the generator's gradient towards what
tells the classes apart. The embedding starts at zero: a critic loaded from an earlier run
scores exactly as before on the first step. Training only: the shipped generator is unchanged,
and the embedding is saved beside D in the run's checkpoints (``"proj"``).
"""

from __future__ import annotations

import torch
from torch import nn


class Projection(nn.Module):
    """``e (n_classes, C_last)``, zero at the start."""

    def __init__(self, n_classes: int, channels: int):
        super().__init__()
        self.embed = nn.Embedding(n_classes, channels)
        nn.init.zeros_(self.embed.weight)

    def forward(self, h: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """``h (N, C), labels (N,) -> (N, 1)``."""
        return (self.embed(labels) * h).sum(dim=1, keepdim=True)


class ProjectedCritic:
    """Callable ``(x (N, C, T, V), labels (N,)) -> (N, 1)``: a :class:`.fast_critic.FastCritic`
    plus the projection term. The gradient penalty sees the whole score."""

    def __init__(self, base, proj: Projection):
        self.base, self.proj = base, proj

    def __call__(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        h = self.base.features(x, labels)
        return self.base.D.fcn(h) + self.proj(h, labels)
