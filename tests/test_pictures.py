"""The numpy-only picture helpers: PNG files, the pixel font, the training run's loss curves."""

import json
import zlib

import numpy as np
import pytest

from model_runtime.train.pictures import (
    GLYPHS,
    draw_line,
    draw_text,
    format_tick,
    read_png_size,
    text_size,
    write_png,
)


def _decode_rgb(path):
    """Pixels of an 8-bit RGB, filter-0 PNG as written by write_png."""
    data = path.read_bytes()
    w, h = read_png_size(path)
    pos, idat = 8, b""
    while pos < len(data):
        n = int.from_bytes(data[pos : pos + 4], "big")
        if data[pos + 4 : pos + 8] == b"IDAT":
            idat += data[pos + 8 : pos + 8 + n]
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(h, w, 3)


def test_png_round_trip_and_no_partial_file(tmp_path):
    img = np.random.default_rng(0).integers(0, 256, (17, 23, 3)).astype(np.uint8)
    write_png(tmp_path / "a.png", img)
    assert read_png_size(tmp_path / "a.png") == (23, 17)
    assert np.array_equal(_decode_rgb(tmp_path / "a.png"), img)
    with pytest.raises(ValueError, match=r"expected \(H, W, 3\)"):
        write_png(tmp_path / "b.png", img[..., 0])
    write_png(tmp_path / "new" / "c.png", img)  # the folder is made
    assert np.array_equal(_decode_rgb(tmp_path / "new" / "c.png"), img)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a.png", "c.png", "new"]


def test_text_stays_in_its_box_and_spells_distinct_glyphs():
    img = np.zeros((30, 80, 3), np.uint8)
    draw_text(img, 5, 4, "Walk 42", (255, 0, 0), scale=2)
    w, h = text_size("Walk 42", scale=2)
    ys, xs = np.nonzero(img[..., 0])
    assert ys.min() >= 4 and ys.max() < 4 + h and xs.min() >= 5 and xs.max() < 5 + w
    lower, upper = np.zeros((9, 40, 3), np.uint8), np.zeros((9, 40, 3), np.uint8)
    draw_text(lower, 0, 0, "walk", (1, 1, 1))
    draw_text(upper, 0, 0, "WALK", (1, 1, 1))
    assert np.array_equal(lower, upper) and lower.any()
    shapes = {g.tobytes() for c, g in GLYPHS.items() if c != " "}
    assert len(shapes) == len(GLYPHS) - 1  # every glyph is its own picture
    blank = np.zeros((9, 20, 3), np.uint8)
    draw_text(blank, 0, 0, "#~", (1, 1, 1))  # no glyph: blank
    assert not blank.any()
    draw_text(blank, 15, 5, "W", (1, 1, 1))  # clipped at the border, no error
    draw_line(blank, (-5, -5), (40, 40), (2, 2, 2))
    assert blank[8, 8, 0] == 2


def test_format_tick():
    assert [format_tick(v) for v in (0.0, 1200.0, 0.05, -2.5, 0.00015, 3.3e6)] == [
        "0", "1.2e+03", "0.05", "-2.5", "1.5e-04", "3.3e+06",
    ]  # fmt: skip


def test_loss_curves_one_panel_per_series(tmp_path):
    pytest.importorskip("torch")
    from model_runtime.train.plots import PALETTE, loss_curve_image, nice_ticks

    rng = np.random.default_rng(0)
    log = tmp_path / "log.jsonl"
    with open(log, "w") as f:
        for step in range(25, 5001, 25):
            rec = {"step": step, "d_loss": -1 + rng.normal(0, 0.1), "g_loss": 80 + rng.normal(0, 9),
                   "wdist": 2.0 / (1 + step / 500), "gp": 0.01 * rng.random()}  # fmt: skip
            f.write(json.dumps(rec) + "\n")
    img = loss_curve_image(log)
    rows = {}
    for k, color in PALETTE.items():
        hit = np.all(img == color, axis=-1)
        assert hit.sum() > 100, k
        rows[k] = np.nonzero(hit)[0]
    order = ["d_loss", "g_loss", "wdist", "gp"]
    for a, b in zip(order, order[1:]):  # stacked panels, no overlap
        assert rows[a].max() < rows[b].min()
    assert list(nice_ticks(25, 5000)) == [1000, 2000, 3000, 4000, 5000]
    short = tmp_path / "short.jsonl"
    short.write_text(json.dumps({"step": 25, "d_loss": 1.0}) + "\n")
    assert loss_curve_image(short).shape == img.shape
