"""Load the generator once and make the (T, 25, 3) joints of a plan item (numpy, no bpy)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...deps import model_runtime
from .spec import Spec, SpecError


@dataclass(frozen=True)
class ModelInfo:
    class_names: list[str]
    fps: float
    t_size: int
    model_id: str  # the model file's name
    model_hash: str  # SHA-256 of the model file
    backend: str = ""  # "numpy" or "torch": the backend that generates the motions


def load(spec: Spec):
    """The spec's generator and its :class:`ModelInfo`; an unreadable model is a SpecError."""
    m = spec.model
    path = m.path if m.path == "default" else str(spec.resolved_path(m.path))
    try:
        g = model_runtime.load_generator(path, backend=m.backend, t_size=m.t_size)
    except (OSError, ValueError, ImportError) as exc:
        raise SpecError(f"{spec.path}: model.path: cannot load {path}: {exc}") from exc
    info = ModelInfo(
        class_names=list(g.classes),
        fps=float(g.config.fps),
        t_size=int(g.config.t_size),
        model_id=Path(str(g.path)).name,
        model_hash=str(g.sha256),
        backend=str(g.backend),
    )
    return g, info


def model_file(spec: Spec) -> Path:
    """The model file the spec names (``"default"``: the bundled one)."""
    return Path(
        model_runtime.resolve_model_path(
            spec.model.path if spec.model.path == "default" else spec.resolved_path(spec.model.path)
        )
    )


def check_length(spec: Spec, info: ModelInfo) -> None:
    """The spec's frames must be a length ``request.MotionRequest`` accepts (any length up to
    ``compose.MAX_FRAMES``: longer than the model's T, the motion is chained windows)."""
    try:
        model_runtime.check_frames(spec.motion.frames, "motion.frames")
    except ValueError as exc:
        raise SpecError(f"{spec.path}: {exc}") from None


@dataclass(frozen=True)
class Drawn:
    joints: np.ndarray  # (frames, 25, 3) metres
    motion_seed: int  # the seed that made them
    redraws: int  # how many implausible draws came before


def plausible_clip_joints(
    g, info: ModelInfo, class_id: int, seed: int, psi: float, frames: int, fps: float,
    redraw: bool = True, segments: tuple[tuple[int, int], ...] = (),
) -> Drawn:  # fmt: skip
    """One clip's ``(frames, 25, 3)`` float64 world metres: the one motion request
    (``model_runtime.request``) of the add-on and the batch, drawn again while implausible when
    ``redraw``. A batch of one on one compute thread: the same bits in any process, shard or
    worker. ``segments``: ``(class id, frames)`` of an untrimmed clip (then ``class_id`` and
    ``frames`` are its first class and its length)."""
    segs = tuple((int(c), int(n)) for c, n in segments) or ((int(class_id), int(frames)),)
    req = model_runtime.MotionRequest(segs, seed=seed, psi=psi, fps=fps, redraw=redraw)
    with model_runtime.single_threaded():
        m = model_runtime.make_motion(g, req)
    return Drawn(np.asarray(m.joints, np.float64), m.seed, m.redraws)
