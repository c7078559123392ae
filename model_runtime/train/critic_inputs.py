"""Velocity features for the critic (``TrainOptions.critic_velocity``).

The Kinetic-GAN critic sees a window's frames as they are; jitter, sliding and a body that moves
too fast or too slowly show in it only through its temporal convolutions. With this option it
also sees each frame's change from the frame before, as extra input channels::

    x (N, C, T, V) -> [x, dx] (N, 2C, T, V),  dx_t = x_t - x_{t-1},  dx_0 = 0

In the bone output space the root slot already holds per-frame steps, so its ``dx`` is the
root's acceleration, and the bone slots' ``dx`` their angular velocity.

A critic of another run (``--init-from``) is widened without changing what it computes: the
weights of the new channels start at zero (:func:`widen_critic_state`), so the critic scores
every window as before and learns to use the velocities from there.
"""

from __future__ import annotations

import torch


def with_velocity(x: torch.Tensor) -> torch.Tensor:
    """``(N, C, T, V) -> (N, 2C, T, V)``: the frames, then their change from the frame before."""
    dx = torch.diff(x, dim=2, prepend=x[:, :, :1])
    return torch.cat((x, dx), dim=1)


class VelocityCritic:
    """A critic callable (``FastCritic`` or D) that is given :func:`with_velocity` of its input."""

    def __init__(self, base):
        self.base = base

    def __call__(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return self.base(with_velocity(x), labels)

    def features(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return self.base.features(with_velocity(x), labels)


#: The one parameter of the Kinetic-GAN critic that reads the input channels (block 0 has no
#: residual convolution); its input axis is ``[label embedding (K), channels (C)]``.
FIRST_INPUT = "st_gcn_networks.0.gcn.conv.weight"


def widen_critic_state(state: dict, D: torch.nn.Module) -> dict:
    """``state`` (a critic's ``state_dict`` without velocity inputs) for ``D``, which has them:
    the first block's input weights are kept for the label and frame channels and are zero for
    the velocity channels. Anything else that does not fit is left for ``load_state_dict`` to
    report."""
    want = D.state_dict()[FIRST_INPUT]
    have = state.get(FIRST_INPUT)
    if have is None or have.shape == want.shape:
        return state
    c = D.cfg.channels  # the frame channels; as many velocity channels follow them
    if (
        have.dim() != want.dim()
        or have.shape[0] != want.shape[0]
        or have.shape[1] + c != want.shape[1]
        or have.shape[2:] != want.shape[2:]
    ):
        return state
    wide = torch.zeros_like(want)
    wide[:, : have.shape[1]] = have
    return {**state, FIRST_INPUT: wide}
