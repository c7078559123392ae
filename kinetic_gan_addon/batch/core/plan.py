"""The render plan: one :class:`PlanItem` per clip, fully determined by the spec (numpy only).

Every random choice of a clip (ψ, camera jitter, lighting, background) comes from a numpy
generator seeded with ``(spec seed, class id, replication)``, and the motion from the clip seed
``spec seed + replication − 1``; nothing depends on the order in which clips are rendered, so
every shard split and every resumed run produces the same clips.

Names (NTU RGB+D style, see docs/BATCH.md): a clip is ``S{setup}P{performer}R{rep}A{action}``
and its video from camera ``c`` is ``S{setup}C{c}P{performer}R{rep}A{action}``, every number
1-based and at least three digits wide (``A`` = the class's action id, :func:`action_ids`;
``P`` = character, 001 for the mannequin; the clip seed is ``spec seed + R − 1``).
"""

import dataclasses
import math
from dataclasses import asdict, dataclass

import numpy as np

from ...deps import model_runtime
from .cameras import camera_path, intrinsics
from .spec import ENGINES, HDRI_NAMES, CameraSpec, Jitter, Spec, SpecError


@dataclass(frozen=True)
class CameraPlan(CameraSpec):
    """A spec camera as drawn for one clip: its jitter applied (and zero), its shake phases."""

    index: int = 1  # 1-based, the C of the name
    shake_phase: tuple[float, float, float] = (0.0, 0.0, 0.0)  # pan, tilt, roll (rad)

    @property
    def moves(self) -> bool:
        return bool(self.orbit or self.dolly or self.shake)

    def K(self, width: int, height: int) -> np.ndarray:
        return intrinsics(self.focal_length, self.sensor_width, width, height)

    def extrinsics(self, target, frames: int, fps: float) -> np.ndarray:
        """``(frames, 4, 4)`` world→camera OpenCV extrinsics aimed at ``target`` (metres)."""
        return camera_path(target, self.azimuth, self.elevation, self.distance, frames, fps,
                           self.orbit, self.dolly, self.shake, self.shake_hz, self.shake_phase)  # fmt: skip


def _planck_rgb(kelvin: float) -> np.ndarray:
    """Linear Rec.709 RGB of a black body at ``kelvin`` (Planck's law over 380-780 nm with the
    CIE 1931 colour matching functions, in their multi-lobe Gaussian fit by Wyman, Sloan and
    Shirley 2013), before normalising."""
    lam = np.arange(380.0, 781.0, 5.0)

    def g(x, mu, s1, s2):
        return np.exp(-0.5 * ((x - mu) / np.where(x < mu, s1, s2)) ** 2)

    xb = (
        1.056 * g(lam, 599.8, 37.9, 31.0)
        + 0.362 * g(lam, 442.0, 16.0, 26.7)
        - 0.065 * g(lam, 501.1, 20.4, 26.2)
    )
    yb = 0.821 * g(lam, 568.8, 46.9, 40.5) + 0.286 * g(lam, 530.9, 16.3, 31.1)
    zb = 1.217 * g(lam, 437.0, 11.8, 36.0) + 0.681 * g(lam, 459.0, 26.0, 13.8)
    m = lam * 1e-9
    planck = 1.0 / (m**5 * (np.exp(1.4388e-2 / (m * kelvin)) - 1.0))
    xyz = np.array([(xb * planck).sum(), (yb * planck).sum(), (zb * planck).sum()])
    to_rgb = np.array(
        [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]]
    )
    return np.clip(to_rgb @ xyz, 0.0, None)


def kelvin_to_rgb(kelvin: float) -> tuple[float, float, float]:
    """A light colour for a colour temperature: the black body's linear RGB relative to 6500 K's
    (so 6500 K is white, 1, 1, 1), its largest channel scaled to 1."""
    rgb = _planck_rgb(kelvin) / _planck_rgb(6500.0)
    return tuple(round(float(c), 6) for c in rgb / rgb.max())


@dataclass(frozen=True)
class Lighting:
    sun_strength: float
    sun_azimuth: float
    sun_elevation: float
    background: tuple[float, float, float]  # linear RGB
    hdri: str = ""  # world HDRI (spec.HDRI_NAMES) for EEVEE and Cycles; "" for none
    hdri_strength: float = 1.0
    hdri_rotation: float = 0.0  # degrees about +Z
    sun_temperature: float = 6500.0  # kelvin: the sun's colour (sun_rgb)

    @property
    def sun_rgb(self) -> tuple[float, float, float]:
        return kelvin_to_rgb(self.sun_temperature)

    def hdri_for(self, engine: str) -> str:
        """The HDRI that lights and backs this clip in ``engine`` ("" for the plain background:
        none was drawn, or Workbench, which keeps its backdrop)."""
        return "" if engine == ENGINES[0] else self.hdri  # ENGINES[0]: BLENDER_WORKBENCH


FLOOR_PATTERNS = ("checker", "tiles")
FLOOR_CELL = 0.2  # metres: the floor grid's cell; tiles are whole numbers of cells
FLOOR_GREY = (0.55, 0.55, 0.55)


@dataclass(frozen=True)
class Floor:
    """The clip's floor: ``pattern`` "plain" (grey), "checker" (``colours[0]`` and
    ``colours[1]``) or "tiles" (each tile ``colours[0]`` with its value jittered by up to
    ``jitter``), tiles of ``tile`` metres; ``seed`` orders the tiles' jitter."""

    pattern: str = "plain"
    tile: float = 1.0
    colours: tuple[tuple[float, float, float], ...] = (FLOOR_GREY,)
    jitter: float = 0.0
    seed: int = 0

    def cell_colours(self, centres: np.ndarray) -> np.ndarray:
        """``(N, 3)`` linear RGB of the floor cells whose centres are ``centres (N, 2)``."""
        n = int(round(self.tile / FLOOR_CELL))
        idx = np.floor(centres / (n * FLOOR_CELL)).astype(np.int64)
        if self.pattern == "checker":
            pick = (idx[:, 0] + idx[:, 1]) % 2
            return np.asarray(self.colours, np.float64)[pick]
        base = np.asarray(self.colours[0], np.float64)
        if self.pattern == "tiles":
            tiles = (idx[:, 0] * 7919 + idx[:, 1] * 104729 + self.seed) % 2**31
            u = (tiles * 48271 % 2147483647) / 2147483647.0  # one draw per tile, any grid size
            return np.clip(base[None] * (1.0 + self.jitter * (2.0 * u[:, None] - 1.0)), 0.0, 1.0)
        return np.repeat(base[None], len(centres), 0)


@dataclass(frozen=True)
class Occluder:
    """A box on the floor, placed relative to the clip's mean SpineBase position: ``azimuth``
    degrees about +Z from the front (+Y, as a camera's) and ``distance`` m away, turned by
    ``yaw`` degrees; ``size`` (width, thickness, height) in metres, ``rgb`` linear colour."""

    azimuth: float
    distance: float
    yaw: float
    size: tuple[float, float, float]
    rgb: tuple[float, float, float]
    toward_camera: int  # the C of the camera it was placed towards

    def centre(self, root) -> np.ndarray:
        """World centre of its footprint (z = 0) for the clip's mean root ``(3,)``."""
        az = math.radians(self.azimuth)
        return np.array([root[0] - self.distance * math.sin(az),
                         root[1] + self.distance * math.cos(az), 0.0])  # fmt: skip


@dataclass(frozen=True)
class PlanItem:
    """One clip: everything a worker needs besides the spec (plain data, picklable)."""

    index: int  # position in the full plan
    name: str  # clip name, S…P…R…A…
    class_id: int
    class_name: str
    action_id: int  # the A of the name
    rep: int  # 1-based replication within the class
    seed: int
    psi: float
    frames: int
    fps: float
    cameras: tuple[CameraPlan, ...]
    lighting: Lighting
    # an untrimmed clip: (class id, frames) per segment in order ([motion] sequences); empty
    # for a clip of one action
    segments: tuple[tuple[int, int], ...] = ()
    occluders: tuple[Occluder, ...] = ()  # [occluders]: none unless the spec asks
    floor: Floor = Floor()  # [lighting] floor_pattern: plain grey for Workbench by default

    def frame_classes(self) -> np.ndarray:
        """``(frames,)`` int64: the class id of every frame."""
        if not self.segments:
            return np.full(self.frames, self.class_id, np.int64)
        return np.repeat([c for c, _ in self.segments], [n for _, n in self.segments]).astype(
            np.int64
        )

    def video_name(self, camera: CameraPlan) -> str:
        return sample_name(self.name, camera.index)

    def to_dict(self) -> dict:
        return asdict(self)

    def identity(self) -> dict:
        """What names the clip in ``labels.json`` and its manifest row: name, class, action,
        replication, seed and ψ."""
        return {
            "clip": self.name,
            "class_id": self.class_id,
            "class_name": self.class_name,
            "action_id": self.action_id,
            "replication": self.rep,
            "seed": self.seed,
            "psi": self.psi,
        }


# extra words of a clip's seed for the draws added later
SHAKE_STREAM, HDRI_STREAM, OCCLUDER_STREAM, SUN_STREAM, FLOOR_STREAM = 1, 2, 3, 4, 5


def _num(value: int) -> str:
    return f"{value:03d}"


def clip_name(setup: int, performer: int, rep: int, action_id: int) -> str:
    return f"S{_num(setup)}P{_num(performer)}R{_num(rep)}A{_num(action_id)}"


def action_ids(spec: Spec, class_names: list[str]) -> list[int]:
    """The ``A`` code of each of the model's classes under ``[dataset] action_ids``."""
    rule = spec.dataset.action_ids
    if rule == "class":
        return list(range(1, len(class_names) + 1))
    explicit = None if rule == "ntu" else dict(rule)
    try:
        return model_runtime.action_ids(list(class_names), explicit)
    except ValueError as exc:
        raise SpecError(f"{spec.path}: dataset.action_ids: {exc}") from None


def sample_name(clip: str, camera_index: int) -> str:
    """Insert the camera into a clip name: ``S001P001R001A001`` → ``S001C002P001R001A001``."""
    s, rest = clip.split("P", 1)
    return f"{s}C{_num(camera_index)}P{rest}"


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    lo, hi = lo_hi
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def _jittered(rng: np.random.Generator, base: float, half_width: float) -> float:
    return float(base) if half_width == 0 else float(base + rng.uniform(-half_width, half_width))


def _hsv_to_rgb(h: float, s: float, v: float) -> tuple[float, float, float]:
    i = int(h * 6.0) % 6
    f = h * 6.0 - math.floor(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    r, g, b = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return (round(r, 6), round(g, 6), round(b, 6))


def build_plan(spec: Spec, class_names: list[str], class_ids: list[int]) -> list[PlanItem]:
    """All clips of the spec, class by class (in spec order), replication by replication."""
    return plan_items(
        spec, class_names, class_ids, range(len(class_ids) * spec.motion.clips_per_class)
    )


def plan_items(spec: Spec, class_names: list[str], class_ids: list[int], indices) -> list[PlanItem]:
    """The items at ``indices`` of :func:`build_plan`'s list, each made on its own (the same
    items as in the full plan: every clip's draws depend only on its class and replication),
    so a few items of a plan of any size cost no more than those few."""
    codes = action_ids(spec, class_names)
    return [_item(spec, class_names, codes, class_ids, int(i)) for i in indices]


def _item(spec: Spec, class_names, codes, class_ids, index: int) -> PlanItem:
    """``class_ids``: a class id per unit, or (``[motion] sequences``) a tuple of
    ``(class id, (frames_lo, frames_hi))`` segments per unit."""
    m, light = spec.motion, spec.lighting
    unit = class_ids[index // m.clips_per_class]
    sequence = unit if isinstance(unit, tuple) else None
    class_id = sequence[0][0] if sequence else unit
    rep = index % m.clips_per_class + 1
    key = [abs(m.seed), class_id, rep, 0 if m.seed >= 0 else 1]
    rng = np.random.default_rng(key)
    psi = round(_uniform(rng, m.psi), 6)
    cameras = []
    for c, cam in enumerate(spec.cameras, 1):
        kept = {f.name: getattr(cam, f.name) for f in dataclasses.fields(cam)}
        drawn = {
            f.name: round(_jittered(rng, kept[f.name], getattr(cam.jitter, f.name)), 6)
            for f in dataclasses.fields(cam.jitter)
        }
        cameras.append(CameraPlan(**{**kept, **drawn, "jitter": Jitter()}, index=c))
    hue = float(rng.uniform(0.0, 1.0))
    lighting = Lighting(
        sun_strength=round(_uniform(rng, light.sun_strength), 6),
        sun_azimuth=round(_uniform(rng, light.sun_azimuth), 6),
        sun_elevation=round(_uniform(rng, light.sun_elevation), 6),
        background=_hsv_to_rgb(
            hue,
            _uniform(rng, light.background_saturation),
            _uniform(rng, light.background_value),
        ),
    )
    segments: tuple[tuple[int, int], ...] = ()
    performer = 1
    if sequence:  # drawn after every other draw, so plans without sequences are unchanged
        segments = tuple((c, int(rng.integers(lo, hi + 1))) for c, (lo, hi) in sequence)
        performer = index // m.clips_per_class + 1  # P: the sequence's number
    # later features draw from streams of their own, so a plan without them draws as before
    shake_rng = np.random.default_rng([*key, SHAKE_STREAM])
    cameras = [
        dataclasses.replace(c, shake_phase=tuple(round(float(p), 6) for p in shake_rng.uniform(0, 2 * math.pi, 3)))
        if c.shake else c
        for c in cameras
    ]  # fmt: skip
    if light.hdri != "none":
        hdri_rng = np.random.default_rng([*key, HDRI_STREAM])
        names = HDRI_NAMES if light.hdri == "auto" else light.hdri
        lighting = dataclasses.replace(
            lighting,
            hdri=names[int(hdri_rng.integers(len(names)))],
            hdri_strength=round(_uniform(hdri_rng, light.hdri_strength), 6),
            hdri_rotation=round(float(hdri_rng.uniform(0.0, 360.0)), 6),
        )
    lo, hi = light.sun_temperature
    if lo != hi or lo != 6500.0:
        sun = lo if lo == hi else float(np.random.default_rng([*key, SUN_STREAM]).uniform(lo, hi))
        lighting = dataclasses.replace(lighting, sun_temperature=round(sun, 3))
    floor = Floor()
    pattern = light.floor_kind(spec.render.engine)
    if pattern != "plain":
        floor = _floor(light, pattern, np.random.default_rng([*key, FLOOR_STREAM]))
    occluders = _occluders(spec.occluders, cameras, np.random.default_rng([*key, OCCLUDER_STREAM]))
    return PlanItem(
        index=index,
        name=clip_name(spec.dataset.setup, performer, rep, codes[class_id]),
        class_id=class_id,
        class_name=class_names[class_id],
        action_id=codes[class_id],
        rep=rep,
        seed=m.seed + rep - 1,
        psi=psi,
        frames=sum(n for _, n in segments) if segments else m.frames,
        fps=m.fps,
        cameras=tuple(cameras),
        lighting=lighting,
        segments=segments,
        occluders=occluders,
        floor=floor,
    )


def _floor(light, pattern: str, rng) -> Floor:
    """The tile size and colours of one clip's floor of ``pattern`` (``[lighting]
    floor_pattern`` for the engine; "random" picks one here). HSV values of linear RGB:
    0.1–0.45 plain, 0.05–0.2 and 0.3–0.6 checker, 0.15–0.5 tiles (floors of concrete, wood and
    carpet reflect 10–40 %)."""
    if pattern == "random":
        pattern = ("plain", *FLOOR_PATTERNS)[int(rng.integers(3))]
    tile = round(max(1, round(_uniform(rng, light.floor_tile) / FLOOR_CELL)) * FLOOR_CELL, 6)

    def colour(value_lo, value_hi):
        return _hsv_to_rgb(float(rng.uniform()), float(rng.uniform(0.0, 0.5)),
                           float(rng.uniform(value_lo, value_hi)))  # fmt: skip

    if pattern == "plain":
        return Floor("plain", tile, (colour(0.1, 0.45),), 0.0, 0)
    if pattern == "checker":
        return Floor("checker", tile, (colour(0.05, 0.2), colour(0.3, 0.6)), 0.0, 0)
    return Floor("tiles", tile, (colour(0.15, 0.5),), round(float(rng.uniform(0.1, 0.35)), 6),
                 int(rng.integers(2**31)))  # fmt: skip


def _occluders(occ, cameras, rng) -> tuple[Occluder, ...]:
    """``[occluders]``: how many boxes, each towards a camera drawn at random."""
    lo, hi = (int(c) for c in occ.count)
    n = int(rng.integers(lo, hi + 1)) if hi > 0 else 0
    out = []
    for _ in range(n):
        cam = cameras[int(rng.integers(len(cameras)))]
        out.append(Occluder(
            azimuth=round(cam.azimuth + float(rng.uniform(-occ.spread, occ.spread)), 6),
            distance=round(_uniform(rng, occ.distance), 6),
            yaw=round(float(rng.uniform(-30.0, 30.0)), 6),
            size=tuple(round(_uniform(rng, r), 6) for r in (occ.width, occ.thickness, occ.height)),
            rgb=_hsv_to_rgb(float(rng.uniform()), float(rng.uniform(0.1, 0.6)),
                            float(rng.uniform(0.2, 0.8))),
            toward_camera=cam.index,
        ))  # fmt: skip
    return tuple(out)


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/N"`` → ``(i, N)`` with 1 ≤ i ≤ N."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard: expected i/N such as 1/4, got {text!r}") from None
    if not 1 <= i <= n:
        raise ValueError(f"--shard: expected 1 ≤ i ≤ N, got {text!r}")
    return i, n


def shard(items: list[PlanItem], i: int, n: int) -> list[PlanItem]:
    """Shard ``i`` of ``n`` (1-based): every n-th clip, so shards get similar work."""
    return [item for item in items if item.index % n == i - 1]


def estimate_seconds(spec: Spec, n_clips: int, frame_s: float | None = None) -> float:
    """A rough time estimate: per-frame render cost scaled by pixels, plus per-clip set-up."""
    if frame_s is None:
        base = {"BLENDER_WORKBENCH": 0.035, "CYCLES": 0.6, "BLENDER_EEVEE": 0.15}
        w, h = spec.render.resolution
        per = base.get(spec.render.engine, 0.15) * (w * h) / (320 * 240)
        frame_s = max(per, 0.01)
    frames = n_clips * spec.motion.frames * len(spec.cameras)
    return frames * frame_s + n_clips * 0.5
