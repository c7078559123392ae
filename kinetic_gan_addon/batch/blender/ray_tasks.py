"""The bodies of the Ray engine's tasks (:mod:`..core.ray_engine`), run in Ray worker processes
(bpy): set up this process's scene, render one clip with the local renderer's own
:func:`.worker.render_clip`. The worker (and so bpy) is imported inside the tasks: the process
that drives a Ray run imports this module without loading Blender."""

import os
import socket
import time
from pathlib import Path


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def prepare_task(spec, engine: str | None) -> dict:
    """Build this worker's scene for ``spec`` (checks the character file; resolves the engine)."""
    from . import worker

    w = worker.worker_for(spec, engine)
    return {"engine": w.engine, "worker": worker_name()}


def render_task(spec, item, out_dir: str, preview: bool, engine: str) -> dict:
    """Render one clip with the local renderer's code; returns its entries and timings."""
    from . import worker

    start = time.perf_counter()
    w = worker.worker_for(spec, engine)
    engine_before = w.render_seconds
    entries = worker.render_clip(item, Path(out_dir), spec, preview=preview, engine=engine)
    return {
        "clip": item.name,
        "files": entries,
        "worker": worker_name(),
        "seconds": time.perf_counter() - start,
        "engine_s": w.render_seconds - engine_before,
    }
