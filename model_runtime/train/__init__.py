"""Training: the conditional WGAN-GP loop, checkpoints with exact resume, run pictures, bench.

``python -m model_runtime.train --data data/cmu_ntu25.npz --out runs/cmu [--steps N] [--resume]``
"""

from .loop import Trainer, build_models, gradient_penalty, load_dataset
from .options import TrainOptions

__all__ = ["TrainOptions", "Trainer", "build_models", "gradient_penalty", "load_dataset"]
