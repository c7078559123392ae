"""Read an authors' ``.pth`` state_dict without torch, and without running any code from it.

A torch ``.pth`` is a zip archive: ``<name>/data.pkl`` (a pickle describing the dict),
``<name>/data/<key>`` (raw storage bytes) and ``<name>/byteorder``. The pickle is read by a
restricted unpickler that resolves exactly these globals and nothing else:

- ``collections.OrderedDict`` (the dict itself and the empty backward-hooks dict);
- ``torch._utils._rebuild_tensor_v2`` / ``_rebuild_parameter``, replaced by numpy rebuilders;
- ``torch.<Type>Storage`` names, mapped to numpy dtypes.

Any other global (``os.system``, ``builtins.eval``, ...) is refused before it can be called.
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from pathlib import Path

import numpy as np

from .safetensors_io import CheckpointError

STORAGE_DTYPES = {
    "FloatStorage": "<f4", "DoubleStorage": "<f8", "HalfStorage": "<f2", "LongStorage": "<i8",
    "IntStorage": "<i4", "ShortStorage": "<i2", "CharStorage": "i1", "ByteStorage": "u1",
    "BoolStorage": "?", "BFloat16Storage": "bf16",
}  # fmt: skip
MAX_PICKLE = 16 * 1024 * 1024


class _StorageType:
    def __init__(self, name: str):
        self.name = name
        self.dtype = STORAGE_DTYPES[name]


def _bf16_to_f32(raw: bytes) -> np.ndarray:
    bits = np.frombuffer(raw, dtype="<u2").astype(np.uint32) << 16
    return bits.view(np.float32)


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, fh, archive: zipfile.ZipFile, prefix: str, path: Path, big_endian: bool):
        super().__init__(fh)
        self.archive, self.prefix, self.path, self.big_endian = archive, prefix, path, big_endian
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str):
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return self._rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return self._rebuild_parameter
        if module == "torch" and name in STORAGE_DTYPES:
            return _StorageType(name)
        raise CheckpointError(
            f"{self.path}: refusing to load: the pickle asks for {module}.{name}, which a plain "
            f"state_dict of tensors never needs (only tensors and OrderedDict are allowed)"
        )

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise CheckpointError(f"{self.path}: unexpected persistent id {pid!r}")
        _, stype, key, _location, numel = pid
        if not isinstance(stype, _StorageType) or not isinstance(numel, int):
            raise CheckpointError(f"{self.path}: bad storage record {pid!r}")
        key = str(key)
        if key not in self.storages:
            member = f"{self.prefix}/data/{key}"
            try:
                info = self.archive.getinfo(member)
            except KeyError:
                raise CheckpointError(
                    f"{self.path}: storage {member} is missing (truncated?)"
                ) from None
            itemsize = 2 if stype.dtype == "bf16" else np.dtype(stype.dtype).itemsize
            if info.file_size != numel * itemsize:  # checked before anything is decompressed
                raise CheckpointError(
                    f"{self.path}: storage {member} holds {info.file_size} bytes, expected "
                    f"{numel} elements of {stype.name} ({numel * itemsize} bytes)"
                )
            raw = self.archive.read(member)
            if stype.dtype == "bf16":
                arr = _bf16_to_f32(raw)
            else:
                dt = np.dtype(stype.dtype)
                if self.big_endian:
                    dt = dt.newbyteorder(">")
                if len(raw) % dt.itemsize:
                    raise CheckpointError(f"{self.path}: storage {member} has a partial element")
                arr = np.frombuffer(raw, dtype=dt).astype(dt.newbyteorder("="))
            if arr.size < numel:
                raise CheckpointError(
                    f"{self.path}: storage {member} holds {arr.size} elements, expected {numel}"
                )
            self.storages[key] = arr
        return self.storages[key]

    def _rebuild_tensor(self, storage, offset, size, stride, *_rest):
        if not isinstance(storage, np.ndarray):
            raise CheckpointError(f"{self.path}: tensor without storage")
        size, stride = tuple(size), tuple(stride)
        ints = all(isinstance(v, int) and v >= 0 for v in (offset, *size, *stride))
        if not ints or len(size) != len(stride):
            raise CheckpointError(f"{self.path}: bad tensor layout size={size} stride={stride}")
        if 0 in size:
            return np.zeros(size, storage.dtype)
        last = offset + sum((n - 1) * s for n, s in zip(size, stride))
        if last >= storage.size:
            raise CheckpointError(
                f"{self.path}: tensor of size {size} reaches element {last} of a storage "
                f"with {storage.size}"
            )
        item = storage.itemsize
        view = np.lib.stride_tricks.as_strided(
            storage[offset:], shape=size, strides=[s * item for s in stride], writeable=False
        )
        return np.array(view, copy=True)

    def _rebuild_parameter(self, data, *_rest):
        return data


def read_pth_numpy(path) -> dict[str, np.ndarray]:
    """The tensors of a zip-format torch ``state_dict`` file, as numpy arrays, without torch."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise CheckpointError(
            f"{path}: expected a zip-format torch state_dict (torch >= 1.6), found something else; "
            f"an older torch file must be re-saved once with torch: "
            f"torch.save(torch.load(p, weights_only=True), p)"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            pkls = [n for n in archive.namelist() if n.endswith("/data.pkl") or n == "data.pkl"]
            if len(pkls) != 1:
                raise CheckpointError(f"{path}: expected one data.pkl in the archive, found {pkls}")
            prefix = pkls[0][: -len("/data.pkl")] if "/" in pkls[0] else ""
            if archive.getinfo(pkls[0]).file_size > MAX_PICKLE:
                raise CheckpointError(f"{path}: data.pkl is implausibly large for a state_dict")
            order = f"{prefix}/byteorder" if prefix else "byteorder"
            big = order in archive.namelist() and archive.read(order).strip() == b"big"
            with archive.open(pkls[0]) as fh:
                obj = _RestrictedUnpickler(fh, archive, prefix, path, big).load()
    except CheckpointError:
        raise
    except (pickle.UnpicklingError, zipfile.BadZipFile, EOFError, ValueError, TypeError,
            AttributeError, IndexError, KeyError, OSError, OverflowError, RecursionError,
            MemoryError, NotImplementedError) as exc:  # fmt: skip
        raise CheckpointError(
            f"{path}: not a readable torch state_dict ({type(exc).__name__}: {exc})"
        ) from exc
    return dict(check_state_dict(obj, path))


def check_state_dict(obj, path, tensor=np.ndarray) -> dict:
    """``obj`` itself when it is a flat state_dict (``str`` keys, ``tensor`` values), else a
    :class:`CheckpointError` (the torch reader passes ``torch.Tensor``)."""
    if not isinstance(obj, dict):
        raise CheckpointError(
            f"{path}: expected a state_dict (a dict of tensors), found {type(obj).__name__}"
        )
    bad = [k for k, v in obj.items() if not isinstance(k, str) or not isinstance(v, tensor)]
    if bad:
        raise CheckpointError(
            f"{path}: expected a flat state_dict of tensors; entries {bad[:5]} are not tensors"
        )
    return obj
