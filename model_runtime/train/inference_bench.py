"""Throughput of the generator backends: ``python -m model_runtime.train.inference_bench``.

Prints samples/s of the numpy and the torch backend at batch 1, 32 and 256, and the cost of one
truncated call. For reference on the same machine and load it also times the trainable torch
module and ``authors-order``: the same network evaluated the way the authors' code does it (the
mapping MLP one sample at a time, then per block: add joints, nearest resize, residual, graph
conv, temporal conv). Timings are the best of ``--repeats`` runs after a warm-up, with the same
inputs and pre-drawn noise for every backend.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from ..checkpoint import load_checkpoint
from ..config import GeneratorConfig
from ..numpy_backend import NumpyGenerator
from ..sampling import draw_inputs

FIXTURE = (
    Path(__file__).resolve().parents[3] / "shared/fixtures/kinetic_gan_reference/ntu60_mlp4_t64.pth"
)


CLOCK = time.perf_counter


def _best(fn, repeats: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = CLOCK()
        fn()
        best = min(best, CLOCK() - t0)
    return best


def _random_params(cfg: GeneratorConfig) -> dict[str, np.ndarray]:
    from ..architecture import generator_param_shapes

    rng = np.random.default_rng(0)
    out = {}
    for k, shape in generator_param_shapes(cfg).items():
        if k.endswith("num_batches_tracked"):
            out[k] = np.array(0, np.int64)
        elif k.endswith("running_var"):
            out[k] = np.ones(shape, np.float32)
        else:
            out[k] = (rng.standard_normal(shape) * 0.05).astype(np.float32)
    return out


def _authors_order(module, z, labels, noise):
    """``(N, C, T, V)`` computed in the authors' order of operations (see the module docstring)."""
    import torch
    import torch.nn.functional as F

    x = torch.cat((module.label_emb(labels), z), -1)
    w = torch.stack([module.mlp(row) for row in x])  # one sample at a time, as the authors
    x = w.view(*w.shape, 1, 1)
    for block, imp, nz in zip(module.st_gcn_networks, module.edge_importance, noise):
        s = block.spec
        if s.upsample:
            x = x @ block.up
        x = F.interpolate(x, size=(s.t_out, x.shape[-1]))
        res = {"none": 0, "identity": x}.get(s.residual)
        res = block.residual(x) if res is None else res
        n, _, t, v = x.shape
        h = block.gcn.conv(x).view(n, 3, s.c_out, t, v)
        h = torch.einsum("nkctv,kvw->nctw", h, block.A * imp)
        y = block.tcn(h) + res + block.noise.weight * nz
        x = torch.tanh(y) if s.activation == "tanh" else F.leaky_relu(y, 0.2)
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m model_runtime.train.inference_bench", description=__doc__
    )
    ap.add_argument("--model", default=str(FIXTURE), help="checkpoint (.pth or .safetensors)")
    ap.add_argument("--batches", default="1,32,256")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--t-size", type=int, default=None)
    ap.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    ap.add_argument(
        "--cpu-time",
        action="store_true",
        help="time with this process's CPU time instead of the wall clock (steadier on a busy "
        "machine; equal to wall time only single-threaded: use with --threads 1 and "
        "OPENBLAS_NUM_THREADS=1)",
    )
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.cpu_time else time.perf_counter
    if Path(args.model).is_file():
        ck = load_checkpoint(args.model, t_size=args.t_size)
        cfg, params, label = ck.config, ck.params, Path(args.model).name
    else:
        cfg = GeneratorConfig(n_classes=60, t_size=args.t_size or 64)
        params, label = _random_params(cfg), "random NTU-60 weights"
    backends = {"numpy": NumpyGenerator(cfg, params)}
    module = None
    try:
        import torch

        from ..torch_backend import TorchGenerator
        from ..torch_backend.networks import Generator

        if args.threads:
            torch.set_num_threads(args.threads)
        backends["torch"] = TorchGenerator(cfg, params)
        module = Generator.from_params(cfg, params)
    except ImportError:
        torch = None
    for b in backends.values():
        b.compute_w_mean(1000, seed=0)
    print(
        f"model {label}: T={cfg.t_size}, V={cfg.num_joints}, C={cfg.channels}, classes={cfg.n_classes}"
    )
    print(
        f"cpus {os.cpu_count()}, torch threads {torch.get_num_threads() if torch else '-'}, "
        f"clock {'process CPU time' if args.cpu_time else 'wall'}"
    )
    rng = np.random.default_rng(0)
    shapes = backends["numpy"].noise_shapes()
    for n in [int(b) for b in args.batches.split(",")]:
        z, noise = draw_inputs(n, cfg.latent_dim, shapes, rng=rng)
        labels = rng.integers(0, cfg.n_classes, n)
        row = []
        for name, b in backends.items():
            dt = _best(lambda b=b, z=z, lab=labels, nz=noise: b.forward(z, lab, nz), args.repeats)
            row.append(f"{name} {n / dt:8.0f}/s ({dt * 1e3:7.2f} ms)")
        if module is not None:
            with torch.inference_mode():
                zt, lt = torch.from_numpy(z), torch.from_numpy(labels)
                nt = [torch.from_numpy(a) for a in noise]
                dt = _best(lambda zt=zt, lt=lt, nt=nt: module(zt, lt, noise=nt), args.repeats)
                row.append(f"torch-module {n / dt:8.0f}/s ({dt * 1e3:7.2f} ms)")
                ref = lambda zt=zt, lt=lt, nt=nt: _authors_order(module, zt, lt, nt)  # noqa: E731
                dt = _best(ref, args.repeats)
            row.append(f"authors-order {n / dt:8.0f}/s ({dt * 1e3:7.2f} ms)")
        print(f"batch {n:4d}: " + " | ".join(row))
    z, noise = draw_inputs(1, cfg.latent_dim, shapes, rng=rng)
    for name, b in backends.items():
        plain = _best(lambda b=b: b.forward(z, [0], noise), args.repeats)
        trunc = _best(lambda b=b: b.forward(z, [0], noise, psi=0.7), args.repeats)
        recompute = _best(lambda b=b: b.compute_w_mean(1000, seed=0), args.repeats)
        print(
            f"truncation ({name}, batch 1): {plain * 1e3:.3f} ms plain, {trunc * 1e3:.3f} ms with psi=0.7 "
            f"and the cached w_mean; recomputing w_mean per call (as the authors do) would add "
            f"{recompute * 1e3:.1f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
