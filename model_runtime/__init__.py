"""Kinetic-GAN model runtime: skeletons, graphs, generator backends, checkpoints, data, training.

Only the training and torch-backend modules import torch; everything needed for inference runs on
numpy alone. Imports inside this package are relative, so it also works as a subpackage of the
built Blender extension.

This front is what other packages use (the Blender add-on reaches nothing else): loading a
generator, the motion request both the add-on and the batch renderer make, clip plausibility,
class ids, the NTU ``.skeleton`` writer of the batch renderer and the one atomic file writer.
"""

from .api import CheckpointError, LoadedGenerator, load_generator, resolve_model_path
from .atomic import PARTIAL, atomic_write, temp_path
from .classes import action_ids
from .compose import MAX_FRAMES, Sequence, compose
from .data.ntu_skeleton import body_from_xyz, camera_to_pixels, format_skeleton
from .quality import check, reach
from .request import DEFAULT_PSI, MotionRequest, check_frames, class_index, make_motion
from .threads import single_threaded

__all__ = [
    "DEFAULT_PSI",
    "MAX_FRAMES",
    "PARTIAL",
    "CheckpointError",
    "LoadedGenerator",
    "MotionRequest",
    "Sequence",
    "action_ids",
    "atomic_write",
    "body_from_xyz",
    "camera_to_pixels",
    "check",
    "check_frames",
    "class_index",
    "compose",
    "format_skeleton",
    "load_generator",
    "make_motion",
    "reach",
    "resolve_model_path",
    "single_threaded",
    "temp_path",
]
