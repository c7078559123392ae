"""Value checks of a parsed spec that the field types alone do not give: every number finite,
seeds and counts within what the names, the random generators and the video container hold.

Run by the driver right after parsing, before the model is loaded and long before anything is
written; a violation is a :class:`~.spec.SpecError` naming the file, the field and the line.
"""

import dataclasses
import math
from pathlib import Path

from .spec import Spec, SpecError, _Reader

MAX_SEED = 2**48  # seed + replication − 1 stays an exact integer everywhere (JSON, float64)
MAX_CLIPS_PER_CLASS = 1_000_000
MAX_PLAN = 10_000_000  # clips in the whole plan
MAX_FPS = 1000.0  # Blender stores the frame rate as a short; MP4 players expect far less
MAX_PSI = 10.0
MAX_SAMPLES = 1 << 16
MAX_CONTACT_SHEET = 1024
MAX_SETUP = 999_999
MAX_SUN = 1e6
T_MULTIPLE, MIN_T, MAX_T = 16, 16, 4096


def _reader(spec: Spec) -> _Reader:
    path = Path(spec.path)
    try:
        text = path.read_text("utf-8") if path.is_file() else ""
    except (OSError, UnicodeDecodeError):
        text = ""
    return _Reader(path, text)


def check_spec(spec: Spec) -> None:
    """Raise :class:`SpecError` for the first value out of range (see the module docstring)."""
    r = _reader(spec)
    m = spec.motion

    def finite(table: str, key: str, values, lo: float = -math.inf, hi: float = math.inf):
        vals = values if isinstance(values, tuple | list) else (values,)
        for v in vals:
            if not math.isfinite(v) or not lo <= v <= hi:
                bounds = (
                    "a finite number"
                    if (lo, hi) == (-math.inf, math.inf)
                    else f"a finite number from {lo:g} to {hi:g}"
                )
                raise r.error(
                    table, key, f"expected {bounds}, got {list(vals) if len(vals) > 1 else v}"
                )

    if not 0 <= m.seed <= MAX_SEED:
        raise r.error("motion", "seed", f"expected an integer from 0 to 2**48, got {m.seed}")
    if m.clips_per_class > MAX_CLIPS_PER_CLASS:
        raise r.error(
            "motion",
            "clips_per_class",
            f"expected at most {MAX_CLIPS_PER_CLASS:,}, got {m.clips_per_class:,}",
        )
    if m.seed + m.clips_per_class - 1 > MAX_SEED:
        raise r.error("motion", "seed", "seed + clips_per_class − 1 must stay within 2**48")
    finite("motion", "psi", m.psi, 0.0, MAX_PSI)
    finite("motion", "fps", m.fps, 1.0, MAX_FPS)
    t_size = spec.model.t_size
    if t_size is not None and (t_size % T_MULTIPLE or not MIN_T <= t_size <= MAX_T):
        raise r.error("model", "t_size", f"expected a multiple of 16 from 16 to 4096, got {t_size}")
    finite("lighting", "sun_strength", spec.lighting.sun_strength, 0.0, MAX_SUN)
    for key in ("sun_azimuth", "sun_elevation"):
        finite("lighting", key, getattr(spec.lighting, key), -360.0, 360.0)
    for key in ("background_value", "background_saturation"):
        finite("lighting", key, getattr(spec.lighting, key), 0.0, 1.0)
    if spec.render.samples is not None and spec.render.samples > MAX_SAMPLES:
        raise r.error(
            "render", "samples", f"expected at most {MAX_SAMPLES}, got {spec.render.samples}"
        )
    if spec.outputs.contact_sheet_clips > MAX_CONTACT_SHEET:
        raise r.error(
            "outputs",
            "contact_sheet_clips",
            f"expected at most {MAX_CONTACT_SHEET}, got {spec.outputs.contact_sheet_clips}",
        )
    if spec.dataset.setup > MAX_SETUP:
        raise r.error("dataset", "setup", f"expected at most {MAX_SETUP}, got {spec.dataset.setup}")
    for i, cam in enumerate(spec.cameras):
        table = f"cameras[{i}]"
        for f in dataclasses.fields(cam):
            value = getattr(cam, f.name)
            if isinstance(value, float):
                finite(table, f.name, value, -1e6, 1e6)
        for value in dataclasses.astuple(cam.jitter):
            finite(table, "jitter", value, 0.0, 1e6)


def check_plan_size(spec: Spec, n_classes: int) -> None:
    total = n_classes * spec.motion.clips_per_class
    if total > MAX_PLAN:
        raise _reader(spec).error(
            "motion",
            "clips_per_class",
            f"{n_classes} classes × {spec.motion.clips_per_class:,} clips = {total:,} clips, "
            f"more than {MAX_PLAN:,}",
        )


__all__ = ["SpecError", "check_plan_size", "check_spec"]
