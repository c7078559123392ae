"""Read and write the safetensors layout with numpy only (no pickle, nothing executed).

Layout: 8-byte little-endian header length ``n``, ``n`` bytes of UTF-8 JSON (padded with spaces to
a multiple of 8), then the raw little-endian tensor bytes. The header maps each tensor name to
``{"dtype", "shape", "data_offsets": [begin, end]}`` (offsets into the byte buffer) and may hold a
``"__metadata__"`` object of string values. Files written here open with the ``safetensors``
package and the other way round.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .atomic import atomic_write

DTYPES = {
    "F64": "<f8", "F32": "<f4", "F16": "<f2", "I64": "<i8", "I32": "<i4", "I16": "<i2",
    "I8": "i1", "U8": "u1", "U16": "<u2", "U32": "<u4", "U64": "<u8", "BOOL": "?",
}  # fmt: skip
CODES = {np.dtype(v): k for k, v in DTYPES.items()}
MAX_HEADER = 64 * 1024 * 1024
# Largest dimension accepted in a header: far above any generator tensor, far below what would
# overflow the products numpy computes in int64.
MAX_DIM = 1 << 40


class CheckpointError(ValueError):
    """A model file that cannot be used; the message names the file, what was expected and found."""


def write_safetensors(path, tensors: dict[str, np.ndarray], metadata: dict[str, str] | None = None):
    """Write ``tensors`` atomically (temporary name in the same folder, then rename)."""
    path = Path(path)
    header: dict = {}
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    arrays = []
    offset = 0
    for name in sorted(tensors):
        a = np.asarray(tensors[name])
        dt = a.dtype.newbyteorder("<") if a.dtype.byteorder == ">" else a.dtype
        if dt not in CODES:
            raise CheckpointError(f"{path}: tensor {name!r} has unsupported dtype {a.dtype}")
        a = np.asarray(a, dtype=dt, order="C")
        header[name] = {
            "dtype": CODES[dt], "shape": list(a.shape), "data_offsets": [offset, offset + a.nbytes]
        }  # fmt: skip
        arrays.append(a)
        offset += a.nbytes
    raw = json.dumps(header, separators=(",", ":")).encode("utf-8")
    raw += b" " * (-len(raw) % 8)

    def write(fh):
        fh.write(len(raw).to_bytes(8, "little"))
        fh.write(raw)
        for a in arrays:
            fh.write(a.tobytes())

    return atomic_write(path, write, sync=True)


def read_safetensors(path, data: bytes | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Read a safetensors file: ``(tensors, metadata)``; malformed files raise CheckpointError."""
    path = Path(path)
    if data is None:
        data = path.read_bytes()
    size = len(data)
    if size < 8:
        raise CheckpointError(f"{path}: expected a safetensors file, found only {size} bytes")
    n = int.from_bytes(data[:8], "little")
    if n > min(size - 8, MAX_HEADER):
        raise CheckpointError(
            f"{path}: header length {n} exceeds the file ({size} bytes): truncated or not safetensors"
        )
    try:
        header = json.loads(data[8 : 8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: safetensors header is not valid JSON ({exc})") from exc
    except RecursionError:
        raise CheckpointError(f"{path}: safetensors header is nested too deeply") from None
    if not isinstance(header, dict):
        raise CheckpointError(f"{path}: safetensors header must be a JSON object")
    metadata = header.pop("__metadata__", None) or {}
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise CheckpointError(f"{path}: __metadata__ must be an object of strings")
    buf = memoryview(data)[8 + n :]
    tensors = {}
    spans = []
    for name, info in header.items():
        where = f"{path}: tensor {name!r}"
        if not isinstance(info, dict) or not {"dtype", "shape", "data_offsets"} <= set(info):
            raise CheckpointError(
                f"{where}: expected dtype, shape and data_offsets, found {info!r}"
            )
        dt = DTYPES.get(info["dtype"])
        if dt is None:
            raise CheckpointError(f"{where}: unsupported dtype {info['dtype']!r}")
        shape, offs = info["shape"], info["data_offsets"]
        if not (
            isinstance(shape, list)
            and len(shape) <= 8
            and all(type(s) is int and 0 <= s <= MAX_DIM for s in shape)
        ):
            raise CheckpointError(
                f"{where}: bad shape {shape!r} (at most 8 integer sizes from 0 to 2**40)"
            )
        if not (isinstance(offs, list) and len(offs) == 2 and all(type(o) is int for o in offs)):
            raise CheckpointError(f"{where}: bad data_offsets {offs!r}")
        begin, end = offs
        nbytes = math.prod(shape) * np.dtype(dt).itemsize  # Python ints: no overflow
        if not 0 <= begin <= end <= len(buf):
            raise CheckpointError(
                f"{where}: data [{begin}, {end}) lies outside the {len(buf)} data bytes (truncated?)"
            )
        if end - begin != nbytes:
            raise CheckpointError(
                f"{where}: shape {shape} {info['dtype']} needs {nbytes} bytes, found {end - begin}"
            )
        spans.append((begin, end, name))
        arr = np.frombuffer(buf[begin:end], dtype=dt).reshape(shape)
        tensors[name] = arr.astype(arr.dtype.newbyteorder("="), copy=True)
    spans.sort()
    for (_, e0, n0), (b1, _, n1) in zip(spans, spans[1:]):
        if b1 < e0:
            raise CheckpointError(f"{path}: tensors {n0!r} and {n1!r} overlap")
    return tensors, metadata
