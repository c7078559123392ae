"""The torch side of inference: ``.pth`` loading with ``weights_only`` and a fast eval backend.

``TorchGenerator`` runs the same rearranged eval-mode computation as ``numpy_backend`` (folded
BatchNorm, linear steps at input resolution, joints-first layout) with torch kernels; the
trainable reference network is ``networks_torch.Generator``.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch

from .config import GeneratorConfig
from .numpy_backend import LRELU, NumpyGenerator
from .safetensors_io import CheckpointError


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
    if not isinstance(obj, dict):
        raise CheckpointError(
            f"{path}: expected a state_dict (a dict of tensors), found {type(obj).__name__}"
        )
    bad = [k for k, v in obj.items() if not isinstance(k, str) or not isinstance(v, torch.Tensor)]
    if bad:
        raise CheckpointError(
            f"{path}: expected a flat state_dict of tensors; entries {bad[:5]} are not tensors"
        )
    return {k: v.detach().cpu().numpy().copy() for k, v in obj.items()}


def export_generator(generator, path, w_mean=None, n_w_mean: int = 1000, seed: int = 0) -> Path:
    """Save a ``networks_torch.Generator`` in our format; ``w_mean`` is computed if not given."""
    from .checkpoint import save_checkpoint

    if w_mean is None:
        w_mean = (
            generator.w_mean
            if generator.w_mean is not None
            else generator.compute_w_mean(n_w_mean, seed)
        )
    w_mean = w_mean.detach().cpu().numpy() if isinstance(w_mean, torch.Tensor) else w_mean
    return save_checkpoint(path, generator.params_numpy(), generator.cfg, w_mean)


def _t(a: np.ndarray | None):
    return None if a is None else torch.from_numpy(np.ascontiguousarray(a))


def _temporal_taps(c, z0, z2, r: int) -> torch.Tensor:
    """Torch twin of ``numpy_backend._temporal_taps``: ``(W, N, T_in, Co) -> (W, N, r T_in, Co)``."""
    if r == 1:
        out = c
        out[:, :, 1:] += z0[:, :, :-1]
        out[:, :, :-1] += z2[:, :, 1:]
        return out
    v, n, t_in, co = c.shape
    first = c + z2
    first[:, :, 1:] += z0[:, :, :-1]
    last = c + z0
    last[:, :, :-1] += z2[:, :, 1:]
    out = torch.empty((v, n, t_in, r, co))
    out[:, :, :, 1:-1] = (c + z0 + z2).unsqueeze(3)
    out[:, :, :, 0] = first
    out[:, :, :, -1] = last
    return out.view(v, n, t_in * r, co)


class _TorchBlock:
    def __init__(self, nb):
        self.spec, self.folded, self.has_res, self.n_first = (
            nb.spec,
            nb.folded,
            nb.has_res,
            nb.n_first,
        )
        self.w_first, self.mix_t = _t(nb.w_first), _t(nb.mix_t)
        self.w_tcn, self.w_tcn_mid = _t(nb.w_tcn), _t(nb.w_tcn_mid)
        self.bias, self.noise_w = _t(nb.bias), _t(nb.noise_w)

    def __call__(self, x: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """``x (V_in, N, T_in, Ci) -> (V, N, T_out, Co)``; ``noise (N, 1, T_out, V)``."""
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
        else:
            z = (y.reshape(-1, co) @ self.w_tcn).view(-1, n, t_in, 3, co)
            z0, z2 = z[:, :, :, 0], z[:, :, :, 2]
            c = z[:, :, :, 1] + self.bias
            if res is not None:
                c += res
            out = _temporal_taps(c, z0, z2, r)
        out += self.noise_w * noise.permute(3, 0, 2, 1)
        if s.activation == "tanh":
            return out.tanh_()
        return torch.maximum(out, out * LRELU)


class TorchGenerator:
    """Eval-mode generator on torch (CPU), same interface as ``NumpyGenerator``; numpy in/out."""

    def __init__(self, config: GeneratorConfig, params: dict, w_mean: np.ndarray | None = None):
        ref = NumpyGenerator(config, params, w_mean)
        self.config, self.specs = config, ref.specs
        self.emb = _t(ref.emb)
        self.mlp = [(_t(w), _t(b)) for w, b in ref.mlp]
        self.blocks = [_TorchBlock(b) for b in ref.blocks]
        self.w_mean = ref.w_mean

    def noise_shapes(self) -> list[tuple[int, int]]:
        return [(s.t_out, s.num_joints) for s in self.specs]

    def _mlp(self, x: torch.Tensor) -> torch.Tensor:
        for w, b in self.mlp:
            x = torch.addmm(b, x, w)
            x = torch.maximum(x, x * LRELU)
        return x

    @torch.inference_mode()
    def compute_w_mean(self, n: int = 1000, seed: int | None = 0, z=None) -> np.ndarray:
        from .sampling import w_mean_inputs

        if z is None:
            z = w_mean_inputs(n, self.config.mapping_dim, seed)
        w = self._mlp(torch.from_numpy(np.asarray(z, np.float32)))
        self.w_mean = w.double().mean(0, keepdim=True).float().numpy()
        return self.w_mean

    @torch.inference_mode()
    def mapping(self, z, labels) -> np.ndarray:
        return self._mapping(z, labels).numpy()

    def _mapping(self, z, labels) -> torch.Tensor:
        z = torch.from_numpy(np.asarray(z, np.float32))
        lab = torch.from_numpy(np.asarray(labels, np.int64))
        return self._mlp(torch.cat((self.emb[lab], z), dim=1))

    @torch.inference_mode()
    def forward(self, z, labels, noise=None, psi: float = 1.0, w_mean=None, return_blocks=False):
        """Generate ``(N, C, T, V)`` float32 numpy (see ``networks_torch.Generator.forward``)."""
        w = self._mapping(z, labels)
        if psi != 1.0:
            wm = self.w_mean if w_mean is None else w_mean
            if wm is None:
                raise ValueError("truncation (psi != 1) needs w_mean: call compute_w_mean() first")
            wm = torch.from_numpy(np.asarray(wm, np.float32).reshape(1, -1))
            w = wm + psi * (w - wm)
        n = w.shape[0]
        if noise is None:
            noise = [torch.randn(n, 1, t, v) for t, v in self.noise_shapes()]
        if len(noise) != len(self.blocks):
            raise ValueError(f"noise: expected {len(self.blocks)} arrays, got {len(noise)}")
        x = w.reshape(1, n, 1, -1)
        outs = []
        for i, (block, nz) in enumerate(zip(self.blocks, noise)):
            nz = (
                torch.as_tensor(np.asarray(nz, np.float32))
                if not isinstance(nz, torch.Tensor)
                else nz
            )
            want = (n, 1, block.spec.t_out, block.spec.num_joints)
            if tuple(nz.shape) != want:
                raise ValueError(f"noise[{i}]: expected shape {want}, got {tuple(nz.shape)}")
            x = block(x, nz)
            if return_blocks:
                outs.append(x.permute(1, 3, 2, 0).contiguous().numpy())
        out = x.permute(1, 3, 2, 0).contiguous().numpy()
        return (out, outs) if return_blocks else out

    __call__ = forward
