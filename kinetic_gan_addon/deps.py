"""The one place that decides where ``model_runtime`` and ``rigs`` come from.

In the source tree (and in the Python environments of ``make``) they are top-level packages
next to ``kinetic_gan_addon``. In the built extension zip they are copied *inside* the extension
package (``bl_ext.<repo>.kinetic_gan.model_runtime``), because an extension may not add to
``sys.path``. Both layouts are spelled out as static imports below, so readers and tools (linters,
type checkers, import-graph tools) can follow them; the relative one resolves against this
module's ``__package__``, whatever name Blender loaded the extension under.

Everything else in the add-on does ``from .deps import model_runtime, rigs`` (``from ..deps`` in
``batch/``) and uses only the names those packages export at their front (``__all__`` of
``model_runtime/__init__.py`` and ``rigs/__init__.py``); tests/test_import_boundaries.py checks
both.
"""

import importlib
from pathlib import Path

_HERE = Path(__file__).resolve().parent

if (_HERE / "model_runtime" / "__init__.py").is_file():  # the built extension
    from . import model_runtime, rigs
else:  # the source tree
    import model_runtime
    import rigs

__all__ = ["model_runtime", "rigs", "submodule"]


def _package_name(name: str) -> str:
    if (_HERE / name / "__init__.py").is_file():
        return f"{__package__}.{name}"
    return name


def submodule(dotted: str):
    """Import ``model_runtime.x.y`` / ``rigs.x`` from whichever layout is present.

    For callers outside the add-on (tests, tools) and older code: add-on modules use the names
    the packages' fronts export, through ``from .deps import model_runtime, rigs``."""
    top, _, rest = dotted.partition(".")
    base = _package_name(top)
    return importlib.import_module(f"{base}.{rest}" if rest else base)
