"""A picture of the timing lock (``kinematics.timing_lock``): per class, real windows beside
generated draws, each as the curve of its main pose component over the window's frames.

For each class the main direction of the real windows' pose motion is found
(``kinematics.main_pose_direction``: every joint's offset from the pelvis, less its window
mean, first principal axis), and every window, real or generated, is projected on it: one
curve per window, in metres, over its T frames. Thin lines are single windows; the thick line
is the mean over all of them, frame by frame. Real windows are cut anywhere in a take, so
their mean stays near zero; a generator whose draws of a class step, swing or sit down at the
same frames of the window shows a mean curve that swings as far as its single draws.

numpy only (the pictures of :mod:`.pictures`); ``evaluate.timing_sheet``, and so
``python -m model_runtime.train.evaluate --timing-sheet PATH``, draws the first ``--model``'s
draws against a split's windows with it.
"""

from __future__ import annotations

import numpy as np

from .metrics.kinematics import centred_pose, main_pose_direction, spread_lock, timing_lock
from .pictures import draw_line, draw_text, format_tick, text_size

PLOT_W, PLOT_H = 200, 84  # one curve panel, pixels
PAD, TITLE_H, HEAD_H = 10, 14, 46
INK, GRID, ZERO = (60, 60, 60), (230, 230, 230), (170, 170, 170)
REAL, REAL_LIGHT, REAL_BAND = (30, 90, 200), (160, 180, 225), (228, 234, 247)
GEN, GEN_LIGHT, GEN_BAND = (215, 95, 20), (240, 185, 150), (251, 232, 219)
THIN_LINES = 10  # single windows drawn thin per panel


def class_curves(real: np.ndarray, fake: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(N_real, T)`` and ``(N_fake, T)``: each window's centred pose projected on the real
    windows' main direction (metres); joints ``(N, T, V, 3)``, one class."""
    d = main_pose_direction(real)
    return centred_pose(real) @ d, centred_pose(fake) @ d


def _panel(img, x0, y0, curves, half_range, band, light, dark):
    """Curves ``(N, T)`` in a PLOT_W x PLOT_H panel at (x0, y0): their mean over all N thick,
    a band of one standard deviation about it, up to THIN_LINES single curves and a zero line."""
    t = curves.shape[1]
    xs = x0 + np.arange(t) * (PLOT_W - 1) / max(t - 1, 1)

    def ys(v):
        return y0 + PLOT_H / 2 - np.clip(v / half_range, -1, 1) * (PLOT_H / 2 - 2)

    img[y0 : y0 + PLOT_H, x0] = GRID
    img[y0 : y0 + PLOT_H, x0 + PLOT_W - 1] = GRID
    img[y0, x0 : x0 + PLOT_W] = GRID
    img[y0 + PLOT_H - 1, x0 : x0 + PLOT_W] = GRID
    mean, sd = curves.mean(axis=0), curves.std(axis=0)
    cols = np.arange(PLOT_W)
    at = cols * (t - 1) / (PLOT_W - 1)  # each pixel column's frame
    lo, hi = ys(np.interp(at, np.arange(t), mean + sd)), ys(np.interp(at, np.arange(t), mean - sd))
    for c, a, b in zip(cols, lo, hi):
        img[int(round(a)) : int(round(b)) + 1, x0 + c] = band
    draw_line(img, (x0, y0 + PLOT_H / 2), (x0 + PLOT_W - 1, y0 + PLOT_H / 2), ZERO)
    pick = np.linspace(0, len(curves) - 1, min(THIN_LINES, len(curves))).round().astype(int)
    for c in curves[pick]:
        y = ys(c)
        for i in range(t - 1):
            draw_line(img, (xs[i], y[i]), (xs[i + 1], y[i + 1]), light)
    y = ys(mean)
    for i in range(t - 1):
        draw_line(img, (xs[i], y[i]), (xs[i + 1], y[i + 1]), dark, width=3)


def timing_image(
    real: list[np.ndarray], fake: list[np.ndarray], names: list[str], columns: int = 2
) -> np.ndarray:
    """The sheet for per-class joints ``real[c]``, ``fake[c]`` ``(N, T, V, 3)`` (metres): one
    cell per class, ``columns`` cells a row, each [real | generated] with the class's name and
    both timing locks above; one y range per class (the larger 98th percentile of |curve|)."""
    if not (len(real) == len(fake) == len(names)):
        raise ValueError(
            f"timing_image: {len(real)} real, {len(fake)} generated, {len(names)} names"
        )
    cell_w, cell_h = 2 * PLOT_W + 3 * PAD, TITLE_H + PLOT_H + PAD
    rows = -(-len(names) // columns)
    img = np.full((HEAD_H + rows * cell_h, columns * cell_w, 3), 255, np.uint8)
    draw_text(img, PAD, 6, "MAIN POSE COMPONENT (M) OVER THE WINDOW: REAL (BLUE) AND GENERATED "
              "(ORANGE)", INK)  # fmt: skip
    draw_text(img, PAD, 18, f"THIN: {THIN_LINES} WINDOWS. THICK: THE MEAN OF ALL, FRAME BY FRAME, "
              "AND ITS BAND: ONE SD (BOTH EVEN WHERE THE PHASE IS FREE)", INK)  # fmt: skip
    draw_text(img, PAD, 30, "LOCK, SPREAD: TIMING AND SPREAD LOCK OF THE WHOLE POSE, REAL / "
              "GENERATED", INK)  # fmt: skip
    for c, name in enumerate(names):
        r_curves, f_curves = class_curves(real[c], fake[c])
        half = max(np.percentile(np.abs(r_curves), 98), np.percentile(np.abs(f_curves), 98), 1e-3)
        x0 = (c % columns) * cell_w + PAD
        y0 = HEAD_H + (c // columns) * cell_h
        labels_r, labels_f = np.zeros(len(real[c]), int), np.zeros(len(fake[c]), int)
        lock = (
            f"LOCK {timing_lock(real[c], labels_r):.2f} / {timing_lock(fake[c], labels_f):.2f}"
            f"  SPREAD {spread_lock(real[c], labels_r):.2f} / {spread_lock(fake[c], labels_f):.2f}"
        )
        draw_text(img, x0, y0 + 3, str(name).replace("_", " "), INK)
        draw_text(img, x0 + 2 * PLOT_W + PAD - text_size(lock)[0], y0 + 3, lock, INK)
        tick = "+" + format_tick(float(half))
        for half_i, (curves, *colours) in enumerate(
            ((r_curves, REAL_BAND, REAL_LIGHT, REAL), (f_curves, GEN_BAND, GEN_LIGHT, GEN))
        ):
            px = x0 + half_i * (PLOT_W + PAD)
            _panel(img, px, y0 + TITLE_H, curves, half, *colours)
        draw_text(img, x0 + 2, y0 + TITLE_H + 2, tick, ZERO)
    return img
