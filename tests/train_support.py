"""What the training tests share: a tiny two-class data set and the options of a tiny run.

Import it after ``pytest.importorskip("torch")`` where :func:`opts` is used (the trainer needs
torch); :func:`tiny_dataset` is numpy only.
"""

from pathlib import Path

import numpy as np

TINY = dict(widths=(16, 16, 8, 8, 8), d_widths=(4, 8, 8, 16, 16, 16), latent_dim=16, mlp_dim=2)


def tiny_dataset(path: Path, n: int = 48, t: int = 16, seed: int = 0) -> Path:
    """Two classes of simple motion in [-1, 1]: class 0 sways along x, class 1 rises along z."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(-0.3, 0.3, (1, 3, 1, 25))
    y = np.arange(n) % 2
    ph = rng.uniform(0, 2 * np.pi, (n, 1, 1, 1))
    tt = np.linspace(0, 2 * np.pi, t).reshape(1, 1, t, 1)
    x = np.repeat(base, n, 0) + 0.02 * rng.normal(size=(n, 3, t, 25))
    x[y == 0, 0] += 0.4 * np.sin(tt[0, 0] + ph[y == 0, 0])
    x[y == 1, 2] += 0.4 * (tt[0, 0] / (2 * np.pi))
    split = np.where(np.arange(n) < int(0.75 * n), "train", "test")
    np.savez(
        path,
        x=np.clip(x, -1, 1).astype(np.float32),
        y=y.astype(np.int64),
        class_names=np.array(["sway", "rise"]),
        norm_min=np.array([-2.0]),
        norm_max=np.array([2.0]),
        fps=np.array([30.0]),
        split=split,
    )
    return path


def opts(tmp_path, **kw):
    """``TrainOptions`` of a tiny run on :func:`tiny_dataset` (in ``tmp_path``), seed 3."""
    from model_runtime.train import TrainOptions  # torch: callers skip without it

    data = tmp_path / "tiny.npz"
    if not data.exists():
        tiny_dataset(data)
    base = dict(data=str(data), out=str(tmp_path / "run"), batch=8, n_critic=2, threads=1,
                sample_every=0, ckpt_every=1000, log_every=1, seed=3, **TINY)  # fmt: skip
    base.update(kw)
    return TrainOptions(**base)
