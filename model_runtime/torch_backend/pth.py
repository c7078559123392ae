"""The authors' ``.pth`` read through torch: ``torch.load(weights_only=True)``, tensors only.

A leaf of the optional torch backend: ``checkpoint`` imports it (inside a function) when torch
is there to read a ``.pth``; without torch ``pth_reader`` reads the same files.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch

from ..pth_reader import check_state_dict
from ..safetensors_io import CheckpointError


def read_pth_torch(path) -> dict[str, np.ndarray]:
    """``torch.load(path, weights_only=True, map_location="cpu")`` as numpy arrays."""
    path = Path(path)
    try:
        obj = torch.load(path, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError, KeyError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(
            f"{path}: expected a torch state_dict of tensors (weights_only load), found a file "
            f"that cannot be loaded safely: {msg}"
        ) from exc
    obj = check_state_dict(obj, path, torch.Tensor)
    return {k: v.detach().cpu().numpy().copy() for k, v in obj.items()}
