"""The paper's c-GAN baseline: a conditional MLP generator and critic (torch).

Trained with the same WGAN-GP loss, optimiser and budget rules as Kinetic-GAN
(``python -m model_runtime.train --arch cgan``), so the metrics table compares architectures,
not training recipes. The layout follows the widely used PyTorch-GAN conditional GAN:
label embedding concatenated with z, Linear+LeakyReLU(0.2) stacks (BatchNorm in G from the
second layer on), Tanh output; the critic sees the flattened clip concatenated with the label
embedding and has no normalisation (a WGAN-GP critic must not mix samples).

Shapes: ``forward(z (N, latent), labels (N,)) -> (N, C, T, V)``; critic ``(N, C, T, V) -> (N, 1)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

__all__ = ["CGANConfig", "CGANGenerator", "CGANDiscriminator"]


@dataclass
class CGANConfig:
    n_classes: int
    latent_dim: int = 512  # z size (as Kinetic-GAN)
    channels: int = 3  # coordinate channels C
    t_size: int = 64  # frames T
    n_joints: int = 25  # joints V
    g_hidden: tuple[int, ...] = (128, 256, 512, 1024)  # generator layer widths
    d_hidden: tuple[int, ...] = (512, 512, 512)  # critic layer widths

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CGANConfig:
        d = dict(d)
        d["g_hidden"] = tuple(d["g_hidden"])
        d["d_hidden"] = tuple(d["d_hidden"])
        return cls(**d)


class CGANGenerator(nn.Module):
    def __init__(self, cfg: CGANConfig):
        super().__init__()
        self.cfg = cfg
        self.latent_dim = cfg.latent_dim
        self.label_emb = nn.Embedding(cfg.n_classes, cfg.n_classes)
        layers: list[nn.Module] = []
        width = cfg.n_classes + cfg.latent_dim
        for i, h in enumerate(cfg.g_hidden):
            layers.append(nn.Linear(width, h))
            if i > 0:
                layers.append(nn.BatchNorm1d(h))
            layers.append(nn.LeakyReLU(0.2))
            width = h
        layers += [nn.Linear(width, cfg.channels * cfg.t_size * cfg.n_joints), nn.Tanh()]
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor, labels: torch.Tensor, **_) -> torch.Tensor:
        h = torch.cat([self.label_emb(labels), z], dim=1)  # (N, K + latent)
        c = self.cfg
        return self.net(h).view(-1, c.channels, c.t_size, c.n_joints)  # (N, C, T, V)


class CGANDiscriminator(nn.Module):
    def __init__(self, cfg: CGANConfig):
        super().__init__()
        self.cfg = cfg
        self.label_emb = nn.Embedding(cfg.n_classes, cfg.n_classes)
        layers: list[nn.Module] = []
        width = cfg.n_classes + cfg.channels * cfg.t_size * cfg.n_joints
        for h in cfg.d_hidden:
            layers += [nn.Linear(width, h), nn.LeakyReLU(0.2)]
            width = h
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        h = torch.cat([x.flatten(1), self.label_emb(labels)], dim=1)
        return self.net(h)  # (N, 1)
