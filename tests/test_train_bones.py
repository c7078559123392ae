"""The bone-length term of the generator loss: zero on rigid motion, the exact value for a known
stretch, lengths in metres under per-axis normalisation, and a trainer that uses it keeps the
generator's bones closer to the real lengths than the paper's loss alone."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from train_support import opts  # noqa: E402

from model_runtime.skeletons import NTU25  # noqa: E402
from model_runtime.train import Trainer, TrainOptions  # noqa: E402
from model_runtime.train.bones import BoneLengthTerm  # noqa: E402


def rigid_clips(n=6, t=20, seed=0) -> np.ndarray:
    """(N, T, V, 3) metres: one random body, turned about Z and moved over time."""
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-0.5, 0.5, (25, 3))
    out = np.empty((n, t, 25, 3))
    for i in range(n):
        for f in range(t):
            a = 0.1 * f + i
            rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
            out[i, f] = pose @ rot.T + np.array([0.05 * f, 0.0, 0.01 * i])
    return out


def normalise(m: np.ndarray, lo, hi) -> torch.Tensor:
    """(N, T, V, 3) metres -> (N, C, T, V) in [-1, 1] for the range ``lo``..``hi`` (per axis)."""
    x = (m - np.asarray(lo)) / (np.asarray(hi) - np.asarray(lo)) * 2.0 - 1.0
    return torch.from_numpy(x.transpose(0, 3, 1, 2).astype(np.float32))


def test_rigid_motion_scores_zero_and_a_known_stretch_scores_its_square():
    m = rigid_clips()
    x = normalise(m, -3.0, 3.0)
    term = BoneLengthTerm(x, NTU25.parents, [-3.0], [3.0])
    assert term(x).item() < 1e-8
    # the left hand tip (a leaf) 20 % farther from the hand: one bone of 24 is 1.2x its length
    tip, hand = 21, NTU25.parents[21]
    s = m.copy()
    s[:, :, tip] = m[:, :, hand] + 1.2 * (m[:, :, tip] - m[:, :, hand])
    assert term(normalise(s, -3.0, 3.0)).item() == pytest.approx(0.2**2 / 24, rel=1e-4)


def test_lengths_are_metres_under_a_per_axis_range():
    m = rigid_clips()
    lo, hi = [-1.0, -4.0, 0.0], [1.0, 4.0, 2.5]
    term = BoneLengthTerm(normalise(m, lo, hi), NTU25.parents, lo, hi)
    child = [v for v, p in enumerate(NTU25.parents) if p >= 0]
    want = np.linalg.norm(m[0, 0, child] - m[0, 0, [NTU25.parents[v] for v in child]], axis=-1)
    np.testing.assert_allclose(term.ref.numpy(), want, rtol=1e-5)
    # rigid in metres is rigid after the per-axis scale is undone
    assert term(normalise(m, lo, hi)).item() < 1e-8


def test_a_zero_length_bone_in_the_real_windows_is_named():
    m = rigid_clips()
    m[:, :, 22] = m[:, :, 7]  # ThumbLeft on HandLeft
    with pytest.raises(ValueError, match="ThumbLeft"):
        BoneLengthTerm(normalise(m, -3, 3), NTU25.parents, -3, 3, NTU25.joint_names)


def test_negative_bone_weight_is_refused():
    with pytest.raises(ValueError, match="bone_weight"):
        TrainOptions(bone_weight=-1.0)


def test_the_term_keeps_generated_bones_nearer_the_real_lengths(tmp_path):
    def train(weight: float, sub: str) -> tuple[Trainer, float]:
        tr = Trainer(opts(tmp_path, lr=1e-3, bone_weight=weight, out=str(tmp_path / sub)),
                     log=lambda *_: None)  # fmt: skip
        tr.run(60, progress=False)
        term = tr.bone_term or tr._bone_term()
        with torch.no_grad():
            torch.manual_seed(0)
            fake = tr.G(torch.randn(64, tr.latent), torch.arange(64) % 2)
        return tr, term(fake).item()

    plain, plain_bone = train(0.0, "plain")
    boned, boned_bone = train(10.0, "bone")
    assert plain.bone_term is None
    assert boned_bone < 0.5 * plain_bone
    lines = [json.loads(s) for s in (tmp_path / "bone" / "log.jsonl").read_text().splitlines()]
    logged = [d["bone"] for d in lines if "bone" in d]
    assert len(logged) == 30 and logged[-1] < logged[0]  # one value per G step (n_critic 2)
    assert not any("bone" in s for s in (tmp_path / "plain" / "log.jsonl").read_text().split())
