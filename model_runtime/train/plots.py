"""Run pictures with numpy and zlib only: loss curves and sample contact sheets (PNG).

Contact sheet: one row per class; each cell is one generated clip drawn as stick figures
(front view, x right, z up, metres) at a few frames overlaid from light to dark.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ..motion_head import to_joints as motion_to_joints
from ..normalisation import to_metres
from ..skeletons import skeleton_for_joints
from .pictures import draw_line, draw_text, format_tick, text_size, write_png

PALETTE = {
    "d_loss": (200, 40, 40),
    "g_loss": (40, 90, 200),
    "wdist": (30, 150, 60),
    "gp": (150, 150, 150),
}


SERIES_TITLES = {
    "d_loss": "D LOSS",
    "g_loss": "G LOSS",
    "wdist": "W-DISTANCE ESTIMATE",
    "gp": "GRADIENT PENALTY",
}
INK = (60, 60, 60)
GRID = (225, 225, 225)


def _smooth(v: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average (NaN-aware) over ``width`` log rows."""
    if width <= 1:
        return v
    ok = np.isfinite(v)
    k = np.ones(width)
    num = np.convolve(np.where(ok, v, 0.0), k, mode="same")
    den = np.convolve(ok.astype(float), k, mode="same")
    return np.where(den > 0, num / np.maximum(den, 1), np.nan)


def nice_ticks(lo: float, hi: float, target: int = 5) -> np.ndarray:
    """Round tick values (multiples of 1, 2 or 5 times a power of ten) within [lo, hi]."""
    raw = max(hi - lo, 1e-12) / target
    mag = 10.0 ** np.floor(np.log10(raw))
    step = mag * min((m for m in (1, 2, 5, 10) if m * mag >= raw), default=10)
    first = np.ceil(lo / step) * step
    return np.arange(first, hi + 1e-9 * step, step)


def loss_curve_image(log_path: str | Path, size=(600, 760)) -> np.ndarray:
    """Loss curves from a log.jsonl, one panel per series (D loss, G loss, W-distance estimate,
    gradient penalty), each with its own y range (1st-99th percentile), a zero line, y ticks,
    the logged values light and their moving average dark; x = D steps, ticked below."""
    h, w = size
    img = np.full((h, w, 3), 255, np.uint8)
    rows = [json.loads(s) for s in Path(log_path).read_text().splitlines() if s.strip()]
    if len(rows) < 2:
        draw_text(img, 10, 10, "NOT ENOUGH LOG LINES YET", INK)
        return img
    steps = np.array([r["step"] for r in rows], float)
    left, right, top, bottom = 58, 12, 4, 22
    names = [k for k in PALETTE if any(np.isfinite(r.get(k, np.nan)) for r in rows)]
    ph = (h - top - bottom) // max(len(names), 1)
    x0, x1 = left, w - right
    s0, s1 = steps[0], max(steps[-1], steps[0] + 1)

    def px(st):
        return x0 + (st - s0) / (s1 - s0) * (x1 - x0)

    for i, k in enumerate(names):
        v = np.array([r.get(k, np.nan) for r in rows], float)
        ok = np.isfinite(v)
        lo, hi = np.percentile(v[ok], 1), np.percentile(v[ok], 99)
        if 0.0 < lo < 0.25 * hi:  # nearly down to zero: show zero
            lo = 0.0
        if hi - lo < 1e-9:
            lo, hi = lo - 0.5, hi + 0.5
        py0, py1 = top + i * ph + 14, top + (i + 1) * ph - 6

        def py(val, py0=py0, py1=py1, lo=lo, hi=hi):
            return py1 - (np.clip(val, lo, hi) - lo) / (hi - lo) * (py1 - py0)

        img[py0 : py1 + 1, x0] = INK
        img[py1, x0 : x1 + 1] = GRID
        for tick in (lo, hi) + ((0.0,) if lo < 0 < hi else ()):
            ty = int(round(py(tick)))
            draw_line(img, (x0 + 1, ty), (x1, ty), GRID if tick != 0 else (180, 180, 180))
            label = format_tick(float(tick))
            tw, _ = text_size(label)
            draw_text(img, x0 - 4 - tw, ty - 3, label, INK)
        draw_text(img, x0 + 4, top + i * ph + 3, SERIES_TITLES.get(k, k.upper()), PALETTE[k])
        light = tuple(int(255 - (255 - c) * 0.3) for c in PALETTE[k])
        sm = _smooth(v, max(1, len(v) // 60))
        for series, color in ((v, light), (sm, PALETTE[k])):
            good = np.isfinite(series)
            xs, ys = px(steps[good]), py(series[good])
            for j in range(len(xs) - 1):
                draw_line(img, (xs[j], ys[j]), (xs[j + 1], ys[j + 1]), color)
    for tick in nice_ticks(s0, s1):
        tx = int(round(px(tick)))
        img[h - bottom : h - bottom + 3, tx] = INK
        label = f"{int(round(tick))}"
        tw, _ = text_size(label)
        draw_text(img, min(max(tx - tw // 2, 0), w - tw - 1), h - bottom + 5, label, INK)
    draw_text(img, x1 - text_size("D STEPS")[0], h - 8, "D STEPS", INK)
    return img


def contact_sheet(
    joints: np.ndarray,
    labels: np.ndarray,
    n_classes: int,
    parents,
    cell: int = 120,
    frames: int = 4,
    scale: float | None = None,
    names=None,
) -> np.ndarray:
    """Stick figures of clips ``(N, T, V, 3)`` (metres, Z up), one row per class, clips of that
    class side by side; each cell overlays ``frames`` frames from light (early) to dark (late).
    ``names``: class names written at the top left of their rows."""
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
        if names is not None and c < len(names):
            draw_text(img, 4, c * cell + 4, str(names[c]).replace("_", " "), (90, 90, 90))
    return img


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
    cfg = getattr(t, "model_config", None)
    if getattr(cfg, "output", "joints") == "bones":
        j = motion_to_joints(x, cfg).astype(np.float64)
    else:
        j = to_metres(x, t.data["norm_min"], t.data["norm_max"])
    parents = skeleton_for_joints(j.shape[2]).parents
    img = contact_sheet(j, labels.cpu().numpy(), k, parents, names=list(t.data["class_names"]))
    write_png(out / f"samples_{t.step:07d}.png", img)
    write_png(out / "samples_last.png", img)
