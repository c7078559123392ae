"""The motion-statistics term of the generator loss (model_runtime.train.motion_term)."""

import math

import pytest

torch = pytest.importorskip("torch")

from model_runtime.train.motion_term import MotionStatsTerm  # noqa: E402


def _windows(n=60, classes=3, t=16, v=5, seed=0):
    """Smooth random windows whose speed grows with the class: class k moves (k + 1) times as
    fast as class 0; slot 0's first two channels are root steps."""
    g = torch.Generator().manual_seed(seed)
    y = torch.arange(n) % classes
    steps = torch.cumsum(torch.randn(n, 3, t, v, generator=g) * 0.01, dim=2)  # smooth speeds
    base = torch.cumsum(steps + 0.03 * torch.randn(n, 3, 1, v, generator=g), dim=2)
    x = base * (y.float() + 1.0)[:, None, None, None]
    return x, y


def test_real_windows_match_themselves_and_a_faster_copy_does_not():
    x, y = _windows()
    term = MotionStatsTerm(x, y, 3, root_mean=[0.0, 0.0, 0.9], root_scale=[0.1, 0.1, 0.3])
    assert term(x, y).item() < 1e-10
    fast = term(x * 2.0, y).item()  # every statistic doubled (the root speed too)
    assert fast == pytest.approx(math.log(2.0) ** 2, rel=0.02)
    swapped = term(x, (y + 1) % 3).item()  # right motion, wrong class
    assert swapped > 0.1


def test_white_noise_raises_the_acceleration_part_more_than_the_speed_part():
    x, y = _windows(seed=1)
    term = MotionStatsTerm(x, y, 3)
    noisy = x + 0.05 * torch.randn(x.shape, generator=torch.Generator().manual_seed(2))
    m1, m2 = (a.mean().item() for a in term.moments(noisy))
    r1, r2 = (a.mean().item() for a in term.moments(x))
    assert m2 / r2 > m1 / r1 > 1.0  # noise is jitter: the second difference grows most
    assert term(noisy, y).item() > 0.05


def test_its_gradient_takes_the_jitter_out():
    x, y = _windows(seed=3)
    term = MotionStatsTerm(x, y, 3)
    noisy = x + 0.05 * torch.randn(x.shape, generator=torch.Generator().manual_seed(4))
    fake = noisy.clone().requires_grad_(True)
    opt = torch.optim.Adam([fake], lr=1e-3)
    start = term(fake, y).item()
    for _ in range(200):
        opt.zero_grad()
        loss = term(fake, y)
        loss.backward()
        opt.step()
    assert loss.item() < 0.1 * start
    acc = lambda a: (a[:, :, 2:] - 2 * a[:, :, 1:-1] + a[:, :, :-2]).abs().mean().item()  # noqa: E731
    assert acc(fake.detach()) < 1.5 * acc(x) and acc(noisy) > 3 * acc(x)


def test_a_class_without_real_windows_is_named():
    x, y = _windows(classes=3)
    with pytest.raises(ValueError, match=r"class\(es\) \[3\]"):
        MotionStatsTerm(x, y, 4)
    with pytest.raises(ValueError, match="T >= 3"):
        MotionStatsTerm(x[:, :, :2], y, 3)


def test_the_trainer_logs_the_term(tmp_path):
    from model_support import tiny_trainer_setup

    from model_runtime.train import Trainer, TrainOptions

    data, kw = tiny_trainer_setup(tmp_path)
    opts = TrainOptions(**kw, batch=4, motion_weight=1.0)
    tr = Trainer(opts, data=data, log=lambda *a: None)
    rec = tr.g_step()
    assert rec["motion"] > 0 and math.isfinite(rec["motion"])


def _ramped(x):
    """``x`` whose frame-to-frame changes grow from 0 to twice their size over the window (the
    same mean change): a window that starts from rest and ends fast."""
    d = x[:, :, 1:] - x[:, :, :-1]
    r = torch.linspace(0.0, 2.0, d.shape[2])[None, None, :, None]
    out = torch.cat([x[:, :, :1], x[:, :, :1] + torch.cumsum(d * r, dim=2)], dim=2)
    out[:, :2, :, 0] = x[:, :2, :, 0] * torch.linspace(0.0, 2.0, x.shape[2])[None, None, :]
    return out


def test_profiles_see_a_window_that_starts_from_rest():
    x, y = _windows(seed=5)
    root = dict(root_mean=[0.0, 0.0, 0.9], root_scale=[0.1, 0.1, 0.3])
    plain = MotionStatsTerm(x, y, 3, **root)
    prof = MotionStatsTerm(x, y, 3, **root, profiles=True)
    assert prof(x, y).item() < 1e-10  # real windows still match themselves
    m = prof.moments(x)
    assert [tuple(a.shape) for a in m] == [(60, 3, 5), (60, 3, 5), (60, 15), (60, 1), (60, 15)]
    ramp = _ramped(x)
    # the mean speed is about the same, so the plain term sees only the ramp's acceleration;
    # frame by frame the motion is 0 at the start and 2x at the end
    assert prof(ramp, y).item() > 3 * plain(ramp, y).item()
    assert prof(ramp, y).item() > 0.2


def test_the_profile_gradient_evens_out_a_window():
    x, y = _windows(seed=6)
    term = MotionStatsTerm(x, y, 3, profiles=True)
    fake = _ramped(x).clone().requires_grad_(True)
    opt = torch.optim.Adam([fake], lr=2e-3)
    for _ in range(600):
        opt.zero_grad()
        loss = term(fake, y)
        loss.backward()
        opt.step()
    d = (fake.detach()[:, :, 1:] - fake.detach()[:, :, :-1]).abs().mean((0, 1, 3))  # (T-1,)
    ramp = (_ramped(x)[:, :, 1:] - _ramped(x)[:, :, :-1]).abs().mean((0, 1, 3))
    assert ramp[:3].mean() < 0.2 * ramp[-3:].mean()  # before: from rest
    assert d[:3].mean() > 0.7 * d[-3:].mean()  # after: steady


def test_profiles_need_the_motion_term():
    from model_runtime.train import TrainOptions

    with pytest.raises(ValueError, match="motion_profiles needs motion_weight"):
        TrainOptions(motion_profiles=True)
    assert TrainOptions(motion_profiles=True, motion_weight=0.5).motion_profiles


def _travelling(n=60, classes=3, t=16, v=5, seed=7):
    """Windows whose root steps are steady within a window and differ between windows of a
    class: window i travels at ``speed_i`` (spread 50 % of the class mean) forward or back."""
    g = torch.Generator().manual_seed(seed)
    x, y = _windows(n, classes, t, v, seed)
    speed = (y.float() + 1.0) * (1.0 + 0.5 * torch.randn(n, generator=g)).abs()
    sign = torch.where(torch.rand(n, generator=g) < 0.5, -1.0, 1.0)
    x[:, 0, :, 0] = 0.0
    x[:, 1, :, 0] = (speed * sign)[:, None]
    return x, y, speed


def test_spread_sees_a_class_that_always_travels_the_same_distance():
    x, y, speed = _travelling()
    root = dict(root_mean=[0.0, 0.0, 0.9], root_scale=[0.1, 0.1, 0.3])
    plain = MotionStatsTerm(x, y, 3, **root)
    spread = MotionStatsTerm(x, y, 3, **root, spread=True)
    assert spread(x, y).item() < 1e-10
    assert [tuple(a.shape) for a in spread.moments(x)][-2:] == [(60, 1), (60, 3)]
    same = x.clone()  # every window travels its class's mean speed, in its own direction
    for c in range(3):
        same[y == c, 1, :, 0] = speed[y == c].mean() * x[y == c, 1, :1, 0].sign()
    assert plain(same, y).item() < 1e-8  # means unchanged: the plain term cannot tell
    assert spread(same, y).item() > 0.01
    with pytest.raises(ValueError, match="root-velocity"):
        MotionStatsTerm(x, y, 3, spread=True)


def test_spread_needs_the_motion_term_and_a_root_velocity():
    from model_runtime.train import TrainOptions

    with pytest.raises(ValueError, match="motion_spread needs"):
        TrainOptions(motion_spread=True, motion_weight=1.0)
    assert TrainOptions(motion_spread=True, motion_weight=1.0, root_velocity=True,
                        output="bones").motion_spread  # fmt: skip


def test_spread_sees_a_class_that_travels_the_wrong_way():
    x, y, _ = _travelling()
    x[:, 1, :, 0] = x[:, 1, :, 0].abs()  # every window travels forward
    term = MotionStatsTerm(x, y, 3, root_mean=[0.0, 0.0, 0.9], root_scale=[0.1, 0.1, 0.3],
                           spread=True)  # fmt: skip
    back = x.clone()
    back[:, 1, :, 0] *= -1.0  # the same speeds and squares, backwards
    assert term(x, y).item() < 1e-10
    # only the signed mean differs, by twice the class's mean travel in units of its RMS travel,
    # on D_y: 1 of the 3 channels of 1 of the 6 parts
    d = 0.1 * x[:, 1, 1:, 0].sum(1)  # metres
    ratio = torch.stack([d[y == c].mean() / d[y == c].pow(2).mean().sqrt() for c in range(3)])
    expected = (4 * ratio**2).mean().item() / 3 / 6
    assert term(back, y).item() == pytest.approx(expected, rel=0.03)
    assert 0.5 < ratio.min() < 1.0  # the windows of a class travel different distances
