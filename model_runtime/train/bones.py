"""The bone-length term of the generator loss (an option; the paper's loss has none).

Motion capture has rigid bones: over a CMU clip every bone keeps its length to 0.06 % (the
bone-length CV of the real rows in the metrics table), while an adversarial loss alone leaves a
generator's bones stretching by a fifth from frame to frame. With ``bone_weight = λ > 0`` the
generator step minimises ``L_G = -E[D(G(z,y)|y)] + λ L_bone`` with

``L_bone = E_{n,t,b}[(|x_child(b) - x_parent(b)| / l_b - 1)^2]``

where lengths are measured in metres (the data's normalisation undone per axis, so a per-axis
range does not distort them) and ``l_b`` is the median length of bone ``b`` over the real
training windows. The term is relative, so short bones (hand tips) count as much as long ones.

Shapes: ``x (N, C, T, V)`` normalised coordinates, as G outputs them.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


class BoneLengthTerm:
    """``L_bone`` of a batch, against reference lengths measured once on the real windows."""

    def __init__(
        self,
        real: torch.Tensor,
        parents: Sequence[int],
        norm_min=None,
        norm_max=None,
        joint_names: Sequence[str] | None = None,
    ):
        if real.ndim != 4:
            raise ValueError(f"real windows: expected (N, C, T, V), got shape {tuple(real.shape)}")
        c, v = real.shape[1], real.shape[3]
        if len(parents) != v:
            raise ValueError(f"parents: {len(parents)} entries for {v} joints")
        self.child = torch.tensor([j for j, p in enumerate(parents) if p >= 0], device=real.device)
        self.parent = torch.tensor([p for p in parents if p >= 0], device=real.device)
        scale = torch.ones(c, dtype=real.dtype)
        if norm_min is not None and norm_max is not None:
            lo = torch.as_tensor(norm_min, dtype=real.dtype).reshape(-1)
            hi = torch.as_tensor(norm_max, dtype=real.dtype).reshape(-1)
            scale = scale * (hi - lo) / 2.0  # metres per normalised unit, scalar or per axis
        self.scale = scale.reshape(1, c, 1, 1).to(real.device)
        with torch.no_grad():
            lengths = torch.cat([self.lengths(chunk) for chunk in real.split(512)])  # (N, T, B)
            self.ref = lengths.flatten(0, 1).median(dim=0).values  # (B,)
        bad = (self.ref <= 1e-6).nonzero().flatten().tolist()
        if bad:
            names = joint_names or [str(j) for j in range(v)]
            which = ", ".join(names[int(self.child[b])] for b in bad)
            raise ValueError(f"real windows: zero-length bone(s) ending at {which}")

    def lengths(self, x: torch.Tensor) -> torch.Tensor:
        """Bone lengths in metres, ``(N, T, B)`` for ``x (N, C, T, V)``."""
        d = (x[..., self.child] - x[..., self.parent]) * self.scale  # (N, C, T, B)
        return d.norm(dim=1)

    def __call__(self, fake: torch.Tensor) -> torch.Tensor:
        return ((self.lengths(fake) / self.ref - 1.0) ** 2).mean()
