"""Evaluation metrics for action synthesis, as a registry (StyleGAN2-ADA style).

``registry`` holds the metrics; ``mmd``, ``fid`` and ``kinematics`` are numpy only;
``classifier`` (the ST-GCN feature extractor) needs torch and is imported only where used.
"""

from .registry import EvalContext, calc_metric, calc_metrics, list_metrics, register_metric

__all__ = ["EvalContext", "calc_metric", "calc_metrics", "list_metrics", "register_metric"]
