"""Placing the output of a model that stores no normalisation (the authors' ``.pth`` files).

The authors' checkpoints generate joints in their data set's normalised space, and the file does
not say which: neither the scale nor the axes. Bone *directions* do not depend on scale or
offset, and a person's proportions are known, so both can be estimated from the model itself:

- **scale**: over a fixed set of draws, the median length of every bone in output units against
  :data:`REFERENCE_BONE_LENGTHS` (metres); the scale is the median of the per-bone ratios, so a
  few badly generated bones do not move it;
- **axes**: *up* is the mean direction of the spine (SpineBase -> SpineShoulder), *forward* the
  mean direction of the feet (ankle -> foot tip) made orthogonal to it. The rotation takes them to
  the project's world (Z up, the body facing -Y, as ``to_joints`` of this project's models);
- **position**: each clip's SpineBase starts above the origin, and its lowest joint over the clip
  touches the floor (z = 0).

The estimate is made once per loaded model (``LoadedGenerator.placement``) and reported in
words (:attr:`Placement.note`), so a user sees that the metres are an estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeletons import get_skeleton

# Median bone lengths (metres) of the CMU motion capture in the NTU-25 layout, every joint to its
# parent (0 for the root), as measured on this project's training windows (docs/DATA.md); a test
# checks them against the real clips.
REFERENCE_BONE_LENGTHS = {
    "ntu25": (0.0, 0.265, 0.072, 0.081, 0.125, 0.282, 0.237, 0.090, 0.125, 0.282, 0.237, 0.090,
              0.092, 0.368, 0.454, 0.127, 0.092, 0.368, 0.454, 0.127, 0.281, 0.060, 0.062,
              0.060, 0.062),
}  # fmt: skip
ESTIMATE_DRAWS, ESTIMATE_SEED = 32, 0  # draws the estimate is made from (all classes in turn)
MIN_BONE = 0.05  # m: shorter reference bones (hand tips, thumbs) are left out of the scale


@dataclass(frozen=True)
class Placement:
    """Output units -> world metres: ``world = rotation @ (scale * out)``, then moved per clip."""

    scale: float  # metres per output unit
    rotation: np.ndarray  # (3, 3): output axes -> world axes (Z up, facing -Y)
    note: str  # how it was estimated, in words, for the user

    def apply(self, raw: np.ndarray, skeleton: str = "ntu25") -> np.ndarray:
        """``(N, 3, T, V)`` output -> ``(N, T, V, 3)`` float32 metres, Z up, each clip with its
        SpineBase starting above the origin and its lowest joint on the floor."""
        sk = get_skeleton(skeleton)
        root = sk.joint_names.index("SpineBase")
        x = np.moveaxis(np.asarray(raw, np.float64), 1, -1) * self.scale  # (N, T, V, 3)
        j = x @ self.rotation.T
        j[..., :2] -= j[:, :1, root : root + 1, :2]
        j[..., 2] -= j[..., 2].min(axis=(1, 2), keepdims=True)
        return j.astype(np.float32)


def estimate_placement(raw: np.ndarray, skeleton: str = "ntu25") -> Placement:
    """The :class:`Placement` of a model, from ``(N, 3, T, V)`` outputs of it."""
    if skeleton not in REFERENCE_BONE_LENGTHS:
        raise ValueError(f"no reference bone lengths for skeleton {skeleton!r}")
    sk = get_skeleton(skeleton)
    names = sk.joint_names
    x = np.moveaxis(np.asarray(raw, np.float64), 1, -1)  # (N, T, V, 3)
    if x.ndim != 4 or x.shape[-1] != 3 or x.shape[2] != sk.num_joints:
        raise ValueError(
            f"estimate_placement: expected (N, 3, T, {sk.num_joints}), got {raw.shape}"
        )
    ref = np.asarray(REFERENCE_BONE_LENGTHS[skeleton])
    parents = np.asarray(sk.parents)
    bones = [v for v in range(len(parents)) if parents[v] >= 0 and ref[v] >= MIN_BONE]
    lengths = np.linalg.norm(x[:, :, bones] - x[:, :, parents[bones]], axis=-1)
    med = np.median(lengths.reshape(-1, len(bones)), axis=0)
    if not np.all(np.isfinite(med)) or np.median(med) <= 0:
        raise ValueError("estimate_placement: the outputs have no measurable bone lengths")
    scale = float(np.median(ref[bones] / np.maximum(med, 1e-12)))

    def mean_dir(a: str, b: str) -> np.ndarray:
        d = x[:, :, names.index(b)] - x[:, :, names.index(a)]
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        m = d.reshape(-1, 3).mean(axis=0)
        return m / max(float(np.linalg.norm(m)), 1e-12)

    up = mean_dir("SpineBase", "SpineShoulder")
    feet = mean_dir("AnkleLeft", "FootLeft") + mean_dir("AnkleRight", "FootRight")
    forward = feet - up * float(feet @ up)
    if np.linalg.norm(forward) < 1e-6:  # feet along the spine: no facing to read
        forward = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    forward /= np.linalg.norm(forward)
    side = np.cross(up, forward)  # completes a right-handed frame: (side, -forward, up) = (X, Y, Z)
    # rows: where each world axis points in output coordinates; world x = side, -y = forward
    rotation = np.stack([side, -forward, up])
    note = (
        f"placed by estimate (the file stores no normalisation): 1 output unit = {scale:.3f} m "
        f"from median bone lengths, up = output axis ({_axis_words(up)}), facing = output axis "
        f"({_axis_words(forward)})"
    )
    return Placement(scale=scale, rotation=rotation, note=note)


def _axis_words(v: np.ndarray) -> str:
    return ", ".join(f"{c:+.2f}" for c in v)
