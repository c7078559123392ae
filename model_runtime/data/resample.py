"""Frame-rate conversion of joint trajectories without aliasing.

Down-sampling first low-passes every coordinate with a Hann-windowed sinc whose cut-off is
``0.8 x`` the target Nyquist frequency (12 Hz for 30 fps), then samples at the target times by
linear interpolation. Ends are padded by odd reflection (``2 x[0] - x[k]``) so a root that walks
through the room keeps its trend at the clip edges. Up-sampling only interpolates.
"""

from __future__ import annotations

import numpy as np

CUTOFF = 0.8  # fraction of the target Nyquist frequency
HALF_WIDTH = 8  # filter half-length in target frames


def lowpass_kernel(src_fps: float, dst_fps: float) -> np.ndarray:
    """Unit-gain FIR low-pass for going from ``src_fps`` to ``dst_fps`` (``dst < src``)."""
    ratio = src_fps / dst_fps
    half = int(np.ceil(HALF_WIDTH * ratio))
    n = np.arange(-half, half + 1, dtype=np.float64)
    fc = CUTOFF * 0.5 / ratio  # cycles per source sample
    h = 2 * fc * np.sinc(2 * fc * n) * (0.5 + 0.5 * np.cos(np.pi * n / (half + 1)))
    return h / h.sum()


def n_output_frames(n_frames: int, src_fps: float, dst_fps: float) -> int:
    """Frames after resampling: every target time ``k / dst_fps`` inside the source span."""
    if n_frames <= 0:
        return 0
    return int(np.floor((n_frames - 1) * dst_fps / src_fps + 1e-9)) + 1


def resample(x: np.ndarray, src_fps: float, dst_fps: float) -> np.ndarray:
    """Resample ``x`` (frames first, any trailing shape) from ``src_fps`` to ``dst_fps``."""
    if src_fps <= 0 or dst_fps <= 0:
        raise ValueError(f"frame rates must be positive, got {src_fps} -> {dst_fps}")
    x = np.asarray(x, dtype=np.float64)
    f = x.shape[0]
    if f == 0 or src_fps == dst_fps:
        return x.copy()
    flat = x.reshape(f, -1)
    if dst_fps < src_fps and f > 1:
        h = lowpass_kernel(src_fps, dst_fps)
        half = len(h) // 2
        k = np.arange(1, half + 1)
        ki = np.minimum(k, f - 1)
        head = 2 * flat[0] - flat[ki][::-1]
        tail = 2 * flat[-1] - flat[f - 1 - ki]
        padded = np.concatenate([head, flat, tail])
        # correlate every column with the (symmetric) kernel, one tap at a time
        out = np.zeros_like(flat)
        for k, hk in enumerate(h):
            out += hk * padded[k : k + f]
        flat = out
    n = n_output_frames(f, src_fps, dst_fps)
    t = np.arange(n) * (src_fps / dst_fps)
    i0 = np.minimum(np.floor(t + 1e-9).astype(np.int64), f - 1)
    i1 = np.minimum(i0 + 1, f - 1)
    w = np.clip(t - i0, 0.0, 1.0)[:, None]
    out = flat[i0] * (1 - w) + flat[i1] * w
    return out.reshape((n,) + x.shape[1:])
