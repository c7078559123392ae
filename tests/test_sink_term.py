"""The floor term of the generator loss (model_runtime.train.sink_term), on real CMU windows."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from model_runtime import quality  # noqa: E402
from model_runtime.motion_head import canonical_body, joints_to_bones  # noqa: E402
from model_runtime.skeletons import get_skeleton  # noqa: E402
from model_runtime.train.sink_term import SinkTerm  # noqa: E402

PARENTS = get_skeleton("ntu25").parents


@pytest.fixture(scope="module")
def real(shared_dir):
    from model_runtime.data.cmu import clip_to_ntu25

    root = shared_dir / "data" / "cmu_daz_bvh" / "bvh"
    clips = [("02", "02_01"), ("02", "02_04"), ("13", "13_33")]  # walk, jump, climb
    windows = [clip_to_ntu25(root / s / f"{c}.bvh.xz", 120.0, 30.0)[10:42] for s, c in clips]
    joints = np.stack(windows)  # (3, 32, 25, 3) metres
    body = canonical_body(joints, PARENTS, True, True)
    x = joints_to_bones(joints, PARENTS, body["root_mean"], body["root_scale"], True, True)
    return joints, torch.from_numpy(x), body


def _sink(joints, frame=12):
    out = joints.copy()
    pz = out[:, frame:, 0:1, 2]
    out[:, frame:, :, 2] = np.maximum(out[:, frame:, :, 2], pz - 0.05)
    return out


def test_heights_are_the_pelvis_above_the_lowest_joint(real):
    joints, x, body = real
    term = SinkTerm(x, torch.arange(3), 3, PARENTS, body["bone_lengths"])
    h = term.heights(x).numpy()
    want = joints[:, :, 0, 2] - joints[..., 2].min(axis=2)
    # the canonical lengths are medians, so FK of the unit directions is within millimetres
    np.testing.assert_allclose(h, want, atol=0.01)
    assert [s.metres for s in quality.sink(joints)] == pytest.approx(want.min(1), abs=1e-9)


def test_real_windows_cost_nothing_and_a_sunk_body_does(real):
    joints, x, body = real
    y = torch.arange(3)
    term = SinkTerm(x, y, 3, PARENTS, body["bone_lengths"])
    assert term(x, y).item() == 0.0
    sunk = _sink(joints)
    xs = torch.from_numpy(joints_to_bones(sunk, PARENTS, body["root_mean"], body["root_scale"],
                                          True, True))  # fmt: skip
    assert term(xs, y).item() > 10.0  # 0.5-0.9 m short of the floor over 20 of 32 frames


def test_its_gradient_stands_a_sunk_body_up(real):
    joints, x, body = real
    y = torch.arange(3)
    term = SinkTerm(x, y, 3, PARENTS, body["bone_lengths"])
    xs = joints_to_bones(_sink(joints), PARENTS, body["root_mean"], body["root_scale"], True, True)
    fake = torch.from_numpy(xs).clone().requires_grad_(True)
    opt = torch.optim.Adam([fake], lr=0.01)
    for _ in range(300):
        opt.zero_grad()
        d = fake[..., 1:] / fake[..., 1:].norm(dim=1, keepdim=True)  # unit bones, as G's head
        loss = term(torch.cat([fake[..., :1], d], 3), y)
        loss.backward()
        opt.step()
    d = fake.detach()[..., 1:] / fake.detach()[..., 1:].norm(dim=1, keepdim=True)
    h = term.heights(torch.cat([fake.detach()[..., :1], d], 3))
    assert loss.item() < 0.01 and (h.amin(1) >= term.floor - 0.02).all()


def test_bad_input_and_options_are_named(real):
    from model_runtime.train import TrainOptions

    _, x, body = real
    with pytest.raises(ValueError, match="no window of class 3"):
        SinkTerm(x, torch.arange(3), 4, PARENTS, body["bone_lengths"])
    with pytest.raises(ValueError, match="24 / 25 entries for 25 slots"):
        SinkTerm(x, torch.arange(3), 3, PARENTS[:24], body["bone_lengths"])
    with pytest.raises(ValueError, match="sink_weight is for output 'bones'"):
        TrainOptions(sink_weight=1.0)


def test_the_trainer_logs_the_term(tmp_path, real):
    from model_runtime.train import Trainer, TrainOptions

    joints, _, _ = real
    x = np.concatenate([joints] * 4)  # (12, 32, 25, 3) metres -> the data's (N, C, T, V)
    data = {
        "x": (x.transpose(0, 3, 1, 2) / 2.0).astype(np.float32), "y": np.arange(12) % 3,
        "class_names": ["walk", "jump", "climb"], "norm_min": -2.0, "norm_max": 2.0,
        "fps": 30.0, "name": "tiny",
    }  # fmt: skip
    opts = TrainOptions(out=str(tmp_path), steps=10, batch=6, n_critic=2, threads=1,
                        widths=(16, 8, 8, 8, 8), d_widths=(4, 4, 8, 8, 8, 8), latent_dim=16,
                        ckpt_every=0, sample_every=0, log_every=1, output="bones",
                        root_velocity=True, root_clearance=True, sink_weight=1.0)  # fmt: skip
    tr = Trainer(opts, data=data, log=lambda *a: None)
    assert tr.sink_term.floor.shape == (3,) and (tr.sink_term.floor > 0.3).all()
    rec = tr.g_step()
    assert "sink" in rec and np.isfinite(rec["sink"]) and rec["sink"] >= 0
