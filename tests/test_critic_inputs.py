"""Velocity features for the critic (``model_runtime.train.critic_inputs``, ``--critic-velocity``):
the features themselves, a loaded critic widened without changing its scores, and a run that
trains, checkpoints and resumes with them."""

from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from train_support import TINY, opts  # noqa: E402

from model_runtime.config import GeneratorConfig  # noqa: E402
from model_runtime.torch_backend.networks import Discriminator  # noqa: E402
from model_runtime.train import Trainer  # noqa: E402
from model_runtime.train.critic_inputs import (  # noqa: E402
    FIRST_INPUT,
    VelocityCritic,
    widen_critic_state,
    with_velocity,
)
from model_runtime.train.fast_critic import FastCritic  # noqa: E402

QUIET = dict(log=lambda *_: None)


def test_velocity_is_the_change_from_the_frame_before():
    x = torch.randn(2, 3, 6, 25, generator=torch.Generator().manual_seed(0))
    f = with_velocity(x)
    assert f.shape == (2, 6, 6, 25)
    assert torch.equal(f[:, :3], x)
    assert torch.equal(f[:, 3:, 0], torch.zeros(2, 3, 25))  # nothing before the first frame
    assert torch.equal(f[:, 3:, 1:], x[:, :, 1:] - x[:, :, :-1])
    still = x[:, :, :1].expand(2, 3, 6, 25)
    assert torch.count_nonzero(with_velocity(still)[:, 3:]) == 0


def _critics(seed=0):
    cfg = GeneratorConfig(n_classes=3, latent_dim=16, t_size=16, mlp_dim=2, channels=3,
                          widths=TINY["widths"], d_widths=TINY["d_widths"])  # fmt: skip
    torch.manual_seed(seed)
    plain = Discriminator(cfg)
    wide = Discriminator(cfg, in_channels=6)
    return plain, wide


def test_a_widened_critic_scores_as_before_and_learns_the_velocities():
    plain, wide = _critics()
    state = widen_critic_state(plain.state_dict(), wide)
    assert state[FIRST_INPUT].shape == wide.state_dict()[FIRST_INPUT].shape
    wide.load_state_dict(state)
    x = torch.randn(5, 3, 16, 25, generator=torch.Generator().manual_seed(1))
    y = torch.tensor([0, 1, 2, 0, 1])
    with torch.no_grad():
        assert torch.allclose(VelocityCritic(FastCritic(wide))(x, y), FastCritic(plain)(x, y),
                              atol=1e-6)  # fmt: skip
        assert torch.allclose(VelocityCritic(wide)(x, y), plain(x, y), atol=1e-6)
    VelocityCritic(FastCritic(wide))(x, y).sum().backward()
    grad = wide.st_gcn_networks[0].gcn.conv.weight.grad
    assert grad[:, 3 + 3 :].abs().max() > 0  # the velocity weights (after K labels, C frames)
    # a state of another shape is left alone, for load_state_dict to report
    other = {**plain.state_dict(), FIRST_INPUT: torch.zeros(4, 2, 1, 1)}
    assert widen_critic_state(other, wide) is other
    fitting = wide.state_dict()  # a state that fits already is returned as it is
    assert widen_critic_state(fitting, wide) is fitting


def test_a_run_with_critic_velocity_starts_from_a_plain_carry_and_resumes(tmp_path):
    from model_runtime.train.export import write_carry_forward

    plain = Trainer(opts(tmp_path), **QUIET)
    plain.run(steps=2, progress=False)
    cf = write_carry_forward(Path(plain.opts.out) / "last.pt", tmp_path / "carry.pt")
    vel = dict(init_from=str(cf), critic_velocity=True)
    a = Trainer(opts(tmp_path, out=str(tmp_path / "a"), **vel), **QUIET)
    x, y = a.x[:6], a.y[:6]
    with torch.no_grad():  # zero velocity weights: the scores of the critic it was loaded from
        assert torch.allclose(a.critic(x, y), plain.critic(x, y), atol=1e-6)
    a.run(steps=8, progress=False)
    w = a.D.st_gcn_networks[0].gcn.conv.weight
    c = a.model_config.channels
    assert w.shape[1] == a.model_config.n_classes + 2 * c
    assert float(w[:, -c:].detach().abs().max()) > 0  # the critic's optimiser trains them
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **vel), **QUIET)
    b.run(steps=4, progress=False)
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **vel), resume=True, **QUIET)
    b.run(steps=8, progress=False)
    for p, q in zip(a.D.state_dict().values(), b.D.state_dict().values()):
        assert torch.equal(p, q)
    for p, q in zip(a.G.state_dict().values(), b.G.state_dict().values()):
        assert torch.equal(p, q)
    with pytest.raises(ValueError, match="a run with --critic-velocity; resume it the same way"):
        Trainer(opts(tmp_path, out=str(tmp_path / "b")), resume=True, **QUIET)
    with pytest.raises(ValueError, match="critic_velocity is for arch 'kinetic'"):
        opts(tmp_path, arch="cgan", critic_velocity=True)
