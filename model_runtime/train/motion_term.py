"""The motion-statistics term of the generator loss (an option; the paper's loss has none).

A critic trained for a few thousand steps on one CPU core leaves two things a person sees at
once, and corrects them slowly: how fast a body travels for its class (a generated walk at
0.6x real root speed, a drink at 8x) and how much it shakes (mean joint acceleration 2-3x
real). With ``motion_weight = λ > 0`` the generator step adds ``λ L_motion``, which matches,
class by class, simple statistics of the windows the critic sees against the real training
windows of that class (moment matching; feature matching in Salimans et al. 2016 is the same
idea on the critic's features):

``L_motion = mean_{c, k, s} (log(ε_k + m_k(G(z, c))_s) - log(ε_k + m_k(x_c)_s))^2``

- ``m_1`` is the mean frame-to-frame change ``|Δx|`` and ``m_2`` the mean second difference
  ``|Δ²x|`` of every channel ``s`` of every slot (the bone output's root and unit bone
  directions, or the joints), averaged over frames and over the windows of class ``c``: speed
  and jitter of every part of the body;
- with a root-velocity bone output, ``m_0`` is the root's mean horizontal speed (its steps in
  metres, the slot's normalisation undone): how far the class travels;
- with ``profiles`` (``--motion-profiles``) also, frame by frame, ``p_1(t)``: the mean
  ``|Δx|`` over all channels between frames t-1 and t (the whole body's motion), and with a
  root-velocity output ``p_0(t)``: the root's horizontal speed. Real windows are cut anywhere in
  a take, so their profiles are flat; a generator that starts every window from rest, or slows
  towards its end (measured: walks 1.35 m/s in the middle of a window and 0.15 at its end, runs
  0.13 m/s at its start and 2.6 m/s later, real walks 1.19 m/s and runs 3.2 m/s in every frame)
  is told where;
- with ``spread`` (``--motion-spread``) and a root-velocity output also second moments over the
  windows of a class, so that the class's spread is matched, not only its mean: ``s_0^2``, the
  square of a window's mean root speed, and ``D_x^2``, ``D_y^2``, the squares of the root's net
  horizontal displacement over the window (metres; real windows of a class travel by different
  amounts and, mirrored, as far left as right: measured, real walks 1.24 ± 0.37 m a window,
  generated 1.01 ± 0.11), and ``D_z^2``, the square of the root slot's net height change (a
  class that drifts up or down where the real one does not); and the signed mean travel
  ``mean_c(D)`` in units of the class's real RMS travel, squared (not a log: it can be 0 or
  negative; measured, generated sit_stand windows went 0.17 m backwards, real ones 0.07 m
  forwards);
- ``c`` runs over the classes present in the batch (their windows' statistics are averaged
  before the log, so a class with two windows in the batch gives one noisy estimate of its
  mean, not a per-window target: the spread of speeds within a class is left to the critic);
- ``ε_k`` is 1 % of the real statistic's mean over classes and channels, so a channel that hardly
  moves in the data (a root's height while standing) adds no large ratios.

The log of a ratio weighs a slow channel's error as much as a fast one's, and 2x too fast as
much as 2x too slow. Shapes: ``x (N, C, T, V)``.
"""

from __future__ import annotations

import torch

EPS_SHARE = 0.01


def _moments(
    x: torch.Tensor, root_mean=None, root_scale=None, profiles=False, spread=False
) -> list[torch.Tensor]:
    """Per window: ``m_1``, ``m_2`` as ``(N, C, V)``, with a root-velocity normalisation ``m_0``
    as ``(N, 1)``, with ``profiles`` ``p_1`` (and with the root ``p_0``) as ``(N, T-1)``, and
    with ``spread`` and the root ``s_0^2`` as ``(N, 1)`` and ``D^2`` as ``(N, 3)``."""
    d1 = x[:, :, 1:] - x[:, :, :-1]
    d2 = d1[:, :, 1:] - d1[:, :, :-1]
    out = [d1.abs().mean(2), d2.abs().mean(2)]
    if profiles:
        out.append(d1.abs().mean((1, 3)))
    if root_mean is not None:
        step = root_mean[:2, None] + root_scale[:2, None] * x[:, :2, 1:, 0]  # (N, 2, T-1) m
        speed = step.norm(dim=1)
        out.append(speed.mean(1, keepdim=True))
        if profiles:
            out.append(speed)
        if spread:
            out.append(speed.mean(1, keepdim=True) ** 2)
            out.append(_travel(x, root_mean, root_scale) ** 2)
    return out


def _travel(x: torch.Tensor, root_mean, root_scale) -> torch.Tensor:
    """``D``, the root's net travel over each window, ``(N, 3)``: the horizontal displacement in
    metres and the root slot's height channel's net change (normalised)."""
    flat = (root_mean[:2, None] + root_scale[:2, None] * x[:, :2, 1:, 0]).sum(2)  # (N, 2) m
    rise = x[:, 2:3, -1, 0] - x[:, 2:3, 0, 0]  # (N, 1)
    return torch.cat([flat, rise], 1)


class MotionStatsTerm:
    """``L_motion`` of a batch, against per-class statistics measured once on real windows."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int,
                 root_mean=None, root_scale=None, profiles: bool = False,
                 spread: bool = False):  # fmt: skip
        if real.ndim != 4 or real.shape[2] < 3:
            raise ValueError(
                f"real windows: expected (N, C, T >= 3, V), got shape {tuple(real.shape)}"
            )
        dev, dt = real.device, real.dtype
        self.profiles = bool(profiles)
        self.spread = bool(spread)
        if self.spread and root_mean is None:
            raise ValueError("motion spread: needs a root-velocity bone output (root_mean)")
        self.root_mean = None if root_mean is None else torch.as_tensor(root_mean, dtype=dt).to(dev)
        self.root_scale = (
            None if root_scale is None else torch.as_tensor(root_scale, dtype=dt).to(dev)
        )
        present = torch.bincount(labels, minlength=n_classes)
        if (present == 0).any():
            missing = (present == 0).nonzero().flatten().tolist()
            raise ValueError(f"real windows: no window of class(es) {missing}")
        with torch.no_grad():
            sums = None
            for chunk, y in zip(real.split(1024), labels.split(1024)):
                m = self.moments(chunk)
                onehot = torch.nn.functional.one_hot(y, n_classes).to(dt)  # (n, K)
                part = [onehot.T @ k.flatten(1) for k in m]  # (K, ...)
                sums = part if sums is None else [a + b for a, b in zip(sums, part)]
            self.ref = [s / present[:, None].to(dt) for s in sums]  # per class, flattened
            self.eps = [EPS_SHARE * r.mean() for r in self.ref]
            self.log_ref = [torch.log(e + r) for e, r in zip(self.eps, self.ref)]
            if self.spread:  # the signed mean travel, in units of the class's RMS travel
                travel = _travel(real, self.root_mean, self.root_scale)  # (N, 3)
                onehot = torch.nn.functional.one_hot(labels, n_classes).to(dt)
                self.travel_ref = onehot.T @ travel / present[:, None].to(dt)  # (K, 3)
                rms = self.ref[-1].sqrt()  # (K, 3), from the D^2 moment
                self.travel_scale = rms + EPS_SHARE * rms.mean()
        self.n_classes = n_classes

    def moments(self, x: torch.Tensor) -> list[torch.Tensor]:
        return _moments(x, self.root_mean, self.root_scale, self.profiles, self.spread)

    def __call__(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        onehot = torch.nn.functional.one_hot(labels, self.n_classes).to(fake.dtype)  # (N, K)
        count = onehot.sum(0)
        have = count > 0
        total = fake.new_zeros(())
        for m, log_ref, eps in zip(self.moments(fake), self.log_ref, self.eps):
            mean = (onehot.T @ m.flatten(1))[have] / count[have, None]  # (K', S)
            total = total + ((torch.log(eps + mean) - log_ref[have]) ** 2).mean()
        parts = len(self.log_ref)
        if self.spread:
            travel = _travel(fake, self.root_mean, self.root_scale)
            mean = (onehot.T @ travel)[have] / count[have, None]  # (K', 3)
            off = (mean - self.travel_ref[have]) / self.travel_scale[have]
            total, parts = total + (off**2).mean(), parts + 1
        return total / parts
