"""``python -m kinetic_gan_addon.batch memory-bench``: resident memory per clip over a long run.

Renders many small clips (default 500: one class of the bundled model, 16 frames at 64×48, one
camera, Workbench, the spec's default character or ``--kind``) through the driver's per-clip
code (``worker.render_clip``, then the manifest row) in this one process, and reads the resident
memory (``VmRSS``) after every clip. Reported: MB after the first clip and after the last, the
slope in MB per clip (least squares over the clips after the warm-up, whose first renders fill
caches: shaders, the GPU driver's pools, the allocator's heap), what that slope makes of
100,000 clips, the data-block collections of ``bpy.data`` that grew after the warm-up, and the
Python objects alive (``gc``) at the end of the warm-up and of the run. Resident memory depends
on the machine and its load; the data-block counts do not (``tests/test_batch_memory.py``
checks them).
"""

import gc
import json
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np

from ..core import driver, manifest, memory
from . import bench, worker

# Appended to the bench's built-in spec (frames and resolution set there).
EXTRA_SPEC = """
[[cameras]]
azimuth = 0

[outputs]
contact_sheet = false
"""


def _default_spec(folder: Path, clips: int, model: str, kind: str | None) -> Path:
    character = f'\n[character]\nkind = "{kind}"\n' if kind else ""
    return bench.default_spec(
        folder,
        clips,
        model,
        frames=16,
        resolution=(64, 48),
        extra=EXTRA_SPEC + character,
        name="memory.toml",
    )


def _gpu_backend() -> str:
    """The GPU backend Blender draws with (after the first render), or "?" where bpy does not
    say (4.x in background)."""
    import gpu

    try:
        return f"{gpu.platform.backend_type_get()} ({gpu.platform.renderer_get()})"
    except SystemError:
        return "?"


def slope(samples: list[float], warmup: int) -> float:
    """Least-squares MB per clip over ``samples`` (one per clip) after the first ``warmup``."""
    y = np.asarray(samples[warmup:], dtype=np.float64)
    if len(y) < 2:
        return float("nan")
    x = np.arange(len(y), dtype=np.float64)
    return float(np.polyfit(x, y, 1)[0])


def run(
    spec_path: Path | None,
    clips: int,
    out: Path | None,
    model: str = "default",
    kind: str | None = None,
    warmup: int = 50,
) -> dict:
    with tempfile.TemporaryDirectory(prefix="kgan_memory_") as tmp:
        tmp = Path(tmp)
        own_spec = spec_path is not None
        spec_path = Path(spec_path) if own_spec else _default_spec(tmp, clips, model, kind)
        target = Path(out) if out else tmp / "out"
        p = driver.prepare(spec_path)
        w = worker.worker_for(p.spec)
        target.mkdir(parents=True, exist_ok=True)
        items = p.plan[:clips]
        warmup = min(warmup, max(0, len(items) - 2))
        rss, counts, objects = [], None, None
        start = time.perf_counter()
        for i, item in enumerate(items):
            entries = worker.render_clip(item, target, p.spec)
            manifest.append(target, driver._row(item, entries))
            rss.append(memory.rss_mb())
            if i + 1 == warmup or (warmup == 0 and i == 0):
                counts = memory.datablock_counts(bpy.data)
                objects = len(gc.get_objects())
        seconds = time.perf_counter() - start
        end_counts = memory.datablock_counts(bpy.data)
        end_objects = len(gc.get_objects())
    per_clip = slope(rss, warmup)
    return {
        "blender": bpy.app.version_string,
        "gpu": _gpu_backend(),
        "character": w.stage.character_info["kind"],
        "clips": len(items),
        "frames_per_clip": p.spec.motion.frames * len(p.spec.cameras),
        "resolution": list(p.spec.render.resolution),
        "engine": w.engine,
        "warmup_clips": warmup,
        "rss_first_mb": round(rss[0], 1),
        "rss_warm_mb": round(rss[warmup - 1] if warmup else rss[0], 1),
        "rss_last_mb": round(rss[-1], 1),
        "rss_max_mb": round(max(rss), 1),
        "slope_mb_per_clip": round(per_clip, 4),
        "per_100k_clips_gb": round(per_clip * 100_000 / 1024, 2),
        "datablocks_grown": {k: list(v) for k, v in memory.grown(counts, end_counts).items()},
        "python_objects": [objects, end_objects],
        "seconds_per_clip": round(seconds / len(items), 3),
    }


def main(args) -> None:
    r = run(args.spec, args.clips, args.out, args.model, args.kind, args.warmup)
    grown = ", ".join(f"{k} {a}→{b}" for k, (a, b) in r["datablocks_grown"].items()) or "none"
    print(
        f"Blender {r['blender']}, GPU {r['gpu']}, {r['character']}: {r['clips']} clips of "
        f"{r['frames_per_clip']} frames at {r['resolution'][0]}x{r['resolution'][1]} "
        f"({r['engine']}, {r['seconds_per_clip']:.2f} s/clip); resident {r['rss_first_mb']:.0f} MB "
        f"after the first clip, {r['rss_warm_mb']:.0f} MB after {r['warmup_clips']} (warm-up), "
        f"{r['rss_last_mb']:.0f} MB at the end; slope {r['slope_mb_per_clip']:+.4f} MB/clip "
        f"({r['per_100k_clips_gb']:+.2f} GB per 100,000 clips); data-blocks grown: {grown}; "
        f"Python objects {r['python_objects'][0]} → {r['python_objects'][1]}"
    )
    print(json.dumps(r, sort_keys=True, ensure_ascii=False))
