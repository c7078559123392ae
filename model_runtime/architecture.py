"""The block layout of the Kinetic-GAN generator and discriminator, as plain data.

Both backends (``torch_backend.networks`` and ``numpy_backend``) and the checkpoint validator build from
these specs, so the layout exists in exactly one place. Parameter names are the authors'
``state_dict`` keys.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .skeletons import get_skeleton

if TYPE_CHECKING:  # config validates its size with these layouts: no import back at run time
    from .config import GeneratorConfig

K = 3  # adjacency partitions per graph level
T_KERNEL = 3  # temporal kernel size


@dataclass(frozen=True)
class BlockSpec:
    """One st-gcn block.

    :param level: graph level whose adjacency the block uses.
    :param upsample: add joints (coarser level ``level + 1`` -> ``level``) before anything else.
    :param t_out: frames after the nearest-neighbour temporal resize.
    :param tcn_bn: BatchNorm after the temporal conv.
    :param residual: ``"none"``, ``"identity"`` or ``"conv"`` (1x1 conv + BatchNorm).
    :param activation: ``"lrelu"`` (LeakyReLU 0.2) or ``"tanh"``.
    :param root_headroom: ``h`` of the last block of a bone output: joint 0 (the root slot) takes
        ``h * tanh(y / h)`` instead of ``tanh(y)`` (1: plain tanh everywhere).
    """

    index: int
    c_in: int
    c_out: int
    level: int
    num_joints: int
    upsample: bool
    t_out: int
    tcn_bn: bool
    residual: str
    activation: str
    root_headroom: float = 1.0


def _residual_kind(enabled: bool, c_in: int, c_out: int) -> str:
    if not enabled:
        return "none"
    return "identity" if c_in == c_out else "conv"


def generator_blocks(cfg: GeneratorConfig) -> list[BlockSpec]:
    """The seven generator blocks for ``cfg`` (authors' schedule: T = 1, t/16, t/16 ... t)."""
    sizes = get_skeleton(cfg.skeleton).level_sizes()
    t = cfg.t_size
    c = cfg.channels
    outs = [*cfg.widths, c, c]
    ins = [cfg.mapping_dim, *outs[:-1]]
    levels = [3, 3, 2, 2, 1, 1, 0]
    ups = [False, False, True, False, True, False, True]
    t_outs = [1, t // 16, t // 16, t // 8, t // 4, t // 2, t]
    bns = [False, True, False, True, False, True, False]
    res = [False, True, True, True, True, True, True]
    blocks = []
    for i in range(7):
        blocks.append(
            BlockSpec(
                index=i,
                c_in=ins[i],
                c_out=outs[i],
                level=levels[i],
                num_joints=sizes[levels[i]],
                upsample=ups[i],
                t_out=t_outs[i],
                tcn_bn=bns[i],
                residual=_residual_kind(res[i], ins[i], outs[i]),
                activation="tanh" if i == 6 else "lrelu",
                root_headroom=cfg.root_headroom if i == 6 else 1.0,
            )
        )
    return blocks


def _bn_shapes(prefix: str, c: int) -> dict[str, tuple[int, ...]]:
    return {
        f"{prefix}.weight": (c,),
        f"{prefix}.bias": (c,),
        f"{prefix}.running_mean": (c,),
        f"{prefix}.running_var": (c,),
        f"{prefix}.num_batches_tracked": (),
    }


def generator_param_shapes(cfg: GeneratorConfig) -> dict[str, tuple[int, ...]]:
    """Every generator ``state_dict`` key (authors' naming) with its shape, in the authors' order."""
    d = cfg.mapping_dim
    shapes: dict[str, tuple[int, ...]] = {}
    for j in range(cfg.mlp_dim):
        shapes[f"mlp.mlp.{2 * j}.weight"] = (d, d)
        shapes[f"mlp.mlp.{2 * j}.bias"] = (d,)
    for b in generator_blocks(cfg):
        p = f"st_gcn_networks.{b.index}"
        shapes[f"{p}.gcn.conv.weight"] = (K * b.c_out, b.c_in, 1, 1)
        shapes[f"{p}.tcn.0.weight"] = (b.c_out, b.c_out, T_KERNEL, 1)
        shapes[f"{p}.tcn.0.bias"] = (b.c_out,)
        if b.tcn_bn:
            shapes.update(_bn_shapes(f"{p}.tcn.1", b.c_out))
        if b.residual == "conv":
            shapes[f"{p}.residual.0.weight"] = (b.c_out, b.c_in, 1, 1)
            shapes[f"{p}.residual.0.bias"] = (b.c_out,)
            shapes.update(_bn_shapes(f"{p}.residual.1", b.c_out))
        shapes[f"{p}.noise.weight"] = (1, b.c_out, 1, 1)
    for b in generator_blocks(cfg):
        shapes[f"edge_importance.{b.index}"] = (K, b.num_joints, b.num_joints)
    shapes["label_emb.weight"] = (cfg.n_classes, cfg.n_classes)
    return shapes


@dataclass(frozen=True)
class DiscBlockSpec:
    """One discriminator block: graph conv at ``level``, temporal conv, residual, then
    optional joint down-sampling to ``level + 1`` and a nearest temporal resize to ``t_out``."""

    index: int
    c_in: int
    c_out: int
    level: int
    num_joints: int
    downsample: bool
    t_out: int
    residual: str


def discriminator_blocks(cfg: GeneratorConfig, channels: int | None = None) -> list[DiscBlockSpec]:
    """The six discriminator blocks (authors' layout; widths from ``cfg.d_widths``).

    ``channels``: the input channels per joint when the critic is given more than the
    generator's ``cfg.channels`` (velocities beside the frames, ``train.critic_inputs``)."""
    sizes = get_skeleton(cfg.skeleton).level_sizes()
    t = cfg.t_size
    outs = list(cfg.d_widths)
    ins = [(channels or cfg.channels) + cfg.n_classes, *outs[:-1]]
    levels = [0, 1, 1, 2, 2, 3]
    downs = [True, False, True, False, True, False]
    t_outs = [t, t, t // 2, t // 4, t // 8, t // 16]
    res = [False, True, True, True, True, True]
    return [
        DiscBlockSpec(
            index=i,
            c_in=ins[i],
            c_out=outs[i],
            level=levels[i],
            num_joints=sizes[levels[i]],
            downsample=downs[i],
            t_out=t_outs[i],
            residual=_residual_kind(res[i], ins[i], outs[i]),
        )
        for i in range(6)
    ]


def discriminator_param_shapes(cfg: GeneratorConfig) -> dict[str, tuple[int, ...]]:
    """Every discriminator ``state_dict`` key (the authors' naming) with its shape."""
    shapes: dict[str, tuple[int, ...]] = {}
    blocks = discriminator_blocks(cfg)
    for b in blocks:
        p = f"st_gcn_networks.{b.index}"
        shapes[f"{p}.gcn.conv.weight"] = (K * b.c_out, b.c_in, 1, 1)
        shapes[f"{p}.tcn.weight"] = (b.c_out, b.c_out, T_KERNEL, 1)
        shapes[f"{p}.tcn.bias"] = (b.c_out,)
        if b.residual == "conv":
            shapes[f"{p}.residual.weight"] = (b.c_out, b.c_in, 1, 1)
            shapes[f"{p}.residual.bias"] = (b.c_out,)
    for b in blocks:
        shapes[f"edge_importance.{b.index}"] = (K, b.num_joints, b.num_joints)
    shapes["label_emb.weight"] = (cfg.n_classes, cfg.n_classes)
    shapes["fcn.weight"] = (1, blocks[-1].c_out)
    shapes["fcn.bias"] = (1,)
    return shapes
