"""The one place that decides where ``model_runtime`` and ``rigs`` come from.

In the source tree (and in the Python environments of ``make``) they are top-level packages
next to ``kinetic_gan_addon``. In the built extension zip they are copied *inside* the extension
package (``bl_ext.<repo>.kinetic_gan.model_runtime``), because an extension may not add to
``sys.path``. This module imports whichever layout is present; everything else in the add-on
does ``from .deps import model_runtime, rigs`` (or :func:`submodule` for a submodule).
"""

import importlib
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _package_name(name: str) -> str:
    if (_HERE / name / "__init__.py").is_file():
        return f"{__package__}.{name}"
    return name


def submodule(dotted: str):
    """Import ``model_runtime.x.y`` / ``rigs.x`` from whichever layout is present."""
    top, _, rest = dotted.partition(".")
    base = _package_name(top)
    return importlib.import_module(f"{base}.{rest}" if rest else base)


model_runtime = submodule("model_runtime")
rigs = submodule("rigs")
