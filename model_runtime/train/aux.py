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

With ``fake_class`` (``--aux-fake-class``; the "K + 1" classifier of Salimans et al. 2016) the
classifier has one more output, "generated", and learns it on every fake batch of the critic's
steps. A classifier trained on real windows only can be fooled: the s32T generator's clips were
98.8 % recognised by its auxiliary classifier (which recognises 90 % of the real test windows)
and 63 % by the evaluation classifier, so G had learnt that one classifier's cues rather than
the classes. With the extra output the classifier keeps learning what G's clips look like, and
G is paid for a clip that is its class and not "generated".
"""

from __future__ import annotations

import torch
from torch.nn import functional as F


class AuxClassifier:
    """The classifier, its optimiser and the two losses."""

    def __init__(
        self,
        n_classes: int,
        channels: int,
        skeleton: str,
        device,
        lr: float,
        betas,
        fake_class: bool = False,
    ):
        from .metrics.classifier import ActionClassifier

        self.n_classes, self.fake_class = n_classes, fake_class
        self.last_fake_loss = float("nan")  # the fakes' cross-entropy at the last train_step
        outputs = n_classes + 1 if fake_class else n_classes
        self.net = ActionClassifier(outputs, channels, skeleton).to(device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=lr, betas=betas)

    def train_step(self, real: torch.Tensor, labels: torch.Tensor, fake=None) -> float:
        """One optimiser step on real windows ``(N, C, T, V)`` (and, for a classifier with a
        "generated" output, the fake batch ``fake``, in the same pass); returns the real
        windows' cross-entropy."""
        self.net.train()
        if self.fake_class:
            if fake is None:
                raise ValueError("a classifier with a 'generated' output trains on fakes too")
            logits = self.net(torch.cat([real, fake.detach()]))
            b = real.shape[0]
            loss = F.cross_entropy(logits[:b], labels)
            gen = torch.full((fake.shape[0],), self.n_classes, device=labels.device)
            fake_loss = F.cross_entropy(logits[b:], gen)
            self.last_fake_loss = fake_loss.item()
            total = loss + fake_loss
        else:
            loss = total = F.cross_entropy(self.net(real), labels)
        self.opt.zero_grad(set_to_none=True)
        total.backward()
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
        """``with_optimiser=False`` also takes a K-output classifier into a K + 1 one (its
        "generated" output starting at zero weights), as ``--init-from`` does."""
        net = state["net"]
        w = net.get("fc.weight")
        if self.fake_class and w is not None and w.shape[0] == self.n_classes:
            if with_optimiser:
                raise ValueError("a run without --aux-fake-class; resume it the same way")
            net = {**net, "fc.weight": torch.cat([w, torch.zeros_like(w[:1])]),
                   "fc.bias": torch.cat([net["fc.bias"], torch.zeros_like(net["fc.bias"][:1])])}  # fmt: skip
        elif not self.fake_class and w is not None and w.shape[0] == self.n_classes + 1:
            raise ValueError("a run with --aux-fake-class; resume it the same way")
        self.net.load_state_dict(net)
        if with_optimiser and "opt" in state:
            self.opt.load_state_dict(state["opt"])
