"""Command line of the batch renderer, shared by ``python -m`` and the Blender entry script."""

import argparse
import sys

from . import ray_cli  # argument definitions only; Ray itself is imported on use
from .core.spec import SpecError


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m kinetic_gan_addon.batch",
        description="Render labelled synthetic action videos from a TOML spec (docs/BATCH.md).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a data set")
    r.add_argument("spec", help="the spec file (TOML)")
    r.add_argument("--out", required=True, help="output folder (resumes what is there)")
    r.add_argument("--dry-run", action="store_true", help="print the plan and exit; write nothing")
    r.add_argument("--shard", metavar="i/N", help="render only shard i of N (1-based)")
    r.add_argument(
        "--engine", choices=("local", "ray"), default="local", help="ray: docs/CLUSTER.md"
    )
    ray_cli.add_ray_arguments(r)  # --address, --workers (used with --engine ray)
    b = sub.add_parser("bench", help="clips/hour and overhead over the bare engine render")
    b.add_argument("--spec", help="spec to benchmark (default: a built-in 320x240 Workbench spec)")
    b.add_argument("--clips", type=int, default=4, help="clips to render (default 4)")
    b.add_argument("--out", help="keep the output here (default: a temporary folder)")
    b.add_argument(
        "--model", default="default", help="model for the built-in spec (default: bundled)"
    )
    b.add_argument("--render-engine", help="render with this engine instead of the spec's")
    b.add_argument("--samples", type=int, help="render samples instead of the spec's")
    m = sub.add_parser("memory-bench", help="resident memory per clip over many small clips")
    m.add_argument("--spec", help="spec to run (default: 16 frames at 64x48, one camera)")
    m.add_argument("--clips", type=int, default=500, help="clips to render (default 500)")
    m.add_argument("--kind", choices=("body", "mannequin"), help="character of the built-in spec")
    m.add_argument("--warmup", type=int, default=50, help="clips left out of the slope (50)")
    m.add_argument("--out", help="keep the output here (default: a temporary folder)")
    m.add_argument(
        "--model", default="default", help="model for the built-in spec (default: bundled)"
    )
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == "render":
            from .core import driver

            if args.dry_run:
                driver.describe(driver.prepare(args.spec, args.shard, full=False))
                return 0
            if args.engine == "ray":
                from .blender import ray_tasks
                from .core import ray_engine  # the only path that imports Ray

                try:
                    summary = ray_engine.render(
                        args.spec, args.out, args.shard, address=args.address,
                        workers=args.workers, tasks=ray_tasks,
                    )  # fmt: skip
                except ray_engine.RayMissing as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return 2
            else:
                from .blender import worker  # bpy from here on

                summary = driver.render(args.spec, args.out, args.shard, clips=worker)
            return 130 if summary["stopped_by"] else 0
        if args.command == "memory-bench":
            from .blender import memory_bench

            memory_bench.main(args)
            return 0
        from .blender import bench

        bench.main(args)
        return 0
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        if str(exc).startswith("--shard"):
            print(f"error: {exc}", file=sys.stderr)
            return 2
        raise
    except KeyboardInterrupt:
        print(
            "interrupted: the clip in progress was discarded; run again to resume", file=sys.stderr
        )
        return 130
