"""Run pictures with numpy and zlib only: loss curves and sample contact sheets (PNG).

Contact sheet: one row per class; each cell is one generated clip drawn as stick figures
(front view, x right, z up, metres) at a few frames overlaid from light to dark.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import torch

from ..skeletons import get_skeleton

PALETTE = {
    "d_loss": (200, 40, 40),
    "g_loss": (40, 90, 200),
    "wdist": (30, 150, 60),
    "gp": (150, 150, 150),
}


def write_png(path: str | Path, img: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG (atomic)."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(png)
    os.replace(tmp, path)


def draw_line(img: np.ndarray, p0, p1, color, width: int = 1) -> None:
    """Rasterise a segment from p0 to p1 ((x, y) pixels) into img in place."""
    n = int(max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]), 1)) + 1
    xs = np.linspace(p0[0], p1[0], n).round().astype(int)
    ys = np.linspace(p0[1], p1[1], n).round().astype(int)
    h, w, _ = img.shape
    r = width // 2
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            x, y = xs + dx, ys + dy
            ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
            img[y[ok], x[ok]] = color


def loss_curve_image(log_path: str | Path, size=(360, 720)) -> np.ndarray:
    """Loss curves from a log.jsonl: d_loss red, g_loss blue, W-distance estimate green,
    gradient penalty grey; grey horizontal line = 0; x = D steps."""
    h, w = size
    img = np.full((h, w, 3), 255, np.uint8)
    rows = [json.loads(s) for s in Path(log_path).read_text().splitlines() if s.strip()]
    if len(rows) < 2:
        return img
    steps = np.array([r["step"] for r in rows], float)
    series = {k: np.array([r.get(k, np.nan) for r in rows], float) for k in PALETTE}
    vals = np.concatenate([v[np.isfinite(v)] for v in series.values()])
    lo, hi = np.percentile(vals, 1), np.percentile(vals, 99)
    lo, hi = min(lo, 0.0), max(hi, 0.0)
    if hi - lo < 1e-9:
        hi = lo + 1.0
    m = 10

    def px(s, v):
        x = m + (s - steps[0]) / max(steps[-1] - steps[0], 1) * (w - 2 * m)
        y = h - m - (np.clip(v, lo, hi) - lo) / (hi - lo) * (h - 2 * m)
        return x, y

    zx0, zy = px(steps[0], 0.0)
    draw_line(img, (m, zy), (w - m, zy), (200, 200, 200))
    for k, v in series.items():
        ok = np.isfinite(v)
        if ok.sum() < 2:
            continue
        xs, ys = px(steps[ok], v[ok])
        for i in range(len(xs) - 1):
            draw_line(img, (xs[i], ys[i]), (xs[i + 1], ys[i + 1]), PALETTE[k])
    return img


def contact_sheet(
    joints: np.ndarray,
    labels: np.ndarray,
    n_classes: int,
    parents,
    cell: int = 120,
    frames: int = 4,
    scale: float | None = None,
) -> np.ndarray:
    """Stick figures of clips ``(N, T, V, 3)`` (metres, Z up), one row per class, clips of that
    class side by side; each cell overlays ``frames`` frames from light (early) to dark (late)."""
    per = [np.flatnonzero(labels == c) for c in range(n_classes)]
    cols = max(1, max(len(p) for p in per))
    img = np.full((cell * n_classes, cell * cols, 3), 255, np.uint8)
    if scale is None:  # pixels per metre: a 1.8 m person fills ~3/4 of the cell height
        scale = 0.75 * (cell - 8) / 1.8
    t_idx = np.linspace(0, joints.shape[1] - 1, frames).round().astype(int)
    bones = [(v, p) for v, p in enumerate(parents) if p >= 0]
    for c, idx in enumerate(per):
        for col, i in enumerate(idx):
            ox, oy = col * cell + cell / 2, (c + 1) * cell - 8
            root = joints[i, 0, 0]
            for k, t in enumerate(t_idx):
                shade = int(200 - 170 * k / max(frames - 1, 1))
                color = (shade, shade, 255) if k == frames - 1 else (shade, shade, shade)
                pts = joints[i, t]
                for v, p in bones:
                    a = (ox + (pts[v, 0] - root[0]) * scale, oy - pts[v, 2] * scale)
                    b = (ox + (pts[p, 0] - root[0]) * scale, oy - pts[p, 2] * scale)
                    draw_line(img, a, b, color)
        img[(c + 1) * cell - 1, :] = 220
    return img


def to_metres(x: np.ndarray, norm_min, norm_max) -> np.ndarray:
    """(N, C, T, V) normalised -> (N, T, V, C) metres."""
    lo = np.asarray(norm_min if norm_min is not None else -1.0, np.float64).reshape(1, -1, 1, 1)
    hi = np.asarray(norm_max if norm_max is not None else 1.0, np.float64).reshape(1, -1, 1, 1)
    return ((x + 1.0) / 2.0 * (hi - lo) + lo).transpose(0, 2, 3, 1)


def write_run_pngs(trainer, per_class: int = 4) -> None:
    """loss.png and samples_<step>.png (+ samples_last.png) in the run folder. Uses its own RNG
    stream, so drawing pictures never changes the training run."""
    t = trainer
    out = Path(t.opts.out)
    if (out / "log.jsonl").exists():
        write_png(out / "loss.png", loss_curve_image(out / "log.jsonl"))
    k = len(t.data["class_names"])
    g = t.G_ema or t.G
    was_training = g.training
    labels = torch.arange(k, device=t.device).repeat_interleave(per_class)
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(1234)
        g.eval()
        z = torch.randn(len(labels), t.latent, device=t.device)
        x = g(z, labels).cpu().numpy()
    g.train(was_training)
    j = to_metres(x, t.data["norm_min"], t.data["norm_max"])
    parents = get_skeleton("ntu25" if j.shape[2] == 25 else "h36m16").parents
    img = contact_sheet(j, labels.cpu().numpy(), k, parents)
    write_png(out / f"samples_{t.step:07d}.png", img)
    write_png(out / "samples_last.png", img)
