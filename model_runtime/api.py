"""Public inference API: ``load_generator(path)`` and the loaded model's ``generate``.

>>> from model_runtime import load_generator
>>> g = load_generator("default")                # or our .safetensors, or an authors' .pth
>>> out = g.generate(["walk", 3], seeds=[1, 2])  # (N, C, T, V) float32 in the model's space
>>> joints = g.to_joints(out)                    # (N, T, V, 3) metres, Z up
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .checkpoint import Checkpoint, CheckpointError, load_checkpoint, torch_available
from .motion_head import to_joints as motion_to_joints
from .numpy_backend import NumpyGenerator
from .placement import (
    ESTIMATE_DRAWS,
    ESTIMATE_SEED,
    REFERENCE_BONE_LENGTHS,
    Placement,
    estimate_placement,
)
from .sampling import as_w_mean, draw_inputs
from .symmetry import mirror_coins, mirror_raw
from .threads import single_threaded

DEFAULT_MODEL = "cmu_default.safetensors"
BACKENDS = ("auto", "numpy", "torch")
W_MEAN_DRAWS, W_MEAN_SEED = 1000, 0


def models_dir() -> Path:
    """``<repo or extension root>/models``."""
    return Path(__file__).resolve().parent.parent / "models"


def resolve_model_path(path) -> Path:
    if str(path) == "default":
        p = models_dir() / DEFAULT_MODEL
        if not p.is_file():
            raise FileNotFoundError(
                f"{p}: the default model is not installed; train and export one (it is written to "
                f"models/{DEFAULT_MODEL}) or pass the path of a .safetensors or authors' .pth file"
            )
        return p
    return Path(path)


class LoadedGenerator:
    """A generator ready for inference (numpy or torch backend); see ``load_generator``."""

    def __init__(self, checkpoint: Checkpoint, backend: str, device: str = "cpu"):
        self.checkpoint = checkpoint
        self.config = checkpoint.config
        self.backend = backend
        self.device = device
        if backend == "torch":
            from .torch_backend import TorchGenerator

            self._impl = TorchGenerator(
                checkpoint.config, checkpoint.params, checkpoint.w_mean, device=device
            )
        else:
            self._impl = NumpyGenerator(checkpoint.config, checkpoint.params, checkpoint.w_mean)
        if self._impl.w_mean is None:  # computed once per loaded model, never per call, and
            with single_threaded():  # on one thread: the same centres in every process
                self._impl.compute_class_w_mean(W_MEAN_DRAWS, seed=W_MEAN_SEED)
        self._rng = np.random.default_rng()
        self._placement = None

    @property
    def places_in_metres(self) -> bool:
        """Whether :meth:`to_joints` gives metres: the file stores its normalisation, or it is a
        3-D joint-output model of a skeleton whose placement can be estimated (``placement``)."""
        c = self.config
        if c.channels != 3:
            return False
        return c.has_normalisation or (
            c.output == "joints" and c.skeleton in REFERENCE_BONE_LENGTHS
        )

    @property
    def placement(self) -> Placement | None:
        """For a model without a stored normalisation (the authors' ``.pth``): scale and axes
        estimated once from its own motion (``model_runtime.placement``); None otherwise."""
        if self.config.has_normalisation or not self.places_in_metres:
            return None
        if self._placement is None:
            k = self.config.n_classes
            labels = np.arange(ESTIMATE_DRAWS) % k
            with single_threaded():  # the same estimate in every process
                raw = self.generate(labels, seeds=ESTIMATE_SEED + np.arange(ESTIMATE_DRAWS))
            self._placement = estimate_placement(raw, self.config.skeleton)
        return self._placement

    def __repr__(self) -> str:
        c = self.config
        return (
            f"<LoadedGenerator {self.path.name} ({self.checkpoint.source}, {self.backend}): "
            f"{c.n_classes} classes, {c.skeleton}, C={c.channels}, T={c.t_size}, {c.fps:g} fps>"
        )

    # -- facts -------------------------------------------------------------------------------
    @property
    def classes(self) -> list[str]:
        return list(self.config.class_names)

    @property
    def path(self) -> Path:
        return self.checkpoint.path

    @property
    def sha256(self) -> str:
        return self.checkpoint.sha256

    @property
    def model_id(self) -> str:
        """SHA-256 (hex) of the model file: identifies exactly which weights made a motion."""
        return self.checkpoint.sha256

    @property
    def w_mean(self) -> np.ndarray:
        """Truncation centres float32: ``(K, D)``, one per class (stored in the file, or computed
        once at load), or one ``(1, D)`` centre for all classes (the authors' form)."""
        return self._impl.w_mean

    @w_mean.setter
    def w_mean(self, value):
        c = self.config
        self._impl.w_mean = as_w_mean(value, c.n_classes, c.mapping_dim)

    def noise_shapes(self) -> list[tuple[int, int]]:
        """``(T_l, V_l)`` of the seven per-block noise maps."""
        return self._impl.noise_shapes()

    # -- generation --------------------------------------------------------------------------
    def label_indices(self, labels) -> np.ndarray:
        """Class indices ``(N,)`` int64 from indices and/or class names (case-insensitive)."""
        items = (
            [labels]
            if isinstance(labels, str | int | np.integer)
            else list(np.asarray(labels, object).ravel())
        )
        lookup = {c.lower(): i for i, c in enumerate(self.config.class_names)}
        out = []
        for item in items:
            if isinstance(item, str):
                if item.lower() not in lookup:
                    raise ValueError(
                        f"label {item!r}: not a class of {self.path.name} (classes: {self.classes[:10]}...)"
                    )
                out.append(lookup[item.lower()])
            else:
                i = int(item)
                if i != item or not 0 <= i < self.config.n_classes:
                    raise ValueError(
                        f"label {item!r}: expected a class index 0..{self.config.n_classes - 1}"
                    )
                out.append(i)
        return np.asarray(out, np.int64)

    def generate(
        self,
        labels,
        z=None,
        seeds=None,
        psi: float = 1.0,
        noise=None,
        variation: bool = True,
        mirror=None,
    ) -> np.ndarray:
        """Generate motions in the model's raw output space.

        :param labels: class indices or names, one per sample (a single one is repeated to match
            ``z`` or ``seeds``).
        :param z: ``(N, latent_dim)`` latent codes; drawn when None.
        :param seeds: ``N`` integers; sample i's z and noise come from ``default_rng(seeds[i])``.
        :param psi: truncation on W (1 = none), around ``self.w_mean``.
        :param noise: 7 arrays ``(N, 1, T_l, V_l)`` (see ``noise_shapes``) to replay a pass.
        :param variation: when False and ``noise`` is None, the per-block noise is zero.
        :param mirror: which draws come out mirrored left/right (``model_runtime.symmetry``; a
            bone-output model only): a bool, or one per sample. None: the model's own rule; a
            model with ``mirror_draws`` mirrors each draw by a coin of its seed (of this call's
            random stream when ``z`` is drawn here), and none when ``z`` is given without seeds.
        :returns: ``(N, C, T, V)`` float32.
        """
        lab = self.label_indices(labels)
        n = len(lab)
        if n == 0:
            raise ValueError("labels: expected at least one class index or name")
        if z is not None:
            z = np.asarray(z, np.float32)
            if z.ndim == 1:
                z = z[None]
            if z.ndim != 2 or z.shape[1] != self.config.latent_dim:
                raise ValueError(f"z: expected shape (N, {self.config.latent_dim}), got {z.shape}")
        if seeds is not None:
            seeds = np.atleast_1d(np.asarray(seeds))
        sizes = (
            {len(lab)}
            | ({z.shape[0]} if z is not None else set())
            | ({len(seeds)} if seeds is not None else set())
        )
        if n == 1 and len(sizes) == 2:
            n = max(sizes)
            lab = np.repeat(lab, n)
        elif len(sizes) != 1:
            raise ValueError(f"labels, z and seeds disagree on the batch size: {sorted(sizes)}")
        if not np.isfinite(psi):
            raise ValueError(f"psi: expected a finite number, got {psi}")
        shapes = self.noise_shapes()
        drew_z = z is None
        if z is None or (noise is None and variation):
            dz, dnoise = draw_inputs(n, self.config.latent_dim, shapes, seeds=seeds, rng=self._rng)
            z = dz if z is None else z
            noise = dnoise if (noise is None and variation) else noise
        if noise is None:
            noise = [np.zeros((n, 1, t, v), np.float32) for t, v in shapes]
        flags = self._mirror_flags(mirror, n, seeds, drew_z)
        out = self._impl.forward(z, lab, noise, psi=float(psi))
        return out if flags is None or not flags.any() else mirror_raw(out, self.config, flags)

    def _mirror_flags(self, mirror, n: int, seeds, drew_z: bool) -> np.ndarray | None:
        """``(N,)`` bool, or None for no mirroring (see :meth:`generate`'s ``mirror``)."""
        if mirror is None:
            if not self.config.mirror_draws:
                return None
            if seeds is not None:
                return mirror_coins(n, seeds=seeds)
            return mirror_coins(n, rng=self._rng) if drew_z else None
        flags = np.asarray(mirror)
        if flags.dtype != bool or flags.ndim > 1 or flags.size not in (1, n):
            raise ValueError(
                f"mirror: expected true/false or {n} of them (one per sample), got {mirror!r}"
            )
        flags = np.broadcast_to(flags.reshape(-1), (n,))
        if flags.any() and self.config.output != "bones":
            raise ValueError(
                f"mirror: {self.path.name} is a joint-output model; only a bone-output model's "
                f"draws can be mirrored"
            )
        return flags

    def to_joints(self, out: np.ndarray, plant: bool | None = None) -> np.ndarray:
        """``(N, C, T, V)`` raw output -> ``(N, T, V, 3)`` metres, Z up (``(C, T, V)`` -> ``(T, V, 3)``).

        A bone-output model's joints come from forward kinematics (``motion_head``): every bone
        has its canonical length in every frame; ``plant`` overrides its ``plant_feet``. A model
        without a stored normalisation is placed by :attr:`placement` (an estimate)."""
        cfg = self.config
        if not self.places_in_metres:
            raise ValueError(
                f"{self.path.name}: the model stores no coordinate normalisation (norm_min/norm_max, "
                f"or root_mean/root_scale for a bone output), "
                f"so its output cannot be converted to metres; use the raw generate() output"
            )
        if cfg.channels != 3:
            raise ValueError(
                f"{self.path.name}: to_joints needs 3 coordinate channels, the model has {cfg.channels}"
            )
        x = np.asarray(out, np.float32)
        single = x.ndim == 3
        x = x[None] if single else x
        if x.ndim != 4 or x.shape[1] != 3 or x.shape[3] != cfg.num_joints:
            raise ValueError(
                f"to_joints: expected (N, 3, T, {cfg.num_joints}), got {np.shape(out)}"
            )
        if cfg.has_normalisation:
            joints = motion_to_joints(x, cfg, plant=plant)
        else:
            joints = self.placement.apply(x, cfg.skeleton)
        return joints[0] if single else joints


def load_generator(
    path, backend: str = "auto", t_size: int | None = None, device: str = "cpu"
) -> LoadedGenerator:
    """Load our ``.safetensors`` or an authors' ``.pth`` for inference.

    :param path: a file, or ``"default"`` for ``models/cmu_default.safetensors``.
    :param backend: ``"numpy"``, ``"torch"`` or ``"auto"`` (torch when importable).
    :param t_size: frames T (authors' files do not store it: default 64; overrides ours).
    :param device: where the torch backend computes (``"cpu"``, ``"cuda"``, ``"cuda:1"``); the
        numpy backend is CPU only. Inputs and outputs are numpy arrays either way.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    have_torch = torch_available()
    if backend == "torch" and not have_torch:
        raise ImportError(
            "backend='torch' needs torch, which is not installed; use backend='numpy'"
        )
    chosen = "torch" if (backend == "torch" or (backend == "auto" and have_torch)) else "numpy"
    if chosen == "numpy" and device != "cpu":
        why = "torch is not installed" if backend == "auto" else "backend='numpy' was asked for"
        raise ValueError(
            f"device {device!r} needs the torch backend ({why}); the numpy backend runs on the CPU"
        )
    if chosen == "torch":
        from .torch_backend import check_device

        check_device(device)  # before reading the file: a wrong device is the caller's error
    ck = load_checkpoint(resolve_model_path(path), t_size=t_size, use_torch=chosen == "torch")
    return LoadedGenerator(ck, chosen, device=device)


__all__ = ["CheckpointError", "LoadedGenerator", "load_generator", "models_dir"]
