"""Command line: ``python -m model_runtime.data {prepare,from-ntu,from-authors,preview} ...``.

prepare       labelled BVH folders -> the windowed NTU-25 training set (.npz, keys in dataset.py)
from-authors  the same .npz from the authors' (N, C, T, V, M) .npy and label .pkl
from-ntu      the same .npz from a folder of NTU RGB+D .skeleton files
preview       a contact sheet (.png) of stick figures, a few windows per class
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from . import dataset
from .errors import DataFormatError
from .humanoid import UNIT_NAMES
from .labels import MAX_FPS, MIN_FPS, read_sources
from .npzio import save_npz
from .resample import resample


def _partners(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected subjects like 60,61, got {text!r}") from None


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 < v < 1.0:  # also NaN
        raise argparse.ArgumentTypeError(f"{text} is not between 0 and 1 (both excluded)")
    return v


def _fps(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and MIN_FPS <= v <= MAX_FPS):
        raise argparse.ArgumentTypeError(f"{text} is not from {MIN_FPS:g} to {MAX_FPS:g}")
    return v


def _window_options(pr: argparse.ArgumentParser) -> None:
    d = dataset.Options()
    pr.add_argument("--out", required=True, help="output .npz")
    pr.add_argument("--T", type=int, default=d.T, help=f"window length in frames (default {d.T})")
    pr.add_argument(
        "--stride", type=int, default=d.stride, help=f"window stride (default {d.stride})"
    )
    pr.add_argument(
        "--fps",
        type=_fps,
        default=d.fps,
        help=f"target frame rate, {MIN_FPS:g} to {MAX_FPS:g} (default {d.fps:g})",
    )
    pr.add_argument(
        "--min-clips",
        type=int,
        default=d.min_clips,
        help=f"drop classes with fewer clips that give a window (default {d.min_clips})",
    )
    pr.add_argument(
        "--split",
        choices=("clip", "none"),
        default=d.split,
        help="train/test split (default by clip)",
    )
    pr.add_argument(
        "--test-fraction",
        type=_fraction,
        default=d.test_fraction,
        help="share of clip groups per class in test, between 0 and 1 (default 0.2)",
    )
    pr.add_argument("--seed", type=int, default=d.seed, help="split seed (default 0)")
    pr.add_argument(
        "--yaw", action="store_true", help="rotate each window so its first frame faces +Y"
    )
    pr.add_argument(
        "--mirror", action="store_true", help="add left/right mirrored copies (label kept)"
    )
    pr.add_argument(
        "--short",
        choices=("drop", "pad"),
        default=d.short,
        help="clips shorter than T: drop (default) or hold the last frame",
    )
    pr.add_argument("--no-progress", action="store_true", help="no progress bar")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m model_runtime.data", description=__doc__.split("\n")[0]
    )
    sub = p.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("prepare", help="build the training set from labelled BVH folders")
    pr.add_argument(
        "--source", action="append", required=True, help="folder with labels.csv (repeatable)"
    )
    pr.add_argument(
        "--partners",
        type=_partners,
        action="append",
        help="subjects whose takes with the same number stay on one side (default 60,61; repeatable)",
    )
    pr.add_argument(
        "--units",
        choices=("auto", *UNIT_NAMES),
        default="auto",
        help="file unit of BVH skeletons other than the Daz one: "
        + ", ".join(f"{k} = {v}" for k, v in UNIT_NAMES.items())
        + " (default auto: from the skeleton's rest height)",
    )
    pr.add_argument(
        "--skip-bad",
        action="store_true",
        help="leave out (and list) clips that cannot be read instead of stopping",
    )
    _window_options(pr)
    fa = sub.add_parser("from-authors", help="the same .npz from the authors' data.npy + label.pkl")
    fa.add_argument("--data", required=True, help="(N, C, T, V, M) .npy")
    fa.add_argument("--labels", required=True, help="label .pkl (sample names, labels)")
    _window_options(fa)
    fn = sub.add_parser("from-ntu", help="the same .npz from a folder of NTU RGB+D .skeleton files")
    fn.add_argument("--source", required=True, help="folder of SsssCcccPpppRrrrAaaa.skeleton files")
    _window_options(fn)
    pv = sub.add_parser("preview", help="contact sheet of stick figures")
    pv.add_argument("dataset", help="an .npz written by prepare")
    pv.add_argument("--out", required=True, help="output .png")
    pv.add_argument("--per-class", type=int, default=3, help="windows per class (default 3)")
    pv.add_argument("--frames", type=int, default=8, help="frames per window (default 8)")
    return p


def _options(args, partners) -> dataset.Options:
    units = getattr(args, "units", "auto")
    return dataset.Options(
        units=None if units == "auto" else units,
        skip_bad=getattr(args, "skip_bad", False),
        T=args.T,
        stride=args.stride,
        fps=args.fps,
        min_clips=args.min_clips,
        split=args.split,
        test_fraction=args.test_fraction,
        seed=args.seed,
        yaw=args.yaw,
        mirror=args.mirror,
        short=args.short,
        partners=partners,
    )


def _write(args, data, opts, t0) -> int:
    save_npz(args.out, data)
    print(f"{'class':<24}{'clips':>6}{'train':>8}{'test':>7}")
    for name, n_clips, n_train, n_test in dataset.class_table(data):
        print(f"{name:<24}{n_clips:>6}{n_train:>8}{n_test:>7}")
    print(
        f"wrote {args.out}: {len(data['y'])} windows, T={opts.T}, stride={opts.stride}, "
        f"{opts.fps:g} fps, norm [{float(data['norm_min']):.4f}, {float(data['norm_max']):.4f}] m, "
        f"{time.perf_counter() - t0:.1f} s"
    )
    return 0


def _skeleton_summary(clips, skeletons) -> None:
    """One line per way a skeleton was mapped, with its clips."""
    groups: dict[tuple[str, str], list[str]] = {}
    for c in clips:
        if c.clip in skeletons:
            s = skeletons[c.clip]
            groups.setdefault((s.kind, s.how), []).append(c.clip)
    for (kind, how), ids in sorted(groups.items()):
        shown = ", ".join(ids if len(ids) <= 12 else ids[:10] + ["..."])
        print(f"skeleton {kind}: {how}: {len(ids)} clip(s): {shown}")


def prepare(args) -> int:
    t0 = time.perf_counter()
    opts = _options(args, tuple(args.partners) if args.partners else dataset.DEFAULT_PARTNERS)
    skipped: list = []
    clips = read_sources(args.source, skipped if opts.skip_bad else None)
    skeletons: dict = {}
    data = dataset.build(
        clips, opts, progress=not args.no_progress, skeletons=skeletons, skipped=skipped
    )
    _skeleton_summary(clips, skeletons)
    if skipped:
        print(f"skipped {len(skipped)} bad input(s) (--skip-bad):")
        for e in skipped:
            print(f"  {e}")
    return _write(args, data, opts, t0)


def convert(args) -> int:
    from . import external

    t0 = time.perf_counter()
    if args.command == "from-authors":
        clips, joints = external.from_authors(args.data, args.labels)
    else:
        clips, joints = external.from_skeleton_folder(args.source)
    if args.fps != external.NTU_FPS:
        joints = {k: resample(v, external.NTU_FPS, args.fps) for k, v in joints.items()}
    opts = _options(args, ())
    return _write(args, dataset.build(clips, opts, joints=joints), opts, t0)


def preview(args) -> int:
    from .preview import contact_sheet

    with np.load(args.dataset, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    contact_sheet(data, args.out, per_class=args.per_class, frames=args.frames)
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        commands = {
            "prepare": prepare,
            "preview": preview,
            "from-authors": convert,
            "from-ntu": convert,
        }
        return commands[args.command](args)
    except (DataFormatError, OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
