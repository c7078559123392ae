"""The timing term of the generator loss: a class's draws must not all move at the same frames.

Real windows are cut anywhere in a take (every ``stride`` frames), so the phase of a step, a
swing or a sit-down is uniform over a window's frames, and a class's mean pose frame by frame is
nearly constant. Measured on the s34D export (``kinematics.timing_lock``, 200 draws per
class), the class's frame-by-frame mean explains 8-47 % of the pose's variance within windows
(jump_reach 47 %, kick, drink and sit_stand 20 %), against 0-5 % for the real windows: the
generator starts from a single frame and upsamples, so the window's boundaries time every draw
of a class alike. MMD of whole windows sees this only as part of everything else.

With ``timing_weight = λ > 0`` the generator step adds ``λ L_timing``:

``L_timing = mean_c sum_{n != k in c} <a_n, a_k> / (n_c (n_c - 1) v_c)``,
``a_n = p_n - mean_t p_n - m_c``

- ``p_n (3, T, V - 1)`` is every joint's offset from the pelvis in metres (forward kinematics of
  the bone output's unit directions with the canonical lengths), for draw ``n`` of class ``c``;
- ``m_c`` is the real windows' mean of ``p - mean_t p`` frame by frame and ``v_c`` their mean
  ``|p - mean_t p|^2`` (measured once);
- the sum runs over pairs of different draws of the batch's class ``c`` only, so ``L_timing`` is
  an unbiased estimate of ``|E a|^2 / v_c``: the shared timing of the class's draws beyond the
  real windows' own, as a share of the pose's variance (``kinematics.timing_lock``). Its
  gradient moves each draw against the other draws' shared timing, not towards the class's
  mean, so it does not narrow a class; a class with one draw in the batch is left out.

An estimate from earlier batches (a running mean) would be less noisy, but it lags: measured on
a test set of windows in step, its delayed push overshot and locked them more (0.26 -> 0.76).

Shapes: ``x (N, C, T, V)`` bone space (slot 0 the root).
"""

from __future__ import annotations

import torch

from .class_mmd import bone_reach


class TimingTerm:
    """``L_timing`` of a batch against the real windows' frame-by-frame class means."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths):  # fmt: skip
        self.reach = bone_reach(real, parents, bone_lengths)[1:]  # the root's own offset is 0
        means, spread = [], []
        with torch.no_grad():
            for c in range(n_classes):
                mine = real[labels == c]
                if len(mine) == 0:
                    raise ValueError(f"real windows: no window of class {c}")
                p = torch.cat([self.centred(b) for b in mine.split(1024)])
                means.append(p.mean(0))
                spread.append(p.pow(2).sum(dim=(1, 2, 3)).mean())
        self.real_mean = torch.stack(means)  # (K, 3, T, V - 1)
        self.spread = torch.stack(spread)  # (K,) m^2

    def centred(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, 3, T, V - 1)``: each joint's offset from the pelvis less its window mean, m."""
        p = x @ self.reach.T
        return p - p.mean(dim=2, keepdim=True)

    def __call__(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        a = (self.centred(fake) - self.real_mean[labels]).flatten(1)  # (N, F)
        total, classes = a.new_zeros(()), 0
        for c in labels.unique().tolist():
            mine = a[labels == c]
            n = len(mine)
            if n < 2:
                continue
            s = mine.sum(0)
            pairs = s.dot(s) - mine.pow(2).sum()  # sum over n != k of <a_n, a_k>
            total, classes = total + pairs / (n * (n - 1) * self.spread[c]), classes + 1
        return total / max(classes, 1)
