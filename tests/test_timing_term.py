"""The timing term of the generator loss (model_runtime.train.timing_term), on real CMU windows."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from model_runtime.motion_head import ancestor_matrix  # noqa: E402
from model_runtime.train.metrics.kinematics import timing_lock  # noqa: E402
from model_runtime.train.timing_term import TimingTerm  # noqa: E402


@pytest.fixture(scope="module")
def cmu(shared_dir):
    from model_support import cmu_bone_windows

    return cmu_bone_windows(shared_dir)


def _joints(x, cmu):
    """Pelvis-relative joints ``(N, T, V, 3)`` of bone-space windows, by forward kinematics."""
    reach = ancestor_matrix(cmu["parents"]) * np.asarray(cmu["lengths"])[None, :]
    return np.einsum("nctu,vu->ntvc", x.detach().numpy().astype(np.float64), reach)


def _in_step(x, n, seed=0):
    """``n`` copies of one window each, plus a little noise on the directions: every draw of a
    class moves at the same frames."""
    g = torch.Generator().manual_seed(seed)
    out = x[:1].repeat(n, 1, 1, 1) + 0.02 * torch.randn(n, *x.shape[1:], generator=g)
    d = out[..., 1:]
    out[..., 1:] = d / d.norm(dim=1, keepdim=True)
    return out


def test_real_windows_cost_near_0_and_draws_in_step_cost_their_lock(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    walks = x[~held & (y == 0)]
    term = TimingTerm(walks, torch.zeros(len(walks), dtype=torch.long), 1, cmu["parents"],
                      cmu["lengths"])  # fmt: skip
    other = x[held & (y == 0)]  # a walk the term has not seen, at every phase of its steps
    lab = torch.zeros(len(other), dtype=torch.long)
    real = term(other, lab).item()
    locked = _in_step(other, len(other))
    cost = term(locked, lab).item()
    lock = timing_lock(_joints(locked, cmu), lab.numpy())
    assert abs(real) < 0.15
    assert lock > 0.5 and cost > 0.5 * lock and cost > 3 * abs(real)


def test_its_gradient_unlocks_the_timing_without_narrowing_the_class(cmu):
    x, y, held = cmu["x"], cmu["y"], cmu["held"]
    walks = x[~held & (y == 0)]
    lab = torch.zeros(48, dtype=torch.long)
    term = TimingTerm(walks, lab[:1].expand(len(walks)), 1, cmu["parents"], cmu["lengths"])
    # half the draws are one window with a little noise: in step with each other
    start = torch.cat([walks[torch.arange(24) % len(walks)], _in_step(walks, 24, seed=1)])
    param = start.clone().requires_grad_(True)
    opt = torch.optim.Adam([param], lr=0.01)
    for _ in range(200):
        opt.zero_grad()
        d = param[..., 1:]
        fake = torch.cat([param[..., :1], d / d.norm(dim=1, keepdim=True)], dim=3)
        loss = term(fake, lab)
        assert torch.isfinite(loss)
        loss.backward()
        opt.step()
    before = timing_lock(_joints(start, cmu), lab.numpy())
    after = timing_lock(_joints(fake, cmu), lab.numpy())
    spread = lambda j: j.reshape(len(j), -1).std(0).mean()  # noqa: E731
    assert after < 0.5 * before
    assert spread(_joints(fake, cmu)) > 0.9 * spread(_joints(start, cmu))


def test_bad_input_is_named_and_the_trainer_logs_the_term(tmp_path, cmu):
    from model_runtime.train import Trainer, TrainOptions

    x, y, parents, lengths = cmu["x"], cmu["y"], cmu["parents"], cmu["lengths"]
    with pytest.raises(ValueError, match=r"\(N, 3, T, V\)"):
        TimingTerm(x[:, :2], y, 2, parents, lengths)
    with pytest.raises(ValueError, match="no window of class 2"):
        TimingTerm(x, y, 3, parents, lengths)
    assert TimingTerm(x, y, 2, parents, lengths)(x[:2], torch.tensor([0, 1])).item() == 0.0
    with pytest.raises(ValueError, match="timing_weight is for output 'bones'"):
        TrainOptions(timing_weight=1.0)
    from model_support import tiny_trainer_setup

    data, kw = tiny_trainer_setup(tmp_path)
    opts = TrainOptions(**kw, batch=8, output="bones", root_velocity=True, timing_weight=1.0)
    tr = Trainer(opts, data=data, log=lambda *a: None)
    rec = tr.g_step()
    assert "timing" in rec and np.isfinite(rec["timing"])


def test_the_trainer_scores_the_draws_before_the_mirror_coin(tmp_path):
    """With ``--mirror-draws`` the timing term sees G's draws as drawn: the coin turns a step of
    the left foot at the same frames in every draw into two groups that cancel in the mean."""
    from train_support import opts

    from model_runtime.train import Trainer

    tr = Trainer(opts(tmp_path, output="bones", mirror_draws=True, timing_weight=1.0),
                 log=lambda *_: None)  # fmt: skip
    term = tr.timing_term
    torch.manual_seed(11)
    _, y = tr._batch()
    z = torch.randn(y.shape[0], tr.latent)
    with torch.no_grad():
        drawn = tr.G(z, y)
        mirrored = tr.fakes(z, y)
    as_drawn, as_mirrored = term(drawn, y).item(), term(mirrored, y).item()
    assert abs(as_drawn - as_mirrored) > 1e-3  # the coin changes what the term would see
    torch.manual_seed(11)
    assert tr.g_step()["timing"] == pytest.approx(as_drawn, rel=1e-5, abs=1e-7)
