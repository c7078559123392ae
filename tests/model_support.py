"""A tiny random-weight generator file for tests that need a model but not a trained one.

Its motions are meaningless but deterministic; the output spans the ``norm_min..norm_max`` box
(metres). Written with model_runtime's own ``save_checkpoint``.
"""

from pathlib import Path

import numpy as np

from kinetic_gan_addon.deps import submodule


def random_generator(
    path: Path,
    class_names,
    widths,
    norm_min,
    norm_max,
    unit_norms: bool = False,
    **config,
) -> Path:
    """3 classes-or-so, latent 16, T = 32, mapping depth 2. ``unit_norms``: BatchNorm scales and
    variances and the edge importances are 1 (else random like every other weight)."""
    checkpoint = submodule("model_runtime.checkpoint")
    config_mod = submodule("model_runtime.config")
    arch = submodule("model_runtime.architecture")
    cfg = config_mod.GeneratorConfig(
        n_classes=len(class_names),
        latent_dim=16,
        t_size=32,
        mlp_dim=2,
        widths=tuple(widths),
        class_names=list(class_names),
        norm_min=list(norm_min),
        norm_max=list(norm_max),
        **config,
    )
    rng = np.random.default_rng(0)
    params = {}
    for key, shape in arch.generator_param_shapes(cfg).items():
        unit = key.endswith("running_var") or key.endswith(".weight") and len(shape) == 1
        if key.endswith("num_batches_tracked"):
            params[key] = np.zeros(shape, np.int64)
        elif unit_norms and (unit or key.startswith("edge_importance")):
            params[key] = np.ones(shape, np.float32)
        elif key.endswith("running_var"):
            params[key] = rng.uniform(0.5, 1.5, shape).astype(np.float32)
        else:
            params[key] = (rng.standard_normal(shape) * 0.3).astype(np.float32)
    return Path(checkpoint.save_checkpoint(path, params, cfg))


def random_params(cfg, seed: int) -> dict[str, np.ndarray]:
    """Random weights that keep activations O(1) and exercise BN, noise and edge importance."""
    arch = submodule("model_runtime.architecture")
    rng = np.random.default_rng(seed)
    out = {}
    for k, shape in arch.generator_param_shapes(cfg).items():
        if k.endswith("num_batches_tracked"):
            out[k] = np.array(7, np.int64)
        elif k.endswith("running_var"):
            out[k] = rng.uniform(0.5, 1.5, shape).astype(np.float32)
        elif k.startswith("edge_importance"):
            out[k] = rng.uniform(0.5, 1.5, shape).astype(np.float32)
        elif k.endswith("weight") and len(shape) >= 2 and not k.startswith("label_emb"):
            fan_in = int(np.prod(shape[1:]))
            scale = 0.0 if "noise" in k else 1.5 / np.sqrt(fan_in)
            out[k] = (rng.standard_normal(shape) * scale).astype(np.float32)
        else:
            out[k] = (rng.standard_normal(shape) * 0.3).astype(np.float32)
        if "noise.weight" in k:
            out[k] = (rng.standard_normal(shape) * 0.5).astype(np.float32)
    return out


BINOMIAL_TAPS = (1 / 16, 4 / 16, 6 / 16, 4 / 16, 1 / 16)


def random_bones_generator(path: Path, class_names, seed: int = 0, **config) -> Path:
    """A random-weight bone-output model (root + bone directions, FK, smoothing, planted feet)
    with a human-sized canonical body; latent 16, T = 32, mapping depth 2."""
    checkpoint = submodule("model_runtime.checkpoint")
    config_mod = submodule("model_runtime.config")
    rng = np.random.default_rng(seed)
    base = dict(
        n_classes=len(class_names),
        latent_dim=16,
        t_size=32,
        mlp_dim=2,
        widths=(32, 16, 16, 8, 8),
        class_names=list(class_names),
        output="bones",
        smooth_taps=BINOMIAL_TAPS,
        bone_lengths=[0.0] + rng.uniform(0.05, 0.45, 24).tolist(),
        root_mean=[0.0, 0.3, 0.95],
        root_scale=[0.8, 1.2, 0.15],
        plant_feet=True,
    )
    cfg = config_mod.GeneratorConfig(**{**base, **config})
    return Path(checkpoint.save_checkpoint(path, random_params(cfg, seed), cfg))


def tiny_trainer_setup(tmp_path):
    """Random smooth joint windows of two classes and the options of a tiny, fast trainer."""
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(0, 0.02, (24, 3, 16, 25)), axis=2).astype(np.float32)
    data = {
        "x": np.clip(x, -1, 1), "y": np.arange(24) % 2, "class_names": ["a", "b"],
        "norm_min": -1.0, "norm_max": 1.0, "fps": 30.0, "name": "tiny",
    }  # fmt: skip
    kw = dict(out=str(tmp_path), steps=10, n_critic=2, threads=1, widths=(16, 8, 8, 8, 8),
              d_widths=(4, 4, 8, 8, 8, 8), latent_dim=16, ckpt_every=0, sample_every=0,
              log_every=1)  # fmt: skip
    return data, kw


def cmu_bone_windows(shared_dir: Path, clearance: bool = True) -> dict:
    """Bone-space windows of walks (class 0) and basketball dribbles (class 1), with their
    joints (every 4th frame of each 30 fps take starts a 32-frame window) and the root slot's
    normalisation; ``held`` marks one clip of each class, to score against the others. The root
    slot's z is the lowest joint's height, or with ``clearance=False`` the pelvis's."""
    import torch

    from model_runtime.data.cmu import clip_to_ntu25
    from model_runtime.motion_head import canonical_body, joints_to_bones
    from model_runtime.skeletons import get_skeleton

    parents = get_skeleton("ntu25").parents
    root = shared_dir / "data" / "cmu_daz_bvh" / "bvh"
    clips = {0: ["02_01", "05_01", "06_01", "07_01", "07_02", "07_03"],
             1: ["06_02", "06_04", "06_05", "06_03"]}  # fmt: skip
    joints, labels, held = [], [], []
    for k, names in clips.items():
        for name in names:
            j = clip_to_ntu25(root / name[:2] / f"{name}.bvh.xz", 120.0, 30.0)
            for s in range(4, len(j) - 32, 4):
                joints.append(j[s : s + 32])
                labels.append(k)
                held.append(name == names[-1])
    joints = np.stack(joints)  # (N, 32, 25, 3) metres
    body = canonical_body(joints, parents, True, clearance)
    x = joints_to_bones(joints, parents, body["root_mean"], body["root_scale"], True, clearance)
    return dict(joints=joints, x=torch.from_numpy(x), y=torch.tensor(labels),
                held=torch.tensor(held), parents=parents, lengths=body["bone_lengths"],
                root_mean=body["root_mean"], root_scale=body["root_scale"])  # fmt: skip
