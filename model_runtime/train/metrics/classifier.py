"""A small ST-GCN action classifier: the feature extractor for FID, recognition accuracy,
Diversity and Multimodality (torch).

It is trained on the real train split only and evaluated on the real test split; its test
accuracy is reported next to the metrics because every feature-based number depends on it.

Graph: ``model_runtime.graph.Graph(skeleton).levels[0].A``, the same three spatial partitions
(self, centripetal, centrifugal; ``[k, source, target]``) the generator and discriminator use, with
a learnable edge importance per block as in ST-GCN.

Shape: input ``(N, C, T, V)`` in the model's normalised space; ``features`` ``(N, F)``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ...atomic import atomic_write
from ...graph import Graph

__all__ = [
    "ActionClassifier",
    "classifier_meta",
    "load_classifier",
    "save_classifier",
    "train_classifier",
]


def spatial_adjacency(skeleton: str) -> np.ndarray:
    """The level-0 spatial partitions ``(K, V, V)`` of ``skeleton``, float32."""
    return Graph(skeleton).levels[0].A.astype(np.float32)


class _Block(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int, a_shape: tuple, kernel: int = 9):
        super().__init__()
        self.k = a_shape[0]
        self.gcn = nn.Conv2d(c_in, self.k * c_out, 1)
        self.edge_importance = nn.Parameter(torch.ones(a_shape))
        self.bn1 = nn.BatchNorm2d(c_out)
        self.tcn = nn.Conv2d(c_out, c_out, (kernel, 1), (stride, 1), (kernel // 2, 0))
        self.bn2 = nn.BatchNorm2d(c_out)
        if c_in == c_out and stride == 1:
            self.res = nn.Identity()
        else:
            self.res = nn.Sequential(nn.Conv2d(c_in, c_out, 1, (stride, 1)), nn.BatchNorm2d(c_out))

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        h = self.gcn(x)  # (N, K*C, T, V)
        n, kc, t, v = h.shape
        h = h.view(n, self.k, kc // self.k, t, v)
        h = torch.einsum("nkctv,kvw->nctw", h, a * self.edge_importance)  # (N, C, T, V)
        h = F.relu(self.bn1(h))
        h = self.bn2(self.tcn(h))
        return F.relu(h + self.res(x))


class ActionClassifier(nn.Module):
    """ST-GCN-style classifier.

    :param n_classes: number of action classes.
    :param channels: coordinate channels C of the input (3).
    :param skeleton: skeleton name (``ntu25``).
    :param widths: output channels of the blocks; the last is the feature size.
    """

    def __init__(
        self,
        n_classes: int,
        channels: int = 3,
        skeleton: str = "ntu25",
        widths: tuple[int, ...] = (16, 32, 32, 64),
    ):
        super().__init__()
        self.meta = {
            "n_classes": n_classes,
            "channels": channels,
            "skeleton": skeleton,
            "widths": list(widths),
        }
        a = spatial_adjacency(skeleton)
        self.register_buffer("a", torch.from_numpy(a))
        v = a.shape[-1]
        self.data_bn = nn.BatchNorm1d(channels * v)
        strides = [1 if i % 2 == 0 else 2 for i in range(len(widths))]
        cins = [channels, *widths[:-1]]
        self.blocks = nn.ModuleList(
            _Block(i, o, s, tuple(a.shape)) for i, o, s in zip(cins, widths, strides)
        )
        self.drop = nn.Dropout(0.3)
        self.fc = nn.Linear(widths[-1], n_classes)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        n, c, t, v = x.shape
        x = self.data_bn(x.permute(0, 1, 3, 2).reshape(n, c * v, t))
        x = x.reshape(n, c, v, t).permute(0, 1, 3, 2)  # (N, C, T, V)
        for blk in self.blocks:
            x = blk(x, self.a)
        return x.mean(dim=(2, 3))  # (N, F)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.drop(self.features(x)))

    @torch.no_grad()
    def embed(self, x: np.ndarray, batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Features ``(N, F)`` and logits ``(N, n_classes)`` of clips ``(N, C, T, V)``, eval mode."""
        self.eval()
        feats, logits = [], []
        for i in range(0, len(x), batch):
            xb = torch.from_numpy(np.ascontiguousarray(x[i : i + batch], dtype=np.float32))
            f = self.features(xb)
            feats.append(f.numpy())
            logits.append(self.fc(f).numpy())
        return np.concatenate(feats), np.concatenate(logits)


def train_classifier(
    x: np.ndarray,
    y: np.ndarray,
    n_classes: int,
    skeleton: str = "ntu25",
    epochs: int = 12,
    batch: int = 64,
    lr: float = 1e-3,
    seed: int = 0,
    log=print,
) -> ActionClassifier:
    """Train on clips ``(N, C, T, V)`` with class indices ``y``; class-balanced sampling, Adam,
    cosine learning rate, small Gaussian jitter and random temporal shifts as augmentation."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = ActionClassifier(n_classes, x.shape[1], skeleton)
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=1e-4)
    steps_per_epoch = max(1, len(x) // batch)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs * steps_per_epoch)
    counts = np.bincount(y, minlength=n_classes).astype(np.float64)
    w = 1.0 / np.maximum(counts[y], 1)
    w /= w.sum()
    xt = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
    yt = torch.from_numpy(np.asarray(y, dtype=np.int64))
    t0 = time.time()
    for ep in range(epochs):
        model.train()
        tot, correct, seen = 0.0, 0, 0
        for _ in range(steps_per_epoch):
            idx = torch.from_numpy(rng.choice(len(x), batch, p=w))
            xb, yb = xt[idx], yt[idx]
            shift = int(rng.integers(-4, 5))
            xb = torch.roll(xb, shift, dims=2) + 0.01 * torch.randn_like(xb)
            logits = model(xb)
            loss = F.cross_entropy(logits, yb)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(yb)
            correct += int((logits.argmax(1) == yb).sum())
            seen += len(yb)
        if log:
            log(
                f"classifier epoch {ep + 1}/{epochs} loss {tot / seen:.3f} "
                f"train acc {correct / seen:.3f} ({time.time() - t0:.0f}s)"
            )
    model.eval()
    return model


def save_classifier(model: ActionClassifier, path: str | Path, extra: dict | None = None) -> None:
    """State dict plus a JSON string of the constructor arguments; loads with weights_only."""
    blob = {
        "state_dict": model.state_dict(),
        "meta_json": json.dumps({**model.meta, **(extra or {})}),
    }
    atomic_write(path, lambda f: torch.save(blob, f))


def classifier_meta(path: str | Path) -> dict:
    """The JSON metadata saved with a classifier (constructor arguments, training data)."""
    return json.loads(torch.load(path, map_location="cpu", weights_only=True)["meta_json"])


def load_classifier(path: str | Path) -> tuple[ActionClassifier, dict]:
    blob = torch.load(path, map_location="cpu", weights_only=True)
    meta = json.loads(blob["meta_json"])
    model = ActionClassifier(
        meta["n_classes"], meta["channels"], meta["skeleton"], tuple(meta["widths"])
    )
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, meta
