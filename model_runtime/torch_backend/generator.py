"""The torch side of inference: a fast eval backend (``.pth`` loading is in ``torch_backend.pth``).

``TorchGenerator`` runs the same rearranged eval-mode computation as ``numpy_backend`` (folded
BatchNorm, linear steps at input resolution, joints-first layout) with torch kernels; the
trainable reference network is ``torch_backend.networks.Generator``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..checkpoint import save_checkpoint
from ..config import GeneratorConfig
from ..numpy_backend import LRELU, NumpyGenerator
from ..sampling import as_w_mean, class_w_mean, truncation_centre
from .networks import OutputHead


def export_generator(
    generator, path, w_mean=None, n_w_mean: int = 1000, seed: int = 0, metadata=None
) -> Path:
    """Save a ``torch_backend.networks.Generator`` in our format; when ``w_mean`` is not given, the
    generator's own is used, else per-class centres are computed (``n_w_mean`` draws)."""
    if w_mean is None:
        w_mean = (
            generator.w_mean
            if generator.w_mean is not None
            else generator.compute_class_w_mean(n_w_mean, seed)
        )
    w_mean = w_mean.detach().cpu().numpy() if isinstance(w_mean, torch.Tensor) else w_mean
    return save_checkpoint(path, generator.params_numpy(), generator.cfg, w_mean, metadata)


def _t(a: np.ndarray | None, device: torch.device | str = "cpu"):
    return None if a is None else torch.from_numpy(np.ascontiguousarray(a)).to(device)


def _temporal_taps(c, z0, z2, r: int, axis: int) -> torch.Tensor:
    """Torch twin of ``numpy_backend._temporal_taps`` (time on ``axis``)."""
    head = (slice(None),) * axis
    lo, hi = head + (slice(1, None),), head + (slice(None, -1),)
    if r == 1:
        out = c
        out[lo] += z0[hi]
        out[hi] += z2[lo]
        return out
    first = c + z2
    first[lo] += z0[hi]
    last = c + z0
    last[hi] += z2[lo]
    shape = c.shape[: axis + 1] + (r,) + c.shape[axis + 1 :]
    out = torch.empty(shape, dtype=c.dtype, device=c.device)
    if r > 2:
        out[head + (slice(None), slice(1, -1))] = (c + z0 + z2).unsqueeze(axis + 1)
    out[head + (slice(None), 0)] = first
    out[head + (slice(None), -1)] = last
    return out.view(c.shape[:axis] + (c.shape[axis] * r,) + c.shape[axis + 1 :])


class _TorchBlock:
    """Torch twin of ``numpy_backend._Block`` (same precomputed arrays)."""

    def __init__(self, nb, device: torch.device | str = "cpu"):
        self.spec, self.folded, self.has_res = nb.spec, nb.folded, nb.has_res
        self.n_first, self.time_last = nb.n_first, nb.time_last
        self.w_first, self.mix_t = _t(nb.w_first, device), _t(nb.mix_t, device)
        self.w_tcn, self.w_tcn_mid = _t(nb.w_tcn, device), _t(nb.w_tcn_mid, device)
        self.bias, self.noise_w = _t(nb.bias, device), _t(nb.noise_w, device)

    def __call__(self, x: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """``x (V_in, N, T_in, Ci) -> (V, N, T_out, Co)`` (``(V, N, Co, T_out)`` if
        ``time_last``); ``noise (N, 1, T_out, V)``."""
        s = self.spec
        v_in, n, t_in, ci = x.shape
        co = s.c_out
        h = x.reshape(-1, ci) @ self.w_first
        if self.folded:
            h = h.view(n * t_in, self.n_first, co)
            y = h[:, 0].reshape(1, n, t_in, co)
            res = h[:, 1].reshape(1, n, t_in, co) if self.has_res else None
        else:
            h = h.view(v_in, n * t_in, self.n_first, co).permute(2, 0, 1, 3)
            h = h.reshape(self.n_first * v_in, n * t_in * co)
            m = (self.mix_t @ h).view(-1, n, t_in, co)
            y, res = m[: s.num_joints], (m[s.num_joints :] if self.has_res else None)
        r = s.t_out // t_in
        if s.t_out == 1:  # one frame: only the centre tap sees data
            out = (y.reshape(-1, co) @ self.w_tcn_mid).view(-1, n, 1, co) + self.bias
            if res is not None:
                out += res
        elif self.time_last:
            z = (y.reshape(-1, co) @ self.w_tcn).view(-1, n, t_in, 3, co)
            z = z.permute(3, 0, 1, 4, 2).contiguous()  # (3, W, N, Co, T_in)
            c = z[1]
            c += self.bias[:, None]
            if res is not None:
                c += res.transpose(2, 3)
            out = _temporal_taps(c, z[0], z[2], r, axis=3)
            out += self.noise_w[:, None] * noise.permute(3, 0, 1, 2)
            return self._activate(out)
        else:
            z = (y.reshape(-1, co) @ self.w_tcn).view(-1, n, t_in, 3, co)
            c = z[:, :, :, 1] + self.bias
            if res is not None:
                c += res
            out = _temporal_taps(c, z[:, :, :, 0], z[:, :, :, 2], r, axis=2)
        out += self.noise_w * noise.permute(3, 0, 2, 1)
        return self._activate(out)

    def _activate(self, out: torch.Tensor) -> torch.Tensor:
        """``out`` is joint-first; joint 0 of a block with headroom ``h`` gets ``h tanh(y/h)``."""
        if self.spec.activation == "tanh":
            h = self.spec.root_headroom
            root = torch.tanh(out[0] / h) * h if h != 1 else None
            out.tanh_()
            if root is not None:
                out[0] = root
            return out
        return torch.maximum(out, out * LRELU)


def _to_nctv(x: torch.Tensor, time_last: bool) -> np.ndarray:
    return (
        (x.permute(1, 2, 3, 0) if time_last else x.permute(1, 3, 2, 0)).contiguous().cpu().numpy()
    )


def check_device(device: str) -> torch.device:
    """``torch.device(device)``, or ``ValueError`` naming what is missing for it."""
    try:
        dev = torch.device(device)
    except RuntimeError as exc:
        raise ValueError(f"device {device!r}: {exc}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device {device!r}: this torch has no usable CUDA GPU (torch.cuda.is_available() is "
            f"False, torch {torch.__version__}); use device='cpu'"
        )
    return dev


class TorchGenerator:
    """Eval-mode generator on torch (CPU or a CUDA device), same interface as
    ``NumpyGenerator``; numpy in and out."""

    def __init__(
        self,
        config: GeneratorConfig,
        params: dict,
        w_mean: np.ndarray | None = None,
        device: str = "cpu",
    ):
        ref = NumpyGenerator(config, params, w_mean)
        self.device = check_device(device)
        self.config, self.specs = config, ref.specs
        self.emb = _t(ref.emb, self.device)
        self.mlp = [(_t(w, self.device), _t(b, self.device)) for w, b in ref.mlp]
        self.blocks = [_TorchBlock(b, self.device) for b in ref.blocks]
        self.w_mean = ref.w_mean
        self.head = OutputHead(config).to(self.device)
        self.chunk = 32  # samples per pass through the blocks

    def noise_shapes(self) -> list[tuple[int, int]]:
        return [(s.t_out, s.num_joints) for s in self.specs]

    def _mlp(self, x: torch.Tensor) -> torch.Tensor:
        for w, b in self.mlp:
            x = torch.addmm(b, x, w)
            x = torch.maximum(x, x * LRELU)
        return x

    @torch.inference_mode()
    def compute_w_mean(self, n: int = 1000, seed: int | None = 0, z=None) -> np.ndarray:
        from ..sampling import w_mean_inputs

        if z is None:
            z = w_mean_inputs(n, self.config.mapping_dim, seed)
        w = self._mlp(torch.from_numpy(np.asarray(z, np.float32)).to(self.device))
        self.w_mean = w.double().mean(0, keepdim=True).float().cpu().numpy()
        return self.w_mean

    @torch.inference_mode()
    def compute_class_w_mean(self, n: int = 1000, seed: int = 0) -> np.ndarray:
        """Per-class truncation centres ``(K, D)`` (``sampling.class_w_mean``)."""
        c = self.config
        self.w_mean = class_w_mean(self._mapping, c.n_classes, c.latent_dim, n, seed)
        return self.w_mean

    @torch.inference_mode()
    def mapping(self, z, labels) -> np.ndarray:
        return self._mapping(z, labels).cpu().numpy()

    def _mapping(self, z, labels) -> torch.Tensor:
        z = torch.from_numpy(np.asarray(z, np.float32)).to(self.device)
        lab = torch.from_numpy(np.asarray(labels, np.int64)).to(self.device)
        return self._mlp(torch.cat((self.emb[lab], z), dim=1))

    @torch.inference_mode()
    def forward(self, z, labels, noise=None, psi: float = 1.0, w_mean=None, return_blocks=False):
        """Generate ``(N, C, T, V)`` float32 numpy (see ``torch_backend.networks.Generator.forward``)."""
        w = self._mapping(z, labels)
        if psi != 1.0:
            c = self.config
            wm = self.w_mean if w_mean is None else as_w_mean(w_mean, c.n_classes, c.mapping_dim)
            if wm is None:
                raise ValueError("truncation (psi != 1) needs w_mean: call compute_w_mean() first")
            wm = truncation_centre(wm, labels, self.config.n_classes)
            wm = torch.from_numpy(np.ascontiguousarray(wm)).to(self.device)
            w = wm + psi * (w - wm)
        n = w.shape[0]
        if noise is None:
            noise = [torch.randn(n, 1, t, v, device=self.device) for t, v in self.noise_shapes()]
        if len(noise) != len(self.blocks):
            raise ValueError(f"noise: expected {len(self.blocks)} arrays, got {len(noise)}")
        noise = [(nz if isinstance(nz, torch.Tensor) else torch.as_tensor(np.asarray(nz, np.float32)))
                 .to(self.device) for nz in noise]  # fmt: skip
        for i, (block, nz) in enumerate(zip(self.blocks, noise)):
            want = (n, 1, block.spec.t_out, block.spec.num_joints)
            if tuple(nz.shape) != want:
                raise ValueError(f"noise[{i}]: expected shape {want}, got {tuple(nz.shape)}")
        if return_blocks or n <= self.chunk:
            return self._synthesis(w, noise, return_blocks)
        parts = [
            self._synthesis(w[i : i + self.chunk], [nz[i : i + self.chunk] for nz in noise])
            for i in range(0, n, self.chunk)
        ]
        return np.concatenate(parts, axis=0)

    def _synthesis(self, w: torch.Tensor, noise: list, return_blocks: bool = False):
        x = w.reshape(1, w.shape[0], 1, -1)  # (V, N, T, C)
        outs = []
        last = len(self.blocks) - 1
        for i, (block, nz) in enumerate(zip(self.blocks, noise)):
            x = block(x, nz)
            if block.time_last and i < last:
                x = x.transpose(2, 3).contiguous()
            if return_blocks:
                outs.append(_to_nctv(x, block.time_last and i == last))
        if self.head.active:
            t = x.permute(1, 2, 3, 0) if self.blocks[-1].time_last else x.permute(1, 3, 2, 0)
            out = self.head(t.contiguous()).cpu().numpy()
        else:
            out = _to_nctv(x, self.blocks[-1].time_last)
        return (out, outs) if return_blocks else out

    __call__ = forward
