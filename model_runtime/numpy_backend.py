"""Pure-numpy float32 forward pass of the Kinetic-GAN generator (batched, no per-sample loops).

This is what runs inside a stock Blender without torch. It computes the same function as
``torch_backend.networks.Generator`` in eval mode, rearranged for speed:

- BatchNorm (eval, eps 1e-5) is folded into the preceding convolutions;
- every per-frame, per-joint linear step (graph 1x1 conv, residual 1x1 conv, the three temporal
  taps) runs at the block's *input* resolution, before the nearest temporal repeat and the joint
  up-sampling, which commute with them; the residual bias is added after up-sampling, as in the
  original, so the halving at the coarsest level does not touch it;
- for the one-joint levels the adjacency is folded into the graph-conv weight;
- activations are kept joints-first ``(V, N, T, C)`` so that each step is one large matrix product.

Only float32 reordering separates it from the torch reference (<= 1e-5 in the tests).
"""

from __future__ import annotations

import numpy as np

from .architecture import K, generator_blocks
from .config import GeneratorConfig
from .graph import Graph
from .motion_head import apply_head
from .sampling import as_w_mean, class_w_mean, draw_inputs, truncation_centre, w_mean_inputs

BN_EPS = 1e-5
LRELU = 0.2
F32 = np.float32


def _bn_fold(params: dict, prefix: str):
    """Scale and shift ``(C,)`` of an eval-mode BatchNorm, in float64."""
    g = params[f"{prefix}.weight"].astype(np.float64)
    b = params[f"{prefix}.bias"].astype(np.float64)
    m = params[f"{prefix}.running_mean"].astype(np.float64)
    v = params[f"{prefix}.running_var"].astype(np.float64)
    s = g / np.sqrt(v + BN_EPS)
    return s, b - m * s


def _temporal_taps(c: np.ndarray, z0: np.ndarray, z2: np.ndarray, r: int, axis: int) -> np.ndarray:
    """Kernel-3 temporal conv of an input repeated ``r`` times along T, evaluated at T_in.

    ``c``, ``z0``, ``z2``: centre tap (+ bias, residual), taps of the previous and the next frame,
    with time on ``axis`` (2 for ``(W, N, T_in, Co)``, 3 for ``(W, N, Co, T_in)``). Frame
    ``r s + q`` of the output sees ``z0[s-1]`` when ``q = 0`` and ``z2[s+1]`` when ``q = r - 1``,
    otherwise ``z0[s]`` / ``z2[s]``; zero padding at both ends.
    """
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
    out = np.empty(shape, np.float32)  # the r copies of each input frame on axis + 1
    if r > 2:
        out[head + (slice(None), slice(1, -1))] = np.expand_dims(c + z0 + z2, axis + 1)
    out[head + (slice(None), 0)] = first
    out[head + (slice(None), -1)] = last
    return out.reshape(c.shape[:axis] + (c.shape[axis] * r,) + c.shape[axis + 1 :])


class _Block:
    """Precomputed arrays of one block (see the module docstring)."""

    def __init__(self, spec, params: dict, graph: Graph):
        p = f"st_gcn_networks.{spec.index}"
        self.spec = spec
        ci, co = spec.c_in, spec.c_out
        level = graph.levels[spec.level]
        A = level.A.astype(np.float64) * params[f"edge_importance.{spec.index}"]  # (K, V, W)
        if spec.upsample:
            up = graph.levels[spec.level].upsample.astype(np.float64)  # (Vc, V)
            mix = np.einsum("cv,kvw->kcw", up, A)  # (K, Vc, W)
        else:
            up = np.eye(level.num_nodes)
            mix = A
        self.v_in = mix.shape[1]
        wg = params[f"{p}.gcn.conv.weight"][:, :, 0, 0].astype(np.float64)  # (K*Co, Ci)
        wg = wg.reshape(K, co, ci).transpose(0, 2, 1)  # (K, Ci, Co)
        wt = params[f"{p}.tcn.0.weight"][:, :, :, 0].astype(np.float64)  # (Co, Co, 3)
        bt = params[f"{p}.tcn.0.bias"].astype(np.float64)
        if spec.tcn_bn:
            s, sh = _bn_fold(params, f"{p}.tcn.1")
            wt, bt = wt * s[:, None, None], bt * s + sh
        # residual weight (Ci, Co) and bias, or identity, or nothing
        if spec.residual == "conv":
            wr = params[f"{p}.residual.0.weight"][:, :, 0, 0].astype(np.float64)  # (Co, Ci)
            br = params[f"{p}.residual.0.bias"].astype(np.float64)
            s, sh = _bn_fold(params, f"{p}.residual.1")
            wr, br = (wr * s[:, None]).T, br * s + sh
        elif spec.residual == "identity":
            wr, br = np.eye(ci), np.zeros(co)
        else:
            wr, br = None, np.zeros(co)
        self.has_res = wr is not None
        self.folded = self.v_in == 1 and mix.shape[2] == 1  # scalar adjacency: fold into weight
        if self.folded:
            w_first = np.einsum("k,kio->io", mix[:, 0, 0], wg)
            blocks = [w_first] + ([wr] if self.has_res else [])
            self.mix_t = None
        else:
            blocks = list(wg) + ([wr] if self.has_res else [])
            n_in = (K + self.has_res) * self.v_in
            w_out = mix.shape[2]
            mix_t = np.zeros((w_out * (1 + self.has_res), n_in))
            mix_t[:w_out, : K * self.v_in] = mix.reshape(K * self.v_in, w_out).T
            if self.has_res:
                mix_t[w_out:, K * self.v_in :] = up.T
            self.mix_t = mix_t.astype(F32)  # (W [+ W], (K [+ 1]) * Vc)
        self.w_first = np.concatenate(blocks, axis=1).astype(F32)  # (Ci, n_blocks * Co)
        self.n_first = len(blocks)
        # temporal taps stacked: (Co, 3 * Co), tap j = frame t - 1 + j
        self.w_tcn = np.concatenate([wt[:, :, j].T for j in range(3)], axis=1).astype(F32)
        self.w_tcn_mid = np.ascontiguousarray(wt[:, :, 1].T, dtype=F32)
        self.bias = (bt + br).astype(F32)
        self.noise_w = params[f"{p}.noise.weight"].reshape(-1).astype(F32)
        self.time_last = spec.activation == "tanh" and spec.t_out > 1  # the last block

    def __call__(self, x: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """``x (V_in, N, T_in, Ci) -> (V, N, T_out, Co)`` (``(V, N, Co, T_out)`` if ``time_last``);
        ``noise (N, 1, T_out, V)``."""
        s = self.spec
        v_in, n, t_in, ci = x.shape
        co = s.c_out
        h = x.reshape(-1, ci) @ self.w_first  # (V_in*N*T_in, n_first*Co)
        if self.folded:
            h = h.reshape(n * t_in, self.n_first, co)
            y = np.ascontiguousarray(h[:, 0]).reshape(1, n, t_in, co)
            res = h[:, 1].reshape(1, n, t_in, co) if self.has_res else None
        else:
            h = h.reshape(v_in, n * t_in, self.n_first, co).transpose(2, 0, 1, 3)
            h = np.ascontiguousarray(h).reshape(self.n_first * v_in, n * t_in * co)
            m = (self.mix_t @ h).reshape(-1, n, t_in, co)  # ((1 + res) * W, N, T_in, Co)
            w_out = s.num_joints
            y, res = m[:w_out], (m[w_out:] if self.has_res else None)
        r = s.t_out // t_in
        if s.t_out == 1:  # one frame: only the centre tap sees data
            out = (y.reshape(-1, co) @ self.w_tcn_mid).reshape(-1, n, 1, co)
            out += self.bias
            if res is not None:
                out += res
        elif self.time_last:  # small Co: put time innermost so the frame shuffles run long
            z = (y.reshape(-1, co) @ self.w_tcn).reshape(-1, n, t_in, 3, co)
            z = np.ascontiguousarray(z.transpose(3, 0, 1, 4, 2))  # (3, W, N, Co, T_in)
            c = z[1]
            c += self.bias[:, None]
            if res is not None:
                c += res.transpose(0, 1, 3, 2)
            out = _temporal_taps(c, z[0], z[2], r, axis=3)  # (W, N, Co, T)
            out += self.noise_w[:, None] * noise.transpose(3, 0, 1, 2)  # (V, N, 1, T)
            return self._activate(out)
        else:
            z = (y.reshape(-1, co) @ self.w_tcn).reshape(-1, n, t_in, 3, co)
            c = z[:, :, :, 1] + self.bias
            if res is not None:
                c += res
            out = _temporal_taps(c, z[:, :, :, 0], z[:, :, :, 2], r, axis=2)
        out += self.noise_w * noise.transpose(3, 0, 2, 1)  # (V, N, T, 1)
        return self._activate(out)

    def _activate(self, out: np.ndarray) -> np.ndarray:
        """``out`` is joint-first; joint 0 of a block with headroom ``h`` gets ``h tanh(y/h)``."""
        if self.spec.activation == "tanh":
            h = np.float32(self.spec.root_headroom)
            root = h * np.tanh(out[0] / h) if h != 1 else None
            np.tanh(out, out=out)
            if root is not None:
                out[0] = root
            return out
        return np.maximum(out, LRELU * out, out=out)


def _to_nctv(x: np.ndarray, time_last: bool) -> np.ndarray:
    """``(V, N, T, C)`` or ``(V, N, C, T)`` -> ``(N, C, T, V)``."""
    return np.ascontiguousarray(x.transpose(1, 2, 3, 0) if time_last else x.transpose(1, 3, 2, 0))


class NumpyGenerator:
    """Eval-mode generator on numpy: ``forward(z (N, latent), labels (N,)) -> (N, C, T, V)``."""

    def __init__(self, config: GeneratorConfig, params: dict, w_mean: np.ndarray | None = None):
        self.config = config
        self.specs = generator_blocks(config)
        graph = Graph(config.skeleton)
        self.emb = np.asarray(params["label_emb.weight"], F32)
        self.mlp = [
            (
                np.ascontiguousarray(np.asarray(params[f"mlp.mlp.{2 * j}.weight"], F32).T),
                np.asarray(params[f"mlp.mlp.{2 * j}.bias"], F32),
            )
            for j in range(config.mlp_dim)
        ]
        self.blocks = [_Block(s, params, graph) for s in self.specs]
        self.w_mean = None if w_mean is None else self._w_mean(w_mean)
        self.chunk = 32  # samples per pass through the blocks

    def noise_shapes(self) -> list[tuple[int, int]]:
        return [(s.t_out, s.num_joints) for s in self.specs]

    def mlp_forward(self, x: np.ndarray) -> np.ndarray:
        """The mapping MLP alone on ``(N, D)`` rows."""
        x = np.asarray(x, F32)
        for w, b in self.mlp:
            x = x @ w
            x += b
            np.maximum(x, LRELU * x, out=x)
        return x

    def mapping(self, z: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """``z (N, latent), labels (N,) -> w (N, D)``, label embedding first."""
        z = np.asarray(z, F32)
        return self.mlp_forward(np.concatenate([self.emb[np.asarray(labels)], z], axis=1))

    def compute_w_mean(self, n: int = 1000, seed: int | None = 0, z=None) -> np.ndarray:
        """Mean of the MLP over the authors' ``n`` Gaussian D-vectors; stored in ``w_mean``."""
        if z is None:
            z = w_mean_inputs(n, self.config.mapping_dim, seed)
        self.w_mean = self.mlp_forward(z).mean(axis=0, keepdims=True, dtype=np.float64).astype(F32)
        return self.w_mean

    def compute_class_w_mean(self, n: int = 1000, seed: int = 0) -> np.ndarray:
        """Per-class truncation centres ``(K, D)`` (``sampling.class_w_mean``); stored in
        ``w_mean``."""
        c = self.config
        self.w_mean = class_w_mean(self.mapping, c.n_classes, c.latent_dim, n, seed)
        return self.w_mean

    def _w_mean(self, value) -> np.ndarray:
        return as_w_mean(value, self.config.n_classes, self.config.mapping_dim)

    def truncate(self, w: np.ndarray, psi: float, w_mean=None, labels=None) -> np.ndarray:
        """``c + psi * (w - c)`` with ``c`` the one centre ``(1, D)`` or, for per-class
        centres ``(K, D)``, the row of each sample's label."""
        if psi == 1.0:
            return w
        wm = self.w_mean if w_mean is None else self._w_mean(w_mean)
        if wm is None:
            raise ValueError("truncation (psi != 1) needs w_mean: call compute_w_mean() first")
        wm = truncation_centre(wm, labels, self.config.n_classes)
        return (wm + F32(psi) * (w - wm)).astype(F32)

    def synthesis(self, w: np.ndarray, noise=None, return_blocks: bool = False):
        """``w (N, D) -> (N, C, T, V)``, the output head included (block outputs are before
        it); ``noise`` = 7 arrays ``(N, 1, T_l, V_l)`` or None."""
        w = np.asarray(w, F32)
        n = w.shape[0]
        if noise is None:
            _, noise = draw_inputs(n, 0, self.noise_shapes(), draw_z=False)
        if len(noise) != len(self.blocks):
            raise ValueError(f"noise: expected {len(self.blocks)} arrays, got {len(noise)}")
        x = w.reshape(1, n, 1, -1)  # (V, N, T, C)
        outs = []
        for i, (block, nz) in enumerate(zip(self.blocks, noise)):
            nz = np.asarray(nz, F32)
            want = (n, 1, block.spec.t_out, block.spec.num_joints)
            if nz.shape != want:
                raise ValueError(f"noise[{i}]: expected shape {want}, got {nz.shape}")
            x = block(x, nz)
            if block.time_last and i + 1 < len(self.blocks):
                x = np.ascontiguousarray(x.transpose(0, 1, 3, 2))
            if return_blocks:
                outs.append(_to_nctv(x, block.time_last and i + 1 == len(self.blocks)))
        out = apply_head(_to_nctv(x, self.blocks[-1].time_last), self.config)
        return (out, outs) if return_blocks else out

    def forward(self, z, labels, noise=None, psi: float = 1.0, w_mean=None, return_blocks=False):
        """Generate ``(N, C, T, V)`` float32 (see ``torch_backend.networks.Generator.forward``).

        Large batches run through the blocks in chunks of ``chunk`` samples (samples are
        independent; smaller working sets stay in cache).
        """
        w = self.truncate(self.mapping(z, labels), psi, w_mean, labels)
        n = w.shape[0]
        if return_blocks or n <= self.chunk:
            return self.synthesis(w, noise, return_blocks)
        if noise is None:
            _, noise = draw_inputs(n, 0, self.noise_shapes(), draw_z=False)
        if len(noise) != len(self.blocks):
            raise ValueError(f"noise: expected {len(self.blocks)} arrays, got {len(noise)}")
        parts = [
            self.synthesis(w[i : i + self.chunk], [nz[i : i + self.chunk] for nz in noise])
            for i in range(0, n, self.chunk)
        ]
        return np.concatenate(parts, axis=0)

    __call__ = forward
