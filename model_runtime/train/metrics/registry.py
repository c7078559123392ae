"""The metric registry (numpy only): each metric is a function of an :class:`EvalContext`
that returns a dict of named numbers. Register with ``@register_metric``; run with
:func:`calc_metric` or :func:`calc_metrics`.

Feature-based metrics (FID, accuracy, Diversity, Multimodality) call ``ctx.embed``, a callable
that maps clips ``(N, C, T, V)`` to ``(features (N, F), logits (N, K))``; the evaluation CLI
passes the trained ST-GCN classifier there, so this module needs no torch.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...normalisation import to_metres
from ...skeletons import get_skeleton
from . import fid as _fid
from . import kinematics as _kin
from . import mmd as _mmd

__all__ = ["EvalContext", "register_metric", "list_metrics", "calc_metric", "calc_metrics"]

_METRICS: dict[str, Callable[[EvalContext], dict]] = {}


@dataclass
class EvalContext:
    """The sets one metrics row compares.

    :param ref: reference clips ``(N, C, T, V)`` (the real test split), normalised space.
    :param ref_y: their class indices (N,).
    :param clips: the compared clips ``(M, C, T, V)`` (generated, or real train windows).
    :param clips_y: their (conditioning) class indices (M,).
    :param norm_min: normalisation to metres, scalar or (C,).
    :param norm_max: see ``norm_min``.
    :param fps: frame rate of the clips.
    :param skeleton: skeleton name.
    :param embed: clips -> (features, logits), or None when no classifier is available.
    :param bandwidths: fixed MMD bandwidths (from :func:`.mmd.bandwidths` of ``ref``).
    """

    ref: np.ndarray
    ref_y: np.ndarray
    clips: np.ndarray
    clips_y: np.ndarray
    norm_min: np.ndarray | float
    norm_max: np.ndarray | float
    fps: float = 30.0
    skeleton: str = "ntu25"
    embed: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    bandwidths: dict[str, float] | None = None
    cache: dict = field(default_factory=dict)

    def features(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        if self.embed is None:
            raise RuntimeError("this metric needs the action classifier (ctx.embed)")
        if which not in self.cache:
            self.cache[which] = self.embed(self.ref if which == "ref" else self.clips)
        return self.cache[which]

    def joints(self, which: str = "clips") -> np.ndarray:
        """The compared clips (or ``"ref"``) as joint positions ``(M, T, V, 3)``, metres, Z up."""
        key = f"joints/{which}"
        if key not in self.cache:
            x = self.ref if which == "ref" else self.clips
            self.cache[key] = to_metres(x, self.norm_min, self.norm_max)
        return self.cache[key]


def register_metric(fn: Callable[[EvalContext], dict]) -> Callable[[EvalContext], dict]:
    _METRICS[fn.__name__] = fn
    return fn


def list_metrics() -> list[str]:
    return list(_METRICS)


def calc_metric(name: str, ctx: EvalContext) -> dict:
    if name not in _METRICS:
        raise ValueError(f"unknown metric {name!r}; known: {', '.join(_METRICS)}")
    t0 = time.time()
    out = _METRICS[name](ctx)
    out[f"time/{name}"] = time.time() - t0
    return out


def calc_metrics(names: list[str], ctx: EvalContext) -> dict:
    out: dict = {}
    for n in names:
        out.update(calc_metric(n, ctx))
    return out


# ---- the metrics -------------------------------------------------------------------------------


@register_metric
def mmd(ctx: EvalContext) -> dict:
    """Per-class set MMD_a / MMD_s with the fixed median-heuristic bandwidths."""
    bw = ctx.bandwidths or _mmd.bandwidths(ctx.ref)
    res = _mmd.per_class_mmd(ctx.ref, ctx.ref_y, ctx.clips, ctx.clips_y, bw)
    res["bandwidth_a"], res["bandwidth_s"] = bw["a"], bw["s"]
    return res


@register_metric
def mmd_authors(ctx: EvalContext) -> dict:
    """The authors' published variant (first clip per class, joints as samples, max over bw)."""
    return _mmd.authors_mmd(ctx.ref, ctx.ref_y, ctx.clips, ctx.clips_y)


@register_metric
def fid(ctx: EvalContext) -> dict:
    f_ref, _ = ctx.features("ref")
    f_cmp, _ = ctx.features("clips")
    return {"fid": _fid.frechet_distance(f_ref, f_cmp)}


@register_metric
def accuracy(ctx: EvalContext) -> dict:
    """Share of compared clips the classifier assigns to their (conditioning) class, over all
    and per class (``accuracy/c``), and the class recognised least (``accuracy_worst``)."""
    _, logits = ctx.features("clips")
    hit = logits.argmax(1) == ctx.clips_y
    out = {"accuracy": float(hit.mean())}
    for c in np.unique(ctx.clips_y):
        out[f"accuracy/{int(c)}"] = float(hit[ctx.clips_y == c].mean())
    out["accuracy_worst"] = min(v for k, v in out.items() if k.startswith("accuracy/"))
    return out


@register_metric
def diversity(ctx: EvalContext) -> dict:
    f, _ = ctx.features("clips")
    return {
        "diversity": _fid.diversity(f),
        "multimodality": _fid.multimodality(f, ctx.clips_y),
    }


@register_metric
def bone_variation(ctx: EvalContext) -> dict:
    parents = get_skeleton(ctx.skeleton).parents
    return {"bone_cv_pct": _kin.bone_length_variation(ctx.joints(), parents)}


@register_metric
def foot_skating(ctx: EvalContext) -> dict:
    sk = get_skeleton(ctx.skeleton)
    names = sk.joint_names
    feet = [names.index(n) for n in ("FootLeft", "FootRight") if n in names]
    if not feet:
        return {"foot_skate": float("nan"), "contact_ratio": float("nan")}
    return _kin.foot_skating(ctx.joints(), feet, ctx.fps)


def _feet(ctx: EvalContext) -> list[int]:
    names = get_skeleton(ctx.skeleton).joint_names
    return [names.index(n) for n in ("FootLeft", "FootRight") if n in names]


@register_metric
def kinematics(ctx: EvalContext) -> dict:
    """Body validity and motion against the reference (real) clips: hip width and its error,
    broken and sunk draws (the reference's sunk share too), mean acceleration, foot skating and
    ground penetration with their ratios to the reference, how steady the motion is over the
    window (the motion profile deviation, and the reference's), how much the draws of a class
    share their timing within the window (the timing lock and the spread lock, and the reference's),
    how far they turn (the median net turn, the reference's, and per class the ratio of the two),
    how far the pelvis rises and falls (the same three, of the pelvis range), how fast the wrists
    and the ankles move about the pelvis (the same three, of each) and per class the root speed
    against the reference's."""
    names = get_skeleton(ctx.skeleton).joint_names
    out: dict = {}
    j, r = ctx.joints(), ctx.joints("ref")
    if "HipLeft" in names and "HipRight" in names:
        hips = names.index("HipLeft"), names.index("HipRight")
        out["hip_width"] = _kin.hip_width(j, *hips)
        real = _kin.hip_width(r, *hips)
        out["hip_width_err_pct"] = 100.0 * abs(out["hip_width"] - real) / real
    sides = ("HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight")
    if all(n in names for n in sides):
        idx = [names.index(n) for n in sides]
        turn, turn_ref = _kin.net_turn(j, *idx), _kin.net_turn(r, *idx)
        _medians_and_ratios(out, "turn_deg", "turn_ratio", turn, turn_ref, ctx, floor=1.0)
    rise, rise_ref = _kin.pelvis_range(j), _kin.pelvis_range(r)
    _medians_and_ratios(out, "pelvis_range", "pelvis_range_ratio", rise, rise_ref, ctx, floor=0.01)
    for part, pair in (
        ("wrist", ("WristLeft", "WristRight")),
        ("ankle", ("AnkleLeft", "AnkleRight")),
    ):
        if all(n in names for n in pair):
            idx = [names.index(n) for n in pair]
            mine, real = _kin.limb_speed(j, idx, ctx.fps), _kin.limb_speed(r, idx, ctx.fps)
            _medians_and_ratios(out, f"{part}_speed", f"{part}_speed_ratio", mine, real, ctx,
                                floor=0.01)  # fmt: skip
    out["broken_pct"] = 100.0 * _kin.broken_rate(j)
    out["sunk_pct"] = 100.0 * _kin.sunk_rate(j)
    out["sunk_pct_real"] = 100.0 * _kin.sunk_rate(r)
    out["accel"] = _kin.mean_acceleration(j, ctx.fps)
    out["accel_ratio"] = out["accel"] / max(_kin.mean_acceleration(r, ctx.fps), 1e-9)
    feet = _feet(ctx)
    if feet:
        skate = _kin.foot_skating(j, feet, ctx.fps)["foot_skate"]
        real = _kin.foot_skating(r, feet, ctx.fps)["foot_skate"]
        out["skate_ratio"] = skate / max(real, 1e-9)
    out["penetration"] = _kin.ground_penetration(j)
    out["profile_dev"] = _kin.motion_profile_deviation(j, ctx.clips_y)
    out["profile_dev_real"] = _kin.motion_profile_deviation(r, ctx.ref_y)
    out["timing_lock"] = _kin.timing_lock(j, ctx.clips_y)
    out["timing_lock_real"] = _kin.timing_lock(r, ctx.ref_y)
    out["spread_lock"] = _kin.spread_lock(j, ctx.clips_y)
    out["spread_lock_real"] = _kin.spread_lock(r, ctx.ref_y)
    speeds, speeds_ref = _kin.root_speed(j, ctx.fps), _kin.root_speed(r, ctx.fps)
    for c in np.unique(ctx.ref_y):
        mine = speeds[ctx.clips_y == c]
        if len(mine):
            out[f"root_speed_ratio/{int(c)}"] = float(
                mine.mean() / max(speeds_ref[ctx.ref_y == c].mean(), 1e-9)
            )
    ratios = [v for k, v in out.items() if k.startswith("root_speed_ratio/")]
    if ratios:
        out["root_speed_ratio_worst"] = _farthest(ratios)
    return out


def _medians_and_ratios(out: dict, key: str, ratio: str, mine, ref, ctx: EvalContext,
                        floor: float) -> None:  # fmt: skip
    """``out[key]`` and ``out[key + "_real"]``: the medians of a per-clip figure of the clips and
    of the reference; ``out[ratio + "/c"]`` per class and ``out[ratio + "_worst"]``: their
    :func:`_class_median_ratios`, and the one farthest from 1."""
    out[key], out[f"{key}_real"] = float(np.median(mine)), float(np.median(ref))
    ratios = _class_median_ratios(mine, ctx.clips_y, ref, ctx.ref_y, floor=floor)
    out.update({f"{ratio}/{c}": v for c, v in ratios.items()})
    if ratios:
        out[f"{ratio}_worst"] = _farthest(ratios.values())


def _class_median_ratios(mine, mine_y, ref, ref_y, floor: float) -> dict[int, float]:
    """Per class of the reference that the clips have: the median of ``mine`` over the median of
    ``ref``, each at least ``floor`` (so that two values too small to tell apart compare as 1;
    medians, so that a few outliers do not make a class)."""
    out = {}
    for c in np.unique(ref_y):
        m = mine[mine_y == c]
        if len(m):
            out[int(c)] = float(max(np.median(m), floor) / max(np.median(ref[ref_y == c]), floor))
    return out


def _farthest(ratios) -> float:
    """The ratio (generated over real, one per class) farthest from 1, either way."""
    return max(ratios, key=lambda v: abs(np.log(max(v, 1e-9))))
