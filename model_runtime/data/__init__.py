"""Real motion data: CMU BVH clips -> NTU-25 training windows; NTU ``.skeleton`` and the authors'
preprocessed arrays. numpy + stdlib only. See docs/DATA.md.

Submodules: ``bvh`` (reader, forward kinematics), ``cmu`` (Daz -> NTU-25 mapping,
``read_clip``, ``clip_to_ntu25``), ``humanoid`` (any other humanoid skeleton, through ``rigs``),
``resample``, ``windows``, ``labels``, ``dataset`` (build the ``.npz``), ``ntu_skeleton`` (NTU RGB+D ``.skeleton`` reader/writer), ``authors_npy`` (the authors'
``(N, C, T, V, M)`` arrays and label pickles), ``preview`` (PNG contact sheets), ``errors``.
"""

from .errors import AuthorsFormatError, BvhError, DataFormatError, LabelsError, SkeletonFormatError

__all__ = [
    "AuthorsFormatError",
    "BvhError",
    "DataFormatError",
    "LabelsError",
    "SkeletonFormatError",
]
