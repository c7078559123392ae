"""A class-conditional MMD term on the root's path (an option; the paper's loss has none).

Measured on the bundled model, the part of a generated clip furthest from real is the root's
path over a window, not the body's pose about it: split into the two, MMD_a of the path is 3x its
real-vs-real floor and of the pose 1.7x. The classes travel by too little spread (generated
walks 1.01 ± 0.11 m a window, real 1.24 ± 0.37; basketball_dribble 0.05 ± 0.17 m against
0.25 ± 0.77). A critic trained on one CPU core corrects that slowly; the path is small (T x 3
values), where a fixed kernel's MMD is a useful gradient (Li et al. 2015; Dziugaite et al. 2015).

With ``path_mmd_weight = λ > 0`` the generator step adds ``λ L_path``:

``L_path = mean_c MMD^2_u(P(G(z, c)), P(x_c))``

- ``P(x)`` is the root's path in metres, ``(T, 3)`` flattened: the cumulative horizontal steps
  (frame 0 at the origin) and the root slot's height (the lowest joint's with a floor-standing
  root), of a root-velocity bone output;
- for every class ``c`` present in the fake batch, ``REAL_PER_CLASS`` real windows of the class
  are drawn afresh (without replacement), and the unbiased MMD^2 of the batch's windows of ``c`` against them is taken
  with a sum of RBF kernels at 0.5, 1 and 2 times the class's median real path distance
  (measured once);
- a class with a single fake window in the batch is left out of that step's term: without a
  fake-fake pair the estimate would only pull the window towards the real ones (towards the
  mode), not spread the class.

Shapes: ``x (N, C, T, V)``; the root is slot ``V = 0``.
"""

from __future__ import annotations

import torch

REAL_PER_CLASS = 16
SCALES = (0.5, 1.0, 2.0)


def root_path(x: torch.Tensor, root_mean: torch.Tensor, root_scale: torch.Tensor) -> torch.Tensor:
    """``(N, C, T, V)`` bone-space windows -> ``(N, T * 3)`` root paths in metres."""
    r = root_mean[:, None] + root_scale[:, None] * x[:, :3, :, 0]  # (N, 3, T) m
    flat = torch.cumsum(r[:, :2, 1:], dim=2)
    flat = torch.cat([torch.zeros_like(flat[:, :, :1]), flat], dim=2)  # frame 0 at the origin
    return torch.cat([flat, r[:, 2:3]], dim=1).flatten(1)


def _kernel(a: torch.Tensor, b: torch.Tensor, widths: torch.Tensor) -> torch.Tensor:
    # squared distances without a square root, whose gradient at 0 (the diagonal) is not finite
    d2 = (a.pow(2).sum(1)[:, None] + b.pow(2).sum(1)[None, :] - 2 * a @ b.T).clamp(min=0)
    return sum(torch.exp(-d2 / (2 * w * w)) for w in widths)


class PathMMDTerm:
    """``L_path`` of a batch against real windows of the same classes, drawn per call."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int,
                 root_mean, root_scale, generator: torch.Generator | None = None):  # fmt: skip
        if real.ndim != 4 or real.shape[1] < 3:
            raise ValueError(f"real windows: expected (N, C >= 3, T, V), got {tuple(real.shape)}")
        dt, dev = real.dtype, real.device
        self.root_mean = torch.as_tensor(root_mean, dtype=dt, device=dev)
        self.root_scale = torch.as_tensor(root_scale, dtype=dt, device=dev)
        self.n_classes = n_classes
        self.generator = generator
        with torch.no_grad():
            paths = root_path(real, self.root_mean, self.root_scale)  # (N, T * 3)
        self.paths, self.index, widths = paths, [], []
        for c in range(n_classes):
            idx = (labels == c).nonzero().flatten()
            if len(idx) < 2:
                raise ValueError(f"real windows: class {c} has {len(idx)} window(s), needs 2")
            self.index.append(idx)
            sample = paths[idx[torch.randperm(len(idx), generator=generator)[:512]]]
            d = torch.pdist(sample)
            med = d.median() if len(d) else torch.ones((), dtype=dt, device=dev)
            widths.append(torch.clamp(med, min=1e-3) * torch.tensor(SCALES, dtype=dt, device=dev))
        self.widths = torch.stack(widths)  # (K, len(SCALES))

    def __call__(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        p = root_path(fake, self.root_mean, self.root_scale)
        total, classes = p.new_zeros(()), 0
        for c in labels.unique().tolist():
            f = p[labels == c]
            n = len(f)
            if n < 2:
                continue
            idx = self.index[c]
            # without replacement: a window drawn twice would be a real-real pair at distance 0
            pick = torch.randperm(len(idx), generator=self.generator)[:REAL_PER_CLASS]
            r = self.paths[idx[pick.to(idx.device)]]
            w, m = self.widths[c], len(r)
            kff, krr = _kernel(f, f, w), _kernel(r, r, w)
            mmd = (
                (kff.sum() - kff.diagonal().sum()) / (n * (n - 1))
                + (krr.sum() - krr.diagonal().sum()) / (m * (m - 1))
                - 2 * _kernel(f, r, w).mean()
            )
            total, classes = total + mmd, classes + 1
        return total / max(classes, 1)
