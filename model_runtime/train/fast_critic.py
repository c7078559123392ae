"""A faster evaluation of the Kinetic-GAN discriminator, with the same parameters and maths.

``FastCritic(D)(x, labels)`` equals ``D(x, labels)`` up to float32 reordering (a test checks
it, values and gradients), but does about a third of the arithmetic, which matters three times
over in a WGAN-GP step (forward, backward, and the double backward of the gradient penalty):

- each block's output is only computed where it survives: the authors' block computes every
  joint and frame, then keeps a subset of joints (graph down-sampling) and every other frame
  (nearest temporal halving). Graph-conv columns are taken at the kept joints only
  (``A[:, :, keep]``), and the temporal conv runs with stride 2 instead of stride 1 followed by
  dropping odd frames (the same outputs, since the resize keeps frames 0, 2, 4, ...); the
  residual 1x1 conv and LeakyReLU are pointwise, so they commute with the selection;
- the graph conv mixes joints first, on the ``C_in`` input channels, as a plain matmul over the
  last axis (no permute copies), then applies the ``3 C_out x C_in`` 1x1 weights as one
  ``C_out x 3 C_in`` convolution: fewer multiply-adds whenever ``C_in < C_out`` (every block of D).

Parameters are D's own tensors, so the optimiser, checkpoints and the exported files see D only.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

LRELU = 0.2


class FastCritic:
    """Callable ``(x (N, C, T, V), labels (N,)) -> (N, 1)`` over a ``torch_backend.networks.Discriminator``."""

    def __init__(self, D: nn.Module):
        self.D = D
        self.plan = []
        t_in = D.cfg.t_size
        for block, imp in zip(D.st_gcn_networks, D.edge_importance):
            s = block.spec
            stride = t_in // s.t_out if s.t_out <= t_in and t_in % s.t_out == 0 else None
            if stride is None:
                raise ValueError(f"block {s.index}: frames {t_in} -> {s.t_out} is not a stride")
            self.plan.append((block, imp, stride))
            t_in = s.t_out

    def __call__(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return self.D.fcn(self.features(x, labels))

    def features(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """The pooled last-block features ``(N, C_last)`` that D's linear head scores."""
        D = self.D
        n, _, t, v = x.shape
        c = D.label_emb(labels).view(n, -1, 1, 1).expand(n, D.cfg.n_classes, t, v)
        h = torch.cat((c, x), dim=1)
        for block, imp, stride in self.plan:
            h = _block(block, imp, stride, h)
        return h.mean(dim=(2, 3))


def _block(block, imp: torch.Tensor, stride: int, x: torch.Tensor) -> torch.Tensor:
    s = block.spec
    k = block.A.shape[0]
    a = block.A * imp  # (K, V, V)
    if s.downsample:
        a = a[:, :, block.keep]  # (K, V, W): only the kept output joints
    n, c_in, t, v = x.shape
    # mix over joints first: (N, 1, C_in, T, V) @ (1, K, 1, V, W) -> (N, K, C_in, T, W)
    xa = torch.matmul(x.unsqueeze(1), a.unsqueeze(0).unsqueeze(2))
    w = xa.shape[-1]
    xa = xa.reshape(n, k * c_in, t, w)
    weight = block.gcn.conv.weight  # (K * C_out, C_in, 1, 1), groups contiguous
    c_out = weight.shape[0] // k
    weight = weight.view(k, c_out, c_in).transpose(0, 1).reshape(c_out, k * c_in, 1, 1)
    y = F.conv2d(xa, weight)  # (N, C_out, T, W)
    tcn = block.tcn
    pad = (tcn.kernel_size[0] - 1) // 2
    y = F.conv2d(y, tcn.weight, tcn.bias, stride=(stride, 1), padding=(pad, 0))
    if s.residual != "none":
        xr = x[:, :, ::stride]
        if s.downsample:
            xr = xr.index_select(3, block.keep)
        y = y + (block.residual(xr) if s.residual == "conv" else xr)
    return F.leaky_relu(y, LRELU)
