"""Generator checkpoints: our safetensors format, and the authors' ``.pth`` state_dicts.

Our format (``.safetensors``): the generator ``state_dict`` under the authors' keys, plus a
``w_mean`` tensor: ``(K, D)`` truncation centres, one per class (``(1, D)``, one centre for all
classes as the authors compute it, is read as well), and in the header ``__metadata__``:
``format`` = ``kinetic-gan-blender/1`` and ``config`` = :meth:`GeneratorConfig.to_json`. Written and read with
numpy only (see ``safetensors_io``).

The authors' files are plain state_dicts; the architecture is inferred from the tensor shapes,
T is not stored in them and is an argument (default 64). With torch they are read by
``torch.load(weights_only=True, map_location="cpu")``, without torch by the restricted reader in
``pth_reader``. Every file is checked: exact keys, shapes, finite values.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .architecture import generator_param_shapes
from .config import GeneratorConfig
from .pth_reader import read_pth_numpy
from .safetensors_io import MAX_HEADER, CheckpointError, read_safetensors, write_safetensors
from .sampling import as_w_mean

FORMAT = "kinetic-gan-blender/1"
W_MEAN_KEY = "w_mean"
AUTHORS_DEFAULT_T = 64
__all__ = ["Checkpoint", "CheckpointError", "load_checkpoint", "save_checkpoint"]


@dataclass
class Checkpoint:
    """A validated generator checkpoint.

    :param params: authors'-key parameters (float32; ``num_batches_tracked`` int64).
    :param w_mean: ``(1, D)`` truncation centre, or None when the file has none.
    :param source: ``"safetensors"`` or ``"authors-pth"``.
    """

    path: Path
    params: dict[str, np.ndarray]
    config: GeneratorConfig
    w_mean: np.ndarray | None
    sha256: str
    source: str
    metadata: dict[str, str] = field(default_factory=dict)  # extra header strings (ours only)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def validate_params(params: dict, config: GeneratorConfig, source) -> dict[str, np.ndarray]:
    """Check keys, shapes, dtypes and finiteness against ``config``; return clean arrays."""
    want = generator_param_shapes(config)
    missing = [k for k in want if k not in params]
    extra = [k for k in params if k not in want]
    if missing or extra:
        raise CheckpointError(
            f"{source}: state_dict keys do not match the generator for this configuration "
            f"({len(want)} expected): missing {missing[:8]}{'...' if len(missing) > 8 else ''}, "
            f"unexpected {extra[:8]}{'...' if len(extra) > 8 else ''}"
        )
    out = {}
    for k, shape in want.items():
        a = np.asarray(params[k])
        if tuple(a.shape) != shape:
            raise CheckpointError(f"{source}: {k}: expected shape {shape}, found {tuple(a.shape)}")
        if k.endswith("num_batches_tracked"):
            if a.dtype.kind not in "iu":
                raise CheckpointError(f"{source}: {k}: expected an integer, found {a.dtype}")
            out[k] = a.astype(np.int64)
            continue
        if a.dtype.kind != "f":
            raise CheckpointError(f"{source}: {k}: expected floating point values, found {a.dtype}")
        bad = int(np.count_nonzero(~np.isfinite(a)))
        if bad:
            raise CheckpointError(f"{source}: {k}: expected finite values, found {bad} NaN/inf")
        if k.endswith("running_var") and (a < 0).any():
            raise CheckpointError(f"{source}: {k}: expected variances >= 0, found negative values")
        out[k] = a.astype(np.float32)
    return out


def _check_w_mean(w_mean, config: GeneratorConfig, source) -> np.ndarray | None:
    if w_mean is None:
        return None
    w = np.asarray(w_mean)
    if w.dtype.kind != "f":
        raise CheckpointError(f"{source}: w_mean: expected floats, found {w.dtype}")
    try:
        return as_w_mean(w, config.n_classes, config.mapping_dim, f"{source}: w_mean")
    except ValueError as e:
        raise CheckpointError(str(e)) from e


def save_checkpoint(
    path, params: dict, config: GeneratorConfig, w_mean=None, metadata: dict | None = None
) -> Path:
    """Write our format atomically. ``params``: authors'-key arrays; ``w_mean``: ``(1, D)``;
    ``metadata``: extra string entries for the header (e.g. training step, source commit)."""
    path = Path(path)
    clean = validate_params({k: np.asarray(v) for k, v in params.items()}, config, path)
    wm = _check_w_mean(w_mean, config, path)
    if wm is not None:
        clean[W_MEAN_KEY] = wm
    extra = {str(k): str(v) for k, v in (metadata or {}).items()}
    reserved = sorted({"format", "config"} & set(extra))
    if reserved:
        raise CheckpointError(f"{path}: metadata keys {reserved} are reserved")
    return write_safetensors(path, clean, {**extra, "format": FORMAT, "config": config.to_json()})


def config_from_authors_params(params: dict, t_size: int | None, source) -> GeneratorConfig:
    """Infer classes, latent size, mapping depth, widths, C and skeleton from the tensors."""

    def shape(key):
        if key not in params:
            raise CheckpointError(
                f"{source}: expected a Kinetic-GAN generator state_dict, but {key!r} is missing "
                f"(found keys such as {sorted(params)[:5]})"
            )
        return tuple(np.asarray(params[key]).shape)

    emb = shape("label_emb.weight")
    if len(emb) != 2 or emb[0] != emb[1]:
        raise CheckpointError(f"{source}: label_emb.weight: expected (n, n), found {emb}")
    n_classes = emb[0]
    dim = shape("mlp.mlp.0.weight")
    if len(dim) != 2 or dim[0] != dim[1] or dim[0] <= n_classes:
        raise CheckpointError(
            f"{source}: mlp.mlp.0.weight: expected (D, D) with D > {n_classes}, found {dim}"
        )
    depth = len([k for k in params if re.fullmatch(r"mlp\.mlp\.\d+\.weight", k)])
    widths = [shape(f"st_gcn_networks.{i}.tcn.0.weight")[0] for i in range(7)]
    joints = shape("edge_importance.6")[-1]
    skeleton = {25: "ntu25", 16: "h36m16"}.get(joints)
    if skeleton is None:
        raise CheckpointError(
            f"{source}: edge_importance.6: expected 25 (NTU) or 16 (H3.6M) joints, found {joints}"
        )
    dataset = (
        {60: "ntu-rgbd-60", 120: "ntu-rgbd-120"}.get(n_classes, "") if joints == 25 else "h36m"
    )
    try:
        return GeneratorConfig(
            n_classes=n_classes, latent_dim=dim[0] - n_classes, t_size=t_size or AUTHORS_DEFAULT_T,
            mlp_dim=depth, channels=widths[6], skeleton=skeleton, widths=tuple(widths[:5]),
            dataset=dataset,
        )  # fmt: skip
    except ValueError as exc:
        raise CheckpointError(f"{source}: {exc}") from exc


def torch_available() -> bool:
    return importlib.util.find_spec("torch") is not None


def read_authors_pth(path, use_torch: bool | None = None) -> dict[str, np.ndarray]:
    """The raw tensors of an authors' ``.pth`` (torch ``weights_only`` load or numpy reader)."""
    if use_torch is None:
        use_torch = torch_available()
    if use_torch:
        from .torch_backend.pth import read_pth_torch

        return read_pth_torch(path)
    return read_pth_numpy(path)


def _is_safetensors(path: Path, size: int) -> bool:
    """The file starts with a header length that fits the file, followed by that many bytes of
    a JSON object whose entries are objects (tensor records and ``__metadata__``). A zip or a
    pickle cannot pass: their first eight bytes give a length of tens of gigabytes or more."""
    with open(path, "rb") as fh:
        first = fh.read(8)
        if len(first) < 8:
            return False
        n = int.from_bytes(first, "little")
        if not 2 <= n <= min(size - 8, MAX_HEADER):
            return False
        raw = fh.read(n)
    if raw[:1] != b"{":
        return False
    try:
        header = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(header, dict) and all(isinstance(v, dict) for v in header.values())


def _is_zip(path: Path, magic: bytes) -> bool:
    """A local file header at the start and an end-of-central-directory record at the end."""
    return magic.startswith(b"PK\x03\x04") and zipfile.is_zipfile(path)


def _is_pickle(magic: bytes) -> bool:
    """A pickle of protocol 2 to 5 starts with the PROTO opcode and its version (torch writes 2)."""
    return len(magic) >= 2 and magic[0] == 0x80 and 2 <= magic[1] <= 5


def detect_format(path) -> str:
    """``"safetensors"``, ``"zip"`` (torch >= 1.6 ``.pth``), ``"pickle"`` (older ``.pth``) or
    ``"unknown"``, from checks that cannot all pass at once (not from the first bytes alone)."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if _is_safetensors(path, size):
        return "safetensors"
    if _is_zip(path, magic):
        return "zip"
    if _is_pickle(magic):
        return "pickle"
    return "unknown"


def load_checkpoint(path, t_size: int | None = None, use_torch: bool | None = None) -> Checkpoint:
    """Load and validate our ``.safetensors`` or an authors' ``.pth`` (told apart by content,
    :func:`detect_format`).

    :param t_size: frames T; required knowledge for the authors' files (default 64), an override
        for ours.
    :param use_torch: read ``.pth`` with torch (default: when torch is importable).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such model file")
    kind = detect_format(path)
    sha = _sha256(path)
    if kind == "zip":
        raw = read_authors_pth(path, use_torch)
        config = config_from_authors_params(raw, t_size, path)
        params = validate_params(raw, config, path)
        return Checkpoint(path, params, config, None, sha, "authors-pth")
    if kind == "pickle":  # a bare pickle: torch's pre-1.6 format, or anything else
        if use_torch if use_torch is not None else torch_available():
            from .torch_backend.pth import read_pth_torch

            raw = read_pth_torch(path)  # weights_only: refuses anything but tensors
            config = config_from_authors_params(raw, t_size, path)
            return Checkpoint(
                path, validate_params(raw, config, path), config, None, sha, "authors-pth"
            )
        raise CheckpointError(
            f"{path}: this is a bare pickle (torch's pre-1.6 format or not a checkpoint at all), not "
            f"a zip-format state_dict or safetensors file; refusing to unpickle it without torch "
            f"(pickles can run code). Convert it once where torch is installed: "
            f"torch.save(torch.load(p, weights_only=True, map_location='cpu'), p)"
        )
    tensors, meta = read_safetensors(path)  # "unknown" too: its errors say what is wrong
    if meta.get("format") != FORMAT or "config" not in meta:
        raise CheckpointError(
            f"{path}: expected __metadata__ with format {FORMAT!r} and a config, found "
            f"keys {sorted(meta)} (format {meta.get('format')!r})"
        )
    try:
        config = GeneratorConfig.from_json(meta["config"], source=str(path))
        if t_size is not None and t_size != config.t_size:
            config = GeneratorConfig.from_dict({**config.to_dict(), "t_size": t_size}, str(path))
    except ValueError as exc:
        raise CheckpointError(str(exc)) from exc
    w_mean = tensors.pop(W_MEAN_KEY, None)
    params = validate_params(tensors, config, path)
    extra = {k: v for k, v in meta.items() if k not in ("format", "config")}
    wm = _check_w_mean(w_mean, config, path)
    return Checkpoint(path, params, config, wm, sha, "safetensors", extra)


def convert_checkpoint(
    src, dst, t_size: int | None = None, w_mean_seed: int = 0, **config_fields
) -> Path:
    """Re-save any loadable checkpoint (e.g. an authors' ``.pth``) in our format, with ``w_mean``
    computed once (1000 draws, ``w_mean_seed``) when the source has none. ``config_fields``
    (e.g. ``class_names``, ``fps``, ``norm_min``/``norm_max``) override the inferred config."""
    from .numpy_backend import NumpyGenerator

    ck = load_checkpoint(src, t_size=t_size)
    config = GeneratorConfig.from_dict({**ck.config.to_dict(), **config_fields}, str(src))
    w_mean = ck.w_mean
    if w_mean is None:
        w_mean = NumpyGenerator(config, ck.params).compute_class_w_mean(1000, seed=w_mean_seed)
    return save_checkpoint(dst, ck.params, config, w_mean)
