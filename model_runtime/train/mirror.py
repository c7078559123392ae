"""The torch twin of :func:`model_runtime.symmetry.mirror_raw` (differentiable; training and
the evaluation of run checkpoints mirror fakes with it)."""

from __future__ import annotations

import torch

from ..motion_head import ROOT
from ..symmetry import mirror_index, require_bones, root_x_offset


class Mirror:
    """Mirrors chosen draws of a bone-output model's ``(N, 3, T, V)`` output left/right."""

    def __init__(self, config, device="cpu"):
        require_bones(config)
        self.index = torch.as_tensor(mirror_index(config.skeleton), device=device)
        c = config.channels
        sign = torch.ones(1, c, 1, 1, device=device)
        sign[0, 0] = -1.0
        shift = torch.zeros(1, c, 1, len(self.index), device=device)
        shift[0, 0, 0, ROOT] = -root_x_offset(config)
        self.sign, self.shift = sign, shift

    def __call__(self, x: torch.Tensor, which: torch.Tensor) -> torch.Tensor:
        """``x`` with the draws ``which`` (``(N,)`` bool) mirrored; gradients flow through both."""
        m = x[..., self.index] * self.sign + self.shift
        return torch.where(which.view(-1, 1, 1, 1), m, x)

    def random(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` with each draw mirrored by a fair coin of torch's global random stream."""
        return self(x, torch.rand(x.shape[0], device=x.device) < 0.5)
