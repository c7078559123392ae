"""Model configuration: everything needed to rebuild a generator from a checkpoint alone."""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import asdict, dataclass, field, fields

from .classes import default_classes
from .skeletons import get_skeleton

AUTHORS_WIDTHS = (512, 256, 128, 64, 32)  # outputs of generator blocks 0..4; blocks 5, 6 give C
AUTHORS_D_WIDTHS = (32, 64, 128, 256, 512, 512)  # outputs of discriminator blocks 0..5
MIN_T, MAX_T = 16, 4096
OUTPUTS = ("joints", "bones")
# Bounds checked before anything is allocated from a config (a model file is untrusted input):
# inclusive ranges of the integer fields, the longest list or string, the largest coordinate in
# metres, the most generator parameters and the longest config JSON.
INT_BOUNDS = {
    "n_classes": (1, 4096),
    "latent_dim": (1, 4096),
    "t_size": (MIN_T, MAX_T),
    "mlp_dim": (1, 64),
    "channels": (1, 16),
}
MAX_WIDTH = 4096  # channels of any generator or discriminator block
MAX_NAME = 256  # characters of a class name or the data-set name
MAX_TAPS = 255
MAX_METRES = 1e4  # normalisation, bone lengths and root statistics
MAX_HEADROOM = 8.0  # GeneratorConfig.root_headroom
MAX_FPS = 1000.0
MAX_PARAMS = 50_000_000  # generator parameters (200 MB of float32); the bundled model has 3.6 M
MAX_JSON = 4 * 1024 * 1024


def _finite_metres(name: str, vals: list[float]) -> list[float]:
    if not all(math.isfinite(v) and abs(v) <= MAX_METRES for v in vals):
        raise ValueError(
            f"GeneratorConfig.{name}: expected finite values within ±{MAX_METRES:g} m, got {vals}"
        )
    return vals


def _norm_value(name: str, value):
    if value is None:
        return None
    if isinstance(value, bool):
        raise ValueError(f"GeneratorConfig.{name}: expected a number or 3 numbers, got {value!r}")
    if isinstance(value, numbers.Real):
        return _finite_metres(name, [float(value)])[0]
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__"):
        raise ValueError(f"GeneratorConfig.{name}: expected a number or 3 numbers, got {value!r}")
    if len(value) != 3:
        raise ValueError(f"GeneratorConfig.{name}: expected 3 values (x, y, z), got {len(value)}")
    try:
        vals = [float(v) for v in value]
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(
            f"GeneratorConfig.{name}: expected a number or 3 numbers, got {value!r}"
        ) from exc
    return _finite_metres(name, vals)


def _int_list(name: str, value, count: int) -> tuple[int, ...]:
    """``count`` integers from 1 to :data:`MAX_WIDTH` (checked before any is converted)."""
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__"):
        raise ValueError(f"GeneratorConfig.{name}: expected {count} channel counts, got {value!r}")
    if len(value) != count or not all(
        isinstance(w, numbers.Integral) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
        for w in value
    ):
        raise ValueError(
            f"GeneratorConfig.{name}: expected {count} integer channel counts from 1 to "
            f"{MAX_WIDTH}, got {list(value) if len(value) <= 16 else f'{len(value)} values'}"
        )
    return tuple(int(w) for w in value)


def _short_text(name: str, value) -> str:
    if not isinstance(value, str | int) or isinstance(value, bool) or len(str(value)) > MAX_NAME:
        shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
        raise ValueError(
            f"GeneratorConfig.{name}: expected a string of at most {MAX_NAME} characters, "
            f"got {shown}"
        )
    return str(value)


@dataclass
class GeneratorConfig:
    """Generator (and discriminator) hyper-parameters plus the data facts stored with a model.

    Shapes: the generator maps ``z (N, latent_dim)`` and labels ``(N,)`` to ``(N, C, T, V)`` with
    ``C = channels``, ``T = t_size``, ``V`` = joints of ``skeleton``.
    """

    n_classes: int  # number of action classes (label embedding is n_classes x n_classes)
    latent_dim: int = 512  # size of z; the mapping network works on latent_dim + n_classes
    t_size: int = 64  # frames T of the output; a multiple of 16 (blocks use T/16 .. T)
    mlp_dim: int = 4  # depth of the mapping network (Linear + LeakyReLU(0.2) each)
    channels: int = 3  # coordinate channels C: 3 (x, y, z) or 2 for the 2-D H3.6M layout
    skeleton: str = "ntu25"  # "ntu25" or "h36m16" (see model_runtime.skeletons)
    widths: tuple[int, ...] = AUTHORS_WIDTHS  # output channels of blocks 0..4 (5 and 6 give C)
    d_widths: tuple[int, ...] = AUTHORS_D_WIDTHS  # discriminator block outputs 0..5
    class_names: list[str] = field(default_factory=list)  # empty -> defaults for the data set
    fps: float = 30.0  # frame rate of the training data
    norm_min: float | list[float] | None = None  # metres = (x+1)/2*(max-min)+min, Z up
    norm_max: float | list[float] | None = None
    dataset: str = ""  # name of the data set the model was trained on
    # The output head (model_runtime.motion_head). "joints": 25 free points (the authors');
    # "bones": root position + one direction per bone, assembled by FK with bone_lengths.
    output: str = "joints"
    smooth_taps: tuple[float, ...] = ()  # fixed temporal low-pass of the output (odd count)
    bone_lengths: list[float] | None = None  # "bones": metres per joint's bone (root 0)
    root_mean: list[float] | None = None  # "bones": root metres = root_mean + root_scale * x
    root_scale: list[float] | None = None
    plant_feet: bool = False  # "bones": to_joints keeps ground-contact feet still (motion_head)
    bone_template: list[list[float]] | None = None  # "bones": (V, 3) pose the output is added to
    root_velocity: bool = False  # "bones": the root slot's x, y are steps from the last frame
    root_clearance: bool = False  # "bones": the root slot's z is the lowest joint's height
    # "bones": the root slot's activation is h * tanh(y / h) instead of tanh(y), so it reaches
    # ±h: a root value near the data's largest (a run's step) is not held at tanh's saturation
    root_headroom: float = 1.0
    # "bones": half the draws (a coin per draw, independent of its z and noise) are mirrored
    # left/right, so the model is as symmetric as its mirror-augmented data (model_runtime.symmetry)
    mirror_draws: bool = False

    def __post_init__(self):
        if not isinstance(self.skeleton, str):
            raise ValueError(f"GeneratorConfig.skeleton: expected a name, got {self.skeleton!r}")
        sk = get_skeleton(self.skeleton)
        self.skeleton = sk.name
        for name, (lo, hi) in INT_BOUNDS.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not lo <= v <= hi:
                raise ValueError(
                    f"GeneratorConfig.{name}: expected an integer from {lo} to {hi}, got {v!r}"
                )
            setattr(self, name, int(v))
        if self.t_size % 16:
            raise ValueError(
                f"GeneratorConfig.t_size: expected a multiple of 16 in {MIN_T}..{MAX_T}, "
                f"got {self.t_size}"
            )
        self.widths = _int_list("widths", self.widths, 5)  # blocks 0-4
        self.d_widths = _int_list("d_widths", self.d_widths, 6)
        if not self.class_names:
            self.class_names = default_classes(self.n_classes, self.skeleton)
        if isinstance(self.class_names, str | bytes | dict) or not hasattr(
            self.class_names, "__len__"
        ):
            raise ValueError(
                f"GeneratorConfig.class_names: expected a list of names, got {self.class_names!r}"
            )
        if len(self.class_names) != self.n_classes:
            raise ValueError(
                f"GeneratorConfig.class_names: expected {self.n_classes} names, "
                f"got {len(self.class_names)}"
            )
        self.class_names = [_short_text("class_names", c) for c in self.class_names]
        self.dataset = _short_text("dataset", self.dataset)
        if isinstance(self.fps, bool) or not isinstance(self.fps, numbers.Real):
            raise ValueError(f"GeneratorConfig.fps: expected a number, got {self.fps!r}")
        self.fps = float(self.fps)
        if not 0 < self.fps <= MAX_FPS:
            raise ValueError(
                f"GeneratorConfig.fps: expected a number > 0 and ≤ {MAX_FPS:g}, got {self.fps}"
            )
        self.norm_min = _norm_value("norm_min", self.norm_min)
        self.norm_max = _norm_value("norm_max", self.norm_max)
        if (self.norm_min is None) != (self.norm_max is None):
            raise ValueError("GeneratorConfig.norm_min/norm_max: give both or neither")
        for name in ("plant_feet", "root_velocity", "root_clearance", "mirror_draws"):
            v = getattr(self, name)
            if isinstance(v, list | dict | str) or v not in (True, False):
                raise ValueError(f"GeneratorConfig.{name}: expected true or false, got {v!r}")
            setattr(self, name, bool(v))
        self._check_head(sk)
        self._check_size()

    def _check_size(self) -> None:
        """The generator's parameter count, from the layout alone (nothing allocated)."""
        from .architecture import generator_param_shapes

        total = sum(math.prod(s) for s in generator_param_shapes(self).values())
        if total > MAX_PARAMS:
            raise ValueError(
                f"GeneratorConfig: {total:,} generator parameters exceed the limit of "
                f"{MAX_PARAMS:,} (n_classes {self.n_classes}, latent_dim {self.latent_dim}, "
                f"mlp_dim {self.mlp_dim}, widths {list(self.widths)})"
            )

    def _check_head(self, sk) -> None:
        from .motion_head import check_taps

        if self.output not in OUTPUTS:
            raise ValueError(
                f"GeneratorConfig.output: expected one of {OUTPUTS}, got {self.output!r}"
            )
        taps = self.smooth_taps
        if isinstance(taps, str | bytes | dict) or not hasattr(taps, "__len__"):
            raise ValueError(
                f"GeneratorConfig.smooth_taps: expected a list of numbers, got {taps!r}"
            )
        if len(taps) > MAX_TAPS or not all(
            isinstance(t, numbers.Real) and not isinstance(t, bool) for t in taps
        ):
            raise ValueError(
                f"GeneratorConfig.smooth_taps: expected at most {MAX_TAPS} numbers, got "
                f"{list(taps) if len(taps) <= 16 else f'{len(taps)} values'}"
            )
        self.smooth_taps = tuple(float(t) for t in taps)
        if self.smooth_taps:
            check_taps(self.smooth_taps)
        h = self.root_headroom
        if isinstance(h, bool) or not isinstance(h, numbers.Real) or not 1.0 <= h <= MAX_HEADROOM:
            raise ValueError(
                f"GeneratorConfig.root_headroom: expected a number from 1 to {MAX_HEADROOM:g}, "
                f"got {h!r}"
            )
        self.root_headroom = float(h)
        if self.output == "joints":
            if self.mirror_draws:
                raise ValueError("GeneratorConfig.mirror_draws is for output 'bones'")
            if self.root_headroom != 1.0:
                raise ValueError("GeneratorConfig.root_headroom is for output 'bones'")
            return
        if self.channels != 3:
            raise ValueError(
                f"GeneratorConfig.output 'bones' needs channels = 3, got {self.channels}"
            )
        for name, n in (("bone_lengths", sk.num_joints), ("root_mean", 3), ("root_scale", 3)):
            v = getattr(self, name)
            ok = (
                v is not None
                and not isinstance(v, str | bytes | dict)
                and hasattr(v, "__len__")
                and len(v) == n
                and all(isinstance(a, numbers.Real) and not isinstance(a, bool) for a in v)
            )
            vals = [float(a) for a in v] if ok else []
            if not ok or not all(math.isfinite(a) and abs(a) <= MAX_METRES for a in vals):
                raise ValueError(
                    f"GeneratorConfig.{name}: expected {n} finite numbers within "
                    f"±{MAX_METRES:g} m, got {v!r}"
                )
            setattr(self, name, vals)
        bad = [
            sk.joint_names[j]
            for j, p in enumerate(sk.parents)
            if p >= 0 and not self.bone_lengths[j] > 0
        ]
        if bad:
            raise ValueError(f"GeneratorConfig.bone_lengths: not positive for the bone(s) to {bad}")
        if not min(self.root_scale) > 0:
            raise ValueError(
                f"GeneratorConfig.root_scale: expected positive values, got {self.root_scale}"
            )
        if self.bone_template is not None:
            t = self.bone_template
            rows = t if isinstance(t, list | tuple) and len(t) == sk.num_joints else None
            ok = rows is not None and all(
                isinstance(r, list | tuple)
                and len(r) == 3
                and all(isinstance(a, numbers.Real) and not isinstance(a, bool) for a in r)
                and all(math.isfinite(a) and abs(a) <= 1.0 for a in r)
                for r in rows
            )
            if not ok:
                raise ValueError(
                    f"GeneratorConfig.bone_template: expected {sk.num_joints} rows of 3 finite "
                    f"numbers within ±1 (mean unit bone directions)"
                )
            self.bone_template = [[float(a) for a in r] for r in rows]

    @property
    def mapping_dim(self) -> int:
        """Width D of the mapping network = n_classes + latent_dim."""
        return self.n_classes + self.latent_dim

    @property
    def num_joints(self) -> int:
        return get_skeleton(self.skeleton).num_joints

    @property
    def has_normalisation(self) -> bool:
        """Whether the output can be converted to metres (``to_joints``)."""
        return self.root_mean is not None if self.output == "bones" else self.norm_min is not None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        d["d_widths"] = list(self.d_widths)
        d["smooth_taps"] = list(self.smooth_taps)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict, source: str = "config") -> GeneratorConfig:
        if not isinstance(d, dict):
            raise ValueError(f"{source}: expected a JSON object, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"{source}: unknown GeneratorConfig field(s) {unknown}")
        if "n_classes" not in d:
            raise ValueError(f"{source}: missing GeneratorConfig field 'n_classes'")
        try:
            return cls(**d)
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise ValueError(f"{source}: {exc}") from exc

    @classmethod
    def from_json(cls, text: str, source: str = "config") -> GeneratorConfig:
        if not isinstance(text, str):
            raise ValueError(f"{source}: config: expected JSON text, got {type(text).__name__}")
        if len(text) > MAX_JSON:
            raise ValueError(
                f"{source}: config JSON of {len(text):,} characters exceeds {MAX_JSON:,}"
            )
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{source}: config is not valid JSON ({exc})") from exc
        except RecursionError:
            raise ValueError(f"{source}: config JSON is nested too deeply") from None
        return cls.from_dict(d, source)
