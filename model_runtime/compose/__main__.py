"""``python -m model_runtime.compose --bench``: seams, long walks and speed of ``compose``.

Prints, for a walk -> two other classes sequence and ``--walks`` long walks: the largest
frame-to-frame joint step at segment bounds and window seams against the 99.9th percentile of
the steps inside real windows (``--data``), the long walks' mean root speed and foot skating
(near seams and away from them) against real walks, and seconds of motion per second of CPU.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..normalisation import to_metres
from ..skeletons import get_skeleton
from ..train.metrics.kinematics import contact_speeds, foot_skating
from . import DEFAULT_OVERLAP, compose, frame_steps


def bench(
    model: str = "default", data: str = "", seconds: float = 10.0, seed: int = 0, walks: int = 8
) -> dict:
    """Seam continuity, long-walk root speed, foot skating near seams and away from them, and
    the speed of :func:`compose`."""
    from .. import load_generator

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
    longs = [compose(g, [(walk, int(seconds * fps))], seed=seed + 1 + i) for i in range(walks)]
    cpu = time.process_time() - t0
    motion_s = (len(seq.joints) + sum(len(w.joints) for w in longs)) / fps
    k = DEFAULT_OVERLAP
    steps = np.concatenate([frame_steps(s.joints) for s in [seq, *longs]])
    # the largest step from a seam's first frame to one past its last: the cross-fade and the
    # step into the new window's own frames
    seam_steps = [
        frame_steps(s.joints[max(a - 1, 0) : b + 1]).max()
        for s in [seq, *longs]
        for a, b in s.seams
    ]
    root = np.mean(
        [np.linalg.norm(np.diff(w.joints[:, 0, :2], axis=0), axis=-1).mean() * fps for w in longs]
    )
    near, away = _skate_split(longs, feet, fps, margin=2)
    res = {
        "model": str(g.path.name),
        "fps": fps,
        "T": int(g.config.t_size),
        "overlap": k,
        "walks": walks,
        "motion_seconds": motion_s,
        "cpu_seconds": cpu,
        "motion_seconds_per_cpu_second": motion_s / max(cpu, 1e-9),
        "seam_step_max_m": float(max(seam_steps)) if seam_steps else 0.0,
        "inside_step_p999_m": float(np.percentile(steps, 99.9)),
        "walk_root_speed": float(root),
        "walk_skate": float(np.concatenate([near, away]).mean()),
        "walk_skate_near_seams": float(near.mean()) if len(near) else 0.0,
        "walk_skate_away_from_seams": float(away.mean()) if len(away) else 0.0,
    }
    if data:
        res.update(_real_figures(data, walk, feet))
        res["seam_vs_real_p999"] = res["seam_step_max_m"] / res["real_step_p999_m"]
        res["walk_speed_vs_real"] = res["walk_root_speed"] / res["real_walk_root_speed"]
        res["walk_skate_vs_real"] = res["walk_skate"] / res["real_walk_skate"]
    return res


def _skate_split(seqs, feet: list[int], fps: float, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal speeds (m/s) of the ``feet`` in ground contact (the same rule as
    :func:`~model_runtime.train.metrics.kinematics.foot_skating`), split into the steps within
    ``margin`` frames of a seam and the rest."""
    near, away = [], []
    for s in seqs:
        speed, contact = contact_speeds(s.joints[None], feet, fps)
        speed, contact = speed[0], contact[0]  # (T-1, F)
        at_seam = np.zeros(len(speed), bool)
        for a, b in s.seams:
            at_seam[max(a - margin, 0) : b + margin] = True
        near.append(speed[contact & at_seam[:, None]])
        away.append(speed[contact & ~at_seam[:, None]])
    return np.concatenate(near), np.concatenate(away)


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
        out["real_walk_skate"] = foot_skating(w, feet, fps)["foot_skate"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m model_runtime.compose",
                                description="Benchmark compose(): seams, long walks, speed.")  # fmt: skip
    p.add_argument("--bench", action="store_true", help="run the benchmark (the only command)")
    p.add_argument("--model", default="default")
    p.add_argument("--data", default="", help="a prepared .npz for the real figures")
    p.add_argument("--seconds", type=float, default=10.0, help="length of each long walk")
    p.add_argument("--walks", type=int, default=8, help="long walks, seeds 1..N")
    args = p.parse_args(argv)
    if not args.bench:
        p.print_help()
        return 2
    res = bench(args.model, args.data, args.seconds, walks=args.walks)
    for k, v in res.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
