"""Everything that makes a model, and needs torch: the conditional WGAN-GP trainer, checkpoints
with exact resume, the metric registry and ``evaluate``, the paper's c-GAN baseline, ``export``,
run pictures and the benches. Never shipped in the extension.

- ``python -m model_runtime.train --data data/cmu32.npz --out runs/cmu [--steps N] [--resume]``
- ``python -m model_runtime.train.export runs/cmu/last.pt models/my_model.safetensors``
- ``python -m model_runtime.train.evaluate --model models/my_model.safetensors --data ...``
- ``python -m model_runtime.train.inference_bench`` (numpy against torch inference)

The trainer's names are loaded on first use, so the numpy-only parts (``pictures``,
``metrics.kinematics``) import without torch.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "Trainer": ".loop",
    "build_models": ".loop",
    "gradient_penalty": ".loop",
    "load_dataset": ".loop",
    "TrainOptions": ".options",
}
__all__ = ["TrainOptions", "Trainer", "build_models", "gradient_penalty", "load_dataset"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
