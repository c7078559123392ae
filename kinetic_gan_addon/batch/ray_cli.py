"""``python -m kinetic_gan_addon.batch.ray_cli render SPEC --out DIR [--address A] [--workers N]``
and ``… bench SPEC``: the Ray engine's own command line (the batch command's ``--engine ray``
calls the same :func:`.ray_engine.render`)."""

import argparse
import sys

from .core.spec import SpecError


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m kinetic_gan_addon.batch.ray_cli",
        description="Render a batch spec on a Ray cluster (docs/CLUSTER.md).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a data set on Ray")
    r.add_argument("spec", help="the spec file (TOML)")
    r.add_argument("--out", required=True, help="output folder, shared by every node")
    r.add_argument("--shard", metavar="i/N", help="render only shard i of N (1-based)")
    add_ray_arguments(r)
    b = sub.add_parser("bench", help="clips/hour: local renderer vs Ray with 1 and 2 workers")
    b.add_argument("spec", help="the spec file (TOML)")
    b.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (1 2)")
    b.add_argument("--repeat", type=int, default=1, help="rounds; the fastest of each is kept")
    b.add_argument("--out", help="keep the data sets here (default: a temporary folder)")
    return ap


def add_ray_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--address",
        help="Ray cluster to use: 'auto' or HOST:PORT (default: a private cluster on this machine)",
    )
    p.add_argument("--workers", type=int, help="clips at once (default: every CPU of the cluster)")


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    from .core.ray_engine import RayMissing

    try:
        if args.command == "render":
            from .blender import ray_tasks
            from .core import ray_engine

            summary = ray_engine.render(
                args.spec, args.out, args.shard, address=args.address, workers=args.workers,
                tasks=ray_tasks,
            )  # fmt: skip
            return 130 if summary["stopped_by"] else 0
        from . import ray_bench

        ray_bench.run(args.spec, tuple(args.workers), args.out, args.repeat)
        return 0
    except (SpecError, RayMissing) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: clips in flight were discarded; run again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
