"""Contact sheets of stick figures, written as PNG with numpy and zlib only.

One row per shown window (a few per class), one cell per sampled frame. Each window is viewed
orthographically from 30 degrees beside its first frame's facing direction; every frame is
centred on its own SpineBase horizontally, the floor (z = 0) is the line at the bottom. Left
limbs are drawn orange, right limbs blue, the midline light grey.
"""

from __future__ import annotations

import os

import numpy as np

from ..train.pictures import draw_line, draw_text, write_png
from .dataset import to_metres
from .ntu25 import LEFT, PARENTS, RIGHT
from .windows import facing_angle, rotate_z

CELL_W, CELL_H, LABEL_H, SCALE_PX = 72, 112, 14, 50.0  # SCALE_PX pixels per metre
BG, FLOOR, TEXT = (24, 24, 28), (70, 70, 80), (230, 230, 230)
COL_L, COL_R, COL_C = (255, 150, 40), (70, 150, 255), (215, 215, 215)


def draw_figure(img: np.ndarray, joints: np.ndarray, origin: tuple[float, float]) -> None:
    """One ``(V, 3)`` frame (metres, already in view coordinates); origin = floor point (col, row)."""
    ox, oy = origin
    px = ox + joints[:, 0] * SCALE_PX
    py = oy - joints[:, 2] * SCALE_PX
    for j, p in enumerate(PARENTS):
        if p < 0:
            continue
        color = COL_L if j in LEFT else COL_R if j in RIGHT else COL_C
        draw_line(img, (px[p], py[p]), (px[j], py[j]), color, width=2)


def pick_windows(data: dict, per_class: int) -> list[tuple[int, int]]:
    """``(class, window index)`` pairs: up to ``per_class`` unmirrored windows per class, spread
    evenly over the class's windows (deterministic)."""
    picks = []
    mirrored = data.get("mirrored", np.zeros(len(data["y"]), bool))
    for k in range(len(data["class_names"])):
        idx = np.flatnonzero((data["y"] == k) & ~mirrored)
        if len(idx) == 0:
            continue
        take = np.unique(np.linspace(0, len(idx) - 1, min(per_class, len(idx))).round().astype(int))
        picks += [(k, int(idx[i])) for i in take]
    return picks


def contact_sheet(
    data: dict, out: str | os.PathLike, per_class: int = 3, frames: int = 8
) -> np.ndarray:
    """Render the sheet for a data set dict (the ``.npz`` keys) to ``out``; returns the image."""
    picks = pick_windows(data, per_class)
    if not picks:
        raise ValueError("the data set has no windows to show")
    T = data["x"].shape[2]
    ts = np.unique(np.linspace(0, T - 1, frames).round().astype(int))
    row_h = CELL_H + LABEL_H
    img = np.empty((row_h * len(picks), CELL_W * len(ts), 3), np.uint8)
    img[:] = BG
    for r, (k, i) in enumerate(picks):
        w = to_metres(data["x"][i], data["norm_min"], data["norm_max"]).transpose(
            1, 2, 0
        )  # (T, V, 3)
        view = rotate_z(
            w, -facing_angle(w[0]) - np.pi / 2 + np.radians(30.0)
        )  # face the viewer (-Y)
        top = r * row_h
        label = f"{data['class_names'][k]} {data['clip'][i]} from {int(data['start'][i])}"
        draw_text(img, 3, top + 3, label, TEXT)
        floor_row = top + row_h - 6
        img[floor_row, :] = FLOOR
        for c, t in enumerate(ts):
            frame = view[t].copy()
            frame[:, 0] -= frame[0, 0]
            draw_figure(img, frame, (c * CELL_W + CELL_W / 2, floor_row))
    write_png(out, img)
    return img
