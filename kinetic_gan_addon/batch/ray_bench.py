"""Clips/hour of the local renderer against Ray with 1 and 2 (or more) workers, same spec.

Every run renders the whole spec into its own folder, so each is a fresh data set (and every
manifest must equal the local one); the rates use the render loop (set-up excluded: model,
scene, Ray workers), and the wall rates include it. The per-task overhead is what the driver measures around a task minus the time inside it,
with one worker (one clip in flight); the per-clip difference of Ray with one worker against
the local loop is printed beside it.
"""

import io
import sys
import tempfile
from pathlib import Path

from .blender import ray_tasks, worker
from .core import driver, manifest, ray_engine


def _rates(s: dict) -> dict:
    clips = s["clips_rendered"]
    return {
        "clips": clips,
        "loop_s": s["render_loop_s"],
        "wall_s": s["wall_s"],
        "clips_per_hour": clips * 3600.0 / s["render_loop_s"] if s["render_loop_s"] else 0.0,
        "wall_clips_per_hour": clips * 3600.0 / s["wall_s"] if s["wall_s"] else 0.0,
    }


def run(spec_path, workers=(1, 2), out=None, repeat: int = 1, stream=sys.stdout) -> dict:
    """Render ``spec_path`` locally and on a private Ray cluster with each worker count.

    :param repeat: rounds; each round runs every configuration once (local, then Ray with each
        worker count), and each configuration reports its fastest round, so that a change in the
        machine's load between configurations weighs less.
    """
    with tempfile.TemporaryDirectory(prefix="kgan_ray_bench_") as tmp:
        root = Path(out) if out else Path(tmp)
        log = io.StringIO()  # the runs' own progress output, shown only on failure
        results: dict[str, dict] = {}
        overhead = None

        def keep(name: str, summary: dict) -> None:
            r = _rates(summary)
            r["task_overhead_s"] = summary.get("task_overhead_s")
            if name not in results or r["loop_s"] < results[name]["loop_s"]:
                results[name] = r

        try:
            ray, owned = ray_engine.connect(None, max(workers))
            try:
                for round_ in range(repeat):
                    local = driver.render(spec_path, root / f"local_{round_}", stream=log,
                                          clips=worker)  # fmt: skip
                    keep("local", local)
                    for n in workers:
                        keep(
                            f"ray{n}",
                            ray_engine.render(
                                spec_path,
                                root / f"ray{n}_{round_}",
                                workers=n,
                                stream=log,
                                tasks=ray_tasks,
                            ),  # fmt: skip
                        )
            finally:
                if owned:
                    ray.shutdown()
        except BaseException:
            print(log.getvalue(), file=sys.stderr)
            raise
        overhead = results.get("ray1", {}).get("task_overhead_s")
        reference = manifest.path_of(root / "local_0").read_bytes()
        same = all(
            manifest.path_of(d).read_bytes() == reference
            for d in root.iterdir()
            if d.is_dir() and manifest.path_of(d).is_file()
        )
    report = {"runs": results, "task_overhead_s": overhead, "same_manifest": same}
    _print(report, workers, stream)
    return report


def _print(report: dict, workers, stream) -> None:
    runs = report["runs"]
    local = runs["local"]
    print(
        f"{'run':<8} {'clips':>5} {'loop s':>8} {'clips/h':>9} {'wall s':>8} {'wall clips/h':>13}",
        file=stream,
    )
    for name, r in runs.items():
        print(
            f"{name:<8} {r['clips']:>5} {r['loop_s']:>8.1f} {r['clips_per_hour']:>9.0f} "
            f"{r['wall_s']:>8.1f} {r['wall_clips_per_hour']:>13.0f}",
            file=stream,
        )
    base = runs.get(f"ray{workers[0]}")
    for n in workers:
        r = runs[f"ray{n}"]
        if local["clips_per_hour"]:
            print(
                f"ray{n} / local        {r['clips_per_hour'] / local['clips_per_hour']:.2f}x",
                file=stream,
            )
        if n != workers[0] and base["clips_per_hour"]:
            print(
                f"ray{n} / ray{workers[0]}         {r['clips_per_hour'] / base['clips_per_hour']:.2f}x",
                file=stream,
            )
    if report["task_overhead_s"] is not None and "ray1" in runs and local["clips"]:
        per_clip = (runs["ray1"]["loop_s"] - local["loop_s"]) / local["clips"]
        print(
            f"per-task overhead  {report['task_overhead_s'] * 1000:.0f} ms measured around tasks; "
            f"ray1 vs local {per_clip * 1000:+.0f} ms per clip",
            file=stream,
        )
    print(
        f"same manifest as the local run: {'yes' if report['same_manifest'] else 'NO'}", file=stream
    )
