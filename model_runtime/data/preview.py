"""Contact sheets of stick figures, written as PNG with numpy and zlib only.

One row per shown window (a few per class), one cell per sampled frame. Each window is viewed
orthographically from 30 degrees beside its first frame's facing direction; every frame is
centred on its own SpineBase horizontally, the floor (z = 0) is the line at the bottom. Left
limbs are drawn orange, right limbs blue, the midline light grey.
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from .dataset import to_metres
from .npzio import atomic_write
from .ntu25 import LEFT, PARENTS, RIGHT
from .windows import facing_angle, rotate_z

CELL_W, CELL_H, LABEL_H, SCALE_PX = 72, 112, 14, 50.0  # SCALE_PX pixels per metre
BG, FLOOR, TEXT = (24, 24, 28), (70, 70, 80), (230, 230, 230)
COL_L, COL_R, COL_C = (255, 150, 40), (70, 150, 255), (215, 215, 215)

# 3x5 pixel font: each glyph is 5 rows of 3 bits
_FONT = {
    "a": "010101111101101", "b": "110101110101110", "c": "011100100100011", "d": "110101101101110",
    "e": "111100110100111", "f": "111100110100100", "g": "011100101101011", "h": "101101111101101",
    "i": "111010010010111", "j": "001001001101010", "k": "101101110101101", "l": "100100100100111",
    "m": "101111111101101", "n": "110101101101101", "o": "010101101101010", "p": "110101110100100",
    "q": "010101101110011", "r": "110101110101101", "s": "011100010001110", "t": "111010010010010",
    "u": "101101101101111", "v": "101101101101010", "w": "101101111111101", "x": "101101010101101",
    "y": "101101010010010", "z": "111001010100111", "0": "111101101101111", "1": "010110010010111",
    "2": "110001010100111", "3": "110001010001110", "4": "101101111001001", "5": "111100110001110",
    "6": "011100111101111", "7": "111001010010010", "8": "111101111101111", "9": "111101111001110",
    "_": "000000000000111", "-": "000000111000000", ".": "000000000000010", " ": "000000000000000",
    "/": "001001010100100", ":": "000010000010000",
}  # fmt: skip


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` uint8 RGB image as PNG (atomic)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) uint8, got {img.shape}")
    h, w, _ = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9))
    png += chunk(b"IEND", b"")
    atomic_write(path, lambda f: f.write(png))


def read_png_size(path: str | os.PathLike) -> tuple[int, int]:
    """``(width, height)`` from a PNG header."""
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(f"{path}: not a PNG")
    return struct.unpack(">II", head[16:24])


def draw_line(img: np.ndarray, p0, p1, color, width: int = 2) -> None:
    """Draw a ``width``-pixel line from ``p0`` to ``p1`` (``(col, row)`` floats), clipped."""
    (x0, y0), (x1, y1) = p0, p1
    n = int(max(abs(x1 - x0), abs(y1 - y0))) + 2
    t = np.linspace(0.0, 1.0, n)
    xs = np.rint(x0 + (x1 - x0) * t).astype(np.int64)
    ys = np.rint(y0 + (y1 - y0) * t).astype(np.int64)
    for dx in range(width):
        for dy in range(width):
            cx, cy = xs + dx - width // 2, ys + dy - width // 2
            ok = (cx >= 0) & (cx < img.shape[1]) & (cy >= 0) & (cy < img.shape[0])
            img[cy[ok], cx[ok]] = color


def draw_text(img: np.ndarray, col: int, row: int, text: str, color=TEXT, scale: int = 2) -> None:
    """Lower-case text in the 3x5 font (unknown characters as blanks)."""
    for k, ch in enumerate(text.lower()):
        bits = _FONT.get(ch, _FONT[" "])
        for r in range(5):
            for c in range(3):
                if bits[r * 3 + c] == "1":
                    y, x = row + r * scale, col + (k * 4 + c) * scale
                    img[y : y + scale, x : x + scale] = color


def draw_figure(img: np.ndarray, joints: np.ndarray, origin: tuple[float, float]) -> None:
    """One ``(V, 3)`` frame (metres, already in view coordinates); origin = floor point (col, row)."""
    ox, oy = origin
    px = ox + joints[:, 0] * SCALE_PX
    py = oy - joints[:, 2] * SCALE_PX
    for j, p in enumerate(PARENTS):
        if p < 0:
            continue
        color = COL_L if j in LEFT else COL_R if j in RIGHT else COL_C
        draw_line(img, (px[p], py[p]), (px[j], py[j]), color)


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
        draw_text(img, 3, top + 2, label)
        floor_row = top + row_h - 6
        img[floor_row, :] = FLOOR
        for c, t in enumerate(ts):
            frame = view[t].copy()
            frame[:, 0] -= frame[0, 0]
            draw_figure(img, frame, (c * CELL_W + CELL_W / 2, floor_row))
    write_png(out, img)
    return img
