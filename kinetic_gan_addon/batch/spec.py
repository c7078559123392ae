"""The batch spec: a TOML file, parsed and validated completely before anything is written.

Every table and field is listed in :data:`SCHEMA` with its default; an unknown table or field, a
value of the wrong type or out of range is a :class:`SpecError` whose message names the file,
the field (``render.resolution``) and, where it can be found, the line. See docs/BATCH.md for
the meaning of each field.
"""

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..deps import model_runtime

DEFAULT_PSI = model_runtime.DEFAULT_PSI
MAX_SEQUENCE_FRAMES = model_runtime.MAX_FRAMES

# The world HDRIs every Blender from 4.2 to 5.3 ships (datafiles/studiolights/world/<name>.exr).
HDRI_NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
ENGINES = ("BLENDER_WORKBENCH", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT", "CYCLES")
VIDEO_FORMATS = ("mp4", "png", "none")
# The three NTU-like views (azimuth in degrees) used when the spec has no [[cameras]].
DEFAULT_AZIMUTHS = (-45.0, 0.0, 45.0)


class SpecError(ValueError):
    """A spec problem; the message names the file and the field."""


@dataclass(frozen=True)
class Jitter:
    """Per-clip uniform jitter half-widths (degrees, metres, millimetres)."""

    azimuth: float = 0.0
    elevation: float = 0.0
    distance: float = 0.0
    height: float = 0.0
    focal_length: float = 0.0


@dataclass(frozen=True)
class CameraSpec:
    """One view. The camera looks at a point ``height`` m above the floor over the clip's mean
    root position, from ``distance`` m away, ``azimuth`` degrees about +Z from the front (+Y)
    and ``elevation`` degrees above the horizon.

    Camera motion over the clip (all 0: a static camera): ``orbit`` degrees turned about the
    target and ``dolly`` metres of distance change, both centred on the clip's middle frame
    (negative dolly: towards the target); ``shake`` degrees of handheld shake (the peak of pan,
    tilt and roll, sines of ``shake_hz`` Hz and 1.31 and 0.77 times it, with phases drawn per
    clip)."""

    azimuth: float = 0.0
    elevation: float = 10.0
    distance: float = 4.0
    height: float = 1.0
    focal_length: float = 35.0
    sensor_width: float = 36.0
    jitter: Jitter = field(default_factory=Jitter)
    orbit: float = 0.0
    dolly: float = 0.0
    shake: float = 0.0
    shake_hz: float = 1.0


@dataclass(frozen=True)
class Spec:
    path: str
    # [model]
    model: str = "default"
    backend: str = "auto"
    t_size: int | None = None
    # [motion]
    classes: tuple[str, ...] | str = "all"
    clips_per_class: int = 1
    seed: int = 0
    psi: tuple[float, float] = (DEFAULT_PSI, DEFAULT_PSI)  # the add-on's default too
    frames: int = 32
    fps: float = 30.0
    implausible: str = "redraw"  # "redraw": draw again (up to MAX_REDRAWS times); "keep"
    # untrimmed clips: each sequence is segments (class name, (frames_lo, frames_hi)), drawn
    # per clip; when given, the plan has clips_per_class clips of every sequence
    sequences: tuple[tuple[tuple[str, tuple[int, int]], ...], ...] = ()
    # [character]
    character_kind: str = "body"  # the built-in character: "body" or "mannequin"
    blend: str | None = None
    armature: str | None = None
    preset: str = "auto"
    # [lighting]
    sun_strength: tuple[float, float] = (2.0, 4.0)
    sun_azimuth: tuple[float, float] = (0.0, 360.0)
    sun_elevation: tuple[float, float] = (35.0, 70.0)
    background_value: tuple[float, float] = (0.15, 0.6)
    background_saturation: tuple[float, float] = (0.0, 0.3)
    floor: bool = True
    # EEVEE and Cycles: a world HDRI of Blender's own per clip ("auto": any of HDRI_NAMES, "none":
    # the plain background), its strength range; Workbench keeps the plain background
    hdri: str | tuple[str, ...] = "auto"
    hdri_strength: tuple[float, float] = (0.6, 1.4)
    # [render]
    engine: str = "BLENDER_WORKBENCH"
    samples: int | None = None
    resolution: tuple[int, int] = (320, 240)
    # [outputs]
    video: str = "mp4"
    skeleton: bool = True
    skeleton_pixels: str = "kinect"  # "kinect": mirrored like real NTU files; "video"
    pyskl: bool = True
    contact_sheet: bool = True
    contact_sheet_clips: int = 16
    # [dataset]
    setup: int = 1
    val_fraction: float = 0.2
    # "ntu": NTU's action id where NTU has the class, else 121 + class index; "class": class
    # index + 1; or ((class name, id), …) given in the spec (other classes as "ntu")
    action_ids: str | tuple[tuple[str, int], ...] = "ntu"
    # [[cameras]]
    cameras: tuple[CameraSpec, ...] = tuple(CameraSpec(azimuth=a) for a in DEFAULT_AZIMUTHS)

    @property
    def base_dir(self) -> Path:
        return Path(self.path).resolve().parent

    def resolved_path(self, value: str) -> Path:
        """A path from the spec, relative to the spec file's folder."""
        p = Path(value).expanduser()
        return p if p.is_absolute() else self.base_dir / p


IMPLAUSIBLE_CHOICES = ("redraw", "keep")
SKELETON_PIXELS = ("kinect", "video")
ACTION_ID_RULES = ("ntu", "class")

# table -> {field: kind}; kinds are checked by _convert.
SCHEMA = {
    "model": {"path": "str", "backend": "str", "t_size": "posint"},
    "motion": {
        "classes": "classes",
        "clips_per_class": "posint",
        "seed": "int",
        "psi": "range",
        "frames": "posint",
        "fps": "posfloat",
        "implausible": "str",
        "sequences": "sequences",
    },
    "character": {"kind": "str", "blend": "str", "armature": "str", "preset": "str"},
    "lighting": {
        "sun_strength": "range",
        "sun_azimuth": "range",
        "sun_elevation": "range",
        "background_value": "range",
        "background_saturation": "range",
        "floor": "bool",
        "hdri": "hdri",
        "hdri_strength": "range",
    },
    "render": {"engine": "str", "samples": "posint", "resolution": "resolution"},
    "outputs": {
        "video": "str",
        "skeleton": "bool",
        "skeleton_pixels": "str",
        "pyskl": "bool",
        "contact_sheet": "bool",
        "contact_sheet_clips": "posint",
    },
    "dataset": {"setup": "posint", "val_fraction": "float", "action_ids": "action_ids"},
}
CAMERA_FIELDS = {
    "azimuth": "float",
    "elevation": "float",
    "distance": "posfloat",
    "height": "float",
    "focal_length": "posfloat",
    "sensor_width": "posfloat",
    "jitter": "jitter",
    "orbit": "float",
    "dolly": "float",
    "shake": "float",
    "shake_hz": "posfloat",
}
MAX_ORBIT, MAX_SHAKE, MAX_SHAKE_HZ = 360.0, 10.0, 15.0  # degrees, degrees, Hz
JITTER_FIELDS = ("azimuth", "elevation", "distance", "height", "focal_length")
# Spec attribute names where they differ from "<field>".
_ATTR = {("model", "path"): "model", ("character", "kind"): "character_kind"}
CHARACTER_KINDS = ("body", "mannequin")


class _Reader:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, table: str, key: str, occurrence: int = 0) -> str:
        """``:LINE`` of ``key = …`` inside ``[table]`` (or the ``occurrence``-th ``[[table]]``),
        if it can be found."""
        inside = table == ""
        seen = -1
        for i, line in enumerate(self.lines, 1):
            stripped = line.strip()
            if stripped.startswith("["):
                name = stripped.strip("[]").strip()
                if name == table:
                    seen += 1
                inside = (name == table and seen == occurrence) or (
                    name.startswith(table + ".") and seen == occurrence
                )
                if inside and key == "" and name == table:
                    return f":{i}"
            elif inside and key and re.match(rf"{re.escape(key)}\s*=", stripped):
                return f":{i}"
        return ""

    def error(self, table: str, key: str, message: str) -> SpecError:
        """``table`` may be an array element such as ``cameras[1]``."""
        base, _, index = table.partition("[")
        where = self.line_of(base, key, int(index.rstrip("]")) if index else 0)
        name = f"{table}.{key}" if key else table
        return SpecError(f"{self.path}{where}: {name}: {message}")


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _convert(reader: _Reader, table: str, key: str, kind: str, value):
    def bad(msg):
        return reader.error(table, key, f"{msg}, got {value!r}")

    if kind == "str":
        if not isinstance(value, str) or not value:
            raise bad("expected a non-empty string")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad("expected true or false")
        return value
    if kind in ("int", "posint"):
        if not isinstance(value, int) or isinstance(value, bool):
            raise bad("expected an integer")
        if kind == "posint" and value < 1:
            raise bad("expected an integer ≥ 1")
        return value
    if kind in ("float", "posfloat"):
        if not _number(value) or not math.isfinite(value):
            raise bad("expected a number")
        if kind == "posfloat" and value <= 0:
            raise bad("expected a number > 0")
        return float(value)
    if kind == "range":
        if _number(value):
            return (float(value), float(value))
        if (
            isinstance(value, list)
            and len(value) == 2
            and all(_number(v) for v in value)
            and value[0] <= value[1]
        ):
            return (float(value[0]), float(value[1]))
        raise bad("expected a number or a range [low, high] with low ≤ high")
    if kind == "resolution":
        if (
            isinstance(value, list)
            and len(value) == 2
            and all(
                isinstance(v, int) and not isinstance(v, bool) and 8 <= v <= 16384 for v in value
            )
        ):
            if any(v % 2 for v in value):
                raise bad("H.264 needs even width and height")
            return (value[0], value[1])
        raise bad("expected [width, height], two integers from 8 to 16384")
    if kind == "classes":
        if value == "all":
            return "all"
        if isinstance(value, list) and value and all(isinstance(v, str) and v for v in value):
            if len(set(value)) != len(value):
                raise bad("class names must not repeat")
            return tuple(value)
        raise bad('expected "all" or a list of class names')
    if kind == "action_ids":
        if value in ACTION_ID_RULES:
            return value
        if isinstance(value, dict) and value:
            for k, v in value.items():
                if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 999:
                    raise reader.error(
                        table, key, f"{k}: expected an action id from 1 to 999, got {v!r}"
                    )
            return tuple(value.items())
        raise bad('expected "ntu", "class" or a table such as { walk = 121, jump = 27 }')
    if kind == "sequences":
        return _sequences(reader, table, key, value)
    if kind == "hdri":
        if value in ("auto", "none"):
            return value
        if isinstance(value, list) and value and all(v in HDRI_NAMES for v in value):
            return tuple(value)
        raise bad(f'expected "auto", "none" or a list of {", ".join(HDRI_NAMES)}')
    if kind == "jitter":
        if not isinstance(value, dict):
            raise bad("expected a table such as { azimuth = 5, distance = 0.2 }")
        out = {}
        for k, v in value.items():
            if k not in JITTER_FIELDS:
                raise reader.error(
                    table, key, f"unknown jitter field {k!r} (known: {', '.join(JITTER_FIELDS)})"
                )
            if not _number(v) or v < 0:
                raise reader.error(table, key, f"jitter {k} must be a number ≥ 0, got {v!r}")
            out[k] = float(v)
        return Jitter(**out)
    raise AssertionError(kind)


def _sequences(reader: _Reader, table: str, key: str, value):
    """``[[{ class = "walk", frames = 60 }, { class = "jump", frames = [20, 40] }], ...]``."""
    shape = 'a list of sequences, each a list of { class = "walk", frames = 60 or [lo, hi] }'
    if not isinstance(value, list) or not value:
        raise reader.error(table, key, f"expected {shape}, got {value!r}")
    out = []
    for i, seq in enumerate(value):
        if not isinstance(seq, list) or not seq:
            raise reader.error(
                table, f"{key}[{i}]", f"expected a non-empty list of segments, got {seq!r}"
            )
        segs = []
        for j, seg in enumerate(seq):
            where = f"{key}[{i}][{j}]"
            if not isinstance(seg, dict) or set(seg) != {"class", "frames"}:
                raise reader.error(
                    table, where, f'expected {{ class = "walk", frames = 60 }}, got {seg!r}'
                )
            name, frames = seg["class"], seg["frames"]
            if not isinstance(name, str) or not name:
                raise reader.error(table, where, f"class: expected a class name, got {name!r}")
            if isinstance(frames, int) and not isinstance(frames, bool):
                frames = [frames, frames]
            ok = (
                isinstance(frames, list)
                and len(frames) == 2
                and all(isinstance(f, int) and not isinstance(f, bool) for f in frames)
                and 1 <= frames[0] <= frames[1]
            )
            if not ok:
                raise reader.error(
                    table,
                    where,
                    f"frames: expected an integer ≥ 1 or [lo, hi], got {seg['frames']!r}",
                )
            segs.append((name, (int(frames[0]), int(frames[1]))))
        if sum(hi for _, (_, hi) in segs) > MAX_SEQUENCE_FRAMES:
            raise reader.error(table, f"{key}[{i}]", f"at most {MAX_SEQUENCE_FRAMES} frames in all")
        out.append(tuple(segs))
    return tuple(out)


def parse_spec(path: str | Path) -> Spec:
    """Read and validate a spec file. Raises :class:`SpecError` naming the file and the field."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"{path}: cannot read the spec: {exc.strerror or exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from exc
    return spec_from_dict(data, path, text)


def spec_from_dict(data: dict, path: str | Path = "<spec>", text: str = "") -> Spec:
    reader = _Reader(Path(path), text)
    values: dict = {"path": str(path)}
    for table, content in data.items():
        if table == "cameras":
            continue
        if table not in SCHEMA:
            known = ", ".join([*SCHEMA, "cameras"])
            raise reader.error(table, "", f"unknown table (known: {known})")
        if not isinstance(content, dict):
            raise reader.error(table, "", "expected a table")
        for key, value in content.items():
            kind = SCHEMA[table].get(key)
            if kind is None:
                known = ", ".join(SCHEMA[table])
                raise reader.error(table, key, f"unknown field (known in [{table}]: {known})")
            values[_ATTR.get((table, key), key)] = _convert(reader, table, key, kind, value)
    if "cameras" in data:
        cams = data["cameras"]
        if not isinstance(cams, list) or not cams or not all(isinstance(c, dict) for c in cams):
            raise reader.error("cameras", "", "expected one or more [[cameras]] tables")
        parsed = []
        for i, cam in enumerate(cams):
            fields = {}
            for key, value in cam.items():
                kind = CAMERA_FIELDS.get(key)
                if kind is None:
                    known = ", ".join(CAMERA_FIELDS)
                    raise reader.error(f"cameras[{i}]", key, f"unknown field (known: {known})")
                fields[key] = _convert(reader, f"cameras[{i}]", key, kind, value)
            spec_cam = CameraSpec(**fields)
            if abs(spec_cam.elevation) + spec_cam.jitter.elevation >= 89.0:
                raise reader.error(
                    f"cameras[{i}]", "elevation", "must stay within ±89° with its jitter"
                )
            if spec_cam.distance - spec_cam.jitter.distance - abs(spec_cam.dolly) / 2 <= 0.1:
                raise reader.error(
                    f"cameras[{i}]",
                    "distance",
                    "distance minus jitter and half the dolly must be > 0.1 m",
                )
            for key, hi in (("orbit", MAX_ORBIT), ("shake", MAX_SHAKE), ("shake_hz", MAX_SHAKE_HZ)):
                value = getattr(spec_cam, key)
                if not (0 <= value <= hi if key != "orbit" else abs(value) <= hi):
                    span = f"from -{hi:g} to {hi:g}" if key == "orbit" else f"from 0 to {hi:g}"
                    raise reader.error(f"cameras[{i}]", key, f"expected {span}, got {value:g}")
            parsed.append(spec_cam)
        values["cameras"] = tuple(parsed)
    spec = Spec(**values)
    _check(reader, spec)
    return spec


def _check(reader: _Reader, spec: Spec) -> None:
    if spec.engine not in ENGINES:
        raise reader.error(
            "render", "engine", f"expected one of {', '.join(ENGINES)}, got {spec.engine!r}"
        )
    if spec.video not in VIDEO_FORMATS:
        raise reader.error(
            "outputs", "video", f"expected one of {', '.join(VIDEO_FORMATS)}, got {spec.video!r}"
        )
    if spec.implausible not in IMPLAUSIBLE_CHOICES:
        raise reader.error(
            "motion",
            "implausible",
            f"expected one of {', '.join(IMPLAUSIBLE_CHOICES)}, got {spec.implausible!r}",
        )
    if spec.skeleton_pixels not in SKELETON_PIXELS:
        raise reader.error(
            "outputs",
            "skeleton_pixels",
            f"expected one of {', '.join(SKELETON_PIXELS)}, got {spec.skeleton_pixels!r}",
        )
    if spec.backend not in ("auto", "numpy", "torch"):
        raise reader.error(
            "model", "backend", f'expected "auto", "numpy" or "torch", got {spec.backend!r}'
        )
    if not 0.0 <= spec.val_fraction < 1.0:
        raise reader.error(
            "dataset", "val_fraction", f"expected 0 ≤ value < 1, got {spec.val_fraction}"
        )
    for key in ("background_value", "background_saturation"):
        lo, hi = getattr(spec, key)
        if lo < 0 or hi > 1:
            raise reader.error("lighting", key, f"expected values in [0, 1], got {[lo, hi]}")
    if spec.hdri_strength[0] < 0:
        raise reader.error("lighting", "hdri_strength", "must be ≥ 0")
    if spec.sun_strength[0] < 0:
        raise reader.error("lighting", "sun_strength", "must be ≥ 0")
    if spec.psi[0] < 0:
        raise reader.error("motion", "psi", "must be ≥ 0")
    if (spec.armature is None) != (spec.blend is None):
        missing = "armature" if spec.armature is None else "blend"
        raise reader.error("character", missing, "a user character needs both blend and armature")
    if spec.character_kind not in CHARACTER_KINDS:
        raise reader.error(
            "character",
            "kind",
            f"expected one of {', '.join(CHARACTER_KINDS)}, got {spec.character_kind!r}",
        )
    if spec.blend is not None:
        check_blend_file(
            spec.resolved_path(spec.blend), reader.error("character", "blend", "").args[0]
        )


def check_blend_file(path: Path, where: str) -> None:
    """A readable ``.blend`` (plain, gzip or zstd); ``where`` prefixes the error message."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(12)
    except OSError as exc:
        raise SpecError(f"{where}cannot read {path}: {exc.strerror or exc}") from exc
    if not (
        head.startswith(b"BLENDER") or head[:2] == b"\x1f\x8b" or head[:4] == b"\x28\xb5\x2f\xfd"
    ):
        raise SpecError(f"{where}{path} is not a .blend file")


def check_classes(spec: Spec, class_names: list[str]) -> list:
    """The plan's units in spec order: class ids, or with ``[motion] sequences`` one tuple of
    ``(class id, (frames_lo, frames_hi))`` per sequence; an unknown name is a
    :class:`SpecError`."""
    reader = _Reader(
        Path(spec.path), Path(spec.path).read_text("utf-8") if Path(spec.path).is_file() else ""
    )
    if spec.sequences:
        units = []
        for i, seq in enumerate(spec.sequences):
            segs = []
            for j, (name, frames) in enumerate(seq):
                if name not in class_names:
                    raise reader.error("motion", f"sequences[{i}][{j}]",
                                       f"unknown class {name!r}; the model has {', '.join(class_names)}")  # fmt: skip
                segs.append((class_names.index(name), frames))
            units.append(tuple(segs))
        return units
    if spec.classes == "all":
        return list(range(len(class_names)))
    ids = []
    for name in spec.classes:
        if name not in class_names:
            raise reader.error(
                "motion",
                "classes",
                f"unknown class {name!r}; the model has {', '.join(class_names)}",
            )
        ids.append(class_names.index(name))
    return ids
