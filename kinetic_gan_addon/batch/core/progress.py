"""A one-line progress bar with rate and ETA (a line per clip when the stream is not a terminal)."""

import time


def _hms(seconds: float) -> str:
    s = int(round(max(seconds, 0)))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    def __init__(self, total: int, frames_per_item: int, stream, width: int = 24):
        self.total, self.frames_per_item = total, frames_per_item
        self.stream, self.width = stream, width
        self.start = time.perf_counter()
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._drawn = False

    def line(self, done: int, label: str = "") -> str:
        elapsed = time.perf_counter() - self.start
        frac = done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        fps = done * self.frames_per_item / elapsed if elapsed > 0 else 0.0
        eta = elapsed / done * (self.total - done) if done else 0.0
        return (
            f"[{bar:<{self.width}}] {done}/{self.total} clips  {fps:5.1f} frames/s  "
            f"elapsed {_hms(elapsed)}  ETA {_hms(eta)}  {label}"
        )

    def update(self, done: int, label: str = "") -> None:
        text = self.line(done, label)
        if self.tty:
            print("\r" + text, end="", file=self.stream, flush=True)
            self._drawn = True
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self._drawn:
            print(file=self.stream, flush=True)
