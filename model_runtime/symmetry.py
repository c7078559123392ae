"""Left/right symmetry of a bone-output generator's draws (numpy only).

The training windows are added once more mirrored (``data prepare --mirror``), so the data's
distribution is exactly symmetric about the ``x = 0`` plane of a window's first frame (which
faces +Y): every real class drifts sideways by 0.00 m on average. A GAN's distribution need not
be: the s32T export's basketball dribbles drifted 0.27 m to the left in 32 frames, its dances
0.35 m to the left and its runs 0.45 m to the right, on average over 100 draws each.

With ``GeneratorConfig.mirror_draws`` every draw is mirrored with probability 1/2, by a coin
that is independent of its z and noise (its own stream of the draw's seed). The model's
distribution is then the mixture of G's and its mirror image: symmetric like the data's. Against
a symmetric reference this can only lower an RBF MMD, since the mirror is an isometry:
``|(μ_G + M μ_G) / 2 - μ_real| = |(I + M) / 2 (μ_G - μ_real)| <= |μ_G - μ_real|``.

A mirrored draw is the mirror of the same draw in every frame: in the bone space (``(N, 3, T,
V)``, ``motion_head``) x is negated and every joint swaps with its counterpart (the bone
``parent(v) -> v`` with the bone of ``v``'s counterpart). Forward kinematics of the mirrored
bones is the mirrored body exactly, because a data set of mirrored windows has equal left and
right bone lengths (``canonical_body`` takes medians over both).
"""

from __future__ import annotations

import numpy as np

from .motion_head import ROOT
from .skeletons import get_skeleton

#: the seed stream of the mirror coin: ``default_rng([MIRROR_STREAM, seed])``, so a draw's z and
#: noise (``default_rng(seed)``) are unchanged and the coin is independent of them
MIRROR_STREAM = 0x4D49  # "MI"


def mirror_index(skeleton) -> np.ndarray:
    """``(V,)`` joint -> its left/right counterpart (itself on the midline), by name."""
    sk = get_skeleton(skeleton) if isinstance(skeleton, str) else skeleton
    index = {n: i for i, n in enumerate(sk.joint_names)}
    out = []
    for n in sk.joint_names:
        m = n.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")
        if m not in index:
            raise ValueError(f"skeleton {sk.name!r}: joint {n!r} has no counterpart {m!r}")
        out.append(index[m])
    idx = np.asarray(out, np.int64)
    parents = np.asarray(sk.parents)
    swapped = np.where(parents[idx] >= 0, idx[np.maximum(parents[idx], 0)], -1)
    if not np.array_equal(parents, swapped):
        raise ValueError(f"skeleton {sk.name!r}: its parents are not left/right symmetric")
    return idx


def mirror_coins(n: int, seeds=None, rng: np.random.Generator | None = None) -> np.ndarray:
    """``(N,)`` bool: which of ``n`` draws are mirrored. With ``seeds`` each coin comes from its
    draw's own seed only (``default_rng([MIRROR_STREAM, seed])``); otherwise from ``rng``."""
    if seeds is not None:
        seeds = [int(s) for s in np.asarray(seeds).reshape(-1)]
        if len(seeds) != n:
            raise ValueError(f"seeds: expected {n} seeds (one per sample), got {len(seeds)}")
        return np.array(
            [np.random.default_rng([MIRROR_STREAM, s]).random() < 0.5 for s in seeds], bool
        )
    rng = rng if rng is not None else np.random.default_rng()
    return rng.random(n) < 0.5


def require_bones(config) -> None:
    """Mirroring draws is defined for bone-output models only; raise for any other."""
    if config.output != "bones":
        raise ValueError(
            f"mirroring draws needs a bone-output model (output 'bones'), not {config.output!r}"
        )


def root_x_offset(config) -> float:
    """In the root slot's normalised x, ``-x - offset`` mirrors the root: ``offset = 2
    root_mean_x / root_scale_x`` (metres ``m + s x`` become ``-(m + s x)``)."""
    return 2.0 * float(config.root_mean[0]) / float(config.root_scale[0])


def mirror_raw(raw: np.ndarray, config, which=None) -> np.ndarray:
    """A bone-output model's ``(N, 3, T, V)`` output with the draws ``which`` (``(N,)`` bool;
    None: all) mirrored left/right. The input is not changed."""
    require_bones(config)
    x = np.asarray(raw, np.float32)
    if x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(f"mirror_raw: expected (N, 3, T, V), got {x.shape}")
    which = np.ones(len(x), bool) if which is None else np.asarray(which, bool).reshape(-1)
    if which.shape != (len(x),):
        raise ValueError(f"mirror_raw: expected {len(x)} flags, got {which.shape[0]}")
    out = x.copy()
    if not which.any():
        return out
    m = x[which][..., mirror_index(config.skeleton)]
    m[:, 0] *= -1.0
    m[:, 0, :, ROOT] -= np.float32(root_x_offset(config))
    out[which] = m
    return out
