"""Read the frame count, size and codec of an MP4 from its boxes (no ffmpeg/ffprobe needed).

Only the boxes on the path ``moov/trak/{tkhd, mdia/{hdlr, minf/stbl/{stsd, stsz}}}`` are read.
"""

import struct
from dataclasses import dataclass
from pathlib import Path

_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl"}


@dataclass(frozen=True)
class VideoInfo:
    frames: int
    width: int
    height: int
    codec: str  # sample entry type, "avc1" for H.264


class MP4Error(ValueError):
    pass


def _boxes(data: bytes, start: int, end: int):
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos : pos + 8])
        header = 8
        if size == 1:
            size = struct.unpack(">Q", data[pos + 8 : pos + 16])[0]
            header = 16
        elif size == 0:
            size = end - pos
        if size < header or pos + size > end:
            raise MP4Error(f"box {kind!r} at byte {pos} runs past the end of the file")
        yield kind, pos + header, pos + size
        pos += size


def video_info(path: str | Path) -> VideoInfo:
    """Frame count, width, height and codec of the first video track of ``path``."""
    data = Path(path).read_bytes()
    for kind, s, e in _boxes(data, 0, len(data)):
        if kind != b"moov":
            continue
        for tkind, ts, te in _boxes(data, s, e):
            if tkind != b"trak":
                continue
            info = _track(data, ts, te)
            if info is not None:
                return info
    raise MP4Error(f"{path}: no video track (is the file complete?)")


def _track(data: bytes, start: int, end: int) -> VideoInfo | None:
    found: dict = {}

    def walk(s, e):
        for kind, bs, be in _boxes(data, s, e):
            if kind in _CONTAINERS:
                walk(bs, be)
            elif kind == b"hdlr":
                found["handler"] = data[bs + 8 : bs + 12]
            elif kind == b"stsd":
                # version/flags (4) + entry count (4), then the first sample entry's size and type.
                entry_type = data[bs + 12 : bs + 16]
                # Visual sample entry: 6 reserved + 2 index + 16 pre-defined, then width, height.
                w, h = struct.unpack(">HH", data[bs + 8 + 8 + 24 : bs + 8 + 8 + 28])
                found["codec"], found["size"] = entry_type.decode("latin-1"), (w, h)
            elif kind == b"stsz":
                found["frames"] = struct.unpack(">I", data[bs + 8 : bs + 12])[0]

    walk(start, end)
    if found.get("handler") != b"vide" or "frames" not in found or "size" not in found:
        return None
    return VideoInfo(found["frames"], found["size"][0], found["size"][1], found["codec"])
