"""The batch spec: a TOML file, parsed and validated completely before anything is written.

The spec is declared once, by the frozen dataclasses below: :class:`Spec` has one dataclass per
TOML table (``spec.model`` is the ``[model]`` table's :class:`ModelSpec`, ``spec.cameras`` a
tuple of :class:`CameraSpec`), and each of their fields carries its :class:`Opt` in the
``dataclasses.field`` metadata: how its TOML value is read, its choices or bounds and its words
in docs/BATCH.md. :func:`spec_from_dict` walks the dataclasses: an unknown table or field, a
value of the wrong type or out of range is a :class:`SpecError` whose message names the file,
the field (``render.resolution``) and, where it can be found, the line. :func:`schema_markdown`
renders docs/BATCH.md's table of the fields from the same declarations.
"""

import dataclasses
import functools
import math
import re
import tomllib
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ...deps import model_runtime

DEFAULT_PSI = model_runtime.DEFAULT_PSI
MAX_SEQUENCE_FRAMES = model_runtime.MAX_FRAMES

# The world HDRIs every Blender from 4.2 to 5.3 ships (datafiles/studiolights/world/<name>.exr).
HDRI_NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
ENGINES = ("BLENDER_WORKBENCH", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT", "CYCLES")
VIDEO_FORMATS = ("mp4", "png", "none")
ACTION_ID_RULES = ("ntu", "class")
# The three NTU-like views (azimuth in degrees) used when the spec has no [[cameras]].
DEFAULT_AZIMUTHS = (-45.0, 0.0, 45.0)


class SpecError(ValueError):
    """A spec problem; the message names the file and the field."""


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


@dataclass(frozen=True)
class _At:
    """The field being read (``table`` may be ``cameras[1]``); its errors name it."""

    reader: _Reader
    table: str
    key: str
    value: object = None

    def error(self, message: str, key: str | None = None) -> SpecError:
        """``key``: a part of the field, such as ``sequences[0][1]``."""
        return self.reader.error(self.table, self.key if key is None else key, message)

    def bad(self, message: str) -> SpecError:
        return self.error(f"{message}, got {self.value!r}")


# -- readers: a TOML value -> the field's value, or a SpecError (``read(value, at)``) ----------
def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _str(value, at: _At) -> str:
    if not isinstance(value, str) or not value:
        raise at.bad("expected a non-empty string")
    return value


def _bool(value, at: _At) -> bool:
    if not isinstance(value, bool):
        raise at.bad("expected true or false")
    return value


def _int(value, at: _At) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise at.bad("expected an integer")
    return value


def _posint(value, at: _At) -> int:
    if _int(value, at) < 1:
        raise at.bad("expected an integer ≥ 1")
    return value


def _float(value, at: _At) -> float:
    if not _number(value) or not math.isfinite(value):
        raise at.bad("expected a number")
    return float(value)


def _posfloat(value, at: _At) -> float:
    if _float(value, at) <= 0:
        raise at.bad("expected a number > 0")
    return float(value)


def _range(value, at: _At) -> tuple[float, float]:
    """A number, or ``[low, high]`` drawn per clip."""
    if _number(value):
        return (float(value), float(value))
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(_number(v) for v in value)
        and value[0] <= value[1]
    ):
        return (float(value[0]), float(value[1]))
    raise at.bad("expected a number or a range [low, high] with low ≤ high")


def _resolution(value, at: _At) -> tuple[int, int]:
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and 8 <= v <= 16384 for v in value)
    ):
        if any(v % 2 for v in value):
            raise at.bad("H.264 needs even width and height")
        return (value[0], value[1])
    raise at.bad("expected [width, height], two integers from 8 to 16384")


def _classes(value, at: _At) -> tuple[str, ...] | str:
    if value == "all":
        return "all"
    if isinstance(value, list) and value and all(isinstance(v, str) and v for v in value):
        if len(set(value)) != len(value):
            raise at.bad("class names must not repeat")
        return tuple(value)
    raise at.bad('expected "all" or a list of class names')


def _action_ids(value, at: _At) -> str | tuple[tuple[str, int], ...]:
    if value in ACTION_ID_RULES:
        return value
    if isinstance(value, dict) and value:
        for k, v in value.items():
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 999:
                raise at.error(f"{k}: expected an action id from 1 to 999, got {v!r}")
        return tuple(value.items())
    raise at.bad('expected "ntu", "class" or a table such as { walk = 121, jump = 27 }')


def _hdri(value, at: _At) -> str | tuple[str, ...]:
    if value in ("auto", "none"):
        return value
    if isinstance(value, list) and value and all(v in HDRI_NAMES for v in value):
        return tuple(value)
    raise at.bad(f'expected "auto", "none" or a list of {", ".join(HDRI_NAMES)}')


def _sequences(value, at: _At):
    """``[[{ class = "walk", frames = 60 }, { class = "jump", frames = [20, 40] }], ...]``."""
    shape = 'a list of sequences, each a list of { class = "walk", frames = 60 or [lo, hi] }'
    if not isinstance(value, list) or not value:
        raise at.bad(f"expected {shape}")
    out = []
    for i, seq in enumerate(value):
        if not isinstance(seq, list) or not seq:
            raise at.error(f"expected a non-empty list of segments, got {seq!r}", f"{at.key}[{i}]")
        segs = []
        for j, seg in enumerate(seq):
            where = f"{at.key}[{i}][{j}]"
            if not isinstance(seg, dict) or set(seg) != {"class", "frames"}:
                raise at.error(f'expected {{ class = "walk", frames = 60 }}, got {seg!r}', where)
            name, frames = seg["class"], seg["frames"]
            if not isinstance(name, str) or not name:
                raise at.error(f"class: expected a class name, got {name!r}", where)
            if isinstance(frames, int) and not isinstance(frames, bool):
                frames = [frames, frames]
            ok = (
                isinstance(frames, list)
                and len(frames) == 2
                and all(isinstance(f, int) and not isinstance(f, bool) for f in frames)
                and 1 <= frames[0] <= frames[1]
            )
            if not ok:
                raise at.error(
                    f"frames: expected an integer ≥ 1 or [lo, hi], got {seg['frames']!r}", where
                )
            segs.append((name, (int(frames[0]), int(frames[1]))))
        if sum(hi for _, (_, hi) in segs) > MAX_SEQUENCE_FRAMES:
            raise at.error(f"at most {MAX_SEQUENCE_FRAMES} frames in all", f"{at.key}[{i}]")
        out.append(tuple(segs))
    return tuple(out)


def _jitter(value, at: _At) -> "Jitter":
    """``{ azimuth = 5, distance = 0.2 }``: half-widths ≥ 0 of the fields of :class:`Jitter`."""
    if not isinstance(value, dict):
        raise at.bad("expected a table such as { azimuth = 5, distance = 0.2 }")
    known = [f.name for f in dataclasses.fields(Jitter)]
    out = {}
    for k, v in value.items():
        if k not in known:
            raise at.error(f"unknown jitter field {k!r} (known: {', '.join(known)})")
        if not _number(v) or v < 0:
            raise at.error(f"jitter {k} must be a number ≥ 0, got {v!r}")
        out[k] = float(v)
    return Jitter(**out)


# -- the declarations ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Opt:
    """How a spec field is read, checked and documented: the ``"opt"`` metadata of its
    dataclass field (:func:`opt`); its type and default are the dataclass field's own.

    ``read(value, at)`` turns the TOML value into the field's value or raises; ``choices``
    are the allowed values (the default first), each with its words in the docs; ``lo`` and
    ``hi`` bound the value (a range: both its ends), ``open`` leaves ``hi`` itself out. For the
    docs table: ``doc`` is what follows the default (directly when it starts with ``,;:``,
    after a space otherwise), ``unit`` follows the default, and ``lead`` comes before the
    field and starts a new group (``camera motion:``)."""

    read: Callable
    doc: str = ""
    choices: tuple[tuple[str, str], ...] = ()
    lo: float | None = None
    hi: float | None = None
    open: bool = False
    unit: str = ""
    lead: str = ""

    def violation(self, value) -> str:
        """What is wrong with a value :attr:`read` returned ("" when nothing is)."""
        names = [c for c, _ in self.choices]
        if names and value not in names:
            return f"expected one of {', '.join(names)}, got {value!r}"
        if self.lo is None and self.hi is None:
            return ""
        lo = -math.inf if self.lo is None else self.lo
        hi = math.inf if self.hi is None else self.hi
        if self.read is _range:  # NaN passes here and is refused by limits.check_spec
            if value[0] < lo or value[1] > hi:
                if self.hi is None:
                    return f"must be ≥ {lo:g}"
                return f"expected values in [{lo:g}, {hi:g}], got {list(value)}"
        elif self.open and (value < lo or value >= hi):
            return f"expected {lo:g} ≤ value < {hi:g}, got {value}"
        elif value < lo or value > hi:
            return f"expected from {lo:g} to {hi:g}, got {value:g}"
        return ""

    def words(self, default) -> str:
        """The docs table's words for the field: default (or choices), unit, doc, bounds."""
        if self.choices:
            shown = [f"`{_toml(c)}`" + (f": {w}" if w else "") for c, w in self.choices]
            text = ("; " if any(w for _, w in self.choices) else ", ").join(shown)
        else:
            text = _toml(default, self.read is _range)
            text = f"`{text}`" if text[:1] in ('"', "[", "{") else text
            if text and self.unit:
                text += self.unit if self.unit == "°" else f" {self.unit}"
        if self.doc:
            text += self.doc if self.doc[0] in ",;:" or not text else f" {self.doc}"
        bounds = self._bounds()
        if bounds:
            text += ("; " if self.doc else ", ") + bounds
        return text

    def _bounds(self) -> str:
        lo, hi = self.lo, self.hi
        if lo is None and hi is None:
            return ""
        if self.read is _range:
            return f"≥ {lo:g}" if hi is None else f"in [{lo:g}, {hi:g}]"
        if self.open:
            return f"{lo:g} ≤ value < {hi:g}"
        if lo == -hi:
            return f"±{hi:g}"
        return f"up to {hi:g}" if lo == 0 else f"{lo:g} to {hi:g}"


def opt(default, read: Callable, doc: str = "", *, choices=(), **kw):
    """A spec field: its ``default`` and its :class:`Opt` (``choices``: names, or a dict of
    names and their words in the docs)."""
    pairs = tuple(choices.items()) if isinstance(choices, dict) else tuple((c, "") for c in choices)
    if pairs and pairs[0][0] != default:
        raise ValueError(f"the default {default!r} must be the first of the choices")
    return field(default=default, metadata={"opt": Opt(read, doc, pairs, **kw)})


def _opt(f: dataclasses.Field) -> Opt:
    return f.metadata["opt"]


def _toml(value, is_range: bool = False) -> str:
    """``value`` as TOML ("" for none: ``None`` or empty); a range of one number is that number."""
    if value is None or value == ():
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        if is_range and value[0] == value[1]:
            return _toml(value[0])
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if dataclasses.is_dataclass(value):
        pairs = (f"{f.name} = {_toml(getattr(value, f.name))}" for f in dataclasses.fields(value))
        return "{ " + ", ".join(pairs) + " }"
    return str(value)


class _Table:
    """What every table has: :meth:`check`, the checks across its fields."""

    def check(self, fail: Callable[[str, str], SpecError]) -> None:
        """Raise ``fail(field, message)`` for a combination of values that is not allowed."""


@dataclass(frozen=True)
class ModelSpec(_Table):
    """``[model]``: the generator."""

    path: str = opt("default", _str, ": the bundled model")
    backend: str = opt(
        "auto", _str, choices={"auto": "torch when installed", "numpy": "", "torch": ""}
    )
    t_size: int | None = opt(None, _posint, "for authors' `.pth`")


@dataclass(frozen=True)
class MotionSpec(_Table):
    """``[motion]``: which motions, how many, how long."""

    classes: tuple[str, ...] | str = opt("all", _classes, "or names")
    clips_per_class: int = opt(1, _posint)
    seed: int = opt(0, _int)
    psi: tuple[float, float] = opt(
        (DEFAULT_PSI, DEFAULT_PSI),
        _range,
        ", the add-on's default too, or `[lo, hi]` drawn per clip; truncation towards the "
        "class's mean w",
        lo=0.0,
    )
    frames: int = opt(
        32,
        _posint,
        "; any length: longer than the model's T, windows are chained by `model_runtime.compose`",
    )
    fps: float = opt(30.0, _posfloat)
    implausible: str = opt(
        "redraw",
        _str,
        choices={
            "redraw": "a clip whose joints get more than 1.5 m from the pelvis is drawn again "
            "with seed + k·1000000007, up to 8 times, then the least implausible draw is kept",
            "keep": "",
        },
    )
    # untrimmed clips: each sequence is segments (class name, (frames_lo, frames_hi)), drawn
    # per clip; when given, the plan has clips_per_class clips of every sequence
    sequences: tuple[tuple[tuple[str, tuple[int, int]], ...], ...] = opt(
        (), _sequences, "none: clips of one action; or untrimmed clips, below"
    )


@dataclass(frozen=True)
class CharacterSpec(_Table):
    """``[character]``: a built-in character (``kind``) or a user character (``blend`` …)."""

    kind: str = opt(
        "body",
        _str,
        choices={"body": "the procedural human body", "mannequin": "the box mannequin"},
    )
    blend: str | None = opt(None, _str, lead="or a user character:")
    armature: str | None = opt(None, _str)
    preset: str = opt("auto", _str, "= auto-mapping, or a rigs preset name / file")

    def check(self, fail):
        if (self.armature is None) != (self.blend is None):
            missing = "armature" if self.armature is None else "blend"
            raise fail(missing, "a user character needs both blend and armature")


@dataclass(frozen=True)
class LightingSpec(_Table):
    """``[lighting]``: the sun, the plain background and the world HDRI, drawn per clip."""

    sun_strength: tuple[float, float] = opt(
        (2.0, 4.0), _range, ": sun energy (EEVEE and Cycles)", lo=0.0
    )
    sun_azimuth: tuple[float, float] = opt(
        (0.0, 360.0), _range, ": degrees; also turns Workbench's studio light"
    )
    sun_elevation: tuple[float, float] = opt((35.0, 70.0), _range, ": degrees above the horizon")
    sun_temperature: tuple[float, float] = opt(
        (6500.0, 6500.0),
        _range,
        ": the sun's colour in kelvin (6500: white; EEVEE and Cycles)",
        lo=1500.0,
        hi=15000.0,
    )
    background_value: tuple[float, float] = opt(
        (0.15, 0.6), _range, ": the background's brightness (HSV value)", lo=0.0, hi=1.0
    )
    background_saturation: tuple[float, float] = opt(
        (0.0, 0.3), _range, ": its saturation (the hue is drawn uniformly)", lo=0.0, hi=1.0
    )
    floor: bool = opt(True, _bool)
    floor_pattern: str = opt(
        "auto", _str,
        choices={"auto": "plain for Workbench, random for EEVEE and Cycles",
                 "plain": "grey", "checker": "two colours drawn per clip",
                 "tiles": "a colour per tile around one drawn per clip",
                 "random": "one of the three per clip"},
    )  # fmt: skip
    floor_tile: tuple[float, float] = opt(
        (0.4, 1.0),
        _range,
        ": metres, a tile's side for the patterns (rounded to 0.2 m)",
        lo=0.2,
        hi=4.0,
    )
    # EEVEE and Cycles: a world HDRI of Blender's own per clip; Workbench keeps the plain
    # background
    hdri: str | tuple[str, ...] = opt(
        "auto",
        _hdri,
        ': any of Blender\'s eight world HDRIs, `"none"`, or a list of '
        + ", ".join(f"`{n}`" for n in HDRI_NAMES),
    )
    hdri_strength: tuple[float, float] = opt((0.6, 1.4), _range, lo=0.0)

    def floor_kind(self, engine: str) -> str:
        """``floor_pattern`` for ``engine``, "auto" resolved: Workbench's flat shading keeps the
        plain grey plane; lit engines draw a floor per clip, darker than the plain grey, which
        a sun and an HDRI light to near white behind pale clothes."""
        if self.floor_pattern != "auto":
            return self.floor_pattern
        return "plain" if engine == ENGINES[0] else "random"


@dataclass(frozen=True)
class OccludersSpec(_Table):
    """``[occluders]``: boxes standing between the person and the cameras, drawn per clip."""

    count: tuple[float, float] = opt(
        (0.0, 0.0), _range, ": boxes per clip (an integer or `[lo, hi]`; 0: none)", lo=0.0, hi=8.0
    )
    distance: tuple[float, float] = opt(
        (0.7, 1.5), _range, ": metres from the person, towards a camera drawn per box", lo=0.3
    )
    spread: float = opt(
        25.0, _float, ": degrees either side of that camera's azimuth", lo=0.0, hi=180.0
    )
    width: tuple[float, float] = opt((0.4, 1.0), _range, unit="m", lo=0.05, hi=5.0)
    height: tuple[float, float] = opt((0.5, 1.4), _range, unit="m", lo=0.05, hi=5.0)
    thickness: tuple[float, float] = opt((0.2, 0.5), _range, unit="m", lo=0.05, hi=5.0)

    def check(self, fail):
        if any(c != int(c) for c in self.count):
            raise fail("count", f"expected whole numbers, got {list(self.count)}")


@dataclass(frozen=True)
class RenderSpec(_Table):
    """``[render]``: the engine and the image size."""

    engine: str = opt("BLENDER_WORKBENCH", _str, choices=ENGINES)
    samples: int | None = opt(None, _posint, "engine default")
    resolution: tuple[int, int] = opt((320, 240), _resolution)


@dataclass(frozen=True)
class OutputsSpec(_Table):
    """``[outputs]``: which files a clip and the data set get."""

    video: str = opt("mp4", _str, choices=VIDEO_FORMATS)
    skeleton: bool = opt(True, _bool)
    skeleton_pixels: str = opt(
        "kinect", _str, choices={"kinect": "mirrored like NTU's files", "video": ""}
    )
    pyskl: bool = opt(True, _bool)
    contact_sheet: bool = opt(True, _bool)
    contact_sheet_clips: int = opt(16, _posint)
    masks: bool = opt(
        False,
        _bool,
        ": per camera a folder of 8-bit PNGs, the object index of every pixel (*Label channels*)",
    )
    depth: bool = opt(
        False, _bool, ": per camera a folder of 16-bit PNGs, millimetres along the optical axis"
    )
    visibility: bool = opt(
        False,
        _bool,
        ": per camera `(T, 25)` codes, visible or hidden and by what, from the depth at each joint",
    )


@dataclass(frozen=True)
class DatasetSpec(_Table):
    """``[dataset]``: names and splits."""

    setup: int = opt(1, _posint, ", the `S` of the names")
    val_fraction: float = opt(0.2, _float, lo=0.0, hi=1.0, open=True)
    # "ntu": NTU's action id where NTU has the class, else 121 + class index; "class": class
    # index + 1; or ((class name, id), …) given in the spec (other classes as "ntu")
    action_ids: str | tuple[tuple[str, int], ...] = opt(
        "ntu",
        _action_ids,
        '; `"class"`; or a table `{ walk = 121, … }`: the `A` of the names, see *Names*',
    )


@dataclass(frozen=True)
class Jitter:
    """Per-clip uniform jitter half-widths (degrees, metres, millimetres) of a camera's
    placement; each is ≥ 0 (read by ``_jitter``)."""

    azimuth: float = 0.0
    elevation: float = 0.0
    distance: float = 0.0
    height: float = 0.0
    focal_length: float = 0.0


@dataclass(frozen=True)
class CameraSpec(_Table):
    """One ``[[cameras]]`` view. The camera looks at a point ``height`` m above the floor over
    the clip's mean root position, from ``distance`` m away, ``azimuth`` degrees about +Z from
    the front (+Y) and ``elevation`` degrees above the horizon.

    Camera motion over the clip (all 0: a static camera): ``orbit`` degrees turned about the
    target and ``dolly`` metres of distance change, both centred on the clip's middle frame
    (negative dolly: towards the target); ``shake`` degrees of handheld shake (the peak of pan,
    tilt and roll, sines of ``shake_hz`` Hz and 1.31 and 0.77 times it, with phases drawn per
    clip)."""

    azimuth: float = opt(0.0, _float, unit="°")
    elevation: float = opt(10.0, _float, unit="°")
    distance: float = opt(4.0, _posfloat, unit="m")
    height: float = opt(1.0, _float, unit="m")
    focal_length: float = opt(35.0, _posfloat, unit="mm")
    sensor_width: float = opt(36.0, _posfloat, unit="mm")
    jitter: Jitter = opt(Jitter(), _jitter, "half-widths")
    orbit: float = opt(0.0, _float, unit="°", lo=-360.0, hi=360.0, lead="camera motion:")
    dolly: float = opt(0.0, _float, unit="m")
    shake: float = opt(0.0, _float, unit="°", lo=0.0, hi=10.0)
    shake_hz: float = opt(1.0, _posfloat, unit="Hz", lo=0.0, hi=15.0)

    def check(self, fail):
        if abs(self.elevation) + self.jitter.elevation >= 89.0:
            raise fail("elevation", "must stay within ±89° with its jitter")
        if self.distance - self.jitter.distance - abs(self.dolly) / 2 <= 0.1:
            raise fail("distance", "distance minus jitter and half the dolly must be > 0.1 m")


@dataclass(frozen=True)
class Spec:
    """A parsed spec: the file it came from and one field per TOML table (:data:`TABLES`)."""

    path: str
    model: ModelSpec = ModelSpec()
    motion: MotionSpec = MotionSpec()
    character: CharacterSpec = CharacterSpec()
    lighting: LightingSpec = LightingSpec()
    occluders: OccludersSpec = OccludersSpec()
    render: RenderSpec = RenderSpec()
    outputs: OutputsSpec = OutputsSpec()
    dataset: DatasetSpec = DatasetSpec()
    cameras: tuple[CameraSpec, ...] = tuple(CameraSpec(azimuth=a) for a in DEFAULT_AZIMUTHS)

    @property
    def base_dir(self) -> Path:
        return Path(self.path).resolve().parent

    def resolved_path(self, value: str) -> Path:
        """A path from the spec, relative to the spec file's folder."""
        p = Path(value).expanduser()
        return p if p.is_absolute() else self.base_dir / p


def _tables() -> dict[str, tuple[type, bool]]:
    """The fields of :class:`Spec` that are TOML tables: name → (dataclass, array of tables)."""
    out = {}
    for f in dataclasses.fields(Spec):
        item = (typing.get_args(f.type) or (None,))[0]
        if dataclasses.is_dataclass(f.type):
            out[f.name] = (f.type, False)
        elif dataclasses.is_dataclass(item):
            out[f.name] = (item, True)
    return out


TABLES = _tables()


def schema_markdown() -> str:
    """docs/BATCH.md's table of the spec's tables and fields, with their defaults."""
    rows = ["| table | fields (default) |", "|---|---|"]
    for name, (cls, array) in TABLES.items():
        text = ""
        for f in dataclasses.fields(cls):
            o = _opt(f)
            words = o.words(f.default)
            item = f"`{f.name}`" + (f" ({words})" if words else "")
            item = f"{o.lead} {item}" if o.lead else item
            text += (("; " if o.lead else ", ") + item) if text else item
        head = f"[[{name}]]" if array else f"[{name}]"
        rows.append(f"| `{head}` | {text} |")
    return "\n".join(rows) + "\n"


# -- parsing ------------------------------------------------------------------------------------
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
    """The spec of parsed TOML ``data``: every value read by its field's :class:`Opt` (the
    tables in the file's order, then the arrays of tables), then every choice, bound and
    check across fields, table by table."""
    reader = _Reader(Path(path), text)
    tables = {}
    for name, content in sorted(data.items(), key=lambda kv: TABLES.get(kv[0], (0, False))[1]):
        if name not in TABLES:
            raise reader.error(name, "", f"unknown table (known: {', '.join(TABLES)})")
        cls, array = TABLES[name]
        if not array:
            if not isinstance(content, dict):
                raise reader.error(name, "", "expected a table")
            tables[name] = _read_table(reader, name, cls, content, f"known in [{name}]")
            continue
        if not (
            isinstance(content, list) and content and all(isinstance(c, dict) for c in content)
        ):
            raise reader.error(name, "", f"expected one or more [[{name}]] tables")
        tables[name] = tuple(
            _read_table(reader, f"{name}[{i}]", cls, c, "known") for i, c in enumerate(content)
        )
    spec = Spec(path=str(path), **tables)
    _check(reader, spec)
    return spec


def _read_table(reader: _Reader, table: str, cls: type, content: dict, known: str):
    """One table's dataclass from its TOML table (``known``: the hint before the field list)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in content.items():
        if key not in fields:
            raise reader.error(table, key, f"unknown field ({known}: {', '.join(fields)})")
        values[key] = _opt(fields[key]).read(value, _At(reader, table, key, value))
    return cls(**values)


def _check(reader: _Reader, spec: Spec) -> None:
    """Every table's choices and bounds, field by field, then its checks across fields; then
    the user character's file."""
    for name, (_, array) in TABLES.items():
        value = getattr(spec, name)
        for table, obj in (
            [(f"{name}[{i}]", v) for i, v in enumerate(value)] if array else [(name, value)]
        ):
            fail = functools.partial(reader.error, table)
            for f in dataclasses.fields(obj):
                problem = _opt(f).violation(getattr(obj, f.name))
                if problem:
                    raise fail(f.name, problem)
            obj.check(fail)
    if spec.character.blend is not None:
        check_blend_file(
            spec.resolved_path(spec.character.blend),
            reader.error("character", "blend", "").args[0],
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
    motion = spec.motion
    if motion.sequences:
        units = []
        for i, seq in enumerate(motion.sequences):
            segs = []
            for j, (name, frames) in enumerate(seq):
                if name not in class_names:
                    raise reader.error("motion", f"sequences[{i}][{j}]",
                                       f"unknown class {name!r}; the model has {', '.join(class_names)}")  # fmt: skip
                segs.append((class_names.index(name), frames))
            units.append(tuple(segs))
        return units
    if motion.classes == "all":
        return list(range(len(class_names)))
    ids = []
    for name in motion.classes:
        if name not in class_names:
            raise reader.error(
                "motion",
                "classes",
                f"unknown class {name!r}; the model has {', '.join(class_names)}",
            )
        ids.append(class_names.index(name))
    return ids


# -- spec.json records --------------------------------------------------------------------------
# Where a flat record (written before the spec had a dataclass per table: {"classes": …,
# "engine": …}) named a field otherwise than the field's own name: (table, field) -> flat name.
_FLAT_NAMES = {("model", "path"): "model", ("character", "kind"): "character_kind"}


def nested_record(record):
    """A ``spec.json`` record in the shape of :class:`Spec` (``{"motion": {"seed": …}, …}``):
    a flat record of an older version has its fields moved into their tables; anything else is
    returned as it is."""
    if not isinstance(record, dict) or any(
        isinstance(record.get(name), dict) for name, (_, array) in TABLES.items() if not array
    ):
        return record
    rest = dict(record)
    nested = {}
    for name, (cls, array) in TABLES.items():
        if array:
            continue
        table = {}
        for f in dataclasses.fields(cls):
            flat = _FLAT_NAMES.get((name, f.name), f.name)
            if flat in rest:
                table[f.name] = rest.pop(flat)
        if table:
            nested[name] = table
    return {**nested, **rest}
