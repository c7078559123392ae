"""``python -m model_runtime.compose --bench``: seams, long walks and speed of ``compose``.

Prints, for a walk -> two other classes sequence and a long walk: the largest frame-to-frame
joint step at segment bounds and window seams against the 99.9th percentile of the steps inside
real windows (``--data``), the long walk's mean root speed against real walks, foot skating,
and seconds of motion per second of CPU.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..normalisation import to_metres
from ..skeletons import get_skeleton
from . import DEFAULT_OVERLAP, compose, frame_steps


def bench(model: str = "default", data: str = "", seconds: float = 10.0, seed: int = 0) -> dict:
    """Seam continuity, long-walk root speed, seam skating and speed of :func:`compose`."""
    from .. import load_generator
    from ..train.metrics.kinematics import foot_skating

    g = load_generator(model, backend="numpy")
    fps = float(g.config.fps)
    names = get_skeleton(g.config.skeleton).joint_names
    feet = [names.index("FootLeft"), names.index("FootRight")]
    classes = list(g.classes)
    walk = "walk" if "walk" in classes else classes[0]
    others = [c for c in classes if c != walk][:2] or [walk]
    plan = [(walk, int(2 * fps)), (others[0], int(1.5 * fps)), (others[-1], int(2 * fps))]
    t0 = time.process_time()
    seq = compose(g, plan, seed=seed)
    long = compose(g, [(walk, int(seconds * fps))], seed=seed + 1)
    cpu = time.process_time() - t0
    motion_s = (len(seq.joints) + len(long.joints)) / fps
    t, k = g.config.t_size, DEFAULT_OVERLAP
    seams = [b for b, _ in seq.bounds[1:]]
    seams += list(range(t, len(long.joints), t - k))  # where a window's new frames begin
    steps = np.concatenate([frame_steps(seq.joints), frame_steps(long.joints)])
    seam_steps = []
    for s in seams[: len(seq.bounds) - 1]:
        seam_steps.append(frame_steps(seq.joints[max(s - k - 1, 0) : s + 1]).max())
    for s in seams[len(seq.bounds) - 1 :]:
        seam_steps.append(frame_steps(long.joints[max(s - k - 1, 0) : s + 1]).max())
    root = np.linalg.norm(np.diff(long.joints[:, 0, :2], axis=0), axis=-1).mean() * fps
    res = {
        "model": str(g.path.name),
        "fps": fps,
        "T": int(t),
        "motion_seconds": motion_s,
        "cpu_seconds": cpu,
        "motion_seconds_per_cpu_second": motion_s / max(cpu, 1e-9),
        "seam_step_max_m": float(max(seam_steps)) if seam_steps else 0.0,
        "inside_step_p999_m": float(np.percentile(steps, 99.9)),
        "walk_root_speed": float(root),
        "walk_seam_skate": foot_skating(long.joints[None], feet, fps)["foot_skate"],
    }
    if data:
        res.update(_real_figures(data, walk, feet))
        res["seam_vs_real_p999"] = res["seam_step_max_m"] / res["real_step_p999_m"]
        res["walk_speed_vs_real"] = res["walk_root_speed"] / res["real_walk_root_speed"]
    return res


def _real_figures(path: str, walk: str, feet: list[int]) -> dict:

    with np.load(path, allow_pickle=False) as z:
        x, y = z["x"], z["y"]
        names = [str(c) for c in z["class_names"]]
        lo, hi = z["norm_min"], z["norm_max"]
        fps = float(np.asarray(z["fps"]).reshape(-1)[0])
    j = to_metres(x, lo, hi)  # (N, T, V, 3) metres
    steps = np.linalg.norm(np.diff(j, axis=1), axis=-1).max(axis=2)
    out = {"real_step_p999_m": float(np.percentile(steps, 99.9))}
    if walk in names:
        w = j[y == names.index(walk)]
        speed = np.linalg.norm(np.diff(w[:, :, 0, :2], axis=1), axis=-1).mean() * fps
        out["real_walk_root_speed"] = float(speed)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m model_runtime.compose",
                                description="Benchmark compose(): seams, long walks, speed.")  # fmt: skip
    p.add_argument("--bench", action="store_true", help="run the benchmark (the only command)")
    p.add_argument("--model", default="default")
    p.add_argument("--data", default="", help="a prepared .npz for the real figures")
    p.add_argument("--seconds", type=float, default=10.0, help="length of the long walk")
    args = p.parse_args(argv)
    if not args.bench:
        p.print_help()
        return 2
    res = bench(args.model, args.data, args.seconds)
    for k, v in res.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
