"""Kinetic-GAN generator and discriminator in torch, numerically identical to the authors' code.

``Generator.state_dict()`` has exactly the authors' keys (``mlp.mlp.*``, ``st_gcn_networks.*``,
``edge_importance.*``, ``label_emb.weight``), so their ``.pth`` files load with ``strict=True``.
``Generator.mapping`` and ``Generator.synthesis`` are views over those same parameters (they are
not registered again, so they add no keys). The graph matrices are non-persistent buffers.

Differences from the authors' code that change nothing beyond float32 rounding (a test compares
outputs, float64 gradients and BatchNorm statistics with the plain block order): the mapping
network runs batched; linear steps that commute with the joint up-sampling and the nearest frame
repetition (bias-free 1x1 convs, wide temporal-conv taps) run before them; 1x1 convs on small
planes are matmuls. The truncation mean ``w_mean`` is computed once and kept, and noise can be
passed in.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..architecture import T_KERNEL, K, discriminator_blocks, generator_blocks
from ..config import GeneratorConfig
from ..graph import Graph
from ..motion_head import EPS as HEAD_EPS
from ..motion_head import ROOT
from ..sampling import as_w_mean, class_w_mean, w_mean_inputs

LRELU = 0.2
SMALL_PLANE = 20  # T * V up to which a 1x1 convolution runs as a matmul
TAPS_MIN_CHANNELS = 128  # temporal conv at input frame rate from this many channels


def _as_tensor(x, dtype=None, device=None) -> torch.Tensor:
    t = x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x))
    return t.to(device=device, dtype=dtype) if (dtype or device) else t


def temporal_resize(x: torch.Tensor, t_out: int) -> torch.Tensor:
    """Nearest-neighbour resize of ``(N, C, T, V)`` along T (``F.interpolate`` 'nearest')."""
    t_in = x.shape[2]
    if t_in == t_out:
        return x
    if t_out % t_in == 0:
        return x.repeat_interleave(t_out // t_in, dim=2)
    idx = (torch.arange(t_out, device=x.device) * t_in) // t_out
    return x.index_select(2, idx)


def conv1x1(
    x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None = None
) -> torch.Tensor:
    """1x1 convolution ``(N, C_in, T, V) -> (N, C_out, T, V)``; a matmul for small frame x joint
    planes, where it is faster than the convolution kernels on CPU (several times for 1 x 1)."""
    n, c, t, v = x.shape
    w2 = weight.view(weight.shape[0], -1)
    if t * v == 1:
        return F.linear(x.view(n, c), w2, bias).view(n, -1, 1, 1)
    if t * v <= SMALL_PLANE:
        out = torch.matmul(w2, x.reshape(n, c, t * v)).view(n, -1, t, v)
        return out if bias is None else out + bias.view(1, -1, 1, 1)
    return F.conv2d(x, weight, bias)


def temporal_conv(tcn: nn.Sequential, y: torch.Tensor, r: int = 1) -> torch.Tensor:
    """``tcn`` (kernel-3 conv along T, zero padding 1, optional BatchNorm) applied to ``y``
    repeated ``r`` times along T (nearest up-sampling), ``(N, C, T_in, V) -> (N, C, r T_in, V)``.

    With one frame only the centre tap sees data (a matmul). With ``r > 1`` and enough channels
    the three taps are computed at ``T_in`` (they commute with the repetition) and combined at
    full resolution; BatchNorm always sees the full-resolution tensor.
    """
    conv = tcn[0]
    n, c, t_in, v = y.shape
    if t_in == 1 and r == 1:
        flat = y.permute(0, 3, 1, 2).reshape(n * v, c)
        out = F.linear(flat, conv.weight[:, :, 1, 0], conv.bias)
        out = out.view(n, v, -1, 1).permute(0, 2, 3, 1)
    elif r > 1 and c >= TAPS_MIN_CHANNELS:
        w = conv.weight[:, :, :, 0].permute(2, 0, 1).reshape(3 * c, c, 1, 1)  # taps t-1, t, t+1
        z = conv1x1(y, w).repeat_interleave(r, dim=2).view(n, 3, c, t_in * r, v)
        prev = F.pad(z[:, 0], (0, 0, 1, 0))[:, :, :-1]  # tap on frame t - 1
        nxt = F.pad(z[:, 2], (0, 0, 0, 1))[:, :, 1:]  # tap on frame t + 1
        out = z[:, 1] + prev + nxt + conv.bias.view(1, -1, 1, 1)
    else:
        out = conv(temporal_resize(y, t_in * r))
    return tcn[1](out) if len(tcn) > 1 else out


class GraphConv(nn.Module):
    """1x1 conv to ``K * C_out`` channels, then mixing over joints with ``A (K, V, W)``.

    Shape: ``(N, C_in, T, V) -> (N, C_out, T, W)``; the K groups are contiguous channel blocks.
    """

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.c_out = c_out
        self.conv = nn.Conv2d(c_in, K * c_out, kernel_size=1, bias=False)

    def forward(self, x: torch.Tensor, A: torch.Tensor) -> torch.Tensor:
        n, _, t, v = x.shape
        h = conv1x1(x, self.conv.weight).view(n, K, self.c_out, t, v)
        return torch.einsum("nkctv,kvw->nctw", h, A)


class NoiseInjection(nn.Module):
    """``x + weight (1, C, 1, 1) * noise (N, 1, T, V)``."""

    def __init__(self, channels: int):
        super().__init__()
        self.weight = nn.Parameter(torch.zeros(1, channels, 1, 1))

    def forward(self, x: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        return x + self.weight * noise


class GeneratorBlock(nn.Module):
    """One generator st-gcn block (see ``architecture.BlockSpec``)."""

    def __init__(self, spec, A: np.ndarray, up: np.ndarray | None):
        super().__init__()
        self.spec = spec
        self.gcn = GraphConv(spec.c_in, spec.c_out)
        tcn = [nn.Conv2d(spec.c_out, spec.c_out, (T_KERNEL, 1), 1, ((T_KERNEL - 1) // 2, 0))]
        if spec.tcn_bn:
            tcn.append(nn.BatchNorm2d(spec.c_out))
        self.tcn = nn.Sequential(*tcn)
        if spec.residual == "conv":
            self.residual = nn.Sequential(
                nn.Conv2d(spec.c_in, spec.c_out, kernel_size=1), nn.BatchNorm2d(spec.c_out)
            )
        self.noise = NoiseInjection(spec.c_out)
        self.register_buffer("A", torch.from_numpy(A.copy()), persistent=False)
        if spec.upsample:
            self.register_buffer("up", torch.from_numpy(up.copy()), persistent=False)

    def forward(self, x: torch.Tensor, importance: torch.Tensor, noise: torch.Tensor):
        """``(N, C_in, T_in, V_coarse or V) -> (N, C_out, T_out, V)``.

        Same function as the authors' block (up-sample joints, repeat frames, then convolve), but
        the bias-free 1x1 convolutions run before the joint up-sampling and frame repetition,
        which commute with them; BatchNorm still sees the full-resolution tensor.
        """
        s = self.spec
        A = self.A * importance  # (K, V, V)
        if s.upsample:
            A = torch.einsum("cv,kvw->kcw", self.up, A)  # (K, Vc, V): up-sample, then mix
        y = temporal_conv(self.tcn, self.gcn(x, A), s.t_out // x.shape[2])
        if s.residual == "conv":
            conv, bn = self.residual[0], self.residual[1]
            res = conv1x1(x, conv.weight)  # bias after up-sampling, as in the original
            if s.upsample:
                res = res @ self.up
            y = y + bn(temporal_resize(res, s.t_out) + conv.bias.view(1, -1, 1, 1))
        elif s.residual == "identity":
            res = x @ self.up if s.upsample else x
            y = y + temporal_resize(res, s.t_out)
        y = self.noise(y, noise)
        if s.activation != "tanh":
            return F.leaky_relu(y, LRELU)
        if s.root_headroom == 1:
            return torch.tanh(y)
        h = s.root_headroom  # joint 0, the root slot, reaches ±h (architecture.BlockSpec)
        return torch.cat([h * torch.tanh(y[..., :1] / h), torch.tanh(y[..., 1:])], dim=3)


class MappingMLP(nn.Module):
    """``mlp_dim`` x [Linear(D, D), LeakyReLU(0.2)]; keys ``mlp.<2j>.weight/bias``."""

    def __init__(self, dim: int, depth: int, init: str = "authors"):
        super().__init__()
        layers: list[nn.Module] = []
        for _ in range(depth):
            lin = nn.Linear(dim, dim)
            if init == "authors":  # the authors' init: weight ~ N(0, 1), bias 0
                nn.init.normal_(lin.weight)
                nn.init.zeros_(lin.bias)
            layers += [lin, nn.LeakyReLU(LRELU)]
        self.mlp = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp(x)


class MappingNetwork(nn.Module):
    """Label embedding, then ``[embedding | z]`` through the MLP: ``(N, latent), (N,) -> (N, D)``."""

    def __init__(self, label_emb: nn.Embedding, mlp: MappingMLP):
        super().__init__()
        self.label_emb = label_emb
        self.mlp = mlp

    def forward(self, z: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat((self.label_emb(labels), z), dim=-1))


class OutputHead(nn.Module):
    """The parameter-free last layer of ``model_runtime.motion_head`` in torch (differentiable):
    fixed temporal low-pass, then unit bone directions for a bone output; ``(N, C, T, V)``."""

    def __init__(self, cfg: GeneratorConfig):
        super().__init__()
        self.bones = cfg.output == "bones"
        self.register_buffer("taps", torch.tensor(cfg.smooth_taps, dtype=torch.float32),
                             persistent=False)  # fmt: skip
        template = cfg.bone_template if self.bones else None
        t = None if template is None else torch.tensor(template, dtype=torch.float32).T[:, None]
        self.register_buffer("template", t, persistent=False)  # (C, 1, V) or None

    @property
    def active(self) -> bool:
        return self.bones or self.taps.numel() > 0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        k = self.taps.numel()
        if k > 1:
            t, h = x.shape[2], k // 2
            idx = torch.arange(-h, t + h, device=x.device).clamp_(0, t - 1)
            xp = x.index_select(2, idx)
            taps = self.taps.to(x.dtype)
            out = taps[0] * xp[:, :, :t]
            for j in range(1, k):
                out = out + taps[j] * xp[:, :, j : j + t]
            x = out
        if self.bones:
            d = x[..., ROOT + 1 :]
            if self.template is not None:
                d = d + self.template[..., ROOT + 1 :].to(x.dtype)
            d = d / torch.sqrt((d * d).sum(dim=1, keepdim=True) + HEAD_EPS)
            x = torch.cat([x[..., : ROOT + 1], d], dim=3)
        return x


class SynthesisNetwork(nn.Module):
    """The seven blocks and the output head: ``w (N, D) -> (N, C, T, V)``."""

    def __init__(self, blocks: nn.ModuleList, edge_importance: nn.ParameterList,
                 head: OutputHead | None = None):  # fmt: skip
        super().__init__()
        self.blocks = blocks
        self.edge_importance = edge_importance
        self.head = head

    def noise_shapes(self) -> list[tuple[int, int]]:
        return [(b.spec.t_out, b.spec.num_joints) for b in self.blocks]

    def forward(self, w: torch.Tensor, noise=None, generator=None, return_blocks=False):
        n = w.shape[0]
        x = w.view(n, -1, 1, 1)
        outs = []
        for i, (block, imp) in enumerate(zip(self.blocks, self.edge_importance)):
            t, v = block.spec.t_out, block.spec.num_joints
            if noise is None:
                nz = torch.randn(n, 1, t, v, generator=generator, device=w.device, dtype=w.dtype)
            else:
                nz = _as_tensor(noise[i], w.dtype, w.device)
                if tuple(nz.shape) != (n, 1, t, v):
                    raise ValueError(
                        f"noise[{i}]: expected shape {(n, 1, t, v)}, got {tuple(nz.shape)}"
                    )
            x = block(x, imp, nz)
            outs.append(x)
        if self.head is not None and self.head.active:
            x = self.head(x)
        return (x, outs) if return_blocks else x


class Generator(nn.Module):
    """Kinetic-GAN generator: ``z (N, latent), labels (N,) -> (N, C, T, V)`` in [-1, 1].

    :param cfg: the architecture (classes, latent, T, mapping depth, C, skeleton, widths).
    :param mapping_init: ``"authors"`` (weights N(0, 1), as published) or ``"torch"`` defaults.
    """

    def __init__(self, cfg: GeneratorConfig, mapping_init: str = "authors"):
        super().__init__()
        self.cfg = cfg
        graph = Graph(cfg.skeleton)
        specs = generator_blocks(cfg)
        self.mlp = MappingMLP(cfg.mapping_dim, cfg.mlp_dim, mapping_init)
        self.st_gcn_networks = nn.ModuleList(
            GeneratorBlock(s, graph.levels[s.level].A, graph.levels[s.level].upsample)
            for s in specs
        )
        self.edge_importance = nn.ParameterList(
            nn.Parameter(torch.ones(K, s.num_joints, s.num_joints)) for s in specs
        )
        self.label_emb = nn.Embedding(cfg.n_classes, cfg.n_classes)
        self.register_buffer("w_mean", None, persistent=False)
        # Views over the registered modules; kept out of _modules so state_dict keys stay the authors'.
        object.__setattr__(self, "mapping", MappingNetwork(self.label_emb, self.mlp))
        # the head has no parameters and non-persistent buffers: it adds no state_dict keys
        self.head = OutputHead(cfg)
        object.__setattr__(
            self,
            "synthesis",
            SynthesisNetwork(self.st_gcn_networks, self.edge_importance, self.head),
        )

    def truncate(self, w: torch.Tensor, psi: float, w_mean=None, labels=None) -> torch.Tensor:
        """``c + psi * (w - c)`` on ``w (N, D)``; ``c`` is ``w_mean (1, D)`` or, for per-class
        centres ``(K, D)``, the row of each sample's label."""
        if psi == 1.0:
            return w
        wm = w_mean if w_mean is not None else self.w_mean
        if wm is None:
            raise ValueError("truncation (psi != 1) needs w_mean: call compute_w_mean() first")
        wm = _as_tensor(wm, w.dtype, w.device).reshape(-1, w.shape[1])
        if wm.shape[0] > 1:
            if labels is None or wm.shape[0] != self.cfg.n_classes:
                raise ValueError(
                    f"w_mean: per-class centres need labels and {self.cfg.n_classes} rows, "
                    f"got {wm.shape[0]}"
                )
            wm = wm[_as_tensor(labels, torch.long, w.device)]
        return wm + psi * (w - wm)

    def forward(self, z, labels, noise=None, psi: float = 1.0, w_mean=None, generator=None,
                return_blocks: bool = False):  # fmt: skip
        """Generate motions.

        :param z: ``(N, latent_dim)`` latent codes.
        :param labels: ``(N,)`` int64 class indices.
        :param noise: ``None`` (drawn with ``torch.randn(generator=...)``) or a list of 7 arrays
            ``(N, 1, T_l, V_l)``, one per block.
        :param psi: truncation on W; ``w_mean`` defaults to the cached ``self.w_mean``.
        :returns: ``(N, C, T, V)`` (and the list of block outputs if ``return_blocks``).
        """
        p = next(self.parameters())
        z = _as_tensor(z, p.dtype, p.device)
        labels = _as_tensor(labels, torch.long, p.device)
        w = self.truncate(self.mapping(z, labels), psi, w_mean, labels)
        return self.synthesis(w, noise, generator, return_blocks)

    @torch.no_grad()
    def compute_w_mean(self, n: int = 1000, seed: int | None = 0, z=None) -> torch.Tensor:
        """Mean of the mapping MLP over ``n`` standard-normal D-vectors (the authors' draw for
        ``seed``, see ``sampling.w_mean_inputs``), stored in ``self.w_mean`` ``(1, D)``."""
        p = next(self.parameters())
        if z is None:
            z = w_mean_inputs(n, self.cfg.mapping_dim, seed)
        w = self.mlp(_as_tensor(z, p.dtype, p.device))
        self.w_mean = w.mean(0, keepdim=True)
        return self.w_mean

    @torch.no_grad()
    def compute_class_w_mean(self, n: int = 1000, seed: int = 0) -> torch.Tensor:
        """Per-class truncation centres ``(K, D)`` (``sampling.class_w_mean``), stored in
        ``self.w_mean``."""
        p = next(self.parameters())

        def mapping(z, labels):
            return self.mapping(
                _as_tensor(z, p.dtype, p.device), _as_tensor(labels, torch.long, p.device)
            )

        c = self.cfg
        wm = class_w_mean(mapping, c.n_classes, c.latent_dim, n, seed)
        self.w_mean = torch.from_numpy(wm).to(p.device)
        return self.w_mean

    def params_numpy(self) -> dict[str, np.ndarray]:
        """The state_dict as numpy arrays (authors' keys), e.g. for ``save_checkpoint``."""
        return {k: v.detach().cpu().numpy().copy() for k, v in self.state_dict().items()}

    @classmethod
    def from_params(cls, cfg: GeneratorConfig, params: dict, w_mean=None) -> Generator:
        """Build a generator from authors'-key parameters (numpy or torch), strict key match."""
        g = cls(cfg)
        g.load_state_dict({k: _as_tensor(v) for k, v in params.items()}, strict=True)
        if w_mean is not None:
            g.w_mean = _as_tensor(as_w_mean(w_mean, cfg.n_classes, cfg.mapping_dim))
        return g.eval()


class DiscriminatorBlock(nn.Module):
    """One discriminator block: ``(N, C_in, T, V_l) -> (N, C_out, t_out, V_{l+1} or V_l)``."""

    def __init__(self, spec, A: np.ndarray, keep: np.ndarray | None):
        super().__init__()
        self.spec = spec
        self.gcn = GraphConv(spec.c_in, spec.c_out)
        self.tcn = nn.Conv2d(spec.c_out, spec.c_out, (T_KERNEL, 1), 1, ((T_KERNEL - 1) // 2, 0))
        if spec.residual == "conv":
            self.residual = nn.Conv2d(spec.c_in, spec.c_out, kernel_size=1)
        self.register_buffer("A", torch.from_numpy(A.copy()), persistent=False)
        if spec.downsample:
            self.register_buffer("keep", torch.from_numpy(keep.copy()), persistent=False)

    def forward(self, x: torch.Tensor, importance: torch.Tensor) -> torch.Tensor:
        s = self.spec
        y = self.tcn(self.gcn(x, self.A * importance))
        if s.residual == "conv":
            y = y + self.residual(x)
        elif s.residual == "identity":
            y = y + x
        if s.downsample:
            y = y.index_select(3, self.keep)
        return F.leaky_relu(temporal_resize(y, s.t_out), LRELU)


class Discriminator(nn.Module):
    """Kinetic-GAN critic: ``x (N, C, T, V), labels (N,) -> (N, 1)``.

    The label embedding is tiled over T x V and concatenated before the channels; six graph
    blocks down-sample joints and frames; global average pooling; a linear head. No BatchNorm,
    so it is safe for the WGAN-GP gradient penalty (double backward).
    """

    def __init__(
        self,
        cfg: GeneratorConfig,
        widths: tuple[int, ...] | None = None,
        in_channels: int | None = None,
    ):
        """``in_channels``: input channels per joint if not ``cfg.channels`` (extra features)."""
        super().__init__()
        if widths is not None:
            cfg = GeneratorConfig.from_dict({**cfg.to_dict(), "d_widths": list(widths)})
        self.cfg = cfg
        graph = Graph(cfg.skeleton)
        specs = discriminator_blocks(cfg, in_channels)
        keeps = [lv.keep for lv in graph.levels[1:]] + [None]
        self.st_gcn_networks = nn.ModuleList(
            DiscriminatorBlock(s, graph.levels[s.level].A, keeps[s.level]) for s in specs
        )
        self.edge_importance = nn.ParameterList(
            nn.Parameter(torch.ones(K, s.num_joints, s.num_joints)) for s in specs
        )
        self.label_emb = nn.Embedding(cfg.n_classes, cfg.n_classes)
        self.fcn = nn.Linear(specs[-1].c_out, 1)

    def forward(self, x: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        n, _, t, v = x.shape
        c = self.label_emb(labels).view(n, -1, 1, 1).expand(n, self.cfg.n_classes, t, v)
        h = torch.cat((c, x), dim=1)
        for block, imp in zip(self.st_gcn_networks, self.edge_importance):
            h = block(h, imp)
        return self.fcn(h.mean(dim=(2, 3)))
