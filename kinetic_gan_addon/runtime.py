"""Which generator the settings name, loaded once per (file, backend, device, length).

Nothing here draws or reports; operators and the panel state turn :class:`ModelError` into
messages. Failures are cached too, so a panel redraw never retries a broken file.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path

import bpy

from .deps import model_runtime
from .preferences import get_preferences, torch_available

CHECKPOINT_SUFFIXES = (".safetensors", ".pth", ".pt")
_CACHE_SIZE = 4
_cache: OrderedDict = OrderedDict()


class ModelError(Exception):
    """The chosen model cannot be used; the message says what to do."""


def model_location(settings, prefs=None) -> str:
    """``"default"`` or the absolute path of the checkpoint the settings choose."""
    if settings.model_source == "DEFAULT":
        return "default"
    if settings.model_source == "LIBRARY":
        prefs = prefs or get_preferences()
        if not prefs.models_folder or not settings.model_library:
            raise ModelError(
                "No checkpoint chosen from the models folder: set the folder in the add-on's "
                "preferences and pick a file, or choose 'Bundled'"
            )
        return os.path.join(prefs.models_folder, settings.model_library)
    path = bpy.path.abspath(settings.model_path)
    if not settings.model_path:
        raise ModelError("No checkpoint file chosen: pick one with the file browser")
    return path


def _cache_key(location: str, backend: str, device: str, t_size: int):
    stamp = None
    if location != "default":
        p = Path(location)
        stamp = p.stat().st_mtime_ns if p.is_file() else None
    return (location, stamp, backend, device, t_size)


def load(location: str, backend: str = "auto", device: str = "cpu", t_size: int | None = None):
    """The generator at ``location`` (cached), or :class:`ModelError`."""
    if location != "default" and not Path(location).is_file():
        raise ModelError(f"Checkpoint {location!r} does not exist: choose an existing file")
    if location != "default" and not location.lower().endswith(CHECKPOINT_SUFFIXES):
        raise ModelError(
            f"{Path(location).name!r} is not a checkpoint (.safetensors, .pth or .pt): "
            "choose a generator checkpoint"
        )
    key = _cache_key(location, backend, device, t_size)
    if key in _cache:
        _cache.move_to_end(key)
        value = _cache[key]
    else:
        try:
            value = model_runtime.load_generator(
                location, backend=backend, t_size=t_size, device=device
            )
        except (OSError, ValueError, KeyError, RuntimeError, ImportError) as exc:
            value = ModelError(f"Cannot read model {Path(location).name!r}: {exc}")
        _cache[key] = value
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    if isinstance(value, ModelError):
        raise value
    return value


def interactive_backend(backend: str, device: str) -> str:
    """The backend for one click: ``auto`` is numpy (faster at batch 1, and no torch import on
    the first click) unless a GPU is chosen and torch is there."""
    if backend == "auto":
        return "torch" if device != "cpu" and torch_available() else "numpy"
    return backend


def generator_for(settings, context=None):
    """The generator the settings choose, at its native length (longer motions are chained
    windows, ``model_runtime.compose``)."""
    prefs = get_preferences(context)
    backend = interactive_backend(prefs.backend, prefs.device)
    # the device only matters to the torch backend: numpy (chosen, or auto) is CPU
    device = prefs.device if backend == "torch" else "cpu"
    return load(model_location(settings, prefs), backend, device, None)


def has_metres(generator) -> bool:
    """Whether the model's output can be turned into metres: it stores its normalisation, or
    (the authors' .pth files) its scale and axes are estimated from its motion."""
    return generator.places_in_metres


def no_metres_message(generator) -> str:
    return (
        f"{Path(str(generator.path)).name!r} stores no coordinate normalisation and its "
        f"{generator.config.channels}-channel {generator.config.skeleton} output cannot be placed "
        "by estimate, so its motion cannot be placed in metres: choose a checkpoint exported by "
        "this project's training"
    )


def placement_note(generator) -> str:
    """How an estimated placement was made ("" for a model that stores its normalisation)."""
    p = generator.placement
    return "" if p is None else p.note


def clear_cache() -> None:
    _cache.clear()


def class_names(context) -> list[str]:
    """The chosen model's class names, or [] when it cannot be read."""
    try:
        return list(generator_for(context.scene.kinetic_gan, context).config.class_names)
    except ModelError:
        return []


def library_items(context) -> list[tuple[str, str, str]]:
    folder = get_preferences(context).models_folder
    files = []
    if folder and os.path.isdir(folder):
        files = sorted(f for f in os.listdir(folder) if f.lower().endswith(CHECKPOINT_SUFFIXES))
    # Blender keeps enum item strings only while a reference exists: keep one.
    library_items.cache = [(f, f, os.path.join(folder, f)) for f in files] or [
        ("", "(no checkpoints)", "Set the models folder in the preferences")
    ]
    return library_items.cache
