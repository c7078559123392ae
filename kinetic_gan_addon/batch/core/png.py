"""A small PNG writer/reader for 8-bit RGB images, 8- and 16-bit grey label images (masks,
depth) and the data set's contact sheet (no bpy).

The reader handles what this module writes (8-bit RGB or RGBA, 8- or 16-bit grey, row filters
None/Sub/Up, no interlacing).
"""

import struct
import zlib
from pathlib import Path

import numpy as np

from . import files

_SIG = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode(image: np.ndarray) -> bytes:
    """(H, W, 3) uint8 (RGB), or (H, W) uint8 / uint16 (grey) → PNG bytes."""
    image = np.asarray(image)
    if image.ndim == 2 and image.dtype in (np.uint8, np.uint16):
        h, w = image.shape
        bits = 8 * image.dtype.itemsize
        data = np.ascontiguousarray(image, dtype=">u2" if bits == 16 else np.uint8)
        rows = np.concatenate([np.zeros((h, 1), np.uint8), data.view(np.uint8).reshape(h, -1)], 1)
        ihdr = struct.pack(">IIBBBBB", w, h, bits, 0, 0, 0, 0)
        return _png(ihdr, rows)
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) RGB or (H, W) uint8/uint16 grey, got {img.shape}")
    h, w, _ = img.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1)
    return _png(struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0), rows)


def _png(ihdr: bytes, rows: np.ndarray) -> bytes:
    return (
        _SIG
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def write(path: Path, image: np.ndarray) -> Path:
    return files.write_bytes(Path(path), encode(image))


def read(path: Path) -> np.ndarray:
    """PNG file → (H, W, 3) uint8 (alpha dropped), or (H, W) uint8 / uint16 for grey."""
    data = Path(path).read_bytes()
    if not data.startswith(_SIG):
        raise ValueError(f"{path}: not a PNG file")
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    w, h, depth, ctype, _, _, interlace = header
    grey = ctype == 0 and depth in (8, 16)
    if not (grey or (depth == 8 and ctype in (2, 6))) or interlace:
        raise ValueError(
            f"{path}: only 8-bit RGB/RGBA and 8/16-bit grey non-interlaced PNGs are supported"
        )
    bpp = depth // 8 if grey else 3 if ctype == 2 else 4
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * bpp)
    filters = raw[:, 0]
    if np.any(filters > 2):
        raise ValueError(f"{path}: row filters other than None/Sub/Up are not supported")
    out = raw[:, 1:].astype(np.int64)
    for y in range(h):
        if filters[y] == 1:  # Sub: running sum per channel
            row = out[y].reshape(w, bpp)
            out[y] = (np.cumsum(row, axis=0) & 255).reshape(-1)
        elif filters[y] == 2 and y > 0:  # Up
            out[y] = (out[y] + out[y - 1]) & 255
    if grey:
        pixels = out.astype(np.uint8).reshape(h, w * bpp)
        return pixels.view(">u2").astype(np.uint16) if bpp == 2 else pixels
    return out.reshape(h, w, bpp)[..., :3].astype(np.uint8)


def contact_sheet(tiles: list[np.ndarray], columns: int = 4, pad: int = 2) -> np.ndarray:
    """Tile equally sized (H, W, 3) images into one sheet, row by row."""
    if not tiles:
        raise ValueError("no images for the contact sheet")
    h, w, _ = tiles[0].shape
    columns = max(1, min(columns, len(tiles)))
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * (h + pad) + pad, columns * (w + pad) + pad, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        sheet[y : y + h, x : x + w] = tile[:h, :w]
    return sheet
