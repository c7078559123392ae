"""An auxiliary classifier term for the generator (AC-GAN style; Odena et al. 2017, used with
WGAN-GP by Gulrajani et al. 2017 for their conditional CIFAR-10 model).

With ``--aux-weight λ`` a small action classifier (:class:`..metrics.classifier.ActionClassifier`,
its own weights, trained from scratch beside the critic) learns the classes on every real
batch, and ``L_G`` gains ``λ · CE(classifier(G(z, y)), y)``: the generator is pushed directly to
make motion whose class can be told, which the critic's label input alone teaches slowly. The
classifier scores fake motion in eval mode (running BatchNorm statistics, no dropout) with its
weights frozen, so only G learns from that term. It is not the evaluation classifier (another
instance, trained on another schedule); the model card notes that the accuracy metric uses the
same architecture.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F


class AuxClassifier:
    """The classifier, its optimiser and the two losses."""

    def __init__(self, n_classes: int, channels: int, skeleton: str, device, lr: float, betas):
        from .metrics.classifier import ActionClassifier

        self.net = ActionClassifier(n_classes, channels, skeleton).to(device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=lr, betas=betas)

    def train_step(self, real: torch.Tensor, labels: torch.Tensor) -> float:
        """One optimiser step on real windows ``(N, C, T, V)``; returns the cross-entropy."""
        self.net.train()
        loss = F.cross_entropy(self.net(real), labels)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return loss.item()

    def generator_loss(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """``CE(classifier(fake), labels)``, differentiable with respect to ``fake`` only."""
        self.net.eval()
        self.net.requires_grad_(False)
        try:
            return F.cross_entropy(self.net(fake), labels)
        finally:
            self.net.requires_grad_(True)
            self.net.train()

    def state_dict(self) -> dict:
        return {"net": self.net.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, state: dict, with_optimiser: bool = True) -> None:
        self.net.load_state_dict(state["net"])
        if with_optimiser and "opt" in state:
            self.opt.load_state_dict(state["opt"])
