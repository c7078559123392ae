"""The WGAN-GP trainer: learning happens, resume is exact (also after SIGTERM), the fast critic
is the authors' discriminator, and pictures are written."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from train_support import opts  # noqa: E402

from model_runtime.train import Trainer, gradient_penalty  # noqa: E402
from model_runtime.train.state import load_train_state  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def state_tensors(tr: Trainer) -> dict:
    out = {f"G.{k}": v for k, v in tr.G.state_dict().items()}
    out.update({f"D.{k}": v for k, v in tr.D.state_dict().items()})
    if tr.G_ema is not None:
        out.update({f"E.{k}": v for k, v in tr.G_ema.state_dict().items()})
    for name, opt in (("oG", tr.optG), ("oD", tr.optD)):
        for pid, st in opt.state_dict()["state"].items():
            for k, v in st.items():
                out[f"{name}.{pid}.{k}"] = v
    return out


def assert_same_state(a: Trainer, b: Trainer, atol=1e-6):
    sa, sb = state_tensors(a), state_tensors(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.allclose(sa[k].float(), sb[k].float(), atol=atol, rtol=1e-5), k


def test_training_reduces_d_loss_and_changes_g(tmp_path):
    # a larger learning rate than the paper's 2e-4: the tiny critic must move within 40 steps
    tr = Trainer(opts(tmp_path, lr=1e-3), log=lambda *_: None)
    g0 = {k: v.clone() for k, v in tr.G.state_dict().items()}
    d_losses = [tr.train_step()["d_loss"] for _ in range(40)]
    # at initialisation the critic's input gradient is ~0, so the penalty dominates (~λ)
    assert d_losses[0] > 5.0
    assert np.mean(d_losses[-5:]) < 0.5 * np.mean(d_losses[:3])
    changed = [
        k
        for k, v in tr.G.state_dict().items()
        if v.dtype.is_floating_point and not torch.equal(v, g0[k])
    ]
    assert "mlp.mlp.0.weight" in changed and "st_gcn_networks.6.tcn.0.weight" in changed
    assert tr.g_steps == 20


def test_resume_is_exact(tmp_path):
    k = 5
    straight = Trainer(opts(tmp_path, out=str(tmp_path / "a"), ema=0.9), log=lambda *_: None)
    straight.run(steps=2 * k, progress=False)
    first = Trainer(opts(tmp_path, out=str(tmp_path / "b"), ema=0.9), log=lambda *_: None)
    first.run(steps=k, progress=False)
    assert load_train_state(tmp_path / "b" / "last.pt")["step"] == k
    second = Trainer(
        opts(tmp_path, out=str(tmp_path / "b"), ema=0.9), resume=True, log=lambda *_: None
    )
    assert second.step == k
    second.run(steps=2 * k, progress=False)
    assert second.step == straight.step == 2 * k
    assert_same_state(straight, second)
    rows = [json.loads(s) for s in (tmp_path / "b" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(1, 2 * k + 1))


def test_resume_after_sigterm_matches_uninterrupted_run(tmp_path):
    total = 40
    o = opts(tmp_path, out=str(tmp_path / "killed"), steps=total, log_every=1)
    cmd = [sys.executable, "-m", "model_runtime.train", "--data", o.data, "--out", o.out,
           "--steps", str(total), "--batch", "8", "--n-critic", "2", "--threads", "1",
           "--sample-every", "0", "--ckpt-every", "1000", "--log-every", "1", "--seed", "3",
           "--widths", "16,16,8,8,8", "--d-widths", "4,8,8,16,16,16", "--latent-dim", "16",
           "--mlp-dim", "2"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    log = Path(o.out) / "log.jsonl"
    deadline = time.time() + 90
    while time.time() < deadline and not (log.exists() and log.read_text().count("\n") >= 3):
        assert proc.poll() is None, proc.stdout.read().decode()
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 0, out
    stopped = load_train_state(Path(o.out) / "last.pt")["step"]
    assert 3 <= stopped < total, out
    resumed = Trainer(o, resume=True, log=lambda *_: None)
    resumed.run(progress=False)
    straight = Trainer(
        opts(tmp_path, out=str(tmp_path / "straight"), steps=total), log=lambda *_: None
    )
    straight.run(progress=False)
    assert_same_state(straight, resumed)


def test_fast_critic_equals_discriminator():
    from model_runtime.config import GeneratorConfig
    from model_runtime.torch_backend.networks import Discriminator
    from model_runtime.train.fast_critic import FastCritic

    torch.manual_seed(0)
    cfg = GeneratorConfig(n_classes=5, t_size=32, d_widths=(6, 8, 12, 16, 20, 24))
    D = Discriminator(cfg)
    with torch.no_grad():
        for p in D.parameters():
            p.add_(0.05 * torch.randn_like(p))
    fast = FastCritic(D)
    x = torch.rand(4, 3, 32, 25) * 2 - 1
    y = torch.tensor([0, 4, 2, 2])
    assert torch.allclose(D(x, y), fast(x, y), atol=1e-6)

    def grads(f):
        pen = gradient_penalty(f, x.clone(), y)
        gs = torch.autograd.grad(pen, list(D.parameters()), allow_unused=True)
        return pen, [torch.zeros_like(p) if g is None else g for g, p in zip(gs, D.parameters())]

    p1, g1 = grads(D)
    p2, g2 = grads(fast)
    assert torch.allclose(p1, p2, rtol=1e-5)
    for a, b in zip(g1, g2):
        assert torch.allclose(a, b, atol=1e-6, rtol=1e-4)


def test_run_writes_log_checkpoint_and_pictures(tmp_path):
    from model_runtime.train.pictures import read_png_size

    tr = Trainer(opts(tmp_path, sample_every=4, steps=8), log=lambda *_: None)
    assert tr.run(progress=False) == "done"
    run = Path(tr.opts.out)
    assert read_png_size(run / "loss.png")[0] > 0
    assert read_png_size(run / "samples_0000004.png") == read_png_size(run / "samples_last.png")
    assert len((run / "log.jsonl").read_text().splitlines()) == 8
    assert load_train_state(run / "last.pt")["step"] == 8


def test_cgan_baseline_trains(tmp_path):
    tr = Trainer(opts(tmp_path, arch="cgan", latent_dim=16), log=lambda *_: None)
    g0 = [p.clone() for p in tr.G.parameters()]
    losses = [tr.train_step()["d_loss"] for _ in range(20)]
    assert np.mean(losses[-5:]) < np.mean(losses[:3])
    assert any(not torch.equal(a, b) for a, b in zip(g0, tr.G.parameters()))
    x = tr.G(torch.randn(3, 16), torch.tensor([0, 1, 1]))
    assert x.shape == (3, 3, 16, 25) and float(x.detach().abs().max()) <= 1.0


def test_carry_forward_file_restarts_training_from_the_same_weights(tmp_path):
    from model_runtime.train.export import write_carry_forward

    tr = Trainer(opts(tmp_path, ema=0.5), log=lambda *_: None)
    tr.run(steps=4, progress=False)
    cf = write_carry_forward(Path(tr.opts.out) / "last.pt", tmp_path / "carry.pt")
    blob = torch.load(cf, map_location="cpu", weights_only=True)
    assert "optG" not in blob and blob["step"] == 4 and "G_ema" in blob
    again = Trainer(
        opts(tmp_path, out=str(tmp_path / "again"), init_from=str(cf)), log=lambda *_: None
    )
    assert again.step == 0
    for a, b in zip(tr.G.state_dict().values(), again.G.state_dict().values()):
        assert torch.equal(a, b)
    for a, b in zip(tr.D.state_dict().values(), again.D.state_dict().values()):
        assert torch.equal(a, b)
    again.run(steps=2, progress=False)
    assert again.step == 2
    # the EMA goes on from the file's average, not from a copy of the raw G
    with_ema = Trainer(
        opts(tmp_path, out=str(tmp_path / "ema"), init_from=str(cf), ema=0.5), log=lambda *_: None
    )
    for a, b in zip(tr.G_ema.state_dict().values(), with_ema.G_ema.state_dict().values()):
        assert torch.equal(a, b)


def test_init_from_g_only_gives_a_wider_critic_a_fresh_start(tmp_path):
    from model_runtime.train.export import write_carry_forward

    tr = Trainer(opts(tmp_path), log=lambda *_: None)
    tr.run(steps=2, progress=False)
    cf = write_carry_forward(Path(tr.opts.out) / "last.pt", tmp_path / "carry.pt")
    wide = dict(out=str(tmp_path / "wide"), init_from=str(cf), d_widths=(8, 8, 16, 16, 32, 32))
    with pytest.raises(ValueError, match=r"carry\.pt: its D does not fit.*--init-parts g"):
        Trainer(opts(tmp_path, **wide), log=lambda *_: None)
    again = Trainer(opts(tmp_path, init_parts="g", **wide), log=lambda *_: None)
    for a, b in zip(tr.G.state_dict().values(), again.G.state_dict().values()):
        assert torch.equal(a, b)
    assert sum(p.numel() for p in again.D.parameters()) > sum(p.numel() for p in tr.D.parameters())
    with pytest.raises(ValueError, match="init_parts"):
        opts(tmp_path, init_parts="d")


def test_d_warmup_trains_only_the_critic_first(tmp_path):
    tr = Trainer(opts(tmp_path, d_warmup=4), log=lambda *_: None)  # n_critic 2
    g0 = [p.clone() for p in tr.G.parameters()]
    d0 = [p.clone() for p in tr.D.parameters()]
    for _ in range(4):
        assert "g_loss" not in tr.train_step()
    assert tr.g_steps == 0 and all(torch.equal(a, b) for a, b in zip(g0, tr.G.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(d0, tr.D.parameters()))
    tr.train_step()
    assert "g_loss" in tr.train_step() and tr.g_steps == 1
    assert any(not torch.equal(a, b) for a, b in zip(g0, tr.G.parameters()))


def test_the_rate_ramps_down_to_0_over_the_last_fraction_and_resumes_on_schedule(tmp_path):
    from model_runtime.train.loop import rampdown_factor
    from model_runtime.train.options import TrainOptions

    assert rampdown_factor(3, 10, 0.0) == 1.0  # off: a constant rate
    assert [rampdown_factor(s, 10, 0.5) for s in (0, 5)] == [1.0, 1.0]  # not yet ramping
    assert rampdown_factor(10, 10, 0.5) == 0.0 and abs(rampdown_factor(15, 20, 0.5) - 0.5) < 1e-12
    with pytest.raises(ValueError, match=r"lr_rampdown: expected in \[0, 1\], got 1.5"):
        TrainOptions(lr_rampdown=1.5)
    kw = dict(lr=1e-3, steps=12, lr_rampdown=0.5, ema=0.9)
    straight = Trainer(opts(tmp_path, out=str(tmp_path / "a"), **kw), log=lambda *_: None)
    rates = [straight.train_step()["lr"] for _ in range(12)]
    assert rates[:7] == [1e-3] * 7  # steps 0..6: the full rate
    assert all(a > b > 0 for a, b in zip(rates[6:], rates[7:]))  # then falling, never 0 in use
    assert rates[-1] < 0.1 * 1e-3 and straight.optG.param_groups[0]["lr"] == rates[-1]
    first = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **kw), log=lambda *_: None)
    first.run(steps=8, progress=False)  # stopped in the ramp; resumed, it goes on down
    second = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **kw), resume=True,
                     log=lambda *_: None)  # fmt: skip
    second.run(steps=12, progress=False)
    assert_same_state(straight, second)


def test_projection_starts_as_the_loaded_critic_learns_and_resumes_exactly(tmp_path):
    from model_runtime.train.export import write_carry_forward

    tr = Trainer(opts(tmp_path), log=lambda *_: None)
    tr.run(steps=2, progress=False)
    cf = write_carry_forward(Path(tr.opts.out) / "last.pt", tmp_path / "carry.pt")
    pro = dict(init_from=str(cf), projection=True, lr=1e-3)
    a = Trainer(opts(tmp_path, out=str(tmp_path / "a"), **pro), log=lambda *_: None)
    x, y = a.x[:6], a.y[:6]
    with torch.no_grad():  # zero embedding: the same scores as the critic it was loaded from
        assert torch.allclose(a.critic(x, y), tr.critic(x, y), atol=1e-6)
    a.run(steps=8, progress=False)
    assert float(a.proj.embed.weight.detach().abs().max()) > 0  # the critic's optimiser trains it
    with torch.no_grad():  # and it is part of the score: another label, another score
        assert not torch.allclose(a.critic(x, y), a.critic(x, 1 - y))
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **pro), log=lambda *_: None)
    b.run(steps=4, progress=False)
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), **pro), resume=True, log=lambda *_: None)
    b.run(steps=8, progress=False)
    assert_same_state(a, b)
    assert torch.equal(a.proj.embed.weight, b.proj.embed.weight)
    carry = write_carry_forward(tmp_path / "a" / "last.pt", tmp_path / "carry2.pt")
    c = Trainer(opts(tmp_path, out=str(tmp_path / "c"), **{**pro, "init_from": str(carry)}),
                log=lambda *_: None)  # fmt: skip
    assert torch.equal(c.proj.embed.weight, a.proj.embed.weight)
    with pytest.raises(ValueError, match="a run with --projection; resume it with --projection"):
        Trainer(opts(tmp_path, out=str(tmp_path / "b")), resume=True, log=lambda *_: None)
    with pytest.raises(ValueError, match="projection is for arch 'kinetic'"):
        opts(tmp_path, arch="cgan", projection=True)


def test_g_class_pairs_puts_every_class_in_the_g_batch_at_least_twice(tmp_path):
    from model_support import tiny_trainer_setup

    from model_runtime.train import TrainOptions

    data, kw = tiny_trainer_setup(tmp_path)
    data.update(y=np.arange(24) % 5, class_names=list("abcde"))

    def trainer(**o):
        return Trainer(TrainOptions(**kw, **o), data=data, log=lambda *_: None)

    counts = lambda tr: torch.bincount(tr.g_labels(), minlength=5)  # noqa: E731
    plain = trainer(batch=12)
    assert min(counts(plain).min().item() for _ in range(50)) < 2  # some class often misses
    tr = trainer(batch=12, g_class_pairs=True)
    for _ in range(50):
        c = counts(tr)
        assert c.sum() == 12 and c.min() >= 2
    small = trainer(batch=6, g_class_pairs=True)
    for _ in range(20):  # a batch too small for every class: three classes twice each
        c = counts(small)
        assert sorted(c.tolist()) == [0, 0, 2, 2, 2]


def test_aux_classifier_learns_on_real_batches_and_only_g_learns_from_its_term(tmp_path):
    tr = Trainer(opts(tmp_path, aux_weight=1.0), log=lambda *_: None)  # n_critic 2
    a0 = [p.clone() for p in tr.aux.net.parameters()]
    rec = tr.train_step()  # a D step: the classifier trains on the real batch
    assert "aux_d" in rec and "aux_g" not in rec
    a1 = [p.clone() for p in tr.aux.net.parameters()]
    assert any(not torch.equal(a, b) for a, b in zip(a0, a1))
    g0 = [p.clone() for p in tr.G.parameters()]
    rec = tr.g_step()  # the classifier scores G's batch, frozen; G moves
    assert rec["aux_g"] > 0 and tr.aux.net.training
    assert all(torch.equal(a, b) for a, b in zip(a1, tr.aux.net.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(g0, tr.G.parameters()))
    # resume is exact with the classifier and its optimiser; a run without it is refused
    a = Trainer(opts(tmp_path, out=str(tmp_path / "a"), aux_weight=0.5), log=lambda *_: None)
    a.run(steps=8, progress=False)
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), aux_weight=0.5), log=lambda *_: None)
    b.run(steps=4, progress=False)
    b = Trainer(opts(tmp_path, out=str(tmp_path / "b"), aux_weight=0.5), resume=True,
                log=lambda *_: None)  # fmt: skip
    b.run(steps=8, progress=False)
    assert_same_state(a, b)
    for x, y in zip(a.aux.net.state_dict().values(), b.aux.net.state_dict().values()):
        assert torch.allclose(x.float(), y.float(), atol=1e-6)
    with pytest.raises(ValueError, match="a run with --aux-weight; resume it the same way"):
        Trainer(opts(tmp_path, out=str(tmp_path / "b")), resume=True, log=lambda *_: None)
    with pytest.raises(ValueError, match="aux_weight: expected >= 0"):
        opts(tmp_path, aux_weight=-1.0)


def test_aux_fake_class_learns_what_g_makes_and_widens_a_loaded_classifier(tmp_path):
    """``--aux-fake-class``: the classifier has a "generated" output, learnt on the critic's fake
    batches; a K-class classifier loaded with ``--init-from`` keeps its scores for the K classes
    (the new output starts at zero weights), and a resume cannot flip the setting."""
    from model_runtime.train.export import write_carry_forward

    quiet = dict(log=lambda *_: None)
    plain = Trainer(opts(tmp_path, aux_weight=1.0), **quiet)
    plain.run(steps=2, progress=False)
    carry = write_carry_forward(tmp_path / "run" / "last.pt", tmp_path / "carry.pt")
    kw = dict(aux_weight=1.0, aux_fake_class=True, init_from=str(carry))
    tr = Trainer(opts(tmp_path, out=str(tmp_path / "k1"), **kw), **quiet)
    k = plain.aux.n_classes
    assert tr.aux.net.fc.out_features == k + 1
    x = plain.x[:6]
    plain.aux.net.eval()
    tr.aux.net.eval()
    with torch.no_grad():
        a, b = plain.aux.net(x), tr.aux.net(x)
    assert torch.allclose(a, b[:, :k], atol=1e-6) and torch.count_nonzero(b[:, k]) == 0
    # the fakes' cross-entropy for "generated" falls as the classifier learns them
    losses = []
    for _ in range(30):
        rec = tr.d_step()
        losses.append(rec["aux_f"])
    assert np.mean(losses[-5:]) < np.mean(losses[:5])
    tr.run(steps=4, progress=False)
    with pytest.raises(ValueError, match="a run with --aux-fake-class; resume it the same way"):
        Trainer(opts(tmp_path, out=str(tmp_path / "k1"), aux_weight=1.0), resume=True, **quiet)
    with pytest.raises(ValueError, match="a run without --aux-fake-class"):
        Trainer(opts(tmp_path, aux_weight=1.0, aux_fake_class=True), resume=True, **quiet)
    with pytest.raises(ValueError, match="aux_fake_class needs aux_weight > 0"):
        opts(tmp_path, aux_fake_class=True)


def test_label_std_gives_the_label_its_share_of_the_mapping_input(tmp_path):
    """``--label-std``: the label embedding starts with that spread (sqrt(latent / classes) puts
    as much of the mapping's input in the label as in z), so at initialisation the mapping's
    output differs between classes far more than with torch's N(0, 1) embedding."""

    def class_spread(tr):
        with torch.no_grad():
            z = torch.randn(64, tr.latent, generator=torch.Generator().manual_seed(0))
            k = tr.G.label_emb.num_embeddings
            ws = [tr.G.mapping(z, torch.full((64,), c, dtype=torch.long)) for c in range(k)]
            between = torch.stack([w.mean(0) for w in ws]).std(0).mean()
            within = torch.stack([w.std(0) for w in ws]).mean()
        return (between / within).item()

    std = float(np.sqrt(opts(tmp_path).latent_dim / 2))  # the tiny data set has two classes
    plain = Trainer(opts(tmp_path), log=lambda *_: None)
    scaled = Trainer(opts(tmp_path, label_std=std), log=lambda *_: None)
    emb = scaled.G.label_emb.weight.detach()
    assert abs(emb.std().item() - std) < 0.5 * std
    assert class_spread(scaled) > 3 * class_spread(plain)
    with pytest.raises(ValueError, match="label_std"):
        opts(tmp_path, label_std=-1.0)
