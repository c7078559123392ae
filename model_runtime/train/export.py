"""Export a trained generator to our checkpoint format (torch in, numpy-loadable out).

``python -m model_runtime.train.export runs/cmu/last.pt models/cmu_default.safetensors``

Reads a training checkpoint (``last.pt``) or a carry-forward weights file, takes the EMA copy of
G when the run kept one (``--raw`` takes the raw G), computes the truncation centres once
(``w_mean``: per class, the mean mapping output over 1000 draws, seed 0; see
``sampling.class_w_mean``) and writes the safetensors file with ``checkpoint.save_checkpoint``:
config, class names, normalisation and data set name embedded. The result loads with
``load_generator(path, backend="numpy")``.

``--carry-forward FILE`` also writes G and D weights without optimiser state (``.pt``, loads with
``torch.load(weights_only=True)``); ``python -m model_runtime.train --init-from FILE`` continues
training from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import torch

from ..checkpoint import save_checkpoint
from ..config import GeneratorConfig

__all__ = ["export_generator", "generator_from_run"]


def generator_from_run(path: str | Path, raw: bool = False):
    """The torch ``Generator`` (eval mode) stored in a training or carry-forward file."""
    from ..torch_backend.networks import Generator
    from .state import load_carry_forward

    st = load_carry_forward(path)
    if st.get("arch", "kinetic") != "kinetic":
        raise ValueError(
            f"{path}: a {st.get('arch')!r} run; only Kinetic-GAN generators have an export format "
            f"(evaluate reads baseline runs directly)"
        )
    cfg = GeneratorConfig.from_json(st["model_config_json"], source=str(path))
    g = Generator(cfg)
    weights = st["G"] if raw or "G_ema" not in st else st["G_ema"]
    g.load_state_dict(weights, strict=True)
    return g.eval(), cfg, int(st.get("step", 0))


def export_generator(
    src: str | Path,
    dst: str | Path,
    raw: bool = False,
    w_mean_seed: int = 0,
    plant_feet: bool = True,
    extra_smooth: int = 1,
    mirror_draws: bool | None = None,
) -> Path:
    """Write the run's generator to ``dst``. A bone-output model's file asks ``to_joints`` to
    plant the feet (``plant_feet``), so every consumer gets the same cleaned motion.

    :param extra_smooth: an odd tap count: the output's fixed low-pass becomes the run's taps
        convolved with a binomial of that many taps (1: as trained), a wider filter in the same
        last layer of both backends.
    :param mirror_draws: a bone-output model mirrors half its draws (``model_runtime.symmetry``);
        None keeps the run's setting."""
    g, cfg, step = generator_from_run(src, raw=raw)
    if cfg.output == "bones":
        cfg = dataclasses.replace(cfg, plant_feet=plant_feet)
        if mirror_draws is not None:
            cfg = dataclasses.replace(cfg, mirror_draws=mirror_draws)
    elif mirror_draws:
        raise ValueError(
            f"{src}: --mirror-draws is for bone-output models; this one is {cfg.output!r}"
        )
    if extra_smooth != 1:
        cfg = dataclasses.replace(cfg, smooth_taps=widened_taps(cfg.smooth_taps, extra_smooth))
    with torch.no_grad():
        w_mean = g.compute_class_w_mean(1000, seed=w_mean_seed).cpu().numpy()
    return save_checkpoint(dst, g.params_numpy(), cfg, w_mean)


def widened_taps(taps, n: int) -> tuple[float, ...]:
    """``taps`` (empty: none) convolved with the ``n``-tap binomial filter (``n`` odd)."""
    if n < 1 or n % 2 == 0:
        raise ValueError(f"extra smoothing: expected an odd number of taps >= 1, got {n}")
    binomial = np.array([1.0])
    for _ in range(n - 1):
        binomial = np.convolve(binomial, [0.5, 0.5])
    out = np.convolve(np.asarray(taps, np.float64), binomial) if len(taps) else binomial
    return tuple(float(t) for t in out / out.sum())


def write_carry_forward(src: str | Path, dst: str | Path) -> Path:
    """Strip a training checkpoint to its G / D (EMA G, critic projection) weights: the file that is
    committed so a later run can continue training (``--init-from``); no optimiser state."""
    from .state import CARRY_FORMAT, atomic_save, load_carry_forward

    st = load_carry_forward(src)
    keep = ("step", "arch", "options_json", "model_config_json", "G", "D", "G_ema", "proj", "aux")
    obj = {"format": CARRY_FORMAT, **{k: st[k] for k in keep if k in st}}
    atomic_save(obj, Path(dst))
    return Path(dst)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m model_runtime.train.export", description=__doc__.split("\n")[0]
    )
    p.add_argument("src", help="training checkpoint (last.pt) or carry-forward weights file")
    p.add_argument("dst", help="output .safetensors")
    p.add_argument("--raw", action="store_true", help="export the raw G, not its EMA copy")
    p.add_argument("--carry-forward", default="", help="also write the G/D weights file here")
    p.add_argument("--plant-feet", action=argparse.BooleanOptionalAction, default=True,
                   help="bone-output models: to_joints keeps ground-contact feet still")  # fmt: skip
    p.add_argument("--extra-smooth", type=int, default=1,
                   help="widen the output low-pass by a binomial of this many taps (odd; 1: none)")  # fmt: skip
    p.add_argument("--mirror-draws", action=argparse.BooleanOptionalAction, default=None,
                   help="bone-output models: mirror half the draws left/right, as the "
                        "mirror-augmented data is (default: as the run was trained)")  # fmt: skip
    args = p.parse_args(argv)
    out = export_generator(args.src, args.dst, raw=args.raw, plant_feet=args.plant_feet,
                           extra_smooth=args.extra_smooth, mirror_draws=args.mirror_draws)  # fmt: skip
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    if args.carry_forward:
        cf = write_carry_forward(args.src, args.carry_forward)
        print(f"wrote {cf} ({cf.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
