"""Per-clip rendering: :func:`render_clip` is a plain function any worker process can call (bpy).

A process keeps one generator and one :class:`~.stage.Stage` per spec (built on first use). A
clip is rendered into a staging folder ``clips/.<clip>.<pid>.partial/``; when every file is
complete they are renamed into ``clips/<clip>/`` and their manifest entries (path, bytes,
sha256) are returned. The caller — the driver, never a worker — appends the manifest row.
Nothing stays behind from one clip to the next (no data-block, no freed heap kept resident:
:mod:`.memory`), so a process may render any number of clips.
"""

import os
import re
import shutil
from pathlib import Path

import numpy as np

from ...compat import render as compat_render
from ..core import channels, clipdata, files, manifest, memory, motion, png
from ..core.plan import PlanItem
from ..core.spec import Spec

CLIPS = "clips"
PREVIEW = "preview.png"
# Every name render_clip can put into a clip folder (a PNG-frame folder holds ######.png files).
_OUR_FILE = re.compile(
    r"^(labels\.json|preview\.png|(rig_)?joints3d\.npy|(rig_)?joints2d_C[0-9]{3,}(_inframe)?\.npy"
    r"|visibility_C[0-9]{3,}\.npy"
    r"|S[0-9]{3,}C[0-9]{3,}P[0-9]{3,}R[0-9]{3,}A[0-9]{3,}"
    r"(\.mp4|\.skeleton|(_mask|_depth)?/[0-9]{6}\.png))$"
)


class Worker:
    def __init__(self, spec: Spec, engine: str | None = None):
        self.spec = spec
        self.generator, self.info = motion.load(spec)
        compat_render.avoid_lavapipe()  # before Blender's first draw in this process
        self.engine = engine or compat_render.resolve_engine(spec.render.engine)
        from .stage import Stage

        self.stage = Stage(spec, self.engine)

    @property
    def render_seconds(self) -> float:
        return self.stage.render_seconds


_WORKERS: dict[str, Worker] = {}


def worker_for(spec: Spec, engine: str | None = None) -> Worker:
    """This process's worker for ``spec`` (one at a time: building a new one resets Blender)."""
    key = repr(spec)
    if key not in _WORKERS:
        _WORKERS.clear()
        _WORKERS[key] = Worker(spec, engine)
    return _WORKERS[key]


def clip_dir(out_dir: Path, item: PlanItem) -> Path:
    return Path(out_dir) / CLIPS / item.name


def render_clip(
    item: PlanItem, out_dir: Path, spec: Spec, preview: bool = False, engine=None, joints=None
) -> list[dict]:
    """Render one clip and put its files in place.

    :param item: the plan item.
    :param out_dir: the data set folder.
    :param preview: also write ``preview.png`` (frame 1, first camera) for the contact sheet.
    :param joints: ``(item.frames, 25, 3)`` world metres to render instead of the generator's
        motion (real motion capture, for comparisons such as ``tools/realism.py``).
    :returns: manifest file entries (``path`` relative to ``out_dir``, ``bytes``, ``sha256``).
    """
    worker = worker_for(spec, engine)
    out_dir = Path(out_dir)
    final = clip_dir(out_dir, item)
    final.parent.mkdir(parents=True, exist_ok=True)
    stage_dir = files.temp_path(final)
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    stage_dir.mkdir()
    try:
        drawn = None
        if joints is None:
            drawn = motion.plausible_clip_joints(
                worker.generator, worker.info, item.class_id, item.seed, item.psi, item.frames,
                item.fps, redraw=spec.motion.implausible == "redraw", segments=item.segments,
            )  # fmt: skip
            joints = drawn.joints
        elif np.shape(joints) != (item.frames, 25, 3):
            raise ValueError(
                f"joints: expected shape {(item.frames, 25, 3)}, got {np.shape(joints)}"
            )
        views = clipdata.clip_cameras(item, joints, spec.render.resolution)
        rig_joints = worker.stage.pose(item.name, joints, item.fps)
        worker.stage.light(item.lighting)
        worker.stage.pattern_floor(item.floor)
        if item.occluders or worker.stage.boxes:
            worker.stage.place_occluders(item.occluders, clipdata.mean_root(joints))
        out = spec.outputs
        traced = channels.ChannelWriter(stage_dir, views, joints, spec.render.resolution,
                                        out.masks, out.depth, out.visibility)  # fmt: skip
        if traced.wanted:
            worker.stage.trace(traced)
        names = clipdata.write_clip_data(
            stage_dir,
            item,
            spec,
            worker.info,
            joints,
            views,
            worker.stage.character_info,
            worker.engine,
            rig_joints,
            drawn=drawn,
            visibility=traced.codes,
        )
        names += traced.finish()
        rendered: list[Path] = []
        for i, view in enumerate(views):
            worker.stage.aim(i, view.extrinsic, view.camera.focal_length)
            if spec.outputs.video != "none":
                rendered += worker.stage.render_view(i, stage_dir, view.name)
        if preview:
            files.write_bytes(
                stage_dir / PREVIEW,
                png.encode(_preview(worker, views, rendered, stage_dir)),
                sync=False,
            )
            names.append(PREVIEW)
        rel = names + [p.relative_to(stage_dir).as_posix() for p in rendered]
        return _commit(stage_dir, final, out_dir, rel)
    finally:
        if stage_dir.exists():
            shutil.rmtree(stage_dir)
        memory.release_freed_heap()


def _preview(worker: Worker, views, rendered: list[Path], stage_dir: Path):
    """Frame 1 of the first camera: decoded from its video (or first PNG) when there is one,
    else rendered as a still."""
    from .stage import first_frame

    if rendered:
        return first_frame(rendered[0])
    still = stage_dir / f".still.{os.getpid()}.png"
    worker.stage.aim(0, views[0].extrinsic, views[0].camera.focal_length)
    image = worker.stage.render_still(0, still)
    still.unlink()
    return image


def _leftovers(final: Path, keep: set[str]) -> list[Path]:
    """Files an earlier attempt of this renderer left in ``final`` that this one does not make
    again (names of :data:`_OUR_FILE` only: a file of anyone else stays)."""
    found = []
    for p in final.rglob("*"):
        rel = p.relative_to(final).as_posix()
        if p.is_file() and not p.is_symlink() and rel not in keep and _OUR_FILE.match(rel):
            found.append(p)
    return found


def _commit(stage_dir: Path, final: Path, out_dir: Path, rel: list[str]) -> list[dict]:
    """Rename every staged file into ``final``, replacing the files of an unfinished earlier
    attempt; files in ``final`` that this renderer does not name are left alone."""
    if final.is_symlink() or (final.exists() and not final.is_dir()):
        raise FileExistsError(f"{final}: exists and is not a clip folder")
    final.mkdir(exist_ok=True)
    for old in _leftovers(final, set(rel)):
        old.unlink()
    for name in rel:
        dst = final / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        files.move_into_place(stage_dir / name, dst)
    files.fsync_dir(final)
    return [manifest.file_entry(out_dir, final / name) for name in sorted(rel)]
