"""The class-conditional MMD terms of the root's path and of the pose (model_runtime.train.class_mmd)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from model_runtime.train.class_mmd import (  # noqa: E402
    FlightMMDTerm,
    HeightMMDTerm,
    LimbMMDTerm,
    PathMMDTerm,
    PoseMMDTerm,
    SpeedMMDTerm,
    TurnMMDTerm,
    root_path,
)

ROOT = dict(root_mean=[0.0, 0.0, 0.5], root_scale=[0.1, 0.1, 0.2])


def _windows(n=240, classes=3, t=16, v=4, seed=0):
    """Bone-space windows whose root travels at a steady speed per window, spread 50 % within a
    class, forward or back; class k travels (k + 1) times as far as class 0."""
    g = torch.Generator().manual_seed(seed)
    y = torch.arange(n) % classes
    x = 0.1 * torch.randn(n, 3, t, v, generator=g)
    speed = (y.float() + 1.0) * (1.0 + 0.5 * torch.randn(n, generator=g))
    x[:, 0, :, 0] = 0.2 * torch.randn(n, 1, generator=g)
    x[:, 1, :, 0] = speed[:, None]
    x[:, 2, :, 0] = 0.1 * torch.randn(n, 1, generator=g)
    return x, y


def test_root_path_is_the_cumulative_step_in_metres():
    x, _ = _windows(n=6)
    p = root_path(x, torch.tensor(ROOT["root_mean"]), torch.tensor(ROOT["root_scale"]))
    p = p.reshape(6, 3, 16)
    assert torch.all(p[:, :2, 0] == 0)
    np.testing.assert_allclose(p[:, 1, -1], 0.1 * x[:, 1, 1:, 0].sum(1), rtol=1e-5)
    np.testing.assert_allclose(p[:, 2], 0.5 + 0.2 * x[:, 2, :, 0], rtol=1e-5)


def test_real_windows_score_near_0_and_a_collapsed_class_does_not():
    x, y = _windows()
    term = PathMMDTerm(x, y, 3, generator=torch.Generator().manual_seed(1), **ROOT)
    held, hy = _windows(n=96, seed=2)  # more windows of the same distribution
    real = np.mean([term(held, hy).item() for _ in range(20)])
    collapsed = held.clone()  # every window of a class travels its class's mean path
    for c in range(3):
        collapsed[hy == c, :3, :, 0] = held[hy == c, :3, :, 0].mean(0)
    fake = np.mean([term(collapsed, hy).item() for _ in range(20)])
    assert abs(real) < 0.03 and fake > 0.4


def test_its_gradient_spreads_a_collapsed_class():
    x, y = _windows()
    term = PathMMDTerm(x, y, 3, generator=torch.Generator().manual_seed(3), **ROOT)
    start = x[:96].clone()
    for c in range(3):
        start[y[:96] == c, :3, :, 0] = x[:96][y[:96] == c, :3, :, 0].mean(0)
    start += 0.01 * torch.randn(start.shape, generator=torch.Generator().manual_seed(4))
    fake = start.clone().requires_grad_(True)
    opt = torch.optim.Adam([fake], lr=0.02)
    for _ in range(300):
        opt.zero_grad()
        loss = term(fake, y[:96])
        assert torch.isfinite(loss)
        loss.backward()
        opt.step()
    spread = lambda a: a[y[:96] == 1, 1, :, 0].mean(1).std().item()  # noqa: E731
    assert spread(start) < 0.1 * spread(x[:96])
    assert spread(fake.detach()) > 0.5 * spread(x[:96])


def test_a_class_with_one_fake_window_is_left_out_and_bad_input_is_named():
    x, y = _windows()
    term = PathMMDTerm(x, y, 3, **ROOT)
    assert term(x[:3], y[:3]).item() == 0.0  # one window of each class: no pair
    with pytest.raises(ValueError, match="class 3 has 0"):
        PathMMDTerm(x, y, 4, **ROOT)
    with pytest.raises(ValueError, match=r"C >= 3"):
        PathMMDTerm(x[:, :2], y, 3, **ROOT)


def test_the_option_needs_a_root_velocity_and_the_trainer_logs_it(tmp_path):
    from model_runtime.train import Trainer, TrainOptions

    with pytest.raises(ValueError, match="path_mmd_weight needs root_velocity"):
        TrainOptions(path_mmd_weight=1.0)
    from model_support import tiny_trainer_setup

    data, kw = tiny_trainer_setup(tmp_path)
    opts = TrainOptions(**kw, batch=8, output="bones", root_velocity=True, path_mmd_weight=1.0,
                        motion_weight=1.0, motion_spread=True)  # fmt: skip
    tr = Trainer(opts, data=data, log=lambda *a: None)
    assert tr.motion_term.spread and tr.path_term.widths.shape == (2, 3)
    rec = tr.g_step()
    assert "path" in rec and np.isfinite(rec["path"]) and np.isfinite(rec["motion"])


# -- the pose about the pelvis, on real CMU windows ----------------------------------------------


@pytest.fixture(scope="module")
def cmu(shared_dir):
    from model_support import cmu_bone_windows

    return cmu_bone_windows(shared_dir)


def test_the_pose_feature_is_each_joints_offset_from_the_pelvis(cmu):
    x, joints = cmu["x"], cmu["joints"]
    term = PoseMMDTerm(x, cmu["y"], 2, cmu["parents"], cmu["lengths"])
    f = term.features(x).reshape(len(x), 3, 32, 24).numpy()
    want = (joints[:, :, 1:] - joints[:, :, :1]).transpose(0, 3, 1, 2)  # (N, 3, T, V - 1)
    assert np.abs(f - want).max() < 0.03  # the canonical lengths, not each clip's own
    assert np.median(np.abs(f - want)) < 0.005


def test_a_held_out_clip_scores_low_and_swapped_or_frozen_poses_do_not(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    term = PoseMMDTerm(x[~held], y[~held], 2, cmu["parents"], cmu["lengths"],
                       generator=torch.Generator().manual_seed(5))  # fmt: skip
    h, hy = x[held], y[held]
    assert (hy == 0).sum() >= 8 and (hy == 1).sum() >= 8
    score = lambda a, b: np.mean([term(a, b).item() for _ in range(10)])  # noqa: E731
    frozen = h.clone()
    frozen[:, :, :, 1:] = h[:, :, :1, 1:]  # each window holds its first frame's pose
    real, swapped, still = score(h, hy), score(h, 1 - hy), score(frozen, hy)
    assert abs(real) < 0.2  # another clip of the class: near the real-vs-real floor
    assert swapped > 3 * abs(real) + 0.2  # a walk's poses called dribbling
    assert still > abs(real) + 0.1  # the right poses without their motion


def test_the_pose_term_names_bad_input_and_the_trainer_logs_it(tmp_path, cmu):

    x, y, parents, lengths = cmu["x"], cmu["y"], cmu["parents"], cmu["lengths"]
    with pytest.raises(ValueError, match=r"\(N, 3, T, V\)"):
        PoseMMDTerm(x[:, :2], y, 2, parents, lengths)
    with pytest.raises(ValueError, match="24 / 25 entries for 25 slots"):
        PoseMMDTerm(x, y, 2, parents[:24], lengths)
    _the_trainer_logs(tmp_path, "pose")


def _sides():
    from model_runtime.skeletons import get_skeleton

    names = get_skeleton("ntu25").joint_names
    return tuple(names.index(n) for n in ("HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight"))


def _heading(joints):
    """``(N, T)`` radians: the horizontal direction of the hips' and shoulders' left-right line."""
    hl, hr, sl, sr = _sides()
    v = joints[:, :, hr] - joints[:, :, hl] + joints[:, :, sr] - joints[:, :, sl]
    return np.arctan2(v[..., 1], v[..., 0])


def test_the_turn_feature_is_the_turn_of_the_hips_and_shoulders_since_frame_0(cmu):
    x, joints = cmu["x"], cmu["joints"]
    term = TurnMMDTerm(x, cmu["y"], 2, cmu["parents"], cmu["lengths"], _sides())
    f = term.features(x).reshape(len(x), 2, 32).numpy()
    heading = _heading(joints)
    want = heading - heading[:, :1]  # the angle turned since the first frame
    assert np.allclose(np.hypot(f[:, 0], f[:, 1]), 1.0, atol=1e-5)
    err = np.abs(np.angle(np.exp(1j * (np.arctan2(f[:, 1], f[:, 0]) - want))))
    assert np.degrees(np.median(err)) < 1.0 and np.degrees(err.max()) < 10.0


def test_a_held_out_clip_scores_low_and_windows_that_do_not_turn_do_not(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    term = TurnMMDTerm(x[~held], y[~held], 2, cmu["parents"], cmu["lengths"], _sides(),
                       generator=torch.Generator().manual_seed(5))  # fmt: skip
    turn = np.degrees(np.abs(np.unwrap(_heading(cmu["joints"]), axis=1)[:, -1]
                             - _heading(cmu["joints"])[:, 0]))  # fmt: skip
    dribble = (y == 1).numpy()
    assert np.median(turn[dribble]) > 3 * np.median(turn[~dribble])  # dribbles turn, walks not
    h, hy = x[held], y[held]
    # each frame's bone directions turned back about Z to the window's first heading: the same
    # poses and path, without the turn
    a = torch.from_numpy(_heading(cmu["joints"][held.numpy()]))
    a = a - a[:, :1]
    c, s_ = torch.cos(-a)[:, None, :, None], torch.sin(-a)[:, None, :, None]
    still = h.clone()
    dx, dy = h[:, 0:1, :, 1:], h[:, 1:2, :, 1:]
    still[:, 0:1, :, 1:] = c * dx - s_ * dy
    still[:, 1:2, :, 1:] = s_ * dx + c * dy
    score = lambda a, b: np.mean([term(a, b).item() for _ in range(10)])  # noqa: E731
    d = hy == 1
    real, stopped = score(h[d], hy[d]), score(still[d], hy[d])
    assert abs(real) < 0.15  # another dribble: near the real-vs-real floor
    assert stopped > abs(real) + 0.1  # the same dribble, never turning
    assert score(h[~d], 1 - hy[~d]) > abs(real) + 0.1  # a walk's heading called dribbling


def _height_term(w, held=None, kind=None, **kw):
    keep = slice(None) if held is None else ~held
    return (kind or HeightMMDTerm)(w["x"][keep], w["y"][keep], 2, w["parents"], w["lengths"],
                                   w["root_mean"], w["root_scale"], **kw)  # fmt: skip


def test_the_height_feature_is_the_lowest_joints_and_the_pelvis_height(shared_dir, cmu):
    from model_support import cmu_bone_windows

    z = cmu["joints"][..., 2]  # (N, T, V) m
    want = np.concatenate([z.min(axis=2), z[:, :, 0]], axis=1)  # (N, 2T)
    assert np.ptp(z[:, :, 0]) > 0.08  # the pelvis bobs: a feature that is not just a constant
    pelvis_root = cmu_bone_windows(shared_dir, clearance=False)  # the root slot: the pelvis
    for w, clearance in ((cmu, True), (pelvis_root, False)):
        f = _height_term(w, clearance=clearance).features(w["x"]).numpy()
        assert np.abs(f - want).max() < 0.03  # the canonical bone lengths, not each clip's own
        assert np.median(np.abs(f - want)) < 0.005
    with pytest.raises(ValueError, match=r"\(N, 3, T, V\)"):
        HeightMMDTerm(cmu["x"][:, :2], cmu["y"], 2, cmu["parents"], cmu["lengths"],
                      cmu["root_mean"], cmu["root_scale"], True)  # fmt: skip


def test_a_held_out_clip_scores_low_and_a_lifted_or_mislabelled_one_does_not(cmu):
    held = cmu["held"]
    term = _height_term(cmu, held, clearance=True, generator=torch.Generator().manual_seed(5))
    h, hy = cmu["x"][held], cmu["y"][held]
    walk = hy == 0
    lifted = h.clone()  # the same poses, 0.1 m off the floor throughout
    lifted[:, 2, :, 0] += 0.1 / float(cmu["root_scale"][2])
    score = lambda a, b: np.mean([term(a, b).item() for _ in range(10)])  # noqa: E731
    assert abs(score(h[~walk], hy[~walk])) < 0.15  # another dribble: near the floor
    # another walker's heights are further (the pelvis higher or lower by a few cm over 32
    # frames), but nearer than the same walk lifted or called dribbling
    real = score(h[walk], hy[walk])
    assert score(lifted[walk], hy[walk]) > 4 * real
    assert score(h[walk], 1 - hy[walk]) > 2 * real


def _hops(w, seed=0, height=0.3):
    """``w``'s windows lifted off the floor by a hop of ``height`` m (8 frames, a triangle) at a
    frame drawn per window: the same bodies taking off at different frames."""
    x = w["x"].clone()
    t = np.arange(x.shape[2])
    for i, at in enumerate(np.random.default_rng(seed).integers(4, x.shape[2] - 4, len(x))):
        lift = height * np.clip(1 - np.abs(t - at) / 4.0, 0, None)  # m
        x[i, 2, :, 0] += torch.from_numpy(lift / float(w["root_scale"][2])).float()
    return x


def test_the_flight_feature_is_the_sorted_heights_the_same_whatever_the_frames(cmu):
    z = cmu["joints"][..., 2]  # (N, T, V) m
    want = np.concatenate([np.sort(z.min(axis=2), axis=1), np.sort(z[:, :, 0], axis=1)], axis=1)
    term = _height_term(cmu, kind=FlightMMDTerm, clearance=True)
    f = term.features(cmu["x"])
    assert np.abs(f.numpy() - want).max() < 0.03  # as the height feature: canonical lengths
    assert (torch.diff(f.reshape(len(f), 2, -1), dim=2) >= 0).all()  # each height sorted
    later = torch.roll(cmu["x"], 7, dims=2)  # the same frames in another order
    assert torch.equal(term.features(later), f) and torch.equal(term.features(cmu["x"].flip(2)), f)
    frames = _height_term(cmu, clearance=True).features
    assert (frames(later) - frames(cmu["x"])).abs().max() > 0.05  # frame by frame: not the same


def test_hops_at_other_frames_score_low_and_windows_that_stay_down_do_not(cmu):
    held, hops = cmu["held"], _hops(cmu)
    real = dict(cmu, x=hops)  # the real windows hop, each at its own frame
    term = _height_term(real, held, kind=FlightMMDTerm, clearance=True,
                        generator=torch.Generator().manual_seed(5))  # fmt: skip
    score = lambda a: np.mean([term(a, cmu["y"][held]).item() for _ in range(10)])  # noqa: E731
    other = score(_hops(cmu, seed=1)[held])  # the held-out clips hopping at other frames
    assert other < 0.6
    assert score(cmu["x"][held]) > 4 * other  # the same clips never leaving the floor
    assert score(_hops(cmu, seed=1, height=0.1)[held]) > 2 * other  # a third of the height


def test_the_speed_feature_is_each_joints_mean_speed_about_the_pelvis(cmu):
    x, joints = cmu["x"], cmu["joints"]
    term = SpeedMMDTerm(x, cmu["y"], 2, cmu["parents"], cmu["lengths"])
    f = term.features(x).numpy()  # (N, V - 1) m a frame
    about = joints[:, :, 1:] - joints[:, :, :1]
    want = np.linalg.norm(np.diff(about, axis=1), axis=-1).mean(axis=1)
    assert f.shape == want.shape and want.max() > 0.02  # limbs that move: not a constant
    assert np.abs(f - want).max() < 0.001  # the canonical lengths, not each clip's own
    assert np.median(np.abs(f - want)) < 0.0001
    still = x[:4].clone()
    still[:, :, :, 1:] = still[:, :, :1, 1:]
    still.requires_grad_(True)
    (grad,) = torch.autograd.grad(term.features(still).sum(), still)
    assert torch.isfinite(grad).all()  # a still joint: finite, where a plain norm's is not


def test_a_held_out_clip_scores_low_and_slowed_or_mislabelled_limbs_do_not(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    term = SpeedMMDTerm(x[~held], y[~held], 2, cmu["parents"], cmu["lengths"],
                        generator=torch.Generator().manual_seed(5))  # fmt: skip
    h, hy = x[held], y[held]
    # each window played at half speed: its first half's poses, every frame held twice
    slow = h[:, :, torch.arange(h.shape[2]) // 2]
    score = lambda a, b: np.mean([term(a, b).item() for _ in range(10)])  # noqa: E731
    real = score(h, hy)  # another clip of the class: another person's pace, 0.44 measured
    assert abs(real) < 0.6
    assert score(slow, hy) > 2 * abs(real) + 0.2  # the same poses, the limbs at half speed
    assert score(h, 1 - hy) > 2 * abs(real) + 0.2  # a walk's stepping called dribbling


def test_the_speed_term_needs_a_bone_output_and_the_trainer_logs_it(tmp_path):
    _the_trainer_logs(tmp_path, "speed")


LIMBS = (6, 10, 14, 18)  # WristLeft, WristRight, AnkleLeft, AnkleRight


def test_the_limb_feature_is_the_wrists_and_ankles_pace_and_swing_in_real_spreads(cmu):
    x, joints = cmu["x"], cmu["joints"]
    term = LimbMMDTerm(x, cmu["y"], 2, cmu["parents"], cmu["lengths"], LIMBS)
    about = (joints[:, :, 1:] - joints[:, :, :1])[:, :, [j - 1 for j in LIMBS]]  # (N, T, J, 3)
    speed = np.linalg.norm(np.diff(about, axis=1), axis=-1).mean(axis=1)
    spread = np.sqrt(about.var(axis=1).sum(axis=-1))
    raw = np.concatenate([speed, spread], axis=1)  # (N, 2 J) m a frame, m
    assert speed.max() > 0.02 and spread.max() > 0.1  # limbs that move and swing
    scale = term.scale.numpy()
    # each number in units of its spread over every real window: ~1 after scaling
    assert np.allclose(scale, raw.std(axis=0), rtol=0.1)
    f = term.features(x).numpy()
    assert np.allclose(f.std(axis=0, ddof=1), 1.0, atol=1e-4)
    # the canonical bone lengths, not each clip's own: within a few mm
    assert np.median(np.abs(f * scale - raw)) < 0.002 and np.abs(f * scale - raw).max() < 0.03
    still = x[:4].clone()
    still[:, :, :, 1:] = still[:, :, :1, 1:]
    still.requires_grad_(True)
    (grad,) = torch.autograd.grad(term.features(still).sum(), still)
    assert torch.isfinite(grad).all()  # a still limb: a finite gradient for speed and spread


def test_limbs_at_half_speed_or_half_swing_score_high_and_a_held_out_clip_low(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    term = LimbMMDTerm(x[~held], y[~held], 2, cmu["parents"], cmu["lengths"], LIMBS,
                       generator=torch.Generator().manual_seed(5))  # fmt: skip
    h, hy = x[held], y[held]
    score = lambda a, b: np.mean([term(a, b).item() for _ in range(10)])  # noqa: E731
    slow = h[:, :, torch.arange(h.shape[2]) // 2]  # the first half's poses, each held twice
    # half the swing: every bone direction pulled half-way to its mean over the window
    body = h[:, :3, :, 1:]
    small = h.clone()
    mean = body.mean(2, keepdim=True)
    half = 0.5 * (body + mean)
    small[:, :3, :, 1:] = half / half.norm(dim=1, keepdim=True)
    real = score(h, hy)  # another clip of the class: 0.48 measured
    assert abs(real) < 0.6
    assert score(slow, hy) > 2 * abs(real) + 0.2  # 1.64 measured
    assert score(small, hy) > 2 * abs(real) + 0.2
    # a walk's swing called dribbling: 2.1x measured, nearer than the pose's, as a dribble's
    # hands and a walk's feet both swing
    assert score(h, 1 - hy) > 1.5 * abs(real) + 0.2


def test_the_limb_term_names_bad_joints_and_the_trainer_logs_it(tmp_path, cmu):
    x, y = cmu["x"], cmu["y"]
    with pytest.raises(ValueError, match="limb joints: expected slots 1..24"):
        LimbMMDTerm(x, y, 2, cmu["parents"], cmu["lengths"], (0, 6))
    with pytest.raises(ValueError, match="limb joints"):
        LimbMMDTerm(x, y, 2, cmu["parents"], cmu["lengths"], ())
    _the_trainer_logs(tmp_path, "limb")


def _the_trainer_logs(tmp_path, key):
    """The ``key`` term (pose, turn, height, flight, speed, limb) needs a bone output and a weight >= 0; with one, the
    trainer builds it and logs its value."""
    from model_support import tiny_trainer_setup

    from model_runtime.train import Trainer, TrainOptions

    option = f"{key}_mmd_weight"
    with pytest.raises(ValueError, match=f"{option} is for output 'bones'"):
        TrainOptions(**{option: 1.0})
    with pytest.raises(ValueError, match=f"{option}: expected >= 0"):
        TrainOptions(**{option: -1.0}, output="bones")
    data, kw = tiny_trainer_setup(tmp_path)
    opts = TrainOptions(**kw, batch=8, output="bones", root_velocity=True, **{option: 1.0})
    tr = Trainer(opts, data=data, log=lambda *a: None)
    assert getattr(tr, f"{key}_term").widths.shape == (2, 3)
    rec = tr.g_step()
    assert key in rec and np.isfinite(rec[key])


def test_the_turn_term_needs_a_bone_output_and_the_trainer_logs_it(tmp_path):
    _the_trainer_logs(tmp_path, "turn")


def test_the_height_term_needs_a_bone_output_and_the_trainer_logs_it(tmp_path):
    _the_trainer_logs(tmp_path, "height")


def test_the_flight_term_needs_a_bone_output_and_the_trainer_logs_it(tmp_path):
    _the_trainer_logs(tmp_path, "flight")
