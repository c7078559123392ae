"""Render the pose-check spec twice, once with the bundled model's motion and once with real
motion capture, so a pose estimator can tell the body apart from the motion (``make realism``).

    python -m tools.realism --spec examples/pose_check.toml --data data/cmu32.npz --out out/realism

writes ``out/realism/model`` (``python -m kinetic_gan_addon.batch render``: what users get) and
``out/realism/real`` (the same plan: clips, seeds, cameras, lighting, bodies; each clip's
motion is a real **test** window of its class from ``--data``, a data set made by
``python -m model_runtime.data prepare``, picked by the clip's seed, cut or padded to the
spec's frames). ``tools/pose_check.py`` then scores both (in MediaPipe's own environment). A
class the data set lacks is left out of ``real``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kinetic_gan_addon.batch.blender import worker
from kinetic_gan_addon.batch.core import driver
from model_runtime.normalisation import to_metres


def real_windows(path: Path) -> dict[str, np.ndarray]:
    """Test windows per class name: ``(N, T, 25, 3)`` world metres, Z up."""
    with np.load(path, allow_pickle=False) as z:
        names = [str(c) for c in z["class_names"]]
        test = z["split"] == "test"
        joints = to_metres(z["x"][test], z["norm_min"], z["norm_max"])
        labels = z["y"][test]
    return {n: joints[labels == i] for i, n in enumerate(names) if (labels == i).any()}


def fit(window: np.ndarray, frames: int) -> np.ndarray:
    """``window`` cut to ``frames`` frames, or padded with its last frame."""
    if len(window) >= frames:
        return window[:frames]
    return np.concatenate([window, np.repeat(window[-1:], frames - len(window), 0)])


def render_real(spec_path: Path, data: Path, out: Path) -> int:
    """The spec's plan with real test windows as motion; returns the clips rendered."""
    p = driver.prepare(spec_path)
    windows = real_windows(data)
    done = 0
    for item in p.plan:
        pool = windows.get(item.class_name)
        if pool is None or item.segments:
            continue
        pick = int(np.random.default_rng(item.seed).integers(len(pool)))
        joints = fit(pool[pick], item.frames).astype(np.float64)
        joints[..., :2] -= joints[0, 0, :2]  # start over the origin, as the model's clips do
        worker.render_clip(item, out, p.spec, joints=joints)
        done += 1
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.realism", description=__doc__.split("\n")[0])
    ap.add_argument("--spec", type=Path, default=Path("examples/pose_check.toml"))
    ap.add_argument("--data", type=Path, required=True, help="a prepared data set (.npz)")
    ap.add_argument("--out", type=Path, default=Path("out/realism"))
    args = ap.parse_args(argv)
    if not args.data.is_file():
        print(f"error: {args.data}: no such data set; make one with python -m model_runtime.data "
              "prepare (docs/DATA.md)", file=sys.stderr)  # fmt: skip
        return 2
    for sub in ("model", "real"):
        if (args.out / sub).exists():
            print(f"error: {args.out / sub} exists; use a new --out", file=sys.stderr)
            return 2
    driver.render(args.spec, args.out / "model", clips=worker)
    n = render_real(args.spec, args.data, args.out / "real")
    print(f"{n} clip(s) of real motion in {args.out / 'real'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
