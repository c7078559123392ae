"""Training checkpoints: everything needed for an exact resume, in a file that loads with
``torch.load(weights_only=True)`` (tensors, numbers, strings; no pickled classes).

``last.pt`` holds the step, G, D (and the EMA copy of G), both optimiser states and the torch RNG
states. :func:`save_carry_forward` writes the small G/D-weights-only file that is committed so a
later run can continue training from it (``--init-from``), without optimiser state.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ..atomic import atomic_write

FORMAT = "kinetic-gan-train/1"
CARRY_FORMAT = "kinetic-gan-carry/1"


def atomic_save(obj, path: Path) -> None:
    atomic_write(path, lambda f: torch.save(obj, f))


def save_train_state(path: str | Path, trainer) -> None:
    t = trainer
    obj = {
        "format": FORMAT,
        "step": t.step,
        "g_steps": t.g_steps,
        "arch": t.opts.arch,
        "options_json": t.opts.to_json(),
        "model_config_json": t.model_config_json,
        "G": t.G.state_dict(),
        "D": t.D.state_dict(),
        "optG": t.optG.state_dict(),
        "optD": t.optD.state_dict(),
        "rng_cpu": torch.get_rng_state(),
        "elapsed": t.elapsed(),
    }
    if t.G_ema is not None:
        obj["G_ema"] = t.G_ema.state_dict()
    if t.proj is not None:
        obj["proj"] = t.proj.state_dict()
    if t.aux is not None:
        obj["aux"] = t.aux.state_dict()
    if torch.cuda.is_available():
        obj["rng_cuda"] = torch.cuda.get_rng_state_all()
    atomic_save(obj, Path(path))


def load_train_state(path: str | Path) -> dict:
    obj = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise ValueError(f"{path}: not a training checkpoint (expected format {FORMAT!r})")
    return obj


def save_carry_forward(path: str | Path, trainer) -> None:
    """G, D (and EMA G) weights, the model config and the step count; no optimiser state."""
    t = trainer
    obj = {
        "format": CARRY_FORMAT,
        "step": t.step,
        "arch": t.opts.arch,
        "options_json": t.opts.to_json(),
        "model_config_json": t.model_config_json,
        "G": t.G.state_dict(),
        "D": t.D.state_dict(),
    }
    if t.G_ema is not None:
        obj["G_ema"] = t.G_ema.state_dict()
    if t.proj is not None:
        obj["proj"] = t.proj.state_dict()
    if t.aux is not None:
        obj["aux"] = {"net": t.aux.net.state_dict()}
    atomic_save(obj, Path(path))


def load_carry_forward(path: str | Path) -> dict:
    obj = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(obj, dict) or obj.get("format") not in (CARRY_FORMAT, FORMAT):
        raise ValueError(f"{path}: not a carry-forward weights file (format {CARRY_FORMAT!r})")
    return obj
