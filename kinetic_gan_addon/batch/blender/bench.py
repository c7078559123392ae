"""``python -m kinetic_gan_addon.batch bench``: clips/hour and the pipeline's overhead.

Renders a spec (default: one class of the bundled model, 320×240 Workbench, the three default
cameras, 32 frames per clip) into a fresh folder with the per-clip code of the driver, and the
same frames again with nothing but the engine (``render.render(animation=True)`` on the
same scene, same cameras). Overhead = (pipeline time − bare engine time) / bare engine time,
both measured without the one-off start-up (model load, GL probe, scene build), which is
reported separately. Pipeline and bare renders alternate clip by clip, so that changes in the
machine's load affect both alike; on a shared machine the engine's own time still varies by
±5–10 % between identical renders, so the share of time spent outside the engine is reported too
(it does not depend on that noise).
"""

import dataclasses
import json
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np

from ..core import driver, manifest
from ..core.spec import ENGINES, SpecError
from . import worker
from .stage import quiet_stdout

DEFAULT_SPEC = """\
[model]
path = "{model}"

[motion]
classes = ["{cls}"]
clips_per_class = {clips}
frames = {frames}
seed = 0

[render]
engine = "BLENDER_WORKBENCH"
resolution = [{width}, {height}]
{extra}"""


def default_spec(
    folder: Path,
    clips: int,
    model: str,
    frames: int = 32,
    resolution: tuple[int, int] = (320, 240),
    extra: str = "",
    name: str = "bench.toml",
) -> Path:
    """Write the built-in bench spec (the model's first class, ``clips`` clips, Workbench) into
    ``folder``; ``extra`` is TOML appended to it (cameras, outputs, character)."""
    from ..core import motion
    from ..core.spec import spec_from_dict

    p = folder / name
    _, info = motion.load(spec_from_dict({"model": {"path": model}}, p))
    text = DEFAULT_SPEC.format(
        model=model,
        cls=info.class_names[0],
        clips=clips,
        frames=frames,
        width=resolution[0],
        height=resolution[1],
        extra=extra,
    )
    p.write_text(text, "utf-8")
    return p


def bare_render(stage, folder: Path) -> float:
    """Seconds the engine alone takes to render every camera of the current clip again."""
    sc = stage.scene
    total = 0.0
    for i, cam in enumerate(stage.cameras):
        sc.camera = cam
        sc.render.filepath = str(folder / f"bare_{i}_")
        start = time.perf_counter()
        with quiet_stdout():
            bpy.ops.render.render(animation=True, scene=sc.name)
        total += time.perf_counter() - start
        for f in folder.glob(f"bare_{i}_*"):
            f.unlink()
    return total


def with_render(p: driver.Prepared, engine: str | None, samples: int | None) -> driver.Prepared:
    """``p`` with its spec's ``[render] engine`` and ``samples`` replaced where given (the same
    plan: clips, cameras, lighting and bodies do not depend on the engine)."""
    if engine is None and samples is None:
        return p
    if engine is not None and engine not in ENGINES:
        raise SpecError(f"--render-engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    if samples is not None and samples < 1:
        raise SpecError(f"--samples: expected a whole number >= 1, got {samples}")
    r = p.spec.render
    render = dataclasses.replace(
        r, engine=engine or r.engine, samples=samples if samples is not None else r.samples
    )
    return dataclasses.replace(p, spec=dataclasses.replace(p.spec, render=render))


def run(
    spec_path: Path | None,
    clips: int,
    out: Path | None,
    model: str = "default",
    engine: str | None = None,
    samples: int | None = None,
) -> dict:
    """Each clip goes through the pipeline, then its frames through the bare engine, in turn
    (so that a change in machine load hits both alike). ``engine`` and ``samples`` override the
    spec's ``[render]`` (to bench one spec with every engine)."""
    with tempfile.TemporaryDirectory(prefix="kgan_bench_") as tmp:
        tmp = Path(tmp)
        own_spec = spec_path is not None
        spec_path = Path(spec_path) if own_spec else default_spec(tmp, clips, model)
        target = Path(out) if out else tmp / "out"
        t0 = time.perf_counter()
        p = with_render(driver.prepare(spec_path), engine, samples)
        w = worker.worker_for(p.spec)
        target.mkdir(parents=True, exist_ok=True)
        startup = time.perf_counter() - t0
        previews = driver.preview_names(p.plan, p.spec.outputs.contact_sheet_clips)
        pipeline = bare = 0.0
        ratios = []  # per clip: pipeline time / bare engine time
        engine_start = w.render_seconds
        items = p.plan[:clips] if own_spec else p.plan
        for item in items:
            start = time.perf_counter()
            entries = worker.render_clip(item, target, p.spec, preview=item.name in previews)
            manifest.append(target, driver._row(item, entries))
            clip_s = time.perf_counter() - start
            bare_s = bare_render(w.stage, tmp)
            pipeline, bare = pipeline + clip_s, bare + bare_s
            ratios.append(clip_s / bare_s)
        start = time.perf_counter()
        driver.finish(target, p)
        pipeline += time.perf_counter() - start
    n = len(items)
    frames = n * p.spec.motion.frames * len(p.spec.cameras)
    return {
        "clips": n,
        "frames": frames,
        "resolution": list(p.spec.render.resolution),
        "engine": w.engine,
        "samples": p.spec.render.samples,
        "startup_s": round(startup, 3),
        "pipeline_s": round(pipeline, 3),
        "engine_inside_pipeline_s": round(w.render_seconds - engine_start, 3),
        "bare_engine_s": round(bare, 3),
        "clips_per_hour": round(3600.0 * n / pipeline, 1),
        "frames_per_s": round(frames / pipeline, 2),
        "bare_frames_per_s": round(frames / bare, 2),
        "overhead_pct": round(100.0 * (pipeline - bare) / bare, 1),
        "median_clip_overhead_pct": round(100.0 * (float(np.median(ratios)) - 1.0), 1),
        "non_engine_pct": round(
            100.0 * (pipeline - (w.render_seconds - engine_start)) / pipeline, 1
        ),
    }


def main(args) -> None:
    result = run(args.spec, args.clips, args.out, args.model, args.render_engine, args.samples)
    print(
        f"{result['clips']} clips, {result['frames']} frames at {result['resolution'][0]}x"
        f"{result['resolution'][1]} ({result['engine']}): {result['clips_per_hour']:.0f} clips/hour, "
        f"{result['frames_per_s']:.1f} frames/s; bare engine {result['bare_frames_per_s']:.1f} frames/s; "
        f"overhead {result['overhead_pct']:+.1f}% (median per clip "
        f"{result['median_clip_overhead_pct']:+.1f}%), time outside the engine "
        f"{result['non_engine_pct']:.1f}% (start-up {result['startup_s']:.1f} s, not included)"
    )
    print(json.dumps(result, sort_keys=True))
